"""The paper's laws: closed-loop properties, adaptation, robustness of the defaults, errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from _plant import multisine, simulate, step_response

import pinadapt as pa
from pinadapt.control.gains import lemma1_mu_max, q_mu
from pinadapt.control.laws.predictors import implicit_increment, implicit_increment_vector

ALL_LAWS = [name for name, _, _ in pa.list_laws()]
Q0_PAPER = np.array([-np.pi / 2, 0.57])  # q̃(0) = (−1.57, 0.57) from the reference at rest at 0


@pytest.fixture(scope="module")
def arm():
    return pa.load_robot("two-link")


@pytest.fixture(scope="module")
def loaded(arm):
    return arm.with_payload(pa.reference_payload())


# --------------------------------------------------------------------------- registry
def test_every_law_of_the_paper_is_listed():
    names = {n for n, _, _ in pa.list_laws()}
    assert {
        "direct",
        "indirect",
        "composite",
        "vsc",
        "vsa1",
        "vsa2",
        "vsa3",
        "combined",
        "combined-robust",
        "pd",
        "computed-torque",
    } <= names
    sections = dict((n, s) for n, s, _ in pa.list_laws())
    assert sections["direct"] == "§3.1" and sections["combined"] == "§5.1"


def test_unknown_law_lists_the_known_ones():
    with pytest.raises(pa.UnknownNameError, match=r"unknown law 'direkt'; known laws: 'direct'"):
        pa.make_controller("direkt")


def test_unknown_option_is_not_swallowed():
    with pytest.raises(pa.UnknownNameError, match=r"unknown option 'Kd' for law 'direct'.*K_d"):
        pa.make_controller("direct", Kd=4)


def test_every_option_of_every_law_is_documented_once():
    from pinadapt.control.factory import COMMON_OPTIONS, LAWS, OPTION_DOCS

    taken = set(COMMON_OPTIONS).union(*(e.options for e in LAWS.values()))
    assert taken == set(OPTION_DOCS)  # none undocumented, none documented that no law takes
    assert all(OPTION_DOCS[k].strip() for k in taken)


def test_default_options_takes_a_robot_and_refuses_what_is_not_one():
    np.testing.assert_allclose(pa.default_options("two-link", "direct")["K_d"], 4.0)
    with pytest.raises(pa.ParameterError, match=r"takes a Parameters.*got int"):
        pa.default_options(3)
    with pytest.raises(pa.UnknownNameError, match="unknown law 'direkt'"):
        pa.default_options("two-link", "direkt")
    with pytest.raises(pa.GainError, match="dt"):
        pa.default_options("two-link", "direct", dt=0.0)


def test_the_indirect_law_reports_every_option_that_made_it():
    c = pa.make_controller("indirect", "ur5", margin=0.3)
    opts = c.options()
    assert opts["margin"] == 0.3
    np.testing.assert_allclose(opts["R"], c.R)


@pytest.mark.parametrize("robot_name", ["two-link", "ur5", "panda"])
def test_the_indirect_laws_inertia_projection_is_the_bisections_point_in_closed_form(robot_name):
    """D̂ = D(q; Θ̂) below the floor: Θ̂ is moved towards Θ̂(0) along the segment to the last
    point whose D̂ stays above it, found by one generalised eigenproblem. The point is the one
    a bisection on the segment converges to (within 1e-8 of the segment), strictly above the
    floor, on the segment, and counted; an estimate above the floor is not moved."""
    from scipy.linalg.lapack import dpotrf

    c = pa.make_controller("indirect", robot_name)
    robot, params = c.robot, c.params
    rng = np.random.default_rng(11)
    moved = 0
    inertia = params._inertia_matrix
    calls = []
    for _ in range(20):
        q = robot.random_configuration(rng)
        c.reset()
        far = c.theta0 + 3.0 * (np.abs(c.theta0) + 0.1) * rng.standard_normal(c.theta0.size)
        c.theta_hat_[:] = far
        calls.clear()
        params._inertia_matrix = lambda *a: calls.append(1) or inertia(*a)
        try:
            D = c._project(q)
        finally:
            del params._inertia_matrix
        assert len(calls) <= 3  # D(Θ̂), D(Θ̂(0)) and D at the point: no bisection
        th = c.theta_hat_
        above = dpotrf(params._inertia_matrix(q, far) - c._floor_eye, lower=1)[1] == 0
        if above:
            np.testing.assert_array_equal(th, far)
            continue
        moved += 1
        assert c.projections_ == 1
        np.testing.assert_allclose(D, params._inertia_matrix(q, th), rtol=1e-12, atol=1e-12)
        assert np.linalg.eigvalsh(D)[0] > c._floor
        step = far - c.theta0
        t = float((th - c.theta0) @ step / (step @ step))
        np.testing.assert_allclose(th, c.theta0 + t * step, rtol=1e-12, atol=1e-12)
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            D_mid = params._inertia_matrix(q, c.theta0 + mid * step)
            if np.linalg.eigvalsh(D_mid)[0] > c._floor:
                lo = mid
            else:
                hi = mid
        assert t <= hi and t == pytest.approx(lo, abs=1e-8)
    assert moved >= 5  # the draws do fall below the floor


@pytest.mark.parametrize("law", list(pa.LAWS))
def test_the_options_a_controller_reports_make_it_again(law):
    """``make_controller(law, robot, **options)`` with the options a controller reports (as a
    Result records them) gives a controller with the same options, for every law and every
    adaptation rule it takes."""
    robot = pa.load_robot("ur5")
    takes = "adaptation" in pa.LAWS[law].options
    for rule in ("gradient", "projection", "bregman") if takes else (None,):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pa.AssumptionWarning)
            made = pa.make_controller(law, robot, **({"adaptation": rule} if rule else {}))
            opts = made.options()
            again = pa.make_controller(law, robot, **{k: v for k, v in opts.items() if k != "law"})
        assert again.options() == opts, (law, rule)


def test_a_laws_fixed_choice_is_accepted_as_reported_and_refused_otherwise():
    assert pa.make_controller("vsa2", algorithm=2).algorithm == 2
    with pytest.raises(pa.GainError, match=r"law 'vsa2' fixes algorithm=2, got algorithm=3"):
        pa.make_controller("vsa2", algorithm=3)


def test_paper_defaults_on_the_reference_arm():
    c = pa.make_controller("direct", urdf="two-link")
    np.testing.assert_allclose(c.gains.Lambda, 4 * np.eye(2))  # P12 = P_cc⁻¹ Γ
    np.testing.assert_allclose(c.gains.K, 12.5 * np.eye(2))  # P_ll + P_cc Γ⁻¹ P_cc
    np.testing.assert_allclose(c.K_d, 4 * np.eye(3))
    np.testing.assert_allclose(c.theta0, [11.36, 0.70701216, 2.45376])
    combined = pa.make_controller("combined")
    np.testing.assert_allclose(combined.Gamma_1, 1.0)
    np.testing.assert_allclose(combined.switching.delta, 1e-3)
    vsa2 = pa.make_controller("vsa2")
    np.testing.assert_allclose(vsa2.theta_bar, [32, 6, 13])


def test_linear_feedback_is_eq_10(arm):
    c = pa.make_controller("pd", arm)
    rng = np.random.default_rng(0)
    q, dq, qd, dqd = (rng.standard_normal(2) for _ in range(4))
    c.step(0.0, q, dq, qd, dqd, np.zeros(2))
    e, de = q - qd, dq - dqd
    # second form of (10): −(P_ll + P_cc Γ⁻¹ P_cc) q̃̇ − P_ll P_cc⁻¹ Γ q̃ = −12.5 q̃̇ − 40 q̃
    np.testing.assert_allclose(c.linear_feedback(), -12.5 * de - 40.0 * e, atol=1e-12)


# --------------------------------------------------------------------------- gains
def test_non_spd_gain_is_rejected():
    with pytest.raises(pa.GainError, match=r"P_ll must be symmetric positive definite.*-1"):
        pa.make_controller("direct", P_ll=[[1.0, 0.0], [0.0, -1.0]])
    with pytest.raises(pa.GainError, match="K_d must be symmetric"):
        pa.make_controller("direct", K_d=[[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(pa.ShapeError, match=r"gain Gamma has the wrong shape: expected \(2, 2\)"):
        pa.make_controller("direct", Gamma=np.eye(3))


def test_diagonal_gains_and_positive_constants():
    with pytest.raises(pa.GainError, match="P_s must be diagonal"):
        pa.make_controller("vsa1", P_s=[[4, 1, 0], [1, 4, 0], [0, 0, 4]])
    with pytest.raises(pa.GainError, match=r"delta must be positive for the 'frac' switching"):
        pa.make_controller("combined", delta=0.0)
    with pytest.raises(pa.GainError, match="lambda_f must be positive"):
        pa.make_controller("composite", lambda_f=-1.0)
    with pytest.raises(pa.UnknownNameError, match="unknown switching function 'tanh'"):
        pa.make_controller("vsa1", switching="tanh")


def test_lemma_1_reports_the_largest_mu():
    mu_max = lemma1_mu_max(10 * np.eye(2), 10 * np.eye(2), 40 * np.eye(2))
    assert (
        np.linalg.eigvalsh(
            q_mu(10 * np.eye(2), 10 * np.eye(2), 40 * np.eye(2), 0.99 * mu_max)
        ).min()
        > 0
    )
    assert (
        np.linalg.eigvalsh(
            q_mu(10 * np.eye(2), 10 * np.eye(2), 40 * np.eye(2), 1.01 * mu_max)
        ).min()
        < 0
    )
    with pytest.raises(
        pa.GainError, match=rf"Lemma 1 fails.*mu = 100.*largest mu that works is {mu_max:.6g}"
    ):
        pa.make_controller("direct", mu=100.0)
    c = pa.make_controller("direct", mu=0.5 * mu_max)
    assert c.gains.mu == pytest.approx(0.5 * mu_max)


# --------------------------------------------------------------------------- closed loop (13)
@pytest.mark.parametrize(
    ("law", "options"),
    [
        ("direct", {"feedforward": "passive"}),
        ("direct", {"feedforward": "nonpassive"}),
        ("composite", {}),
        ("combined", {"P_s": 1e-12}),
    ],
)
@pytest.mark.parametrize("mu", [0.0, 1.0])
def test_exact_parameters_follow_error_equation_13(arm, law, options, mu):
    """With Θ̂ = Θ and no adaptation, V of (5) decays as V(t) ≤ V(0) e^{−2μt} (Theorem 1)."""
    c = pa.make_controller(law, arm, K_d=1e-12, mu=mu, dt=0.001, **options)
    out = simulate(c, arm, step_response(), Q0_PAPER, T=2.0)
    V, t = out["V"], out["t"]
    assert np.all(np.diff(V) <= 1e-9 * V[0]), "V must not increase"
    bound = V[0] * np.exp(-2 * mu * t)
    assert np.all(V <= bound * (1 + 1e-3) + 1e-9 * V[0])
    assert V[-1] < 1e-3 * V[0]


def test_indirect_with_exact_parameters_is_linear_error_dynamics(arm):
    """Θ̂ = Θ: q̃̈ + K_v q̃̇ + K_p q̃ = 0 (31) and e_f = 0 up to the filters' sampling."""
    c = pa.make_controller("indirect", arm, dt=0.001)
    ref = step_response()
    out = simulate(c, arm, ref, Q0_PAPER, T=2.0)
    # closed form of the critically damped q̃̈ + 8 q̃̇ + 16 q̃ = 0 from q̃(0), q̃̇(0) = 0
    e0 = out["e"][0]
    t = out["t"][:, None]
    e_lin = e0 * (1 + 4 * t) * np.exp(-4 * t)
    # the torque is held over each 1 ms sample: the continuous closed form holds to 0.3 % of q̃(0)
    np.testing.assert_allclose(out["e"], e_lin, atol=5e-3)
    assert np.abs(c.e_f).max() < 1e-4


@pytest.mark.parametrize(
    ("law", "options", "error"),
    [
        ("indirect", {}, "e_f"),
        ("composite", {}, "e_fa"),
        ("composite", {"prediction": "vector"}, "e_f"),
    ],
)
def test_a_law_that_predicts_the_torque_filters_the_one_the_plant_received(
    arm, law, options, error
):
    """Θ̂ = Θ and a plant that gets less than the step's torque (a start-up ramp, then a clip):
    told with ``applied``, the prediction error stays at the filters' sampling error; not
    told, the law reads the difference as a model error."""

    def receives(t, tau):  # the ramp of an arm's start, then a clip at 80 % of the torque
        return tau * min(t / 0.2, 1.0) if t < 0.2 else 0.8 * tau

    worst = {}
    for tell in (True, False):
        c = pa.make_controller(law, arm, dt=0.001, K_d=1e-12, **options)
        peak = []
        step = c.step

        def watched(*a, c=c, step=step, peak=peak):
            tau = step(*a)
            peak.append(float(np.abs(getattr(c.predictor, error)).max()))
            return tau

        c.step = watched
        simulate(c, arm, step_response(), Q0_PAPER, T=1.0, receives=receives, tell=tell)
        worst[tell] = max(peak)
    # N·m (e_f) or W (e_fa); the told run's is the filters' sampling error at the ramp's kinks
    assert worst[True] < 5e-3, worst
    assert worst[False] > 1e4 * worst[True], worst


def test_applied_is_checked_and_needs_a_step(arm):
    c = pa.make_controller("indirect", arm, dt=0.001)
    with pytest.raises(pa.ControllerError, match="no step"):
        c.applied(np.zeros(2))
    c.step(0.0, Q0_PAPER, np.zeros(2), Q0_PAPER, np.zeros(2), np.zeros(2))
    with pytest.raises(pa.ShapeError, match=r"expected \(2,\), got \(3,\)"):
        c.applied(np.zeros(3))
    with pytest.raises(pa.NonFiniteError, match="index 1"):
        c.applied([0.0, math.nan])
    before = c.predictor._tau0.copy()
    c.applied([1.0, 2.0])
    np.testing.assert_array_equal(c.predictor._tau0, [1.0, 2.0])
    assert not np.array_equal(before, c.predictor._tau0)
    d = pa.make_controller("direct", arm, dt=0.001)  # no prediction: nothing to change
    d.step(0.0, Q0_PAPER, np.zeros(2), Q0_PAPER, np.zeros(2), np.zeros(2))
    d.applied([1.0, 2.0])


# --------------------------------------------------------------------------- adaptation
@pytest.mark.parametrize("law", ["direct", "composite"])
def test_lyapunov_function_18_never_increases(arm, law):
    """V_a = V + ½ Θ̃ᵀ K_d⁻¹ Θ̃ (18) is non-increasing (19), (46), up to integration error."""
    c = pa.make_controller(law, arm, dt=0.0005)
    c.reset(theta_hat=0.5 * c.theta0)
    truth = c.params.theta(arm)
    out = simulate(c, arm, multisine(arm, amplitude=0.4, seed=1), arm.q_reference, T=3.0)
    err = out["theta_hat"] - truth
    Va = out["V"] + 0.5 * np.einsum("ki,ij,kj->k", err, np.linalg.inv(c.K_d), err)
    assert Va[-1] < 0.5 * Va[0]
    assert np.all(np.diff(Va) <= 1e-4 * Va[0]), (
        f"max increase {np.diff(Va).max() / Va[0]:.2e} of V_a(0)"
    )


@pytest.mark.parametrize(
    ("law", "options"),
    [
        ("direct", {}),
        ("composite", {}),
        ("composite", {"prediction": "vector"}),
        ("indirect", {}),  # least squares
        ("indirect", {"estimator": "gradient"}),
    ],
)
def test_estimates_converge_under_persistent_excitation(arm, loaded, law, options):
    c = pa.make_controller(law, arm, **options)
    truth = c.params.theta(loaded)
    out = simulate(c, loaded, multisine(arm, amplitude=0.5, seed=3), arm.q_reference, T=20.0)
    rel = np.abs(out["theta_hat"][-1] - truth) / np.abs(truth)
    assert rel.max() < 0.03, rel
    first = np.abs(out["theta_hat"][0] - truth) / np.abs(truth)
    assert rel.max() < 0.05 * first.max()
    if law == "composite":
        assert np.abs(c.e_fa).max() < 0.05  # e_fa → 0 (Theorem 4 i), N·m or W
    if law == "indirect":  # the estimator sees the prediction error alone: measured 6e-6
        assert rel.max() < 1e-3, rel
        assert np.abs(c.e_f).max() < 0.01


@pytest.mark.parametrize("diagonal", [True, False])
def test_implicit_increments_solve_the_backward_euler_step(diagonal):
    """ΔΘ̂ of the prediction term taken implicitly: (I + dt K W_fᵀ R W_f) Θ̂⁺ = Θ̂ − dt K (g +
    W_fᵀ R c), e = W_f Θ̂ + c, for a scalar (row W_f) and a vector prediction error."""
    rng = np.random.default_rng(21)
    p, n, dt = 10, 7, 0.002
    A = rng.standard_normal((p, p))
    K = np.diag(rng.uniform(0.5, 5.0, p)) if diagonal else A @ A.T + p * np.eye(p)
    theta, g = rng.standard_normal(p), rng.standard_normal(p)
    # scalar: a row w_f with a stiff gain (dt K |w_f|² R ≫ 1, as on the paper's arm)
    w_f, R, e = 30.0 * rng.standard_normal(p), 2.0, 0.7
    c = e - w_f @ theta
    new = np.linalg.solve(
        np.eye(p) + dt * R * K @ np.outer(w_f, w_f), theta - dt * K @ (g + w_f * R * c)
    )
    Kd = np.diag(K) if diagonal else K
    np.testing.assert_allclose(implicit_increment(dt, Kd, g, w_f, R, e), new - theta, atol=1e-12)
    # vector: W_f (n × p), R symmetric positive definite, the gain given by S = K⁻¹
    W_f, B = rng.standard_normal((n, p)), rng.standard_normal((n, n))
    R, e = B @ B.T + np.eye(n), rng.standard_normal(n)
    c = e - W_f @ theta
    M = np.eye(p) + dt * K @ W_f.T @ R @ W_f
    new = np.linalg.solve(M, theta - dt * K @ (g + W_f.T @ R @ c))
    S = np.linalg.inv(K)
    np.testing.assert_allclose(
        implicit_increment_vector(dt, S, g, W_f, R, e), new - theta, atol=1e-12
    )


@pytest.mark.parametrize(("law", "tol"), [("vsa1", 0.02), ("vsa2", 0.02), ("vsa3", None)])
def test_vsa_algorithms_converge_or_stay_bounded(arm, loaded, law, tol):
    """Theorem 6: Algorithms 1 and 2 converge; Algorithm 3 is uniformly ultimately bounded."""
    c = pa.make_controller(law, arm)
    out = simulate(c, loaded, step_response(), Q0_PAPER, T=6.0)
    err = np.abs(out["e"]).max(axis=1)
    late = err[out["t"] >= 5.0]
    if tol is not None:
        assert late.max() < tol
        assert err[out["t"] >= 5.5].max() <= err[(out["t"] >= 3.0) & (out["t"] < 3.5)].max()
    else:
        assert late.max() < 1.0  # bounded, with a bias set by Γ1
        assert np.all(np.isfinite(err))
    assert c.theta_s.max() <= 1e-12 or law != "vsa1"  # Algorithm 1: Θ_s only decreases from 0


# --------------------------------------------------------------------------- every law, every arm
ARMS = {
    "two-link": (None, None),
    "ur5": (pa.Payload(2.0, [0.0, 0.0, 0.05], np.diag([2e-3, 2e-3, 2e-3])), "tool0"),
    "panda_arm": (pa.Payload(1.5, [0.0, 0.0, 0.1], np.diag([1e-3, 1e-3, 1e-3])), None),
}


def _run_arm(robot_name, law):
    robot = pa.load_robot(robot_name)
    payload, body = ARMS[robot_name]
    if robot_name == "two-link":
        after, ref, q0 = robot.with_payload(pa.reference_payload()), step_response(), Q0_PAPER
    else:
        after = robot.with_payload(payload, body=body)
        ref = multisine(robot, amplitude=0.3)
        q0 = robot.integrate(ref(0.0)[0], np.full(robot.nv, 0.1))
    c = pa.make_controller(law, robot)  # default gains, derived from the robot
    out = simulate(c, robot, ref, q0, T=4.0, switch_at=1.0, plant_after=after)
    window = out["t"] >= 3.0
    return float(np.sqrt(np.mean(out["e"][window] ** 2))), out


@pytest.fixture(scope="module")
def computed_torque_rms():
    return {name: _run_arm(name, "computed-torque")[0] for name in ARMS}


@pytest.mark.parametrize("robot_name", list(ARMS))
@pytest.mark.parametrize("law", [n for n in ALL_LAWS if n != "computed-torque"])
def test_every_law_tracks_better_than_nominal_computed_torque(robot_name, law, computed_torque_rms):
    """Default gains, payload picked up at t = 1 s, RMS error over the last second."""
    rms, out = _run_arm(robot_name, law)
    assert np.all(np.isfinite(out["tau"]))
    assert rms < computed_torque_rms[robot_name], (rms, computed_torque_rms[robot_name])


# --------------------------------------------------------------------------- errors and state
def test_wrong_shapes_are_rejected(arm):
    c = pa.make_controller("direct", arm)
    z = np.zeros(2)
    with pytest.raises(pa.ShapeError, match=r"q has the wrong shape: expected \(2,\), got \(3,\)"):
        c.step(0.0, np.zeros(3), z, z, z, z)
    with pytest.raises(pa.ShapeError, match=r"ddq_d has the wrong shape"):
        c.step(0.0, z, z, z, z, [0.0])


def test_nan_state_raises_and_advances_nothing(arm):
    c = pa.make_controller("combined", arm)
    z = np.zeros(2)
    c.step(0.0, Q0_PAPER, z, z, z, z)
    before = (c.theta_d.copy(), c.theta_s.copy(), c.steps_)
    with pytest.raises(pa.NonFiniteError, match="dq contains a non-finite value at index 1: nan"):
        c.step(0.002, Q0_PAPER, np.array([0.0, np.nan]), z, z, z)
    np.testing.assert_array_equal(c.theta_d, before[0])
    np.testing.assert_array_equal(c.theta_s, before[1])
    assert c.steps_ == before[2]


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_overflowing_adaptive_state_raises_and_advances_nothing(arm):
    # τ stays finite while the increment −dt K_d Wᵀ s overflows: the step's check of the
    # increments (every 64 steps, the first included) catches it
    c = pa.make_controller("direct", arm, K_d=1e307)
    z = np.zeros(2)
    before = c.theta_hat.copy()
    with pytest.raises(
        pa.ControllerError, match=r"non-finite torque or adaptive state at t = 0\.0"
    ):
        c.step(0.0, np.array([0.1, 0.2]), np.array([1e4, 1e4]), z, z, z)
    np.testing.assert_array_equal(c.theta_hat, before)
    assert c.steps_ == 0


def test_the_increments_check_tells_an_overflowing_product_from_a_non_finite_entry():
    # the check squares each increment (one dot product); finite entries whose square
    # overflows pass, and a NaN or an infinity anywhere fails
    from pinadapt.control.laws.base import Controller
    from pinadapt.control.laws.state import AdaptiveState

    huge = np.full(4, 1e200)
    assert Controller._all_finite(AdaptiveState(theta_hat=huge), ("theta_hat",))
    for bad in (np.nan, np.inf, -np.inf):
        x = huge.copy()
        x[2] = bad
        state = AdaptiveState(theta_hat=np.zeros(3), S=np.diag([1.0, 1.0, bad]))
        assert not Controller._all_finite(AdaptiveState(theta_hat=x), ("theta_hat",))
        assert not Controller._all_finite(state, ("theta_hat", "S"))


def test_reset_restores_the_initial_adaptive_state(arm, loaded):
    c = pa.make_controller("combined-robust", arm)
    first = simulate(c, loaded, step_response(), Q0_PAPER, T=0.5)
    assert np.abs(c.theta_s).max() > 0 and c.robust.tau_c[0] < 0
    c.reset()
    np.testing.assert_array_equal(c.theta_d, c.theta0)
    np.testing.assert_array_equal(c.theta_s, 0.0)
    assert c.robust.tau_c[0] == 0.0 and c.robust.tau_0[0] == 0.0
    second = simulate(c, loaded, step_response(), Q0_PAPER, T=0.5)
    np.testing.assert_array_equal(first["tau"], second["tau"])


def test_signals_are_copies_named_by_the_law(arm):
    c = pa.make_controller("combined", arm)
    z = np.zeros(2)
    c.step(0.0, Q0_PAPER, z, z, z, z)
    sig = c.signals()
    assert set(sig) == {"e", "de", "s", "tau", "theta_hat", "theta_d", "theta_v", "theta_s"}
    sig["theta_d"][:] = 99.0
    assert not np.any(c.theta_d == 99.0)


def test_indirect_fails_loudly_when_no_estimate_keeps_the_inertia_definite(arm):
    bad = np.array([11.36, -5.0, 2.45376])  # negative inertia about the joint: D̂ indefinite
    c = pa.make_controller("indirect", arm, theta0=bad)
    z = np.zeros(2)
    with pytest.raises(pa.ControllerError, match="even the initial estimate gives an inertia"):
        c.step(0.0, Q0_PAPER, z, z, z, z)


def test_controllers_do_not_share_pinocchio_data(arm):
    a, b = pa.make_controller("direct", arm), pa.make_controller("direct", arm)
    assert a.params.data is not b.params.data


def test_friction_unknowns_are_adapted(arm):
    """With friction columns, the direct law learns the viscous coefficient of the plant."""
    # payload_max=0: the feedback of the bare arm (the 20 kg allowance stiffens it ~3x, and the
    # smaller s slows the learning below what 15 s shows)
    c = pa.make_controller(
        "direct", arm, friction=["viscous"], K_d=[4, 4, 4, 20, 20], payload_max=0.0
    )
    assert c.params.names[-2:] == ("joint1.f_v", "joint2.f_v")
    damped = pa.load_robot("two-link")
    damped.model.damping[:] = [2.0, 1.0]  # the truth of Θ reads URDF damping
    fv = np.array([2.0, 1.0])
    # the test plant has no friction of its own: the wrapper takes F(q̇) = f_v q̇ off the torque

    class Friction:
        def __init__(self, inner):
            self.inner, self.dt, self.gains = inner, inner.dt, inner.gains

        @property
        def s(self):
            return self.inner.s

        @property
        def theta_hat(self):
            return self.inner.theta_hat

        def step(self, t, q, dq, *ref):
            return self.inner.step(t, q, dq, *ref) - fv * dq  # the plant's friction

    out = simulate(Friction(c), arm, multisine(arm, amplitude=0.5, seed=3), arm.q_reference, T=15.0)
    np.testing.assert_allclose(out["theta_hat"][-1][-2:], fv, rtol=0.1)
    np.testing.assert_allclose(c.params.theta(damped)[-2:], fv)


def test_algorithm_1s_switching_gains_stay_within_their_cap():
    """theta_s_max (beyond the paper): |Θ_s| never passes it, and without it Algorithm 1's
    gains pass it in the same run; its default off the paper's arm is Θ̄, on it none."""
    from pinadapt.sim import simulate as run_sim
    from pinadapt.sim.realism import arm_reference

    ur5 = pa.load_robot("ur5")
    assert pa.make_controller("vsa1", "two-link").theta_s_max is None
    c = pa.make_controller("vsa1", ur5)
    from pinadapt.control.defaults import switching_bounds

    np.testing.assert_array_equal(c.theta_s_max, switching_bounds(c.params, c.params.theta()))
    tops = []
    for cap in (0.01, 1e9):
        ctrl = pa.make_controller("vsa1", ur5, theta_s_max=cap)
        res = run_sim(ctrl, arm_reference(ur5), T=1.0)
        tops.append(float(np.abs(res.signals["theta_s"]).max()))
    assert tops[0] <= 0.01 * (1 + 1e-12) and tops[0] > 0.009, tops
    assert tops[1] > 0.02, tops
