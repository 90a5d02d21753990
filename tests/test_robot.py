"""Loading robots, the reference arm's numbers, payloads and error messages."""

from __future__ import annotations

import textwrap
import warnings

import analytic_two_link as ana
import numpy as np
import pinocchio as pin
import pytest

import pinadapt as pa


@pytest.fixture(scope="module")
def two_link():
    return pa.load_robot("two-link")


def test_reference_arm_matches_table_one(two_link):
    assert (two_link.nq, two_link.nv) == (2, 2)
    assert two_link.joint_names == ("joint1", "joint2")
    assert two_link.body_names == ("link1", "link2")
    assert two_link.end_body == "link2"
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, dq = rng.uniform(-3, 3, 2), rng.standard_normal(2)
        np.testing.assert_allclose(two_link.D(q), ana.D(q, ana.THETA_NOMINAL), atol=1e-12)
        np.testing.assert_allclose(two_link.C(q, dq), ana.C(q, dq, ana.THETA_NOMINAL), atol=1e-12)
        np.testing.assert_allclose(two_link.G(q), ana.G(q, ana.THETA_NOMINAL), atol=1e-12)
        np.testing.assert_allclose(
            two_link.potential_energy(q), ana.potential(q, ana.THETA_NOMINAL), atol=1e-12
        )


def test_reference_arm_hangs_down_at_the_papers_initial_state(two_link):
    """q = (−π/2, 0) hangs straight down: no gravity torque, and the lowest potential energy."""
    down = np.array([-np.pi / 2, 0.0])
    np.testing.assert_allclose(two_link.G(down), 0.0, atol=1e-12)
    assert two_link.potential_energy(down) < two_link.potential_energy([0.0, 0.0])
    # a positive angle lifts the arm: G1 > 0 at q = 0 (torque needed to hold it horizontal)
    assert two_link.G([0.0, 0.0])[0] > 0


def test_payload_gives_the_texts_link_two(two_link):
    loaded = two_link.with_payload(pa.reference_payload())
    link2 = loaded.model.inertias[2]
    assert link2.mass == pytest.approx(31.36, abs=1e-12)
    assert link2.lever[0] == pytest.approx(0.4, abs=1e-12)
    assert link2.inertia[1, 1] == pytest.approx(0.88, abs=1e-12)  # about the centre of mass
    # the original robot is untouched
    assert two_link.model.inertias[2].mass == pytest.approx(11.36)
    assert loaded.payloads[0][0] == "link2"


def test_payload_changes_exactly_the_parameters_of_its_body():
    robot = pa.load_robot("ur5")
    payload = pa.Payload(2.0, [0.01, 0.02, 0.05], np.diag([1e-3, 2e-3, 3e-3]))
    loaded = robot.with_payload(payload, body="tool0")  # tool0 is fixed to wrist_3_link
    b = robot.body_index("wrist_3_link")
    diff = loaded.inertial_parameters() - robot.inertial_parameters()
    mask = np.zeros(diff.size, bool)
    mask[10 * b : 10 * b + 10] = True
    np.testing.assert_array_equal(diff[~mask], 0.0)
    frame = robot.model.frames[robot.model.getFrameId("tool0")]
    expected = frame.placement.act(payload.to_inertia()).toDynamicParameters()
    np.testing.assert_allclose(diff[mask], expected, atol=1e-14)
    assert diff[10 * b] == pytest.approx(2.0)
    # the torque the payload adds is its own weight and inertia: check by RNEA on both
    q = robot.q_reference
    assert np.linalg.norm(loaded.G(q) - robot.G(q)) > 1.0


def test_payload_validation():
    with pytest.raises(pa.ParameterError, match=r"payload mass must be positive, got -1.0 kg"):
        pa.Payload(-1.0)
    with pytest.raises(pa.ParameterError, match="symmetric"):
        pa.Payload(1.0, inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(pa.ShapeError, match=r"payload com has the wrong shape: expected \(3,\)"):
        pa.Payload(1.0, com=[0, 0])
    with pytest.raises(pa.UnknownNameError, match=r"unknown body 'gripper'"):
        pa.load_robot("two-link").with_payload(pa.Payload.point(1.0), body="gripper")


@pytest.mark.parametrize("name", ["ur5", "panda", "panda_arm", "kinova", "xarm7", "z1"])
def test_example_robot_data_arms_load(name):
    robot = pa.load_robot(name)
    assert robot.nv >= 6
    assert robot.effort_limit.shape == (robot.nv,)
    assert np.all(robot.effort_limit > 0)
    D = robot.D(robot.q_reference)
    np.testing.assert_allclose(D, D.T, atol=0)
    assert np.linalg.eigvalsh(D).min() > 0
    assert robot.end_body in robot.link_names


def test_panda_arm_locks_the_fingers_and_keeps_the_hand_mass():
    full, arm = pa.load_robot("panda"), pa.load_robot("panda_arm")
    assert (full.nv, arm.nv) == (8, 7)  # "panda": finger 2 (a mimic joint) locked
    assert arm.end_body == "panda_link7"
    total_full = sum(full.model.inertias[j].mass for j in range(1, full.model.njoints))
    total_arm = sum(arm.model.inertias[j].mass for j in range(1, arm.model.njoints))
    assert total_arm == pytest.approx(total_full, abs=1e-12)
    # the arm's reference posture is the SRDF's "default"
    np.testing.assert_allclose(arm.q_reference[[1, 3]], [-0.785, -2.356], atol=1e-2)


def test_panda_holds_its_payload_in_the_hand_not_in_the_finger_that_kept_its_joint():
    """The fingers branch from the hand in the URDF: locking the mimic finger leaves one finger
    joint, but the payload and the default unknowns stay on link 7, which carries the hand."""
    robot = pa.load_robot("panda")
    assert "panda_finger_joint1" in robot.joint_names
    assert robot.end_bodies == ("panda_link7",)
    assert robot.end_body == "panda_link7"
    assert pa.Parameters(robot).names[0] == "panda_link7.m"


def _erd(path):
    return str(pa.model.urdf.example_robot_data_dir() / path)


def test_a_tree_that_branches_at_its_base_adapts_every_chains_end_body():
    """Solo's four legs: the default unknowns are each leg's lower leg (ten parameters
    each), the payload goes on the first leg, and the allowance is that leg's."""
    robot = pa.load_robot(_erd("solo_description/robots/solo12.urdf"))
    legs = ("FL_LOWER_LEG", "FR_LOWER_LEG", "HL_LOWER_LEG", "HR_LOWER_LEG")
    assert robot.end_bodies == legs
    assert robot.end_body == "FL_LOWER_LEG"
    params = pa.Parameters(robot)
    assert params.p == 40 and params.names[0] == "FL_LOWER_LEG.m"
    leg = robot.chain_of("FL_LOWER_LEG")
    assert len(leg) == 3 and len(robot.chain_of("HR_LOWER_LEG")) == 3
    masses = robot.inertial_parameters()[0::10]
    allowance = pa.control.defaults.payload_allowance(robot)
    assert allowance == pytest.approx(0.2 * masses[list(leg)].sum())
    assert allowance < 0.2 * masses.sum() / 3


def test_baxter_by_name_and_by_path_and_its_mimic_fingers():
    path = _erd("baxter_description/urdf/baxter.urdf")
    with pytest.raises(pa.RobotLoadError) as err:
        pa.load_robot(path, lock_joints=["head_pan"])  # by path, with a lock of its own
    msg = str(err.value)
    assert "2 mimic joint(s)" in msg
    assert "lock_joints=['l_gripper_r_finger_joint', 'r_gripper_r_finger_joint']" in msg
    for robot in (pa.load_robot("baxter"), pa.load_robot(path)):
        assert robot.arm == "baxter" and robot.nv == 17
        assert robot.end_bodies == ("head", "left_wrist", "right_wrist")
        assert robot.end_body == "left_wrist"  # the longer chain, the first in joint order
        assert pa.Parameters(robot).p == 30
        assert pa.control.defaults.payload_allowance(robot) == 2.2


def test_a_tree_whose_branch_is_locked_drops_its_end():
    robot = pa.load_robot("baxter", lock_joints=["head_pan"])
    assert robot.end_bodies == ("left_wrist", "right_wrist")


def test_lock_joints_by_name():
    robot = pa.load_robot("ur5", lock_joints=["wrist_3_joint"])
    assert robot.nv == 5
    with pytest.raises(pa.UnknownNameError, match=r"unknown joint 'wrist_9'.*'shoulder_pan_joint'"):
        pa.load_robot("ur5", lock_joints=["wrist_9"])


def test_continuous_joints_use_manifold_difference():
    robot = pa.load_robot("kinova")
    assert (robot.nq, robot.nv) == (9, 6)
    q_d = robot.q_reference
    delta = np.array([3.0, 0.1, -0.2, 3.1, 0.0, -3.1])
    q = robot.integrate(q_d, delta)
    np.testing.assert_allclose(robot.difference(q_d, q), delta, atol=1e-12)
    # going past π on a continuous joint wraps: the error is the short way round
    q_far = robot.integrate(q, np.array([0.5, 0, 0, 0, 0, 0]))
    assert abs(robot.difference(q_d, q_far)[0] - (3.5 - 2 * np.pi)) < 1e-12


def test_meshes_resolve_for_example_robot_data():
    geom = pa.load_robot("panda_arm").geometry_model("visual")
    assert geom.ngeoms > 5
    paths = [g.meshPath for g in geom.geometryObjects if g.meshPath]
    assert paths and all(p.endswith((".dae", ".stl", ".obj")) for p in paths)
    import os

    assert all(os.path.isfile(p) for p in paths)


# --------------------------------------------------------------------------- errors
def test_missing_urdf_file(tmp_path):
    with pytest.raises(pa.RobotLoadError, match=r"URDF file not found: '.*nothing\.urdf'"):
        pa.load_robot(tmp_path / "nothing.urdf")


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(
        pa.RobotLoadError, match=r"could not load URDF '.*bad\.urdf': XML syntax error at line 1"
    ):
        pa.load_robot(bad)


def test_urdf_with_an_incomplete_joint_says_what_is_missing(tmp_path):
    path = tmp_path / "nolimit.urdf"
    path.write_text(
        '<robot name="x"><link name="a"/><link name="b"/>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>'
    )
    with pytest.raises(
        pa.RobotLoadError, match=r"nolimit\.urdf'.*<limit> of a .*revolute.* joint is missing"
    ):
        pa.load_robot(path)


def test_unknown_robot_name_lists_known_ones():
    with pytest.raises(pa.UnknownNameError, match=r"unknown robot 'ur55'; known robots: .*'ur5'"):
        pa.load_robot("ur55")


def _write(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


def test_floating_base_is_rejected(tmp_path):
    path = _write(
        tmp_path,
        "floating.urdf",
        """\
        <robot name="floaty">
          <link name="world"/>
          <link name="body"><inertial><mass value="1"/>
            <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
          <joint name="root" type="floating"><parent link="world"/><child link="body"/></joint>
        </robot>
        """,
    )
    msg = r"floating base: joint 'root' is JointModelFreeFlyer"
    with pytest.raises(pa.RobotLoadError, match=msg):
        pa.load_robot(path)


def test_model_with_no_actuated_joint_is_rejected(tmp_path):
    path = _write(
        tmp_path,
        "statue.urdf",
        """\
        <robot name="statue">
          <link name="a"/>
          <link name="b"><inertial><mass value="1"/>
            <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
          <joint name="weld" type="fixed"><parent link="a"/><child link="b"/></joint>
        </robot>
        """,
    )
    with pytest.raises(pa.RobotLoadError, match=r"robot 'statue' has no actuated joint \(nv = 0\)"):
        pa.load_robot(path)


def test_wrong_shapes_and_nan(two_link):
    with pytest.raises(pa.ShapeError, match=r"q has the wrong shape: expected \(2,\), got \(3,\)"):
        two_link.D(np.zeros(3))
    msg = r"dq has the wrong shape: expected \(2,\), got \(2, 1\)"
    with pytest.raises(pa.ShapeError, match=msg):
        two_link.C(np.zeros(2), np.zeros((2, 1)))
    with pytest.raises(pa.NonFiniteError, match="dq contains a non-finite value at index 0: nan"):
        two_link.kinetic_energy(np.zeros(2), [np.nan, 0.0])
    # the exceptions are also built-ins
    with pytest.raises(ValueError):
        two_link.G([np.inf, 0.0])


def test_errors_are_raised_not_asserted():
    """Input checks survive python -O: none of them is an assert statement."""
    import inspect

    from pinadapt.model import parameters, robot

    for module in (robot, parameters):
        assert "assert " not in inspect.getsource(module)


def test_user_urdf_path_loads_and_resolves_package_dirs(tmp_path):
    src = pa.load_robot("two-link").urdf_path
    copy = tmp_path / "my_arm.urdf"
    copy.write_text(src.read_text())
    robot = pa.load_robot(str(copy))
    assert robot.name == "my_arm"
    assert str(tmp_path) in robot.package_dirs
    assert robot.model.nv == 2
    assert isinstance(robot.model, pin.Model)


def test_the_reference_arm_is_known_by_its_file_not_its_name(tmp_path):
    """The shipped URDF by its path, and a copy of it under another name, are the paper's arm:
    its unknowns and its gains."""
    import shutil

    copy = tmp_path / "my_arm.urdf"
    shutil.copy(pa.model.urdf.robots_dir() / "two_link.urdf", copy)
    for source in (pa.model.urdf.robots_dir() / "two_link.urdf", copy):
        robot = pa.load_robot(str(source))
        assert robot.arm == "two-link"
        assert pa.Parameters(robot).names == ("link2.m", "link2.I_yy", "link2.mc_x")
        ctrl = pa.make_controller("direct", robot)
        assert ctrl.p == 3 and np.array_equal(ctrl.gains.P_ll, 10 * np.eye(2))
    # one inertia changed: another arm, the generic defaults
    text = copy.read_text()
    changed = tmp_path / "heavier.urdf"
    changed.write_text(text.replace('<mass value="', '<mass value="1', 1))
    other = pa.load_robot(str(changed))
    assert other.arm is None and other.default_unknowns is None


@pytest.mark.parametrize("name", list(pa.model.loading.EXAMPLE_ROBOTS))
def test_an_arm_by_name_and_by_path_gives_the_same_controller(name):
    """Defaults follow what the URDF holds: the same file loaded by its example-robot-data name
    or by its path (its robot named after the file) gives the same controller."""
    entry = pa.model.loading.EXAMPLE_ROBOTS[name]
    by_name = pa.load_robot(name)
    by_path = pa.load_robot(
        str(pa.model.urdf.example_robot_data_dir() / entry.urdf), lock_joints=entry.lock
    )
    assert by_path.arm == by_name.arm == name
    np.testing.assert_array_equal(by_path.q_reference, by_name.q_reference)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pa.AssumptionWarning)
        a = pa.make_controller("composite", by_name)
        b = pa.make_controller("composite", by_path)
    assert a.options() == b.options()


def test_an_unknown_arm_says_which_allowance_it_assumed(tmp_path):
    text = (
        pa.model.urdf.example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf"
    ).read_text()
    path = tmp_path / "my_ur5.urdf"
    path.write_text(text.replace('<mass value="0.1879"', '<mass value="0.2879"'))
    robot = pa.load_robot(str(path))
    assert robot.arm is None
    with pytest.warns(pa.AssumptionWarning, match=r"allowance of 3\.\d+ kg.*payload_max=<kg>"):
        pa.make_controller("direct", robot)
    with warnings.catch_warnings():
        warnings.simplefilter("error", pa.AssumptionWarning)
        pa.make_controller("direct", robot, payload_max=5.0)  # given: nothing assumed
        pa.make_controller("direct", "ur5")  # known: its rated payload


def test_armature_by_number_per_joint_or_name_and_its_errors():
    """load_robot's armature: the drives' rotor inertia, in Pinocchio's model.armature."""
    assert np.array_equal(pa.load_robot("ur5", armature=0.1).model.armature, np.full(6, 0.1))
    per = [0.1, 0.2, 0.3, 0.0, 0.05, 0.01]
    assert np.array_equal(pa.load_robot("ur5", armature=per).model.armature, per)
    named = pa.load_robot("ur5", armature={"wrist_3_joint": 0.05}).model.armature
    assert np.array_equal(named, [0, 0, 0, 0, 0, 0.05])
    assert not np.any(pa.load_robot("ur5").model.armature)
    with pytest.raises(pa.ParameterError, match=r"expected shape \(6,\), got \(3,\)"):
        pa.load_robot("ur5", armature=[0.1, 0.2, 0.3])
    with pytest.raises(pa.ParameterError, match="wrist_1_joint must be a rotor inertia >= 0"):
        pa.load_robot("ur5", armature={"wrist_1_joint": -0.1})
    with pytest.raises(pa.ParameterError, match="every joint must be a rotor inertia >= 0"):
        pa.load_robot("ur5", armature=float("nan"))
    with pytest.raises(pa.UnknownNameError, match="unknown joint 'wrist_4_joint'"):
        pa.load_robot("ur5", armature={"wrist_4_joint": 0.1})
    with pytest.raises(pa.ParameterError, match="must be a number, 6 numbers"):
        pa.load_robot("ur5", armature="heavy")
    with pytest.raises(pa.ParameterError, match="not to an already loaded Robot"):
        pa.load_robot(pa.load_robot("ur5"), armature=0.1)
