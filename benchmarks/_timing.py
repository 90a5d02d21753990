"""Shared timing helper for the benchmark scripts (plain perf_counter loops, best of repeats).

A script that imports it times on one BLAS thread, as the arm runner and ``simulate`` step
(:func:`pinadapt.one_blas_thread`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from pinadapt.control.threads import one_blas_thread_for_good

one_blas_thread_for_good()


def per_call_us(fn: Callable[[], object], *, number: int = 2000, repeat: int = 7) -> float:
    """Best-of-``repeat`` mean time of one call of ``fn`` in microseconds."""
    fn()  # warm up
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best * 1e6


def print_table(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
    line = " | ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))
    print(line)
    print("-|-".join("-" * w for w in widths))
    for r in rows:
        print(" | ".join(str(x).ljust(w) for x, w in zip(r, widths, strict=True)))


def replay_us(controller, states, *, repeat: int = 5) -> float:
    """Best-of-``repeat`` time of one ``controller.step`` in µs, replaying recorded
    ``states`` (t, q, q̇, q_d, q̇_d, q̈_d) into the reset controller."""
    best = float("inf")
    for _ in range(repeat):
        controller.reset()
        t0 = time.perf_counter()
        for s in states:
            controller.step(*s)
        best = min(best, (time.perf_counter() - t0) / len(states))
    return best * 1e6


def replay_each_us(controller, states, *, repeat: int = 5):
    """The time of each ``controller.step`` of a replay (as :func:`replay_us`) in µs, the
    smallest over ``repeat`` replays sample by sample (a step's own cost, without the
    machine's interruptions), as a NumPy array."""
    import numpy as np

    best = np.full(len(states), np.inf)
    clock = time.perf_counter
    for _ in range(repeat):
        controller.reset()
        each = np.empty(len(states))
        for k, s in enumerate(states):
            t0 = clock()
            controller.step(*s)
            each[k] = clock() - t0
        np.minimum(best, each, out=best)
    return best * 1e6


def record_states(controller, robot, q0, ref, n: int) -> list[tuple]:
    """``n`` closed-loop samples of ``controller`` on ``robot`` (semi-implicit Euler, 4 substeps
    per sample) from q0 at rest, tracking ``ref(t) -> (q_d, q̇_d, q̈_d)``: the states a
    benchmark replays."""
    import numpy as np
    import pinocchio as pin

    m, d = robot.model, robot.model.createData()
    q, dq = np.array(q0, dtype=float), np.zeros(robot.nv)
    states = []
    for k in range(n):
        t = k * controller.dt
        q_d, dq_d, ddq_d = ref(t)
        states.append((t, q.copy(), dq.copy(), q_d, dq_d, ddq_d))
        tau = controller.step(t, q, dq, q_d, dq_d, ddq_d)
        for _ in range(4):
            dq = dq + 0.25 * controller.dt * pin.aba(m, d, q, dq, tau)
            q = pin.integrate(m, q, 0.25 * controller.dt * dq)
    return states
