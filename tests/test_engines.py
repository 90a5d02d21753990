"""The MuJoCo engine against the Pinocchio engine: same controller, same scenario, same RK4
steps; only the dynamics code differs (MuJoCo's mj_forward against Pinocchio's ABA)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pinadapt as pa
from pinadapt.sim import PayloadEvent, Scenario, paper_scenario, simulate
from pinadapt.sim.engines import MujocoEngine, PinocchioEngine, make_engine
from pinadapt.sim.reference import MultiSine

pytest.importorskip("mujoco")

Q0 = (-math.pi / 2, 0.57)
#: both engines take the same RK4 steps on dynamics that agree to ~1e-15 per evaluation, so the
#: trajectories of a smooth law agree to rounding; measured 7e-16 to 5e-14 rad over these runs
SMOOTH_TOL = 1e-9


def _both(make, **kw):
    return [simulate(make(), engine=e, **kw) for e in ("pinocchio", "mujoco")]


def _gap(a, b):
    m = min(a.t.size, b.t.size)
    assert a.t.size == b.t.size
    return float(np.abs(a.q[:m] - b.q[:m]).max()), float(
        np.abs(a.tau_joint[:m] - b.tau_joint[:m]).max()
    )


@pytest.mark.parametrize(
    ("scenario", "gains"),
    [("ideal", {}), ("unmodelled", {"K_d": 1.0}), ("disturbance", {})],
)
def test_the_engines_agree_on_the_papers_scenarios(scenario, gains):
    a, b = _both(
        lambda: pa.make_controller("direct", "two-link", **gains),
        scenario=paper_scenario(scenario, 0.1),
        T=20.0,
        q0=Q0,
    )
    assert a.status == b.status == "ok"
    dq, dtau = _gap(a, b)
    assert dq <= SMOOTH_TOL and dtau <= 1e-6, (dq, dtau)  # the lagged torque Z too
    assert b.options["engine"]["engine"] == "mujoco"


def test_the_combined_law_agrees_until_its_switching_amplifies_rounding():
    """The combined law's switching (δ = 0.001) amplifies differences of 1e-16: the runs agree
    to 1e-15 until the pickup, to ~1e-8 until the reference step at 10 s, ~2e-5 after it."""
    a, b = _both(
        lambda: pa.make_controller("combined", "two-link"),
        scenario=paper_scenario("ideal"),
        T=20.0,
        q0=Q0,
    )
    gap = np.abs(a.q - b.q).max(axis=1)
    assert gap[a.t < 1.0].max() <= 1e-12
    assert gap[a.t < 10.0].max() <= 1e-6
    assert gap.max() <= 1e-3
    assert abs(a.metrics["rms_error"] - b.metrics["rms_error"]) <= 1e-6


def test_a_payload_on_a_fixed_frame_is_carried_by_its_mujoco_body():
    """UR5 picks up 2 kg on tool0, a frame MuJoCo keeps as a body of its own."""
    sc = Scenario(payloads=(PayloadEvent(1.0, pa.Payload(2.0, [0, 0, 0.05]), body="tool0"),))
    a, b = _both(
        lambda: pa.make_controller("direct", "ur5"), reference=MultiSine(), scenario=sc, T=4.0
    )
    assert _gap(a, b)[0] <= SMOOTH_TOL
    # and MuJoCo's mass matrix after the event is Pinocchio's with the payload attached
    robot = pa.load_robot("ur5")
    eng = MujocoEngine()
    eng.start(robot, sc, 0.002)
    q = robot.random_configuration(np.random.default_rng(4))
    loaded = robot.with_payload(pa.Payload(2.0, [0, 0, 0.05]), "tool0")
    np.testing.assert_allclose(eng.mass_matrix(2.0, q), loaded.D(q), atol=1e-12)
    np.testing.assert_allclose(eng.mass_matrix(0.5, q), robot.D(q), atol=1e-12)


def test_locked_joints_act_alike():
    """Panda with its fingers locked (fixed in the MuJoCo model at their value)."""
    sc = Scenario(payloads=(PayloadEvent(1.0, pa.Payload(1.0, [0, 0, 0.05])),))
    a, b = _both(
        lambda: pa.make_controller("direct", "panda_arm"), reference=MultiSine(), scenario=sc, T=3.0
    )
    assert _gap(a, b)[0] <= SMOOTH_TOL


def test_pickup_lag_and_saturation_act_on_the_applied_torque_alike(tmp_path):
    """A 3-link chain with 8 N·m drives: saturated in 13 % of the samples, lagged by (84) with
    η = 0.02 s, picking up 0.5 kg: the commanded and the applied (lagged) torques agree."""
    path = tmp_path / "weak.urdf"
    path.write_text(pa.model.urdf.chain_urdf(3).replace('effort="100"', 'effort="8"'))
    robot = pa.load_robot(path)
    sc = Scenario(
        payloads=(PayloadEvent(0.5, pa.Payload(0.5, [0, 0, 0.1])),),
        saturate=True,
        actuator_eta=0.02,
    )
    # every unknown adapting at 2 /s (K_d_slow): the default 70 /s on mass and first
    # moments makes this saturated loop chaotic enough that rounding separates the engines
    slow = pa.default_options(pa.Parameters(robot), "direct")["K_d_slow"]
    a, b = _both(
        lambda: pa.make_controller("direct", robot, K_d=slow),
        reference=MultiSine(),
        scenario=sc,
        T=3.0,
    )
    assert np.mean(np.abs(a.tau) >= 8.0 - 1e-9) > 0.05  # saturation is active
    assert np.abs(a.tau).max() <= 8.0
    assert not np.allclose(a.tau_joint, a.tau)  # the lag is active
    dq, dtau = _gap(a, b)
    assert dq <= SMOOTH_TOL and dtau <= 1e-9
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-9)


def test_the_drives_armature_acts_alike_and_reaches_the_sweep(tmp_path):
    """Rotor inertias per joint (load_robot's armature) in both plants: MuJoCo's dof_armature
    is set from the Robot's (its mass matrix is checked against Pinocchio's CRBA at load); a
    UR5 picking up 2 kg with the direct law runs alike on both, and a sweep's ``armature`` key
    loads its arm with them."""
    from pinadapt.study.sweep import sweep

    A = [0.2, 0.2, 0.1, 0.05, 0.05, 0.02]
    robot = pa.load_robot("ur5", armature=A)
    sc = Scenario(payloads=(PayloadEvent(1.0, pa.Payload(2.0, [0, 0, 0.05])),))
    a, b = _both(
        lambda: pa.make_controller("direct", robot), reference=MultiSine(), scenario=sc, T=2.0
    )
    assert _gap(a, b)[0] <= SMOOTH_TOL
    bare = simulate(pa.make_controller("direct", "ur5"), reference=MultiSine(), scenario=sc, T=2.0)
    assert np.abs(bare.q - a.q).max() > 1e-4  # the armature changed the motion
    s = sweep(
        {"robot": "ur5", "law": "pd", "T": 0.2, "reference": "arm"},
        grid={"armature": [None, A]},
        workers=1,
        progress=False,
    )
    rows = s.rows()
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["rms_error"] != rows[1]["rms_error"]
    with pytest.raises(pa.ParameterError, match="expected shape"):
        sweep({"robot": "ur5", "law": "pd", "T": 0.2, "armature": [0.1, 0.1]}, progress=False)


def test_continuous_joints_map_to_angles():
    """Kinova's continuous joints are (cos, sin) in Pinocchio and an angle in MuJoCo."""
    a, b = _both(lambda: pa.make_controller("pd", "kinova"), reference=MultiSine(), T=1.0)
    assert _gap(a, b)[0] <= SMOOTH_TOL


def test_a_urdf_that_mujoco_imports_differently_is_a_clear_error(tmp_path):
    # a point-mass link: consistent (and run by the Pinocchio engine), rejected by MuJoCo
    text = pa.model.urdf.chain_urdf(
        3,
        links={3: '<inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0" iyy="0" '
               'izz="0" ixy="0" ixz="0" iyz="0"/></inertial>'},
    )  # fmt: skip
    path = tmp_path / "point.urdf"
    path.write_text(text)
    robot = pa.load_robot(path)
    assert simulate(pa.make_controller("pd", robot), T=0.1).status == "ok"
    with pytest.raises(pa.RobotLoadError, match=r"MuJoCo cannot compile .*link3.*Pinocchio engine"):
        simulate(pa.make_controller("pd", robot), T=0.1, engine="mujoco")
    # and a model that compiles but differs is caught by the comparison, naming the joint
    eng = MujocoEngine()
    eng.start(pa.load_robot("ur5"), Scenario(), 0.002)
    body = eng._body_of_joint(4)
    eng.m.body_mass[body] *= 1.01
    with pytest.raises(pa.RobotLoadError, match=r"import 'ur5' differently .*mass matrix.* joint"):
        eng.check(pa.load_robot("ur5"), "test")


def test_engines_by_name_and_errors():
    assert isinstance(make_engine(None), PinocchioEngine)
    assert isinstance(make_engine("mujoco"), MujocoEngine)
    with pytest.raises(pa.UnknownNameError, match=r"unknown engine 'bullet'; known engines"):
        make_engine("bullet")


def test_reproduce_on_mujoco_gives_the_same_verdicts():
    from pinadapt.study import reproduce

    kw = dict(T=8.0, figures=[2, 3, 4, 5, 6], jobs=2, progress=False)
    pin_claims = {c.id: c.holds for c in reproduce(None, **kw).claims}
    mj = reproduce(None, engine="mujoco", **kw)
    assert {c.id: c.holds for c in mj.claims} == pin_claims
    assert all(r.options["engine"]["engine"] == "mujoco" for r in mj.results.values())


def test_cli_and_sweep_take_the_engine(tmp_path, capsys):
    from pinadapt.cli import main
    from pinadapt.study.sweep import sweep

    assert main(["simulate", "--out", str(tmp_path / "r"), "--T", "0.5", "--engine", "mujoco"]) == 0
    assert pa.results.Result.load(tmp_path / "r").options["engine"]["engine"] == "mujoco"
    s = sweep(
        {"law": "direct", "T": 0.2},
        grid={"engine": ["pinocchio", "mujoco"]},
        workers=1,
        progress=False,
    )
    rows = s.rows()
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert abs(rows[0]["rms_error"] - rows[1]["rms_error"]) <= 1e-12
    with pytest.raises(pa.UnknownNameError, match="unknown engine"):
        sweep({"law": "direct", "T": 0.2, "engine": "bullet"}, progress=False)


def test_without_mujoco_the_engine_says_how_to_install_it(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(pa.ParameterError, match=r"pip install '\.\[mujoco\]' in pinadapt's folder"):
        make_engine("mujoco")


def test_a_mujoco_run_plays_back_and_plots(tmp_path):
    from pinadapt.viz.playback import export_html
    from pinadapt.viz.plots import plot_run

    res = simulate(pa.make_controller("combined", "two-link"), T=1.5, engine="mujoco")
    folder = res.save(tmp_path / "run")
    assert plot_run(res, folder / "run.png").stat().st_size > 10_000
    html = export_html(folder, tmp_path / "run.html")
    assert html.stat().st_size > 100_000
