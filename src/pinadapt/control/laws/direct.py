"""§3.1 Direct adaptive control: τ = W Θ̂ + W0 + τ_l (14), (10); Θ̂̇ = −K_d Wᵀ s (17)."""

from __future__ import annotations

import numpy as np

from pinadapt.control.adaptation import Adaptation
from pinadapt.control.gains import LinearGains, gain_matrix
from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.model.parameters import Parameters

FEEDFORWARDS = ("passive", "nonpassive")


def check_feedforward(form: str) -> str:
    from pinadapt.errors import UnknownNameError, known_names_message

    if form not in FEEDFORWARDS:
        raise UnknownNameError(known_names_message("feedforward", form, FEEDFORWARDS))
    return form


class Direct(Controller):
    """Direct adaptive control, Theorem 2.

    ``feedforward="passive"`` uses (9)/(14), W Θ = D(v̇ − μs) + C v + G; ``"nonpassive"`` uses
    (8), W Θ = D(v̇ − μs) − ½ Ḋ s + C q̇ + G, the form of the §6 study (82).
    """

    name = "direct"
    section = "§3.1"
    summary = "direct adaptive: tau = W theta_hat + W0 + tau_l, theta_hat' = -K_d W^T s (14), (17)"
    signal_names = ("e", "de", "s", "tau", "theta_hat")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        K_d: object,
        feedforward: str = "passive",
        adaptation: Adaptation | str | None = None,
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.params = params
        self.K_d = gain_matrix(K_d, params.p, "K_d")
        self.feedforward = check_feedforward(feedforward)
        self.rule = self._make_rule(adaptation, self.K_d, dt)
        self._adapt = self.rule.increment
        super().__init__(params, gains, dt=dt, theta0=theta0)
        self._dK = -self.dt * self.K_d  # −dt K_d of the Euler increment of (17)

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_hat_ = theta_hat
        self.state = AdaptiveState(theta_hat=theta_hat)
        self._increments = AdaptiveState()

    @property
    def theta_hat(self) -> np.ndarray:
        return self.theta_hat_

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        W, w0 = self._regressor(q, dq, self.feedforward)
        tau = W.dot(self.theta_hat_) + w0 + self.linear_feedback()  # (4), (14), (10)
        inc = self._dK.dot(self.s.dot(W))  # (17): dt Θ̂̇ = −dt K_d Wᵀ s
        out = self._increments  # one object a step fills (the base class adds it at once)
        out.theta_hat = self._adapt(self.theta_hat_, inc)  # the adaptation rule
        return tau, out

    def options(self) -> dict:
        return {**super().options(), "K_d": self.K_d.tolist(), "feedforward": self.feedforward}
