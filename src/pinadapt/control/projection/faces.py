"""The face solves: the projection onto a box in a full metric by its active set, and onto a
body's set on a face of the 4×4 PSD cone (rank one to three), by Newton and Gauss–Newton steps
on the pseudo-inertia's eigenproblem with the box's bounds held or released — each iteration
paid from the step's work.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.linalg.lapack import dposv as _dposv
from scipy.linalg.lapack import dpotrf, dsyevd

from pinadapt.control.projection.work import COST, Work
from pinadapt.model.physical import PSEUDO_INV, PSEUDO_MAP


def box_project(y, S, lo, hi, x=None, work=None):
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


_GT = np.einsum("ak,bk->abk", PSEUDO_MAP, PSEUDO_MAP)  # Σ_k M[a,k] M[b,k] s_k = _GT @ s


def face_project(y, S, lo, hi, off, memo=None, work=None):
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
    ``memo["face"] = (rank, held at lo, held at hi, x, the face's multipliers a)`` (see
    :func:`face_at`)."""
    work = Work() if work is None else work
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
                if cone_ok(x, off):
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
                    if cone_ok(xr, off):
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
        if not checked and not cone_ok(x, off):
            return None  # another face than the smallest eigenvector's
        if memo is not None:
            memo["face"] = (rank, hold_lo, hold_hi, x, a)
        return x
    return None


def face_search(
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
    start_a=None,
):
    """The projection on a face of the given rank (0: the cone does not bind) by an active set
    on the box from the held bounds given — those the solution crosses held, those whose
    multiplier has the wrong sign released, at most ``steps`` solves —, every KKT condition
    checked, else None; ``memo`` receives the face found (and the point); ``fallback``: see
    :func:`_face_multipliers`; ``start``: a point near the solution (the conic solver's) whose
    pseudo-inertia's eigenvectors start the Newton solves of faces of rank two and three (and,
    ``close``, a point as close as the conic solver's, of rank one too); ``start_a``: the
    multipliers of the same face's last solution, which start a rank-one Newton solve at its
    (ω, v) (a body that rides a face moves little from one sample to the next: two or three
    steps instead of up to twelve from the linearised ω)."""
    work = Work() if work is None else work
    warm = None
    newton = None
    if start_a is not None and rank == 1:
        Z = PSEUDO_INV.T.dot(start_a).reshape(4, 4)  # ω v vᵀ
        zd = Z.diagonal()
        om0 = float(zd.sum())
        if om0 > 0.0 and math.isfinite(om0):
            k = int(zd.argmax())
            newton = (om0, Z[:, k] / math.sqrt(om0 * Z[k, k]))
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
            a = _face_multipliers(Y, w, V, _face_map(si), rank, face, fallback, work, newton)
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
        if not cone_ok(x, off):
            return None  # the cone (for rank 0 too: the box projection may leave it)
        if memo is not None:
            memo["face"] = (rank, hold_lo, hold_hi, x, a)
        return x
    return None


def face_at(
    y, S, lo, hi, off, rank, hold_lo, hold_hi, last=None, work=None, last_a=None, memo=None
):
    """The projection if it lies on the given face — the bounds ``hold_lo``/``hold_hi`` held
    and ``rank`` eigenvalues of P(x − f) at 0 (0: the cone does not bind) — else None: one
    solve of :func:`face_search`, no active-set steps. A body that rides a face from sample
    to sample (the xArm7's last link, on a face of rank three with its mass bound held) is
    projected by one solve instead of a search over held sets and ranks; ``last``, the point
    that face gave last time, starts the Newton solves of a face of rank two or three (the
    estimate moves little from one sample to the next); ``last_a``, its multipliers, the
    Newton solve of a face of rank one; ``memo`` receives the face and the point found, so
    that the next sample starts from this one."""
    return face_search(
        y,
        S,
        lo,
        hi,
        off,
        rank,
        hold_lo,
        hold_hi,
        memo=memo,
        steps=3,
        fallback=False,
        work=work,
        start=last,
        start_a=last_a,
    )


def cone_ok(x, off) -> bool:
    """P(x − f) ≻ 0 (a Cholesky factor exists)."""
    return dpotrf(PSEUDO_MAP.dot(x - off).reshape(4, 4), lower=1, clean=0)[1] == 0


def _face_multipliers(Y, w, V, Gt, rank: int, face=None, fallback=True, work=None, newton=None):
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
        sol = _face_newton(Y, w, V, Gt, work=work, start=newton)
        if sol is None or sol[0] < 0.0:
            return None
        v = sol[1]
        return sol[0] * PSEUDO_MAP.T.dot((v[:, None] * v).ravel())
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
    Yd = Y - delta * I4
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
    work = Work() if work is None else work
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
    the rest of the KKT conditions are those of ``face_project`` (tests/test_projection.py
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
    EK = _twice_eye(k)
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
        np.add(Hg, (Z[:, None, :, None] * EK).reshape(n, n), out=H)  # + 2 Z ⊗ I_k
        if k == 2:  # the gauge U R(φ): a null direction of H at the face
            gd[:, 0] = U[:, 1]
            gd[:, 1] = -U[:, 0]
            g = gd.ravel()
            gg = float(g.dot(g))
            if not gg > 0.0:  # U = 0: no gauge direction, and no face of this rank
                return None
            G = g[:, None] * (g * (float(Hg.trace()) / (n * gg)))
            H += G
        d, info = _dposv(H, grad)[1:]
        if info != 0:  # not definite: the Gauss–Newton step
            if k == 2:
                Hg += G
            Hg.flat[:: n + 1] += 1e-13 * float(Hg.trace())
            d, info = _dposv(Hg, grad)[1:]
            if info != 0:
                return None
        if not math.isfinite(float(d.dot(d))):  # a finite step keeps U finite
            return None
        U = U - d.reshape(4, k)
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
    KU = K[:n, :n]
    EK = _twice_eye(k)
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
        np.add(Hg, (Z[:, None, :, None] * EK).reshape(n, n), out=KU)  # + 2 Z ⊗ I_k
        if k == 2:  # the gauge, as in _face_lowrank (x_H does not see it either)
            gd[:, 0] = U[:, 1]
            gd[:, 1] = -U[:, 0]
            g = gd.ravel()
            gg = float(g.dot(g))
            if not gg > 0.0:  # U = 0: no gauge direction, and no face of this rank
                return None
            scale = max(float(Hg.trace()), 1e-300) / (n * gg)
            KU += g[:, None] * (g * scale)
        JH = J[hi]
        K[:n, n:] = JH.T
        K[n:, :n] = JH
        rhs[:n] = 2.0 * Z.dot(U).ravel()
        rhs[n:] = xm[hi] - bd
        d, info = _dgesv(K, rhs)[2:]
        if info != 0 or not math.isfinite(float(d.dot(d))):  # a finite step keeps U, a_H so
            return None
        U = U - d[:n].reshape(4, k)
        aH = aH - d[n:]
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
_TWICE_EYE = {k: (2.0 * np.eye(k))[None, :, None, :] for k in (1, 2, 3)}


def _twice_eye(k: int) -> np.ndarray:
    """2 I_k shaped (1, k, 1, k): Z[:, None, :, None] times it is 2 Z ⊗ I_k as (4, k, 4, k),
    the curvature term of a row-major U's Hessian in one product."""
    return _TWICE_EYE[k]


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


def _face_newton(Y, w, V, Gt, *, tol=1e-8, work=None, start=None):
    """Newton's method on (Y − δ I + ω G(v vᵀ)) v = 0, ½ (vᵀv − 1) = 0 in (v, ω), from the
    smallest eigenpair of Y; returns (ω, v), or None when it does not converge. It stops after a
    step below ``tol`` (relative), or below ``QUADRATIC_TOL`` when that step is also under
    1 % of the one before (the quadratic regime, where the error after a step d is of order
    d²): either puts the result ~1e-12 or less from the solution, and the second saves the
    step that would only confirm it (from the last solution of a face, often two steps instead of
    three). At most 12 steps: on a UR5 transient 134 of 228 solves converged in 2–6 steps, 58 took 9–29 and
    36 none in 30; the long ones are left to the rank-two face and the conic solve, which is
    cheaper than iterating on. ``start``: (ω, v) to start from instead (the last solution of
    the same face), its v turned to the side of Y's smallest eigenvector and its ω the
    linearised step at that v for this Y (the last ω where that is not defined)."""
    v = V[:, 0].copy()
    delta = 1e-12 * max(float(w[3]), 1e-300)
    if start is not None:
        om, v0 = start
        v = v0 if v0.dot(v) >= 0.0 else -v0
        Gv = Gt.dot(v)
        gv = Gv.dot(v)
        curv = float(v.dot(gv).dot(v))
        if curv > 0.0 and math.isfinite(curv):  # ω linearised at the last v, for this Y
            om = (delta - float(v.dot(Y).dot(v))) / curv
    else:
        Gv = Gt.dot(v)
        gv = Gv.dot(v)  # G(v vᵀ)
        curv = float(v.dot(gv).dot(v))
        if not curv > 0.0 or not math.isfinite(curv):
            return None
        om = (delta - float(w[0])) / curv  # the linearised step
    J = np.zeros((5, 5))
    F = np.zeros(5)
    Yd = Y - delta * I4
    before = math.inf  # the last step's size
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
        size = max(abs(d4) / max(abs(om), 1e-300), abs(d0), abs(d1), abs(d2), abs(d3))
        if size <= tol or (size <= QUADRATIC_TOL and size <= 0.01 * before):
            return om, v  # quadratic convergence: the error after this step is ~ size²
        before = size
        Gv = Gt.dot(v)
        gv = Gv.dot(v)
    return None


I4 = np.eye(4)
#: a rank-one face's Newton solve also stops after a step below this that is under 1 % of
#: the one before (see :func:`_face_newton`)
QUADRATIC_TOL = 1e-6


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
