"""§3.2 Indirect adaptive control: a modified computed torque driven by the filtered-torque
prediction error, (20)–(35).

τ = τ_m + τ_a + τ_b (29), τ_m = D̂ (q̈_d − K_v q̃̇ − K_p q̃) + Ĉ q̇ + Ĝ (30), τ_a = W_f Θ̂̇ / λ_f
(34), τ_b = D̂ (d/dt D̂⁻¹) e_f / λ_f = −(dD̂/dt) D̂⁻¹ e_f / λ_f (35, reading the undefined J
as I), with
dD̂/dt = Ḋ(q, q̇; Θ̂) + D(q; Θ̂̇). Θ̂̇ = −P W_fᵀ e_f (24): gradient P = K_d (25) or least squares
with forgetting Ṗ = μ_f P − P W_fᵀ W_f P (26), P(0) = K_d. The prediction term is integrated
implicitly over a sample (see ``implicit_increment``) and (26) in its information form, forgetting
towards P(0)⁻¹ so that P never exceeds P(0).

Theorem 3 needs D̂⁻¹ bounded: every step checks the smallest eigenvalue of D̂ and, when it falls
below ``margin`` × that of the nominal D(q_ref), moves Θ̂ back towards Θ̂(0) just enough
(counted in ``projections_``, reported in the signals); if even Θ̂(0) fails it raises
:class:`~pinadapt.errors.ControllerError` (never a silent pseudo-inverse).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dposv, dpotrf, dsygv

from pinadapt.control import defaults
from pinadapt.control.adaptation import Adaptation
from pinadapt.control.gains import LinearGains, gain_matrix
from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.predictors import TorquePredictor, implicit_increment_vector
from pinadapt.control.laws.state import AdaptiveState
from pinadapt.errors import ControllerError, GainError, UnknownNameError, known_names_message
from pinadapt.model.parameters import Parameters

ESTIMATORS = ("gradient", "least-squares")


class Indirect(Controller):
    """Indirect adaptive control, Theorem 3."""

    name = "indirect"
    section = "§3.2"
    summary = (
        "indirect: computed torque with D^-1-compensated filtered-torque prediction error, "
        "gradient or least-squares estimator (20)-(35)"
    )
    signal_names = ("e", "de", "s", "tau", "theta_hat", "e_f", "projections")

    def __init__(
        self,
        params: Parameters,
        gains: LinearGains,
        *,
        K_d: object,
        K_v: object,
        K_p: object,
        lambda_f: float = defaults.FILTER_RATE,
        estimator: str | None = None,
        forgetting: float | None = None,
        margin: float = defaults.INDIRECT_MARGIN,
        R: object = None,
        adaptation: Adaptation | str | None = None,
        dt: float = 0.002,
        theta0: np.ndarray | None = None,
    ) -> None:
        self.params = params
        law = defaults.LawDefaults(params, self.name, dt)
        estimator = law.fill("estimator", estimator)
        forgetting = law.fill("forgetting", forgetting)
        R = law.fill("R", R)
        if adaptation is None:
            adaptation = law.adaptation(float(np.linalg.eigvals(gains.Lambda).real.max()))
        if estimator not in ESTIMATORS:
            raise UnknownNameError(known_names_message("estimator", estimator, ESTIMATORS))
        self.estimator = estimator
        self.K_d = gain_matrix(K_d, params.p, "K_d")
        self.K_v = gain_matrix(K_v, params.nv, "K_v")
        self.K_p = gain_matrix(K_p, params.nv, "K_p")
        self.R = gain_matrix(R, params.nv, "R")  # weight of the prediction error, e_fᵀ R e_f
        self.margin = float(margin)
        if not 0.0 <= self.margin < 1.0:
            raise GainError(f"margin must be in [0, 1), got {margin}")
        self.forgetting = float(forgetting)
        if not np.isfinite(self.forgetting) or self.forgetting < 0:
            raise GainError(f"forgetting must be >= 0, got {forgetting}")
        self.predictor = TorquePredictor(params, lambda_f, dt)
        self.lambda_f = self.predictor.lam
        self._zero_p = np.zeros(params.p)  # g of (45): the indirect law has no Wᵀ s term
        self.rule = self._make_rule(adaptation, self.K_d, dt)
        self._adapt = self.rule.increment
        super().__init__(params, gains, dt=dt, theta0=theta0)

    def _reset_state(self, theta_hat: np.ndarray) -> None:
        self.theta_hat_ = theta_hat
        self.projections_ = 0
        D_ref = self.params._inertia_matrix(self.robot.q_reference, self.theta0)
        self._floor = self.margin * float(np.linalg.eigvalsh(D_ref)[0])
        self._floor_eye = self._floor * np.eye(self.nv)
        self._S0 = np.linalg.inv(self.K_d)
        self._S0 = 0.5 * (self._S0 + self._S0.T)
        self.S_ = self._S0.copy()  # information matrix P⁻¹ of the least-squares form
        self.predictor.reset()
        least_squares = self.estimator == "least-squares"
        self.state = AdaptiveState(theta_hat=self.theta_hat_, S=self.S_ if least_squares else None)

    @property
    def theta_hat(self) -> np.ndarray:
        return self.theta_hat_

    @property
    def projections(self) -> np.ndarray:
        return np.array([self.projections_], dtype=float)

    @property
    def e_f(self) -> np.ndarray:
        return self.predictor.e_f

    def _compute(self, q, dq, q_d, dq_d, ddq_d):
        params, th, lam = self.params, self.theta_hat_, self.lambda_f
        D_hat = self._project(q)  # keeps D̂ positive definite (Theorem 3)
        W_f, e_f = self.predictor.error(q, dq, th)  # (20)-(23)
        # (24)/(25) with the gain P = S⁻¹, S the information matrix (the state of (26))
        S = self.S_ if self.estimator == "least-squares" else self._S0
        inc = implicit_increment_vector(self.dt, S, self._zero_p, W_f, self.R, e_f)
        # the adaptation rule, in the estimator's own metric S = P⁻¹
        inc = self._adapt(th, inc, S if self.estimator == "least-squares" else None)
        rate = inc / self.dt
        a_m = ddq_d - self.K_v.dot(self.de) - self.K_p.dot(self.e)
        Y, y0 = params._plain(q, dq, a_m)
        tau_m = Y.dot(th) + y0  # (30)
        tau_a = W_f.dot(rate) / lam  # (34)
        _, y, info = dposv(D_hat, e_f)  # D̂⁻¹ e_f (D̂ positive definite after the projection)
        if info != 0:
            raise ControllerError(
                f"indirect law: D_hat is not positive definite at q = {q.tolist()}"
            )
        R, r0 = params._ddot(q, dq, y)
        Yd, _ = params._inertia_times(q, y)
        # (35) with J = I: D̂ d/dt(D̂⁻¹) e_f / λ_f = −(dD̂/dt) D̂⁻¹ e_f / λ_f
        tau_b = -(R.dot(th) + r0 + Yd.dot(rate)) / lam
        tau = tau_m + tau_a + tau_b  # (29)
        increments = AdaptiveState(theta_hat=inc)
        if self.estimator == "least-squares":
            # (26) in information form, d/dt P⁻¹ = −μ_f (P⁻¹ − P(0)⁻¹) + W_fᵀ W_f: Euler keeps it
            # symmetric positive definite (Ṗ itself is stiff), and forgetting towards P(0)⁻¹
            # rather than 0 bounds P by P(0) in directions the motion does not excite (no
            # covariance wind-up; a bounded-gain member of the class of Remark 4)
            rate_S = W_f.T.dot(self.R.dot(W_f)) - self.forgetting * (self.S_ - self._S0)
            increments.S = self.dt * rate_S
        return tau, increments

    def _commit(self, tau: np.ndarray) -> None:
        self.predictor.commit(tau)

    def _project(self, q: np.ndarray) -> np.ndarray:
        """D̂ = D(q; Θ̂), after moving Θ̂ towards Θ̂(0) just enough that its smallest eigenvalue
        stays above ``margin`` × that of the nominal D(q_ref): the projection that Theorem 3's
        bounded D̂⁻¹ assumes. Counted in ``projections_``.

        D is linear in Θ, so along the segment D(q; Θ̂(0) + t (Θ̂ − Θ̂(0))) = D₀ + t ΔD, and
        the largest t that keeps it above the floor f is −1/μ for μ the smallest eigenvalue
        of the pencil (ΔD, D₀ − f I): one generalised eigenproblem (one LAPACK call), the
        point taken a hair inside. A bisection on the segment (30 halvings) is kept for the
        case rounding makes that point fail the floor's test."""
        params, th = self.params, self.theta_hat_
        D = params._inertia_matrix(q, th)
        if self._above_floor(D):
            return D
        D0 = params._inertia_matrix(q, self.theta0)
        A0 = D0 - self._floor_eye
        if dpotrf(A0, lower=1)[1] != 0:
            raise ControllerError(
                f"indirect law: even the initial estimate gives an inertia D(q; theta0) with "
                f"smallest eigenvalue {np.linalg.eigvalsh(D0)[0]:.4g} <= {self._floor:.4g} at "
                f"q = {q.tolist()}; Theorem 3 needs D_hat^-1 bounded. Lower margin or give a "
                "theta0 that is physically consistent"
            )
        self.projections_ += 1
        step = th - self.theta0
        w, _, info = dsygv(D - D0, A0)
        if info == 0 and w[0] < 0.0:
            t = min(1.0, -(1.0 - 1e-9) / float(w[0]))
            at = self.theta0 + t * step
            D_t = params._inertia_matrix(q, at)
            if self._above_floor(D_t):
                th[:] = at
                return D_t
        lo, hi = 0.0, 1.0  # lo passes, hi fails
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if self._above_floor(params._inertia_matrix(q, self.theta0 + mid * step)):
                lo = mid
            else:
                hi = mid
        th[:] = self.theta0 + lo * step
        return params._inertia_matrix(q, th)

    def _above_floor(self, D: np.ndarray) -> bool:
        """Smallest eigenvalue of D above the floor: D − floor·I has a Cholesky factor."""
        return dpotrf(D - self._floor_eye, lower=1)[1] == 0

    def options(self) -> dict:
        return {
            **super().options(),
            "K_d": self.K_d.tolist(),
            "K_v": self.K_v.tolist(),
            "K_p": self.K_p.tolist(),
            "lambda_f": self.lambda_f,
            "estimator": self.estimator,
            "forgetting": self.forgetting,
            "margin": self.margin,
            "R": self.R.tolist(),
        }
