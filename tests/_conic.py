"""An independent reference for the projection onto one body's consistent set and a box: a
conic solve written here, not with pinadapt.control.projection's formulation or settings."""

from __future__ import annotations

import math

import numpy as np

from pinadapt.model import physical


def _svec_map() -> np.ndarray:
    rows = []
    for j in range(4):
        for i in range(j + 1):
            r = np.zeros(16)
            r[4 * i + j] = r[4 * j + i] = 1.0 if i == j else math.sqrt(0.5)
            rows.append(r)
    return np.array(rows) @ physical.PSEUDO_MAP


def independent_projection(y, S, lo, hi, floor, tols=(1e-12, 1e-11, 1e-10, 1e-9)):
    """Clarabel on the projection as written here, with equilibration and iterative refinement,
    in the variable u = √S ⊙ (x − y): an interior-point method, so it stops a few 1e-6
    (relative) from the solution on these problems, whose metric spans five decades — a check
    of the point to that accuracy. Only a solve that Clarabel calls solved is an answer: at the
    first tolerance of ``tols`` it reaches (on some problems it only comes near 1e-12 and says
    so, "AlmostSolved", and its point is then 1e-4 off)."""
    import clarabel
    import scipy.sparse as sp

    sv = _svec_map()
    r = 1.0 / np.sqrt(S)  # x = y + r ⊙ u
    fl, fh = np.isfinite(lo), np.isfinite(hi)
    D = np.diag(r)
    A = sp.csc_matrix(np.vstack([-D[fl], D[fh], -sv * r]))
    b = np.concatenate([(y - lo)[fl], (hi - y)[fh], sv @ (y - floor)])
    cones = [clarabel.NonnegativeConeT(int(fl.sum() + fh.sum())), clarabel.PSDTriangleConeT(4)]
    statuses = []
    for tol in tols:
        s = clarabel.DefaultSettings()
        s.verbose = False
        s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = tol
        s.max_iter = 200
        sol = clarabel.DefaultSolver(
            sp.identity(10, format="csc"), np.zeros(10), A, b, cones, s
        ).solve()
        if str(sol.status) == "Solved":
            return y + r * np.array(sol.x)
        statuses.append(f"{sol.status} at {tol:g}")
    raise AssertionError(f"the independent conic solve did not solve: {', '.join(statuses)}")
