"""Wall time of the full default ``pinadapt bench`` on UR5 (every law × every scenario × 3 seeds
× 10 s, 2 worker processes): the time and the runs per second (target: under 5 minutes).

Run: python benchmarks/bench_realism.py [ROBOT]
"""

from __future__ import annotations

import sys
import tempfile
import time

from _timing import print_table

from pinadapt.study.bench import bench


def main() -> None:
    robot = sys.argv[1] if len(sys.argv) > 1 else "ur5"
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = bench(robot, out=tmp, progress=False)
        wall = time.perf_counter() - t0
    n = len(result.rows)
    diverged = sum(r["status"] == "diverged" for r in result.rows)
    print_table(
        ["robot", "runs", "diverged", "wall s", "runs/s"],
        [[robot, str(n), str(diverged), f"{wall:.1f}", f"{n / wall:.2f}"]],
    )
    print(f"\nfull default bench under 5 minutes: {'met' if wall < 300 else 'NOT met'}")


if __name__ == "__main__":
    main()
