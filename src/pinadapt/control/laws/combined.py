"""§5 Combined direct + variable structure adaptive control, (69)–(76), and its robust form
§5.2, (80)–(81).

τ = W_c Θ̂_c + W_c0 + τ_l (69) with the non-passive regressor, Θ̂_c = Θ_d + Θ_v (70),
Θ_v = F2 Θ_s (72), F = W_cᵀ s (74), F2 = diag(f/(|f|+δ)) (75),
Θ̇_d = −K_d W_cᵀ s (71) — or the composite law of §3.3 — and
Θ̇_s = −Γ1 Θ_s − P_s F2 F (73), Algorithm 3; Fig. 6 iii) uses Algorithm 2 instead.
``robust=True`` adds τ_c s + τ_0 sgn(s), (80)–(81).

With a bounded ``adaptation`` (beyond the paper) Θ_d follows its rule, the estimate the torque
uses, Θ̂_c = Θ_d + t ⊙ F2 Θ_s, stays in the same set (t ∈ [0, 1] per body and per free
coordinate, as large as the set allows: :meth:`pinadapt.control.projection.ConvexSet.retract`, so the
switching term keeps its sign), and |Θ_s| is kept within the width of the set's bounds: a
bounded Θ_d with an unbounded switching gain would still diverge under (84).
"""

from __future__ import annotations

import numpy as np

from pinadapt.control import defaults
from pinadapt.control.adaptation import Adaptation
from pinadapt.control.gains import LinearGains, gain_matrix
from pinadapt.control.laws.base import Controller, diag_or_none
from pinadapt.control.laws.predictors import EnergyPredictor, implicit_increment
from pinadapt.control.laws.robust_terms import RobustTerms, bounds, diag_gain
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.control.smoothing import Switching
from pinadapt.errors import GainError, UnknownNameError, known_names_message
from pinadapt.model.parameters import Parameters

THETA_D_LAWS = ("direct", "composite")


class Combined(Controller):
    """Combined direct + VSA control (Theorem 8; Theorem 9 with ``robust=True``)."""

    name = "combined"
    section = "§5.1"
    summary = (
        "combined direct + VSA: theta_c = theta_d + F2 theta_s, non-passive regressor (69)-(76)"
    )
    signal_names = ("e", "de", "s", "tau", "theta_hat", "theta_d", "theta_v", "theta_s")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        K_d: object,
        P_s: object,
        Gamma_1: object = None,
        delta: object = None,
        switching: Switching | None = None,
        algorithm: int = 3,
        theta_bar: object | None = None,
        theta_d_law: str = "direct",
        lambda_f: float = defaults.FILTER_RATE,
        R: float = 1.0,
        robust: bool = False,
        c: float | None = None,
        c_0: float | None = None,
        delta_s: float = 0.01,
        robust_limit: bool | None = None,
        adaptation: Adaptation | str | None = None,
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.params = params
        p = params.p
        law = defaults.LawDefaults(params, self.name, dt)
        Gamma_1 = law.fill("Gamma_1", Gamma_1)
        theta_bar = law.fill("theta_bar", theta_bar)
        if algorithm not in (2, 3):
            raise GainError(f"the combined law uses VSA Algorithm 3 (or 2), got {algorithm!r}")
        if theta_d_law not in THETA_D_LAWS:
            raise UnknownNameError(known_names_message("theta_d law", theta_d_law, THETA_D_LAWS))
        self.algorithm = int(algorithm)
        self.theta_d_law = theta_d_law
        self.K_d = gain_matrix(K_d, p, "K_d")
        self.P_s = diag_gain(P_s, p, "P_s")
        self.Gamma_1 = diag_gain(Gamma_1, p, "Gamma_1", allow_zero=True)
        self.theta_bar = None if theta_bar is None else bounds(theta_bar, p)
        self.switching = law.switching(delta=delta) if switching is None else switching  # (75)
        self.predictor = (
            EnergyPredictor(params, lambda_f, dt) if theta_d_law == "composite" else None
        )
        self.R = float(R)
        self.robust = RobustTerms.make(c, c_0, self.switching, delta_s, gains) if robust else None
        if robust:
            self.name = "combined-robust"
            self.section = "§5.2"
        self._phi = self.switching.for_size(p)
        self.rule = self._make_rule(adaptation, self.K_d, dt)
        self._adapt = self.rule.increment
        self._retract = self.rule.retract
        self._bound_s = self.rule.bound_switching
        super().__init__(params, gains, dt=dt, theta0=theta0)
        limit = (
            defaults.robust_limit(params, self.rule.bounded)
            if robust_limit is None
            else bool(robust_limit)
        )
        if self.robust is not None and limit:
            self.robust.limit(self.robot, self.gains.K, self.dt)
        # dt folded into the gains of the Euler increments of (71) and (73)
        dt = self.dt
        kd = diag_or_none(self.K_d)
        self._K = self.K_d if kd is None else kd
        self._dK_d = -dt * self._K
        self._dG1 = -dt * self.Gamma_1
        self._dPs = -dt * self.P_s
        if self.theta_bar is not None:
            self._dG1_bar = self._dG1 * self.theta_bar

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_d_ = theta_hat
        self.theta_s_ = np.zeros(self.p)
        self.theta_v = np.zeros(self.p)
        self.theta_hat = theta_hat.copy()
        self.state = AdaptiveState(theta_d=self.theta_d_, theta_s=self.theta_s_)
        self._increments = AdaptiveState()
        if self.predictor is not None:
            self.predictor.reset()
        if self.robust is not None:
            self.robust.reset()
            self.state.robust = self.robust.gains_

    @property
    def theta_d(self) -> np.ndarray:
        return self.theta_d_

    @property
    def theta_s(self) -> np.ndarray:
        return self.theta_s_

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        s = self.s
        mu = self.gains.mu
        a = self.dv if mu == 0.0 else self.dv - mu * s
        W, w0 = self.params._nonpassive(q, dq, s, a)  # W_c, W_c0 of (69)
        F = s.dot(W)  # (74), (76): F = W_cᵀ s
        F2 = self._phi(F)  # (75)
        ts = self.theta_s_
        self.theta_v = F2 * ts  # (72)
        # (70); a bounded rule keeps the estimate the torque uses in its set too, scaling the
        # switching term down where it would leave it
        self.theta_hat = self._retract(self.theta_d_, self.theta_v)
        tau = W.dot(self.theta_hat) + w0 + self.linear_feedback()  # (69)
        if self.predictor is None:
            dK = self._dK_d  # (71): dt Θ̇_d = −dt K_d F
            inc_d = dK * F if dK.ndim == 1 else dK.dot(F)
        else:
            w_f, e_fa = self.predictor.error(q, dq, self.theta_d_)
            inc_d = implicit_increment(self.dt, self._K, F, w_f, self.R, e_fa)  # (45)
        inc_s = self._dPs * (F2 * F)  # (73): dt Θ̇_s = −dt P_s F2 F − dt Γ1 Θ_s
        inc_s += self._dG1 * ts
        if self.algorithm == 2:
            inc_s += self._dG1_bar  # Algorithm 2: −dt Γ1 (Θ_s + Θ̄)
        inc_d = self._adapt(self.theta_d_, inc_d)  # the adaptation rule
        inc_s = self._bound_s(ts, inc_s)  # |Θ_s| within the set's width (bounded rules only)
        out = self._increments  # one object a step fills (the base class adds it at once)
        out.theta_d, out.theta_s = inc_d, inc_s
        if self.robust is None:
            return tau, out
        tau_r, out.robust = self.robust.torque(s, self.dt)  # (80)-(81)
        return tau + tau_r, out

    def _estimate_theta(self) -> np.ndarray:
        return self.theta_d_

    def _commit(self, tau: np.ndarray) -> None:
        if self.predictor is not None:
            self.predictor.commit(tau)

    def options(self) -> dict:
        sw = self.switching
        out = {
            **super().options(),
            "K_d": self.K_d.tolist(),
            "P_s": self.P_s.tolist(),
            "Gamma_1": self.Gamma_1.tolist(),
            "delta": np.asarray(sw.delta).tolist(),
            "switching": sw.kind,
            "algorithm": self.algorithm,
            "theta_bar": None if self.theta_bar is None else self.theta_bar.tolist(),
            "theta_d_law": self.theta_d_law,
            "robust": self.robust is not None,
        }
        if self.robust is not None:
            out.update(self.robust.options())
        return out
