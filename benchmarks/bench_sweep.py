"""Runs per second of a 100-run sweep of 5 s runs on the reference arm: 1 and 2 worker
processes, and a Dask LocalCluster with 2 workers.

Run: python benchmarks/bench_sweep.py
"""

from __future__ import annotations

import tempfile
import time

from _timing import print_table

from pinadapt.study.sweep import sweep

BASE = {"law": "combined", "T": 5.0}
GRID = {
    "gains.Gamma_1": [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 0.75, 1.5, 3.0, 6.0],
    "payload_mass": [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0],
}


def timed(**kw) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        s = sweep(BASE, grid=GRID, out=tmp, progress=False, **kw)
        wall = time.perf_counter() - t0
    assert len(s.new_rows) == 100
    return wall


def main() -> None:
    rows = []
    one = timed(workers=1)
    rows.append(["process pool, 1 worker", f"{one:.1f}", f"{100 / one:.2f}", "1.00x"])
    two = timed(workers=2)
    rows.append(["process pool, 2 workers", f"{two:.1f}", f"{100 / two:.2f}", f"{one / two:.2f}x"])
    try:
        import distributed
    except ImportError:
        rows.append(["dask LocalCluster, 2 workers", "-", "-", "dask not installed"])
    else:
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            with distributed.Client(cluster) as client:
                dask = timed(executor=client.get_executor())
        rows.append(
            [
                "dask LocalCluster, 2 workers",
                f"{dask:.1f}",
                f"{100 / dask:.2f}",
                f"{one / dask:.2f}x ({(dask / two - 1) * 100:+.0f} % vs pool)",
            ]
        )
    print_table(["100 runs of 5 s", "wall s", "runs/s", "speed-up"], rows)


if __name__ == "__main__":
    main()
