"""§3.3 Combined direct + indirect (composite) adaptive control, (37)–(45).

τ = W Θ̂ + W0 + τ_l (37); Θ̂̇ = −K_d [Wᵀ s + w_fᵀ R e_fa] (45) with the energy-based scalar
prediction error e_fa of (41)–(44) or, as an option, the vector one e_f of (23)–(24).
"""

from __future__ import annotations

import numpy as np

from pinadapt.control import defaults
from pinadapt.control.adaptation import Adaptation
from pinadapt.control.gains import LinearGains, gain_matrix
from pinadapt.control.laws.base import Controller, diag_or_none
from pinadapt.control.laws.direct import check_feedforward
from pinadapt.control.laws.predictors import (
    EnergyPredictor,
    TorquePredictor,
    implicit_increment,
    implicit_increment_vector,
)
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.errors import UnknownNameError, known_names_message
from pinadapt.model.parameters import Parameters

PREDICTIONS = ("energy", "vector")


class Composite(Controller):
    """Composite adaptive control, Theorem 4 (gradient form P = K_d)."""

    name = "composite"
    section = "§3.3"
    summary = (
        "combined direct + indirect: theta_hat' = -K_d [W^T s + w_f^T R e_fa], energy-based "
        "prediction error (37)-(45)"
    )
    signal_names = ("e", "de", "s", "tau", "theta_hat", "e_fa")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        K_d: object,
        lambda_f: float = defaults.FILTER_RATE,
        R: object = None,
        prediction: str = "energy",
        feedforward: str = "passive",
        adaptation: Adaptation | str | None = None,
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.params = params
        R = defaults.LawDefaults(params, self.name, dt).fill("R", R)
        if prediction not in PREDICTIONS:
            raise UnknownNameError(known_names_message("prediction", prediction, PREDICTIONS))
        self.prediction = prediction
        self.K_d = gain_matrix(K_d, params.p, "K_d")
        self.feedforward = check_feedforward(feedforward)
        if prediction == "energy":
            self.R = gain_matrix(R, 1, "R")[0, 0]
            self.predictor: EnergyPredictor | TorquePredictor = EnergyPredictor(
                params, lambda_f, dt
            )
        else:
            self.R = gain_matrix(R, params.nv, "R")
            self.predictor = TorquePredictor(params, lambda_f, dt)
        self.lambda_f = self.predictor.lam
        kd = diag_or_none(self.K_d)
        self._K = self.K_d if kd is None else kd  # the gain of (45)
        self._S = np.linalg.inv(self.K_d)  # its information matrix, for the vector form
        self._S = 0.5 * (self._S + self._S.T)
        self.rule = self._make_rule(adaptation, self.K_d, dt)
        self._adapt = self.rule.increment
        super().__init__(params, gains, dt=dt, theta0=theta0)

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_hat_ = theta_hat
        self.predictor.reset()
        self.state = AdaptiveState(theta_hat=self.theta_hat_)
        self._increments = AdaptiveState()

    @property
    def theta_hat(self) -> np.ndarray:
        return self.theta_hat_

    @property
    def e_fa(self) -> np.ndarray:
        """The prediction error: scalar e_fa (energy) or vector e_f."""
        pr = self.predictor
        return np.atleast_1d(pr.e_fa if isinstance(pr, EnergyPredictor) else pr.e_f)

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        th = self.theta_hat_
        W, w0 = self._regressor(q, dq, self.feedforward)
        tau = W.dot(th) + w0 + self.linear_feedback()  # (37)
        g = self.s.dot(W)  # Wᵀ s
        if isinstance(self.predictor, EnergyPredictor):
            w_f, e_fa = self.predictor.error(q, dq, th)  # (42)-(43)
            inc = implicit_increment(self.dt, self._K, g, w_f, self.R, e_fa)  # (45)
        else:
            W_f, e_f = self.predictor.error(q, dq, th)  # (20)-(23)
            inc = implicit_increment_vector(self.dt, self._S, g, W_f, self.R, e_f)  # (45), (24)
        out = self._increments  # one object a step fills (the base class adds it at once)
        out.theta_hat = self._adapt(th, inc)  # the adaptation rule
        return tau, out

    def _commit(self, tau: np.ndarray) -> None:
        self.predictor.commit(tau)

    def options(self) -> dict:
        R = self.R.tolist() if isinstance(self.R, np.ndarray) else self.R
        return {
            **super().options(),
            "K_d": self.K_d.tolist(),
            "lambda_f": self.lambda_f,
            "R": R,
            "prediction": self.prediction,
            "feedforward": self.feedforward,
        }
