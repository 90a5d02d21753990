"""Why the natural (Bregman) rule tracks worse than the projection on UR5, and what its rate
limit does on arms whose end link is much lighter than their payload: numbers.

UR5 picks up its rated 5 kg at t = 1 s (the bench's pickup, the arm's multi-sine, 10 s at
2 ms). The direct and the combined law each run with ``projection`` and with ``bregman`` (its
γ matched, as by default, to the slow 2 /s rate of the defaults; and matched to the fast
70 /s rate of the masses and first moments instead). UR10 (10 kg on a 0.2 kg wrist link) and
the xArm7 then run the direct law at 1 ms with ``projection``, with ``bregman`` at its default
rate limit (``bregman_rate``) and with ``bregman_rate=inf`` (the papers' rule). For each run
the page gives the RMS tracking error in four windows, the end body's estimated mass and
centre of mass at 1.5, 3 and 9.9 s against the truth, the range of its estimated mass after
1.5 s and the body-steps the rate shortened.

Run: python benchmarks/natural_rule.py     (about a minute; writes docs/benchmarks/natural-rule.md)
"""

from __future__ import annotations

import math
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
    if rule == "projection":
        opts.pop("bregman_rate", None)
    ctrl = pa.make_controller(law, robot, adaptation=rule, **opts)
    scen, _ = realistic_scenario(robot, ["pickup"], T=T)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundWarning)
        res = simulate(ctrl, arm_reference(robot), scenario=scen, T=T)
    return ctrl, res


def main() -> None:
    t0 = time.perf_counter()
    ur5 = pa.load_robot("ur5")
    params = pa.Parameters(ur5)
    fast_K = pa.default_options(params, "direct", 0.002)["K_d"]
    rate = pa.control.defaults.BREGMAN_RATE
    cases = [
        (ur5, law, label, rule, opts)
        for law in ("direct", "combined")
        for label, rule, opts in (
            ("projection", "projection", {}),
            ("bregman (γ at the slow rate, default)", "bregman", {}),
            ("bregman (γ at the fast rate)", "bregman", {"K_d": fast_K}),
        )
    ]
    for name in ("ur10", "xarm7"):
        robot = pa.load_robot(name)
        for label, rule, opts in (
            ("projection", "projection", {}),
            (f"bregman (rate {rate:g} /s, default)", "bregman", {}),
            ("bregman (bregman_rate=inf)", "bregman", {"bregman_rate": math.inf}),
        ):
            cases.append((robot, "direct", label, rule, {"dt": 0.001, **opts}))
    rows, truths = [], {}
    for robot, law, label, rule, opts in cases:
        if robot.name not in truths:
            p = pa.Parameters(robot)
            truths[robot.name] = physical.read_out(p.theta(robot.with_payload(_payload(robot))))
        ctrl, res = run(robot, law, rule, **opts)
        th = res.signals.get("theta_d", res.signals.get("theta_hat"))
        cells = [robot.name, f"{ctrl.dt * 1e3:g}", law, label, res.status]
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
        k0, k1 = round(1.5 / ctrl.dt), th.shape[0]
        if k1 > k0:
            mass = [physical.read_out(th[k]).mass for k in range(k0, k1, 10)]
            cells.append(f"{min(mass):.2f}–{max(mass):.2f} kg")
        else:
            cells.append("—")
        d = ctrl.diagnostics()
        cells.append(str(d["rate_limited"]) if "rate_limited" in d else "—")
        gamma = getattr(ctrl.rule, "gamma", None)
        cells.append("—" if gamma is None else f"{float(gamma[0]):.3g}")
        rows.append(cells)
        print(" | ".join(cells), flush=True)
    header = [
        "robot",
        "dt [ms]",
        "law",
        "rule",
        "status",
        *(f"RMS error {a:g}–{b:g} s [rad]" for a, b in WINDOWS),
        *(f"end body at {t:g} s" for t in TIMES),
        "end body's mass after 1.5 s",
        "rate-limited body-steps",
        "γ",
    ]

    def told(name):
        t = truths[name]
        c = t.com
        return f"{name}: {t.mass:.2f} kg at ({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f}) m"

    intro = (
        "Each arm picks up its rated payload at t = 1 s (the bench's pickup on the arm's "
        "multi-sine). The end body after the pickup, the truth, with its centre of mass in "
        f"its frame: {'; '.join(told(n) for n in truths)}. "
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
        "tracking difference is the rule's, not the combined law's. On UR10 and the xArm7 "
        "the end link is many times lighter than the payload: the natural rule's rate, which "
        "grows with the square of the estimated mass, outgrows the sample time after the "
        "pickup, and without its rate limit the estimate escapes (status failed); with it the "
        "run finishes, but the mass swings about the payload's (the range column). Where a "
        "rate per column matters (a light end link carrying a heavy payload), use "
        "`projection`; `bregman` suits whole bodies not much lighter than their payload.",
    ]
    write_page(
        OUT,
        "The natural rule on UR5, UR10 and xArm7",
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
