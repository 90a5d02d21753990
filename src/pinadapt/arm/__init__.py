"""The layer between a controller and an arm: the arm interface (:class:`~pinadapt.arm.Arm`), the loop
runner (:func:`~pinadapt.arm.run`: bumpless start, limits, deadline accounting, watchdog, safe stop), a live
reference another thread feeds (:class:`LiveReference`) and the Franka driver
(:class:`FrankaArm`, on pylibfranka). The simulated arm, a driver backed by the project's own
plant, is the simulation's: :class:`pinadapt.sim.arm.SimulatedArm`. This layer imports the
control core and the arm model, nothing of simulation, studies or the faces."""

from pinadapt.arm.franka import COLLISION_THRESHOLDS, FRANKA_LIMITS, FrankaArm
from pinadapt.arm.interface import Arm, ArmLimits, ArmState
from pinadapt.arm.live import LiveReference
from pinadapt.arm.runner import RUN_DEFAULTS, run

__all__ = [
    "COLLISION_THRESHOLDS",
    "FRANKA_LIMITS",
    "RUN_DEFAULTS",
    "Arm",
    "ArmLimits",
    "ArmState",
    "FrankaArm",
    "LiveReference",
    "run",
]
