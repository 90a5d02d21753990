"""Wall time of one 20 s §6 run (10 000 control steps) per law on both engines (Pinocchio and,
when installed, MuJoCo), and of the whole reproduction.

Run: python benchmarks/bench_sim.py
"""

from __future__ import annotations

import math
import tempfile
import time

from _timing import print_table

import pinadapt as pa
from pinadapt.experiments import reproduce
from pinadapt.sim import paper_scenario, simulate


def main() -> None:
    try:
        import mujoco  # noqa: F401

        engines = ("pinocchio", "mujoco")
    except ImportError:
        engines = ("pinocchio",)
    rows = []
    ratios = []
    for law, _, _ in pa.list_laws():
        ctrl = pa.make_controller(law, "two-link")
        times = {}
        for engine in engines:
            best = math.inf
            for _ in range(3):
                ctrl.reset()
                t0 = time.perf_counter()
                r = simulate(
                    ctrl,
                    scenario=paper_scenario("ideal"),
                    T=20.0,
                    q0=(-math.pi / 2, 0.57),
                    engine=engine,
                )
                best = min(best, time.perf_counter() - t0)
            times[engine] = best
        row = [law, r.status, str(r.t.size), f"{times['pinocchio']:.3f}"]
        if "mujoco" in times:
            ratios.append(times["mujoco"] / times["pinocchio"])
            row.append(f"{times['mujoco']:.3f} ({ratios[-1]:.2f}x)")
        rows.append(row)
    header = ["law", "status", "steps", "pinocchio engine, s (best of 3)"]
    print_table(header + (["mujoco engine, s"] if len(engines) > 1 else []), rows)
    if ratios:
        worst = max(ratios)
        print(
            f"\nMuJoCo engine / Pinocchio engine: {min(ratios):.2f}x to {worst:.2f}x "
            f"(target <= 1.5x): {'met' if worst <= 1.5 else 'NOT met'}"
        )
    print()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        reproduce(None, T=20.0, progress=False, extension=False)
        paper = time.perf_counter() - t0
        t0 = time.perf_counter()
        reproduce(None, T=20.0, progress=False)
        runs = time.perf_counter() - t0
        t0 = time.perf_counter()
        reproduce(tmp, T=20.0, progress=False)
        full = time.perf_counter() - t0
    from pinadapt.experiments.runner import select

    n, m = len(select(None, False)), len(select(None, True))
    print_table(
        ["whole study (2 processes; figures' runs, ideal twins, probes)", "runs", "wall s"],
        [
            ["paper's runs only (--no-extension)", str(n), f"{paper:.1f}"],
            ["with the extension, runs only", str(m), f"{runs:.1f}"],
            ["with results, figures, report", str(m), f"{full:.1f}"],
        ],
    )
    print(f"\nthe whole study under 60 s: {'met' if full < 60 else 'NOT met'}")


if __name__ == "__main__":
    main()
