"""Non-adaptive baselines with the same interface: PD and computed torque (nominal model)."""

from __future__ import annotations

import numpy as np

from pinadapt.control.gains import LinearGains, gain_matrix
from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.model.parameters import Parameters

_NONE = AdaptiveState()  # no adaptive state: nothing to advance


class PD(Controller):
    """τ = τ_l + Ĝ(q): the linear feedback (10) with gravity compensation by the nominal model."""

    name = "pd"
    section = "baseline"
    summary = "PD (the linear feedback (10)) with nominal gravity compensation; not adaptive"
    _dv_unused = True

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_hat = theta_hat
        self._zero = np.zeros(self.nv)
        self.state = AdaptiveState()

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        Y, y0 = self.params._plain(q, self._zero, self._zero)  # G(q) regressor
        return Y.dot(self.theta_hat) + y0 + self.linear_feedback(), _NONE


class ComputedTorque(Controller):
    """τ = D̂ (q̈_d − K_v q̃̇ − K_p q̃) + Ĉ q̇ + Ĝ with the nominal (no-payload) parameters."""

    name = "computed-torque"
    section = "baseline"
    summary = "computed torque with the nominal model; not adaptive"

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        K_v: object,
        K_p: object,
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.K_v = gain_matrix(K_v, params.nv, "K_v")
        self.K_p = gain_matrix(K_p, params.nv, "K_p")
        super().__init__(params, gains, dt=dt, theta0=theta0)

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_hat = theta_hat
        self.state = AdaptiveState()

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        a = ddq_d - self.K_v.dot(self.de) - self.K_p.dot(self.e)
        Y, y0 = self.params._plain(q, dq, a)
        return Y.dot(self.theta_hat) + y0, _NONE

    def options(self) -> dict:
        return {**super().options(), "K_v": self.K_v.tolist(), "K_p": self.K_p.tolist()}
