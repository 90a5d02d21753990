"""Robots from URDF: the one place that talks to Pinocchio for dynamics.

``load_robot`` accepts a URDF path, the name of an example-robot-data arm, or ``"two-link"``
for the paper's reference arm. A :class:`Robot` exposes D(q), C(q, q̇), Ḋ(q, q̇), G(q), the
energies, and a payload attach that returns a new robot (the "truth" of a simulation).
"""

from __future__ import annotations

import importlib.metadata
import math
import os
import sys
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from ._validation import as_finite_scalar, as_matrix, as_vector
from .errors import ParameterError, RobotLoadError, UnknownNameError, known_names_message

__all__ = [
    "EXAMPLE_ROBOTS",
    "PARAMETER_COLUMNS",
    "Payload",
    "Robot",
    "chain_urdf",
    "example_robot_data_dir",
    "load_robot",
    "reference_payload",
    "robots_dir",
]

#: Pinocchio's ten inertial parameters of one body, in the order of
#: ``Inertia.toDynamicParameters()``: mass, first moments, and the inertia about the joint origin.
PARAMETER_COLUMNS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")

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

_FLOATING_JOINTS = {
    "JointModelFreeFlyer",
    "JointModelPlanar",
    "JointModelSpherical",
    "JointModelSphericalZYX",
    "JointModelTranslation",
}


def robots_dir() -> Path:
    """The folder holding the shipped reference robots (installed copy, else the source tree)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "robots", here.parent.parent / "robots"):
        if (candidate / "two_link.urdf").is_file():
            return candidate
    raise RobotLoadError(
        f"the reference robots are missing: looked for two_link.urdf in {here / 'robots'} "
        f"and {here.parent.parent / 'robots'}"
    )


def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data package."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
        if path.is_dir():
            return path
    for env in ("EXAMPLE_ROBOT_DATA_DIR",):
        if os.environ.get(env) and Path(os.environ[env]).is_dir():
            return Path(os.environ[env])
    raise RobotLoadError(
        "example-robot-data is not installed (pip install example-robot-data), "
        "or set EXAMPLE_ROBOT_DATA_DIR to its robots/ folder"
    )


@dataclass(frozen=True)
class Payload:
    """A rigid payload: mass [kg], centre of mass [m] and inertia about it [kg m²].

    ``com`` and ``inertia`` are expressed in the frame of the link it is attached to.
    """

    mass: float
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        mass = as_finite_scalar(self.mass, "payload mass")
        if mass <= 0.0:
            raise ParameterError(f"payload mass must be positive, got {mass} kg")
        com = as_vector(self.com, 3, "payload com")
        inertia = as_matrix(self.inertia, (3, 3), "payload inertia")
        if not np.allclose(inertia, inertia.T, atol=1e-12):
            raise ParameterError(f"payload inertia must be symmetric, got {inertia.tolist()}")
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() < -1e-12:
            raise ParameterError(
                f"payload inertia must be positive semi-definite, eigenvalues {eig.tolist()}"
            )
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", com.copy())
        object.__setattr__(self, "inertia", inertia.copy())

    @classmethod
    def point(cls, mass: float, com: object = (0.0, 0.0, 0.0)) -> Payload:
        """A point mass at ``com``."""
        return cls(mass, np.asarray(com, dtype=float), np.zeros((3, 3)))

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Payload:
        """Read ``mass``, ``com`` and ``inertia`` from a TOML file."""
        with open(path, "rb") as f:
            data = tomllib.load(f)
        missing = [k for k in ("mass", "com", "inertia") if k not in data]
        if missing:
            raise ParameterError(f"payload file {path} lacks {missing}")
        return cls(data["mass"], np.asarray(data["com"]), np.asarray(data["inertia"]))

    def to_inertia(self) -> pin.Inertia:
        """The payload as a Pinocchio spatial inertia in the link frame."""
        return pin.Inertia(self.mass, self.com, self.inertia)

    def to_dict(self) -> dict:
        return {"mass": self.mass, "com": self.com.tolist(), "inertia": self.inertia.tolist()}


def reference_payload() -> Payload:
    """The payload the reference arm picks up at t = 1 s in §6 (robots/two_link_payload.toml)."""
    return Payload.from_toml(robots_dir() / "two_link_payload.toml")


class Robot:
    """A fixed-base arm: a Pinocchio model, its own Data, and the dynamics the laws need.

    Use :func:`load_robot` to make one. Methods take ``q`` of size ``nq`` and velocities of size
    ``nv`` (they differ for continuous joints, whose q is (cos, sin)). Every method checks shapes
    and finiteness; the controllers call Pinocchio directly in their hot path.

    A Robot is not thread-safe (it owns one ``pin.Data``); controllers make their own.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        urdf_path: Path | None = None,
        package_dirs: tuple[str, ...] = (),
        q_reference: np.ndarray | None = None,
        locked_joints: tuple[str, ...] = (),
        payloads: tuple[tuple[str, Payload], ...] = (),
        default_unknowns: dict[str, tuple[str, ...]] | None = None,
        arm: str | None = None,
        tree_ends: tuple[str, ...] | None = None,
    ) -> None:
        _check_model(model, name)
        self.model = model
        self.data = model.createData()
        self.name = name
        self.urdf_path = urdf_path
        self.package_dirs = tuple(package_dirs)
        self.locked_joints = tuple(locked_joints)
        self.payloads = tuple(payloads)
        self.q_reference = (
            pin.neutral(model) if q_reference is None else as_vector(q_reference, model.nq, "q")
        )
        #: The unknowns a controller adapts when the user does not say (see Parameters).
        self.default_unknowns = default_unknowns
        #: The known arm this model's URDF is (a key of :data:`EXAMPLE_ROBOTS`, or
        #: ``"two-link"``), recognised by the file's joints and inertials, not by its name or
        #: path; None for an arm pinadapt does not know. The defaults follow it.
        self.arm = arm
        #: The links where the URDF's chains end, before any joint was locked (None: this
        #: model's own tree); see :attr:`end_bodies`.
        self._tree_ends = tree_ends
        self._lock_q: np.ndarray | None = None  # full configuration the locked joints froze at

    # ------------------------------------------------------------------ structure
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nb(self) -> int:
        """Number of moving bodies (one per joint), each with 10 inertial parameters."""
        return self.model.njoints - 1

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.model.names[j] for j in range(1, self.model.njoints))

    @cached_property
    def body_names(self) -> tuple[str, ...]:
        """One link name per moving body: the child link of each joint."""
        return tuple(_child_link(self.model, j) for j in range(1, self.model.njoints))

    @cached_property
    def link_names(self) -> tuple[str, ...]:
        """Every URDF link that moves (links fixed to another link included)."""
        return tuple(
            f.name for f in self.model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0
        )

    @cached_property
    def end_bodies(self) -> tuple[str, ...]:
        """The end body of each chain that leaves the base, in the model's joint order.

        A serial arm has one chain; a tree that branches at its base (Baxter's two arms and
        head, a quadruped's legs) has one per branch. A chain that ends in a few branches
        (Panda's two fingers) ends at the last body those branches share, the one that
        carries the hand (Panda's link 7). The branches are those of the URDF's tree, before
        any joint was locked: a gripper whose mimic finger is locked still holds its payload
        in the hand, not in the one finger that kept its joint. These are the default unknowns
        of a tree that branches at its base: every chain's end body, ten parameters each.
        """
        names = []
        for link in self._tree_ends or [self.body_names[j - 1] for j in _chain_ends(self.model)]:
            try:
                body = self.body_names[self.body_index(link)]
            except UnknownNameError:  # a whole branch locked: its end is fixed to the world
                continue
            if body not in names:
                names.append(body)
        return tuple(names) or tuple(self.body_names[j - 1] for j in _chain_ends(self.model))

    def chain_of(self, body: str) -> tuple[int, ...]:
        """The bodies (0-based indices) of the chain from the base that carries link ``body``:
        every body of a serial arm; on a tree, those of ``body``'s branch."""
        m = self.model
        j = self.body_index(body) + 1
        while m.parents[j] != 0:
            j = m.parents[j]
        root = j
        out = []
        for k in range(1, m.njoints):
            i = k
            while m.parents[i] != 0:
                i = m.parents[i]
            if i == root:
                out.append(k - 1)
        return tuple(out)

    @cached_property
    def end_body(self) -> str:
        """The body a payload goes on by default: the end body of the serial chain.

        On a tree that branches at its base it is the end body of the chain with the most
        joints (the first in the model's joint order on a tie): Baxter's left hand, Solo's
        front-left lower leg.
        """
        ends = self.end_bodies
        if len(ends) == 1:
            return ends[0]
        m = self.model

        def depth(name: str) -> int:
            j, n = self.body_index(name) + 1, 0
            while j > 0:
                n, j = n + 1, m.parents[j]
            return n

        return max(ends, key=depth)

    @property
    def effort_limit(self) -> np.ndarray:
        """Joint effort limits from the URDF [N·m or N], size nv."""
        return np.array(self.model.effortLimit, dtype=float)

    def with_effort_limit(self, limit: object) -> Robot:
        """This robot with other drive limits [N·m or N]: one number for every joint or one per
        joint (nv of them), each > 0."""
        from ._validation import as_finite_scalar

        a = np.asarray(limit, dtype=float) if not np.isscalar(limit) else None
        if a is None:
            a = np.full(self.nv, as_finite_scalar(limit, "effort_limit"))
        if a.shape != (self.nv,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ParameterError(
                f"effort_limit must be one number > 0 or {self.nv} of them (one per joint), got "
                f"{np.asarray(limit).tolist()}"
            )
        model = self.model.copy()
        model.effortLimit = a.copy()
        return self.with_model(model)

    @property
    def velocity_limit(self) -> np.ndarray:
        return np.array(self.model.velocityLimit, dtype=float)

    def body_index(self, name: str) -> int:
        """Index (0-based, 0..nb-1) of the moving body that carries link ``name``.

        Links rigidly attached to a moving link (e.g. a tool flange) map to that link's body.
        """
        for f in self.model.frames:
            if f.type == pin.FrameType.BODY and f.name == name:
                if f.parentJoint == 0:
                    raise UnknownNameError(
                        f"link {name!r} of robot {self.name!r} is fixed to the world and carries "
                        f"no parameters; moving links: {', '.join(self.link_names)}"
                    )
                return f.parentJoint - 1
        raise UnknownNameError(known_names_message("body", name, self.link_names))

    def joint_index(self, name: str) -> int:
        if name not in self.joint_names:
            raise UnknownNameError(known_names_message("joint", name, self.joint_names))
        return self.joint_names.index(name)

    # ------------------------------------------------------------------ parameters
    def inertial_parameters(self) -> np.ndarray:
        """Stacked ``toDynamicParameters()`` of every body: π of size 10·nb."""
        return np.concatenate(
            [self.model.inertias[j].toDynamicParameters() for j in range(1, self.model.njoints)]
        )

    def with_payload(self, payload: Payload, body: str | None = None) -> Robot:
        """A new robot with ``payload`` rigidly attached to link ``body`` (default: end body).

        The original robot is not touched.
        """
        if not isinstance(payload, Payload):
            raise ParameterError(f"payload must be a pinadapt.Payload, got {type(payload)}")
        body = self.end_body if body is None else body
        jb = self.body_index(body) + 1
        frame = self.model.frames[self.model.getFrameId(body, pin.FrameType.BODY)]
        model = self.model.copy()
        model.inertias[jb] = model.inertias[jb] + frame.placement.act(payload.to_inertia())
        return self.with_model(model, payloads=(*self.payloads, (body, payload)))

    def with_model(self, model: pin.Model, payloads: tuple | None = None) -> Robot:
        """This robot (name, URDF, reference posture, locked joints) with another Pinocchio
        model of the same joints, e.g. other inertias."""
        robot = Robot(
            model,
            name=self.name,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
            q_reference=self.q_reference,
            locked_joints=self.locked_joints,
            payloads=self.payloads if payloads is None else payloads,
            default_unknowns=self.default_unknowns,
            arm=self.arm,
            tree_ends=self._tree_ends,
        )
        robot._lock_q = self._lock_q
        return robot

    # ------------------------------------------------------------------ configuration space
    def difference(self, q_d: object, q: object) -> np.ndarray:
        """q ⊖ q_d, the tangent vector that takes q_d to q (size nv): the error q̃ = q − q_d."""
        return pin.difference(
            self.model, as_vector(q_d, self.nq, "q_d"), as_vector(q, self.nq, "q")
        )

    def integrate(self, q: object, dq: object) -> np.ndarray:
        """q ⊕ dq (size nq)."""
        return pin.integrate(self.model, as_vector(q, self.nq, "q"), as_vector(dq, self.nv, "dq"))

    def random_configuration(self, rng: np.random.Generator, scale: float = np.pi) -> np.ndarray:
        """A reproducible random configuration: the neutral one moved by U(−scale, scale)^nv."""
        return pin.integrate(
            self.model, pin.neutral(self.model), rng.uniform(-scale, scale, self.nv)
        )

    # ------------------------------------------------------------------ dynamics
    def _q(self, q: object) -> np.ndarray:
        return as_vector(q, self.nq, "q")

    def _v(self, v: object, name: str = "dq") -> np.ndarray:
        return as_vector(v, self.nv, name)

    def D(self, q: object) -> np.ndarray:
        """Inertia matrix D(q), symmetric positive definite (nv × nv)."""
        M = pin.crba(self.model, self.data, self._q(q))
        return np.triu(M) + np.triu(M, 1).T  # older Pinocchio fills only the upper triangle

    def C(self, q: object, dq: object) -> np.ndarray:
        """Christoffel Coriolis matrix C(q, q̇): Ḋ − 2C skew, C(q, x)y = C(q, y)x."""
        return pin.computeCoriolisMatrix(self.model, self.data, self._q(q), self._v(dq)).copy()

    def Ddot(self, q: object, dq: object) -> np.ndarray:
        """Ḋ(q, q̇) = C + Cᵀ."""
        C = self.C(q, dq)
        return C + C.T

    def G(self, q: object) -> np.ndarray:
        """Gravity torque G(q)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q)).copy()

    def inverse_dynamics(self, q: object, dq: object, ddq: object) -> np.ndarray:
        """D q̈ + C q̇ + G (RNEA)."""
        return pin.rnea(self.model, self.data, self._q(q), self._v(dq), self._v(ddq, "ddq")).copy()

    def forward_dynamics(self, q: object, dq: object, tau: object) -> np.ndarray:
        """q̈ = D⁻¹ (τ − C q̇ − G) (ABA)."""
        return pin.aba(self.model, self.data, self._q(q), self._v(dq), self._v(tau, "tau")).copy()

    def kinetic_energy(self, q: object, dq: object) -> float:
        """½ q̇ᵀ D q̇ [J], the drives' rotor inertia (armature) included."""
        q, dq = self._q(q), self._v(dq)
        if np.any(self.model.armature):
            # Pinocchio 4.1's computeKineticEnergy leaves the armature out on some joint types
            # (RevoluteUnaligned: the reference arm's) where its CRBA, RNEA and ABA include it
            return 0.5 * float(dq.dot(self.D(q)).dot(dq))
        return float(pin.computeKineticEnergy(self.model, self.data, q, dq))

    def potential_energy(self, q: object) -> float:
        """Gravitational potential energy [J] (zero at the base frame's height)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._q(q)))

    def energy(self, q: object, dq: object) -> float:
        """Total mechanical energy H = kinetic + potential [J]."""
        return self.kinetic_energy(q, dq) + self.potential_energy(q)

    # ------------------------------------------------------------------ geometry
    def geometry_model(self, kind: str = "visual") -> pin.GeometryModel:
        """The URDF's visual (or collision) geometry for this robot, meshes resolved.

        ``package://`` paths resolve against :attr:`package_dirs` (example-robot-data's share
        folder for its arms). Locked joints are folded in as in the model.
        """
        kinds = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
        if kind not in kinds:
            raise UnknownNameError(known_names_message("geometry kind", kind, tuple(kinds)))
        if self.urdf_path is None:
            raise RobotLoadError(f"robot {self.name!r} was not loaded from a URDF: no geometry")
        full = _build(self.urdf_path, self.name)
        try:
            geom = pin.buildGeomFromUrdf(
                full, str(self.urdf_path), kinds[kind], package_dirs=list(self.package_dirs)
            )
        except (RuntimeError, ValueError, OSError) as exc:
            raise RobotLoadError(
                f"could not load the {kind} geometry of {str(self.urdf_path)!r} "
                f"(package dirs {list(self.package_dirs)}): {exc}"
            ) from None
        if self.locked_joints:
            ids = [full.getJointId(n) for n in self.locked_joints]
            q_full = pin.neutral(full) if self._lock_q is None else self._lock_q
            _, geom = pin.buildReducedModel(full, geom, ids, q_full)
        return geom

    def __repr__(self) -> str:
        extra = f", payloads={len(self.payloads)}" if self.payloads else ""
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}{extra})"


def chain_urdf(
    n: int,
    *,
    length: float = 0.3,
    mass: float = 1.0,
    axes: object = None,
    joint_type: str = "revolute",
    links: dict[int, str] | None = None,
    name: str = "chain",
) -> str:
    """URDF text of a serial chain of ``n`` links (``link1`` … ``link<n>``, joints ``joint1`` …),
    each a rod of ``length`` [m] and ``mass`` [kg] with its centre of mass half-way, joint axes
    cycling through ``axes`` (default z, y, y, x, …), for tests and benchmarks at any size.
    ``links`` replaces the ``<inertial>`` element of link k with the given XML (or '' for none).
    """
    if int(n) < 1:
        raise ParameterError(f"a chain has at least one link, got n = {n}")
    axes = ["0 0 1", "0 1 0", "0 1 0", "1 0 0"] if axes is None else list(axes)  # type: ignore[arg-type]
    links = links or {}
    I_rod = mass * length**2 / 12.0
    I_thin = max(1e-6 * mass, mass * 0.02**2 / 2.0)
    parts = [f'<robot name="{name}">', '<link name="base"/>']
    for k in range(1, int(n) + 1):
        inertial = links.get(
            k,
            f'<inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
            f'<inertia ixx="{I_rod}" iyy="{I_rod}" izz="{I_thin}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial>",
        )
        parts.append(f'<link name="link{k}">{inertial}</link>')
        parent = "base" if k == 1 else f"link{k - 1}"
        z = 0.0 if k == 1 else length
        parts.append(
            f'<joint name="joint{k}" type="{joint_type}"><parent link="{parent}"/>'
            f'<child link="link{k}"/><origin xyz="0 0 {z}"/><axis xyz="{axes[(k - 1) % len(axes)]}"/>'
            '<limit lower="-3.14" upper="3.14" effort="100" velocity="3"/></joint>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


def _child_link(model: pin.Model, j: int) -> str:
    """The URDF link that joint ``j`` moves (its first body frame; the joint's name if none)."""
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == j:
            return f.name
    return model.names[j]


def _chain_ends(model: pin.Model) -> list[int]:
    """The joint that ends each chain leaving the base: the last joint the chain's branches
    share (the chain's one leaf when it does not branch), in joint order."""
    parents = {model.parents[j] for j in range(1, model.njoints)}
    by_root: dict[int, list[list[int]]] = {}
    for leaf in (j for j in range(1, model.njoints) if j not in parents):
        path, j = [], leaf
        while j > 0:
            path.append(j)
            j = model.parents[j]
        by_root.setdefault(path[-1], []).append(path[::-1])
    ends = []
    for paths in by_root.values():
        common = paths[0][0]
        for level in zip(*paths, strict=False):
            if len(set(level)) != 1:
                break
            common = level[0]
        ends.append(common)
    return sorted(ends)


def _check_model(model: pin.Model, name: str) -> None:
    if model.nv == 0:
        raise RobotLoadError(f"robot {name!r} has no actuated joint (nv = 0)")
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind in _FLOATING_JOINTS or model.joints[j].nv != 1:
            what = "a floating base" if j == 1 or model.parents[j] == 0 else "a multi-DOF joint"
            raise RobotLoadError(
                f"robot {name!r} has {what}: joint {model.names[j]!r} is {kind} with "
                f"nv = {model.joints[j].nv}; pinadapt controls fixed-base arms whose joints each "
                "have one degree of freedom (revolute, continuous or prismatic)"
            )


def _check_urdf(path: Path, name: str, locked: tuple[str, ...], check_inertia: bool) -> None:
    """What Pinocchio's URDF import accepts silently but a controller cannot use: mimic joints
    (imported as independent joints) and physically impossible links."""
    from lxml import etree

    root = etree.parse(str(path)).getroot()
    mimics = [
        (joint.get("name"), joint.find("mimic").get("joint"))
        for joint in root.iter("joint")
        if joint.find("mimic") is not None
        and joint.get("name") not in locked
        and joint.get("type") != "fixed"
    ]
    if mimics:
        which = ", ".join(f"{j!r} mimics {k!r}" for j, k in mimics)
        names = [j for j, _ in mimics]
        raise RobotLoadError(
            f"robot {name!r} has {len(mimics)} mimic joint(s) ({which}): Pinocchio would import "
            "each as an independent joint, which the robot does not have. Lock them "
            f"(load_robot(..., lock_joints={names!r}), or --lock {' '.join(names)}) or remove "
            "the coupling from the URDF"
        )
    if not check_inertia:
        return
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        ln = link.get("name")
        try:
            mass_el = inertial.find("mass")
            m = float(mass_el.get("value")) if mass_el is not None else 0.0
            el = inertial.find("inertia")
            keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            v = {k: float(el.get(k, 0.0)) if el is not None else 0.0 for k in keys}
        except (TypeError, ValueError) as exc:
            raise RobotLoadError(
                f"robot {name!r}: link {ln!r} has an <inertial> value that is not a number ({exc})"
            ) from None
        Ic = np.array(
            [
                [v["ixx"], v["ixy"], v["ixz"]],
                [v["ixy"], v["iyy"], v["iyz"]],
                [v["ixz"], v["iyz"], v["izz"]],
            ]
        )
        why = _inertia_problem(m, Ic)
        if why:
            raise RobotLoadError(
                f"robot {name!r}: link {ln!r} is not physically consistent: {why} (URDF "
                f"{str(path)!r}; load_robot(..., check_inertia=False) skips this check)"
            )


def _inertia_problem(m: float, Ic: np.ndarray) -> str:
    """Why (mass, inertia about the centre of mass) is not a mass distribution, or ''."""
    if not math.isfinite(m) or not np.isfinite(Ic).all():
        return f"mass {m!r} or inertia {Ic.tolist()} is not finite"
    if m < 0:
        return f"mass {m:g} kg < 0"
    lam = np.linalg.eigvalsh(Ic)
    tol = 1e-9 * max(float(np.abs(lam).max()), 1e-12)
    if lam[0] < -tol:
        return f"a principal moment of inertia is negative: {lam.tolist()} kg m²"
    a, b, c = lam
    if c > a + b + tol:
        return (
            f"principal moments {lam.tolist()} kg m² break the triangle inequality "
            f"({c:.6g} > {a:.6g} + {b:.6g})"
        )
    if m == 0 and lam[2] > tol:
        return f"mass 0 with a non-zero inertia {lam.tolist()} kg m²"
    return ""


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


def _diagnose_urdf(path: Path) -> str:
    """Why a URDF does not load, as precisely as yourdfpy and its XML parser can say."""
    from lxml import etree

    try:
        etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        line, col = exc.position
        return f"XML syntax error at line {line}, column {col}: {exc.msg}"
    try:
        import yourdfpy

        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        if not urdf.validate():
            return "; ".join(str(e) for e in urdf.errors)
    except Exception as exc:  # yourdfpy's own parse errors
        return f"{type(exc).__name__}: {exc}"
    return ""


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
                model, exc, _ = _quietly(lambda path=path: pin.buildModelFromUrdf(str(path)))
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


def _build(path: Path, name: str) -> pin.Model:
    model, exc, said = _quietly(lambda: pin.buildModelFromUrdf(str(path)))
    if exc is None:
        if said.strip():  # the parser's warnings on a file that loads: passed on as they are
            sys.stderr.write(said)
        return model
    # what yourdfpy and the XML parser say first (line numbers, the element), else
    # urdfdom's own lines ("Error:   Joint [j] is of type REVOLUTE but ...")
    parser = [
        ln.split("Error:", 1)[1].strip()
        for ln in said.splitlines()
        if ln.strip().startswith("Error:") and "not initialized correctly" not in ln
    ]
    why = _diagnose_urdf(path) or "; ".join(parser) or str(exc)
    raise RobotLoadError(f"could not load URDF {str(path)!r}: {why}") from None


def _quietly(fn):
    """(fn(), None, what it wrote to the C-level stderr) or (None, the exception, that text):
    urdfdom prints its parse errors to file descriptor 2, ahead of any Python error."""
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            try:
                result, exc = fn(), None
            except (RuntimeError, ValueError, OSError) as e:
                result, exc = None, e
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    return result, exc, text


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
    """Load an arm.

    Parameters
    ----------
    source
        A path to a ``.urdf`` file, the name of an example-robot-data arm (see
        :data:`EXAMPLE_ROBOTS`), ``"two-link"`` for the paper's reference arm, or a Robot (returned
        as it is).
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

    A joint with a ``<mimic>`` element is refused unless it is locked (Pinocchio would import it
    as an independent degree of freedom).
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

    model = _build(path, name)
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
    _check_urdf(path, name, lock, check_inertia)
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
        tree_ends = tuple(_child_link(model, j) for j in _chain_ends(model))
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
