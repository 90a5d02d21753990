"""The paper's study (§6) as data, and its reproduction."""

from pinadapt.study.claims import Claim, evaluate_claims
from pinadapt.study.paper import EXTENSION, FIGURES, STUDY, RunSpec, run_spec
from pinadapt.study.runner import StudyResult, reproduce

__all__ = [
    "EXTENSION",
    "FIGURES",
    "STUDY",
    "Claim",
    "RunSpec",
    "StudyResult",
    "evaluate_claims",
    "reproduce",
    "run_spec",
]
