"""``load_robot``: a URDF path, the name of an example-robot-data arm, or ``"two-link"`` for
the paper's reference arm, made into a :class:`~pinadapt.model.robot.Robot` (locked joints,
mimic joints refused with the lock that loads them, armature, the known arm recognised by the
file's content).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinadapt.errors import ParameterError, RobotLoadError, UnknownNameError, known_names_message
from pinadapt.model.robot import Payload, Robot, chain_ends, child_link
from pinadapt.model.urdf import build_model, check_urdf, example_robot_data_dir, quietly, robots_dir

#: Names accepted for the paper's reference arm.
REFERENCE_NAMES = ("two-link", "two_link", "reference")


@dataclass(frozen=True)
class _ExampleRobot:
    urdf: str
    srdf: str | None = None
    reference: str | None = None  # name of the SRDF reference configuration to start from
    lock: tuple[str, ...] = ()
    description: str = ""


#: Arms of example-robot-data that ``load_robot`` knows by name (fixed base, serial chain).
EXAMPLE_ROBOTS: dict[str, _ExampleRobot] = {
    "ur3": _ExampleRobot("ur_description/urdf/ur3_robot.urdf", description="UR3, 6 DOF"),
    "ur5": _ExampleRobot("ur_description/urdf/ur5_robot.urdf", description="UR5, 6 DOF"),
    "ur10": _ExampleRobot("ur_description/urdf/ur10_robot.urdf", description="UR10, 6 DOF"),
    "panda": _ExampleRobot(
        "panda_description/urdf/panda.urdf",
        "panda_description/srdf/panda.srdf",
        "default",
        lock=("panda_finger_joint2",),
        description=(
            "Franka Panda, 7 DOF arm + finger joint 1 (finger 2 mimics it in the URDF and is "
            "locked at its reference opening: Pinocchio's regressors do not support mimic joints)"
        ),
    ),
    "panda_arm": _ExampleRobot(
        "panda_description/urdf/panda.urdf",
        "panda_description/srdf/panda.srdf",
        "default",
        lock=("panda_finger_joint1", "panda_finger_joint2"),
        description="Franka Panda, 7 DOF, fingers locked",
    ),
    "kinova": _ExampleRobot(
        "kinova_description/robots/kinova.urdf",
        "kinova_description/srdf/kinova.srdf",
        "arm_up",
        description="Kinova Jaco2, 6 DOF with continuous joints",
    ),
    "z1": _ExampleRobot(
        "z1_description/urdf/z1.urdf",
        "z1_description/srdf/z1.srdf",
        "arm_up",
        description="Unitree Z1, 6 DOF arm + gripper joint",
    ),
    "xarm7": _ExampleRobot(
        "xarm_description/urdf/xarm7.urdf",
        "xarm_description/srdf/xarm7.srdf",
        "hold-up",
        description="UFactory xArm7, 7 DOF",
    ),
    "baxter": _ExampleRobot(
        "baxter_description/urdf/baxter.urdf",
        lock=("l_gripper_r_finger_joint", "r_gripper_r_finger_joint"),
        description="Rethink Baxter, a tree that branches at its base: a head joint and two "
        "7 DOF arms, each with one finger joint (its mimic finger locked); the default "
        "unknowns are each chain's end body, the payload goes in the left hand",
    ),
    "double_pendulum": _ExampleRobot(
        "double_pendulum_description/urdf/double_pendulum.urdf", description="2 DOF pendulum"
    ),
    "double_pendulum_continuous": _ExampleRobot(
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        description="2 DOF pendulum with continuous joints (nq = 4, nv = 2)",
    ),
}


def reference_payload() -> Payload:
    """The payload the reference arm picks up at t = 1 s in §6 (robots/two_link_payload.toml)."""
    return Payload.from_toml(robots_dir() / "two_link_payload.toml")


def _check_moving_bodies(model: pin.Model, name: str) -> None:
    """Every body a joint moves (its links fixed to it merged, as Pinocchio does) has mass."""
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if not inertia.mass > 0.0:
            child = next(
                (f.name for f in model.frames if f.parentJoint == j and f.type == pin.BODY),
                model.names[j],
            )
            raise RobotLoadError(
                f"robot {name!r}: the body moved by joint {model.names[j]!r} (link {child!r} and "
                f"the links fixed to it) has mass {inertia.mass:g} kg: a missing or zero <inertial>. "
                "A massless link between two joints is legal in a URDF but leaves the inertia "
                "matrix singular unless the next body fills it; give the link its mass, or "
                "load_robot(..., check_inertia=False) to skip this check"
            )


def _fingerprint(model: pin.Model) -> str:
    """A digest of what a URDF's model holds: every joint's type, parent and placement and every
    body's inertia, rounded to 9 significant digits (the same file, wherever it lies and
    whatever its robot is called, gives the same digest)."""
    import hashlib

    rows = []
    for j in range(1, model.njoints):
        rows.append(model.joints[j].shortname())
        M = model.jointPlacements[j]
        nums = np.concatenate(
            [
                [model.parents[j]],
                M.translation,
                M.rotation.ravel(),
                model.inertias[j].toDynamicParameters(),
            ]
        )
        rows.append(
            np.array2string(np.asarray(nums, dtype=float) + 0.0, precision=9, separator=",")
        )
    return hashlib.sha256("|".join(rows).encode()).hexdigest()


_KNOWN_DIGESTS: dict[str, list[str]] | None = None


def _known_digests() -> dict[str, list[str]]:
    """{digest of the full model: the known arms whose file it is}, built once per process
    from the shipped reference arm and example-robot-data's files."""
    global _KNOWN_DIGESTS
    if _KNOWN_DIGESTS is None:
        table: dict[str, list[str]] = {}
        files = {"two-link": robots_dir() / "two_link.urdf"}
        try:
            erd = example_robot_data_dir()
            files.update({k: erd / e.urdf for k, e in EXAMPLE_ROBOTS.items()})
        except RobotLoadError:
            pass
        for key, path in files.items():
            if path.is_file():
                model, exc, _ = quietly(lambda path=path: pin.buildModelFromUrdf(str(path)))
                if exc is None:
                    table.setdefault(_fingerprint(model), []).append(key)
        _KNOWN_DIGESTS = table
    return _KNOWN_DIGESTS


def _recognise(model: pin.Model, lock: tuple[str, ...]) -> str | None:
    """The known arm whose URDF ``model`` was built from (None if none is): of the entries
    sharing that file (Panda with its finger, Panda without), the one whose locked joints the
    user named, else the first."""
    keys = _known_digests().get(_fingerprint(model))
    if not keys:
        return None
    for key in keys:
        if key != "two-link" and set(EXAMPLE_ROBOTS[key].lock) == set(lock):
            return key
    return keys[0]


def _armature_vector(model: pin.Model, armature: object) -> np.ndarray:
    """The nv rotor inertias of ``armature`` (a number, nv numbers or {joint name: value})."""
    names = [model.names[j] for j in range(1, model.njoints)]
    if isinstance(armature, Mapping):
        out = np.zeros(model.nv)
        for jn, val in armature.items():
            if jn not in names:
                raise UnknownNameError(known_names_message("joint", str(jn), names))
            j = model.getJointId(jn)
            out[model.idx_vs[j] : model.idx_vs[j] + model.nvs[j]] = _armature_value(val, jn)
        return out
    try:
        a = np.asarray(armature, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"armature must be a number, {model.nv} numbers or {{joint name: value}} [kg m^2], "
            f"got {armature!r}"
        ) from None
    if a.ndim == 0:
        return np.full(model.nv, _armature_value(float(a), "every joint"))
    if a.shape != (model.nv,):
        raise ParameterError(
            f"armature must have one value per joint velocity: expected shape ({model.nv},), got "
            f"{a.shape}"
        )
    for jn, val in zip(names if model.nv == len(names) else range(model.nv), a, strict=True):
        _armature_value(float(val), str(jn))
    return a.copy()


def _armature_value(val: object, where: str) -> float:
    try:
        v = float(val)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or v < 0:
        raise ParameterError(
            f"armature of {where} must be a rotor inertia >= 0 [kg m^2], got {val!r}"
        )
    return v


def load_robot(
    source: str | os.PathLike | Robot,
    *,
    lock_joints: tuple[str, ...] | list[str] = (),
    package_dirs: tuple[str, ...] | list[str] = (),
    check_inertia: bool = True,
    armature: object = None,
) -> Robot:
    """Load an arm. A joint with a ``<mimic>`` element is refused unless it is locked
    (Pinocchio would import it as an independent degree of freedom).

    Parameters
    ----------
    source
        A path to a ``.urdf`` file, the name of an example-robot-data arm (see
        :data:`~pinadapt.model.loading.EXAMPLE_ROBOTS`), ``"two-link"`` for the paper's reference
        arm, or a Robot (returned as it is).
    lock_joints
        Joint names to lock at the robot's reference configuration (e.g. Panda's fingers).
    package_dirs
        Extra folders where ``package://`` mesh paths resolve (only the visuals use meshes).
    check_inertia
        Check at load that every link's inertial values describe a mass distribution (finite,
        m ≥ 0, principal moments ≥ 0 with the triangle inequality: a positive semi-definite
        pseudo-inertia) and that every moving body has mass; a failure names the link and the
        condition. ``False`` skips both (e.g. for massless virtual links between two joints).
    armature
        The drives' rotor inertia reflected to each joint, J_rotor · N² [kg m²] (a URDF has no
        field for it, so none of the shipped arms carries one): one number for every joint, one
        per joint (nv of them), or a mapping {joint name: value} (the rest 0). It is Pinocchio's
        ``model.armature``: the plant's D(q) gains diag(A), and every law's model gets the known
        term A q̈ (the regressors carry none, see :class:`pinadapt.Parameters`); on an arm whose
        bare wrist weighs little (UR10's last link, 5·10⁻⁴ kg m²) it is what a real drive adds
        (MuJoCo Menagerie's UR10e and xArm7 models use 0.1 kg m² per joint, untuned by their
        own notes; not measured here).

    """
    if isinstance(source, Robot):
        if lock_joints:
            raise ParameterError("lock_joints applies to a URDF, not to an already loaded Robot")
        if armature is not None:
            raise ParameterError(
                "armature applies when loading a URDF or a named arm, not to an already loaded "
                "Robot (set robot.model.armature on a copy of its model instead)"
            )
        return source
    if not isinstance(source, (str, os.PathLike)):
        raise RobotLoadError(
            f"robot source must be a URDF path or a robot name, got {type(source).__name__}"
        )
    text = os.fspath(source)
    srdf: Path | None = None
    reference: str | None = None
    lock = tuple(lock_joints)
    dirs = list(package_dirs)
    default_unknowns = None
    arm: str | None = None
    if text in REFERENCE_NAMES:
        path = robots_dir() / "two_link.urdf"
        name = arm = "two-link"
        dirs.append(str(path.parent))
    elif text in EXAMPLE_ROBOTS:
        entry = EXAMPLE_ROBOTS[text]
        erd = example_robot_data_dir()
        path = erd / entry.urdf
        srdf = erd / entry.srdf if entry.srdf else None
        reference = entry.reference
        lock = tuple(dict.fromkeys(entry.lock + lock))  # the entry's and the user's, each once
        name = arm = text
        dirs.append(str(erd.parent.parent))  # package://example-robot-data/robots/...
    elif text.lower().endswith(".urdf") or Path(text).is_file():
        path = Path(text).expanduser()
        if not path.is_file():
            raise RobotLoadError(f"URDF file not found: {str(path)!r}")
        name = path.stem
        dirs.extend([str(path.parent), str(path.parent.parent)])
        try:
            dirs.append(str(example_robot_data_dir().parent.parent))
        except RobotLoadError:
            pass
    else:
        known = [*REFERENCE_NAMES[:1], *EXAMPLE_ROBOTS]
        raise UnknownNameError(
            known_names_message("robot", text, known) + " (or give a path to a .urdf file)"
        )

    model = build_model(path, name)
    if arm is None:  # a file given by its path: a known arm is known by what the file holds
        arm = _recognise(model, lock)
        if arm is not None and arm != "two-link":
            entry = EXAMPLE_ROBOTS[arm]
            erd = example_robot_data_dir()
            srdf = erd / entry.srdf if entry.srdf else None
            reference = entry.reference
            lock = lock or entry.lock
    if arm == "two-link":
        # The paper's unknowns (§6): θ1 = m2, θ2 = m2 l_c2² + I2, θ3 = m2 l_c2 of link 2.
        default_unknowns = {"link2": ("m", "I_yy", "mc_x")}
    check_urdf(path, name, lock, check_inertia)
    q_ref = pin.neutral(model)
    if srdf is not None and srdf.is_file():
        pin.loadReferenceConfigurations(model, str(srdf), False)
        for entry_ in model.referenceConfigurations:
            if entry_.key() == reference:
                q_ref = np.array(entry_.data(), dtype=float)
    q_full = q_ref
    tree_ends = None
    if lock:
        names = [model.names[j] for j in range(1, model.njoints)]
        ids, seen = [], set()
        for jn in lock:
            if jn not in names:
                raise UnknownNameError(known_names_message("joint", jn, names))
            jid = model.getJointId(jn)
            # a mimic joint shares its coordinates with the joint it follows: locking both
            # names the same coordinates twice, which locks them once
            if model.idx_qs[jid] not in seen:
                seen.add(model.idx_qs[jid])
                ids.append(jid)
        kept = [j for j in range(1, model.njoints) if j not in ids]
        q_ref = (
            np.concatenate([q_full[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]] for j in kept])
            if kept
            else np.zeros(0)
        )
        tree_ends = tuple(child_link(model, j) for j in chain_ends(model))
        model = pin.buildReducedModel(model, ids, q_full)
    if check_inertia:
        _check_moving_bodies(model, name)
    if armature is not None:
        model.armature = _armature_vector(model, armature)
    robot = Robot(
        model,
        name=name,
        urdf_path=path,
        package_dirs=tuple(dirs),
        q_reference=q_ref if q_ref.size == model.nq else None,
        locked_joints=lock,
        default_unknowns=default_unknowns,
        arm=arm,
        tree_ends=tree_ends,
    )
    robot._lock_q = q_full if lock else None
    return robot
