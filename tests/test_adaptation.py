"""Bounded and physically consistent adaptation: the pseudo-inertia, the projection (against a
general-purpose solver), the natural law, and their closed-loop behaviour."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _conic import independent_projection
from _plant import simulate, step_response
from scipy.optimize import minimize

import pinadapt as pa
from pinadapt.control.adaptation import _BADJ, ConvexSet
from pinadapt.model import physical
from pinadapt.sim import PayloadEvent, Scenario, paper_scenario
from pinadapt.sim import simulate as simulate_full
from pinadapt.sim.reference import MultiSine

Q0_PAPER = np.array([-np.pi / 2, 0.57])


# --------------------------------------------------------------------------- physical.py
def test_pseudo_inertia_is_pinocchios():
    rng = np.random.default_rng(0)
    for _ in range(20):
        inertia = pin.Inertia.Random()
        pi = inertia.toDynamicParameters()
        P = pin.PseudoInertia.FromDynamicParameters(pi).toMatrix()
        np.testing.assert_allclose(physical.pseudo_inertia(pi), P, atol=1e-14)
        np.testing.assert_allclose(physical.from_pseudo_inertia(P), pi, atol=1e-13)
        est = physical.read_out(pi)
        assert est.mass == pytest.approx(inertia.mass)
        np.testing.assert_allclose(est.com, inertia.lever, atol=1e-13)
        np.testing.assert_allclose(est.inertia_com, inertia.inertia, atol=1e-13)
    for _ in range(20):  # a cloud of point masses is a physical body
        pts, ms = rng.normal(0, 0.2, (6, 3)), rng.uniform(0.1, 2.0, 6)
        pi = sum(
            pin.Inertia(m, p, np.zeros((3, 3))).toDynamicParameters()
            for m, p in zip(ms, pts, strict=True)
        )
        assert physical.is_consistent(pi) and physical.read_out(pi).consistent
    # inconsistent bodies: negative mass, a negative principal moment, a broken triangle
    base = pin.Inertia(2.0, np.zeros(3), np.diag([0.1, 0.1, 0.1])).toDynamicParameters()
    neg_mass = base.copy()
    neg_mass[0] = -1.0
    triangle = base.copy()
    triangle[9] = 0.3  # I_zz > I_xx + I_yy
    negative_moment = base.copy()
    negative_moment[9] = -0.1
    for bad in (neg_mass, triangle, negative_moment):
        assert not physical.is_consistent(bad)
        assert physical.min_eigenvalue(bad) < 0


def test_natural_law_matrix_is_the_adjoint():
    """tr(B(g) P(δπ)) = gᵀ δπ for every δπ: the natural law cancels sᵀ W Θ̃ in V̇."""
    rng = np.random.default_rng(1)
    for _ in range(10):
        g, dpi = rng.standard_normal(10), rng.standard_normal(10)
        B = (_BADJ @ g).reshape(4, 4)
        np.testing.assert_allclose(B, B.T, atol=1e-15)
        assert np.trace(B @ physical.pseudo_inertia(dpi)) == pytest.approx(g @ dpi, rel=1e-12)


# --------------------------------------------------------------------------- the projection
def _brute_force(y, S, lo, hi, bodies, interior):
    """The projection by SLSQP from several starts (independent of the code under test)."""
    cons = [
        {
            "type": "ineq",
            "fun": lambda x, idx=idx, eps=eps: (
                np.linalg.eigvalsh(physical.pseudo_inertia(x[idx]))[0] - eps
            ),
        }
        for _, idx, eps in bodies
    ]
    f = lambda x: 0.5 * (x - y) @ S @ (x - y)  # noqa: E731
    best = None
    for x0 in (np.clip(y, lo, hi), 0.5 * (lo + hi), interior):
        r = minimize(
            f,
            x0,
            constraints=cons,
            bounds=list(zip(lo, hi, strict=True)),
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 400},
        )
        if best is None or r.fun < best.fun:
            best = r
    return best.x, best.fun


@pytest.mark.parametrize("diagonal", [True, False])
def test_projection_is_the_metric_projection(diagonal):
    """Against SLSQP on random points outside a body's consistent cone and a box."""
    rng = np.random.default_rng(2)
    nominal = pin.Inertia(1.5, np.array([0.0, 0.01, 0.05]), np.diag([0.02, 0.025, 0.015]))
    pi0 = nominal.toDynamicParameters()
    lo = np.array([0.0, -0.5, -0.5, -0.5, 0.0, -0.2, 0.0, -0.2, -0.2, 0.0])
    hi = np.array([5.0, 0.5, 0.5, 0.5, 0.4, 0.2, 0.4, 0.2, 0.2, 0.4])
    bodies = [("b", np.arange(10), 0.1 * pi0)]  # P(x) ⪰ 0.1 P(π0)
    cset = ConvexSet(lo, hi, bodies)
    members = []
    while len(members) < 200:
        pts, ms = rng.normal(0, 0.15, (4, 3)), rng.uniform(0.05, 1.2, 4)
        z = sum(
            pin.Inertia(m, p, np.zeros((3, 3))).toDynamicParameters()
            for m, p in zip(ms, pts, strict=True)
        )
        z = z + 0.3 * pi0  # keeps P(z) ⪰ 0.3 P(π0), inside the floor 0.1 P(π0)
        if cset.contains(z):
            members.append(z)
    checked = 0
    for _ in range(7):
        if diagonal:
            S = np.diag(rng.uniform(0.2, 5.0, 10))
        else:
            A = rng.standard_normal((10, 10))
            S = A @ A.T + 2 * np.eye(10)
        y = pi0 + rng.normal(0, 0.15, 10)
        if cset.contains(y):
            continue
        x = cset.project(y, np.diag(S).copy() if diagonal else S, pi0)
        assert cset.contains(x)
        # the projection's characterisation: (y − x)ᵀ S (z − x) ≤ 0 for every z in C, checked
        # on random members of C (point-mass clouds inside the box, and their mixes with x)
        d = S @ (y - x)
        for z in members:
            zz = z if rng.random() < 0.5 else x + rng.uniform(0, 1) * (z - x)
            lhs = d @ (zz - x)
            assert lhs <= 1e-7 * np.sqrt(d @ np.linalg.solve(S, d) * ((zz - x) @ S @ (zz - x)))
        # and a general-purpose solver (SLSQP, which may stop early or slightly outside C)
        # never finds a closer point
        _, fb = _brute_force(y, S, lo, hi, bodies, pi0)
        f = 0.5 * (x - y) @ S @ (x - y)
        assert f <= fb * (1 + 2e-3)
        checked += 1
    assert checked >= 4


def test_the_face_solves_and_the_conic_solve_agree_on_one_body():
    """The face solves (faces of rank one, two and three) and the conic solve find the same
    point, for pushes just outside the cone and past the mass bounds (the cases a run meets):
    the conic answer within its tolerance (1e-3 of the estimate, in the metric), and the face
    it shows, solved once more from there, the face solves' point to rounding."""
    from pinadapt.control import projection as A
    from pinadapt.control.projection import conic, faces

    rng = np.random.default_rng(5)
    nominal = pin.Inertia(1.5, np.array([0.0, 0.01, 0.05]), np.diag([0.02, 0.025, 0.015]))
    pi0 = nominal.toDynamicParameters()
    floor = 0.1 * pi0
    lo = np.array([1.2, -0.5, -0.5, -0.5, 0.0, -0.2, 0.0, -0.2, -0.2, 0.0])
    hi = np.array([1.8, 0.5, 0.5, 0.5, 0.4, 0.2, 0.4, 0.2, 0.2, 0.4])
    face = face2 = face3 = held = polished = 0
    for _ in range(300):
        S = rng.uniform(0.2, 5.0, 10)
        # a point on the cone's face (the floor plus a rank-three pseudo-inertia), pushed out
        P = physical.pseudo_inertia(pi0 - floor)
        w, V = np.linalg.eigh(P)
        # a face of rank two (as UR5's near-symmetric wrist) or three (a point mass above the
        # floor: the indirect law's estimate of the xArm7's last link)
        rank = int(rng.choice([1, 2, 3], p=[0.45, 0.35, 0.2]))
        w[rng.choice(4, rank, replace=False)] = 0.0
        on = floor + physical.from_pseudo_inertia(V @ np.diag(w) @ V.T)
        y = on + rng.normal(0, 0.02, 10) * np.abs(pi0).clip(0.01)
        if rng.random() < 0.3:
            y[0] = rng.choice([lo[0] - 0.05, hi[0] + 0.05])
        if ConvexSet(lo, hi, [("b", np.arange(10), floor)]).contains(y):
            continue
        xc, (r, h_lo, h_hi) = conic.body_conic(S, lo, hi, floor).solve(y, A.Work())
        xp = None
        for rr in (r, r - 1, r + 1):  # as the projection polishes a conic answer
            if xp is None and 0 <= rr <= 3:
                xp = faces.face_search(
                    y, S, lo, hi, floor, rr, h_lo, h_hi, None, 3, False, None, xc, True
                )
        assert xp is not None
        polished += 1
        assert np.sqrt((xp - xc) @ (S * (xp - xc))) <= 1e-3 * np.sqrt(xp @ (S * xp))
        xf = faces.face_project(y, S, lo, hi, floor)
        if xf is not None:
            face += 1
            face2 += int(rank == 2)
            face3 += int(rank == 3)
            held += int(not (lo[0] < y[0] < hi[0]))
            np.testing.assert_allclose(xf, xp, atol=1e-10 * (1 + np.abs(y).max()), rtol=0)
    assert face >= 150 and face2 >= 40 and face3 >= 20 and held >= 50 and polished >= 200, (
        face,
        face2,
        face3,
        held,
        polished,
    )


#: the body of the face-solve tests: 1.5 kg, its centre of mass 5 cm up, a light inertia
_FACE_BODY = pin.Inertia(
    1.5, np.array([0.0, 0.01, 0.05]), np.diag([0.02, 0.025, 0.015])
).toDynamicParameters()


def _face_case(rng, floor):
    """A projection known by construction: a metric S as anisotropic as the laws' (e^{±1.5σ}),
    a point x* on a face of rank two or three of {P(x − f) ⪰ 0}, a multiplier Z ⪰ 0 on the null
    space of P(x* − f) and a* = Mᵀ vec Z; returns (S, rank, x*, Z, a*)."""
    S = np.exp(rng.normal(0.0, 1.5, 10))
    rank = int(rng.choice([2, 3]))
    w, V = np.linalg.eigh(physical.pseudo_inertia(_FACE_BODY - floor))
    null = rng.choice(4, rank, replace=False)
    w[null] = 0.0
    x_star = floor + physical.from_pseudo_inertia(V @ np.diag(w) @ V.T)
    Vn = V[:, null]
    C = rng.normal(size=(rank, rank))
    Z = Vn @ (C @ C.T + 0.1 * np.eye(rank)) @ Vn.T * rng.uniform(0.005, 0.05)
    return S, rank, x_star, Z, physical.PSEUDO_MAP.T @ Z.ravel()


def test_the_low_rank_face_solve_is_the_gauss_newton_one():
    """Faces of rank two and three with no bound held: Newton on P(x − f) = U Uᵀ + δI
    (_face_lowrank) and Gauss–Newton on (V, Ω) (_face_newton_rank) both find the projection,
    which is known here by construction: y = x* − S⁻¹ Mᵀ vec(Z) with Z ⪰ 0 on the null space
    of P(x* − f) satisfies every KKT condition at x*."""
    from pinadapt.control.projection import faces
    from pinadapt.model.physical import PSEUDO_INV, PSEUDO_MAP

    rng = np.random.default_rng(11)
    floor = 0.1 * _FACE_BODY
    solved = {2: 0, 3: 0}
    both = 0
    for _ in range(100):
        S, rank, x_star, Z, a_star = _face_case(rng, floor)
        y = x_star - a_star / S
        Y = physical.pseudo_inertia(y - floor)
        wy, Vy = np.linalg.eigh(Y)
        assert wy[0] < 0.0  # y is outside the cone
        a = faces._face_lowrank(y, S, floor, rank, wy, Vy)
        b = faces._face_newton_rank(Y, wy, Vy, faces._face_map(1.0 / S), rank)
        tol = 1e-10 * (1 + np.abs(x_star).max())
        Za = None if a is None else (PSEUDO_INV.T @ a).reshape(4, 4)
        if a is not None and np.linalg.eigvalsh(Za)[0] < -1e-10 * np.abs(Za).max():
            a = None  # another stationary point, rejected by the caller (which falls back)
        if a is not None:
            np.testing.assert_allclose(y + a / S, x_star, rtol=0, atol=tol)
            np.testing.assert_allclose(Za, Z, atol=1e-9 * np.abs(Z).max())
            wx = np.linalg.eigvalsh(physical.pseudo_inertia(y + a / S - floor))
            assert wx[0] > 0 and wx[rank - 1] <= 1e-9 * wx[3] < wx[rank]  # on it, inside
            solved[rank] += 1
        if b is not None and np.linalg.eigvalsh(b[0])[0] >= 0.0:  # its multiplier check
            Om, Vr = b
            xg = y + PSEUDO_MAP.T @ (Vr @ Om @ Vr.T).ravel() / S
            np.testing.assert_allclose(xg, x_star, rtol=0, atol=tol)
            both += int(a is not None)
    assert solved[2] >= 20 and solved[3] >= 20 and both >= 30, (solved, both)


def test_the_low_rank_face_solve_with_a_bound_held():
    """The same with the mass held at an upper bound that y crosses (the xArm7's case): y =
    x* − S⁻¹ (Mᵀ vec Z − μ e_m), μ > 0 the bound's multiplier, makes x* the projection onto
    {P(x − f) ⪰ 0, m ≤ m*}. Where the low-rank KKT solve ends with a multiplier ⪰ 0 (as its
    caller checks; else the caller falls back) it is x*, and its entry a_m = μ + S_m (m* − y_m)
    gives the caller the bound's multiplier; the (V, Ω) solve agrees where it converges.
    (Measured on 200 such draws: the low-rank solve finds 85, the (V, Ω) one 67, never one
    the other missed.)"""
    from pinadapt.control.projection import faces
    from pinadapt.model.physical import PSEUDO_INV, PSEUDO_MAP

    rng = np.random.default_rng(12)
    floor = 0.1 * _FACE_BODY
    held = np.zeros(10, dtype=bool)
    held[0] = True
    solved = {2: 0, 3: 0}
    for _ in range(120):
        S, rank, x_star, _, a_star = _face_case(rng, floor)
        mu = abs(a_star[0]) + rng.uniform(0.01, 0.1)
        y = x_star - (a_star - mu * np.eye(10)[0]) / S
        assert y[0] > x_star[0]  # y crosses the bound m ≤ m*
        base = y.copy()
        base[0] = x_star[0]
        Yb = physical.pseudo_inertia(base - floor)
        wb, Vb = np.linalg.eigh(Yb)
        si = np.where(held, 0.0, 1.0 / S)
        a = faces._face_lowrank(y, S, floor, rank, wb, Vb, base, held)
        tol = 1e-10 * (1 + np.abs(x_star).max())
        if a is not None and np.linalg.eigvalsh((PSEUDO_INV.T @ a).reshape(4, 4))[0] >= (
            -1e-10 * np.abs(a).max()
        ):  # as the caller checks: else another stationary point, and the caller falls back
            np.testing.assert_allclose(base + si * a, x_star, rtol=0, atol=tol)
            assert a[0] - S[0] * (x_star[0] - y[0]) == pytest.approx(mu, rel=1e-6)
            solved[rank] += 1
        b = faces._face_newton_rank(Yb, wb, Vb, faces._face_map(si), rank)
        if b is not None and np.linalg.eigvalsh(b[0])[0] >= 0.0:
            xg = base + si * (PSEUDO_MAP.T @ (b[1] @ b[0] @ b[1].T).ravel())
            np.testing.assert_allclose(xg, x_star, rtol=0, atol=tol)
    assert solved[2] >= 15 and solved[3] >= 15, solved


def test_a_light_wrist_projection_holds_a_bound_y_keeps():
    """Recorded on the xArm7 (direct law, projection, pickup plus noise): y breaks only the last
    link's I_zz bound, but the projection also holds the mass bound and sits on a rank-two face
    of the cone. The face search cycles between the held sets {I_zz} and {} (its rank-two Newton
    starts far from the multipliers, ~5 against ~0.03); the conic solve finds the face, and one
    face solve from its answer makes it exact — within a step's default work."""
    from pinadapt.control import projection as A

    y = np.array([3.743085630790451, 0.36530306469031176, -0.03094644655198713,
                  0.11459110208309703, 0.032281021262007915, 0.0017914344928951673,
                  0.03998588854788264, -0.008418619828223659, 0.0033436190695987685,
                  0.08554065346649017])  # fmt: skip
    S = np.array([0.03859131523645236, 2.327667701771064, 64.74283199108453,
                  2.1409612211030193, 141.28321302642922, 408.5141197936045, 138.20448511246792,
                  145.39910271241257, 123.32204811846997, 123.18217412654235])  # fmt: skip
    lo = np.array([0.0, -0.93875, -0.93875, -0.93875, 0.0, -0.11734375, 0.0, -0.11734375,
                   -0.11734375, 0.0])  # fmt: skip
    hi = np.array([3.755, 0.93875, 0.93875, 0.93875, 0.2346875, 0.11734375, 0.2346875,
                   0.11734375, 0.11734375, 0.008644672333790439])  # fmt: skip
    off = np.array([0.017, 0.0, -0.00011509, -0.00018666, 1.21286861e-05, 0.0, 7.9195268e-06,
                    0.0, -1.6236882e-06, 1.39791593e-05])  # fmt: skip
    inside = 2.0 * off  # the nominal link (the floor is half of it)
    cset = ConvexSet(lo, hi, [("link7", np.arange(10), off)])
    assert not cset.contains(y) and list(np.flatnonzero((y < lo) | (y > hi))) == [9]
    from pinadapt.control.adaptation import DEFAULT_WORK

    x = cset.project(y, S, inside, fallback=None, work=A.Work(DEFAULT_WORK))
    assert cset.contains(x) and cset.stats.budget_misses == 0
    assert cset.stats.conic == 1 and cset.stats.polished == 1
    assert x[0] == hi[0] and x[9] == hi[9]  # both bounds held exactly
    w = np.linalg.eigvalsh(physical.pseudo_inertia(x - off))
    assert w[1] <= 1e-9 * w[3] < w[2]  # a face of rank two
    xb = independent_projection(y, S, lo, hi, off)
    step = np.sqrt((xb - y) @ (S * (xb - y)))
    assert np.sqrt((x - xb) @ (S * (x - xb))) <= 1e-5 * step
    f = lambda z: float((z - y) @ (S * (z - y)))  # noqa: E731
    assert f(x) <= f(xb) * (1 + 1e-9)


def test_the_face_kept_between_samples_is_only_a_start():
    """Each body keeps the face of its last projection (rank, held bounds) and tries it first
    (:func:`pinadapt.control.projection.faces.face_at`); a reset forgets it, so a reset run repeats the first
    bit for bit, and projecting with the face forgotten gives the same point."""
    robot = pa.load_robot("xarm7")
    sc = Scenario((PayloadEvent(0.2, pa.Payload(3.5, [0, 0, 0.05])),))
    ctrl = pa.make_controller("indirect", robot)  # projection, its default off the reference arm
    first = simulate_full(ctrl, MultiSine(), scenario=sc, T=0.6)
    cset = ctrl.rule.set
    assert first.ok and first.diagnostics["kept_face"] > 0, "a body's face was kept and used"
    ctrl.reset()
    assert not cset._memo
    again = simulate_full(ctrl, MultiSine(), scenario=sc, T=0.6)
    np.testing.assert_array_equal(again.tau, first.tau)
    # the kept face against none: the same projection
    rng = np.random.default_rng(3)
    theta = again.signals["theta_hat"][-1]
    S = ctrl.rule.S
    for _ in range(20):
        y = theta + rng.normal(0, 0.02, theta.size) * np.abs(theta).clip(1e-3)
        if cset.contains(y):
            continue
        kept = cset.project(y, S, ctrl.rule._start(theta))
        cset.forget()
        fresh = cset.project(y, S, ctrl.rule._start(theta))
        np.testing.assert_allclose(kept, fresh, rtol=0, atol=1e-9 * (1 + np.abs(y).max()))


def test_box_only_projection_is_clipping_in_a_diagonal_metric():
    cset = ConvexSet(np.array([0.0, 0.0, -13.0]), np.array([32.0, 6.0, 13.0]))
    y = np.array([40.0, -1.0, 5.0])
    np.testing.assert_array_equal(cset.project(y, np.array([1.0, 2.0, 3.0]), None), [32, 0, 5])


# --------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("law", ["direct", "composite", "combined", "indirect"])
def test_inactive_bounds_give_the_gradient_torques(law):
    """Bounds that the §6 run never reaches: the torques are the gradient law's to 1e-12."""
    grad = pa.make_controller(law, "two-link")
    proj = pa.make_controller(
        law, "two-link", adaptation="projection", theta_min=-1e3, theta_max=1e3
    )
    kw = {"scenario": paper_scenario("ideal"), "T": 6.0, "q0": Q0_PAPER}
    r1, r2 = simulate_full(grad, **kw), simulate_full(proj, **kw)
    assert r1.ok and r2.ok
    np.testing.assert_allclose(r2.tau, r1.tau, atol=1e-12, rtol=0)
    assert proj.rule.active_ == 0


def _set_violation(ctrl, theta):
    return -ctrl.rule.set.slack(theta)


@pytest.mark.parametrize("robot_name", ["ur5", "panda_arm"])
def test_projection_keeps_every_sample_in_the_set(robot_name):
    """Gains 100x the default and a 2 kg pickup: gradient leaves the set, projection never (on
    Panda both runs diverge at these gains: with no guessed mass ceiling in the default set,
    nothing but consistency holds the estimate, and every sample up to the end is in it)."""
    robot = pa.load_robot(robot_name)
    kd = 100 * np.asarray(pa.default_options(pa.Parameters(robot), "direct")["K_d"])
    sc = Scenario((PayloadEvent(0.3, pa.Payload(2.0, [0, 0, 0.05])),))
    out = {}
    probe = pa.make_controller("direct", robot, adaptation="projection", K_d=kd)  # its set
    for kind in ("gradient", "projection"):
        ctrl = pa.make_controller("direct", robot, K_d=kd, adaptation=kind)
        res = simulate_full(ctrl, MultiSine(), scenario=sc, T=0.8)
        assert res.ok or kind == "gradient" or robot_name == "panda_arm", res.message
        th = res.signals["theta_hat"]
        out[kind] = max(_set_violation(probe, x) for x in th)
        if kind == "projection":
            assert all(probe.rule.set.contains(x) for x in th)  # every sample
            assert probe.rule.active_ == 0  # the probe itself did not run
            assert ctrl.rule.active_ > 0
    assert out["gradient"] > 1e-3  # gradient leaves the set (mass < 0 or not consistent)
    assert out["projection"] <= 0.0


@pytest.mark.parametrize("law", ["direct", "composite"])
def test_lyapunov_18_never_increases_with_projection(law):
    """V_a = V + ½ Θ̃ᵀ K_d⁻¹ Θ̃ (18), continuous-time limit (small step), with bounds that are
    active: the true Θ is inside, Θ̂(0) starts inside, the unprojected path leaves."""
    arm = pa.load_robot("two-link")
    loaded = arm.with_payload(pa.reference_payload())
    params = pa.Parameters(arm)
    theta = params.theta(loaded)
    hi = theta + np.array([1.0, 0.3, 0.5])  # tight above the truth, so the bound acts
    c = pa.make_controller(
        law, arm, adaptation="projection", theta_max=hi, theta0=theta * 0.5, dt=0.0005
    )
    out = simulate(c, loaded, step_response(), Q0_PAPER, T=3.0, substeps=4)
    S = np.linalg.inv(c.K_d)
    th = out["theta_hat"]
    err = th - theta
    Va = out["V"] + 0.5 * np.einsum("ki,ij,kj->k", err, S, err)
    assert np.all(th <= hi + 1e-12)
    assert c.rule.active_ > 0, "the bound was never active: the test would not test it"
    assert np.diff(Va).max() <= 1e-4 * Va[0], f"max increase {np.diff(Va).max() / Va[0]:.2e}"


@pytest.mark.parametrize("law", ["direct", "combined"])
def test_projected_laws_survive_the_papers_actuator_lag(law):
    """§6.3, (84) at every η with the gains of Figs. 12 and 16: the paper's laws diverge, the
    projected ones run the whole 20 s."""
    opts = (
        {"K_d": 1.0, "feedforward": "nonpassive"}
        if law == "direct"
        else {"K_d": 1.0, "P_s": 1.0, "Gamma_1": 1.0, "delta": 0.001}
    )
    for eta in (0.1, 0.15, 0.21):
        ctrl = pa.make_controller(law, "two-link", adaptation="projection", **opts)
        res = simulate_full(ctrl, scenario=paper_scenario("unmodelled", eta), T=20.0, q0=Q0_PAPER)
        assert res.ok, (eta, res.message)
        th = res.signals["theta_hat"]
        assert (th >= ctrl.rule.set.lo - 1e-12).all() and (th <= ctrl.rule.set.hi + 1e-12).all()


def test_bregman_keeps_the_estimate_consistent_and_finds_the_payload():
    """Panda picks up 2 kg under a persistently exciting reference: after 20 s the payload's
    mass is within 5 % and its centre of mass within 1 cm; P̂ ≻ 0 at every sample."""
    robot = pa.load_robot("panda_arm")
    payload = pa.Payload(2.0, [0.02, -0.01, 0.05])
    ctrl = pa.make_controller("direct", robot, adaptation="bregman")
    res = simulate_full(ctrl, MultiSine(), scenario=Scenario((PayloadEvent(1.0, payload),)), T=20.0)
    assert res.ok, res.message
    assert all(physical.min_eigenvalue(x) > 0 for x in res.signals["theta_hat"])
    est = ctrl.estimate()[robot.end_body]["payload"]
    assert est.mass == pytest.approx(2.0, rel=0.05)
    assert np.linalg.norm(est.com - payload.com) < 0.01
    saved = res.estimate[robot.end_body]["payload"]
    assert saved["mass"] == pytest.approx(est.mass)


def test_a_runaway_natural_estimate_is_a_controller_error_that_says_so():
    """An estimate whose pseudo-inertia is no longer positive definite (only a runaway in
    rounding can make one) stops the step with a ControllerError naming the body, its mass and
    what bounds it; a step that raises advances nothing."""
    robot = pa.load_robot("ur5")
    ctrl = pa.make_controller("direct", robot, adaptation="bregman")
    body = robot.end_body
    bad = ctrl.theta_hat.copy()
    bad[0] = -1.0  # the end body's mass: its pseudo-inertia is then indefinite
    inc = np.zeros_like(bad)
    with pytest.raises(pa.ControllerError, match=rf"'{body}'.*mass is -1 kg.*theta_max"):
        ctrl.rule.increment(bad, inc)
    idx = ctrl.rule._bodies[0][0]
    grown = ctrl.theta_hat.copy()
    grown[idx] *= 2e6  # still a body, but 2e6 times the nominal: a rate-limited runaway
    with pytest.raises(pa.ControllerError, match=rf"'{body}'.*grown 1e\+06-fold.*diverged"):
        ctrl.rule.increment(grown, inc)
    ctrl.rule.increment(ctrl.theta_hat * 1.0, inc)  # the nominal itself steps


def test_the_natural_rules_rate_keeps_a_heavy_payload_on_a_light_link_from_escaping():
    """UR10 picks up its rated 10 kg on a 0.2 kg wrist link at dt = 1 ms: the natural law's
    rate grows as P̂ ⊗ P̂ (ṁ ∝ m²), and without a rate limit the mass estimate escapes within
    0.1 s of the pickup; with the default rate the run finishes, the limit acting."""
    from pinadapt.sim.realism import arm_reference, realistic_scenario

    robot = pa.load_robot("ur10")
    scen, _ = realistic_scenario(robot, ["pickup"], seed=0, T=2.0)
    ref = arm_reference(robot)
    free = pa.make_controller("direct", robot, adaptation="bregman", dt=0.001, bregman_rate=np.inf)
    res = simulate_full(free, ref, scenario=scen, T=2.0, record_signals=False)
    assert res.status == "failed" and "the estimate diverged" in res.message, res.message
    ctrl = pa.make_controller("direct", robot, adaptation="bregman", dt=0.001)
    res = simulate_full(ctrl, ref, scenario=scen, T=2.0, record_signals=False)
    assert res.ok, res.message
    assert ctrl.diagnostics()["rate_limited"] > 0
    assert ctrl.options()["bregman_rate"] == pa.control.defaults.BREGMAN_RATE


def test_the_natural_rules_rate_shortens_the_step_and_keeps_its_direction():
    """A gradient far too large for the sample time: the step's log-eigenvalues are held to
    rate · dt and are the unlimited step's scaled by one factor; a small step is untouched."""
    robot = pa.load_robot("ur5")
    rate, dt = 20.0, 0.001
    ctrl = pa.make_controller("direct", robot, adaptation="bregman", dt=dt, bregman_rate=rate)
    free = pa.make_controller("direct", robot, adaptation="bregman", dt=dt, bregman_rate=np.inf)
    theta = ctrl.theta_hat.copy()
    idx = free.rule._bodies[0][0]
    P0 = (physical.PSEUDO_MAP @ theta[idx]).reshape(4, 4)

    def log_step(rule, inc):
        P1 = (physical.PSEUDO_MAP @ (theta + rule.increment(theta, inc))[idx]).reshape(4, 4)
        L = np.linalg.cholesky(P0)
        Li = np.linalg.inv(L)
        return np.linalg.eigvalsh(Li @ P1 @ Li.T)  # e^w: P₁ = L expm(X) Lᵀ

    rng = np.random.default_rng(3)
    inc = np.zeros_like(theta)
    inc[idx] = rng.normal(size=idx.size) * 0.3
    w_free = np.log(log_step(free.rule, inc))
    w = np.log(log_step(ctrl.rule, inc))
    assert np.abs(w_free).max() > 10 * rate * dt  # the case is one the rate acts on
    assert np.abs(w).max() == pytest.approx(rate * dt, rel=1e-9)
    np.testing.assert_allclose(w, w_free * (rate * dt / np.abs(w_free).max()), rtol=1e-6)
    assert ctrl.diagnostics()["rate_limited"] == 1
    small = inc * 1e-6
    np.testing.assert_allclose(ctrl.rule.increment(theta, small), free.rule.increment(theta, small))
    with pytest.raises(pa.GainError, match=r"bregman_rate must be a rate > 0.*got -1"):
        pa.make_controller("direct", robot, adaptation="bregman", bregman_rate=-1)


def test_indirect_with_bounded_adaptation_needs_no_fallback():
    """UR5 picks up its rated 5 kg 10 cm off the flange: the unprojected estimator (gradient)
    needs the law's "move Θ̂ back towards Θ̂(0)" fallback, and does not survive it; projection
    (the indirect law's default off the reference arm) and bregman never need it."""
    robot = pa.load_robot("ur5")
    sc = Scenario((PayloadEvent(1.0, pa.Payload(5.0, [0, 0, 0.1])),))
    fallbacks, ok = {}, {}
    for kind in ("gradient", "projection", "bregman"):
        ctrl = pa.make_controller("indirect", robot, adaptation=kind)
        res = simulate_full(ctrl, MultiSine(), scenario=sc, T=3.0)
        ok[kind] = res.ok
        fallbacks[kind] = ctrl.projections_  # the "move back towards Θ̂(0)" fallback
    assert fallbacks["gradient"] > 0  # the run is one where the unbounded estimator needs it
    assert ok["projection"] and ok["bregman"]
    assert fallbacks["projection"] == fallbacks["bregman"] == 0
    assert type(pa.make_controller("indirect", robot).rule).__name__ == "Projection"


# --------------------------------------------------------------------------- estimate()
def test_estimate_reads_out_the_payload():
    arm = pa.load_robot("two-link")
    ctrl = pa.make_controller("direct", arm)
    loaded = arm.with_payload(pa.reference_payload())
    ctrl.reset(ctrl.params.theta(loaded))
    est = ctrl.estimate()["link2"]
    assert est["estimate"].mass == pytest.approx(31.36)
    assert est["payload"].mass == pytest.approx(20.0)
    assert est["estimate"].com[0] == pytest.approx(0.4)
    with pytest.raises(pa.ControllerError, match="estimates no inertial parameters"):
        pa.make_controller("vsa1").estimate()


# --------------------------------------------------------------------------- bad input
def test_bad_bounds_and_options_are_clear_errors():
    with pytest.raises(pa.GainError, match=r"link2.m has theta_min = 40 >= theta_max = 32"):
        pa.make_controller("direct", adaptation="projection", theta_min=[40, 0, -13])
    with pytest.raises(pa.ParameterError, match=r"theta0 is outside the set.*link2.m = 11.36 > "):
        pa.make_controller("direct", adaptation="projection", theta_max=[10, 6, 13])
    with pytest.raises(pa.ParameterError, match=r"'bregman' adapts whole bodies.*link2.m"):
        pa.make_controller("direct", adaptation="bregman")
    ur5 = pa.load_robot("ur5")
    theta0 = pa.Parameters(ur5).theta()
    theta0[0] = -0.1  # negative mass
    with pytest.raises(pa.ParameterError, match=r"bregman.*physically consistent initial"):
        pa.make_controller("direct", ur5, adaptation="bregman", theta0=theta0)
    with pytest.raises(pa.UnknownNameError, match=r"unknown adaptation 'clip'"):
        pa.make_controller("direct", adaptation="clip")
    with pytest.raises(pa.ParameterError, match=r"theta_max bound the adaptation, which is"):
        pa.make_controller("direct", theta_max=[32, 6, 13])
    with pytest.raises(pa.UnknownNameError, match=r"unknown option 'adaptation' for law 'vsa1'"):
        pa.make_controller("vsa1", adaptation="projection")


def test_default_bounds_contain_the_loaded_truth():
    for name, mass in (("ur5", 5.0), ("panda_arm", 3.0)):
        robot = pa.load_robot(name)
        params = pa.Parameters(robot)
        spec = pa.control.factory.default_adaptation(params)
        cset = ConvexSet(
            spec.theta_min,
            spec.theta_max,
            [
                (n, i, e * params.theta()[i])
                for (n, i), e in zip(spec.bodies, spec.epsilon, strict=True)
            ],
        )
        for com in ([0, 0, 0.05], [0.1, -0.1, 0.15]):
            loaded = robot.with_payload(pa.Payload(mass, com))
            assert cset.strictly_inside(params.theta(loaded)), (name, com)
        assert cset.strictly_inside(params.theta())
    # no ceiling guessed from the allowance: only the sampled-data limit on the last axis
    assert np.isfinite(spec.theta_max).sum() == 1
