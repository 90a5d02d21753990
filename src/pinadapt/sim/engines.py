"""The plants ``simulate`` integrates: one interface, a Pinocchio engine and a MuJoCo engine.

An engine is the truth between two samples. ``simulate`` asks it for the state, hands it the
controller's (saturated) torque U, and has it advance one sample with U held:

- ``PinocchioEngine`` (default): the robot's own Pinocchio model (with each payload event
  applied), accelerations by ABA;
- ``MujocoEngine``: a MuJoCo model compiled from the same URDF (the mujoco extra,
  ``pip install ".[mujoco]"``), accelerations by ``mj_forward``; a simulator the controller does not
  share, to validate a law on dynamics computed by other code.

Both integrate the same way, so that their difference is the dynamics alone: classical RK4 with
``substeps`` steps per sample; inside each stage the actuator torque Z of (84), η Ż = −Z + U,
is evaluated exactly for the held U, and the disturbance τ_d(t, q̇) of (83) at the stage's time
and velocity; the plant sees Z − τ_d. With matched steps the two engines agree to about 1e-10
rad over 20 s (``tests/test_engines.py``).

The MuJoCo model: ``<visual>``/``<collision>`` dropped (no contacts, no meshes needed), fixed
links kept as bodies (``fusestatic="false"``: UR5's ``tool0`` stays), joint limits, URDF
``<dynamics>`` damping and friction switched off (the Pinocchio plant has none), the armature
set to the Robot's (``load_robot(..., armature=)``; zero unless given), joints locked in the
Robot made fixed at their locked value. At construction its mass matrix and bias forces are
compared with Pinocchio's at a few states, and a URDF that the two import differently is an
error naming the joint. A payload event adds the
payload to the MuJoCo body that carries it (its mass, centre of mass and principal inertia, then
``mj_setConst``), and the mass matrix is checked against Pinocchio's loaded model again.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinadapt.errors import ParameterError, RobotLoadError, UnknownNameError, known_names_message
from pinadapt.model.robot import Robot

__all__ = ["ENGINES", "Engine", "MujocoEngine", "PinocchioEngine", "make_engine", "mujoco_mjcf"]

ENGINES = ("pinocchio", "mujoco")
#: the largest relative difference of MuJoCo's mass matrix and bias forces against
#: Pinocchio's, at the check states, that a MuJoCo engine accepts by default
AGREEMENT = 1e-8


def disturbance(phase, t: float, dq: np.ndarray) -> np.ndarray:
    """τ_d of (83) at time t and velocity q̇ in a schedule phase (zeros outside any phase)."""
    if phase is None:
        return np.zeros_like(dq)
    kv, kc, b, sa, ca = phase
    return kv * dq + kc * np.sign(dq) + b + sa * math.sin(t) + ca * math.cos(t)


class Engine:
    """The truth of a run: its robot models (before and after each payload event), the
    disturbance schedule and the actuator of (84); subclasses give the accelerations.

    ``simulate`` calls :meth:`start` once, then per sample :meth:`mass_matrix` (for V of (5)),
    :meth:`joint_torque`, :meth:`disturbance_at` and :meth:`advance`.
    """

    name = "engine"

    def __init__(self, substeps: int = 2) -> None:
        if int(substeps) < 1:
            raise ParameterError(f"substeps must be a positive whole number, got {substeps!r}")
        self.substeps = int(substeps)

    # ------------------------------------------------------------------ set-up
    def start(self, robot: Robot, scenario, dt: float) -> None:
        nv = robot.nv
        self.robot = robot
        self.dt = float(dt)
        events = sorted(scenario.payloads, key=lambda e: e.time)
        self.switch_times = [e.time for e in events]
        self.events = events
        models = [robot]
        for e in events:
            models.append(models[-1].with_payload(e.payload, e.body))
        self.robots = models
        self.models = [(m.model, m.model.createData()) for m in models]
        self.phases = sorted(scenario.disturbances, key=lambda p: p.start)
        self.phase_arrays = [p.arrays(nv) for p in self.phases]
        eta = np.asarray(scenario.actuator_eta, dtype=float)
        eta = np.full(nv, float(eta)) if eta.ndim == 0 else eta
        if eta.shape != (nv,) or np.any(eta < 0) or not np.all(np.isfinite(eta)):
            raise ParameterError(
                f"actuator_eta must be >= 0, scalar or {nv} values, got {eta.tolist()}"
            )
        self.eta = eta
        self.lag = eta > 0
        self.has_actuator = bool(np.any(self.lag))
        self.limit = robot.effort_limit if scenario.saturate else None
        self.euclidean = robot.nq == robot.nv
        self.Z = np.zeros(nv)  # actuator state (84)
        self.fv = np.broadcast_to(np.asarray(scenario.friction_viscous, dtype=float), (nv,)).copy()
        self.fc = np.broadcast_to(np.asarray(scenario.friction_coulomb, dtype=float), (nv,)).copy()
        if not (np.isfinite(self.fv).all() and np.isfinite(self.fc).all()) or (
            (self.fv < 0).any() or (self.fc < 0).any()
        ):
            raise ParameterError(
                f"friction must be >= 0 per joint, got viscous {self.fv.tolist()}, coulomb "
                f"{self.fc.tolist()}"
            )
        self.has_friction = bool(self.fv.any() or self.fc.any())
        self.push = None
        if scenario.push is not None:
            t0, span, wrench, body = scenario.push
            w = np.asarray(wrench, dtype=float)
            if w.shape != (6,) or not np.isfinite(w).all() or not span > 0:
                raise ParameterError(
                    f"push is (start, duration > 0, 6 wrench values, body), got {scenario.push!r}"
                )
            name = body or robot.end_body
            frame = robot.model.getFrameId(name)
            if frame >= robot.model.nframes:
                raise UnknownNameError(known_names_message("body", name, robot.body_names))
            self.push = (float(t0), float(t0) + float(span), w, frame, robot.model.createData())
        self._k = -1
        self._setup()

    def _setup(self) -> None:
        """Build what the engine needs once the models are known."""

    def index(self, t: float) -> int:
        """Which model is the truth at time t (0 before the first payload event)."""
        k = 0
        for ts in self.switch_times:
            if t >= ts - 1e-12:
                k += 1
        return k

    def phase(self, t: float):
        for p, arr in zip(self.phases, self.phase_arrays, strict=True):
            if p.start - 1e-12 <= t < p.end - 1e-12:
                return arr
        return None

    # ------------------------------------------------------------------ per sample
    def saturate(self, U: np.ndarray) -> np.ndarray:
        return np.clip(U, -self.limit, self.limit) if self.limit is not None else U

    def joint_torque(self, U: np.ndarray) -> np.ndarray:
        """The torque at the joints at the start of the sample (Z of (84), or U itself)."""
        return self.Z.copy() if self.has_actuator else U

    @property
    def quiet(self) -> bool:
        """No disturbance, friction or push in the scenario: τ_d is zero throughout."""
        return not self.phases and not self.has_friction and self.push is None

    def disturbance_at(self, t: float, dq: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """τ_d at time t: the disturbances (83), the plant's friction, minus the joint torque of
        an external push (τ_d enters as D q̈ + C q̇ + G + τ_d = τ)."""
        return self._tau_d(self.phase(t), t, q, dq)

    def _tau_d(self, phase, t, q, dq) -> np.ndarray:
        tau = disturbance(phase, t, dq)
        if self.has_friction:
            tau = tau + self.fv * dq + self.fc * np.sign(dq)
        if self.push is not None and q is not None:
            t0, t1, w, frame, data = self.push
            if t0 - 1e-12 <= t < t1 - 1e-12:
                J = pin.computeFrameJacobian(
                    self.robot.model, data, q, frame, pin.LOCAL_WORLD_ALIGNED
                )
                tau = tau - J.T.dot(w)
        return tau

    def mass_matrix(self, t: float, q: np.ndarray) -> np.ndarray:
        model, data = self.models[self.index(t)]
        return pin.crba(model, data, q)

    def advance(self, t: float, q: np.ndarray, dq: np.ndarray, U: np.ndarray):
        """(q, q̇) at t + dt from (q, q̇) at t with the controller's torque U held."""
        k = self.index(t)
        if k != self._k:
            self._switch(k)
            self._k = k
        phase = self.phase(t)
        h = self.dt / self.substeps
        for j in range(self.substeps):
            q, dq = self._rk4(phase, q, dq, U, t + j * h, h)
        return q, dq

    def _switch(self, k: int) -> None:
        """The truth becomes model k (a payload event)."""

    def _accel(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _rk4(self, phase, q, dq, U, t0, h):
        """One RK4 step of D q̈ + C q̇ + G + τ_d = Z, Z from (84) exact for a held U."""
        Z0, eta, lag = self.Z, self.eta, self.lag
        act = self.has_actuator
        extra = phase is not None or self.has_friction or self.push is not None

        def acc(qx, vx, s):
            if act:
                tau = U.copy()
                tau[lag] = U[lag] + (Z0[lag] - U[lag]) * np.exp(-s / eta[lag])
            else:
                tau = U
            if extra:
                tau = tau - self._tau_d(phase, t0 + s, qx, vx)
            return self._accel(qx, vx, tau)

        model = self.robot.model
        if self.euclidean and not act and not extra:  # the plain plant: ABA on the held U
            f = self._accel
            a1 = f(q, dq, U)
            v2 = dq + 0.5 * h * a1
            a2 = f(q + 0.5 * h * dq, v2, U)
            v3 = dq + 0.5 * h * a2
            a3 = f(q + 0.5 * h * v2, v3, U)
            v4 = dq + h * a3
            a4 = f(q + h * v3, v4, U)
            q_new = q + (h / 6.0) * (dq + 2.0 * (v2 + v3) + v4)
            return q_new, dq + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        if self.euclidean:
            a1 = acc(q, dq, 0.0)
            v2 = dq + 0.5 * h * a1
            a2 = acc(q + 0.5 * h * dq, v2, 0.5 * h)
            v3 = dq + 0.5 * h * a2
            a3 = acc(q + 0.5 * h * v2, v3, 0.5 * h)
            v4 = dq + h * a3
            a4 = acc(q + h * v3, v4, h)
            q_new = q + (h / 6.0) * (dq + 2.0 * (v2 + v3) + v4)
        else:
            a1 = acc(q, dq, 0.0)
            v2 = dq + 0.5 * h * a1
            a2 = acc(pin.integrate(model, q, 0.5 * h * dq), v2, 0.5 * h)
            v3 = dq + 0.5 * h * a2
            a3 = acc(pin.integrate(model, q, 0.5 * h * v2), v3, 0.5 * h)
            v4 = dq + h * a3
            a4 = acc(pin.integrate(model, q, h * v3), v4, h)
            q_new = pin.integrate(model, q, (h / 6.0) * (dq + 2.0 * (v2 + v3) + v4))
        dq_new = dq + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        if act:
            Z = U.copy()
            Z[lag] = U[lag] + (Z0[lag] - U[lag]) * np.exp(-h / eta[lag])
            self.Z = Z
        return q_new, dq_new

    def to_dict(self) -> dict:
        return {"engine": self.name, "substeps": self.substeps}


class PinocchioEngine(Engine):
    """The robot's own Pinocchio model as the plant (accelerations by ABA)."""

    name = "pinocchio"

    def _switch(self, k: int) -> None:
        self._model, self._data = self.models[k]

    def _accel(self, q, dq, tau):
        return pin.aba(self._model, self._data, q, dq, tau)


class MujocoEngine(Engine):
    """A MuJoCo model compiled from the robot's URDF as the plant (accelerations by
    ``mj_forward``); see the module docstring for how the model is built and checked.

    ``tolerance``: the largest relative difference of the mass matrix and bias forces against
    Pinocchio's, at the check states, that is accepted (default :data:`AGREEMENT`).
    """

    name = "mujoco"

    def __init__(self, substeps: int = 2, tolerance: float = AGREEMENT) -> None:
        super().__init__(substeps)
        self.tolerance = float(tolerance)
        try:
            import mujoco
        except ImportError:
            raise ParameterError(
                "the MuJoCo engine needs the mujoco package: pip install '.[mujoco]' in pinadapt's folder"
            ) from None
        self.mj = mujoco

    # ------------------------------------------------------------------ the model
    def _setup(self) -> None:
        robot = self.robot
        if robot.urdf_path is None:
            raise RobotLoadError(
                f"the MuJoCo engine builds its model from a URDF; robot {robot.name!r} has none"
            )
        mj = self.mj
        xml = _mujoco_urdf(robot)
        try:
            self.m = mj.MjModel.from_xml_string(xml)
        except ValueError as exc:
            why = " ".join(str(exc).split())
            raise RobotLoadError(
                f"MuJoCo cannot compile robot {robot.name!r} from {str(robot.urdf_path)!r}: {why} "
                "(MuJoCo is stricter than Pinocchio here; the Pinocchio engine runs this URDF)"
            ) from None
        m = self.m
        m.jnt_limited[:] = 0  # the Pinocchio plant has no joint limits
        m.dof_damping[:] = 0.0  # nor URDF <dynamics> damping or friction
        m.dof_frictionloss[:] = 0.0
        m.dof_armature[:] = 0.0  # the Robot's, below
        m.opt.gravity[:] = robot.model.gravity.linear
        self.d = mj.MjData(m)
        # joints by name: MuJoCo's qpos/qvel addresses of each Pinocchio joint
        self._qadr, self._vadr, self._cont = [], [], []
        pm = robot.model
        for j in range(1, pm.njoints):
            name = pm.names[j]
            jid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise RobotLoadError(f"MuJoCo's model of {robot.name!r} has no joint {name!r}")
            self._qadr.append(int(m.jnt_qposadr[jid]))
            self._vadr.append(int(m.jnt_dofadr[jid]))
            self._cont.append(pm.nqs[j] == 2)  # continuous: (cos, sin) in Pinocchio
            m.dof_armature[int(m.jnt_dofadr[jid])] = float(pm.armature[pm.idx_vs[j]])
        if m.nv != robot.nv:
            raise RobotLoadError(
                f"MuJoCo's model of {robot.name!r} has {m.nv} degrees of freedom, Pinocchio's "
                f"{robot.nv}"
            )
        self._vidx = np.array(self._vadr)
        self._ident = self._qadr == list(range(len(self._qadr))) and not any(self._cont)
        self._forward = mj.mj_forward
        self._M = np.zeros((m.nv, m.nv))
        # nothing but the rigid-body dynamics: no contacts, limits, springs or dampers to solve
        dis = mj.mjtDisableBit
        m.opt.disableflags |= int(dis.mjDSBL_CONTACT) | int(dis.mjDSBL_CONSTRAINT)
        m.opt.disableflags |= (
            int(dis.mjDSBL_SPRING) | int(dis.mjDSBL_DAMPER) | int(dis.mjDSBL_SENSOR)
        )
        self._base_inertia = {}
        self.check(self.robots[0], "at load")

    def _mj_q(self, q: np.ndarray) -> np.ndarray:
        out = np.empty(self.m.nq)
        pm = self.robot.model
        for k, j in enumerate(range(1, pm.njoints)):
            iq = pm.idx_qs[j]
            out[self._qadr[k]] = math.atan2(q[iq + 1], q[iq]) if self._cont[k] else q[iq]
        return out

    def _load(self, q: np.ndarray, dq: np.ndarray) -> None:
        d = self.d
        d.qpos[:] = q if self._ident else self._mj_q(q)
        d.qvel[self._vidx] = dq

    def mass_matrix(self, t: float, q: np.ndarray) -> np.ndarray:
        k = self.index(t)
        if k != self._k:
            self._switch(k)
            self._k = k
        mj, m, d = self.mj, self.m, self.d
        d.qpos[:] = q if self._ident else self._mj_q(q)
        mj.mj_kinematics(m, d)  # only what the inertia needs: kinematics, com, CRB
        mj.mj_comPos(m, d)
        mj.mj_crb(m, d)
        M = self._M
        mj.mj_fullM(m, d, M)
        return M.copy() if self._ident else M[np.ix_(self._vidx, self._vidx)]

    def check(self, truth: Robot, when: str, states: int = 4) -> None:
        """Compare MuJoCo's mass matrix and bias forces with Pinocchio's (model ``truth``) at
        ``states`` random states; a difference above the tolerance names the joint."""
        mj, m, d = self.mj, self.m, self.d
        pm = truth.model
        pd = pm.createData()
        rng = np.random.default_rng(12)
        nv = truth.nv
        for _ in range(states):
            q = truth.random_configuration(rng, 1.0)
            dq = rng.normal(size=nv)
            self._load(q, dq)
            mj.mj_forward(m, d)
            M = np.zeros((m.nv, m.nv))
            mj.mj_fullM(m, d, M)
            M = M[np.ix_(self._vidx, self._vidx)]
            bias = d.qfrc_bias[self._vidx]
            Mp = pin.crba(pm, pd, q)
            bp = pin.nonLinearEffects(pm, pd, q, dq)
            for what, a, b in (("mass matrix", M, Mp), ("bias forces C q' + G", bias, bp)):
                scale = 1.0 + float(np.abs(b).max())
                err = np.abs(a - b) / scale
                if err.max() > self.tolerance:
                    j = int(np.unravel_index(np.argmax(err), err.shape)[0])
                    raise RobotLoadError(
                        f"MuJoCo and Pinocchio import {truth.name!r} differently ({when}): the "
                        f"{what} differs by {err.max():.3g} (relative) at joint "
                        f"{truth.joint_names[j]!r}; check that joint's link in the URDF (an "
                        "inertia MuJoCo adjusts, a fixed joint, a non-unit axis)"
                    )

    def _switch(self, k: int) -> None:
        """Model k is the robot with events 1..k: set each carrying body's inertia to MuJoCo's
        own plus the payloads (as Pinocchio adds them), then check against Pinocchio."""
        mj, m = self.mj, self.m
        pm0 = self.robots[0].model
        # the payload of every event up to k, per Pinocchio joint: Δπ_j = π_j(k) − π_j(0)
        pk = self.robots[k].model
        for j in range(1, pm0.njoints):
            delta = pk.inertias[j].toDynamicParameters() - pm0.inertias[j].toDynamicParameters()
            body = self._body_of_joint(j)
            if body not in self._base_inertia:
                self._base_inertia[body] = (
                    float(m.body_mass[body]),
                    m.body_ipos[body].copy(),
                    m.body_inertia[body].copy(),
                    m.body_iquat[body].copy(),
                )
            mass, ipos, inertia, iquat = self._base_inertia[body]
            if not np.any(delta) and np.array_equal(m.body_ipos[body], ipos):
                continue
            R = np.zeros(9)
            mj.mju_quat2Mat(R, iquat)
            R = R.reshape(3, 3)
            base = pin.Inertia(mass, ipos, R @ np.diag(inertia) @ R.T)
            total = pin.Inertia.FromDynamicParameters(base.toDynamicParameters() + delta)
            w, V = np.linalg.eigh(total.inertia)
            if np.linalg.det(V) < 0:
                V[:, 0] = -V[:, 0]
            quat = np.zeros(4)
            mj.mju_mat2Quat(quat, V.ravel())
            m.body_mass[body] = total.mass
            m.body_ipos[body] = total.lever
            m.body_inertia[body] = np.maximum(w, 0.0)
            m.body_iquat[body] = quat
        mj.mj_setConst(m, self.d)
        if k > 0:
            self.check(
                self.robots[k], f"after the payload event at t = {self.switch_times[k - 1]:g} s"
            )

    def _body_of_joint(self, j: int) -> int:
        mj, m = self.mj, self.m
        jid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, self.robot.model.names[j])
        return int(m.jnt_bodyid[jid])

    def _accel(self, q, dq, tau):
        d = self.d
        if self._ident:  # the same joint order and coordinates: plain copies
            d.qpos[:] = q
            d.qvel[:] = dq
            d.qfrc_applied[:] = tau
            self._forward(self.m, d)
            return d.qacc.copy()
        self._load(q, dq)
        d.qfrc_applied[self._vidx] = tau
        self._forward(self.m, d)
        return d.qacc[self._vidx]

    def to_dict(self) -> dict:
        return {**super().to_dict(), "mujoco": self.mj.__version__}


def _mujoco_urdf(robot: Robot) -> str:
    """The robot's URDF as MuJoCo should compile it: no visual or collision geometry, fixed
    links kept, the robot's locked joints made fixed at their locked value."""
    from lxml import etree

    root = etree.parse(str(robot.urdf_path)).getroot()
    for tag in ("visual", "collision"):
        for el in list(root.iter(tag)):
            el.getparent().remove(el)
    for el in list(root.iter("mujoco")):
        el.getparent().remove(el)
    if robot.locked_joints:
        full = pin.buildModelFromUrdf(str(robot.urdf_path))
        q_full = getattr(robot, "_lock_q", None)
        for joint in root.iter("joint"):
            name = joint.get("name")
            if name not in robot.locked_joints:
                continue
            j = full.getJointId(name)
            qj = q_full[full.idx_qs[j] : full.idx_qs[j] + full.nqs[j]]
            dj = full.createData()
            qq = pin.neutral(full)
            qq[full.idx_qs[j] : full.idx_qs[j] + full.nqs[j]] = qj
            pin.forwardKinematics(full, dj, qq)
            motion = full.jointPlacements[j].inverse() * dj.liMi[j]  # the joint's own X_J(q)
            origin = joint.find("origin")
            if origin is None:
                origin = etree.SubElement(joint, "origin")
            xyz = [float(x) for x in origin.get("xyz", "0 0 0").split()]
            rpy0 = [float(x) for x in origin.get("rpy", "0 0 0").split()]
            placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy0), np.array(xyz)) * motion
            origin.set("xyz", " ".join(f"{x:.17g}" for x in placement.translation))
            rpy = pin.rpy.matrixToRpy(placement.rotation)
            origin.set("rpy", " ".join(f"{x:.17g}" for x in rpy))
            joint.set("type", "fixed")
            for child in ("axis", "limit", "dynamics", "mimic", "calibration", "safety_controller"):
                for el in joint.findall(child):
                    joint.remove(el)
    mj = etree.SubElement(root, "mujoco")
    etree.SubElement(
        mj,
        "compiler",
        discardvisual="true",
        fusestatic="false",
        balanceinertia="false",
        strippath="false",
    )
    return etree.tostring(root).decode()


def mujoco_mjcf(
    robot: Robot,
    *,
    damping: object = 0.0,
    friction: object = 0.0,
    payload=None,
    body: str | None = None,
    payload_name: str = "payload",
) -> str:
    """The robot as an MJCF model for another MuJoCo program (a simulator that serves an arm's
    protocol, such as franka-sim): the URDF converted as ``MujocoEngine`` converts it,
    with the Robot's armature, joint ``damping`` [N·m s/rad] and dry ``friction`` [N·m] (one
    value or one per joint; the URDF's ``<dynamics>`` replaced), and an optional ``payload``
    (a :class:`~pinadapt.Payload`) as a body named ``payload_name`` fixed to ``body`` (default
    the end body) at the payload's centre of mass: a sphere of its mass whose inertia is the
    payload's mean principal one. Needs the mujoco package."""
    try:
        import mujoco
    except ImportError:
        raise ParameterError(
            "writing an MJCF model needs the mujoco package: pip install '.[mujoco]' in pinadapt's folder"
        ) from None
    if robot.urdf_path is None:
        raise RobotLoadError(f"robot {robot.name!r} was not loaded from a URDF: no MJCF")
    nv = robot.nv

    def per_joint(value, name):
        v = np.broadcast_to(np.asarray(value, dtype=float), (nv,))
        if not (np.isfinite(v).all() and (v >= 0).all()):
            raise ParameterError(f"{name} must be >= 0, one value or {nv}, got {value!r}")
        return v

    damp, fric = per_joint(damping, "damping"), per_joint(friction, "friction")
    spec = mujoco.MjSpec.from_string(_mujoco_urdf(robot))
    pm = robot.model
    for j in range(1, pm.njoints):
        joint = spec.joint(pm.names[j])
        if joint is None:
            raise RobotLoadError(f"MuJoCo's model of {robot.name!r} has no joint {pm.names[j]!r}")
        i = pm.idx_vs[j]
        joint.armature = float(pm.armature[i])
        joint.damping = [float(damp[i]), 0.0, 0.0]
        joint.frictionloss = float(fric[i])
    if payload is not None:
        name = body or robot.end_body
        parent = spec.body(name)
        if parent is None:
            raise UnknownNameError(known_names_message("body", name, robot.body_names))
        load = parent.add_body(name=payload_name, pos=[float(x) for x in payload.com])
        # a sphere of the payload's mass carries it, its radius matching the payload's mean
        # principal inertia about its centre (2/5 m r², at least 5 mm)
        inertia = float(np.trace(payload.inertia)) / 3.0
        radius = max(math.sqrt(2.5 * inertia / float(payload.mass)), 0.005)
        load.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[radius, 0.0, 0.0],
            mass=float(payload.mass),
            contype=0,
            conaffinity=0,
        )
    spec.compile()
    return spec.to_xml()


def make_engine(engine: str | Engine | None, substeps: int = 2) -> Engine:
    """An engine from its name (``"pinocchio"``, ``"mujoco"``) or itself."""
    if engine is None:
        return PinocchioEngine(substeps)
    if isinstance(engine, Engine):
        return engine
    if engine == "pinocchio":
        return PinocchioEngine(substeps)
    if engine == "mujoco":
        return MujocoEngine(substeps)
    raise UnknownNameError(known_names_message("engine", engine, ENGINES))
