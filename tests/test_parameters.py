"""Every regressor form against the analytic two-link arm and against Pinocchio's dynamics."""

from __future__ import annotations

import analytic_two_link as ana
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import pinadapt as pa

RNG_SEED = 1234
N_STATES = 8
ATOL_ANALYTIC = 1e-10


def _states(robot, n=N_STATES, seed=RNG_SEED):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = robot.random_configuration(rng)
        yield q, *(rng.standard_normal(robot.nv) * 2.0 for _ in range(3))


@pytest.fixture(scope="module")
def two_link():
    return pa.load_robot("two-link")


@pytest.fixture(scope="module")
def paper_params(two_link):
    return pa.Parameters(two_link)


# --------------------------------------------------------------------------- analytic two-link
def test_default_unknowns_are_the_papers_theta(paper_params):
    assert paper_params.names == ("link2.m", "link2.I_yy", "link2.mc_x")
    np.testing.assert_allclose(paper_params.theta(), ana.THETA_NOMINAL, atol=1e-12)


def test_passive_form_matches_hand_written_regressor(paper_params):
    for q, dq, v, dv in _states(paper_params.robot):
        W, w0 = paper_params.passive(q, dq, v, dv)
        Wa, w0a = ana.passive_regressor(q, dq, v, dv)
        np.testing.assert_allclose(W, Wa, atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(w0, w0a, atol=ATOL_ANALYTIC)


def test_nonpassive_form_matches_analytic(paper_params):
    for q, dq, s, dv in _states(paper_params.robot):
        W, w0 = paper_params.nonpassive(q, dq, s, dv)
        Wa, w0a = ana.affine_regressor(
            lambda th, q=q, dq=dq, s=s, dv=dv: (
                -0.5 * ana.Ddot(q, dq, th) @ s
                + ana.D(q, th) @ dv
                + ana.C(q, dq, th) @ dq
                + ana.G(q, th)
            )
        )
        np.testing.assert_allclose(W, Wa, atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(w0, w0a, atol=ATOL_ANALYTIC)


def test_plain_form_matches_analytic(paper_params):
    for q, dq, ddq, _ in _states(paper_params.robot):
        W, w0 = paper_params.plain(q, dq, ddq)
        Wa, w0a = ana.affine_regressor(
            lambda th, q=q, dq=dq, ddq=ddq: (
                ana.D(q, th) @ ddq + ana.C(q, dq, th) @ dq + ana.G(q, th)
            )
        )
        np.testing.assert_allclose(W, Wa, atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(w0, w0a, atol=ATOL_ANALYTIC)


def test_energy_form_matches_analytic(paper_params):
    for q, dq, _, _ in _states(paper_params.robot):
        w, w0 = paper_params.energy(q, dq)
        wa, w0a = ana.affine_regressor(
            lambda th, q=q, dq=dq: ana.kinetic(q, dq, th) + ana.potential(q, th)
        )
        np.testing.assert_allclose(w, wa[0], atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(w0, w0a[0], atol=ATOL_ANALYTIC)


def test_momentum_form_matches_analytic(paper_params):
    for q, dq, _, _ in _states(paper_params.robot):
        Yp, yp0, Z, z0 = paper_params.momentum(q, dq)
        Ypa, yp0a = ana.affine_regressor(lambda th, q=q, dq=dq: ana.D(q, th) @ dq)
        Za, z0a = ana.affine_regressor(
            lambda th, q=q, dq=dq: -ana.Ddot(q, dq, th) @ dq + ana.C(q, dq, th) @ dq + ana.G(q, th)
        )
        np.testing.assert_allclose(Yp, Ypa, atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(yp0, yp0a, atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(Z, Za, atol=ATOL_ANALYTIC)
        np.testing.assert_allclose(z0, z0a, atol=ATOL_ANALYTIC)


def test_payload_truth_is_reached_by_the_three_unknowns(two_link, paper_params):
    """The §6 payload changes only θ1..θ3: W Θ_true + w0 is the loaded arm's dynamics."""
    loaded = two_link.with_payload(pa.reference_payload())
    theta = paper_params.theta(loaded)
    np.testing.assert_allclose(theta, [31.36, 5.8976, 12.544], atol=1e-12)
    for q, dq, v, dv in _states(two_link):
        W, w0 = paper_params.passive(q, dq, v, dv)
        C = loaded.C(q, dq)
        np.testing.assert_allclose(
            W @ theta + w0, loaded.D(q) @ dv + C @ v + loaded.G(q), atol=1e-10
        )
        np.testing.assert_allclose(
            ana.D(q, theta), loaded.D(q), atol=1e-12, err_msg="analytic D with payload"
        )


# --------------------------------------------------------------------------- Pinocchio identities
ROBOTS = ["two-link", "ur5", "panda", "kinova", "double_pendulum_continuous"]
UNKNOWNS = [None, "base"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return pa.load_robot(request.param)


@pytest.fixture(scope="module", params=UNKNOWNS, ids=["default", "base"])
def params(request, robot):
    return pa.Parameters(robot, request.param, friction=True)


def _theta_with_friction(params, robot, rng):
    theta = params.theta(robot).copy()
    k = params.n_inertial
    fv, fc = rng.uniform(0.1, 2.0, robot.nv), rng.uniform(0.1, 2.0, robot.nv)
    theta[k : k + robot.nv], theta[k + robot.nv :] = fv, fc
    return theta, fv, fc


def test_every_form_times_theta_equals_direct_dynamics(params, robot):
    rng = np.random.default_rng(7)
    theta, fv, fc = _theta_with_friction(params, robot, rng)
    scale = 1.0 + np.abs(robot.inertial_parameters()).max()
    atol = 1e-9 * scale
    for q, dq, v, dv in _states(robot):
        s = dq - v
        D, C, G = robot.D(q), robot.C(q, dq), robot.G(q)
        F = fv * dq + fc * np.sign(dq)

        W, w0 = params.passive(q, dq, v, dv)
        np.testing.assert_allclose(W @ theta + w0, D @ dv + C @ v + G + F, atol=atol)

        W, w0 = params.nonpassive(q, dq, s, dv)
        expected = -0.5 * (C + C.T) @ s + D @ dv + C @ dq + G + F
        np.testing.assert_allclose(W @ theta + w0, expected, atol=atol)

        W, w0 = params.plain(q, dq, dv)
        np.testing.assert_allclose(W @ theta + w0, robot.inverse_dynamics(q, dq, dv) + F, atol=atol)

        R, r0 = params.ddot(q, dq, s)
        np.testing.assert_allclose(R @ theta + r0, (C + C.T) @ s, atol=atol)

        Yp, yp0, Z, z0 = params.momentum(q, dq)
        np.testing.assert_allclose(Yp @ theta + yp0, D @ dq, atol=atol)
        np.testing.assert_allclose(Z @ theta + z0, -(C + C.T) @ dq + C @ dq + G + F, atol=atol)

        np.testing.assert_allclose(
            params.power_loss(dq) @ theta, dq @ F, atol=atol, err_msg="friction power"
        )


# The non-passive form takes a different path for each way the unknowns split a robot's
# parameters (no known part; whole bodies unknown, whose known part is a copy of the model with
# them emptied; some columns of a body, the known part from the full model minus the blocks';
# several bodies; a known part inside the unknown blocks only). Each must give the same torque.
def _nonpassive_cases(robot):
    bodies = list(robot.body_names)
    end, mid = robot.end_body, bodies[(len(bodies) - 1) // 2]
    return {
        "base (no known part)": "base",
        "end body whole": end,
        "two bodies whole": [mid, end],
        "some columns of two bodies": {mid: ["m", "I_zz"], end: ["mc_x", "I_xy", "m"]},
        "a column of every body": {b: ["m"] for b in bodies},
        "friction only": (),
    }


@pytest.mark.parametrize("case", list(_nonpassive_cases(pa.load_robot("two-link"))))
def test_nonpassive_form_on_every_split_of_the_parameters(robot, case):
    params = pa.Parameters(robot, _nonpassive_cases(robot)[case], friction=["viscous"])
    theta = params.theta(robot).copy()
    fv = np.random.default_rng(3).uniform(0.1, 2.0, robot.nv)
    theta[params.n_inertial :] = fv
    atol = 1e-9 * (1.0 + np.abs(robot.inertial_parameters()).max())
    for q, dq, s, dv in _states(robot, n=4):
        D, C, G = robot.D(q), robot.C(q, dq), robot.G(q)
        W, w0 = params.nonpassive(q, dq, s, dv)
        assert W.shape == (robot.nv, params.p)
        expected = -0.5 * (C + C.T) @ s + D @ dv + C @ dq + G + fv * dq
        np.testing.assert_allclose(W @ theta + w0, expected, atol=atol, err_msg=case)


def test_inertia_matrix_is_the_regressors_and_crbas(params, robot):
    rng = np.random.default_rng(11)
    eye = np.eye(robot.nv)
    # along the end body's x: the paper's three unknowns on the planar arm capture it too
    loaded = robot.with_payload(pa.Payload.point(1.7, (0.05, 0.0, 0.0)))
    theta_loaded = params.theta(loaded)
    for q, _, _, _ in _states(robot, n=4):
        theta = rng.standard_normal(params.p) * 3.0  # any Θ: D is linear in it
        by_columns = np.column_stack(
            [
                params.inertia_times(q, eye[i])[0] @ theta + params.inertia_times(q, eye[i])[1]
                for i in range(robot.nv)
            ]
        )
        D = params.inertia_matrix(q, theta)
        np.testing.assert_allclose(D, by_columns, atol=1e-12 * (1 + np.abs(D).max()))
        np.testing.assert_array_equal(D, D.T)
        if params.kind == "selection":
            np.testing.assert_allclose(
                params.inertia_matrix(q, theta_loaded), loaded.D(q), atol=1e-12
            )


@pytest.mark.parametrize(("name", "unknown"), [("two-link", None), ("ur5", None), ("ur5", "base")])
def test_every_form_carries_the_drives_armature(name, unknown):
    """With rotor inertias A (load_robot's armature), every form's known part gains A q̈ (its
    regressors carry none; Pinocchio's RNEA and CRBA do): plain and passive against the RNEA
    and D v̇ + C v + G, the non-passive one (UR5's whole end body: the known model's RNEA)
    against −½ Ḋ s + D v̇ + C q̇ + G, D x, D(q; Θ) and the momentum against the CRBA, the energy
    against ½ q̇ᵀ D q̇ + potential (up to the base parameters' constant)."""
    A = np.array([0.3, 0.1]) if name == "two-link" else np.linspace(0.05, 0.3, 6)
    robot = pa.load_robot(name, armature=A)
    assert np.array_equal(robot.model.armature, A)
    params = pa.Parameters(robot, unknown)
    theta = params.theta(robot)
    m, d = robot.model, robot.model.createData()
    energies = []
    for q, dq, v, dv in _states(robot, n=4):
        D = robot.D(q)
        assert np.allclose(np.diag(D) - np.diag(pa.load_robot(name).D(q)), A, atol=1e-12)
        C = robot.C(q, dq)
        G = robot.G(q)
        s = v
        W, w0 = params.plain(q, dq, dv)
        np.testing.assert_allclose(W @ theta + w0, pin.rnea(m, d, q, dq, dv), atol=1e-10)
        W, w0 = params.passive(q, dq, v, dv)
        np.testing.assert_allclose(W @ theta + w0, D @ dv + C @ v + G, atol=1e-10)
        W, w0 = params.nonpassive(q, dq, s, dv)
        Ddot = C + C.T
        np.testing.assert_allclose(
            W @ theta + w0, -0.5 * Ddot @ s + D @ dv + C @ dq + G, atol=1e-10
        )
        Yd, yd0 = params.inertia_times(q, v)
        np.testing.assert_allclose(Yd @ theta + yd0, D @ v, atol=1e-10)
        np.testing.assert_allclose(params.inertia_matrix(q, theta), D, atol=1e-10)
        Yp, yp0, _, _ = params.momentum(q, dq)
        np.testing.assert_allclose(Yp @ theta + yp0, D @ dq, atol=1e-10)
        w, w0 = params.energy(q, dq)
        kinetic = 0.5 * dq @ D @ dq
        assert robot.kinetic_energy(q, dq) == pytest.approx(kinetic, rel=1e-12)
        energies.append((w @ theta + w0, kinetic + robot.potential_energy(q)))
    e = np.array(energies)
    np.testing.assert_allclose(e[:, 0] - e[:, 1], (e[0, 0] - e[0, 1]), atol=1e-9)
    if params.kind == "selection":
        np.testing.assert_allclose(e[:, 0], e[:, 1], atol=1e-9)


def test_the_reference_arms_kinetic_energy_keeps_its_armature():
    """Pinocchio 4.1's computeKineticEnergy drops the armature of RevoluteUnaligned joints (the
    reference arm's) though its CRBA has it: the Robot's kinetic energy is ½ q̇ᵀ D q̇ then."""
    robot = pa.load_robot("two-link", armature=[0.2, 0.1])
    q, dq = np.array([0.3, -0.5]), np.array([0.7, -1.1])
    bare = pa.load_robot("two-link").kinetic_energy(q, dq)
    assert robot.kinetic_energy(q, dq) == pytest.approx(bare + 0.5 * (0.2 * 0.49 + 0.1 * 1.21))


def test_energy_form_equals_pinocchio_energy(params, robot):
    theta = params.theta(robot)
    energies, predicted = [], []
    for q, dq, _, _ in _states(robot):
        w, w0 = params.energy(q, dq)
        energies.append(robot.energy(q, dq))
        predicted.append(w @ theta + w0)
    energies, predicted = np.array(energies), np.array(predicted)
    if params.kind == "selection":
        np.testing.assert_allclose(predicted, energies, atol=1e-9)
    else:  # base parameters: exact up to one constant (unliftable potential energy)
        np.testing.assert_allclose(predicted - predicted[0], energies - energies[0], atol=1e-9)


def test_dddot_from_coriolis_matches_finite_difference_of_crba(robot):
    """Ḋ = C + Cᵀ, against a central difference of D along q̇ (an independent check)."""
    h = 1e-6
    for q, dq, _, _ in _states(robot, n=3):
        qp = pin.integrate(robot.model, q, h * dq)
        qm = pin.integrate(robot.model, q, -h * dq)
        fd = (robot.D(qp) - robot.D(qm)) / (2 * h)
        np.testing.assert_allclose(robot.Ddot(q, dq), fd, atol=1e-6)


def test_skew_symmetry_of_ddot_minus_two_c(robot):
    for q, dq, x, _ in _states(robot):
        N = robot.Ddot(q, dq) - 2 * robot.C(q, dq)
        np.testing.assert_allclose(N, -N.T, atol=1e-10)
        assert abs(x @ N @ x) < 1e-9


def test_christoffel_symmetry_property_2_4(robot):
    for q, x, y, _ in _states(robot):
        np.testing.assert_allclose(robot.C(q, x) @ y, robot.C(q, y) @ x, atol=1e-10)


def test_passive_and_nonpassive_give_same_adaptation_signal(params, robot):
    """sᵀ(C − Cᵀ)s = 0 column by column, so W_cᵀ s = W_passiveᵀ s exactly."""
    for q, dq, v, dv in _states(robot, n=4):
        s = dq - v
        Wp, _ = params.passive(q, dq, v, dv)
        Wc, _ = params.nonpassive(q, dq, s, dv)
        np.testing.assert_allclose(Wc.T @ s, Wp.T @ s, atol=1e-9)


def test_base_parameters_are_identifiable(robot):
    params = pa.Parameters(robot, "base")
    rng = np.random.default_rng(3)
    Y = np.vstack([params.plain(q, dq, a)[0] for q, dq, a, _ in _states(robot, n=60, seed=5)])
    assert np.linalg.matrix_rank(Y, tol=1e-8 * np.abs(Y).max()) == params.p
    assert params.p < 10 * robot.nb
    del rng


# --------------------------------------------------------------------------- filtered regressor
def test_momentum_form_reconstructs_plain_regressor_along_a_trajectory():
    """d/dt Yp + Z = Y(q, q̇, q̈) on an analytic trajectory of a continuous-joint arm."""
    robot = pa.load_robot("kinova")
    params = pa.Parameters(robot)
    rng = np.random.default_rng(11)
    a, w, ph = (
        rng.uniform(0.3, 1.0, robot.nv),
        rng.uniform(0.5, 2.0, robot.nv),
        rng.uniform(0, 6, robot.nv),
    )
    q0 = robot.q_reference

    def state(t):
        x = a * np.sin(w * t + ph)
        return (
            pin.integrate(robot.model, q0, x),
            a * w * np.cos(w * t + ph),
            -a * w**2 * np.sin(w * t + ph),
        )

    h = 1e-5
    for t in (0.1, 0.7, 1.9):
        q, dq, ddq = state(t)
        Yp_p = params.momentum(*state(t + h)[:2])[0]
        Yp_m = params.momentum(*state(t - h)[:2])[0]
        _, _, Z, _ = params.momentum(q, dq)
        W, _ = params.plain(q, dq, ddq)
        np.testing.assert_allclose((Yp_p - Yp_m) / (2 * h) + Z, W, atol=1e-6)


def test_filtered_momentum_regressor_predicts_filtered_torque():
    """W_f Θ + W_0f = f(τ) (20)–(22) with f = λ/(p+λ), filters integrated along a motion."""
    robot = pa.load_robot("two-link")
    params = pa.Parameters(robot)
    theta = params.theta()
    lam = 5.0
    p, n = params.p, robot.nv

    def ref(t):
        q = np.array([0.4 * np.sin(1.3 * t), 0.8 * np.cos(0.7 * t)])
        dq = np.array([0.52 * np.cos(1.3 * t), -0.56 * np.sin(0.7 * t)])
        ddq = np.array([-0.676 * np.sin(1.3 * t), -0.392 * np.cos(0.7 * t)])
        return q, dq, ddq

    def rhs(t, y):
        q, dq, ddq = ref(t)
        Yp, yp0, Z, z0 = params.momentum(q, dq)
        tau = robot.inverse_dynamics(q, dq, ddq)
        fYp, fZ = y[: n * (p + 1)], y[n * (p + 1) : 2 * n * (p + 1)]
        ftau = y[2 * n * (p + 1) :]
        x_yp = np.column_stack([Yp, yp0]).ravel()
        x_z = np.column_stack([Z, z0]).ravel()
        return np.concatenate([lam * (x_yp - fYp), lam * (x_z - fZ), lam * (tau - ftau)])

    q0, dq0, _ = ref(0.0)
    Yp0, yp00, _, _ = params.momentum(q0, dq0)
    tau0 = robot.inverse_dynamics(*ref(0.0))
    # f(Yp) starts at Yp(0) (no transient); f(Z) and f(τ) start at 0
    y0 = np.concatenate([np.column_stack([Yp0, yp00]).ravel(), np.zeros(n * (p + 1)), np.zeros(n)])
    del tau0
    sol = solve_ivp(rhs, (0, 3.0), y0, rtol=1e-10, atol=1e-12, dense_output=True)
    for t in (0.5, 1.5, 3.0):
        y = sol.sol(t)
        q, dq, _ = ref(t)
        Yp, yp0, _, _ = params.momentum(q, dq)
        fYp = y[: n * (p + 1)].reshape(n, p + 1)
        fZ = y[n * (p + 1) : 2 * n * (p + 1)].reshape(n, p + 1)
        ftau = y[2 * n * (p + 1) :]
        Wf = lam * (np.column_stack([Yp, yp0]) - fYp) + fZ
        np.testing.assert_allclose(Wf[:, :p] @ theta + Wf[:, p], ftau, atol=1e-7)


# --------------------------------------------------------------------------- selection errors
def test_selection_by_link_and_columns(two_link):
    params = pa.Parameters(two_link, {"link2": ["m", "mc_x"], "link1": "I_yy"})
    assert params.names == ("link2.m", "link2.mc_x", "link1.I_yy")
    np.testing.assert_allclose(params.theta(), [11.36, 2.45376, 0.247 + 15.91 * 0.216**2])
    full = pa.Parameters(two_link, ["link1", "link2"])
    assert full.p == 20
    assert pa.Parameters(two_link, "tool").names[0] == "link2.m"  # tool is fixed to link2


def test_unknown_body_name_lists_known_links(two_link):
    with pytest.raises(pa.UnknownNameError, match=r"unknown body 'link9'.*'link1', 'link2'"):
        pa.Parameters(two_link, "link9")
    with pytest.raises(pa.UnknownNameError, match=r"link 'base' .* is fixed to the world"):
        two_link.body_index("base")  # (the string "base" alone asks Parameters for base params)


def test_unknown_column_and_duplicates(two_link):
    with pytest.raises(pa.UnknownNameError, match=r"unknown parameter column 'mass'.*'m', 'mc_x'"):
        pa.Parameters(two_link, {"link2": ["mass"]})
    with pytest.raises(pa.ParameterError, match="chosen twice"):
        pa.Parameters(two_link, {"link2": ["m", "m"]})
    with pytest.raises(pa.UnknownNameError, match="unknown friction kind 'stiction'"):
        pa.Parameters(two_link, friction=["stiction"])


def test_regressor_shape_and_nan_errors(paper_params):
    z = np.zeros(2)
    with pytest.raises(pa.ShapeError, match=r"dq has the wrong shape: expected \(2,\), got \(3,\)"):
        paper_params.passive(z, np.zeros(3), z, z)
    with pytest.raises(pa.NonFiniteError, match="q contains a non-finite value at index 1"):
        paper_params.plain([0.0, np.nan], z, z)
    with pytest.raises(pa.NonFiniteError, match="ddq contains a non-finite value at index 0: inf"):
        paper_params.plain(z, z, [np.inf, 1.0])
    # finite but huge (their sum overflows): still accepted
    pi = paper_params.inertial_from_theta([1e308, 1e308, 0.0])
    assert np.isfinite(pi).all() and pi.max() == 1e308
    with pytest.raises(pa.ShapeError, match=r"theta has the wrong shape: expected \(3,\)"):
        paper_params.inertial_from_theta(np.zeros(4))


@pytest.mark.parametrize(
    ("robot", "unknown"),
    [("ur5", None), ("panda_arm", None), ("ur5", "wrist_2_link"), ("chain9", ["link3", "link7"])],
)
@pytest.mark.parametrize("friction", [False, True])
def test_passive_form_by_bodies_equals_the_whole_robot_regressor(
    tmp_path, robot, unknown, friction
):
    """The O(n) passive form (RNEA of the known part + each unknown body's wrench regressor)
    against the two whole-robot regressor calls it replaces, on random states."""
    if robot == "chain9":
        path = tmp_path / "chain9.urdf"
        path.write_text(pa.model.urdf.chain_urdf(9))
        robot = str(path)
    r = pa.load_robot(robot)
    P = pa.Parameters(r, unknown, friction=friction)
    assert P._model_known is not None  # the by-bodies path is available
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = r.random_configuration(rng)
        dq, v, dv = (rng.normal(size=r.nv) for _ in range(3))
        P._passive_bodies = True
        W, w0 = P._passive(q, dq, v, dv)
        P._passive_bodies = False
        W_full, w0_full = P._passive(q, dq, v, dv)
        np.testing.assert_allclose(W, W_full, atol=1e-12 * (1 + np.abs(W_full).max()))
        np.testing.assert_allclose(w0, w0_full, atol=1e-12 * (1 + np.abs(w0_full).max()))
