"""Wall time of one 20 s §6 run (10 000 control steps) per law, and of the whole reproduction.

Run: python benchmarks/bench_sim.py
"""

from __future__ import annotations

import math
import tempfile
import time

from _timing import print_table

import pinadapt as pa
from pinadapt.experiments import EXTENSION, STUDY, reproduce
from pinadapt.sim import paper_scenario, simulate


def main() -> None:
    rows = []
    for law, _, _ in pa.list_laws():
        ctrl = pa.make_controller(law, "two-link")
        best = math.inf
        for _ in range(3):
            ctrl.reset()
            t0 = time.perf_counter()
            r = simulate(ctrl, scenario=paper_scenario("ideal"), T=20.0, q0=(-math.pi / 2, 0.57))
            best = min(best, time.perf_counter() - t0)
        rows.append([law, r.status, str(r.t.size), f"{best:.3f}"])
    print_table(["law", "status", "steps", "20 s run, wall s (best of 3)"], rows)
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
    n, m = len(STUDY), len(STUDY) + len(EXTENSION)
    print_table(
        ["whole study (2 processes)", "runs", "wall s"],
        [
            ["paper's runs only (--no-extension)", str(n), f"{paper:.1f}"],
            ["with the extension, runs only", str(m), f"{runs:.1f}"],
            ["with results, figures, report", str(m), f"{full:.1f}"],
        ],
    )


if __name__ == "__main__":
    main()
