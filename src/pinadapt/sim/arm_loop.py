"""What an arm's command loop does to the torque between the controller and the plant, in a
simulation (the bench's ``arm`` effect, beyond the paper): the loop of
:func:`pinadapt.arm.run` on an arm that compensates its own weight, as a Franka's FCI does.

Each sample, the command (the torque less the arm's own weight, at the measured posture) has
its change limited to ``torque_rate`` · dt, as the runner limits it before it writes; a seeded
share ``lost_share`` of the commands never reaches the arm, which then holds the one before (a
lost cycle). The controller is told what was sent (:meth:`Controller.applied
<pinadapt.Controller.applied>`), as the runner tells it; a lost cycle is not told,
since the runner cannot know which cycles the arm missed.
"""

from __future__ import annotations

import math

import numpy as np

from pinadapt.errors import ParameterError
from pinadapt.model.robot import Robot
from pinadapt.sim.scenarios import Scenario

__all__ = ["ArmLoop"]


class ArmLoop:
    """The loop of one run: ``active`` when the scenario names a torque-rate limit or lost
    cycles. ``robot``: the arm without its payload (whose weight the arm compensates)."""

    def __init__(self, robot: Robot, scenario: Scenario, dt: float) -> None:
        rate, lost = float(scenario.torque_rate), float(scenario.lost_share)
        if not (math.isfinite(rate) and rate >= 0.0):
            raise ParameterError(f"torque_rate must be >= 0 N·m/s (0: none), got {rate!r}")
        if not (math.isfinite(lost) and 0.0 <= lost < 1.0):
            raise ParameterError(f"lost_share must be in [0, 1), got {lost!r}")
        self.active = rate > 0.0 or lost > 0.0
        self.robot = robot
        self.dmax = rate * float(dt) if rate > 0.0 else math.inf
        self.lost_share = lost
        # a stream of its own: the other effects' draws (noise) do not move with it
        self.rng = np.random.default_rng([int(scenario.seed), 0x4C05])
        self.sent = np.zeros(robot.nv)  # the last command sent (the arm's hold before the first)
        self.held = np.zeros(robot.nv)  # the command the arm applies
        self.lost_cycles = 0
        self.limited = 0

    def apply(self, q: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the torque sent, in the controller's convention; the torque the plant gets) for
        the controller's ``tau`` at the measured posture ``q``."""
        g = self.robot.G(q)
        cmd = tau - g
        lo, hi = self.sent - self.dmax, self.sent + self.dmax
        if (cmd < lo).any() or (cmd > hi).any():
            np.clip(cmd, lo, hi, out=cmd)
            self.limited += 1
        self.sent = cmd
        if self.lost_share and self.rng.random() < self.lost_share:
            self.lost_cycles += 1  # the arm holds what it applied before
        else:
            self.held = cmd
        return cmd + g, self.held + g
