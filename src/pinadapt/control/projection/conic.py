"""The conic fallback: one body's projection (or a whole set's) as a conic problem for Clarabel, a
box and a 4×4 PSD cone per body in svec form, solved within the step's work; the face its
answer sits on is returned so that a face solve can make it exact.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dsyevd

from pinadapt.control.projection.work import (
    CONIC_MAX_ITER,
    CONIC_MIN_ITER,
    COST,
    R10,
    ConicClock,
    Work,
)
from pinadapt.model.physical import PSEUDO_INV, PSEUDO_MAP

_body_conic_cache: dict[bytes, Conic] = {}


_warmed = [False]


def warm_conic() -> None:
    """One small conic solve per process (a unit box and one body), so that none of a run's
    steps pays the solver's first-call cost."""
    if _warmed[0]:
        return
    _warmed[0] = True
    off = np.zeros(10)
    y = PSEUDO_INV.dot(np.diag([1.0, 1.0, 1.0, -0.5]).ravel())
    Conic(np.ones(10), np.full(10, -2.0), np.full(10, 2.0), [(R10, off)]).solve(y, Work())


def body_conic(S, lo, hi, off, tight: bool = False) -> Conic:
    key = S.tobytes() + lo.tobytes() + hi.tobytes() + off.tobytes() + bytes([tight])
    c = _body_conic_cache.get(key)
    if c is None:
        if len(_body_conic_cache) > 64:
            _body_conic_cache.clear()
        c = _body_conic_cache[key] = Conic(S, lo, hi, [(R10, off)], tol=1e-9 if tight else 1e-7)
    return c


# ---------------------------------------------------------------------------- the conic solve
def _svec_map() -> tuple[np.ndarray, np.ndarray]:
    """(T, T⁺): svec(X) = T vec(X) for a symmetric 4×4 X in Clarabel's PSD-triangle order (the
    upper triangle column by column, off-diagonal entries times √2), and vec(X) = T⁺ svec."""
    T = np.zeros((10, 16))
    r = 0
    for j in range(4):
        for i in range(j + 1):
            if i == j:
                T[r, 4 * i + j] = 1.0
            else:
                T[r, 4 * i + j] = T[r, 4 * j + i] = math.sqrt(0.5)
            r += 1
    return T, np.linalg.pinv(T)


_SVEC, SVEC_INV = _svec_map()
SV = _SVEC @ PSEUDO_MAP  # svec P(π) = SV π


class Conic:
    """The projection as a conic problem for Clarabel (Goulart & Chen, 2024), in the variable
    z = Lᵀ (x − y) with S = L Lᵀ, so that the objective is ½ ‖z‖² whatever the metric's
    conditioning: min ½ zᵀz s.t. lo − y ≤ L⁻ᵀ z ≤ hi − y (finite bounds only) and
    svec P(y + L⁻ᵀ z − f_b) in the PSD cone for every body. The constraint matrix depends on
    S and the set only, so one solver is built per metric and updated with y (its b); its
    iterations are capped by the step's work."""

    def __init__(self, S, lo, hi, lmis, identify: bool = True, tol: float = 1e-7) -> None:
        import clarabel
        import scipy.sparse as sp

        self.identify = identify
        # to identify the face (made exact by a face solve) 1e-7 is enough: on the recorded
        # projections of tests/data it found every face in 9–12 iterations (14 at 1e-9)
        self.tol = tol if identify else 1e-9
        self.lo, self.hi = lo, hi
        self.lmis = lmis
        n = lo.size
        if S.ndim == 1:
            Ri = np.diag(1.0 / np.sqrt(S))
        else:
            L = np.linalg.cholesky(S)
            Ri = scipy.linalg.solve_triangular(L, np.eye(n), lower=True).T  # L⁻ᵀ
        self.Ri = Ri
        self.fl, self.fh = np.flatnonzero(np.isfinite(lo)), np.flatnonzero(np.isfinite(hi))
        self.nb = self.fl.size + self.fh.size
        rows = [-Ri[self.fl], Ri[self.fh]] + [-SV.dot(Ri[idx]) for idx, _ in lmis]
        self.A = sp.csc_matrix(np.vstack(rows))
        self.P = sp.identity(n, format="csc")
        self.q = np.zeros(n)
        self.cones = ([clarabel.NonnegativeConeT(self.nb)] if self.nb else []) + [
            clarabel.PSDTriangleConeT(4) for _ in lmis
        ]
        self._clarabel = clarabel
        self._solvers: dict[int, list] = {}
        # b is affine in y: [y_fl − lo_fl; hi_fh − y_fh; svec P(y_b − f_b) per body] = B y + c
        eye = np.eye(n)
        B = [eye[self.fl], -eye[self.fh]]
        c = [-lo[self.fl], hi[self.fh]]
        for idx, off in lmis:
            rows = np.zeros((SV.shape[0], n))
            rows[:, idx] = SV
            B.append(rows)
            c.append(-SV.dot(off))
        self._B, self._c = np.vstack(B), np.concatenate(c)

    def _b(self, y, out=None):
        """The solver's b for y (into ``out`` when given)."""
        out = self._B.dot(y, out=out)
        out += self._c
        return out

    def _solver(self, b, iters: int, seconds: float):
        """A Clarabel solver for this problem with ``b``, one per iteration limit, made once and
        reused (a data update, and a settings update for a wall-clock limit, cost about a
        microsecond each; a new solver costs its set-up)."""
        entry = self._solvers.get(iters)
        if entry is None:
            cl = self._clarabel
            st = cl.DefaultSettings()
            st.verbose = False
            st.presolve_enable = False
            st.equilibrate_enable = False
            st.iterative_refinement_enable = False
            st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = self.tol
            st.max_iter = iters
            st.time_limit = seconds
            entry = self._solvers[iters] = [
                cl.DefaultSolver(self.P, self.q, self.A, b, self.cones, st),
                st,
            ]
            return entry[0]
        solver, st = entry
        solver.update(b=b)
        if seconds != st.time_limit:
            st.time_limit = seconds
            solver.update(settings=st)
        return solver

    def solve(self, y, work: Work):
        """(x, (rank, held at lo, held at hi)) — the face its multipliers show — for one body
        (``identify``); x alone otherwise; None when the work does not allow a solve to its
        tolerance, or the solver stops short of it."""
        left = work.left - COST["conic_setup"]
        iters = int(min(CONIC_MAX_ITER, left // COST["conic_iteration"]))
        if iters < CONIC_MIN_ITER:
            return None
        secs = work.seconds_left()
        if secs <= 0.0:
            return None
        t0 = time.perf_counter()
        try:
            sol = self._solver(self._b(y), iters, secs).solve()
        except (ValueError, RuntimeError, ArithmeticError):
            return None
        work.left -= COST["conic_setup"] + COST["conic_iteration"] * sol.iterations
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            if work.seconds_left() <= 0.0:  # the deadline stopped it
                ConicClock.stopped(time.perf_counter() - t0)
            return None
        ConicClock.record(time.perf_counter() - t0)
        return self.answer(y, sol)

    def answer(self, y, sol, identify: bool | None = None):
        """What :meth:`solve` returns, from Clarabel's solution ``sol`` for ``y`` (``identify``:
        this once, other than the solver's own setting)."""
        x = y + self.Ri.dot(np.asarray(sol.x))
        if not np.isfinite(x).all():
            return None
        if not (self.identify if identify is None else identify):
            return x
        return x, self.face(sol)

    def face(self, sol):
        """The face Clarabel's solution ``sol`` shows: (rank, held at lo, held at hi) — the
        bounds whose multiplier exceeds their slack, and the eigenvalues of the cone's
        multiplier that exceed those of its slack (complementary at the solution)."""
        z, s = np.asarray(sol.z), np.asarray(sol.s)
        act = z[: self.nb] > s[: self.nb]
        hold_lo, hold_hi = np.zeros(10, dtype=bool), np.zeros(10, dtype=bool)
        hold_lo[self.fl] = act[: self.fl.size]
        hold_hi[self.fh] = act[self.fl.size :]
        wz = dsyevd(SVEC_INV.dot(z[self.nb :]).reshape(4, 4), compute_v=0, lower=1)[0]
        ws = dsyevd(SVEC_INV.dot(s[self.nb :]).reshape(4, 4), compute_v=0, lower=1)[0]
        rank = int((wz[::-1] > ws).sum())  # Z's large eigenvalues pair with S's small ones
        return min(max(rank, 0), 3), hold_lo, hold_hi
