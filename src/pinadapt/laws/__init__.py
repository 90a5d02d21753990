"""The paper's laws, one module per family, all on the :class:`Controller` base."""

from .base import Controller
from .baselines import PD, ComputedTorque
from .combined import Combined
from .composite import Composite
from .direct import Direct
from .indirect import Indirect
from .vsa import VSA
from .vsc import VSC

__all__ = [
    "PD",
    "VSA",
    "VSC",
    "Combined",
    "Composite",
    "ComputedTorque",
    "Controller",
    "Direct",
    "Indirect",
]
