"""pinadapt: adaptive and robust adaptive control of robot manipulators, on Pinocchio."""

from .errors import (
    GainError,
    NonFiniteError,
    ParameterError,
    PinadaptError,
    RobotLoadError,
    ShapeError,
    UnknownNameError,
)
from .parameters import FRICTION_KINDS, Parameters
from .robot import (
    EXAMPLE_ROBOTS,
    PARAMETER_COLUMNS,
    Payload,
    Robot,
    load_robot,
    reference_payload,
)

__version__ = "0.1.0"

__all__ = [
    "EXAMPLE_ROBOTS",
    "FRICTION_KINDS",
    "PARAMETER_COLUMNS",
    "GainError",
    "NonFiniteError",
    "ParameterError",
    "Parameters",
    "Payload",
    "PinadaptError",
    "Robot",
    "RobotLoadError",
    "ShapeError",
    "UnknownNameError",
    "__version__",
    "load_robot",
    "reference_payload",
]
