"""Running many independent jobs through a ``concurrent.futures.Executor`` with a progress bar.

Used by :func:`pinadapt.study.sweep` and ``pinadapt reproduce``: a process pool by default (all
cores), or any Executor — e.g. Dask's ``distributed.Client(...).get_executor()`` for a cluster.
No scheduler of its own: results are handed to ``on_result`` in the order they finish.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

from tqdm import tqdm

__all__ = ["default_workers", "run_all"]


def _one_blas_thread() -> None:
    """Worker initializer: one BLAS thread per worker process. With a pool of processes on all
    cores, multi-threaded BLAS in each worker oversubscribes the cores. Dask's workers do the
    same."""
    from pinadapt.control.threads import one_blas_thread_for_good

    one_blas_thread_for_good()


def default_workers() -> int:
    return (
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    )


def run_all(
    fn: Callable[..., Any],
    jobs: Iterable[tuple],
    on_result: Callable[[Any], str | None],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    desc: str = "runs",
    progress: bool = True,
) -> None:
    """Submit ``fn(*job)`` for every job and call ``on_result(value)`` as each finishes.

    ``on_result`` returns a status word ("ok", "failed", "diverged" …) that the progress bar
    counts. ``fn`` should catch its own errors and return them as values, so that one failing
    job never stops the others.
    """
    jobs = list(jobs)
    if not jobs:
        return
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(
            max_workers=min(workers or default_workers(), len(jobs)), initializer=_one_blas_thread
        )
    counts: dict[str, int] = {}
    try:
        futures = [executor.submit(fn, *job) for job in jobs]
        with tqdm(total=len(futures), desc=desc, unit="run", disable=not progress) as bar:
            for fut in as_completed(futures):
                status = on_result(fut.result()) or "ok"
                counts[status] = counts.get(status, 0) + 1
                bar.update(1)
                # each outcome by its own word: a diverged run is not a failed one
                bar.set_postfix(
                    {"ok": counts.get("ok", 0)}
                    | {k: v for k, v in sorted(counts.items()) if k != "ok"}
                    | {"remaining": len(futures) - bar.n}
                )
    finally:
        if own:
            executor.shutdown(cancel_futures=True)
