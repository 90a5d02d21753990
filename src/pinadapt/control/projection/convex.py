"""The set a bounded adaptation rule keeps Θ̂ in, and the exact projection onto it.

:class:`ConvexSet` is C = {x : θ_min ≤ x ≤ θ_max, P(x_b − f_b) ⪰ 0 for every whole unknown body
b}, with P the 4×4 pseudo-inertia of :mod:`pinadapt.model.physical` and f_b a floor body (the
margin ε π_nom). :meth:`ConvexSet.project` is the projection exact in a given metric S (the
law's K⁻¹: what keeps V̇_a at most its unprojected value). The solvers are tried from the
cheapest: clipping, the face solves on the 4×4 eigenproblem (:mod:`.faces`), and the conic
solver Clarabel (:mod:`.conic`), whose answer one more face solve makes exact — each within the
step's work (:class:`~pinadapt.control.projection.work.Work`). Each result is checked on exit;
the docs' "The control step in a real-time loop" explains it, their benchmark pages give the
measured costs. :mod:`pinadapt.control.adaptation` holds the rules that call it.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.linalg.lapack import dposv, dpotrf, dsyevd
from scipy.linalg.lapack import dsygv as _dsygv

from pinadapt.control.projection.conic import Conic, body_conic, warm_conic
from pinadapt.control.projection.faces import (
    box_project,
    cone_ok,
    face_at,
    face_project,
    face_search,
)
from pinadapt.control.projection.work import (
    CONIC_NEED,
    FACE_SHARE,
    POLISH_SHARE,
    PROBE_EVERY_MAX,
    ConicClock,
    PolishClock,
    ProjectionStats,
    Work,
)
from pinadapt.control.projection.worker import ConicWorker
from pinadapt.errors import ParameterError
from pinadapt.model.physical import PSEUDO_INV, PSEUDO_MAP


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
        self._conic_cache: dict[tuple, Conic] = {}
        self.stats = ProjectionStats()

    def forget(self) -> None:
        """Drop the faces kept from earlier projections and clear ``stats`` (a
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
                    body_conic(S[idx], self.lo[idx], self.hi[idx], off, tight)
                ConicWorker.prepare(S[idx], self.lo[idx], self.hi[idx], off)
        elif self.bodies:
            self._conic_full(S)
        warm_conic()

    def warm_worker(self, y: np.ndarray, S: np.ndarray, timeout: float = 10.0) -> bool:
        """Hand each body's projection of ``y`` to the worker process and wait for the answers:
        the process sets each body's problem up and solves it once (its first solve of a
        problem costs it far more than a steady one), so that a deadline run's first
        hand-overs are answered as fast as its later ones. Only a diagonal metric hands
        bodies over. False when an answer did not come within ``timeout`` [s]; the answers
        are dropped, no body's kept faces change."""
        if S.ndim != 1:
            return True
        jobs = []
        for _, idx, off in self.bodies:
            job = ConicWorker.submit(y[idx], S[idx], self.lo[idx], self.hi[idx], off)
            if job is not None:
                jobs.append(job)
        end = time.monotonic() + timeout
        while jobs and time.monotonic() < end:
            jobs = [j for j in jobs if ConicWorker.take(j) is False]
            if jobs:
                time.sleep(0.002)
        return not jobs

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

    def body_slice(self, b: int):
        """Where body ``b``'s ten parameters are in x (a slice when they are contiguous)."""
        return self._lmi[b][1]

    def retract_body(self, b: int, xb: np.ndarray, db: np.ndarray) -> np.ndarray:
        """Body ``b``'s part of :meth:`retract`: xb + t db with the largest t in [0, 1] that
        keeps the body in its set (xb in it), in closed form; xb itself when the point found
        fails the set's Cholesky test (as it can, by rounding, from a face of rank two)."""
        _, sl, off = self._lmi[b]
        return _body_step(xb, db, self.lo[sl], self.hi[sl], off)

    def near_body(self, b: int, xb: np.ndarray, y: np.ndarray, S: np.ndarray) -> np.ndarray:
        """A point of body ``b``'s set near the projection of ``y`` (its ten parameters) in the
        diagonal metric ``S``, in closed form from ``xb`` (a point of the set, the body's last
        estimate): ``xb`` moved along its face by y − xb and lifted into the set, when that is
        nearer to y in the metric than ``xb``; else the nearer of it and the cut from ``xb``
        toward y clipped (:meth:`retract_body`). What a body whose
        projection ran out takes: from a face the cut stays at ``xb`` itself, where the moved
        point follows the projection to second order in the step."""
        _, sl, off = self._lmi[b]
        lo, hi = self.lo[sl], self.hi[sl]
        w, V = dsyevd(PSEUDO_MAP.dot(xb - off).reshape(4, 4), compute_v=1, lower=1)[:2]
        return _nearby(
            _moved(xb, y - xb, S, w, V),
            y,
            S,
            lo,
            hi,
            off,
            xb,
            lambda: self.retract_body(b, xb, np.minimum(np.maximum(y, lo), hi) - xb),
        )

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
        for b, (_, sl, _) in enumerate(self._lmi):
            out[sl] = self.retract_body(b, x[sl], d[sl])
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
        point of C, or a function of a body's number (its place in ``bodies``) that returns
        that body's part of one (in a diagonal metric, called for each body whose projection
        is not found; in a full metric called with None, for the whole point), taken when
        ``work`` runs out before the projection is found; ``work``: the
        :class:`~pinadapt.control.projection.work.Work` left to the step (default unlimited).

        With a diagonal S the problem splits: coordinates outside any body are clipped (exact),
        each body is solved alone, first by the face solves (exact to rounding; see
        ``face_project``), and what they do not solve within their share of the work by
        the conic solver (:class:`~pinadapt.control.projection.conic.Conic`), whose answer
        identifies the face that one more face solve makes exact. A metric that is not diagonal
        couples the bodies: one conic solve. What was used is counted in ``stats``.
        """
        y = np.asarray(y, dtype=float)
        work = Work() if work is None else work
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
                if xb is None:  # out of work: this body takes its fallback, a point of C
                    stats.budget_misses += 1
                    if fallback is None:
                        raise ParameterError(
                            "projection: out of work and no fallback point given (internal error)"
                        )
                    xb = fallback(b) if callable(fallback) else fallback[idx]
                x[idx] = xb
            return x
        if self.contains(y):
            return y.copy()
        stats.projections += 1
        if not self.bodies:  # a box in a full metric: its active set, exact
            x = box_project(y, S, self.lo, self.hi, None, work)
            if x is not None:
                stats.face += 1
                return x
        x = self._conic_full(S).solve(y, work)
        if x is None:
            stats.budget_misses += 1
            if fallback is None:
                raise ParameterError("projection: out of work and no fallback point (internal)")
            return np.array(fallback(None) if callable(fallback) else fallback, dtype=float)
        stats.conic += 1
        if not self.bodies:
            xp = box_project(y, S, self.lo, self.hi, x, work)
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
        return _mixed_in(x, self.lo, self.hi, self.contains, lambda: self._inside_point(inside))

    def _conic_full(self, S: np.ndarray) -> Conic:
        key = ("full", S.tobytes())
        c = self._conic_cache.get(key)
        if c is None:
            if len(self._conic_cache) > 8:
                self._conic_cache.clear()
            c = self._conic_cache[key] = Conic(
                S, self.lo, self.hi, [(idx, off) for _, idx, off in self.bodies], False
            )
        return c


#: the shares of an interior point mixed into a conic answer that is just outside C
_MIX = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 0.5)


def _moved(x, shift, S, w, V):
    """x, the projection of an earlier point onto one body's set, moved by ``shift`` (what the
    updates added since) along the cone's face at x, in the metric S (diagonal): the linear
    part of the projection's change, as candidates (the caller lifts them into the set and
    takes the nearest). The face's null space is U, the eigenvectors of P(x − f) (``w``,
    ``V``: its eigenvalues, ascending, and eigenvectors) whose eigenvalues are within
    :data:`_FACE_TOL` of zero relative to the largest (at least the first). Where
    Uᵀ P(shift) U is positive semidefinite the shift leaves no face and is taken whole; else
    along the face's normals S⁻¹ Mᵀ vec(sym(u_i u_jᵀ)) (M the pseudo-inertia map) its
    negative part is taken out, and, with more than one null direction, all of it too (the
    move that stays on the face, the projection's when its face stays)."""
    tol = _FACE_TOL * max(float(w[3]), 1e-300)
    k = int(w[1] <= tol) + int(w[2] <= tol)  # the null directions past the first
    if not k:
        v = V[:, 0]
        n = PSEUDO_MAP.T.dot(np.outer(v, v).ravel())  # ∇ of vᵀ P(x) v: the face's normal
        out = float(n.dot(shift))
        if out >= 0.0:
            return (x + shift,)  # into the cone: nothing to take out
        si_n = n / S
        return (x + shift - (out / float(n.dot(si_n))) * si_n,)
    k += 1
    U = V[:, :k]
    # rows vec(u_i u_jᵀ)ᵀ M: (u_iᵀ P(d) u_j) = rows · d; (i, j) and (j, i) alike, P(d) symmetric
    rows = (U[:, None, :, None] * U[None, :, None, :]).reshape(16, k * k).T.dot(PSEUDO_MAP)
    m = rows.dot(shift).reshape(k, k)
    lam, Q = dsyevd(m, compute_v=1, lower=1)[:2]
    if lam[0] >= 0.0:
        return (x + shift,)
    up = _UPPER[k]
    N = rows[up]  # the face's normals (the upper triangle's pairs)
    Ni = N / S
    y = x + shift
    if lam[k - 1] <= 0.0:  # all of it negative: the two moves are one
        return (y + Ni.T.dot(dposv(Ni.dot(N.T), -m.ravel()[up])[1]),)
    neg = (Q * np.minimum(lam, 0.0)).dot(Q.T)  # the part of Uᵀ P(shift) U to take out
    rhs = np.empty((up.size, 2))
    rhs[:, 0] = -neg.ravel()[up]
    rhs[:, 1] = -m.ravel()[up]
    lamb = dposv(Ni.dot(N.T), rhs)[1]
    return y + Ni.T.dot(lamb[:, 0]), y + Ni.T.dot(lamb[:, 1])


#: the flat indices i·k + j, i ≤ j, of a k×k matrix's upper triangle
_UPPER = {k: np.flatnonzero(np.triu(np.ones((k, k), dtype=bool))) for k in (2, 3)}

#: the eigenvalues of a face's null space, relative to the largest (where a face solve's points
#: sit: the face of a point read off it, :func:`_face_of`, and the move along it, :func:`_moved`)
_FACE_TOL = 1e-6


#: the smallest eigenvalue :func:`_lifted` gives a pseudo-inertia, relative to its largest: above
#: the rounding of a Cholesky test (a face solve's points sit at about 1e-12 of it)
_LIFT = 1e-10


def _lifted(x, lo, hi, off):
    """x with P(x − f)'s eigenvalues raised to at least :data:`_LIFT` of the largest (the
    nearest such matrix in the Frobenius norm: P is a bijection onto the symmetric 4×4
    matrices), then clipped to the box; twice, as the clip can leave the cone. None when the
    point is still outside the body's set."""
    for _ in range(2):
        w, V = dsyevd(PSEUDO_MAP.dot(x - off).reshape(4, 4), compute_v=1, lower=1)[:2]
        floor = _LIFT * max(float(w[3]), 1e-300)
        if w[0] >= floor and not ((x < lo).any() or (x > hi).any()):
            return x
        np.maximum(w, floor, out=w)
        x = np.minimum(np.maximum(off + PSEUDO_INV.dot(((V * w) @ V.T).ravel()), lo), hi)
        if cone_ok(x, off):
            return x
    return None


def _nearby(goals, y, S, lo, hi, off, last, cut):
    """A closed-form point of one body's set near the projection of y, when the ``goals`` are
    that projection's linear part (:func:`_moved`): the nearest to y (in the diagonal metric
    S) of the goals that lifts into the set (:func:`_lifted`), when it is nearer to y than
    ``last`` (a point of the set, the body's last estimate); else ``cut()`` (a point of the
    set on the way from ``last`` toward y, computed only then), or the lifted goal when
    nearer than that."""
    if len(goals) > 1:
        goals = sorted(goals, key=lambda g: _dist2(g, y, S))
    x = None
    for goal in goals:
        x = _lifted(goal, lo, hi, off)
        if x is not None:
            break
    if x is not None:
        d = _dist2(x, y, S)
        if d < _dist2(last, y, S):
            return x
    c = cut()
    if x is not None and d < _dist2(c, y, S):
        return x
    return c


def _face_of(x, lo, hi, w, tol=_FACE_TOL):
    """The face a conic answer x lies on, read off x itself: (its rank: the eigenvalues ``w``
    of P(x − f), ascending, within ``tol`` of zero relative to the largest; the bounds held at
    lo, at hi: within ``tol``, relative, of x), as a face solve records the face it found."""
    rank = min(int((w <= tol * max(float(w[3]), 1e-300)).sum()), 3)
    near = tol * (1.0 + np.abs(x))
    return rank, x <= lo + near, x >= hi - near


def _body_step(xb, db, lo, hi, off):
    """xb + t db with the largest t in [0, 1] that keeps one body in its set, xb in it: its
    bounds, and P(xb + t db − f) ⪰ 0, t ≤ −1/μ with μ the smallest eigenvalue of the pencil
    (P(db), P(xb − f)) when negative (one LAPACK call: the generalised eigenproblem). Closed
    form, no iteration; xb itself when the point found fails the set's Cholesky test (on a
    face of rank two or more the pencil is ill-conditioned and t can round past the face)."""
    t = 1.0  # then the first bound db runs into (±inf bounds give inf); ten floats, a loop
    for d, x, low, high in zip(db.tolist(), xb.tolist(), lo.tolist(), hi.tolist(), strict=True):
        if d > 0.0:
            r = (high - x) / d
        elif d < 0.0:
            r = (low - x) / d
        else:
            continue
        if r < t:
            t = r
    w, _, info = _dsygv(PSEUDO_MAP.dot(db).reshape(4, 4), PSEUDO_MAP.dot(xb - off).reshape(4, 4))
    if info != 0:
        t = 0.0  # xb on the cone's face (to rounding): no room along db
    elif w[0] < 0.0:
        t = min(t, -(1.0 - 1e-9) / float(w[0]))  # just inside the cone's face
    if t <= 0.0:
        return xb.copy()
    x = xb + t * db
    return x if cone_ok(x, off) else xb.copy()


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
    bad = known[1] if known is not None else not cone_ok(y, off)
    if in_box and not bad:
        return y.copy()
    stats.projections += 1
    if not in_box:  # the clip is the box's projection in this metric: exact if consistent
        x = np.minimum(np.maximum(y, lo), hi)
        if cone_ok(x, off):
            stats.clipped += 1
            return x
    x = None
    timed = work.deadline is not None
    if timed and "job" in memo:  # a conic solve handed to the worker process
        job = memo["job"]
        done = ConicWorker.take(job)
        if done is not False:
            del memo["job"]
            if done is not None:
                stats.conic += 1
                done, sol = done
                # time for the face solve that makes the answer exact, once it is read
                if work.seconds_left() >= PolishClock.seconds:
                    t0 = time.perf_counter()
                    x = _polish(y, S, lo, hi, off, memo, work, done, job[0].face(sol))
                    if x is not None:
                        PolishClock.record(time.perf_counter() - t0)
                        stats.polished += 1
                        return x
                    if work.seconds_left() <= 0.0:
                        PolishClock.stopped(time.perf_counter() - t0)
                else:  # the answer as it is: no face solve would finish in the time left
                    PolishClock.idle()
                    memo.pop("face", None)
                # the answer is the projection of the point handed over some steps ago. Taken
                # as it is, the estimate lags the updates since (a delay in the adaptation's
                # loop, which can destabilise a fast estimator such as the indirect law's);
                # moved along its face by them, it also follows what a switching term adds and
                # takes back. The moved answer lifted into C is taken when it is nearer to y,
                # in the metric (the projection's own measure), than the last estimate; else
                # the nearer of it and the moved answer (or the answer itself) cut into C from
                # the last estimate (_nearby, _cut_answer).
                # This point is handed over in its turn, but for a probe: see _next_probe
                if _next_probe(memo):
                    memo["probe"] = True
                else:
                    nxt = ConicWorker.submit(y, S, lo, hi, off)
                    if nxt is not None:
                        memo["job"] = nxt
                start = inside()  # (strictly inside, next to the body's last estimate)
                w, V = dsyevd(PSEUDO_MAP.dot(done - off).reshape(4, 4), compute_v=1, lower=1)[:2]
                moved = _moved(done, y - job[1], S, w, V)
                best = _nearby(
                    moved,
                    y,
                    S,
                    lo,
                    hi,
                    off,
                    start,
                    lambda: _cut_answer(y, S, lo, hi, off, start, moved[0], done),
                )
                # the answer's face, read off it, is what a later step with time for one
                # face solve tries first: the exact projection, where this one is not (read
                # then: most answers are followed by another answer, not a face solve)
                memo["face_src"] = (done, w)
                return best
    probe = memo.pop("probe", False)
    if not memo.pop("conic", False):
        share = min(FACE_SHARE, work.left)
        if timed and work.seconds_left() < ConicClock.seconds:
            share = math.inf  # no conic solve fits: the face solves may use the time left
        face = Work(share, work.deadline)
        src = memo.pop("face_src", None)
        if src is not None:  # a worker answer's face, read off the answer (see above)
            memo["face"] = (*_face_of(src[0], lo, hi, src[1]), src[0], None)
        if (
            "face" in memo
        ):  # the face of the body's last projection first, then the ranks next to it
            rank, h_lo, h_hi, last, last_a = memo["face"]
            x = face_at(y, S, lo, hi, off, rank, h_lo, h_hi, last, face, last_a, memo)
            for r in (rank - 1, rank + 1):
                if x is not None or face.left <= 0.0:
                    break
                if 0 <= r <= 3:
                    x = face_at(y, S, lo, hi, off, r, h_lo, h_hi, last, face, None, memo)
            if x is not None:
                stats.kept_face += 1
        if x is None and face.left > 0.0:
            x = face_project(y, S, lo, hi, off, memo, face)
            if x is not None:
                stats.face += 1
        work.left -= share - max(face.left, 0.0)
        if x is not None:
            return x
        if probe:  # the probe found no projection: the next ones come later
            memo[_EVERY] = min(2 * memo.get(_EVERY, 1), PROBE_EVERY_MAX)
            memo[_UNTIL] = memo[_EVERY]
        if timed and work.seconds_left() < ConicClock.seconds:  # the kept face stays
            if work.span > ConicClock.seconds:
                memo["conic"] = True  # a step's whole time fits one: the next one starts with it
            elif "job" not in memo:  # no step's time fits one: the worker process solves it
                job = ConicWorker.submit(y, S, lo, hi, off)
                if job is not None:
                    memo["job"] = job
            return None
        if work.left < CONIC_NEED + POLISH_SHARE:
            memo.clear()
            memo["conic"] = True  # the next projection of this body starts with it
            return None
    xc = None
    for tight in (False, True):  # the face at 1e-7; if no face solve confirms it, at 1e-9
        out = body_conic(S, lo, hi, off, tight).solve(y, work)
        if out is None:
            if xc is None:  # out of work or time: the next projection starts with it
                memo.clear()
                if not timed or work.span > ConicClock.seconds:
                    memo["conic"] = True
                else:
                    job = ConicWorker.submit(y, S, lo, hi, off)
                    if job is not None:
                        memo["job"] = job
                return None
            return _into_body(xc, lo, hi, off, inside)
        stats.conic += 1
        xc, face = out
        memo.clear()
        x = _polish(y, S, lo, hi, off, memo, work, xc, face)
        if x is not None:
            stats.polished += 1
            return x
    return _into_body(xc, lo, hi, off, inside)


def _cut_answer(y, S, lo, hi, off, start, moved, done):
    """A worker's answer ``done`` moved (``moved``) and cut into one body's set from
    ``start`` (a point strictly inside, next to the body's last estimate); ``done`` itself
    cut the same way when the first cut is farther from y, in the diagonal metric S, than
    ``done`` is, and the nearer of the two taken."""
    goal = np.minimum(np.maximum(moved, lo), hi)
    best = _body_step(start, goal - start, lo, hi, off)
    dist = _dist2(best, y, S)
    goal = np.minimum(np.maximum(done, lo), hi)
    if dist > _dist2(goal, y, S):
        x = _body_step(start, goal - start, lo, hi, off)
        if _dist2(x, y, S) < dist:
            best = x
    return best


def _dist2(x, y, S):
    """(x − y)ᵀ S (x − y), S diagonal: the projection's own measure."""
    r = y - x
    return float(r.dot(S * r))


#: the memo's keys of a body's probes: the answers between two, and those left to the next
_EVERY, _UNTIL = "probe_every", "probe_until"


def _next_probe(memo) -> bool:
    """Whether the worker answer just taken should be the last one for now (a probe): the
    body's next projection then has the whole time of its step for the face solves, with no
    answer to take in it. A step that takes an answer and hands its point over again leaves
    the next step an answer in its turn, and in that state no step has the time of a whole
    kept-face solve: the estimate stays the cut of a lagged answer even where a face solve
    would find the exact projection. A probe that finds it ends the state; one that does not
    (the body's face solve does not fit a step) misses that once, hands the point over, and
    doubles the number of answers before the next probe, up to :data:`PROBE_EVERY_MAX`, for
    the rest of the run (a probe that succeeds does not shorten it: where probes succeed and
    fail by turns, every probe would be a miss)."""
    until = memo.get(_UNTIL, 1) - 1
    if until > 0:
        memo[_UNTIL] = until
        return False
    memo[_UNTIL] = memo.get(_EVERY, 1)
    return True


def _polish(y, S, lo, hi, off, memo, work, xc, face):
    """The exact projection of y on the first face near a conic answer (xc, face) whose KKT
    conditions hold (kept in ``memo``), or None (``memo`` then cleared)."""
    memo.pop("face", None)
    for r, h_lo, h_hi in _faces_near(*face):
        if work.left <= 0.0 or work.seconds_left() <= 0.0:
            break
        x = face_search(y, S, lo, hi, off, r, h_lo, h_hi, memo, 3, False, work, xc, True)
        if x is not None:
            return x
    memo.pop("face", None)
    return None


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
    """A conic answer for one body moved into its set, as :meth:`ConvexSet._into` does for a
    whole set: clipped to the box, then mixed with a point strictly inside just enough."""
    return _mixed_in(
        x,
        lo,
        hi,
        lambda m: cone_ok(m, off) and not ((m < lo).any() or (m > hi).any()),
        lambda: inside() if callable(inside) else inside,
    )


def _mixed_in(x, lo, hi, ok, inside):
    """x clipped to the box [lo, hi], then, unless ``ok`` of it, mixed with ``inside()`` (a
    point strictly inside the set) by the first share of :data:`_MIX` that ``ok`` accepts; the
    inside point itself when none does."""
    x = np.minimum(np.maximum(x, lo), hi)
    if ok(x):
        return x
    z = np.asarray(inside(), dtype=float)
    for t in _MIX:
        m = x + t * (z - x)
        if ok(m):
            return m
    return z
