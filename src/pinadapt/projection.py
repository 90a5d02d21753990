"""The set a bounded adaptation rule keeps Θ̂ in, and the exact projection onto it.

:class:`ConvexSet` is C = {x : θ_min ≤ x ≤ θ_max, P(x_b − f_b) ⪰ 0 for every whole unknown body
b}, with P the 4×4 pseudo-inertia of :mod:`pinadapt.physical` and f_b a floor body (the margin
ε π_nom). :meth:`ConvexSet.project` is the projection exact in a given metric S (the law's
K⁻¹: what keeps V̇_a at most its unprojected value). The solvers are tried from the cheapest:
clipping, the face solves on the 4×4 eigenproblem (faces of rank one to three, an active set on
the box, each body's kept face), and the conic solver Clarabel, whose answer one more face
solve makes exact — each within the step's work (:class:`Work`). Each result is checked on
exit; the docs' "The control step in a real-time loop" explains it, their benchmark pages give
the measured costs, ``docs/development-log.md`` how the solvers came about.
:mod:`pinadapt.adaptation` holds the rules that call it.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.linalg.lapack import dposv as _dposv
from scipy.linalg.lapack import dpotrf, dsyevd

from .errors import ParameterError
from .physical import PSEUDO_INV, PSEUDO_MAP

__all__ = ["COST", "ConvexSet", "ProjectionStats", "Work"]


# ---------------------------------------------------------------------------- the convex set
class ConvexSet:
    """C = {x : lo ≤ x ≤ hi, P(x[idx_b] − f_b) ⪰ 0 for every body b in ``bodies``}.

    ``lo``/``hi`` may hold ±inf; ``bodies`` is a list of (name, idx, f) with idx the ten
    positions in x of the body's columns in Pinocchio's order and f ten parameters of a floor
    body (P(x_b) ⪰ P(f): zeros for plain consistency, ε π_nom for a margin).
    """

    def __init__(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        bodies: list[tuple[str, np.ndarray, float]] = (),  # type: ignore[assignment]
        names: tuple[str, ...] = (),
    ) -> None:
        self.lo = np.asarray(lo, dtype=float).copy()
        self.hi = np.asarray(hi, dtype=float).copy()
        self.p = self.lo.size
        self.names = tuple(names) or tuple(f"theta[{k}]" for k in range(self.p))
        self.bodies = [
            (n, np.asarray(i, dtype=int), np.broadcast_to(np.asarray(f, dtype=float), (10,)).copy())
            for n, i, f in bodies
        ]
        self._has_lo = bool(np.isfinite(self.lo).any())
        self._has_hi = bool(np.isfinite(self.hi).any())
        self._has_box = self._has_lo or self._has_hi
        # hot path: each body's P(π − f) as one product (a contiguous index range is a view)
        self._lmi = []
        for name, idx, off in self.bodies:
            sl = (
                slice(int(idx[0]), int(idx[0]) + 10)
                if np.array_equal(idx, np.arange(idx[0], idx[0] + 10))
                else idx
            )
            self._lmi.append((name, sl, off))
        in_body = np.zeros(self.p, dtype=bool)
        for _, idx, _ in self.bodies:
            in_body[idx] = True
        self._free = np.flatnonzero(~in_body)
        # per caller (``slot``) and body, the face the last projection found (rank, held
        # bounds): tried first
        self._memo: dict[int, list[dict]] = {}
        self._conic_cache: dict[tuple, _Conic] = {}
        self.stats = ProjectionStats()

    def forget(self) -> None:
        """Drop the faces kept from earlier projections and clear :attr:`stats` (a
        controller's reset calls it, so that a reset run repeats the first one to the last
        bit)."""
        self._memo.clear()
        self.stats.clear()

    def prepare(self, S: np.ndarray) -> None:
        """Build the conic solvers' data for the metric S ahead of the first projection that
        needs one, and run the conic solver once in this process (its first solve costs tens
        of milliseconds of loading): what a real-time loop's first binding step would pay."""
        if S.ndim == 1:
            for _, idx, off in self.bodies:
                for tight in (False, True):
                    _body_conic(S[idx], self.lo[idx], self.hi[idx], off, tight)
        elif self.bodies:
            self._conic_full(S)
        _warm_conic()

    # ------------------------------------------------------------------ membership
    def contains(self, x: np.ndarray) -> bool:
        """x ∈ C (the box inclusive, the LMIs by a Cholesky factor of P(x_b − f_b))."""
        if self._has_box and not ((x >= self.lo) & (x <= self.hi)).all():  # NaN: outside
            return False
        for _, sl, off in self._lmi:
            if dpotrf(PSEUDO_MAP.dot(x[sl] - off).reshape(4, 4), lower=1, clean=0)[1]:
                return False
        return True

    def membership(self, x: np.ndarray):
        """None when x ∈ C (as :meth:`contains`), else what :meth:`project` needs to know of
        x: (x in the box, for each body whether P(x_b − f_b) has no Cholesky factor), so that a
        rule's projection does not repeat the test."""
        in_box = not self._has_box or bool(((x >= self.lo) & (x <= self.hi)).all())
        bad = [
            bool(dpotrf(PSEUDO_MAP.dot(x[sl] - off).reshape(4, 4), lower=1, clean=0)[1])
            for _, sl, off in self._lmi
        ]
        if in_box and not any(bad):
            return None
        return in_box, bad

    def slack(self, x: np.ndarray) -> float:
        """The smallest slack of x: min over bounds of the distance to them, and over bodies of
        λ_min(P) − ε (≥ 0 inside C, up to rounding)."""
        x = np.asarray(x, dtype=float)
        s = [math.inf]
        if self._has_lo:
            s.append(float((x - self.lo).min()))
        if self._has_hi:
            s.append(float((self.hi - x).min()))
        for _, sl, off in self._lmi:
            s.append(float(np.linalg.eigvalsh((PSEUDO_MAP @ (x[sl] - off)).reshape(4, 4))[0]))
        return min(s)

    def violations(self, x: np.ndarray) -> list[str]:
        """What x violates, in words (for error messages)."""
        x = np.asarray(x, dtype=float)
        out = []
        for k in np.flatnonzero(x < self.lo):
            out.append(f"{self.names[k]} = {x[k]:.6g} < theta_min = {self.lo[k]:.6g}")
        for k in np.flatnonzero(x > self.hi):
            out.append(f"{self.names[k]} = {x[k]:.6g} > theta_max = {self.hi[k]:.6g}")
        for name, sl, off in self._lmi:
            lam = float(np.linalg.eigvalsh((PSEUDO_MAP @ (x[sl] - off)).reshape(4, 4))[0])
            if lam < 0:
                lam0 = float(np.linalg.eigvalsh((PSEUDO_MAP @ x[sl]).reshape(4, 4))[0])
                out.append(
                    f"body {name!r}: P(pi) - P(floor) has smallest eigenvalue {lam:.4g} < 0 "
                    f"(P(pi) itself {lam0:.4g}): not physically consistent with the margin "
                    "epsilon"
                )
        return out

    def strictly_inside(self, x: np.ndarray) -> bool:
        return self.slack(x) > 0.0

    def retract(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """x + t ⊙ d with x in C and each t as large as C allows in [0, 1]: one t per
        coordinate outside any body (a clip to its bounds), one per body (its bounds and
        P(x_b + t d_b − f_b) ⪰ 0: t ≤ −1/λ_min(L⁻¹ P(d_b) L⁻ᵀ), L the Cholesky factor of
        P(x_b − f_b)). Exact, no iteration, and every component of d keeps its sign: the
        combined law's switching term −F2 Θ_s scaled this way still opposes the sliding
        variable, which a projection (a rotation of the step) would not guarantee."""
        y = x + d
        if self.contains(y):
            return y
        out = np.minimum(np.maximum(y, self.lo), self.hi)  # the free coordinates: clipped
        for _, sl, off in self._lmi:
            xb, db = x[sl], d[sl]
            t = 1.0
            lo, hi = self.lo[sl], self.hi[sl]
            with np.errstate(divide="ignore", invalid="ignore"):
                up = np.where(db > 0.0, (hi - xb) / db, np.inf)
                dn = np.where(db < 0.0, (lo - xb) / db, np.inf)
            t = min(t, float(up.min()), float(dn.min()))
            L, info = dpotrf(PSEUDO_MAP.dot(xb - off).reshape(4, 4), lower=1, clean=1)
            if info != 0:
                t = 0.0  # x on the cone's face (to rounding): no room along d
            else:
                Li = scipy.linalg.solve_triangular(L, _I4, lower=True)
                B = Li.dot(PSEUDO_MAP.dot(db).reshape(4, 4)).dot(Li.T)
                mu = float(dsyevd(B, compute_v=0, lower=1)[0][0])
                if mu < 0.0:
                    t = min(t, -(1.0 - 1e-9) / mu)  # just inside the cone's face
            out[sl] = xb + max(t, 0.0) * db
        return out

    # ------------------------------------------------------------------ projection
    def project(
        self,
        y: np.ndarray,
        S: np.ndarray,
        inside,
        slot: int = 0,
        member=None,
        *,
        fallback: np.ndarray | None = None,
        work: Work | None = None,
    ) -> np.ndarray:
        """argmin over x in C of ½ (x − y)ᵀ S (x − y): the projection exact in the S-metric.

        ``S`` is symmetric positive definite (a matrix, or the diagonal of a diagonal one);
        ``inside`` a point strictly inside C, or a function that returns one (called only when
        the conic solve's answer must be moved into C); ``slot``: which of a law's projections
        this is (the combined law projects Θ_d and Θ̂_c each sample: each keeps its own
        faces); ``member``: :meth:`membership` of y when the caller has it; ``fallback``: a
        point of C returned (per body, in a diagonal metric) when ``work`` runs out before the
        projection is found; ``work``: the :class:`Work` left to the step (default unlimited).

        With a diagonal S the problem splits: coordinates outside any body are clipped (exact),
        each body is solved alone, first by the face solves (exact to rounding; see
        :func:`_face_project`), and what they do not solve within their share of the work by
        the conic solver (:class:`_Conic`), whose answer identifies the face that one more face
        solve makes exact. A metric that is not diagonal couples the bodies: one conic solve.
        What was used is counted in :attr:`stats`.
        """
        y = np.asarray(y, dtype=float)
        work = _Work() if work is None else work
        stats = self.stats
        if S.ndim == 1:
            x = y.copy()
            f = self._free
            if f.size:
                x[f] = np.minimum(np.maximum(y[f], self.lo[f]), self.hi[f])
            if not self.bodies:
                return x
            memos = self._memo.get(slot)
            if memos is None:
                memos = self._memo[slot] = [{} for _ in self.bodies]
            for b, ((_, idx, off), memo) in enumerate(zip(self.bodies, memos, strict=True)):
                known = None if member is None else (True if member[0] else None, member[1][b])
                xb = _solve_body(
                    y[idx],
                    S[idx],
                    self.lo[idx],
                    self.hi[idx],
                    off,
                    memo,
                    known,
                    work,
                    stats,
                    lambda idx=idx: self._inside_point(inside)[idx],
                )
                if xb is None:  # out of work: this body keeps its point of C
                    stats.budget_misses += 1
                    if fallback is None:
                        raise ParameterError(
                            "projection: out of work and no fallback point given (internal error)"
                        )
                    xb = fallback[idx]
                x[idx] = xb
            return x
        if self.contains(y):
            return y.copy()
        stats.projections += 1
        if not self.bodies:  # a box in a full metric: its active set, exact
            x = _box_project(y, S, self.lo, self.hi, None, work)
            if x is not None:
                stats.face += 1
                return x
        x = self._conic_full(S).solve(y, work)
        if x is None:
            stats.budget_misses += 1
            if fallback is None:
                raise ParameterError("projection: out of work and no fallback point (internal)")
            return np.array(fallback, dtype=float)
        stats.conic += 1
        if not self.bodies:
            xp = _box_project(y, S, self.lo, self.hi, x, work)
            if xp is not None:
                stats.polished += 1
                return xp
        return self._into(x, inside)

    def _inside_point(self, inside) -> np.ndarray:
        return inside() if callable(inside) else inside

    def _into(self, x: np.ndarray, inside) -> np.ndarray:
        """x moved into C: clipped to the box, then mixed with a point strictly inside C just
        enough that every body's Cholesky test passes (a conic solver's answer can lie outside
        by its tolerance; C is convex, so the mix is in C once the share is large enough)."""
        x = np.minimum(np.maximum(x, self.lo), self.hi)
        if self.contains(x):
            return x
        z = np.asarray(self._inside_point(inside), dtype=float)
        for t in _MIX:
            m = x + t * (z - x)
            if self.contains(m):
                return m
        return z

    def _conic_full(self, S: np.ndarray) -> _Conic:
        key = ("full", S.tobytes())
        c = self._conic_cache.get(key)
        if c is None:
            if len(self._conic_cache) > 8:
                self._conic_cache.clear()
            c = self._conic_cache[key] = _Conic(
                S, self.lo, self.hi, [(idx, off) for _, idx, off in self.bodies], False
            )
        return c


#: the shares of an interior point mixed into a conic answer that is just outside C
_MIX = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 0.5)
_R10 = np.arange(10)


class ProjectionStats:
    """What the projections of one rule did since its reset (see
    :meth:`pinadapt.laws.Controller.diagnostics`): ``projections`` that bound (y outside C),
    how each body was solved — ``kept_face`` (one solve on the face of its last projection),
    ``face`` (the face search), ``conic`` (the conic solver, its face then made exact by one
    face solve: ``polished``; else its own answer moved into C) — and ``budget_misses``: a
    body or a whole projection that ran out of work and kept its point of C."""

    __slots__ = ("budget_misses", "conic", "face", "kept_face", "polished", "projections")

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.projections = 0
        self.kept_face = 0
        self.face = 0
        self.conic = 0
        self.polished = 0
        self.budget_misses = 0

    def to_dict(self) -> dict:
        return {k: int(getattr(self, k)) for k in self.__slots__}


class _Work:
    """The work a step may still spend on projections, in units of about one face-solve
    iteration (a few microseconds; see :data:`COST`), and an optional wall-clock deadline
    (``time.perf_counter()`` seconds). :meth:`spend` is True once either is exhausted."""

    __slots__ = ("deadline", "left")

    def __init__(self, units: float = math.inf, deadline: float | None = None) -> None:
        self.left = units
        self.deadline = deadline

    def spend(self, units: float) -> bool:
        self.left -= units
        if self.left < 0.0:
            return True
        d = self.deadline
        return d is not None and time.perf_counter() > d

    def seconds_left(self) -> float:
        d = self.deadline
        return math.inf if d is None else d - time.perf_counter()


Work = _Work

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
_CONIC_NEED = COST["conic_setup"] + CONIC_MIN_ITER * COST["conic_iteration"]
#: the work the face solves of one projection may use before the conic solve takes over
FACE_SHARE = 8.0
#: the work kept for the face solves that make a conic answer exact
POLISH_SHARE = 12.0


def _solve_body(y, S, lo, hi, off, memo, known, work, stats, inside):
    """One body's projection in a diagonal metric: y itself when inside; else the kept face
    (and the ranks next to it), the face search, and the conic solve with its face made exact
    by one more face solve — each only while the step's ``work`` lasts. When the face solves
    use up the work that a conic solve needs, the conic solve is left to the body's next
    projection (``memo["conic"]``), which starts with it: no step pays for both. None when
    the work runs out first (the caller keeps the body's last point). ``known``: (y in the
    box, or None when not known; whether y violates the body's LMI) from
    :meth:`ConvexSet.membership`."""
    if known is not None and known[0] is not None:
        in_box = known[0]
    else:
        in_box = not ((y < lo).any() or (y > hi).any())
    bad = known[1] if known is not None else not _cone_ok(y, off)
    if in_box and not bad:
        return y.copy()
    stats.projections += 1
    x = None
    if not memo.pop("conic", False):
        share = min(FACE_SHARE, work.left)
        face = _Work(share, work.deadline)
        if memo:  # the face of the body's last projection first, then the ranks next to it
            rank, h_lo, h_hi, last = memo["face"]
            x = _face_at(y, S, lo, hi, off, rank, h_lo, h_hi, last, face)
            for r in (rank - 1, rank + 1):
                if x is not None or face.left <= 0.0:
                    break
                if 0 <= r <= 3:
                    x = _face_at(y, S, lo, hi, off, r, h_lo, h_hi, last, face)
            if x is not None:
                stats.kept_face += 1
        if x is None and face.left > 0.0:
            x = _face_project(y, S, lo, hi, off, memo, face)
            if x is not None:
                stats.face += 1
        work.left -= share - max(face.left, 0.0)
        if x is not None:
            return x
        if work.left < _CONIC_NEED + POLISH_SHARE:
            memo.clear()
            memo["conic"] = True  # the next projection of this body starts with it
            return None
    xc = None
    for tight in (False, True):  # the face at 1e-7; if no face solve confirms it, at 1e-9
        out = _body_conic(S, lo, hi, off, tight).solve(y, work)
        if out is None:
            if xc is None:  # out of work or time: the next projection starts with it
                memo.clear()
                memo["conic"] = True
                return None
            return _into_body(xc, lo, hi, off, inside)
        stats.conic += 1
        xc, face = out
        memo.clear()
        for r, h_lo, h_hi in _faces_near(*face):  # the first whose KKT conditions hold
            if work.left <= 0.0:
                break
            x = _face_search(y, S, lo, hi, off, r, h_lo, h_hi, memo, 3, False, work, xc, True)
            if x is not None:
                stats.polished += 1
                return x
        memo.clear()
    return _into_body(xc, lo, hi, off, inside)


def _faces_near(rank, hold_lo, hold_hi):
    """The faces to try a conic answer on, most likely first: the one its multipliers show,
    the other ranks by distance (three small eigenvalues of a point-mass-like body can hide a
    face of rank one), then the same without the bounds at theta_min held, then with none."""
    ranks = sorted(range(4), key=lambda r: (abs(r - rank), r))
    none = np.zeros_like(hold_lo)
    for h_lo, h_hi in ((hold_lo, hold_hi), (none, hold_hi), (none, none)):
        if h_lo is not hold_lo and not (hold_lo.any() or (h_hi is none and hold_hi.any())):
            continue  # the same held set as before
        for r in ranks if h_lo is hold_lo else ranks[:2]:
            yield r, h_lo, h_hi


def _into_body(x, lo, hi, off, inside):
    """A conic answer for one body moved into its set (see :meth:`ConvexSet._into`)."""
    return ConvexSet(lo, hi, [("", _R10, off)])._into(x, inside)


_body_conic_cache: dict[bytes, _Conic] = {}
_warmed = [False]


def _warm_conic() -> None:
    """One small conic solve per process (a unit box and one body), so that none of a run's
    steps pays the solver's first-call cost."""
    if _warmed[0]:
        return
    _warmed[0] = True
    off = np.zeros(10)
    y = PSEUDO_INV.dot(np.diag([1.0, 1.0, 1.0, -0.5]).ravel())
    _Conic(np.ones(10), np.full(10, -2.0), np.full(10, 2.0), [(_R10, off)]).solve(y, _Work())


def _body_conic(S, lo, hi, off, tight: bool = False) -> _Conic:
    key = S.tobytes() + lo.tobytes() + hi.tobytes() + off.tobytes() + bytes([tight])
    c = _body_conic_cache.get(key)
    if c is None:
        if len(_body_conic_cache) > 64:
            _body_conic_cache.clear()
        c = _body_conic_cache[key] = _Conic(S, lo, hi, [(_R10, off)], tol=1e-9 if tight else 1e-7)
    return c


def _box_project(y, S, lo, hi, x=None, work=None):
    """The projection onto a box in a full metric S by its active set: the bounds held at
    their value, the free coordinates x_F = y_F − S_FF⁻¹ S_FH (x_H − y_H), a free one that
    leaves the box held next, a held one whose multiplier (S (x − y))_k has the wrong sign
    released; started from the bounds y crosses, or those ``x`` (the conic solver's answer)
    sits on. At most ``p`` + 1 solves; None when they do not settle (or ``work`` runs out)."""
    n = y.size
    if x is None:
        h_lo, h_hi = y < lo, y > hi
    else:
        tol = 1e-7 * (1.0 + np.abs(x))
        h_lo, h_hi = x <= lo + tol, x >= hi - tol
    for _ in range(n + 1):
        if work is not None and work.spend(COST["active_set"]):
            return None
        H = h_lo | h_hi
        F = ~H
        z = y.copy()
        z[h_lo], z[h_hi] = lo[h_lo], hi[h_hi]
        if F.any() and H.any():
            d = (z - y)[H]
            z[F] = y[F] - np.linalg.solve(S[np.ix_(F, F)], S[np.ix_(F, H)].dot(d))
        out_lo, out_hi = F & (z < lo), F & (z > hi)
        if out_lo.any() or out_hi.any():
            h_lo, h_hi = h_lo | out_lo, h_hi | out_hi
            continue
        g = S.dot(z - y)  # at a held bound: its multiplier, ≥ 0 at lo and ≤ 0 at hi
        scale = 1e-12 * (1.0 + float(np.abs(S).max()) * (1.0 + float(np.abs(y).max())))
        wrong = (h_lo & (g < -scale)) | (h_hi & (g > scale))
        if wrong.any():
            h_lo, h_hi = h_lo & ~wrong, h_hi & ~wrong
            continue
        return z
    return None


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


_SVEC, _SVEC_INV = _svec_map()
_SV = _SVEC @ PSEUDO_MAP  # svec P(π) = _SV π


class _Conic:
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
        rows = [-Ri[self.fl], Ri[self.fh]] + [-_SV.dot(Ri[idx]) for idx, _ in lmis]
        self.A = sp.csc_matrix(np.vstack(rows))
        self.P = sp.identity(n, format="csc")
        self.q = np.zeros(n)
        self.cones = ([clarabel.NonnegativeConeT(self.nb)] if self.nb else []) + [
            clarabel.PSDTriangleConeT(4) for _ in lmis
        ]
        self._clarabel = clarabel
        self._solvers: dict[tuple, object] = {}

    def _b(self, y):
        fl, fh = self.fl, self.fh
        parts = [y[fl] - self.lo[fl], self.hi[fh] - y[fh]]
        parts += [_SV.dot(y[idx] - off) for idx, off in self.lmis]
        return np.concatenate(parts)

    def _solver(self, b, iters: int, seconds: float):
        """A Clarabel solver for this problem with ``b`` (kept per iteration limit and reused:
        a data update is much cheaper than a new solver)."""
        key = (iters, math.isfinite(seconds))
        solver = self._solvers.get(key)
        if solver is not None and not math.isfinite(seconds):
            solver.update(b=b)
            return solver
        cl = self._clarabel
        st = cl.DefaultSettings()
        st.verbose = False
        st.presolve_enable = False
        st.equilibrate_enable = False
        st.iterative_refinement_enable = False
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = self.tol
        st.max_iter = iters
        if math.isfinite(seconds):
            st.time_limit = seconds
        solver = cl.DefaultSolver(self.P, self.q, self.A, b, self.cones, st)
        if not math.isfinite(seconds):
            self._solvers[key] = solver
        return solver

    def solve(self, y, work: _Work):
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
        try:
            sol = self._solver(self._b(y), iters, secs).solve()
        except (ValueError, RuntimeError, ArithmeticError):
            return None
        work.left -= COST["conic_setup"] + COST["conic_iteration"] * sol.iterations
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        x = y + self.Ri.dot(np.asarray(sol.x))
        if not np.isfinite(x).all():
            return None
        if not self.identify:
            return x
        # the face: bounds whose multiplier exceeds their slack, and the eigenvalues of the
        # cone's multiplier that exceed those of its slack (complementary at the solution)
        z, s = np.asarray(sol.z), np.asarray(sol.s)
        act = z[: self.nb] > s[: self.nb]
        hold_lo, hold_hi = np.zeros(10, dtype=bool), np.zeros(10, dtype=bool)
        hold_lo[self.fl] = act[: self.fl.size]
        hold_hi[self.fh] = act[self.fl.size :]
        wz = dsyevd(_SVEC_INV.dot(z[self.nb :]).reshape(4, 4), compute_v=0, lower=1)[0]
        ws = dsyevd(_SVEC_INV.dot(s[self.nb :]).reshape(4, 4), compute_v=0, lower=1)[0]
        rank = int((wz[::-1] > ws).sum())  # Z's large eigenvalues pair with S's small ones
        return x, (min(max(rank, 0), 3), hold_lo, hold_hi)


_GT = np.einsum("ak,bk->abk", PSEUDO_MAP, PSEUDO_MAP)  # Σ_k M[a,k] M[b,k] s_k = _GT @ s


def _face_project(y, S, lo, hi, off, memo=None, work=None):
    """The projection of one body in a diagonal metric S onto box ∩ {P(x − f) ⪰ 0} when one,
    two or three eigenvalues of the pseudo-inertia bind (faces of rank two and three by
    :func:`_face_newton_rank`, when the rank-one solution is not in the cone): the usual case
    (a step pushed the body just outside the cone, or its mass past a bound), solved on
    4-vectors instead of all ten parameters.

    An active-set method on the box: coordinates that y violates are fixed at their bound
    (S⁻¹_k = 0 for a fixed k below); a free one that the solution pushes out of the box is fixed
    and the solve repeated. With the smallest eigenvalue of P(x − f) active (unit eigenvector v)
    the optimality conditions are x = y + ω S⁻¹ Mᵀ vec(v vᵀ), ω ≥ 0, P(x − f) v = 0. Writing
    G(X) = P(S⁻¹ Mᵀ vec X) (a linear map of 4×4 matrices) and Y = P(y − f), this is the small
    nonlinear eigenproblem (Y + ω G(v vᵀ)) v = δ v, vᵀv = 1 (:func:`_face_newton`; δ = 1e-12 ‖Y‖
    lands the result just inside the cone). Returns None unless every KKT condition holds (ω ≥ 0,
    the multipliers of the fixed bounds ≥ 0, x in the box and the cone), so the caller can fall
    back to the conic solve; a returned x is the exact projection (the problem is convex, so
    these conditions are sufficient). ``memo`` (a dict kept per body) receives the face it returns, as
    ``memo["face"] = (rank, held at lo, held at hi, x)`` (see :func:`_face_at`)."""
    work = _Work() if work is None else work
    hold_lo, hold_hi = y < lo, y > hi
    freed = False
    for _ in range(6):  # active set on the box
        if work.spend(COST["active_set"]):
            return None
        hold = hold_lo | hold_hi
        held = bool(hold.any())
        checked = False  # x has passed the cone's Cholesky test
        base = np.where(hold_lo, lo, np.where(hold_hi, hi, y))
        Y = PSEUDO_MAP.dot(base - off).reshape(4, 4)
        w, V = dsyevd(Y, compute_v=1, lower=1)[:2]
        si = np.where(hold, 0.0, 1.0 / S)
        rank = 0
        if w[0] >= 0.0:  # the cone does not bind: x is the box projection
            x, a = base, np.zeros(10)
        else:  # the face of rank one first (also when more eigenvalues are < 0), then two
            Gt = _face_map(si)
            a = _face_multipliers(Y, w, V, Gt, 1, None, True, work)
            if a is not None:
                x = base + si * a
                if _cone_ok(x, off):
                    checked, rank = True, 1
                else:
                    a = None  # not the smallest eigenvector's face
            if a is None and (freed or not held):
                # with bounds held, a failed rank-one face is most often a wrong active set;
                # the box is freed first, the faces of rank two and three tried
                # after (rank three: P(x − f) a point mass, where the indirect law's estimate of
                # the xArm7's last link sits — slow inertias, fast mass and first moments)
                for r in (2, 3):
                    ar = _face_multipliers(Y, w, V, Gt, r, (y, S, off, base, hold), True, work)
                    if ar is None:
                        continue
                    xr = base + si * ar
                    if _cone_ok(xr, off):
                        a, x, checked, rank = ar, xr, True, r
                        break  # else not this face
            if a is None:
                if not held:
                    return None
                hold_lo, hold_hi = hold_lo & False, hold_hi & False  # retry with the box free
                freed = True
                continue
        out_lo, out_hi = (x < lo) & ~hold, (x > hi) & ~hold
        if out_lo.any() or out_hi.any():  # hold them at their bound
            hold_lo, hold_hi = hold_lo | out_lo, hold_hi | out_hi
            continue
        if held:
            wrong = _wrong_held(y, S, lo, hi, a, hold_lo, hold_hi)
            if wrong.any():  # that bound is not active: release it
                hold_lo, hold_hi = hold_lo & ~wrong, hold_hi & ~wrong
                continue
        if not checked and not _cone_ok(x, off):
            return None  # another face than the smallest eigenvector's
        if memo is not None:
            memo["face"] = (rank, hold_lo, hold_hi, x)
        return x
    return None


def _face_search(
    y,
    S,
    lo,
    hi,
    off,
    rank,
    hold_lo,
    hold_hi,
    memo=None,
    steps=8,
    fallback=True,
    work=None,
    start=None,
    close=False,
):
    """The projection on a face of the given rank (0: the cone does not bind) by an active set
    on the box from the held bounds given — those the solution crosses held, those whose
    multiplier has the wrong sign released, at most ``steps`` solves —, every KKT condition
    checked, else None; ``memo`` receives the face found (and the point); ``fallback``: see
    :func:`_face_multipliers`; ``start``: a point near the solution (the conic solver's) whose
    pseudo-inertia's eigenvectors start the Newton solves of faces of rank two and three (and,
    ``close``, a point as close as the conic solver's, of rank one too)."""
    work = _Work() if work is None else work
    warm = None
    if start is not None and (rank > 1 or (close and rank == 1)):
        warm = dsyevd(PSEUDO_MAP.dot(start - off).reshape(4, 4), compute_v=1, lower=1)[:2]
    hold_lo, hold_hi = hold_lo.copy(), hold_hi.copy()
    for _ in range(steps):
        if work.spend(COST["active_set"]):
            return None
        hold = hold_lo | hold_hi
        held = bool(hold.any())
        if held:
            base = np.where(hold_lo, lo, np.where(hold_hi, hi, y))
            si = np.where(hold, 0.0, 1.0 / S)
        else:  # the usual case, a kept face with no bound held: the same arrays, fewer calls
            base, si = y, 1.0 / S
        if rank == 0:
            a = np.zeros(10)
            x = base.copy()
        else:
            Y = PSEUDO_MAP.dot(base - off).reshape(4, 4)
            w, V = dsyevd(Y, compute_v=1, lower=1)[:2]
            if w[0] >= 0.0:
                return None
            face = (y, S, off, base, hold)
            if warm is not None:  # U = V √w from the start's eigenpairs; v for rank one
                w, V = (w, warm[1]) if rank == 1 else warm
            a = _face_multipliers(Y, w, V, _face_map(si), rank, face, fallback, work)
            if a is None:
                return None
            x = base + si * a
        if held:
            out_lo, out_hi = (x < lo) & ~hold, (x > hi) & ~hold
        else:
            out_lo, out_hi = x < lo, x > hi
        if out_lo.any() or out_hi.any():
            hold_lo, hold_hi = hold_lo | out_lo, hold_hi | out_hi
            continue
        if held:
            wrong = _wrong_held(y, S, lo, hi, a, hold_lo, hold_hi)
            if wrong.any():
                hold_lo, hold_hi = hold_lo & ~wrong, hold_hi & ~wrong
                continue
        if not _cone_ok(x, off):
            return None  # the cone (for rank 0 too: the box projection may leave it)
        if memo is not None:
            memo["face"] = (rank, hold_lo, hold_hi, x)
        return x
    return None


def _face_at(y, S, lo, hi, off, rank, hold_lo, hold_hi, last=None, work=None):
    """The projection if it lies on the given face — the bounds ``hold_lo``/``hold_hi`` held
    and ``rank`` eigenvalues of P(x − f) at 0 (0: the cone does not bind) — else None: one
    solve of :func:`_face_search`, no active-set steps. A body that rides a face from sample
    to sample (the xArm7's last link, on a face of rank three with its mass bound held) is
    projected by one solve instead of a search over held sets and ranks; ``last``, the point
    that face gave last time, starts the Newton solves of a face of rank two or three (the
    estimate moves little from one sample to the next)."""
    return _face_search(
        y, S, lo, hi, off, rank, hold_lo, hold_hi, steps=3, fallback=False, work=work, start=last
    )


def _cone_ok(x, off) -> bool:
    """P(x − f) ≻ 0 (a Cholesky factor exists)."""
    return dpotrf(PSEUDO_MAP.dot(x - off).reshape(4, 4), lower=1, clean=0)[1] == 0


def _face_multipliers(Y, w, V, Gt, rank: int, face=None, fallback=True, work=None):
    """Mᵀ vec(V Ω Vᵀ), what the face of the given rank adds to the held point (x = base + S⁻¹
    times it; on a held coordinate, its entry is that bound's multiplier plus S (b − y)), by
    :func:`_face_newton` or, for a face of rank two or three, :func:`_face_lowrank` (``face`` =
    (y, S, f, base, held)) and :func:`_face_newton_rank` when that does not converge (or, with
    bounds held, finds a multiplier that is not ⪰ 0; not with ``fallback=False``); None when
    the solve fails or its multipliers are not ⪰ 0."""
    if work is not None and work.left <= 0.0:
        return None
    if rank > 1 and face is not None:
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging Newton: None below
            a = _face_lowrank(*face[:3], rank, w, V, *face[3:], work=work)
        if a is not None:
            Z = PSEUDO_INV.T.dot(a).reshape(4, 4)  # the multiplier: Mᵀ vec(Z) = a
            if dsyevd(Z, compute_v=0, lower=1)[0][0] >= -1e-10 * float(np.abs(Z).max()):
                return a
            if not face[4].any():
                # converged with no bound held: the multiplier decides. Where it is not ⪰ 0
                # the (V, Ω) solve did not find the face either: it is not tried again (where
                # the first failed, the second almost never succeeds, and it is the slowest)
                return None
        if not fallback:
            return None
    if rank == 1:
        sol = _face_newton(Y, w, V, Gt, work=work)
        if sol is None or sol[0] < 0.0:
            return None
        return sol[0] * PSEUDO_MAP.T.dot(np.outer(sol[1], sol[1]).ravel())
    sol = _face_newton_rank(Y, w, V, Gt, rank, work=work)
    if sol is None:
        return None
    Om, Vr = sol
    if np.linalg.eigvalsh(Om)[0] < -1e-10 * max(1.0, float(np.abs(Om).max())):
        return None
    return PSEUDO_MAP.T.dot(Vr.dot(Om).dot(Vr.T).ravel())


def _wrong_held(y, S, lo, hi, a, hold_lo, hold_hi) -> np.ndarray:
    """The held bounds whose multiplier has the wrong sign (not active): from
    S_k (x_k − y_k) − a_k + μ_hi − μ_lo = 0 with a = Mᵀ vec(V Ω Vᵀ)."""
    mu = np.where(hold_hi, S * (y - hi) + a, S * (lo - y) - a)
    return (hold_lo | hold_hi) & (mu < -1e-12 * (1.0 + np.abs(S * y)))


def _face_newton_rank(Y, w, V, Gt, r: int, *, tol=1e-8, work=None):
    """Gauss–Newton on (Y − δI + G(V Ω Vᵀ)) V = 0, ½ (VᵀV − I) = 0 (upper triangle) for a
    face of rank r: unknowns V (4×r) and Ω (r×r symmetric, its upper triangle). V is fixed
    only up to a rotation within the face (V Q and Qᵀ Ω Q solve the same equations); the gauge
    is fixed by V₀ᵀV symmetric (V₀ the start, an orthogonal Procrustes condition, r(r−1)/2
    equations): 4r + r(r+1)/2 unknowns for as many equations plus the gauge's, a Jacobian of
    full column rank at a regular solution whatever Ω's spectrum — fixing the gauge by Ω
    diagonal instead (an earlier version of this solver) is ill-conditioned when Ω's two
    eigenvalues are close, and stalled on the xArm7's last link (Ω ≈ diag(4.8, 4.65)): 70 of
    579 rank-two solves of a 3 s run failed, 8 of 543 with this gauge. Solved by the normal equations,
    with backtracking on ‖F‖² (a full step from far outside the cone overshoots); no descent
    within six halvings means this is not the face, and it returns None at once. Starts from
    the r smallest eigenpairs of Y with Ω from the linearisation; (Ω, V), or None when it does
    not converge."""
    if work is not None and work.spend(COST["gauss_newton"]):  # its set-up costs a step
        return None
    iu, ju, _, Ir, up, low, off, gu, gv, kg, twice, Tjo = _rank_indices(r)
    q, n4 = iu.size, 4 * r
    ng = gu.size  # the gauge: (V₀ᵀV)[a, b] = (V₀ᵀV)[b, a] for a < b (gu < gv)
    Vr = V[:, :r].copy()
    V0 = Vr.copy()
    delta = 1e-12 * max(float(w[3]), 1e-300)
    Yd = Y - delta * _I4
    T1 = Gt.dot(Vr)  # T1[i, j, k, c] = Σ_l Gt[i, j, k, l] V[l, c]
    GVV = np.einsum("kb,ijkc->ijbc", Vr, T1)  # G(v_b v_cᵀ)
    A = np.einsum("ia,ijcd,jb->abcd", Vr, GVV, Vr).reshape(r * r, r * r)
    rhs = (np.diag(delta - w[:r])).ravel()
    # Ω from the linearisation Vᵀ G(V Ω Vᵀ) V = diag(δ − w): G only sees the symmetric part
    # of its argument, so the unknowns are Ω's upper triangle and the equations the upper
    # triangle of a symmetric matrix (a q×q solve; least squares if that is singular)
    Au = A[up]
    om, info = _dgesv(Au[:, up] + Au[:, low] * off, rhs[up])[2:]
    if info != 0:
        full = np.linalg.lstsq(A, rhs, rcond=None)[0].reshape(r, r)
        om = (0.5 * (full + full.T))[iu, ju]
    # twice: ∂/∂Ω_cd of V Ω Vᵀ is v_c v_dᵀ + v_d v_cᵀ off the diagonal
    J = np.zeros((n4 + q + ng, n4 + q))
    Jg = np.zeros((ng, 4, r))
    Jg[kg, :, gv] += V0[:, gu].T
    Jg[kg, :, gu] -= V0[:, gv].T
    J[n4 + q :, :n4] = Jg.reshape(ng, n4)
    Om = np.zeros((r, r))

    def resid(Vr, om):
        Om[iu, ju] = om
        Om[ju, iu] = om
        T1 = Gt.dot(Vr)  # T1[i, j, k, c] = Σ_l Gt[i, j, k, l] V[l, c]
        H4 = Gt.dot(Vr.dot(Om))  # Σ_l Gt[i, j, m, l] (V Ω)[l, e]
        X = Yd + H4.reshape(16, n4).dot(Vr.ravel()).reshape(4, 4)  # Y − δI + G(V Ω Vᵀ)
        P0 = V0.T.dot(Vr)
        F = np.concatenate(
            [X.dot(Vr).ravel(), 0.5 * (Vr.T.dot(Vr) - Ir)[iu, ju], (P0 - P0.T)[gu, gv]]
        )
        return F, T1, H4, X

    F, T1, H4, X = resid(Vr, om)
    f0 = float(F.dot(F))
    work = _Work() if work is None else work
    for _ in range(20):
        if work.spend(COST["gauss_newton"]):
            return None
        # ∂(X V)/∂V: 2 Σ_j H4[i, j, m, e] V[j, a] + X[i, m] δ_ae, rows (i, a), columns (m, e)
        # (H4 is symmetric in i, j: the sum over j is Vᵀ H4 on the first index)
        dV = Vr.T.dot(H4.reshape(4, 16 * r)).reshape(r, 4, 4, r)
        dV = dV.transpose(1, 0, 2, 3).reshape(n4, n4)
        J[:n4, :n4] = 2.0 * dV
        for a in range(r):
            J[a:n4:r, a:n4:r] += X
        for k in range(q):  # ∂(X V)/∂Ω_cd = G(v_c v_dᵀ + v_d v_cᵀ) V (G symmetric)
            J[:n4, n4 + k] = twice[k] * T1[:, :, :, iu[k]].dot(Vr[:, ju[k]]).dot(Vr).ravel()
        # ∂ ½ (VᵀV − I)[i_k, j_k] / ∂V, linear in V: a product with a constant 0/½ matrix
        J[n4 : n4 + q, :n4] = Vr.ravel().dot(Tjo).reshape(q, n4)
        d, info = _dposv(J.T.dot(J), J.T.dot(F))[1:]  # Gauss–Newton: J has full column rank
        if info != 0:
            return None
        if float(np.abs(d[n4:]).max()) <= tol * max(float(np.abs(om).max()), 1e-300) and (
            float(np.abs(d[:n4]).max()) <= tol
        ):
            # quadratic convergence: the error after this step is ~ tol²
            om = om - d[n4:]
            out = np.zeros((r, r))
            out[iu, ju] = om
            out[ju, iu] = om
            return out, Vr - d[:n4].reshape(4, r)
        t = 1.0  # backtracking on ‖F‖²: a full step from far outside overshoots
        for _bt in range(6):
            if _bt and work.spend(COST["backtrack"]):
                return None
            Vt, ot = Vr - t * d[:n4].reshape(4, r), om - t * d[n4:]
            Ft, T1t, H4t, Xt = resid(Vt, ot)
            ft = float(Ft.dot(Ft))
            if ft < (1.0 - 1e-4 * t) * f0:
                break
            t *= 0.5
        else:
            return None  # no descent: not this face
        Vr, om, F, T1, H4, X, f0 = Vt, ot, Ft, T1t, H4t, Xt, ft
    return None


def _face_lowrank(y, S, off, rank, w, V, base=None, held=None, *, tol=1e-8, iters=12, work=None):
    """The face of rank two or three with no bound held, by Newton's method on its low-rank
    parametrisation (Burer & Monteiro, Math. Program. 2003): P(x − f) = U Uᵀ + δ I with U a
    4×k matrix, k = 4 − rank, so that x(U) = f + N vec(U Uᵀ + δ I) (N = M⁻¹ on symmetric
    matrices, :data:`PSEUDO_INV`) and the face's projection is the unconstrained
    min_U ½ ‖x(U) − y‖²_S, 4k unknowns. Its gradient is 2 Z U with Z = mat(Nᵀ S (x − y)), the
    cone's multiplier (Mᵀ vec Z = S (x − y)); its Hessian is Jᵀ S J + 2 Z ⊗ I_k (J = ∂x/∂U),
    made definite along the gauge U → U R(φ) of k = 2 by adding that direction's outer
    product; where it is not definite (far from the face) the step is the Gauss–Newton one.
    Starts from Y's k largest eigenpairs (its projection in the Frobenius metric). Stops
    after a step below 1e-8 (relative), quadratic convergence putting the result ~1e-16 from
    the solution; returns S (x − y), or None after ``iters`` steps. The caller checks Z ⪰ 0,
    the rest of the KKT conditions are those of :func:`_face_project` (tests/test_projection.py
    checks its points against the recorded exact ones).

    With bounds held (``held``, at their values in ``base``; w, V then Y's at ``base``) the
    problem gains the equality constraints x_H(U) = b_H: Newton on its KKT system,
    Jᵀ a = 0 with a_F = S_F (x_F − y_F) and a_H the held coordinates' unknowns (each that
    bound's multiplier plus S (b − y)), and x_H(U) = b_H — an (4k + h)-square system, solved
    as it is (indefinite); the result is returned as a (x_H snapped to b_H by the caller's
    x = base + S⁻¹ a, which leaves a_H out); a_H starts at the least-squares minimiser of
    ‖Jᵀ a‖ at the start U."""
    if held is not None and held.any():
        return _face_lowrank_held(y, S, off, rank, w, V, base, held, tol, iters, work)
    k = 4 - rank
    n = 4 * k
    NT = _lowrank_map(k)
    delta = 1e-12 * max(float(w[3]), 1e-300)
    U = V[:, rank:] * np.sqrt(np.maximum(w[rank:], 1e-300))
    yd = y - off - delta * _N_EYE  # x − y = N vec(U Uᵀ) − yd
    H = np.empty((n, n))
    Hv = H.reshape(4, k, 4, k)
    gd = np.empty((4, 2))
    for _ in range(iters):
        if work is not None and work.spend(COST["lowrank"]):
            return None
        u = U.ravel()
        J = NT.dot(u).reshape(10, n)  # ∂x/∂vec(U) (row-major U)
        res = 0.5 * J.dot(u) - yd  # J u = 2 N vec(U Uᵀ): x − y
        Z = PSEUDO_INV.T.dot(S * res).reshape(4, 4)
        grad = 2.0 * Z.dot(U).ravel()
        Hg = (J.T * S).dot(J)
        H[:] = Hg
        for a in range(k):
            Hv[:, a, :, a] += 2.0 * Z
        if k == 2:  # the gauge U R(φ): a null direction of H at the face
            gd[:, 0] = U[:, 1]
            gd[:, 1] = -U[:, 0]
            g = gd.ravel()
            gg = float(g.dot(g))
            if not gg > 0.0:  # U = 0: no gauge direction, and no face of this rank
                return None
            G = np.outer(g, g * (float(Hg.trace()) / (n * gg)))
            H += G
        d, info = _dposv(H, grad)[1:]
        if info != 0:  # not definite: the Gauss–Newton step
            if k == 2:
                Hg += G
            Hg.flat[:: n + 1] += 1e-13 * float(Hg.trace())
            d, info = _dposv(Hg, grad)[1:]
            if info != 0:
                return None
        U = U - d.reshape(4, k)
        if not math.isfinite(float(np.abs(U).sum())):
            return None
        if float(np.abs(d).max()) <= tol * float(np.abs(U).max()):
            P = U.dot(U.T)
            P.flat[::5] += delta
            return S * (off + PSEUDO_INV.dot(P.ravel()) - y)
    return None


def _face_lowrank_held(y, S, off, rank, w, V, base, held, tol, iters, work=None):
    """:func:`_face_lowrank` with the bounds ``held`` at their values in ``base``."""
    if work is not None and work.spend(COST["lowrank"]):  # the start of a_H costs a step
        return None
    k = 4 - rank
    n = 4 * k
    NT = _lowrank_map(k)
    hi = np.flatnonzero(held)
    h = hi.size
    delta = 1e-12 * max(float(w[3]), 1e-300)
    U = V[:, rank:] * np.sqrt(np.maximum(w[rank:], 1e-300))
    yd = y - off - delta * _N_EYE  # x − y = N vec(U Uᵀ) − yd
    bd = (base - off - delta * _N_EYE)[hi]  # the held coordinates' N vec(U Uᵀ)
    SF = np.where(held, 0.0, S)
    # start a_H where Jᵀ a is smallest at U's start (least squares, h unknowns): from
    # a_H = S (b − y) instead, 5 of 200 xArm7 samples did not converge in 12 steps, none this way
    a = SF * (0.5 * NT.dot(U.ravel()).reshape(10, n).dot(U.ravel()) - yd)
    gF = 2.0 * PSEUDO_INV.T.dot(a).reshape(4, 4).dot(U).ravel()
    B = 2.0 * (PSEUDO_INV[hi].reshape(h, 4, 4) @ U).reshape(h, n).T
    # least squares by its normal equations (h ≤ 10 columns: cheaper than an SVD solve)
    aH, info = _dposv(B.T.dot(B), B.T.dot(gF))[1:]
    if info != 0:
        aH = np.linalg.lstsq(B, gF, rcond=None)[0]
    aH = -aH
    K = np.zeros((n + h, n + h))
    Kv = K[:n, :n].reshape(4, k, 4, k)
    rhs = np.empty(n + h)
    gd = np.empty((4, 2))
    for _ in range(iters):
        if work is not None and work.spend(COST["lowrank_held"]):
            return None
        u = U.ravel()
        J = NT.dot(u).reshape(10, n)
        xm = 0.5 * J.dot(u)  # N vec(U Uᵀ)
        a = SF * (xm - yd)
        a[hi] = aH
        Z = PSEUDO_INV.T.dot(a).reshape(4, 4)
        Hg = (J.T * SF).dot(J)
        K[:n, :n] = Hg
        for c in range(k):
            Kv[:, c, :, c] += 2.0 * Z
        if k == 2:  # the gauge, as in _face_lowrank (x_H does not see it either)
            gd[:, 0] = U[:, 1]
            gd[:, 1] = -U[:, 0]
            g = gd.ravel()
            gg = float(g.dot(g))
            if not gg > 0.0:  # U = 0: no gauge direction, and no face of this rank
                return None
            scale = max(float(Hg.trace()), 1e-300) / (n * gg)
            K[:n, :n] += np.outer(g, g * scale)
        JH = J[hi]
        K[:n, n:] = JH.T
        K[n:, :n] = JH
        rhs[:n] = 2.0 * Z.dot(U).ravel()
        rhs[n:] = xm[hi] - bd
        d, info = _dgesv(K, rhs)[2:]
        if info != 0 or not math.isfinite(float(d[0])):
            return None
        U = U - d[:n].reshape(4, k)
        aH = aH - d[n:]
        if not math.isfinite(float(np.abs(U).sum() + np.abs(aH).sum())):
            return None
        if float(np.abs(d[:n]).max()) <= tol * float(np.abs(U).max()) and float(
            np.abs(d[n:]).max()
        ) <= tol * max(float(np.abs(aH).max()), 1e-300):  # the multipliers converged too
            P = U.dot(U.T)
            P.flat[::5] += delta
            a = SF * (off + PSEUDO_INV.dot(P.ravel()) - y)
            a[hi] = aH
            return a
    return None


_N_EYE = PSEUDO_INV[:, ::5].sum(axis=1)  # N vec(I)
_lowrank_cache: dict[int, np.ndarray] = {}


def _lowrank_map(k: int) -> np.ndarray:
    """The constant (10·4k, 4k) matrix whose product with vec(U) is ∂x/∂vec(U) of
    x = N vec(U Uᵀ) (row-major U, 4×k; cached per k)."""
    out = _lowrank_cache.get(k)
    if out is None:
        n = 4 * k
        T = np.zeros((16, n, n))  # ∂ vec(U Uᵀ)[4i + j] / ∂U[m, a] = δ_im U[j, a] + δ_jm U[i, a]
        for i in range(4):
            for j in range(4):
                for a in range(k):
                    T[4 * i + j, i * k + a, j * k + a] += 1.0
                    T[4 * i + j, j * k + a, i * k + a] += 1.0
        out = _lowrank_cache[k] = np.tensordot(PSEUDO_INV, T, axes=(1, 0)).reshape(10 * n, n)
    return out


_rank_cache: dict[int, tuple] = {}


def _rank_indices(r: int) -> tuple:
    """(iu, ju, arange(q), I_r, the flat indices of the upper triangle (a ≤ b) of an r×r
    matrix and of its transpose, 1.0 off the diagonal / 0.0 on it, the strict upper triangle
    (a < b) and arange of its size, 2.0 off the diagonal / 1.0 on it; cached per r: building
    them was a large part of a rank-two solve), and the constant matrix T with
    vec(V) T = the Jacobian of ½ (VᵀV − I)[i_k, j_k] in V, rows k, columns V's entries)."""
    out = _rank_cache.get(r)
    if out is None:
        iu, ju = np.triu_indices(r)
        up, low = iu * r + ju, ju * r + iu
        gu, gv = np.triu_indices(r, 1)
        q = iu.size
        Tjo = np.zeros((4, r, q, 4, r))  # [l, c, k, l', a]: ∂/∂V[l', a] gets ½ V[l, c]
        for k in range(q):
            for l4 in range(4):
                Tjo[l4, ju[k], k, l4, iu[k]] += 0.5
                Tjo[l4, iu[k], k, l4, ju[k]] += 0.5
        Tjo = Tjo.reshape(4 * r, q * 4 * r)
        out = (
            iu,
            ju,
            np.arange(iu.size),
            np.eye(r),
            up,
            low,
            (iu != ju).astype(float),
            gu,
            gv,
            np.arange(gu.size),
            np.where(iu == ju, 1.0, 2.0),
            Tjo,
        )
        _rank_cache[r] = out
    return out


def _face_newton(Y, w, V, Gt, *, tol=1e-8, work=None):
    """Newton's method on (Y − δ I + ω G(v vᵀ)) v = 0, ½ (vᵀv − 1) = 0 in (v, ω), from the
    smallest eigenpair of Y; returns (ω, v), or None when it does not converge. It stops after a
    step below 1e-8 (relative), which quadratic convergence makes ~1e-16 from the solution. At
    most 12 steps: on a UR5 transient 134 of 228 solves converged in 2–6 steps, 58 took 9–29 and
    36 none in 30; the long ones are left to the rank-two face and the conic solve, which is
    cheaper than iterating on."""
    v = V[:, 0].copy()
    delta = 1e-12 * max(float(w[3]), 1e-300)
    Gv = Gt.dot(v)
    gv = Gv.dot(v)  # G(v vᵀ)
    curv = float(v.dot(gv).dot(v))
    if not curv > 0.0 or not math.isfinite(curv):
        return None
    om = (delta - float(w[0])) / curv  # the linearised step
    J = np.zeros((5, 5))
    F = np.zeros(5)
    Yd = Y - delta * _I4
    for _ in range(12):  # 2–6 steps when it converges; see the docstring
        if work is not None and work.spend(COST["newton"]):
            return None
        # ∂/∂v of ω G(v vᵀ) v is ω (G(v vᵀ) + 2 Σ_j Gt[i, j, m, l] v_j v_l)
        # (Gt is symmetric in its first two indices, so the sum over j is v·Gv on the first)
        J[:4, :4] = Yd + om * (gv + 2.0 * v.dot(Gv.reshape(4, 16)).reshape(4, 4))
        J[:4, 4] = g = gv.dot(v)
        J[4, :4] = v
        F[:4] = Yd.dot(v) + om * g
        F[4] = 0.5 * (v.dot(v) - 1.0)
        d, info = _dgesv(J, F)[2:]
        if info != 0:
            return None
        v = v - d[:4]
        d0, d1, d2, d3, d4 = d.tolist()
        om = om - d4
        if abs(d4) <= tol * abs(om) and max(abs(d0), abs(d1), abs(d2), abs(d3)) <= tol:
            return om, v  # quadratic convergence: the error after this step is ~ tol²
        Gv = Gt.dot(v)
        gv = Gv.dot(v)
    return None


_I4 = np.eye(4)
_face_cache: dict[bytes, np.ndarray] = {}


def _face_map(si: np.ndarray) -> np.ndarray:
    """G(X)[i, j] = Σ_kl Gt[i, j, k, l] X[k, l] for the body metric diag(1/si) (cached)."""
    key = si.tobytes()
    Gt = _face_cache.get(key)
    if Gt is None:
        if len(_face_cache) > 64:
            _face_cache.clear()
        Gt = _face_cache[key] = (_GT @ si).reshape(4, 4, 4, 4)
    return Gt
