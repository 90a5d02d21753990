"""A law's adaptive state as one object, and the signals a step writes before it can fail.

A step computes τ and the increments dt·ẋ of the adaptive state as an :class:`AdaptiveState`
of the same fields; only when the step succeeded does :meth:`AdaptiveState.advance` add them
(in place, by name). A step that raises advances nothing, and :class:`Signals` puts back the
last step's signals as they were.
"""

from __future__ import annotations

import dataclasses
import operator

import numpy as np

from pinadapt.errors import ControllerError

__all__ = ["AdaptiveState", "Signals"]


@dataclasses.dataclass(slots=True)
class AdaptiveState:
    """Every adaptive state of the paper's laws; a law fills the fields it has.

    ``theta_hat`` Θ̂ (direct, composite, indirect); ``theta_d`` Θ_d and ``theta_s`` Θ_s (the
    combined laws; Θ_s alone for VSA); ``S`` the information matrix P⁻¹ of the least-squares
    estimator; ``robust`` the robust terms' gains [τ_c, τ_0] (62)–(63), (80)–(81).
    """

    theta_hat: np.ndarray | None = None
    theta_d: np.ndarray | None = None
    theta_s: np.ndarray | None = None
    S: np.ndarray | None = None
    robust: np.ndarray | None = None

    def names(self) -> tuple[str, ...]:
        """The fields this state has."""
        return tuple(f.name for f in dataclasses.fields(self) if getattr(self, f.name) is not None)

    def advance(self, increments: AdaptiveState, names: tuple[str, ...]) -> None:
        """Add ``increments`` to the fields ``names`` (this state's :meth:`names`), in place:
        the arrays a law reads stay the same objects."""
        for name in names:
            dx = getattr(increments, name)
            if dx is None:
                raise ControllerError(f"the step returned no increment of the state {name!r}")
            x = getattr(self, name)
            x += dx


class Signals:
    """The signals a step overwrites before it is known to succeed: the law's ``names`` and its
    predictor's (the last prediction error), taken as one object and put back as one."""

    __slots__ = ("_names", "_pnames", "take")

    def __init__(self, names: tuple[str, ...], predictor_names: tuple[str, ...] = ()) -> None:
        self._names = names
        self._pnames = predictor_names
        get = _getter(names)
        if predictor_names:
            pget = _getter(predictor_names)
            self.take = lambda ctrl: (get(ctrl), pget(ctrl.predictor))
        else:
            self.take = get  # one C call on the hot path

    def restore(self, ctrl, taken: tuple) -> None:
        """Put back what :attr:`take` (a function of the controller) took."""
        values, pred = taken if self._pnames else (taken, None)
        for name, value in zip(self._names, values, strict=True):
            setattr(ctrl, name, value)
        if pred is not None:
            for name, value in zip(self._pnames, pred, strict=True):
                setattr(ctrl.predictor, name, value)


def _getter(names: tuple[str, ...]):
    """A tuple of the attributes ``names`` of an object (attrgetter returns a bare value for one)."""
    get = operator.attrgetter(*names)
    return get if len(names) > 1 else (lambda obj: (get(obj),))
