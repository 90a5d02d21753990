"""pinadapt: adaptive and robust adaptive control of robot manipulators, on Pinocchio."""

from . import physical, results
from .errors import (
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
from .factory import LAWS, default_options, list_laws, make_controller
from .gains import LinearGains
from .laws import Controller
from .parameters import FRICTION_KINDS, Parameters
from .preset import PAPER, PaperPreset
from .robot import (
    EXAMPLE_ROBOTS,
    PARAMETER_COLUMNS,
    Payload,
    Robot,
    load_robot,
    reference_payload,
)
from .smoothing import Switching

__version__ = "0.1.0"

__all__ = [
    "EXAMPLE_ROBOTS",
    "FRICTION_KINDS",
    "LAWS",
    "PAPER",
    "PARAMETER_COLUMNS",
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
    "physical",
    "reference_payload",
    "results",
]
