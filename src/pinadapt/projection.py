"""The set a bounded adaptation rule keeps Θ̂ in, and the exact projection onto it.

:class:`ConvexSet` is C = {x : θ_min ≤ x ≤ θ_max, P(x_b − f_b) ⪰ 0 for every whole unknown body
b}, with P the 4×4 pseudo-inertia of :mod:`pinadapt.physical` and f_b a floor body (the margin
ε π_nom). :meth:`ConvexSet.project` is the projection exact in a given metric S (the law's
K⁻¹: what keeps V̇_a at most its unprojected value). The solvers are tried from the cheapest:
clipping, the face solves on the 4×4 eigenproblem (faces of rank one to three, an active set on
the box, each body's kept face), the KKT Newton solve in all ten parameters, and a log-barrier
interior-point method. Each result is checked on exit; the README's "How the projection is
computed" gives the measured costs, ``docs/development-log.md`` how the solvers came about.
:mod:`pinadapt.adaptation` holds the rules that call it.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.linalg.lapack import dposv as _dposv
from scipy.linalg.lapack import dpotrf, dsyevd, dtrtri

from .errors import ParameterError
from .physical import PSEUDO_INV, PSEUDO_MAP

__all__ = ["ConvexSet"]

_E = PSEUDO_MAP.T.reshape(10, 4, 4)  # P(π) = Σ_k π_k E_k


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

    def forget(self) -> None:
        """Drop the faces kept from earlier projections (a controller's reset calls it, so that
        a reset run repeats the first one to the last bit)."""
        self._memo.clear()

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

    # ------------------------------------------------------------------ projection
    def project(
        self, y: np.ndarray, S: np.ndarray, inside, slot: int = 0, member=None
    ) -> np.ndarray:
        """argmin over x in C of ½ (x − y)ᵀ S (x − y): the projection exact in the S-metric.

        ``S`` is symmetric positive definite (a matrix, or the diagonal of a diagonal one);
        ``inside`` a point strictly inside C where the search starts, or a function that
        returns one (called only when an interior-point solve is needed); ``slot``: which of
        a law's projections this is (the combined law projects Θ_d and Θ̂_c each sample: each
        keeps its own faces); ``member``: :meth:`membership` of y when the caller has it.

        With a diagonal S the problem splits: coordinates outside any body are clipped (exact),
        each body is solved alone. A body, or a non-diagonal S, is solved by a log-barrier
        interior-point method (damped Newton steps with a line search that keeps them feasible;
        Boyd & Vandenberghe, *Convex Optimization*, §11.3) until the barrier's duality gap is
        1e-7 of the objective, which puts it within about 1e-7 of the projection step's length
        of the exact projection; its result is strictly inside C. Tested against a
        general-purpose solver (``tests/test_adaptation.py``).
        """
        y = np.asarray(y, dtype=float)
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
                x[idx] = _solve(
                    y[idx],
                    S[idx],
                    self.lo[idx],
                    self.hi[idx],
                    [(_R10, off)],
                    inside,
                    idx,
                    memo,
                    known,
                )
            return x
        lmis = [(idx, off) for _, idx, off in self.bodies]
        return _solve(y, S, self.lo, self.hi, lmis, inside, None)


_R10 = np.arange(10)


def _solve(y, S, lo, hi, lmis, inside, sub, memo=None, known=None):
    """Project y (a body's block ``sub`` of the whole vector, or all of it) onto box ∩ LMIs,
    trying the exact solvers from the cheapest: y itself when inside; for one body in a diagonal
    metric the face solves (the kept face, :func:`_face_project`, :func:`_face_ranks`) and
    else the interior-point method; otherwise (several bodies, or a metric that is not
    diagonal) the KKT Newton solve on the face of any rank (:func:`_kkt_project`), with the
    bounds y violates held (and released when their multiplier says they are not active, more
    held when the solution crosses them), and the interior-point method when these fail their
    optimality checks. ``known``, for
    one body: (y in the box, or None when not known; whether y violates the body's LMI) from
    :meth:`ConvexSet.membership`."""
    if known is not None and known[0] is not None:
        in_box = known[0]
    else:
        in_box = not ((y < lo).any() or (y > hi).any())
    if known is not None:
        bad = lmis if known[1] else []
    else:
        bad = [
            (idx, off)
            for idx, off in lmis
            if dpotrf(PSEUDO_MAP.dot(y[idx] - off).reshape(4, 4), lower=1, clean=0)[1]
        ]
    if in_box and not bad:
        return y.copy()
    if sub is not None and S.ndim == 1:
        visited: list[tuple[np.ndarray, np.ndarray]] = []
        x = None
        if memo:  # the face of the body's last projection first
            x = _face_at(y, S, lo, hi, lmis[0][1], *memo["face"])
        if x is None:
            x = _face_project(y, S, lo, hi, lmis[0][1], visited, memo)
        if x is None:
            x = _face_ranks(y, S, lo, hi, lmis[0][1], visited, memo)
        if x is not None:
            return x
        # the face solves failed: the 10-parameter KKT solves below would find the projection
        # in 3 of 1122 tries (9 ms each) on UR10 under the 0.1 s lag, the one case measured
        # that gets here, where the interior-point method takes ~17 ms: it goes there at once
        return _barrier_fallback(y, S, lo, hi, lmis, inside, sub)
    if in_box:
        x = _kkt_project(y, S, lo, hi, lmis, bad)
        if x is not None:
            return x
    else:  # the bounds y violates held at their value, the LMIs of the clipped point active
        xc = np.minimum(np.maximum(y, lo), hi)
        bad = [
            (idx, off)
            for idx, off in lmis
            if dpotrf(PSEUDO_MAP.dot(xc[idx] - off).reshape(4, 4), lower=1, clean=0)[1]
        ]
        fix = np.flatnonzero((y < lo) | (y > hi))
        for _ in range(3 if bad else 0):  # active set: release a held bound that is not active
            release: list[int] = []
            x = _kkt_project(y, S, lo, hi, lmis, bad, fix=fix, release=release, grow=True)
            if x is not None:
                return x
            if not fix.size:
                break
            # release the held bounds that are not active (all of them if the solve failed)
            fix = np.setdiff1d(fix, release) if release else fix[:0]
    return _barrier_fallback(y, S, lo, hi, lmis, inside, sub)


def _barrier_fallback(y, S, lo, hi, lmis, inside, sub):
    start = inside() if callable(inside) else inside
    start = start if sub is None else start[sub]
    Sm = np.diag(S) if S.ndim == 1 else S
    return _barrier_project(y, Sm, lo, hi, lmis, start)


def _barrier_terms(x, lo, hi, lmis, fin_lo, fin_hi):
    """φ, ∇φ, ∇²φ of the log barrier at x and the Cholesky factors of the LMIs, or None when x
    is not strictly feasible."""
    n = x.size
    phi = 0.0
    g = np.zeros(n)
    H = np.zeros((n, n))
    if fin_lo.any():
        d = x[fin_lo] - lo[fin_lo]
        if (d <= 0).any():
            return None
        phi -= float(np.log(d).sum())
        g[fin_lo] -= 1.0 / d
        H[fin_lo, fin_lo] += 1.0 / d**2
    if fin_hi.any():
        d = hi[fin_hi] - x[fin_hi]
        if (d <= 0).any():
            return None
        phi -= float(np.log(d).sum())
        g[fin_hi] += 1.0 / d
        H[fin_hi, fin_hi] += 1.0 / d**2
    factors = []
    for idx, off in lmis:
        A = (PSEUDO_MAP @ (x[idx] - off)).reshape(4, 4)
        L, info = dpotrf(A, lower=1, clean=1)
        dg = np.diag(L)
        if info != 0 or (dg <= 0).any():
            return None
        phi -= 2.0 * float(np.log(dg).sum())
        Linv = dtrtri(L, lower=1)[0]
        factors.append(Linv)
        Ainv = Linv.T.dot(Linv)
        G = np.matmul(Ainv, _E)  # A⁻¹ E_k
        g[idx] -= np.einsum("kaa->k", G)
        H[np.ix_(idx, idx)] += np.einsum("kab,lba->kl", G, G)
    return phi, g, H, factors


def _max_step(x, dx, lo, hi, lmis, fin_lo, fin_hi, factors) -> float:
    """The largest α with x + α dx still in the closure of the barrier's domain."""
    a = math.inf
    if fin_lo.any():
        d = dx[fin_lo]
        neg = d < 0
        if neg.any():
            a = min(a, float(((lo[fin_lo] - x[fin_lo])[neg] / d[neg]).min()))
    if fin_hi.any():
        d = dx[fin_hi]
        pos = d > 0
        if pos.any():
            a = min(a, float(((hi[fin_hi] - x[fin_hi])[pos] / d[pos]).min()))
    for (idx, _), Linv in zip(lmis, factors, strict=True):
        dA = (PSEUDO_MAP @ dx[idx]).reshape(4, 4)
        lam = float(np.linalg.eigvalsh(Linv.dot(dA).dot(Linv.T))[0])  # A + α dA ⪰ 0 iff ...
        if lam < 0:
            a = min(a, -1.0 / lam)
    return a


_GT = np.einsum("ak,bk->abk", PSEUDO_MAP, PSEUDO_MAP)  # Σ_k M[a,k] M[b,k] s_k = _GT @ s


def _face_project(y, S, lo, hi, off, visited=None, memo=None):
    """The projection of one body in a diagonal metric S onto box ∩ {P(x − f) ⪰ 0} when one,
    two or three eigenvalues of the pseudo-inertia bind (faces of rank two and three by
    :func:`_face_newton_rank`, when the rank-one solution is not in the cone): the usual case
    (a step pushed the body just outside the cone, or its mass past a bound), solved on
    4-vectors instead of the 10-parameter KKT system of :func:`_kkt_project`.

    An active-set method on the box: coordinates that y violates are fixed at their bound
    (S⁻¹_k = 0 for a fixed k below); a free one that the solution pushes out of the box is fixed
    and the solve repeated. With the smallest eigenvalue of P(x − f) active (unit eigenvector v)
    the optimality conditions are x = y + ω S⁻¹ Mᵀ vec(v vᵀ), ω ≥ 0, P(x − f) v = 0. Writing
    G(X) = P(S⁻¹ Mᵀ vec X) (a linear map of 4×4 matrices) and Y = P(y − f), this is the small
    nonlinear eigenproblem (Y + ω G(v vᵀ)) v = δ v, vᵀv = 1 (:func:`_face_newton`; δ = 1e-12 ‖Y‖
    lands the result just inside the cone). Returns None unless every KKT condition holds (ω ≥ 0,
    the multipliers of the fixed bounds ≥ 0, x in the box and the cone), so the caller can fall
    back to the general solvers; a returned x is the exact projection (the problem is convex, so
    these conditions are sufficient). ``visited`` (a list) receives each held set it tried, as
    (held at lo, held at hi); ``memo`` (a dict kept per body) the face it returns, as
    ``memo["face"] = (rank, held at lo, held at hi)`` (see :func:`_face_at`)."""
    hold_lo, hold_hi = y < lo, y > hi
    freed = False
    for _ in range(6):  # active set on the box
        hold = hold_lo | hold_hi
        held = bool(hold.any())
        if visited is not None:
            visited.append((hold_lo, hold_hi))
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
            a = _face_multipliers(Y, w, V, Gt, 1)
            if a is not None:
                x = base + si * a
                if _cone_ok(x, off):
                    checked, rank = True, 1
                else:
                    a = None  # not the smallest eigenvector's face
            if a is None and (freed or not held):
                # with bounds held, a failed rank-one face is most often a wrong active set
                # (measured on a UR5 transient: 94 of 121 rank-two solves under held bounds
                # found no face); the box is freed first, the faces of rank two and three tried
                # after (rank three: P(x − f) a point mass, where the indirect law's estimate of
                # the xArm7's last link sits — slow inertias, fast mass and first moments)
                for r in (2, 3):
                    ar = _face_multipliers(Y, w, V, Gt, r, (y, S, off, base, hold))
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
            memo["face"] = (rank, hold_lo, hold_hi)
        return x
    return None


def _face_ranks(y, S, lo, hi, off, visited, memo=None):
    """After :func:`_face_project` failed: the faces of rank two and three, each with its own
    active set on the box (:func:`_face_search`) started from the held sets the face solve
    visited (the two largest, and the largest with each of its bounds released in turn) —
    where the estimate is pressed into several bounds at once (UR10 with 0.1 kg m² drives
    under the paper's 0.1 s lag: its last link's inertia bounds and mass held on a face of
    rank two), whose mixed search over ranks cycled and left 440 of 2.3 thousand projections
    of a 3 s run to the interior-point method (~20 ms each; 42 with these starts). Each start
    gets four steps of the low-rank solve alone, rank three only the visited sets (every face
    these found on UR10 was of rank two, in at most three steps): a failed call costs ~5 ms
    (median; 16 ms at most), and that 3 s run takes 3.3 s instead of 19.1 s without this
    search (the bare UR10, where it finds one in nine, 12.9 s instead of 14.7 s)."""
    starts, seen = [], set()

    def add(hold_lo, hold_hi):
        key = hold_lo.tobytes() + hold_hi.tobytes()
        if key not in seen:
            seen.add(key)
            starts.append((hold_lo, hold_hi))

    ordered = sorted(visited, key=lambda h: -int((h[0] | h[1]).sum()))
    for hold_lo, hold_hi in ordered[:2]:
        add(hold_lo, hold_hi)
    n_visited = len(starts)
    if ordered:  # the largest with one bound released: a bound y crosses need not be active,
        # and at a wrong held set the face solve does not converge, so its multiplier's sign
        # cannot say which (UR10 above: y crosses four inertia bounds, three are active)
        hold_lo, hold_hi = ordered[0]
        for k in np.flatnonzero(hold_lo | hold_hi):
            drop = np.arange(hold_lo.size) != k
            add(hold_lo & drop, hold_hi & drop)
    for rank in (2, 3):
        # rank three from the visited sets only: the released ones never found a face of rank
        # three in the runs measured (all their finds were of rank two)
        for hold_lo, hold_hi in starts if rank == 2 else starts[:n_visited]:
            # the low-rank solve only (it found every face the (V, Ω) one did), four steps
            # (the faces found on UR10 took at most three): a start is cheap to give up on
            x = _face_search(y, S, lo, hi, off, rank, hold_lo, hold_hi, memo, 4, False)
            if x is not None:
                return x
    return None


def _face_search(y, S, lo, hi, off, rank, hold_lo, hold_hi, memo=None, steps=8, fallback=True):
    """The projection on a face of the given rank (0: the cone does not bind) by an active set
    on the box from the held bounds given — those the solution crosses held, those whose
    multiplier has the wrong sign released, at most ``steps`` solves —, every KKT condition
    checked, else None; ``memo`` receives the face found; ``fallback``: see
    :func:`_face_multipliers`."""
    hold_lo, hold_hi = hold_lo.copy(), hold_hi.copy()
    for _ in range(steps):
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
            a = _face_multipliers(Y, w, V, _face_map(si), rank, face, fallback)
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
            memo["face"] = (rank, hold_lo, hold_hi)
        return x
    return None


def _face_at(y, S, lo, hi, off, rank, hold_lo, hold_hi):
    """The projection if it lies on the given face — the bounds ``hold_lo``/``hold_hi`` held
    and ``rank`` eigenvalues of P(x − f) at 0 (0: the cone does not bind) — else None: one
    solve of :func:`_face_search`, no active-set steps. A body that rides a face from sample
    to sample (the xArm7's last link, on a face of rank three with its mass bound held) is
    projected by one solve instead of a search over held sets and ranks."""
    return _face_search(y, S, lo, hi, off, rank, hold_lo, hold_hi, steps=1)


def _cone_ok(x, off) -> bool:
    """P(x − f) ≻ 0 (a Cholesky factor exists)."""
    return dpotrf(PSEUDO_MAP.dot(x - off).reshape(4, 4), lower=1, clean=0)[1] == 0


def _face_multipliers(Y, w, V, Gt, rank: int, face=None, fallback=True):
    """Mᵀ vec(V Ω Vᵀ), what the face of the given rank adds to the held point (x = base + S⁻¹
    times it; on a held coordinate, its entry is that bound's multiplier plus S (b − y)), by
    :func:`_face_newton` or, for a face of rank two or three, :func:`_face_lowrank` (``face`` =
    (y, S, f, base, held)) and :func:`_face_newton_rank` when that does not converge (or, with
    bounds held, finds a multiplier that is not ⪰ 0; not with ``fallback=False``); None when
    the solve fails or its multipliers are not ⪰ 0."""
    if rank > 1 and face is not None:
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging Newton: None below
            a = _face_lowrank(*face[:3], rank, w, V, *face[3:])
        if a is not None:
            Z = PSEUDO_INV.T.dot(a).reshape(4, 4)  # the multiplier: Mᵀ vec(Z) = a
            if dsyevd(Z, compute_v=0, lower=1)[0][0] >= -1e-10 * float(np.abs(Z).max()):
                return a
            if not face[4].any():
                # converged with no bound held: the multiplier decides. Where it is not ⪰ 0
                # the (V, Ω) solve did not find the face either (none of 8 such solves in
                # five 3 s runs on UR5, Panda and xArm7, against 100 where both found it and
                # 18 where only this one did): not tried again (~0.4 ms off the slowest steps)
                return None
        if not fallback:
            return None
    if rank == 1:
        sol = _face_newton(Y, w, V, Gt)
        if sol is None or sol[0] < 0.0:
            return None
        return sol[0] * PSEUDO_MAP.T.dot(np.outer(sol[1], sol[1]).ravel())
    sol = _face_newton_rank(Y, w, V, Gt, rank)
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


def _face_newton_rank(Y, w, V, Gt, r: int, *, tol=1e-8):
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
    not converge. (On a UR5 transient this, the box freed before the rank-two face is tried
    and at most 12 rank-one steps took the binding projection from ~1.7 ms to ~0.4 ms.)"""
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
    for _ in range(20):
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


def _face_lowrank(y, S, off, rank, w, V, base=None, held=None, *, tol=1e-8, iters=12):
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
    the rest of the KKT conditions are those of :func:`_face_project`. Measured on UR5's and
    the Panda's binding samples: the same points as :func:`_face_newton_rank` to 1.5e-15 in
    5–7 steps, 2–3× faster (~140 µs against 250–450 µs).

    With bounds held (``held``, at their values in ``base``; w, V then Y's at ``base``) the
    problem gains the equality constraints x_H(U) = b_H: Newton on its KKT system,
    Jᵀ a = 0 with a_F = S_F (x_F − y_F) and a_H the held coordinates' unknowns (each that
    bound's multiplier plus S (b − y)), and x_H(U) = b_H — an (4k + h)-square system, solved
    as it is (indefinite); the result is returned as a (x_H snapped to b_H by the caller's
    x = base + S⁻¹ a, which leaves a_H out); a_H starts at the least-squares minimiser of
    ‖Jᵀ a‖ at the start U. On the xArm7's binding samples with the mass bound held: the same
    points as :func:`_face_newton_rank` on all 604, in 4–10 steps, ~100–230 µs against
    ~300."""
    if held is not None and held.any():
        return _face_lowrank_held(y, S, off, rank, w, V, base, held, tol, iters)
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
            G = np.outer(g, g * (float(Hg.trace()) / (n * float(g.dot(g)))))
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


def _face_lowrank_held(y, S, off, rank, w, V, base, held, tol, iters):
    """:func:`_face_lowrank` with the bounds ``held`` at their values in ``base``."""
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
    B = np.stack([2.0 * PSEUDO_INV[j].reshape(4, 4).dot(U).ravel() for j in hi], axis=1)
    aH = -np.linalg.lstsq(B, gF, rcond=None)[0]
    K = np.zeros((n + h, n + h))
    Kv = K[:n, :n].reshape(4, k, 4, k)
    rhs = np.empty(n + h)
    gd = np.empty((4, 2))
    for _ in range(iters):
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
            scale = max(float(Hg.trace()), 1e-300) / (n * float(g.dot(g)))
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
    them took ~60 µs of a ~400 µs rank-two solve), and the constant matrix T with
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


def _face_newton(Y, w, V, Gt, *, tol=1e-8):
    """Newton's method on (Y − δ I + ω G(v vᵀ)) v = 0, ½ (vᵀv − 1) = 0 in (v, ω), from the
    smallest eigenpair of Y; returns (ω, v), or None when it does not converge. It stops after a
    step below 1e-8 (relative), which quadratic convergence makes ~1e-16 from the solution. At
    most 12 steps: on a UR5 transient 134 of 228 solves converged in 2–6 steps, 58 took 9–29 and
    36 none in 30; the long ones are left to the rank-two face and the general solvers, which
    is cheaper than iterating on (with 8 steps a 6 s UR5 run needed 4 interior-point solves,
    with 12 none)."""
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


def _kkt_project(y, S, lo, hi, lmis, active, fix=(), release=None, grow=False):
    """The projection when y is inside the bounds and only LMIs bind (the usual case: one step
    pushed a body just outside the consistent cone).

    On a face of the cone where the r smallest eigenvalues of P_b(x) equal ε_b (eigenvectors
    V_b), optimality is S (x − y) = Σ_b Mᵀ vec(Z_b), Z_b = V_b Ω_b V_bᵀ with Ω_b ⪰ 0, and
    V_bᵀ P_b(x − f_b) V_b = 0 (f_b the floor body). Newton's method on these equations, with the curvature of
    the eigenspace (eigenvalue perturbation: ∂²/∂x² ⟨Ω, VᵀPV⟩ = 2 Σ_{j∉face} C_j Ω C_jᵀ /
    (ε − λ_j), C_j = Mᵀ vec(v_j V_bᵀ)), converges quadratically. r starts at the number of
    eigenvalues below ε at y and grows while the iterate shows a larger face, or when the solve on
    the smaller face fails its checks (y near a face of higher rank). Returns None
    unless every optimality condition holds at the end (Ω_b ⪰ 0, every bound and LMI), so the
    caller can fall back to the interior-point solve; a returned x is the exact projection
    (the problem is convex, so these conditions are sufficient).

    ``fix``: coordinates held at the bound y violates (equality rows in the Newton system); their
    multipliers must then have the sign of an active bound, else None, with the coordinates
    whose bound is not active appended to ``release``. With ``grow`` the held set is a guess to
    improve: a free coordinate that the solve pushes out of the box is held at that bound too
    and the solve repeated (twice at most), and a held bound whose multiplier has the wrong sign
    first makes the face one rank larger."""
    n = y.size
    fix = np.asarray(fix, dtype=int)
    upper = y[fix] > hi[fix]
    xfix = np.minimum(np.maximum(y[fix], lo[fix]), hi[fix])
    MT = PSEUDO_MAP.T
    Sm = S if S.ndim == 2 else np.diag(S)
    scale = 1.0 + float(np.abs(y).max())
    ranks = []
    y0 = y.copy()
    y0[fix] = xfix
    for idx, off in active:
        w = np.linalg.eigvalsh((PSEUDO_MAP.dot(y0[idx] - off)).reshape(4, 4))
        ranks.append(max(1, int((w < 0).sum())))
    added = 0  # times a solve pushed free coordinates out of the box (``grow``)
    for _attempt in range(8):
        x = y0.copy()
        Z = [np.zeros((4, 4)) for _ in active]
        lam = np.zeros(fix.size)  # multipliers of the held bounds
        regrow = converged = False
        for it in range(40):
            H = Sm.copy()
            r1 = Sm.dot(x - y)
            r1[fix] -= lam
            cols, r2, faces = [], [], []
            for j, (idx, off) in enumerate(active):
                r = ranks[j]
                w, V = np.linalg.eigh((PSEUDO_MAP.dot(x[idx] - off)).reshape(4, 4))
                if it >= 2 and r < 3 and w[r] < 0:  # the face has more than r directions
                    ranks[j] += 1
                    regrow = True
                    break
                Vr, Vo = V[:, :r], V[:, r:]
                Om = Vr.T.dot(Z[j]).dot(Vr)
                Z[j] = Vr.dot(Om).dot(Vr.T)  # the dual lives on the current face only
                r1[idx] -= MT.dot(Z[j].ravel())
                target = 1e-12 * max(float(w[3]), 1e-300)  # land just inside
                for a_ in range(r):
                    for b_ in range(a_, r):
                        col = np.zeros(n)
                        col[idx] = MT.dot(np.outer(Vr[:, a_], Vr[:, b_]).ravel())
                        cols.append(col)
                        r2.append(w[a_] - target if a_ == b_ else 0.0)
                if np.abs(Om).max() > 0.0:
                    for jj in range(4 - r):
                        C = MT.dot(np.einsum("a,bk->abk", Vo[:, jj], Vr).reshape(16, r))
                        H[np.ix_(idx, idx)] -= (2.0 / (0.0 - w[r + jj])) * C.dot(Om).dot(C.T)
                faces.append((Vr, r))
            if regrow:
                break
            for k in fix:  # x_k = its bound (already so: x starts there and the row keeps it)
                col = np.zeros(n)
                col[k] = 1.0
                cols.append(col)
                r2.append(0.0)
            A = np.array(cols).T  # n × q
            q = A.shape[1]
            res = max(float(np.abs(r1).max()), float(np.abs(r2).max()))
            if it > 0 and res <= 1e-13 * scale:
                converged = True
                break
            K = np.block([[H, -A], [A.T, np.zeros((q, q))]])
            try:
                d = np.linalg.solve(K, -np.concatenate([r1, r2]))
            except np.linalg.LinAlgError:
                return None
            x = x + d[:n]
            k = 0
            for j, (Vr, r) in enumerate(faces):  # Z += V dΩ Vᵀ, dΩ from the step's multipliers
                dOm = np.zeros((r, r))
                for a_ in range(r):
                    for b_ in range(a_, r):
                        v = d[n + k] * (1.0 if a_ == b_ else 0.5)
                        dOm[a_, b_] = dOm[b_, a_] = v
                        k += 1
                Z[j] = Z[j] + Vr.dot(dOm).dot(Vr.T)
            lam = lam + d[n + k :]
        if regrow:
            continue
        dual_ok = converged and all(  # Ω ⪰ 0 (the dual of each active LMI)
            np.linalg.eigvalsh(Vr.T.dot(Zj).dot(Vr))[0]
            >= -1e-10 * max(1.0, float(np.abs(Vr.T.dot(Zj).dot(Vr)).max()))
            for (Vr, _), Zj in zip(faces, Z, strict=True)
        )
        if not dual_ok or _cone_violated(x, lmis):
            if min(ranks) >= 3:
                return None
            ranks = [min(3, r + 1) for r in ranks]  # a face of higher rank: y sat near one
            continue
        if fix.size:
            if float(np.abs(x[fix] - xfix).max()) > 1e-12 * scale:
                return None  # a (near) singular step did not hold them: not a solution
            x[fix] = xfix  # held exactly (the Newton steps keep them up to rounding)
        out = (x < lo) | (x > hi)
        if out.any():
            if not grow or added >= 2:
                return None
            new = np.flatnonzero(out)
            up = x[new] > hi[new]
            fix, upper = np.concatenate([fix, new]), np.concatenate([upper, up])
            xfix = np.concatenate([xfix, np.where(up, hi[new], lo[new])])
            y0[new] = xfix[-new.size :]
            added += 1
            continue
        tol = 1e-10 * (1.0 + float(np.abs(lam).max(initial=0.0)))
        wrong = ((lam > tol) & upper) | ((lam < -tol) & ~upper)
        if wrong.any() and grow and min(ranks) < 3:
            # held bounds the caller names (not y's): the face may be larger first
            ranks = [min(3, r + 1) for r in ranks]
            continue
        if wrong.any():  # a held bound pulls the wrong way: it is not active
            if release is not None:
                release.extend(int(k) for k in fix[wrong])
            return None
        return x
    return None


def _cone_violated(x, lmis) -> bool:
    return any(
        dpotrf(PSEUDO_MAP.dot(x[idx] - off).reshape(4, 4), lower=1, clean=0)[1] for idx, off in lmis
    )


def _barrier_project(y, S, lo, hi, lmis, inside, *, rtol=1e-7, mu=20.0):
    fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
    m = int(fin_lo.sum() + fin_hi.sum()) + 4 * len(lmis)
    if m == 0:
        return y.copy()
    x = np.array(inside, dtype=float)
    terms = _barrier_terms(x, lo, hi, lmis, fin_lo, fin_hi)
    if terms is None:
        raise ParameterError(
            "projection: the starting estimate is not strictly inside the set (internal error: "
            "the set has no interior near it)"
        )

    def f0(z):
        d = z - y
        return 0.5 * float(d @ S @ d)

    t = m / max(f0(x), 1e-300)
    for _ in range(100):
        stuck = False
        for _ in range(60):  # centering: damped Newton on t f0 + φ
            phi, g, H, factors = terms
            grad = t * (S @ (x - y)) + g
            hess = t * S + H
            try:
                dx = -scipy.linalg.cho_solve(scipy.linalg.cho_factor(hess), grad)
            except np.linalg.LinAlgError:
                dx = -np.linalg.lstsq(hess, grad, rcond=None)[0]
            lam2 = float(-grad @ dx)
            if lam2 < 1e-10:
                break
            F = t * f0(x) + phi
            a = min(1.0, 0.99 * _max_step(x, dx, lo, hi, lmis, fin_lo, fin_hi, factors))
            new = None
            while a > 1e-16:
                z = x + a * dx
                nt = _barrier_terms(z, lo, hi, lmis, fin_lo, fin_hi)
                if nt is not None and t * f0(z) + nt[0] <= F - 0.25 * a * lam2:
                    new = (z, nt)
                    break
                a *= 0.5
            if new is None:
                stuck = True  # rounding limits the centering: x is as good as it gets
                break
            x, terms = new
        # on the central path the distance to the projection is about m / (t f0) of the
        # projection step (measured), so this is a relative accuracy of about rtol
        if stuck or m / t < rtol * max(f0(x), 1e-300):
            break
        t *= mu
    return x
