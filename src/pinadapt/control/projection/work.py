"""What a projection may spend and what it did: the work units of each solver iteration, the
step's budget (work units and an optional wall-clock deadline), the shares of it the face and
conic solves get, and the counts a rule reports in its diagnostics.
"""

from __future__ import annotations

import math
import time

import numpy as np

R10 = np.arange(10)


class ProjectionStats:
    """What the projections of one rule did since its reset (see
    :meth:`pinadapt.Controller.diagnostics`): ``projections`` that bound (y outside C),
    how each body was solved — ``clipped`` (only bounds bind: the clip to them, exact in a
    diagonal metric), ``kept_face`` (one solve on the face of its last projection),
    ``face`` (the face search), ``conic`` (the conic solver, its face then made exact by one
    face solve: ``polished``; else its own answer moved into C) — and ``budget_misses``: a
    body or a whole projection that ran out of work and took its fallback point of C."""

    __slots__ = (
        "budget_misses",
        "clipped",
        "conic",
        "face",
        "kept_face",
        "polished",
        "projections",
    )

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.projections = 0
        self.clipped = 0
        self.kept_face = 0
        self.face = 0
        self.conic = 0
        self.polished = 0
        self.budget_misses = 0

    def to_dict(self) -> dict:
        return {k: int(getattr(self, k)) for k in self.__slots__}


class Work:
    """The work a step may still spend on projections, in units of about one face-solve
    iteration (a few microseconds; see :data:`COST`), and an optional wall-clock deadline
    (``time.perf_counter()`` seconds; ``span``: the time from the step's start to it).
    :meth:`spend` is True once either is exhausted."""

    __slots__ = ("deadline", "left", "span")

    def __init__(
        self, units: float = math.inf, deadline: float | None = None, span: float = math.inf
    ) -> None:
        self.left = units
        self.deadline = deadline
        self.span = span

    def spend(self, units: float) -> bool:
        self.left -= units
        if self.left < 0.0:
            return True
        d = self.deadline
        return d is not None and time.perf_counter() > d

    def seconds_left(self) -> float:
        d = self.deadline
        return math.inf if d is None else d - time.perf_counter()


#: the work units each solver iteration costs (``benchmarks/bench_realtime.py`` measures a
#: unit's time on the machine at hand): an active-set step of the face
#: solves, a rank-one Newton step, a low-rank Newton step (free, and with bounds held), a
#: (V, Ω) Gauss–Newton step (each extra backtracking evaluation more), the conic solver's
#: set-up and each of its iterations
COST = {
    "active_set": 1.0,
    "newton": 1.0,
    "lowrank": 2.0,
    "lowrank_held": 3.0,
    "gauss_newton": 4.0,
    "backtrack": 2.0,
    "conic_setup": 3.0,
    "conic_iteration": 2.0,
}


#: the conic solver's iterations: at most, and at least for a solve to be started (it needs
#: 9–12 to identify the face, 11–14 to a tolerance of 1e-9 on the recorded projections of
#: ``tests/data``)
CONIC_MAX_ITER = 20


CONIC_MIN_ITER = 12


CONIC_NEED = COST["conic_setup"] + CONIC_MIN_ITER * COST["conic_iteration"]


#: the work the face solves of one projection may use before the conic solve takes over: a
#: solve on the kept face with a bound held and the carrying body's consistency binding (UR10's
#: wrist at 2 ms: 12–18 units) is cheaper than the conic solve and its polish
FACE_SHARE = 18.0


#: the work kept for the face solves that make a conic answer exact
POLISH_SHARE = 12.0


#: the most worker answers between two probes of a body (with a deadline, a projection that
#: takes no answer and has the whole step for its face solves; see ``convex._next_probe``)
PROBE_EVERY_MAX = 64


#: the share of a step's deadline kept for what follows its projections (the rest of the
#: step, and the overshoot of a solver iteration that started just before the limit)
DEADLINE_RESERVE = 0.4


class ConicClock:
    """What a conic solve takes on this machine: the slowest of the recent ones (a maximum
    that decays by ``DECAY`` per solve), or ``SHORT`` times the time one had when the deadline
    stopped it, so that a step with a deadline starts one only when the time left to it is
    enough."""

    DECAY = 0.98
    #: a solve the deadline stopped needed more than it had: the clock takes this many times
    #: that (the same time again would stop it again)
    SHORT = 1.5
    seconds = 0.0

    @classmethod
    def record(cls, seconds: float) -> None:
        cls.seconds = max(cls.DECAY * cls.seconds, seconds)

    @classmethod
    def stopped(cls, seconds: float) -> None:
        """A solve that the deadline stopped after ``seconds``."""
        cls.record(cls.SHORT * seconds)


class PolishClock(ConicClock):
    """What the face solve that makes a conic answer exact takes on this machine, at least:
    the slowest recent one that finished, or ``SHORT`` times the time one had when the
    deadline stopped it (decaying as :class:`ConicClock`'s, and by ``IDLE_DECAY`` at each
    answer taken without one), so that a step whose time left is shorter takes the answer as
    it is rather than start a face solve it cannot finish."""

    #: the clock's decay at each answer taken without a face solve: slow, so that a face solve
    #: the deadline stopped is tried again only after hundreds of answers (a stopped one costs
    #: its step the time it ran), and a slow outlier does not keep them out for good
    IDLE_DECAY = 0.9995
    seconds = 0.0

    @classmethod
    def idle(cls) -> None:
        """An answer taken as it is, without a face solve."""
        cls.seconds *= cls.IDLE_DECAY
