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

With ``--deadline SECONDS`` it measures the arm's contract instead (written to
``docs/benchmarks/realtime-deadline.md``): every law × rule at ``--dt`` (default 1 ms) in the
pickup, the controller stepped with ``deadline=SECONDS`` (``simulate`` warms it up right
before its first step, as the arm runner does), beside
the same run without a deadline, and a ``pd`` run of each arm in the same process as the
machine's own outliers. The criteria: every run's step p99.9 within the deadline; steps over
1 ms no more than the ``pd`` run's plus one; deadline misses at most 2 % of the steps; the RMS
error within 10 % of the run without a deadline (a run whose law fails on that arm without a
deadline too is listed apart, its tracking not judged against the failed run); the first step
no slower than the run's p99.9.

Run: python benchmarks/bench_realtime.py            (every arm, law and scenario: ~15 min)
     python benchmarks/bench_realtime.py --quick    (UR5 and Panda, pickup only, 4 s)
     python benchmarks/bench_realtime.py --deadline 0.0005   (the contract: ~25 min)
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
OUT_DEADLINE = OUT.with_name("realtime-deadline.md")


def timed_run(law: str, robot, scenario: str, rule: str | None, T: float, deadline=None, dt=None):
    """(step times [µs], controller, Result) of one run, or None when the law does not take
    the rule on this arm; ``deadline``: the step's [s] (then ``simulate`` warms the controller
    up before its first step; without one, at ``dt`` the controller is warmed up here, else it
    takes one step and is reset); ``dt``: the sample time (default the law's). The warm-up's
    own steps are not timed."""
    opts = {} if rule is None else {"adaptation": rule}
    if dt is not None:
        opts["dt"] = dt
    try:
        c = pa.make_controller(law, robot, **opts)
    except pa.ParameterError:  # bregman needs whole bodies as unknowns
        return None
    scen, _ = realistic_scenario(robot, scenario.split("+"), seed=0, T=T)
    ref = arm_reference(robot)
    q_d, dq_d, ddq_d = (a[0] for a in ref.sample(robot, np.zeros(1)))
    if deadline is not None:  # simulate warms it up itself, right before its first step
        c.deadline = deadline
    elif dt is not None:
        c.warm_up(q_d)
    else:
        c.step(0.0, q_d.copy(), dq_d.copy(), q_d, dq_d, ddq_d)  # warm-up
        c.reset()
    n = round(T / c.dt)
    times = np.zeros(n)
    step = c.step
    clock = time.perf_counter
    k = [0]
    warming = [False]
    warm = c.warm_up

    def warm_up(*args, **kw):  # its steps are the warm-up's, not the run's
        warming[0] = True
        try:
            return warm(*args, **kw)
        finally:
            warming[0] = False

    def timed(*args):
        if warming[0]:
            return step(*args)
        t0 = clock()
        try:
            return step(*args)
        finally:
            times[k[0]] = clock() - t0
            k[0] += 1

    c.step, c.warm_up = timed, warm_up
    res = simulate(c, ref, scenario=scen, T=T, record_signals=False)
    return times[: k[0]] * 1e6, c, res


def deadline_bench(a, robots, laws, T: float) -> None:
    """The arm's contract: every law × rule with and without ``a.deadline`` (see the module
    docstring); the table and the verdicts to ``a.out``."""
    dl, dt = a.deadline, a.dt
    rows, fails = [], {k: [] for k in ("p999", "over1ms", "misses", "tracking", "first", "free")}
    total = 0
    t_start = time.perf_counter()
    for rname in robots:
        robot = pa.load_robot(rname)
        pd_us, _, _ = timed_run("pd", robot, "pickup", None, T, None, dt)
        pd_over = int((pd_us > 1000).sum())
        for law in laws:
            adapts = "adaptation" in pa.LAWS[law].options
            for rule in (a.rules or RULES) if adapts else (None,):
                free = timed_run(law, robot, "pickup", rule, T, None, dt)
                if free is None:
                    continue
                us, c, res = timed_run(law, robot, "pickup", rule, T, dl, dt)
                d = c.diagnostics()
                n = us.size
                total += n
                med, p999 = np.percentile(us, [50, 99.9])
                over = int((us > 1000).sum())
                misses = int(d["deadline_misses"])
                rms, rms0 = res.metrics["rms_error"], free[2].metrics["rms_error"]
                ratio = rms / rms0 if rms0 > 0 else 1.0
                name = f"{rname} {law} {rule or '-'}"
                checks = {
                    "p999": p999 <= 1e6 * dl,
                    "over1ms": over <= pd_over + 1,
                    "misses": misses <= 0.02 * n,
                    "tracking": res.ok and abs(ratio - 1.0) <= 0.10,
                    "first": us[0] <= p999,
                }
                if not free[2].ok:  # the law fails on this arm without a deadline too
                    del checks["tracking"]
                    fails["free"].append(name)
                for k, ok in checks.items():
                    if not ok:
                        fails[k].append(name)
                rows.append(
                    [
                        rname,
                        law,
                        rule or "-",
                        res.status,
                        f"{med:.0f}",
                        f"{p999:.0f}",
                        f"{us.max():.0f}",
                        f"{us[0]:.0f}",
                        f"{over} ({pd_over})",
                        f"{misses} ({100 * misses / n:.2f} %)",
                        str(d.get("conic", "-")),
                        f"{rms0:.4g}",
                        f"{rms:.4g}",
                        f"{ratio:.3f}",
                        ("yes" if all(checks.values()) else "no")
                        if free[2].ok
                        else "– (fails without a deadline too)",
                    ]
                )
                print(" | ".join(rows[-1]), flush=True)
    header = [
        "robot",
        "law",
        "rule",
        "status",
        "median µs",
        "p99.9 µs",
        "max µs",
        "first µs",
        "> 1 ms (pd)",
        "deadline misses",
        "conic solves",
        "RMS free [rad]",
        "RMS deadline [rad]",
        "ratio",
        "all met",
    ]
    labels = {
        "p999": f"step p99.9 within the deadline ({1e6 * dl:.0f} µs)",
        "over1ms": "steps over 1 ms no more than the same arm's pd run's plus one",
        "misses": "deadline misses at most 2 % of the steps",
        "tracking": "RMS error within 10 % of the run without a deadline (and status ok)",
        "first": "the first step no slower than the run's p99.9",
    }
    verdicts = [f"Of {len(rows)} runs ({total} steps):", ""]
    if fails["free"]:
        verdicts += [
            f"- {len(fails['free'])} runs failed without a deadline too (the law on that arm, "
            "not the deadline; their tracking is not judged against that run): "
            + ", ".join(fails["free"])
            + ".",
        ]
    for k, label in labels.items():
        bad = fails[k]
        verdicts.append(
            f"- {label}: {'met by every run' if not bad else f'NOT met by {len(bad)}'}"
            + ("" if not bad else ": " + ", ".join(bad))
            + "."
        )
    intro = (
        f"Every `step` of a {T:g} s pickup at dt = {1e3 * dt:g} ms timed, each law with each "
        f"rule it accepts, the controller made with `deadline={dl:g}` (and warmed up by "
        "`simulate` right before its first step, as the arm runner does), beside the same run "
        "without a deadline (`RMS free`). A projection the "
        "deadline cuts short takes a closed-form point of the set (`deadline misses`, steps); a conic solve "
        "no step has time for is handed to the worker process and its answer taken by a later step "
        "(`conic solves` counts those taken). `> 1 ms (pd)`: the run's steps over 1 ms, and "
        "those of a `pd` run of the same arm in the same process, the machine's own outliers. "
        f"Written by `benchmarks/bench_realtime.py` in {time.perf_counter() - t_start:.0f} s."
    )
    write_page(
        a.out,
        "The step within the arm's deadline",
        intro,
        header,
        rows,
        verdicts,
        command="python benchmarks/" + " ".join(["bench_realtime.py", *sys.argv[1:]]),
    )
    print("\n".join(verdicts))
    print(f"written: {a.out}")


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
        "--deadline",
        type=float,
        default=None,
        help="measure the step with this deadline [s] against the run without (see above)",
    )
    ap.add_argument("--dt", type=float, default=None, help="the sample time [s] (--deadline: 1 ms)")
    a = ap.parse_args(argv)
    robots = a.robots or (("ur5", "panda_arm") if a.quick else ROBOTS)
    scenarios = a.scenarios or (("pickup",) if a.quick else SCENARIOS)
    T = a.T or (4.0 if a.quick else 10.0)
    laws = a.laws or [name for name, _, _ in pa.list_laws()]
    if a.deadline is not None:
        a.dt = a.dt or 1e-3
        if a.out == OUT:
            a.out = OUT_DEADLINE
        deadline_bench(a, robots, [x for x in laws if x != "pd"], T)
        return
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
                    out = timed_run(law, robot, scen, rule, T, None, a.dt)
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
        "steps whose projection ran out of its work budget and took a closed-form point of the set. "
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
