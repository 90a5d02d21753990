"""Switching functions of §4.4: the signum and its continuous approximations.

Each maps an array element-wise to [−1, 1]:

=============  ==============================  =======================================
name           φ(x)                            paper
=============  ==============================  =======================================
``sgn``        sgn(x)                          (53), (57), (62)
``sat``        sat(x/δ): x/δ inside |x| < δ    §4.4, boundary layer of thickness δ
``frac``       x / (|x| + δ)                   §4.4 and (75)
``exp``        x / (|x| + δ e^{−α|x|})         §4.4, the continuous law of ref. 16
=============  ==============================  =======================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pinadapt.errors import GainError, UnknownNameError, known_names_message

__all__ = ["SMOOTHING_KINDS", "Switching"]

SMOOTHING_KINDS = ("sgn", "sat", "frac", "exp")


@dataclass(frozen=True)
class Switching:
    """A switching function φ with its boundary-layer width ``delta`` (> 0) and ``alpha``."""

    kind: str = "frac"
    delta: float | np.ndarray = 1e-3
    alpha: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SMOOTHING_KINDS:
            raise UnknownNameError(
                known_names_message("switching function", self.kind, SMOOTHING_KINDS)
            )
        try:
            delta = np.asarray(self.delta, dtype=float)
        except (TypeError, ValueError):
            raise GainError(
                f"delta must be a positive number or vector, got {self.delta!r}"
            ) from None
        if self.kind != "sgn" and (not np.all(np.isfinite(delta)) or np.any(delta <= 0)):
            raise GainError(
                f"delta must be positive for the {self.kind!r} switching, got {self.delta}"
            )
        if self.kind == "exp" and not (np.isfinite(self.alpha) and self.alpha > 0):
            raise GainError(f"alpha must be positive, got {self.alpha}")
        object.__setattr__(self, "delta", delta if delta.ndim else float(delta))
        object.__setattr__(self, "_fn", _make(self.kind, delta, float(self.alpha)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._fn(x)  # type: ignore[attr-defined]

    def for_size(self, n: int, name: str = "delta") -> Callable[[np.ndarray], np.ndarray]:
        """φ for vectors of size ``n``, with δ expanded to ``n`` elements once.

        The laws call this at construction: on vectors this short a scalar operand costs more
        per call than an array one, and a δ of the wrong size fails here rather than in a step.
        """
        delta = np.asarray(self.delta, dtype=float)
        if delta.ndim and delta.shape != (n,):
            raise GainError(f"{name} must be a scalar or have {n} elements, got {delta.shape}")
        return _make(self.kind, np.full(n, delta) if not delta.ndim else delta.copy(), self.alpha)


def _make(kind: str, delta: np.ndarray, alpha: float) -> Callable[[np.ndarray], np.ndarray]:
    if kind == "sgn":
        return np.sign
    if kind == "sat":
        inv = 1.0 / delta
        return lambda x: np.clip(x * inv, -1.0, 1.0)
    if kind == "frac":
        return lambda x: x / (np.abs(x) + delta)
    return lambda x: x / (np.abs(x) + delta * np.exp(-alpha * np.abs(x)))
