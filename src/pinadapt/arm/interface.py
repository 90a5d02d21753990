"""What the loop runner needs of an arm, and nothing of how the arm is reached.

An :class:`Arm` is a driver: it connects, reads the arm's state once per control period
(blocking until the arm sends it), writes one torque per period, and stops. It says what its
period is, whether the arm adds the weight of its own links to every command (a Franka's FCI
does; the runner then takes that weight off what the law commands), and its limits
(:class:`ArmLimits`). Everything else, the reference, the ramp, the limits' enforcement, the
watchdog and the record, is the runner's (:func:`pinadapt.arm.run`), so that one runner drives
every arm.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np

from pinadapt.errors import ParameterError
from pinadapt.model.robot import Robot
from pinadapt.validation import as_vector

__all__ = ["Arm", "ArmLimits", "ArmState"]


@dataclass(frozen=True)
class ArmLimits:
    """An arm's limits, per joint: ``effort`` [N·m] the largest torque it accepts as a command
    (for an arm that adds its own weight: the command without that weight), ``torque_rate``
    [N·m/s] the largest change of the command per second, ``velocity`` [rad/s] the joint
    speeds past which the arm stops itself.

    An arm whose velocity limit closes near the joints' position limits (a Franka's does:
    it lets a joint reach its position limit only at the speed it can still stop from) gives
    ``position`` (lower, upper) [rad], ``velocity_offset`` [rad/s] and ``deceleration``
    [rad/s²]; :meth:`velocity_bounds` is then its envelope."""

    effort: np.ndarray
    torque_rate: np.ndarray
    velocity: np.ndarray
    position: tuple | None = None
    velocity_offset: np.ndarray | None = None
    deceleration: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.size(self.effort)
        for name in ("effort", "torque_rate", "velocity"):
            value = as_vector(getattr(self, name), n, f"arm limit {name}")
            if not (value > 0.0).all():
                raise ParameterError(
                    f"arm limit {name} must be positive on every joint, got {value.tolist()}"
                )
            object.__setattr__(self, name, value.copy())
        parts = (self.position, self.velocity_offset, self.deceleration)
        if any(x is not None for x in parts):
            if any(x is None for x in parts):
                raise ParameterError(
                    "a position-based velocity limit takes position, velocity_offset and "
                    "deceleration together"
                )
            lo = as_vector(self.position[0], n, "position lower limit")
            hi = as_vector(self.position[1], n, "position upper limit")
            off = as_vector(self.velocity_offset, n, "velocity_offset")
            dec = as_vector(self.deceleration, n, "deceleration")
            if not ((hi > lo).all() and (off >= 0).all() and (dec > 0).all()):
                raise ParameterError(
                    "position-based velocity limits need lower < upper, velocity_offset >= 0 and "
                    f"deceleration > 0, got {lo.tolist()}, {hi.tolist()}, {off.tolist()}, "
                    f"{dec.tolist()}"
                )
            object.__setattr__(self, "position", (lo.copy(), hi.copy()))
            object.__setattr__(self, "velocity_offset", off.copy())
            object.__setattr__(self, "deceleration", dec.copy())

    def velocity_bounds(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """The joint velocities the arm allows at ``q`` [rad/s], into ``lo`` and ``hi``:
        ±``velocity``, or the position-based envelope ``min(v, max(0, −offset +
        √(2 d (q_max − q))))`` above and its mirror below."""
        v = self.velocity
        if self.deceleration is None:
            np.negative(v, out=lo)
            hi[:] = v
            return
        q_lo, q_hi = self.position
        two_d = 2.0 * self.deceleration
        np.subtract(q_hi, q, out=hi)
        np.maximum(hi, 0.0, out=hi)
        np.multiply(hi, two_d, out=hi)
        np.sqrt(hi, out=hi)
        np.subtract(hi, self.velocity_offset, out=hi)
        np.clip(hi, 0.0, v, out=hi)
        np.subtract(q, q_lo, out=lo)
        np.maximum(lo, 0.0, out=lo)
        np.multiply(lo, two_d, out=lo)
        np.sqrt(lo, out=lo)
        np.subtract(lo, self.velocity_offset, out=lo)
        np.clip(lo, 0.0, v, out=lo)
        np.negative(lo, out=lo)

    @classmethod
    def from_robot(
        cls,
        robot: Robot,
        *,
        torque_rate: object = math.inf,
        effort: object = None,
        velocity: object = None,
    ) -> ArmLimits:
        """The URDF's effort and velocity limits (each overridable: one value or one per
        joint) and a torque-rate limit (default none)."""

        def per_joint(value, default, name):
            if value is None:
                return np.asarray(default, dtype=float)
            if np.ndim(value) == 0:
                return np.full(robot.nv, float(value))  # type: ignore[arg-type]
            return as_vector(value, robot.nv, name)

        return cls(
            per_joint(effort, robot.effort_limit, "effort"),
            per_joint(torque_rate, np.full(robot.nv, math.inf), "torque_rate"),
            per_joint(velocity, robot.velocity_limit, "velocity"),
        )

    def to_dict(self) -> dict:
        out = {k: getattr(self, k).tolist() for k in ("effort", "torque_rate", "velocity")}
        if self.deceleration is not None:
            out["position"] = [x.tolist() for x in self.position]
            out["velocity_offset"] = self.velocity_offset.tolist()
            out["deceleration"] = self.deceleration.tolist()
        return out


class ArmState:
    """One cycle's reading, filled in place by :meth:`Arm.read` (no allocation per cycle):
    ``t`` [s] the arm's clock, ``q``, ``dq`` the joints' positions and velocities, ``tau``
    [N·m] the torque the joints measure, ``success_rate`` the share of the recent commands the
    arm received in time (1.0 for an arm that does not say), ``error`` the arm's error state
    ('' when none)."""

    __slots__ = ("dq", "error", "q", "success_rate", "t", "tau")

    def __init__(self, nq: int, nv: int) -> None:
        self.t = 0.0
        self.q = np.zeros(nq)
        self.dq = np.zeros(nv)
        self.tau = np.zeros(nv)
        self.success_rate = 1.0
        self.error = ""


class Arm(abc.ABC):
    """A driver of one arm. Subclasses set ``name``, ``period`` [s], ``adds_gravity``
    (whether the arm adds its own links' weight to every command), ``limits`` and ``state`` (an
    :class:`ArmState`) and implement the methods below. Every method raises
    :class:`~pinadapt.errors.ArmError` (and nothing else) when the arm refuses or is gone."""

    name: str = "arm"
    period: float = 1e-3
    adds_gravity: bool = False
    limits: ArmLimits
    state: ArmState

    @abc.abstractmethod
    def connect(self) -> ArmState:
        """Connect and read the arm's state once, commanding nothing."""

    @abc.abstractmethod
    def start(self) -> None:
        """Start torque control: from now on the arm expects a torque every period."""

    @abc.abstractmethod
    def read(self) -> ArmState:
        """Wait for the arm's next state and return it (the same object every cycle)."""

    @abc.abstractmethod
    def write(self, tau: np.ndarray, last: bool = False) -> None:
        """Send this cycle's torque [N·m] (without the weight the arm adds itself); ``last``
        ends the motion with it, after which the arm holds itself."""

    @abc.abstractmethod
    def stop(self) -> None:
        """End any motion and disconnect. Idempotent, and it never raises: it is called on
        every way out of a run."""

    def gravity(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The torque the arm adds to every command at ``q`` (its links' weight), into
        ``out``; zeros for an arm that adds none."""
        out[:] = 0.0
        return out

    def describe(self) -> dict:
        """What the run's record says of the arm."""
        return {
            "arm": self.name,
            "period": self.period,
            "adds_gravity": self.adds_gravity,
            "limits": self.limits.to_dict(),
        }
