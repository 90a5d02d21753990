"""Theorem 5: variable structure control with known bounds, (50)–(54).

f = Wᵀ s (50)–(51), Θ_v = −F1 Θ̄ with F1 = diag(sgn f) (52)–(53), τ = W Θ_v + W0 + τ_l (54), (4).
"""

from __future__ import annotations

import numpy as np

from pinadapt.control import defaults
from pinadapt.control.gains import LinearGains
from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.direct import check_feedforward
from pinadapt.control.laws.robust_terms import bounds
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.control.smoothing import Switching
from pinadapt.model.parameters import Parameters

_NONE = AdaptiveState()  # no adaptive state: nothing to advance


class VSC(Controller):
    """Variable structure control (Theorem 5): no adaptation, switching on known bounds."""

    name = "vsc"
    section = "Thm 5"
    summary = (
        "variable structure control: theta_v = -sgn(W^T s) theta_bar with known bounds (50)-(54)"
    )
    signal_names = ("e", "de", "s", "tau", "theta_v")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        theta_bar: object = None,
        switching: Switching | None = None,
        feedforward: str = "passive",
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        law = defaults.LawDefaults(params, self.name, dt)
        self.theta_bar = bounds(law.fill("theta_bar", theta_bar), params.p)
        self.switching = law.switching() if switching is None else switching
        self._phi = self.switching.for_size(params.p)
        self._neg_bar = -self.theta_bar
        self.feedforward = check_feedforward(feedforward)
        super().__init__(params, gains, dt=dt, theta0=theta0)

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_v = np.zeros(self.p)
        self.state = AdaptiveState()

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        W, w0 = self._regressor(q, dq, self.feedforward)
        f = self.s.dot(W)  # (50)-(51): Wᵀ s
        self.theta_v = self._phi(f) * self._neg_bar  # (52)-(53): −F1 Θ̄
        tau = W.dot(self.theta_v) + w0 + self.linear_feedback()  # (54), (4)
        return tau, _NONE

    def options(self) -> dict:
        sw = self.switching
        return {
            **super().options(),
            "theta_bar": self.theta_bar.tolist(),
            "switching": sw.kind,
            "delta": np.asarray(sw.delta).tolist(),
            "feedforward": self.feedforward,
        }
