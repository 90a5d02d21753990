"""§4.2 Variable structure adaptive control, Algorithms 1–3, with the robust terms of §4.3.

τ = W_v Θ_v + W_v0 + τ_l (55); f = W_vᵀ s; Θ_v = F1 Θ_s, F1 = diag(φ(f)) (56)–(57), φ the
switching function (sgn or a §4.4 approximation; F1 F becomes φ(f) ⊙ f). The bounds adapt:

- Algorithm 1: Θ̇_s = −P_s F1 F;
- Algorithm 2: Θ̇_s = −Γ1 (Θ_s + Θ̄) − P_s F1 F (pulls Θ_s towards −Θ̄; needs the bounds Θ̄);
- Algorithm 3: Θ̇_s = −Γ1 Θ_s − P_s F1 F (σ-modification: leaks towards 0).

Θ_s starts at 0 and stays ≤ 0 under Algorithm 1, so Θ_v = −|Θ_s| φ(f), a switching gain that
grows with the tracking error. With ``robust=True`` τ gains τ_c s + τ_0 sgn(s) of (62)–(63).

Beyond the paper, ``theta_s_max`` keeps |Θ_s| within a bound (each update clipped to it).
Algorithm 1 has no leakage: on an arm, where friction and the sampled loop keep s from
reaching 0, its switching gains grow for as long as it runs, and with them the chattering the
smoothed switch makes, until the arm moves faster than it allows. Its default off the paper's
setup is Θ̄ (:func:`~pinadapt.control.defaults.switching_bounds`), the bounds Algorithm 2
pulls towards; on the paper's setup, and for Algorithms 2 and 3, none.
"""

from __future__ import annotations

import numpy as np

from pinadapt.control import defaults
from pinadapt.control.gains import LinearGains
from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.direct import check_feedforward
from pinadapt.control.laws.robust_terms import RobustTerms, bounds, diag_gain
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.control.smoothing import Switching
from pinadapt.errors import GainError
from pinadapt.model.parameters import Parameters


class VSA(Controller):
    """Variable structure adaptive control (Theorem 6; Theorem 7 with ``robust=True``)."""

    name = "vsa"
    section = "§4.2"
    summary = "variable structure adaptive"
    signal_names = ("e", "de", "s", "tau", "theta_v", "theta_s")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        algorithm: int,
        P_s: object,
        Gamma_1: object = None,
        theta_bar: object | None = None,
        switching: Switching | None = None,
        robust: bool = False,
        c: float | None = None,
        c_0: float | None = None,
        delta_s: float = 0.01,
        robust_limit: bool | None = None,
        theta_s_max: object = None,
        feedforward: str = "passive",
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        if algorithm not in (1, 2, 3):
            raise GainError(f"algorithm must be 1, 2 or 3, got {algorithm!r}")
        self.algorithm = int(algorithm)
        self.name = f"vsa{self.algorithm}"
        self.section = "§4.2" + (" + §4.3" if robust else "")
        p = params.p
        law = defaults.LawDefaults(params, self.name, dt)
        Gamma_1 = 0.0 if algorithm == 1 else law.fill("Gamma_1", Gamma_1)
        if algorithm == 2:
            theta_bar = law.fill("theta_bar", theta_bar)
        self.P_s = diag_gain(P_s, p, "P_s")
        self.Gamma_1 = (
            np.zeros(p) if algorithm == 1 else diag_gain(Gamma_1, p, "Gamma_1", allow_zero=True)
        )
        self.theta_bar = None if theta_bar is None else bounds(theta_bar, p)
        cap = law.fill("theta_s_max", theta_s_max) if algorithm == 1 else theta_s_max
        self.theta_s_max = None if cap is None else bounds(cap, p, "theta_s_max")
        if self.theta_s_max is not None:  # the cap's bounds on ΔΘ_s, written in place each step
            self._neg_cap = -self.theta_s_max
            self._inc_lo, self._inc_hi = np.empty(p), np.empty(p)
        self.switching = law.switching() if switching is None else switching
        self.feedforward = check_feedforward(feedforward)
        self.robust = RobustTerms.make(c, c_0, self.switching, delta_s, gains) if robust else None
        self._phi = self.switching.for_size(p)
        super().__init__(params, gains, dt=dt, theta0=theta0)
        if robust_limit is None:
            robust_limit = defaults.robust_limit(params, bounded=False)
        if self.robust is not None and robust_limit:  # beyond the paper (see damping_bound)
            self.robust.limit(self.robot, self.gains.K, self.dt)
        # Euler increments of the bound update: dt Θ̇_s = −dt P_s F1 F − dt Γ1 (Θ_s [+ Θ̄])
        self._dPs = -self.dt * self.P_s
        self._dG1 = -self.dt * self.Gamma_1
        if self.theta_bar is not None:
            self._dG1_bar = self._dG1 * self.theta_bar

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_s_ = np.zeros(self.p)
        self.theta_v = np.zeros(self.p)
        self.state = AdaptiveState(theta_s=self.theta_s_)
        if self.robust is not None:
            self.robust.reset()
            self.state.robust = self.robust.gains_

    @property
    def theta_s(self) -> np.ndarray:
        return self.theta_s_

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        W, w0 = self._regressor(q, dq, self.feedforward)
        s = self.s
        f = s.dot(W)  # F = W_vᵀ s
        phi = self._phi(f)  # F1 = diag(φ(f))
        ts = self.theta_s_
        self.theta_v = phi * ts  # (56)-(57)
        tau = W.dot(self.theta_v) + w0 + self.linear_feedback()  # (55)
        inc = self._dPs * (phi * f)  # −P_s F1 F
        if self.algorithm == 2:
            inc += self._dG1 * ts + self._dG1_bar  # −Γ1 (Θ_s + Θ̄)
        elif self.algorithm == 3:
            inc += self._dG1 * ts  # −Γ1 Θ_s
        cap = self.theta_s_max
        if cap is not None:  # beyond the paper: |Θ_s + ΔΘ_s| ≤ theta_s_max
            lo, hi = self._inc_lo, self._inc_hi
            np.subtract(self._neg_cap, ts, out=lo)
            np.subtract(cap, ts, out=hi)
            np.clip(inc, lo, hi, out=inc)
        increments = AdaptiveState(theta_s=inc)
        if self.robust is not None:
            tau_r, increments.robust = self.robust.torque(s, self.dt)  # (62)-(63)
            tau = tau + tau_r
        return tau, increments

    def options(self) -> dict:
        sw = self.switching
        out = {
            **super().options(),
            "algorithm": self.algorithm,
            "P_s": self.P_s.tolist(),
            "switching": sw.kind,
            "delta": np.asarray(sw.delta).tolist(),
            "robust": self.robust is not None,
            "feedforward": self.feedforward,
        }
        if self.algorithm != 1:  # Algorithm 1 has no leakage
            out["Gamma_1"] = self.Gamma_1.tolist()
        if self.algorithm == 2:  # only Algorithm 2 uses the bounds
            out["theta_bar"] = None if self.theta_bar is None else self.theta_bar.tolist()
        out["theta_s_max"] = None if self.theta_s_max is None else self.theta_s_max.tolist()
        if self.robust is not None:
            out.update(self.robust.options())
        return out
