"""The projection onto the bounded, physically consistent set (pinadapt.control.projection): exact on
recorded projections against an independent conic solve, never outside the set, bounded by
the step's work, and never raising anything but a PinadaptError."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _conic import independent_projection
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinadapt as pa
from pinadapt.control.adaptation import DEFAULT_WORK, Adaptation
from pinadapt.control.projection import ConvexSet, Work
from pinadapt.control.projection.faces import box_project
from pinadapt.errors import BoundWarning
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, realistic_scenario

DATA = Path(__file__).parent / "data" / "projections.npz"


def _recorded():
    d = np.load(DATA)
    sets = []
    for k in range(len(d["S"])):
        cset = ConvexSet(d["lo"][k], d["hi"][k], [("body", np.arange(10), d["floor"][k])])
        inside = next(
            c
            for c in (np.clip(d["floor"][k] * f, cset.lo + 1e-6, cset.hi - 1e-6) for f in (2, 10))
            if cset.strictly_inside(c)
        )
        sets.append((cset, inside, d["S"][k]))
    return d, sets


def _rel(x, ref, S):
    return math.sqrt(((x - ref) ** 2 * S).sum() / ((ref**2) * S).sum())


def test_recorded_projections_are_exact():
    """1,201 projections recorded on UR5 and the Panda (direct, composite, combined, indirect;
    projection and the combined law's natural rule; pickups with and without noise; the 700
    the face search found hardest among ~14,000, and 500 others): each within 1e-6 (relative,
    in the law's metric) of the recorded exact point and of an independent conic solve, and in
    the set — whether the face solves or the conic solve found it. The independent conic solve
    is itself only ~5e-6 accurate here: against it, the distance is at most 2e-5."""
    d, sets = _recorded()
    worst = worst_ind = 0.0
    solvers = {"face": 0, "conic": 0}
    for k, (y, x_ref, i) in enumerate(zip(d["y"], d["x"], d["set"], strict=True)):
        cset, inside, S = sets[i]
        cset.forget()
        x = cset.project(y, S, inside, work=Work())
        assert cset.contains(x), k
        assert cset.stats.budget_misses == 0
        solvers["face"] += cset.stats.face
        solvers["conic"] += cset.stats.conic
        worst = max(worst, _rel(x, x_ref, S))
        if k % 6 == 0:
            ind = independent_projection(y, S, cset.lo, cset.hi, cset.bodies[0][2])
            worst_ind = max(worst_ind, _rel(x, ind, S))
    assert d["y"].shape[0] >= 1000
    assert worst <= 1e-6 and worst_ind <= 2e-5, (worst, worst_ind)
    assert solvers["face"] >= 300 and solvers["conic"] >= 300, solvers  # both paths exercised


def test_the_stall_of_the_interior_point_method_is_a_conic_solve():
    """The UR5 indirect law's projection that took the interior-point method 0.54 s (a point
    3e-8 outside the cone on which the face solves fail): the conic solve within a step's
    default work, exact after one face solve."""
    d, sets = _recorded()
    k = 0  # the first recorded case is that one
    cset, inside, S = sets[d["set"][k]]
    cset.forget()
    x = cset.project(d["y"][k], S, inside, work=Work(DEFAULT_WORK))
    assert cset.stats.to_dict() == {
        "budget_misses": 0,
        "clipped": 0,
        "conic": 1,
        "face": 0,
        "kept_face": 0,
        "polished": 1,
        "projections": 1,
    }
    assert _rel(x, d["x"][k], S) <= 1e-6


def _ur5_rule():
    ctrl = pa.make_controller("direct", "ur5", adaptation="projection")
    return ctrl, ctrl.rule


def test_out_of_work_keeps_the_last_estimate_and_counts_it():
    """With no work left the body keeps its point of the set (the last estimate), the miss is
    counted, and the body's next projection starts with the conic solve."""
    ctrl, rule = _ur5_rule()
    cset = rule.set
    theta = ctrl.theta0.copy()
    rng = np.random.default_rng(4)
    for _ in range(20):  # a point outside, well away from the set
        y = theta + rng.normal(0, 0.5, theta.size) * (1 + np.abs(theta))
        if not cset.contains(y):
            break
    x = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(0.5))
    np.testing.assert_array_equal(x, theta)
    assert cset.stats.budget_misses == 1 and cset.contains(x)
    memo = cset._memo[0][0]
    assert memo == {"conic": True}
    x2 = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
    assert cset.stats.conic == 1 and cset.contains(x2) and not np.array_equal(x2, theta)


@pytest.mark.parametrize("seconds", [None, 1e-9])
def test_a_starved_run_stays_in_the_set(seconds):
    """A UR5 pickup with one unit of work a step (or a step deadline of 1 ns): projections
    run out of work, each such step takes the closed-form point, every sample stays in the set,
    and the diagnostics count the misses."""
    robot = pa.load_robot("ur5")
    opts = {"projection_work": 1.0} if seconds is None else {"deadline": seconds}
    ctrl = pa.make_controller("direct", robot, adaptation="projection", **opts)
    scen, _ = realistic_scenario(robot, ["pickup", "noise"], T=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundWarning)
        res = simulate(ctrl, arm_reference(robot), scenario=scen, T=2.0)
    cset = ctrl.rule.set
    assert all(cset.contains(th) for th in res.signals["theta_hat"])
    d = res.diagnostics
    assert d["budget_misses"] > 0 and d["steps"] == res.t.size
    assert d["work_per_step"] == (1.0 if seconds is None else DEFAULT_WORK)
    assert d["deadline"] == seconds
    assert d["deadline_misses"] == (0 if seconds is None else d["missed_steps"])
    assert 0 < d["missed_steps"] <= d["budget_misses"]


def test_a_run_is_repeatable_whatever_the_machine():
    """The work is counted, not timed: two runs of the same controller give the same torques
    to the last bit (a wall-clock budget is the user's choice in a real loop only)."""
    robot = pa.load_robot("ur5")
    ctrl = pa.make_controller("combined", robot, adaptation="projection")
    scen, _ = realistic_scenario(robot, ["pickup", "noise"], T=1.5)
    r1 = simulate(ctrl, arm_reference(robot), scenario=scen, T=1.5)
    ctrl.reset()
    r2 = simulate(ctrl, arm_reference(robot), scenario=scen, T=1.5)
    np.testing.assert_array_equal(r1.tau, r2.tau)
    assert r1.diagnostics["projections"] > 0
    for k in ("projections", "kept_face", "face", "conic", "budget_misses"):
        assert r1.diagnostics[k] == r2.diagnostics[k]


def test_far_out_points_on_ur5_and_the_panda():
    """Points far outside the default sets (ε = 0 and 0.1, UR5 and the 7-DOF Panda): a point
    of the set every time, no ZeroDivisionError from a degenerate low-rank start."""
    rng = np.random.default_rng(7)
    for name in ("ur5", "panda_arm"):
        for eps in (0.0, 0.1):
            ctrl = pa.make_controller("direct", name, adaptation="projection", epsilon=eps)
            rule, theta = ctrl.rule, ctrl.theta0
            for _ in range(150):
                y = theta + rng.standard_cauchy(theta.size) * (1 + np.abs(theta)) * 10
                inc = rule.increment(theta, y - theta)
                assert rule.set.contains(theta + inc)


# ----------------------------------------------------------------------------- fuzzing
_BODY = pin.Inertia(1.5, np.array([0.0, 0.01, 0.05]), np.diag([0.02, 0.025, 0.015]))


@st.composite
def _cases(draw):
    """A rule on one or two whole bodies (masses from grams to kilograms), a metric that is
    diagonal or full and as ill-conditioned as 1e8, bounds or none, and a point from near the
    set to 1e6 away."""
    nb = draw(st.integers(1, 2))
    scale = 10.0 ** draw(st.floats(-3.0, 1.0))  # a body of a few grams to ten kilograms
    nominal = np.concatenate([_BODY.toDynamicParameters() * scale for _ in range(nb)])
    p = nominal.size
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    cond = 10.0 ** draw(st.floats(0.0, 8.0))
    if draw(st.booleans()):
        K = np.diag(np.exp(rng.uniform(0, math.log(cond), p)))
    else:
        Q, _ = np.linalg.qr(rng.standard_normal((p, p)))
        K = (Q * np.exp(rng.uniform(0, math.log(cond), p))) @ Q.T
    bounded = draw(st.booleans())
    lo = nominal - 2 * np.abs(nominal) - 0.1 * scale if bounded else None
    hi = nominal + 2 * np.abs(nominal) + 0.1 * scale if bounded else None
    eps = draw(st.sampled_from([0.0, 0.1, 0.5]))
    far = 10.0 ** draw(st.floats(-4.0, 6.0))
    y = nominal + rng.standard_normal(p) * far * (np.abs(nominal) + 1e-3 * scale)
    bodies = [(f"b{k}", np.arange(10 * k, 10 * k + 10)) for k in range(nb)]
    return Adaptation("projection", lo, hi, bodies, np.full(nb, eps)), K, nominal, y


@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(_cases())
def test_fuzz_the_projection_rule(case):
    """Whatever the point and the metric: the rule returns a point of the set, or raises a
    PinadaptError (never another exception), and the set's diagnostics stay consistent."""
    spec, K, nominal, y = case
    rule = spec.build(K, nominal, 0.002)
    rule.check_initial(nominal)
    rule.start_step()
    try:
        inc = rule.increment(nominal, y - nominal)
    except pa.PinadaptError:
        return
    x = nominal + inc
    assert np.isfinite(x).all()
    assert rule.set.contains(x)
    s = rule.set.stats
    assert s.conic >= s.polished and s.projections >= s.clipped + s.kept_face + s.face


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1), st.floats(-3.0, 3.0))
def test_fuzz_the_retraction(seed, log_step):
    """x in C, any step d: x + t ⊙ d is in C, with one t in [0, 1] per body (and per free
    coordinate), so every component keeps its sign; a step that stays in C is taken whole."""
    rng = np.random.default_rng(seed)
    pi0 = _BODY.toDynamicParameters()
    nominal = np.concatenate([pi0, [0.3, -0.2]])  # a body and two free coordinates
    lo = nominal - np.abs(nominal) - 0.05
    hi = nominal + np.abs(nominal) + 0.05
    cset = ConvexSet(lo, hi, [("b", np.arange(10), 0.1 * pi0)])
    x = nominal + rng.normal(0, 0.02, 12) * np.abs(nominal).clip(0.01)
    if not cset.contains(x):
        x = nominal
    d = rng.standard_normal(12) * (10.0**log_step) * np.abs(nominal).clip(0.01)
    out = cset.retract(x, d)
    assert cset.contains(out)
    big = np.abs(d) > 1e-3 * np.abs(x) + 1e-12  # where rounding of x + t d is below 1e-9 of t
    t = (out - x)[big] / d[big]
    assert (t >= -1e-9).all() and (t <= 1 + 1e-9).all()
    body_t = t[: int(big[:10].sum())]
    if body_t.size:
        assert np.ptp(body_t) <= 1e-9
    if cset.contains(x + d):
        np.testing.assert_array_equal(out, x + d)


def test_only_pinadapt_errors_leave_a_step(monkeypatch):
    """An internal failure (here a ZeroDivisionError inside the regressor) becomes a
    ControllerError naming the law and the time, and the step advances nothing."""
    ctrl = pa.make_controller("direct", "ur5", adaptation="projection")
    q = ctrl.robot.q_reference.copy()
    z = np.zeros(ctrl.nv)
    ctrl.step(0.0, q, z, q, z, z)
    before = ctrl.theta_hat_.copy()

    def broken(*a, **k):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(ctrl.params, "_passive", broken)
    with pytest.raises(pa.ControllerError, match=r"law 'direct' failed at t = 0.002.*Zero"):
        ctrl.step(0.002, q, z, q, z, z)
    np.testing.assert_array_equal(ctrl.theta_hat_, before)
    assert ctrl.steps_ == 1 and ctrl.t == 0.0 and ctrl.diagnostics()["failed_steps"] == 1


def test_an_estimate_held_at_a_bound_is_reported():
    """A mass bound below the payload the arm picks up: the estimate sits at it for most of the
    run, and simulate warns, naming the parameter, the bound and the share."""
    robot = pa.load_robot("ur5")
    ctrl = pa.make_controller("direct", robot, adaptation="projection")
    k = ctrl.params.names.index("wrist_3_link.m")
    hi = ctrl.rule.set.hi.copy()
    hi[k] = 1.0  # the nominal link is 0.19 kg; the pickup adds the rated 5 kg
    ctrl = pa.make_controller("direct", robot, adaptation="projection", theta_max=hi)
    scen, _ = realistic_scenario(robot, ["pickup"], T=3.0)
    with pytest.warns(BoundWarning, match=r"wrist_3_link\.m at theta_max = 1 in \d+ % of the"):
        res = simulate(ctrl, arm_reference(robot), scenario=scen, T=3.0)
    held = res.diagnostics["held"][0]
    assert held["parameter"] == "wrist_3_link.m" and held["bound"] == "theta_max"
    assert 0.5 < held["fraction"] <= 2.0 / 3.0 + 1e-9  # held from the pickup at 1 s on
    loaded = pa.results.Result.load(res.save(Path(pytest.importorskip("tempfile").mkdtemp())))
    assert loaded.diagnostics == res.diagnostics


def test_box_projection_in_a_full_metric_is_its_active_set():
    """Bounds only, a full metric (the least-squares indirect law on the paper's unknowns):
    the active-set solve, against the independent conic solve's KKT point."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        A = rng.standard_normal((3, 3))
        S = A @ A.T + 0.1 * np.eye(3)
        lo, hi = np.array([0.0, 0.0, -13.0]), np.array([32.0, 6.0, 13.0])
        y = rng.normal([16, 3, 0], [30, 6, 20])
        x = box_project(y, S, lo, hi)
        if x is None:
            continue
        # KKT: S (x − y) + μ_hi − μ_lo = 0 with μ ≥ 0 on the active bounds only
        g = S @ (x - y)
        at_lo, at_hi = np.isclose(x, lo), np.isclose(x, hi)
        free = ~(at_lo | at_hi)
        assert np.all(np.abs(g[free]) <= 1e-9 * (1 + np.abs(S).max() * np.abs(y).max()))
        assert np.all(g[at_lo] >= -1e-9) and np.all(g[at_hi] <= 1e-9)
        assert np.all(x >= lo) and np.all(x <= hi)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 2**31 - 1), st.floats(-3.0, 1.0))
def test_the_body_step_goes_as_far_as_the_set_allows(seed, log_step):
    """The cut of one body's step (the closed form of a missed projection and of a late
    worker answer): from xb in the set along db, in the set, and a millionth further is out
    of it (a bound or the pseudo-inertia's margin) unless the whole step was taken."""
    from pinadapt.control.projection.convex import _body_step

    rng = np.random.default_rng(seed)
    pi0 = _BODY.toDynamicParameters()
    lo = pi0 - np.abs(pi0) - 0.05
    hi = pi0 + np.abs(pi0) + 0.05
    off = 0.1 * pi0
    cset = ConvexSet(lo, hi, [("b", np.arange(10), off)])
    xb = pi0 + rng.normal(0, 0.02, 10) * np.abs(pi0).clip(0.01)
    if not cset.contains(xb):
        xb = pi0.copy()
    db = rng.standard_normal(10) * (10.0**log_step) * np.abs(pi0).clip(0.01)
    out = _body_step(xb, db, lo, hi, off)
    assert cset.contains(out)
    k = int(np.argmax(np.abs(db)))
    t = (out - xb)[k] / db[k]
    assert -1e-12 <= t <= 1.0 + 1e-12
    np.testing.assert_allclose(out, xb + t * db, rtol=0, atol=1e-12 * (1 + np.abs(xb).max()))
    if t < 1.0 - 1e-6:
        assert not cset.contains(xb + (t + 1e-6 * max(t, 1e-3)) * db)


def test_a_kept_face_solve_leaves_its_own_point_for_the_next_one():
    """A body projected on the face it was kept on records that projection (its point and
    multipliers), so that the next sample's Newton solve starts one sample away, not at the
    face search that first found the face."""
    ctrl, rule = _ur5_rule()
    cset = rule.set
    theta = ctrl.theta0.copy()
    (_, idx, _), *_ = cset.bodies
    rng = np.random.default_rng(5)
    for _ in range(200):  # a point on a face of rank one: its next sample is kept on it
        y = theta.copy()
        y[idx] = theta[idx] + rng.normal(0, 0.03, 10) * (1 + np.abs(theta[idx]))
        cset.forget()
        x1 = cset.project(y, rule.S, lambda: rule._start(theta), work=Work())
        memo = cset._memo[0][0]
        if cset.stats.face == 1 and memo["face"][0] == 1:
            break
    else:
        pytest.fail("no point on a face of rank one")
    np.testing.assert_array_equal(memo["face"][3], x1[idx])
    y2 = y.copy()
    y2[idx] += 1e-3 * (y[idx] - x1[idx])  # a little further out, along the same normal
    x2 = cset.project(y2, rule.S, lambda: rule._start(theta), work=Work())
    assert cset.stats.kept_face == 1 and cset.contains(x2)
    rank, _, _, last, last_a = cset._memo[0][0]["face"]
    assert rank == 1
    np.testing.assert_array_equal(last, x2[idx])
    np.testing.assert_allclose(last_a, rule.S[idx] * (x2[idx] - y2[idx]), rtol=1e-9)


def test_a_kept_rank_one_face_is_solved_in_two_newton_steps_to_the_last_bits(monkeypatch):
    """From the face's last solution (its v, and ω linearised there) the rank-one Newton solve
    of the next sample stops after the step that the quadratic regime makes exact: two steps,
    the same point as the solve that takes a third step to confirm it."""
    import pinadapt.control.projection.faces as faces

    ctrl, rule = _ur5_rule()
    cset = rule.set
    theta = ctrl.theta0.copy()
    (_, idx, _), *_ = cset.bodies
    rng = np.random.default_rng(5)
    for _ in range(200):
        y = theta.copy()
        y[idx] = theta[idx] + rng.normal(0, 0.03, 10) * (1 + np.abs(theta[idx]))
        cset.forget()
        cset.project(y, rule.S, lambda: rule._start(theta), work=Work())
        if cset.stats.face == 1 and cset._memo[0][0]["face"][0] == 1:
            break
    else:
        pytest.fail("no point on a face of rank one")
    rank, h_lo, h_hi, last, last_a = cset._memo[0][0]["face"]
    lo, hi, off = cset.lo[idx], cset.hi[idx], cset.bodies[0][2]
    S = rule.S[idx]
    calls = []
    solve = faces._dgesv

    def counted(*args, **kw):
        calls.append(1)
        return solve(*args, **kw)

    monkeypatch.setattr(faces, "_dgesv", counted)
    points, steps = [], []
    for quadratic in (faces.QUADRATIC_TOL, 0.0):
        monkeypatch.setattr(faces, "QUADRATIC_TOL", quadratic)
        for scale in (1e-4, 1e-3):  # a step of the next sample, not along the face's normal
            y2 = y[idx] + scale * np.abs(y[idx]) * np.random.default_rng(7).standard_normal(10)
            calls.clear()
            x2 = faces.face_at(y2, S, lo, hi, off, rank, h_lo, h_hi, last, Work(), last_a, {})
            assert x2 is not None
            points.append(x2)
            steps.append(len(calls))
    assert max(steps[:2]) <= 2 and sum(steps[:2]) < sum(steps[2:])
    for a, b in zip(points[:2], points[2:], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize(
    ("arm", "law"), [("xarm7", "direct"), ("ur10", "indirect"), ("ur10", "direct")]
)
def test_a_payload_that_keeps_a_body_on_its_face_needs_few_conic_solves(arm, law):
    """During a pickup the carrying body's estimate rides a face of the consistency cone (a
    face of rank two on UR10, with the direct law's wrist I_yy at its bound too, of rank
    three, a point mass, on the xArm7) for hundreds of samples. One solve on the kept face,
    started where the last sample ended, finds each projection within the default work: the
    conic solver is for the changes of face (it was 29 % of the xArm7's projections and 18 % of
    UR10's when each solve restarted from the face search's point and a face of rank two or
    three, or one with a bound held, did not fit the face solves' share)."""
    robot = pa.load_robot(arm)
    ctrl = pa.make_controller(law, robot, adaptation="projection")
    scen, _ = realistic_scenario(robot, ["pickup"], T=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundWarning)
        res = simulate(ctrl, arm_reference(robot), scenario=scen, T=2.0, record_signals=False)
    d = res.diagnostics
    assert res.ok and d["projections"] >= 150 and d["budget_misses"] == 0
    assert d["kept_face"] + d["clipped"] >= 0.85 * d["projections"], d  # a clip: only bounds
    assert d["conic"] <= 0.1 * d["projections"], d
