"""One BLAS thread while a control loop runs.

NumPy's and SciPy's OpenBLAS start as many threads as the machine has cores, and hand even a
4 × 4 triangular solve to them. On an idle machine that costs a few microseconds; on a busy one
(an arm's server, a second loop, a bench on the other cores) the calling thread waits for
threads that are not scheduled, and the same solve took 8 ms instead of 18 µs on a 2-core
machine. A control step is a chain of such small calls, so its slowest steps came from there.

:func:`one_blas_thread` limits every BLAS library loaded in the process to one thread for the
``with`` block and restores what was there after it (``threadpoolctl``). :func:`pinadapt.arm.run`
and :func:`pinadapt.sim.simulate` run their loops inside it; a user's own real-time loop
should too::

    with pinadapt.one_blas_thread():
        while running:
            tau = ctrl.step(t, q, dq, q_d, dq_d, ddq_d)

The conic worker process of a deadline (:mod:`pinadapt.control.projection.worker`) sets one
thread for itself. Setting ``OPENBLAS_NUM_THREADS=1`` before Python starts does the same for a
whole process.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["blas_threads", "one_blas_thread", "one_blas_thread_for_good"]


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Every BLAS library of the process on one thread inside the block (see the module doc)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


def one_blas_thread_for_good() -> None:
    """Every BLAS library of this process on one thread from now on: for a process that only
    serves (the conic worker, a sweep's worker, a benchmark), where a block has no end."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


def blas_threads() -> int:
    """The most threads any loaded BLAS library will use now (1 inside :func:`one_blas_thread`)."""
    from threadpoolctl import threadpool_info

    found = [int(i.get("num_threads", 1)) for i in threadpool_info() if i.get("user_api") == "blas"]
    return max(found, default=1)
