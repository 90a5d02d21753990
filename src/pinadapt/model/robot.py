"""The arm as the controllers see it: a Pinocchio model, its own Data, and the dynamics the laws
need (D, C, Ḋ, G, the energies), with payloads attached as new robots (the "truth" of a
simulation). :func:`pinadapt.load_robot` makes one.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinadapt.errors import ParameterError, RobotLoadError, UnknownNameError, known_names_message
from pinadapt.model.urdf import build_model
from pinadapt.validation import as_finite_scalar, as_matrix, as_vector

#: Pinocchio's ten inertial parameters of one body, in the order of
#: ``Inertia.toDynamicParameters()``: mass, first moments, and the inertia about the joint origin.
PARAMETER_COLUMNS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")


_FLOATING_JOINTS = {
    "JointModelFreeFlyer",
    "JointModelPlanar",
    "JointModelSpherical",
    "JointModelSphericalZYX",
    "JointModelTranslation",
}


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
        #: The known arm this model's URDF is (a key of :data:`~pinadapt.model.loading.EXAMPLE_ROBOTS`, or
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
        return tuple(child_link(self.model, j) for j in range(1, self.model.njoints))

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
        for link in self._tree_ends or [self.body_names[j - 1] for j in chain_ends(self.model)]:
            try:
                body = self.body_names[self.body_index(link)]
            except UnknownNameError:  # a whole branch locked: its end is fixed to the world
                continue
            if body not in names:
                names.append(body)
        return tuple(names) or tuple(self.body_names[j - 1] for j in chain_ends(self.model))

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
        from pinadapt.validation import as_finite_scalar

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

        ``package://`` paths resolve against ``package_dirs`` (example-robot-data's share
        folder for its arms). Locked joints are folded in as in the model.
        """
        kinds = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
        if kind not in kinds:
            raise UnknownNameError(known_names_message("geometry kind", kind, tuple(kinds)))
        if self.urdf_path is None:
            raise RobotLoadError(f"robot {self.name!r} was not loaded from a URDF: no geometry")
        full = build_model(self.urdf_path, self.name)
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


def child_link(model: pin.Model, j: int) -> str:
    """The URDF link that joint ``j`` moves (its first body frame; the joint's name if none)."""
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == j:
            return f.name
    return model.names[j]


def chain_ends(model: pin.Model) -> list[int]:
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
