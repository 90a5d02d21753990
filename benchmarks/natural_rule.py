"""Why the natural (Bregman) rule tracks worse than the projection on UR5: numbers.

UR5 picks up its rated 5 kg at t = 1 s (the bench's pickup, the arm's multi-sine, 10 s at
2 ms). The direct and the combined law each run with ``projection`` and with ``bregman`` (its
γ matched, as by default, to the slow 2 /s rate of the defaults; and matched to the fast
70 /s rate of the masses and first moments instead). For each run the page gives the RMS
tracking error in four windows, and the end body's estimated mass and centre of mass at
1.5, 3 and 9.9 s against the truth.

Run: python benchmarks/natural_rule.py     (about a minute; writes docs/benchmarks/natural-rule.md)
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
from _report import write_page

import pinadapt as pa
from pinadapt.errors import BoundWarning
from pinadapt.model import physical
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, realistic_scenario

OUT = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "natural-rule.md"
WINDOWS = ((1.0, 2.0), (2.0, 4.0), (4.0, 7.0), (7.0, 10.0))
TIMES = (1.5, 3.0, 9.9)


def run(robot, law, rule, T=10.0, **opts):
    ctrl = pa.make_controller(law, robot, adaptation=rule, **opts)
    scen, _ = realistic_scenario(robot, ["pickup"], T=T)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundWarning)
        res = simulate(ctrl, arm_reference(robot), scenario=scen, T=T)
    return ctrl, res


def main() -> None:
    t0 = time.perf_counter()
    robot = pa.load_robot("ur5")
    params = pa.Parameters(robot)
    fast_K = pa.default_options(params, "direct", 0.002)["K_d"]
    rows = []
    for law in ("direct", "combined"):
        for label, rule, opts in (
            ("projection", "projection", {}),
            ("bregman (γ at the slow rate, default)", "bregman", {}),
            ("bregman (γ at the fast rate)", "bregman", {"K_d": fast_K}),
        ):
            ctrl, res = run(robot, law, rule, **opts)
            th = res.signals.get("theta_d", res.signals.get("theta_hat"))
            cells = [law, label, res.status]
            for a, b in WINDOWS:
                m = (res.t >= a) & (res.t < b)
                cells.append(f"{np.sqrt(np.mean(res.e[m] ** 2)):.4f}" if m.any() else "—")
            for tt in TIMES:
                k = round(tt / ctrl.dt)
                if k < th.shape[0]:
                    est = physical.read_out(th[k])
                    c = est.com
                    cells.append(f"{est.mass:.2f} kg, ({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f}) m")
                else:
                    cells.append("—")
            gamma = getattr(ctrl.rule, "gamma", None)
            cells.append("—" if gamma is None else f"{float(gamma[0]):.3g}")
            rows.append(cells)
            print(" | ".join(cells), flush=True)
    truth = physical.read_out(params.theta(robot.with_payload(_payload(robot))))
    c = truth.com
    header = [
        "law",
        "rule",
        "status",
        *(f"RMS error {a:g}–{b:g} s [rad]" for a, b in WINDOWS),
        *(f"end body at {t:g} s" for t in TIMES),
        "γ",
    ]
    intro = (
        "UR5 picks up its rated payload at t = 1 s (the bench's pickup on the arm's multi-sine). "
        f"The end body after the pickup, the truth: {truth.mass:.2f} kg with its centre of "
        f"mass at ({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f}) m in its frame. "
        f"Written by `benchmarks/natural_rule.py` in {time.perf_counter() - t0:.0f} s."
    )
    after = [
        "What the numbers show: the natural rule has one rate per body, γ, where the default "
        "Euclidean gain gives each column its own (70 /s for the mass and first moments, "
        "2 /s for the rotational inertias, scaled by how strongly the regressor excites each). "
        "Matched to the slow rate (the default), the natural rule learns the mass but moves "
        "the first moments along the directions the pseudo-inertia's metric favours: the "
        "centre of mass drifts sideways instead of up to the payload, and the model error "
        "grows as the arm moves through postures where that error matters (the later windows). "
        "Matched to the fast rate, the rotational inertias of the light wrist move just as "
        "fast, and the sampled loop does not hold it. The combined law shows the same: the "
        "tracking difference is the rule's, not the combined law's. Where a rate per column "
        "matters (a light end link carrying a heavy payload), use `projection`; `bregman` "
        "suits whole bodies not much lighter than their payload.",
    ]
    write_page(
        OUT,
        "The natural rule on UR5",
        intro,
        header,
        rows,
        after,
        command="python benchmarks/natural_rule.py",
    )
    print(f"written: {OUT}")


def _payload(robot):
    from pinadapt.sim.realism import rated_payload

    return pa.Payload.point(rated_payload(robot), (0.0, 0.0, 0.05))


if __name__ == "__main__":
    main()
