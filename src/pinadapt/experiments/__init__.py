"""The paper's study (§6) as data, and its reproduction."""

from .claims import Claim, evaluate_claims
from .paper import EXTENSION, FIGURES, STUDY, RunSpec, run_spec
from .runner import StudyResult, reproduce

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
