"""Simulation: the plant's engines (:mod:`.engines`), sampled-data simulation
(:mod:`.simulation`), what a run meets (:mod:`.scenarios`), reference trajectories
(:mod:`.reference`) and the realistic effects of a real arm (:mod:`.realism`).

The names users reach for are here: ``from pinadapt.sim import simulate, paper_scenario``.
"""

from pinadapt.sim.scenarios import (
    SCENARIOS,
    DisturbancePhase,
    PayloadEvent,
    Scenario,
    default_pickup,
    default_reference,
    paper_disturbances,
    paper_scenario,
)
from pinadapt.sim.simulation import simulate

__all__ = [
    "SCENARIOS",
    "DisturbancePhase",
    "PayloadEvent",
    "Scenario",
    "default_pickup",
    "default_reference",
    "paper_disturbances",
    "paper_scenario",
    "simulate",
]
