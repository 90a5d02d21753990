"""The simulator: integration error, events and effects on the applied torque, Results."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pinadapt as pa
from pinadapt.results import Result, ResultError
from pinadapt.sim import (
    DisturbancePhase,
    PayloadEvent,
    Scenario,
    paper_disturbances,
    paper_scenario,
    simulate,
)
from pinadapt.sim.reference import MultiSine, ReferenceModel


class Constant:
    """A 'controller' that applies a fixed torque (or a function of the state)."""

    def __init__(self, robot, tau=None, fn=None, dt=0.002):
        self.robot, self.dt = robot, dt
        self.tau = np.zeros(robot.nv) if tau is None else np.asarray(tau, float)
        self.fn = fn

    def step(self, t, q, dq, *ref):
        return self.fn(t, q, dq) if self.fn is not None else self.tau.copy()


@pytest.fixture(scope="module")
def arm():
    return pa.load_robot("two-link")


def _energy(robot, r):
    return np.array([robot.energy(q, dq) for q, dq in zip(r.q, r.dq, strict=True)])


def test_free_swing_conserves_energy(arm):
    r = simulate(Constant(arm), plant=arm, T=20.0, q0=[0.3, -0.5])
    H = _energy(arm, r)
    scale = H[0] - arm.potential_energy([-np.pi / 2, 0.0])  # energy of the swing
    assert r.ok and r.t.size == 10000
    assert np.abs(H - H[0]).max() < 1e-8 * scale


def test_continuous_joints_integrate_like_revolute_ones():
    """The double pendulum with continuous joints (q = (cos, sin)) moves exactly like its
    revolute twin, and both conserve energy to RK4 accuracy (it whirls at 70 rad/s)."""
    cont, rev = pa.load_robot("double_pendulum_continuous"), pa.load_robot("double_pendulum")
    angles = np.array([0.8, -0.4])
    rc = simulate(Constant(cont), plant=cont, T=5.0, q0=cont.integrate(cont.q_reference, angles))
    rr = simulate(Constant(rev), plant=rev, T=5.0, q0=angles)
    theta = np.arctan2(rc.q[:, [1, 3]], rc.q[:, [0, 2]])
    wrapped = (theta - rr.q + np.pi) % (2 * np.pi) - np.pi
    early = rr.t < 2.0  # the double pendulum is chaotic: rounding differences grow after that
    np.testing.assert_allclose(wrapped[early], 0.0, atol=1e-8)
    H = _energy(cont, rc)
    assert np.abs(H - H[0]).max() < 5e-6 * abs(H[0])  # 2.2e-6 measured at the default step


def test_payload_event_switches_the_plant_at_its_time(arm):
    """Holding the no-payload arm with its own gravity torque: still until t = 1 s, falls after."""
    q0 = np.array([0.2, 0.3])
    hold = Constant(arm, fn=lambda t, q, dq: arm.G(q0))
    sc = Scenario((PayloadEvent(1.0, pa.reference_payload()),))
    r = simulate(hold, plant=arm, scenario=sc, T=1.5, q0=q0)
    before, after = r.t < 1.0, r.t >= 1.002
    assert np.abs(r.dq[before]).max() < 1e-9
    assert np.abs(r.dq[after]).max() > 0.1
    assert r.metrics["payload_time"] == 1.0


def test_disturbance_schedule_is_applied_as_read(arm):
    """τ_d recorded at each sample follows the table of paper_disturbances()."""
    sc = Scenario(disturbances=paper_disturbances())
    r = simulate(
        Constant(arm, fn=lambda t, q, dq: arm.G(q)), plant=arm, scenario=sc, T=20.0, q0=[0.1, 0.2]
    )
    t, dq, d = r.t, r.dq, r.tau_dist
    sgn = np.sign(dq)
    expected = np.where(
        (t < 1.0)[:, None],
        0.5 * sgn,
        np.where(
            (t < 5.0)[:, None],
            1.0,
            np.where(
                (t < 10.0)[:, None],
                0.5 * dq + 0.5 * sgn + 0.5,
                np.where(
                    (t < 15.0)[:, None],
                    0.5 * dq - 1.0,
                    np.column_stack(
                        [dq[:, 0] + 1 + np.sin(t), 0.5 * dq[:, 1] + 1 + 0.5 * np.cos(t)]
                    ),
                ),
            ),
        ),
    )
    np.testing.assert_allclose(d, expected, atol=1e-12)


def test_a_disturbance_acts_like_a_torque_taken_off(arm):
    """D q̈ + C q̇ + G + τ_d = τ: a constant bias b equals the controller subtracting b."""
    b = np.array([3.0, -2.0])
    sc = Scenario(disturbances=(DisturbancePhase(0.0, np.inf, bias=b),))
    r1 = simulate(Constant(arm, tau=[50.0, 10.0]), plant=arm, scenario=sc, T=1.0, q0=[0.1, 0.2])
    r2 = simulate(Constant(arm, tau=np.array([50.0, 10.0]) - b), plant=arm, T=1.0, q0=[0.1, 0.2])
    np.testing.assert_allclose(r1.q, r2.q, atol=1e-12)
    np.testing.assert_allclose(r1.tau_dist, np.tile(b, (r1.t.size, 1)))


def test_actuator_lag_is_first_order_on_the_joint_torque(arm):
    """η Ż = −Z + U (84): for a constant U from Z(0) = 0, Z(t) = U (1 − e^{−t/η})."""
    U = np.array([40.0, -5.0])
    eta = 0.15
    r = simulate(
        Constant(arm, tau=U), plant=arm, scenario=Scenario(actuator_eta=eta), T=1.0, q0=[0.0, 0.0]
    )
    np.testing.assert_allclose(r.tau, np.tile(U, (r.t.size, 1)))
    np.testing.assert_allclose(r.tau_joint, U * (1 - np.exp(-r.t / eta))[:, None], atol=1e-12)


def test_saturation_clips_at_the_effort_limits(arm):
    r = simulate(
        Constant(arm, tau=[5000.0, -3000.0]), plant=arm, scenario=Scenario(saturate=True), T=0.02
    )
    np.testing.assert_array_equal(r.tau[0], [1000.0, -1000.0])


def test_measurement_noise_is_seeded(arm):
    seen = []
    ctrl = Constant(arm, fn=lambda t, q, dq: (seen.append(q.copy()), arm.G(q))[1])
    sc = Scenario(noise_q=1e-3, seed=4)
    r = simulate(ctrl, plant=arm, scenario=sc, T=0.1, q0=[0.1, 0.2])
    noise = np.array(seen) - r.q
    assert 3e-4 < noise.std() < 3e-3
    seen.clear()
    simulate(ctrl, plant=arm, scenario=sc, T=0.1, q0=[0.1, 0.2])
    np.testing.assert_array_equal(np.array(seen) - r.q, noise)


def test_divergence_is_a_status_not_a_crash(arm):
    r = simulate(Constant(arm, fn=lambda t, q, dq: 1e4 * np.exp(t) * np.ones(2)), plant=arm, T=5.0)
    assert r.status == "diverged" and "diverged" in r.message
    assert 0 < r.t.size < 2500 and np.all(np.isfinite(r.q))


def test_controller_error_stops_the_run_and_keeps_the_rest(arm):
    c = pa.make_controller("indirect", arm, theta0=[11.36, -5.0, 2.45376])
    r = simulate(c, plant=arm, T=1.0, q0=[-np.pi / 2, 0.57])
    assert r.status == "failed" and "even the initial estimate" in r.message
    assert r.t.size == 0


def test_reference_model_matches_its_closed_form(arm):
    ref = ReferenceModel(steps=[(0.0, [1.0, 1.5])])
    t = np.arange(0, 5, 0.002)
    q, dq, ddq = ref.sample(arm, t)
    xi, w = 0.707, 4.0
    wd = w * np.sqrt(1 - xi**2)
    x = 1 - np.exp(-xi * w * t) * (np.cos(wd * t) + xi / np.sqrt(1 - xi**2) * np.sin(wd * t))
    np.testing.assert_allclose(q, np.outer(x, [1.0, 1.5]), atol=1e-10)
    lhs = ddq + 2 * xi * w * dq + w**2 * q
    np.testing.assert_allclose(lhs, np.tile(w**2 * np.array([1.0, 1.5]), (t.size, 1)), atol=1e-9)


def test_paper_reference_switches_at_ten_seconds(arm):
    q, _, _ = ReferenceModel().sample(arm, np.arange(0, 20, 0.002))
    assert q[4999, 0] == pytest.approx(1.0, abs=2e-3)  # settled at r1 = 1 before t = 10 s
    assert q[-1, 1] == pytest.approx(-1.5, abs=2e-3)


def test_multisine_derivatives_are_consistent():
    robot = pa.load_robot("ur5")
    t = np.arange(0, 2, 1e-4)
    q, dq, ddq = MultiSine(seed=2).sample(robot, t)
    np.testing.assert_allclose(np.gradient(q, t, axis=0)[5:-5], dq[5:-5], atol=1e-6)
    np.testing.assert_allclose(np.gradient(dq, t, axis=0)[5:-5], ddq[5:-5], atol=1e-5)


def test_result_round_trips_exactly(tmp_path, arm):
    c = pa.make_controller("combined", arm)
    r = simulate(c, scenario=paper_scenario("disturbance"), T=1.5, q0=[-np.pi / 2, 0.57])
    r.save(tmp_path / "run")
    back = Result.load(tmp_path / "run")
    for name in ("t", "q", "dq", "q_d", "e", "tau", "tau_joint", "tau_dist", "theta_true"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    assert set(back.signals) == set(r.signals)
    for k in r.signals:
        np.testing.assert_array_equal(back.signals[k], r.signals[k])
    assert back.options == json.loads(json.dumps(r.options))
    assert back.metrics == json.loads(json.dumps(r.metrics))
    # readable without pinadapt
    meta = json.loads((tmp_path / "run" / "result.json").read_text())
    assert meta["options"]["controller"]["law"] == "combined"
    assert np.load(tmp_path / "run" / "arrays.npz")["tau"].shape == r.tau.shape


def test_loading_a_folder_without_a_result_says_so(tmp_path):
    with pytest.raises(
        ResultError, match=r"no pinadapt Result in '.*': expected result.json and arrays.npz"
    ):
        Result.load(tmp_path)


def test_metrics_and_options_are_recorded(arm):
    c = pa.make_controller("direct", arm)
    r = simulate(c, scenario=paper_scenario("ideal"), T=3.0, q0=[-np.pi / 2, 0.57])
    m = r.metrics
    for key in (
        "rms_error",
        "max_error",
        "rms_after_payload",
        "rms_steady",
        "settling_time",
        "effort_rms",
        "chattering",
        "param_error",
    ):
        assert key in m
    assert 1.5707 < m["max_error"] < 1.6  # the initial error, grown a little as the arm starts
    assert r.options["scenario"]["payloads"][0]["payload"]["mass"] == 20.0
    assert r.options["controller"]["K_d"] == (4 * np.eye(3)).tolist()
    np.testing.assert_allclose(r.theta_true[-1], [31.36, 5.8976, 12.544])


def test_every_metric_a_run_can_have_is_documented_and_an_unknown_one_is_named(arm, tmp_path):
    from pinadapt.results import ARM_METRICS, METRICS

    sc = Scenario(payloads=(PayloadEvent(0.5, pa.Payload(5.0, [0, 0, 0.1])),), saturate=True)
    r = simulate(pa.make_controller("direct", arm), scenario=sc, T=1.0, q0=[-np.pi / 2, 0.57])
    # with a pickup and saturating drives a simulated run has every metric there is but an
    # arm run's
    assert set(r.metrics) == set(METRICS) - ARM_METRICS
    assert len(ARM_METRICS) == 11
    with pytest.raises(pa.UnknownNameError, match=r"unknown metric 'rms_torque'.*effort_rms"):
        r.metrics["rms_torque"]
    assert r.metrics.get("rms_torque") is None
    bare = simulate(pa.make_controller("pd", arm), scenario=Scenario(), T=0.2)
    with pytest.raises(KeyError, match=r"this run has no metric 'saturated_share'"):
        bare.metrics["saturated_share"]
    # a loaded run's metrics answer the same way
    r.save(tmp_path / "run")
    with pytest.raises(pa.UnknownNameError, match="unknown metric"):
        Result.load(tmp_path / "run").metrics["rms_torque"]


def test_a_scenario_or_reference_of_the_wrong_kind_is_named(arm):
    from pinadapt.sim.realism import realistic_scenario

    c = pa.make_controller("pd", arm)
    pair = realistic_scenario(arm, "pickup")
    with pytest.raises(pa.ParameterError, match=r"got tuple \(realistic_scenario returns a pair"):
        simulate(c, scenario=pair, T=0.1)
    with pytest.raises(pa.ParameterError, match=r"scenario must be a pinadapt\.sim\.Scenario"):
        simulate(c, scenario={"payloads": []}, T=0.1)
    with pytest.raises(pa.ParameterError, match=r"reference must be .* got list"):
        simulate(c, [0.0, 0.0], T=0.1)


def test_plant_with_other_joints_is_rejected(arm):
    c = pa.make_controller("direct", arm)
    with pytest.raises(pa.ParameterError, match="the controller was made for joints"):
        simulate(c, plant=pa.load_robot("ur5"), T=0.1)


def test_result_records_the_lyapunov_function_with_the_true_inertia(arm):
    """With exact parameters and μ = 1, V of (5) recorded by the simulator decays (Theorem 1)."""
    c = pa.make_controller("direct", arm, K_d=1e-12, mu=1.0, dt=0.001)
    r = simulate(c, T=2.0, q0=[-np.pi / 2, 0.57])
    V = r.signals["V"][:, 0]
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert np.all(V <= V[0] * np.exp(-2.0 * r.t) * (1 + 1e-3))
    s, e = r.signals["s"][0], r.e[0]
    np.testing.assert_allclose(V[0], 0.5 * s @ arm.D(r.q[0]) @ s + 0.5 * e @ (10 * np.eye(2)) @ e)


def test_a_scenario_round_trips_through_its_dict_with_every_field():
    """to_dict → from_dict gives the same scenario, every field set; an unknown key is refused,
    a missing one defaulted."""
    import dataclasses

    from pinadapt.sim import DisturbancePhase, PayloadEvent

    sc = Scenario(
        payloads=(PayloadEvent(1.0, pa.Payload.point(2.0, (0, 0, 0.05)), "tool0"),),
        disturbances=(DisturbancePhase(0.0, 1.0, viscous=0.5, bias=[1.0, 2.0]),),
        actuator_eta=0.005,
        saturate=True,
        noise_q=1e-3,
        noise_dq=1e-2,
        seed=3,
        name="everything",
        encoder_counts=2**17,
        velocity_cutoff=200.0,
        delay=1,
        friction_viscous=[0.1, 0.2],
        friction_coulomb=0.3,
        push=(5.0, 0.2, (20.0, 0.0, 0.0, 0.0, 0.0, 2.0), None),
    )
    again = Scenario.from_dict(sc.to_dict())
    assert again.to_dict() == sc.to_dict()
    assert {f.name for f in dataclasses.fields(Scenario)} <= set(sc.to_dict())
    assert Scenario.from_dict({"name": "x"}) == Scenario(name="x")
    with pytest.raises(pa.ParameterError, match=r"unknown scenario field\(s\) \['nois_q'\]"):
        Scenario.from_dict({"nois_q": 1e-3})


def test_the_sweeps_disturbance_scale_keeps_every_other_field():
    from pinadapt.study.sweep import DEFAULTS, _scenario

    robot = pa.load_robot("two-link")
    opts = {**DEFAULTS, "scenario": "disturbance", "disturbance_scale": 2.0}
    sc = _scenario(opts, robot)
    base = _scenario({**opts, "disturbance_scale": 1.0}, robot)
    assert {k: v for k, v in sc.to_dict().items() if k != "disturbances"} == {
        k: v for k, v in base.to_dict().items() if k != "disturbances"
    }
    np.testing.assert_allclose(
        sc.disturbances[0].arrays(2)[0], 2 * base.disturbances[0].arrays(2)[0]
    )
