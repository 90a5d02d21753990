"""Identification from logs: reading (ROS 2 bags, CSV, NPZ, Results), excitation design,
least squares and physically consistent identification, validation, the identified URDF.

The logs are made by the MuJoCo engine on a plant the controller's model does not share: the
shipped URDF with every body's mass distribution changed by a seeded ±20 % (scaled and
stretched, consistent), joint friction, and 1 mrad / 0.01 rad/s noise on the logged q and q̇.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

import pinadapt as pa
from pinadapt.identify.excitation import design_excitation
from pinadapt.identify.identification import identify, simulated_log, write_urdf
from pinadapt.identify.logs import JointLog, prepare, read_log, write_bag, write_csv
from pinadapt.sim.realism import perturbed_robot
from pinadapt.sim.reference import reference_from_dict

pytest.importorskip("mujoco")


def _plant(robot, tmp):
    truth = perturbed_robot(robot, 0.2, seed=3, reshape=True)
    path = write_urdf(truth, truth.inertial_parameters(), tmp / f"{robot.name}_plant.urdf")
    return pa.load_robot(str(path), lock_joints=robot.locked_joints)


@pytest.fixture(scope="module", params=["ur5", "panda_arm"])
def case(request, tmp_path_factory):
    robot = pa.load_robot(request.param)
    tmp = tmp_path_factory.mktemp(request.param)
    ex = design_excitation(robot)  # the default design, as a user runs it
    plant = _plant(robot, tmp)
    fv, fc = 0.005 * robot.effort_limit, 0.01 * robot.effort_limit
    log, res = simulated_log(plant, ex.trajectory, T=30.0, viscous=fv, coulomb=fc, engine="mujoco")
    return {"robot": robot, "plant": plant, "ex": ex, "log": log, "res": res, "tmp": tmp,
            "idn": identify(log, robot), "friction": (fv, fc)}  # fmt: skip


def _rigid_errors(res, models, start):
    """RMS over the held-out true states of each model's rigid-body torque minus the truth."""
    ddq = np.gradient(res.dq, res.t, axis=0)
    truth, others = models[0], models[1:]
    datas = [m.createData() for m in models]
    T, E = [], [[] for _ in others]
    for i in range(start, res.t.size - 2, 3):
        t = pin.rnea(truth, datas[0], res.q[i], res.dq[i], ddq[i])
        T.append(t)
        for e, m, d in zip(E, others, datas[1:], strict=True):
            e.append(pin.rnea(m, d, res.q[i], res.dq[i], ddq[i]) - t)
    T = np.array(T)
    return T, [np.array(e) for e in E]


def test_the_consistent_identification_predicts_what_the_urdf_cannot(case):
    robot, plant, idn, res = case["robot"], case["plant"], case["idn"], case["res"]
    start = int(0.7 * res.t.size)
    T, (e_id, e_urdf) = _rigid_errors(res, [plant.model, idn.model(), robot.model], start)
    rms = lambda a: np.sqrt((a**2).mean(0))  # noqa: E731
    all_id, all_urdf = np.sqrt((e_id**2).mean()), np.sqrt((e_urdf**2).mean())
    assert all_id <= all_urdf / 5, (all_id, all_urdf)
    # on no joint worse than the URDF by more than 1 % of the largest joint torque's RMS
    assert np.all(rms(e_id) - rms(e_urdf) <= 0.01 * rms(T).max())
    # every identified body is a mass distribution
    assert idn.min_eigenvalues().min() >= 0.0
    # the base parameters the data identify are within 5 % of the plant's
    nb = idn.base_T.shape[0]
    ok = idn.identified[:nb]
    assert ok.sum() >= 3
    theta_plant = idn.base_T @ plant.inertial_parameters()
    rel = np.abs(idn.theta_wls[:nb] - theta_plant) / np.maximum(np.abs(theta_plant), 1e-12)
    assert rel[ok].max() <= 0.05, [idn.base_names[k] for k in np.flatnonzero(ok & (rel > 0.05))]
    # the held-out torque of the log (friction and noise included) is predicted better too
    v = idn.validation
    assert v["all_identified"] <= v["all_urdf"] / 4


def test_the_identified_urdf_loads_and_makes_a_controller(case):
    idn = case["idn"]
    out = case["tmp"] / "out"
    paths = idn.write(out)
    assert {"urdf", "toml", "figure", "report"} <= set(paths)
    loaded = pa.load_robot(str(paths["urdf"]), lock_joints=case["robot"].locked_joints)
    np.testing.assert_allclose(loaded.inertial_parameters(), idn.pi, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(loaded.model.damping, idn.friction[:, 0], rtol=1e-9)
    assert pa.make_controller("direct", loaded).robot.nv == case["robot"].nv
    report = paths["report"].read_text()
    assert "## Held-out torque, per joint" in report and "could not identify" in report
    import tomllib

    toml = tomllib.loads(paths["toml"].read_text())
    body = case["robot"].body_names[-1]
    assert toml["body"][body]["m"] == pytest.approx(idn.pi[-10], rel=1e-9)


def test_a_bag_a_csv_and_an_npz_of_one_log_identify_alike(case, tmp_path):
    if case["robot"].name != "ur5":
        pytest.skip("one arm is enough")
    log, robot = case["log"], case["robot"]
    write_csv(log, tmp_path / "log.csv")
    np.savez(tmp_path / "log.npz", t=log.t, q=log.q, dq=log.dq, tau=log.tau,
             joint_names=np.array(log.joint_names))  # fmt: skip
    mcap = write_bag(log, tmp_path / "bag_mcap", storage="mcap")
    sql = write_bag(log, tmp_path / "bag_sqlite", storage="sqlite3")
    ref = case["idn"]
    for source in (tmp_path / "log.csv", tmp_path / "log.npz", mcap, sql,
                   next(mcap.glob("*.mcap"))):  # fmt: skip
        other = identify(source, robot)
        np.testing.assert_allclose(other.pi, ref.pi, rtol=1e-5, atol=1e-7, err_msg=str(source))
        assert other.validation["all_identified"] == pytest.approx(
            ref.validation["all_identified"], rel=1e-5
        )


def test_a_result_is_a_log():
    robot = pa.load_robot("ur5")
    from pinadapt.sim import simulate

    res = simulate(pa.make_controller("pd", robot), T=1.0)
    log = read_log(res)
    assert log.joint_names == robot.joint_names and len(log) == res.t.size
    np.testing.assert_array_equal(log.tau, res.tau_joint)
    kin = pa.load_robot("kinova")  # continuous joints: (cos, sin) back to angles
    res = simulate(pa.make_controller("pd", kin), T=0.5)
    log = read_log(res)
    samples = prepare(log, kin, cutoff=20.0)
    assert samples.q.shape[1] == kin.nq > kin.nv
    k = samples.t.size // 2
    i = int(np.argmin(np.abs(res.t - samples.t[k])))
    np.testing.assert_allclose(samples.q[k], res.q[i], atol=2e-3)


def _log(n=600, names=("shoulder_pan_joint", "shoulder_lift_joint"), rate=500.0):
    t = np.arange(n) / rate
    x = np.sin(t)[:, None] * np.ones(len(names))
    return JointLog(t, x, x, x, tuple(names), "test log")


def test_logs_that_cannot_be_used_say_why(tmp_path):
    ur5 = pa.load_robot("ur5")
    with pytest.raises(pa.LogError, match=r"has no joint 'elbow_joint' of robot 'ur5'"):
        prepare(_log(), ur5)
    names = ur5.joint_names
    log = _log(names=names)
    t = log.t.copy()
    t[300] = t[299]
    with pytest.raises(pa.LogError, match=r"time is not increasing at sample 300"):
        prepare(JointLog(t, log.q, log.dq, log.tau, names, "x"), ur5)
    t = log.t.copy()
    t[300:] += 1.0  # two pieces of 0.6 s: neither is long enough for the 2 Hz filter
    with pytest.raises(pa.LogError, match=r"no piece long enough.*1 gap\(s\) longer than the "
                       r"0\.025 s.*\(the longest 1\.002 s after t = 0\.598 s.*2 pieces, the "
                       r"longest 0\.598 s.*more than 2 s of a piece"):  # fmt: skip
        prepare(JointLog(t, log.q, log.dq, log.tau, names, "x"), ur5)
    with pytest.raises(pa.LogError, match=r"cutoff must lie in \(0, 250\) Hz"):
        prepare(log, ur5, cutoff=300.0)
    with pytest.raises(pa.LogError, match="must have shape"):
        JointLog(log.t, log.q[:, :3], log.dq, log.tau, names)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,q_a\n0,1\n")
    with pytest.raises(pa.LogError, match="first column must be 't'"):
        read_log(bad)
    bad.write_text("t,q_a,dq_a\n0,1,2\n")
    with pytest.raises(pa.LogError, match="has no column tau_a"):
        read_log(bad)
    with pytest.raises(pa.LogError, match="log not found"):
        read_log(tmp_path / "nothing.csv")
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(pa.LogError, match="cannot read"):
        read_log(tmp_path / "x.txt")
    # a bag with two JointState topics needs one named
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    bag = write_bag(log, tmp_path / "bag")
    assert read_log(bag, topic="/joint_states").joint_names == names
    with pytest.raises(pa.LogError, match="no sensor_msgs/msg/JointState topic '/other'"):
        read_log(bag, topic="/other")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    two = tmp_path / "two"
    with Writer(two, version=9) as w:
        for topic in ("/a/joint_states", "/b/joint_states"):
            w.add_connection(topic, "sensor_msgs/msg/JointState", typestore=ts)
    with pytest.raises(pa.LogError, match=r"2 sensor_msgs/msg/JointState topics"):
        read_log(two)
    with pytest.raises(pa.ParameterError, match="holdout must lie in"):
        identify(log, ur5, holdout=1.5)


def _without(log, gone):
    """``log`` without the samples ``gone`` (a boolean mask)."""
    k = ~gone
    return JointLog(log.t[k], log.q[k], log.dq[k], log.tau[k], log.joint_names, "gappy log")


def test_a_log_with_short_gaps_is_bridged_and_one_with_a_long_gap_is_cut(case, tmp_path):
    if case["robot"].name != "ur5":
        pytest.skip("one arm is enough")
    log, robot, ref = case["log"], case["robot"], case["idn"]
    h = float(np.median(np.diff(log.t)))  # 500 Hz
    # a real arm's logger: a few samples lost every 5 s (here 5, a 12 ms step)
    gone = np.zeros(log.t.size, bool)
    for t0 in (5.0, 10.0, 15.0, 20.0, 25.0):
        k = round(t0 / h)
        gone[k : k + 5] = True
    idn = identify(_without(log, gone), robot)
    assert idn.samples["bridged"] == pytest.approx([6 * h] * 5, rel=1e-6)
    assert len(idn.samples["segments"]) == 1 and idn.samples["dropped"] == []
    # bridged, the log identifies as the whole one does
    v, v0 = idn.validation, ref.validation
    assert v["all_identified"] == pytest.approx(v0["all_identified"], rel=0.02)
    nb = ref.base_T.shape[0]
    ok = ref.identified[:nb]  # what the data tell (the rest stays near the URDF's, loosely)
    np.testing.assert_allclose(idn.theta_wls[:nb][ok], ref.theta_wls[:nb][ok], rtol=1e-2)
    report = idn.report()
    assert "5 gap(s) of the log, 12–12 ms long, were bridged by interpolation" in report
    assert "(up to 25 ms is bridged at this cut-off)" in report
    # a second lost at 12 s, and 1.5 s of log at its end cut off by a 0.5 s gap: three pieces
    gone[int(12.0 / h) : int(13.0 / h)] = True
    gone[int(28.0 / h) : int(28.5 / h)] = True
    idn = identify(_without(log, gone), robot)
    segs, dropped = idn.samples["segments"], idn.samples["dropped"]
    assert len(segs) == 2 and len(dropped) == 1, (segs, dropped)
    assert segs[0][1] < 12.0 < 13.0 <= segs[1][0] and dropped[0][0] >= 28.5
    assert idn.validation["all_identified"] <= idn.validation["all_urdf"] / 4
    report = idn.report()
    assert "cut it into 2 segments, identified together" in report
    assert "Too short for the filter and left out: 28.5" in report
    # the filter never sees across a cut: every kept sample is 1 / cutoff inside its segment
    s = prepare(_without(log, gone), robot)
    inside = [(a + 1 / s.cutoff - h, b - 1 / s.cutoff + h) for a, b in s.segments]
    assert all(any(a <= x <= b for a, b in inside) for x in s.t)
    assert np.all(np.diff(s.t) > 0)


def test_the_excitation_starts_at_rest_within_its_limits_and_round_trips(tmp_path):
    robot = pa.load_robot("ur5")
    ex = design_excitation(robot, starts=1, maxiter=10)
    assert ex.condition < ex.condition_start
    t, q, dq, ddq = ex.sample(ex.period, rate=1000.0)
    np.testing.assert_allclose(q[0], robot.q_reference, atol=1e-12)
    np.testing.assert_allclose(dq[0], 0, atol=1e-12)
    np.testing.assert_allclose(ddq[0], 0, atol=1e-12)
    assert np.all(np.abs(q - robot.q_reference) <= ex.limits["position"] * (1 + 1e-9))
    assert np.all(np.abs(dq) <= ex.limits["velocity"] * (1 + 1e-9))
    tau = np.array([pin.rnea(robot.model, robot.data, *x) for x in zip(q, dq, ddq, strict=True)])
    assert np.all(np.abs(tau) <= ex.limits["effort"] * 1.01)
    # q(T) = q(0): periodic
    np.testing.assert_allclose(ex.sample(ex.period, 1000.0)[1][-1], q[0], atol=1e-9)
    again = reference_from_dict(json.loads(json.dumps(ex.to_dict()["trajectory"])))
    np.testing.assert_allclose(again.sample(robot, t)[0], q, atol=1e-12)
    csv = ex.write_csv(tmp_path / "e.csv", duration=2.0, rate=100.0)
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "q_shoulder_pan_joint"] and "ddq_wrist_3_joint" in header
    with pytest.raises(pa.ParameterError, match="harmonics must be >= 3"):
        design_excitation(robot, harmonics=2)
    with pytest.raises(pa.ParameterError, match="effort_share must lie in"):
        design_excitation(robot, effort_share=0.0)


def test_the_cli_designs_an_excitation_and_identifies_a_log(case, tmp_path, capsys):
    if case["robot"].name != "ur5":
        pytest.skip("one arm is enough")
    from pinadapt.cli import main

    assert main(["excite", "--robot", "ur5", "--out", str(tmp_path / "ex"), "--maxiter", "3",
                 "--T", "2", "--rate", "50"]) == 0  # fmt: skip
    assert (tmp_path / "ex" / "excitation.csv").is_file()
    assert "condition number" in capsys.readouterr().out
    write_csv(case["log"], tmp_path / "log.csv")
    out = tmp_path / "id"
    assert main(["identify", str(tmp_path / "log.csv"), "--robot", "ur5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "held-out torque RMS error" in text
    assert (out / "ur5_identified.urdf").is_file() and (out / "fit.png").stat().st_size > 5000
    assert main(["identify", str(tmp_path / "none.csv"), "--robot", "ur5", "--out",
                 str(tmp_path / "x")]) == 2  # fmt: skip
    assert "log not found" in capsys.readouterr().err


def test_a_controller_on_the_identified_model_tracks_the_pickup_better(case):
    """On the plant, the bench's pickup (its reference and payload): the direct adaptive law
    (the end body's ten parameters, the payload's, and the joints' friction) on the identified
    URDF against the same law on the shipped one: the bodies it does not adapt, and its
    friction's starting values, are the identified model's."""
    from pinadapt.sim import simulate
    from pinadapt.sim.realism import arm_reference, realistic_scenario

    robot, plant, idn = case["robot"], case["plant"], case["idn"]
    fv, fc = case["friction"]
    scenario, _ = realistic_scenario(plant, ["pickup"])
    scenario = dataclasses.replace(scenario, friction_viscous=fv, friction_coulomb=fc)
    reference = arm_reference(robot)
    errs = {}
    for name, model_robot in (("urdf", robot), ("identified", idn.identified_robot())):
        ctrl = pa.make_controller("direct", model_robot, friction=True)
        res = simulate(ctrl, reference, plant=plant, scenario=scenario, T=4.0)
        assert res.status == "ok"
        errs[name] = res.metrics["rms_error"]
    assert errs["identified"] < 0.8 * errs["urdf"], errs


def test_a_result_without_its_joints_nq_is_refused_not_misread():
    from pinadapt.sim import simulate

    kin = pa.load_robot("kinova")
    res = simulate(pa.make_controller("pd", kin), T=0.2)
    del res.names["joint_nq"]
    with pytest.raises(pa.LogError, match="does not say which joints are continuous"):
        read_log(res)
