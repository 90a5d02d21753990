"""A reference fed by another thread: a planner, a teleoperation device, a topic."""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from pinadapt.errors import ParameterError

__all__ = ["LiveReference"]


class LiveReference:
    """The newest desired (q_d, q̇_d, q̈_d) that another thread :meth:`put`; the arm runner
    takes it each cycle and stops the run when it is older than its ``stale_after``. Until the
    first :meth:`put` it holds the posture the run started from, at rest (stamped when the run
    starts)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._stamp = math.inf
        self._q = self._dq = self._ddq = None
        self._out = None

    def start(self, q0: np.ndarray, nv: int) -> None:
        """Called by the runner before its first cycle."""
        with self._lock:
            self._q, self._dq, self._ddq = q0.copy(), np.zeros(nv), np.zeros(nv)
            self._out = (q0.copy(), np.zeros(nv), np.zeros(nv))
            self._stamp = time.perf_counter()

    def put(self, q_d, dq_d=None, ddq_d=None) -> None:
        """The newest desired posture [rad], velocity [rad/s] and acceleration [rad/s²]
        (zero when not given)."""
        if self._q is None:
            raise ParameterError("a live reference takes samples once its run has started")
        q_d = np.asarray(q_d, dtype=float)
        if q_d.shape != self._q.shape or not np.isfinite(q_d).all():
            raise ParameterError(
                f"a live reference sample must be {self._q.size} finite values, got {q_d!r}"
            )
        with self._lock:
            self._q[:] = q_d
            self._dq[:] = 0.0 if dq_d is None else dq_d
            self._ddq[:] = 0.0 if ddq_d is None else ddq_d
            self._stamp = time.perf_counter()

    def age(self) -> float:
        """Seconds since the newest sample."""
        return time.perf_counter() - self._stamp

    def sample(self, t: float):
        """The newest sample, copied into arrays the runner reuses."""
        q, dq, ddq = self._out
        with self._lock:
            q[:] = self._q
            dq[:] = self._dq
            ddq[:] = self._ddq
        return q, dq, ddq
