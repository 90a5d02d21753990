"""Input normalisation at the public boundary: every shape error reads the same."""

from __future__ import annotations

import math

import numpy as np

from pinadapt.errors import NonFiniteError, ShapeError


def _floats(x: object, name: str) -> np.ndarray:
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError(f"{name} must be an array of real numbers, got {x!r}") from None


def as_vector(x: object, size: int, name: str) -> np.ndarray:
    """Return ``x`` as a float64 vector of length ``size``, or raise a clear error.

    A scalar is not broadcast: a wrong size is almost always a bug in the caller.
    """
    a = _floats(x, name)
    if a.shape != (size,):
        raise ShapeError(f"{name} has the wrong shape: expected ({size},), got {a.shape}")
    # a plain float sum is finite for every finite vector except those whose sum overflows,
    # which the exact test then lets through (a third of the cost of np.isfinite on 7 values)
    if not math.isfinite(sum(a.tolist())) and not np.isfinite(a).all():
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise NonFiniteError(f"{name} contains a non-finite value at index {bad}: {float(a[bad])}")
    return a


def as_matrix(x: object, shape: tuple[int, int], name: str) -> np.ndarray:
    """Return ``x`` as a float64 matrix of the given shape, or raise a clear error."""
    a = _floats(x, name)
    if a.shape != shape:
        raise ShapeError(f"{name} has the wrong shape: expected {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise NonFiniteError(f"{name} contains NaN or infinity")
    return a


def as_finite_scalar(x: object, name: str) -> float:
    """Return ``x`` as a finite float."""
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ShapeError(f"{name} must be a real number, got {x!r}") from None
    if not np.isfinite(v):
        raise NonFiniteError(f"{name} must be finite, got {v!r}")
    return v
