"""pinadapt: adaptive and robust adaptive control of robot manipulators, on Pinocchio."""

from pinadapt import results
from pinadapt.control.factory import LAWS, default_options, list_laws, make_controller
from pinadapt.control.gains import LinearGains
from pinadapt.control.laws import Controller
from pinadapt.control.preset import PAPER, PaperPreset
from pinadapt.control.smoothing import Switching
from pinadapt.control.threads import one_blas_thread
from pinadapt.errors import (
    ArmError,
    AssumptionWarning,
    BoundWarning,
    ControllerError,
    GainError,
    LogError,
    NonFiniteError,
    ParameterError,
    PinadaptError,
    ResultError,
    RobotLoadError,
    ShapeError,
    UnknownNameError,
)
from pinadapt.model import physical
from pinadapt.model.loading import EXAMPLE_ROBOTS, load_robot, reference_payload
from pinadapt.model.parameters import FRICTION_KINDS, Parameters
from pinadapt.model.robot import PARAMETER_COLUMNS, Payload, Robot

__version__ = "0.1.0"

__all__ = [
    "EXAMPLE_ROBOTS",
    "FRICTION_KINDS",
    "LAWS",
    "PAPER",
    "PARAMETER_COLUMNS",
    "ArmError",
    "AssumptionWarning",
    "BoundWarning",
    "Controller",
    "ControllerError",
    "GainError",
    "LinearGains",
    "LogError",
    "NonFiniteError",
    "PaperPreset",
    "ParameterError",
    "Parameters",
    "Payload",
    "PinadaptError",
    "ResultError",
    "Robot",
    "RobotLoadError",
    "ShapeError",
    "Switching",
    "UnknownNameError",
    "__version__",
    "default_options",
    "list_laws",
    "load_robot",
    "make_controller",
    "one_blas_thread",
    "physical",
    "reference_payload",
    "results",
]
