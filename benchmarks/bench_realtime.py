"""The step-time contract: every law × every rule it accepts, on five arms, in the bench's
pickup, noise and lag scenarios — every ``step`` of a 10 s run at 2 ms timed.

Each run is the bench's: the arm's own multi-sine reference, the rated payload picked up at
1 s (:func:`pinadapt.sim.realism.realistic_scenario`), the default controller of
:func:`pinadapt.make_controller` with the rule named. The controller takes one warm-up step and
is reset before the run; every ``step`` of the run is then timed with ``perf_counter``.

The contract (a 2-core machine, no other load): no step over 1 ms, at most 0.1 % of the steps
over 0.5 ms, and on the 7-DOF Panda the mean step of ``projection`` at most 2× ``gradient``.
The table and the verdicts are written to ``docs/benchmarks/realtime.md`` with the date, the
CPU and the commit; the projection diagnostics of each run (conic solves, budget misses) are
in the table too.

Run: python benchmarks/bench_realtime.py            (every arm, law and scenario: ~15 min)
     python benchmarks/bench_realtime.py --quick    (UR5 and Panda, pickup only, 4 s)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _report import write_page

import pinadapt as pa
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, realistic_scenario

ROBOTS = ("ur5", "panda_arm", "panda", "xarm7", "ur10")
SCENARIOS = ("pickup", "pickup+noise", "pickup+lag")
RULES = ("gradient", "projection", "bregman")
OUT = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "realtime.md"


def timed_run(law: str, robot, scenario: str, rule: str | None, T: float, seconds=None):
    """(step times [µs], controller, Result) of one run, or None when the law does not take
    the rule on this arm; ``seconds``: the bounded rules' wall-clock limit per step."""
    opts = {} if rule is None else {"adaptation": rule}
    if seconds is not None and rule not in (None, "gradient"):
        opts["projection_seconds"] = seconds
    try:
        c = pa.make_controller(law, robot, **opts)
    except pa.ParameterError:  # bregman needs whole bodies as unknowns
        return None
    scen, _ = realistic_scenario(robot, scenario.split("+"), seed=0, T=T)
    ref = arm_reference(robot)
    q_d, dq_d, ddq_d = (a[0] for a in ref.sample(robot, np.zeros(1)))
    c.step(0.0, q_d.copy(), dq_d.copy(), q_d, dq_d, ddq_d)  # warm-up
    c.reset()
    n = round(T / c.dt)
    times = np.zeros(n)
    step = c.step
    clock = time.perf_counter
    k = [0]

    def timed(*args):
        t0 = clock()
        try:
            return step(*args)
        finally:
            times[k[0]] = clock() - t0
            k[0] += 1

    c.step = timed
    res = simulate(c, ref, scenario=scen, T=T, record_signals=False)
    return times[: k[0]] * 1e6, c, res


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="UR5 and Panda, pickup, 4 s")
    ap.add_argument("--robots", nargs="*", default=None)
    ap.add_argument("--laws", nargs="*", default=None)
    ap.add_argument("--scenarios", nargs="*", default=None)
    ap.add_argument("--T", type=float, default=None)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--rules", nargs="*", default=None, help="default: every rule")
    ap.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="a wall-clock limit per step for the bounded rules' projection [s]",
    )
    a = ap.parse_args(argv)
    robots = a.robots or (("ur5", "panda_arm") if a.quick else ROBOTS)
    scenarios = a.scenarios or (("pickup",) if a.quick else SCENARIOS)
    T = a.T or (4.0 if a.quick else 10.0)
    laws = a.laws or [name for name, _, _ in pa.list_laws()]
    rows, worst, over_half, total = [], 0.0, 0, 0
    means: dict[tuple[str, str, str], float] = {}
    t_start = time.perf_counter()
    for rname in robots:
        robot = pa.load_robot(rname)
        for law in laws:
            adapts = "adaptation" in pa.LAWS[law].options
            rules = [r for r in (a.rules or RULES) if r in RULES]
            for rule in rules if adapts else ((None,) if a.rules is None else ()):
                for scen in scenarios:
                    out = timed_run(law, robot, scen, rule, T, a.seconds)
                    if out is None:
                        continue
                    us, c, res = out
                    d = getattr(c, "diagnostics", None)
                    diag = d() if callable(d) else {}
                    med, p99, p999 = np.percentile(us, [50, 99, 99.9])
                    n1, n05 = int((us > 1000).sum()), int((us > 500).sum())
                    worst = max(worst, float(us.max()))
                    over_half += n05
                    total += us.size
                    means[(rname, law, rule or "-", scen)] = float(us.mean())
                    rows.append(
                        [
                            rname,
                            law,
                            rule or "-",
                            scen,
                            res.status,
                            f"{us.mean():.0f}",
                            f"{med:.0f}",
                            f"{p99:.0f}",
                            f"{p999:.0f}",
                            f"{us.max():.0f}",
                            str(n1),
                            str(n05),
                            str(diag.get("conic", "-")),
                            str(diag.get("budget_misses", "-")),
                        ]
                    )
                    print(" | ".join(rows[-1]), flush=True)
    header = [
        "robot",
        "law",
        "rule",
        "scenario",
        "status",
        "mean µs",
        "median µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "> 1 ms",
        "> 0.5 ms",
        "conic solves",
        "budget misses",
    ]
    verdicts = [
        f"- Slowest step of all {total} timed: {worst:.0f} µs (contract: none over 1000 µs): "
        f"{'met' if worst <= 1000 else 'NOT met'}.",
        f"- Steps over 0.5 ms: {over_half} of {total} ({100 * over_half / max(total, 1):.3f} %; "
        f"contract: at most 0.1 %): {'met' if over_half <= 0.001 * total else 'NOT met'}.",
    ]
    for law in laws:
        for scen in scenarios:
            g = means.get(("panda_arm", law, "gradient", scen))
            p = means.get(("panda_arm", law, "projection", scen))
            if g and p:
                verdicts.append(
                    f"- Panda `{law}`, {scen}: projection/gradient mean step {p / g:.2f}× "
                    f"(contract: at most 2×): {'met' if p <= 2 * g else 'NOT met'}."
                )
    intro = (
        f"Every `step` of a {T:g} s run at 2 ms timed (after one warm-up step and `reset()`), "
        "the default controller of each law with each rule it accepts, in the bench's "
        "scenarios (the arm's multi-sine, its rated payload picked up at 1 s). `conic solves` "
        "counts the projections the face solves left to the conic solver, `budget misses` the "
        "steps whose projection ran out of its work budget and kept the last estimate"
        + (
            f" (here a wall-clock limit of {1e6 * a.seconds:.0f} µs per step too, "
            "`projection_seconds`). "
            if a.seconds is not None
            else ". "
        )
        + f"Written by `benchmarks/bench_realtime.py` in {time.perf_counter() - t_start:.0f} s."
    )
    write_page(
        a.out,
        "Real-time step times",
        intro,
        header,
        rows,
        verdicts,
        command="python benchmarks/" + " ".join(["bench_realtime.py", *(argv or sys.argv[1:])]),
    )
    print("\n".join(verdicts))
    print(f"written: {a.out}")


if __name__ == "__main__":
    main()
