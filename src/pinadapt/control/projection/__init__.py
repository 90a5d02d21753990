"""The projection onto the bounded, physically consistent set: the set and its projection
(:mod:`.convex`), the face solves (:mod:`.faces`), the conic fallback (:mod:`.conic`) and the
work a step may spend on them (:mod:`.work`)."""

from pinadapt.control.projection.convex import ConvexSet
from pinadapt.control.projection.work import (
    CONIC_MAX_ITER,
    CONIC_MIN_ITER,
    COST,
    FACE_SHARE,
    POLISH_SHARE,
    ProjectionStats,
    Work,
)

__all__ = [
    "CONIC_MAX_ITER",
    "CONIC_MIN_ITER",
    "COST",
    "FACE_SHARE",
    "POLISH_SHARE",
    "ConvexSet",
    "ProjectionStats",
    "Work",
]
