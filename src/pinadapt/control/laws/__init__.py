"""The paper's laws, one module per family, all on the :class:`~pinadapt.Controller` base."""

from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.baselines import PD, ComputedTorque
from pinadapt.control.laws.combined import Combined
from pinadapt.control.laws.composite import Composite
from pinadapt.control.laws.direct import Direct
from pinadapt.control.laws.indirect import Indirect
from pinadapt.control.laws.vsa import VSA
from pinadapt.control.laws.vsc import VSC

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
