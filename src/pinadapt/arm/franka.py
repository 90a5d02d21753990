"""A Franka FR3 or Panda through its FCI, with pylibfranka (``pip install ".[franka]"``).

The FCI adds the weight of the arm's own links to every torque command (and of the load it was
told of with ``set_load``: none here, so that the laws estimate an unknown load's weight, which
the FCI does not compensate); :meth:`FrankaArm.gravity` is that weight from the URDF the
controller was made from, which the runner takes off the law's torque. The FCI limits every
joint's torque (``tau_J_range_violation``), its rate (1000 N·m/s,
``controller_torque_discontinuity``), the joint velocities (``joint_velocity_violation``) and
stops a motion after 20 lost command cycles (``communication_constraints_violation``); the
runner keeps inside the first three, and what the arm reports stops a run as an
:class:`~pinadapt.errors.ArmError` that names the reflex.

Collision thresholds: the FCI stops the arm when its estimate of the external torque on a joint
(or force at the end effector) passes the upper threshold. The defaults,
:data:`~pinadapt.arm.franka.COLLISION_THRESHOLDS`, are libfranka's examples' (20 N·m on the shoulder down to 12 N·m
on the wrist, 20–25 N / N·m); an unknown load shows in that estimate as an external torque, so
raise them for a heavy load and lower them for a first run near people.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin

from pinadapt.arm.interface import Arm, ArmLimits, ArmState
from pinadapt.errors import ArmError, ParameterError
from pinadapt.model.robot import Robot

__all__ = ["COLLISION_THRESHOLDS", "FRANKA_LIMITS", "FrankaArm"]

#: the FCI's limits per model: τ [N·m], dτ/dt [N·m/s], q̇ [rad/s] (Franka's datasheets); the
#: FR3's velocity limit closes near its position limits [rad] with an offset [rad/s] and a
#: deceleration [rad/s²] per joint (its URDF's ``position_based_velocity_limits``)
FRANKA_LIMITS = {
    "fr3": {
        "effort": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
        "torque_rate": (1000.0,) * 7,
        "velocity": (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),
        "position": (
            (-2.7501, -1.7918, -2.9065, -3.0481, -2.8101, 0.54092, -3.0196),
            (2.7501, 1.7918, 2.9065, -0.1458, 2.8101, 4.5205, 3.0196),
        ),
        "velocity_offset": (0.30, 0.20, 0.20, 0.30, 0.35, 0.35, 0.35),
        "deceleration": (6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0),
    },
    "panda": {
        "effort": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
        "torque_rate": (1000.0,) * 7,
        "velocity": (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61),
    },
}

#: set_collision_behavior's thresholds, lower = upper (libfranka's examples): joint torques
#: [N·m] and Cartesian forces and torques [N, N·m]
COLLISION_THRESHOLDS = {
    "torque": (20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0),
    "force": (20.0, 20.0, 20.0, 25.0, 25.0, 25.0),
}

_NAMES = re.compile(r'"([a-z_]+)"')


def _franka():
    try:
        import pylibfranka
    except ImportError:
        raise ParameterError(
            "the Franka driver needs pylibfranka: pip install '.[franka]' in pinadapt's folder"
        ) from None
    return pylibfranka


class FrankaArm(Arm):
    """A Franka at ``host`` (its FCI address; ``127.0.0.1`` for franka-sim), driven in torque
    control at 1 kHz. ``robot``: the arm's URDF as a :class:`~pinadapt.Robot` (the controller's
    robot), whose gravity the FCI adds. ``model``: ``"fr3"`` or ``"panda"`` for the FCI's
    limits, each overridable (``effort``, ``torque_rate``, ``velocity``: one value or one per
    joint). ``collision``: thresholds as :data:`~pinadapt.arm.franka.COLLISION_THRESHOLDS`. ``realtime``: ask
    libfranka to enforce a real-time kernel (a real arm's PC should have one; franka-sim does
    not need it)."""

    period = 1e-3
    adds_gravity = True

    def __init__(
        self,
        host: str,
        robot: Robot,
        *,
        model: str = "fr3",
        effort: object = None,
        torque_rate: object = None,
        velocity: object = None,
        collision: dict | None = None,
        realtime: bool = False,
    ) -> None:
        if model not in FRANKA_LIMITS:
            raise ParameterError(f"model must be one of {sorted(FRANKA_LIMITS)}, got {model!r}")
        if robot.nv != 7 or robot.nq != 7:
            raise ParameterError(
                f"a Franka has 7 joints; robot {robot.name!r} has nq = {robot.nq}, nv = {robot.nv}"
                " (lock its fingers: load_robot(..., lock_joints=[...]))"
            )
        spec = FRANKA_LIMITS[model]
        self.host = str(host)
        self.model = model
        self.name = f"franka:{self.host}"
        self.limits = ArmLimits(
            np.asarray(spec["effort"] if effort is None else np.broadcast_to(effort, 7), float),
            np.asarray(
                spec["torque_rate"] if torque_rate is None else np.broadcast_to(torque_rate, 7),
                float,
            ),
            np.asarray(
                spec["velocity"] if velocity is None else np.broadcast_to(velocity, 7), float
            ),
            position=spec.get("position"),
            velocity_offset=spec.get("velocity_offset"),
            deceleration=spec.get("deceleration"),
        )
        self.collision = {**COLLISION_THRESHOLDS, **(collision or {})}
        self.realtime = bool(realtime)
        self.state = ArmState(7, 7)
        self._pin_model = robot.model.copy()
        self._pin_data = self._pin_model.createData()
        self._robot = None
        self._ctl = None
        self._f = None

    # ------------------------------------------------------------------ the arm
    def connect(self) -> ArmState:
        f = self._f = _franka()
        config = f.RealtimeConfig.kEnforce if self.realtime else f.RealtimeConfig.kIgnore
        try:
            self._robot = f.Robot(self.host, config)
            tq, fc = list(self.collision["torque"]), list(self.collision["force"])
            self._robot.set_collision_behavior(tq, tq, fc, fc)
            st = self._robot.read_once()
        except Exception as exc:  # (every libfranka error becomes an ArmError)
            raise self._error(exc, "connect") from None
        self._fill(st, None)
        return self.state

    def start(self) -> None:
        try:
            self._ctl = self._robot.start_torque_control()
        except Exception as exc:
            raise self._error(exc, "start torque control") from None

    def read(self) -> ArmState:
        try:
            st, dt = self._ctl.readOnce()
        except Exception as exc:
            raise self._error(exc, "read") from None
        self._fill(st, dt)
        return self.state

    def write(self, tau: np.ndarray, last: bool = False) -> None:
        cmd = self._f.Torques(tau.tolist())
        if last:
            cmd.motion_finished = True
        try:
            self._ctl.writeOnce(cmd)
        except Exception as exc:
            raise self._error(exc, "write") from None
        if last:
            self._ctl = None

    def stop(self) -> None:
        robot, self._robot = self._robot, None
        self._ctl = None
        if robot is None:
            return
        try:
            robot.stop()
        except Exception:  # (stop never raises; the FCI holds the arm)
            pass

    def recover(self) -> None:
        """libfranka's automatic error recovery: after a reflex the arm accepts motions again
        (connect first). A user's decision, never the runner's: it is not called by a run."""
        try:
            self._robot.automatic_error_recovery()
        except Exception as exc:  # (every libfranka error becomes an ArmError)
            raise self._error(exc, "recover") from None

    def move_to(self, q: object, *, speed: float = 0.2) -> None:
        """Move to the joint posture ``q`` [rad] with the FCI's own joint position control, on
        a minimum-jerk profile whose peak speed is ``speed`` × each joint's velocity limit, and
        stop there (connect first). Not a run: nothing is recorded. For going to a run's start
        posture, and between the runs of a benchmark."""
        f = self._f
        target = np.asarray(q, dtype=float)
        if target.shape != (7,) or not np.isfinite(target).all():
            raise ParameterError(f"move_to takes 7 finite joint angles, got {q!r}")
        if not 0.0 < speed <= 1.0:
            raise ParameterError(f"speed must be in (0, 1], got {speed!r}")
        try:
            start = np.array(self._robot.read_once().q)
            delta = target - start
            # the quintic's peak speed is 1.875 Δq / T
            T = max(0.5, float(np.max(1.875 * np.abs(delta) / (speed * self.limits.velocity))))
            ctl = self._robot.start_joint_position_control(f.ControllerMode.JointImpedance)
            t = 0.0
            while True:
                _, dt = ctl.readOnce()
                t += dt.to_sec()
                x = min(t / T, 1.0)
                s = x**3 * (10.0 - 15.0 * x + 6.0 * x * x)
                cmd = f.JointPositions((start + s * delta).tolist())
                if x >= 1.0:
                    cmd.motion_finished = True
                ctl.writeOnce(cmd)
                if x >= 1.0:
                    break
        except Exception as exc:  # (every libfranka error becomes an ArmError)
            raise self._error(exc, "move") from None

    def gravity(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        out[:] = pin.computeGeneralizedGravity(self._pin_model, self._pin_data, q)
        return out

    def describe(self) -> dict:
        return {
            **super().describe(),
            "model": self.model,
            "collision": {k: list(v) for k, v in self.collision.items()},
        }

    # ------------------------------------------------------------------ helpers
    def _fill(self, st, dt) -> None:
        s = self.state
        s.t = st.time.to_sec()
        s.q[:] = st.q
        s.dq[:] = st.dq
        s.tau[:] = st.tau_J
        rate = st.control_command_success_rate
        s.success_rate = float(rate) if math.isfinite(rate) else 1.0
        errors = st.current_errors
        s.error = ",".join(_NAMES.findall(str(errors))) if errors else ""

    def _error(self, exc: Exception, during: str) -> ArmError:
        f = self._f
        names = _NAMES.findall(str(exc))
        if f is not None and isinstance(exc, f.NetworkException):
            cause = "connection_lost"
        elif names:
            cause = "arm_error"
        else:
            cause = "arm_refused"
        return ArmError(
            f"the Franka at {self.host} failed to {during}: {exc}",
            cause=cause,
            reflex=",".join(names),
        )
