"""The controller base: errors of §3.1, the linear feedback (10), and one sampled step.

Discretisation (documented once for every law): the controller is called every ``dt``; it
computes the torque from the state at the sample and advances its adaptive state over the
sample by forward Euler, x(k+1) = x(k) + dt·ẋ(k) (the laws with a prediction error take that
stiff term implicitly, see ``laws._predictors.implicit_rate``). First-order filters λ/(p+λ)
are advanced exactly over each sample (``laws._predictors``).
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import numpy as np
import pinocchio as pin

from .._validation import as_finite_scalar, as_vector
from ..errors import ControllerError, ShapeError
from ..gains import LinearGains
from ..parameters import Parameters

__all__ = ["Controller"]


def _diag_or_none(A: np.ndarray) -> np.ndarray | None:
    d = np.diag(A)
    return d.copy() if np.array_equal(A, np.diag(d)) else None


class Controller(abc.ABC):
    """One law of the paper: plain state plus :meth:`step`.

    Construct through :func:`pinadapt.make_controller`. Gains live in the constructor; the
    adaptive state (attributes ending in ``_``) lives in one place that :meth:`reset` clears.
    A controller never touches a simulator and owns its own Pinocchio data.

    Signals of the last step, for logging (see :meth:`signals`): ``e`` = q̃ = q ⊖ q_d,
    ``de`` = q̃̇, ``v`` = q̇_d − Λ q̃, ``dv`` = v̇, ``s`` = q̇ − v, ``tau`` and the law's own
    (``theta_hat``, ``theta_s``, ``e_fa`` …).
    """

    #: public name (the factory's key), paper section, one line of description
    name: ClassVar[str] = ""
    section: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    #: names of the signals :meth:`signals` returns
    signal_names: ClassVar[tuple[str, ...]] = ("e", "de", "s", "tau")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.params = params
        self.robot = params.robot
        self.nq, self.nv, self.p = params.nq, params.nv, params.p
        self.dt = as_finite_scalar(dt, "dt")
        if self.dt <= 0:
            raise ShapeError(f"dt must be positive, got {self.dt}")
        self.gains = gains
        if gains.P_ll.shape != (self.nv, self.nv):
            raise ShapeError(
                f"gains are {gains.P_ll.shape[0]}-dimensional, the robot has nv = {self.nv}"
            )
        self.theta0 = (
            params.theta() if theta0 is None else as_vector(theta0, self.p, "theta0").copy()
        )
        model = params.model
        self._model = model
        self._euclidean = model.nq == model.nv
        self._lam = _diag_or_none(gains.Lambda)
        self._k = _diag_or_none(gains.K)
        self._pcc = _diag_or_none(gains.P_cc)
        self.t = math.nan
        self.e = np.zeros(self.nv)
        self.de = np.zeros(self.nv)
        self.v = np.zeros(self.nv)
        self.dv = np.zeros(self.nv)
        self.s = np.zeros(self.nv)
        self.tau = np.zeros(self.nv)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, theta_hat: object | None = None) -> None:
        """Return to the initial adaptive state: Θ̂(0) = ``theta_hat`` (default Θ nominal),
        Θ_s(0) = 0, τ_c(0) = τ_0(0) = 0, filters restarted at the next step."""
        theta = self.theta0 if theta_hat is None else as_vector(theta_hat, self.p, "theta_hat")
        self.t = math.nan
        self.steps_ = 0
        self._reset_state(np.array(theta, dtype=float))

    @abc.abstractmethod
    def _reset_state(self, theta_hat: np.ndarray) -> None:
        """Set the law's adaptive state, and ``self._states``: the arrays that the rates
        returned by :meth:`_compute` advance, in the same order."""

    def _commit(self, tau: np.ndarray) -> None:  # noqa: B027 (an optional hook)
        """Keep what the step computed beyond the Euler rates (e.g. filter values)."""

    def signals(self) -> dict[str, np.ndarray]:
        """Copies of the signals of the last step (names in :attr:`signal_names`)."""
        return {k: np.array(getattr(self, k), dtype=float, copy=True) for k in self.signal_names}

    # ------------------------------------------------------------------ the step
    def _fast(self, x: object, size: int, name: str) -> np.ndarray:
        if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (size,):
            return x
        return as_vector(x, size, name)

    def step(
        self,
        t: float,
        q: object,
        dq: object,
        q_d: object,
        dq_d: object,
        ddq_d: object,
    ) -> np.ndarray:
        """Torque for the sample at time ``t`` [s]; advances the adaptive state by ``dt``.

        ``q``, ``q_d`` have size nq; ``dq``, ``dq_d``, ``ddq_d`` size nv. Returns τ (nv,), a
        fresh array. Inputs are checked; on a non-finite input or output nothing is advanced.
        """
        nq, nv = self.nq, self.nv
        q = self._fast(q, nq, "q")
        dq = self._fast(dq, nv, "dq")
        q_d = self._fast(q_d, nq, "q_d")
        dq_d = self._fast(dq_d, nv, "dq_d")
        ddq_d = self._fast(ddq_d, nv, "ddq_d")
        # errors of §3.1: q̃, v = q̇_d − Λ q̃, s = q̇ − v
        e = q - q_d if self._euclidean else pin.difference(self._model, q_d, q)
        de = dq - dq_d
        if self._lam is not None:
            v = dq_d - self._lam * e
            dv = ddq_d - self._lam * de
        else:
            v = dq_d - self.gains.Lambda @ e
            dv = ddq_d - self.gains.Lambda @ de
        s = dq - v
        self.e, self.de, self.v, self.dv, self.s = e, de, v, dv, s
        tau, rates = self._compute(q, dq, q_d, dq_d, ddq_d)
        # a non-finite input or state reaches τ, so one dot product checks it; the rates are
        # checked too every 64 steps (a rate can overflow while τ is still finite)
        if not math.isfinite(tau @ tau) or (
            self.steps_ % 64 == 0 and not self._rates_finite(rates)
        ):
            self._diagnose(t, q, dq, q_d, dq_d, ddq_d, tau)
        dt = self.dt
        for x, r in zip(self._states, rates, strict=True):
            x += dt * r
        self._commit(tau)
        self.t = float(t)
        self.steps_ += 1
        self.tau = tau
        return tau

    @staticmethod
    def _rates_finite(rates) -> bool:
        return all(np.isfinite(r).all() for r in rates)

    def _diagnose(self, t, q, dq, q_d, dq_d, ddq_d, tau) -> None:
        as_finite_scalar(t, "t")
        for x, n, name in (
            (q, self.nq, "q"),
            (dq, self.nv, "dq"),
            (q_d, self.nq, "q_d"),
            (dq_d, self.nv, "dq_d"),
            (ddq_d, self.nv, "ddq_d"),
        ):
            as_vector(x, n, name)  # raises NonFiniteError naming the input
        raise ControllerError(
            f"law {self.name!r} produced a non-finite torque or adaptive rate at t = {t}: "
            f"tau = {np.asarray(tau).tolist()}; the adaptive state was not advanced"
        )

    def _regressor(self, q: np.ndarray, dq: np.ndarray, form: str) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0) of the feed-forward with v̇ − μ s: passive (9) or non-passive (8)."""
        mu = self.gains.mu
        a = self.dv if mu == 0.0 else self.dv - mu * self.s
        if form == "passive":
            return self.params._passive(q, dq, self.v, a)
        return self.params._nonpassive(q, dq, self.s, a)

    def linear_feedback(self) -> np.ndarray:
        """τ_l = −(P_ll + P_cc Γ⁻¹ P_cc) s + P_cc q̃, eq. (10)."""
        if self._k is not None and self._pcc is not None:
            return self._pcc * self.e - self._k * self.s
        return self.gains.P_cc @ self.e - self.gains.K @ self.s

    @abc.abstractmethod
    def _compute(
        self, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Return τ and the rates of the arrays in ``self._states``."""

    def options(self) -> dict:
        """The options that made this controller (JSON-serialisable)."""
        return {
            "law": self.name,
            "dt": self.dt,
            "theta0": self.theta0.tolist(),
            **self.gains.to_dict(),
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, robot={self.robot.name!r}, p={self.p})"
