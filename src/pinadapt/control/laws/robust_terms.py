"""Pieces shared by the variable-structure laws: bounds, diagonal gains, robust terms (62)–(63)."""

from __future__ import annotations

import math

import numpy as np

from pinadapt.control.gains import gain_matrix
from pinadapt.control.smoothing import Switching
from pinadapt.errors import GainError


def diag_gain(value: object, n: int, name: str, *, allow_zero: bool = False) -> np.ndarray:
    """A positive (semi-)definite diagonal gain, returned as its diagonal."""
    return np.diag(gain_matrix(value, n, name, diagonal=True, allow_zero=allow_zero)).copy()


def bounds(theta_bar: object, p: int, name: str = "theta_bar") -> np.ndarray:
    """``theta_bar`` as p finite bounds ≥ 0 (a scalar: the same for every unknown), or a
    GainError naming ``name``."""
    try:
        tb = np.asarray(theta_bar, dtype=float)
    except (TypeError, ValueError):
        raise GainError(f"{name} must be {p} finite bounds >= 0, got {theta_bar!r}") from None
    tb = np.full(p, float(tb)) if tb.ndim == 0 else tb
    if tb.shape != (p,) or not np.all(np.isfinite(tb)) or np.any(tb < 0):
        raise GainError(f"{name} must be {p} finite bounds >= 0, got {tb.tolist()}")
    return tb


class RobustTerms:
    """τ_c s + τ_0 sgn(s) of (62) with τ̇_c = −c‖s‖², τ̇_0 = −c_0‖s‖ (63), both from 0.

    (81) prints ‖ṡ‖²; it is read as ‖s‖² like (63). The sgn(s) uses the law's switching kind
    (``law_switching``) with boundary layer ``delta_s`` [rad/s]. The two gains are one state
    array [τ_c, τ_0]; ``tau_c`` and ``tau_0`` are views of it.
    """

    def __init__(
        self, c: float, c_0: float, law_switching: Switching, delta_s: float, nv: int
    ) -> None:
        self.c, self.c_0 = float(c), float(c_0)
        for name, val in (("c", self.c), ("c_0", self.c_0)):
            if not np.isfinite(val) or val <= 0:
                raise GainError(f"{name} must be positive, got {val}")
        self.switching = Switching(law_switching.kind, delta_s, law_switching.alpha)
        self._phi = self.switching.for_size(nv, "delta_s")
        self.gains_ = np.zeros(2)
        self.tau_c = self.gains_[:1]
        self.tau_0 = self.gains_[1:]
        self.bound = None

    @classmethod
    def make(cls, c, c_0, law_switching: Switching, delta_s: float, gains) -> RobustTerms:
        """The robust terms of a law with linear gains ``gains``; c, c_0 default to
        :func:`pinadapt.control.defaults.robust_gains` of its K."""
        from pinadapt.control import defaults

        c = defaults.robust_gains(gains.K) if c is None else c
        c_0 = defaults.robust_gains(gains.K) if c_0 is None else c_0
        return cls(c, c_0, law_switching, delta_s, gains.K.shape[0])

    @property
    def bound(self) -> float | None:
        """With ``robust_limit``: the largest damping the two gains may reach together,
        −τ_c − τ_0/δ_s ≤ bound [N·m·s/rad] (τ_0 sgn(s) is a slope τ_0/δ_s in its boundary layer;
        None: the paper's, unbounded)."""
        return self._bound

    @bound.setter
    def bound(self, value: float | None) -> None:
        self._bound = None if value is None else float(value)
        # 1/δ_s of the boundary layer, kept for the hot path (the smallest δ_s: steepest slope)
        self._inv_delta = 1.0 / float(np.min(self.switching.delta))

    def limit(self, robot, K: np.ndarray, dt: float) -> None:
        """``robust_limit``: keep the two gains within :func:`damping_bound` of the law's
        feedback K at sample time dt."""
        self.bound = damping_bound(robot, K, dt)

    def options(self) -> dict:
        return {
            "c": self.c,
            "c_0": self.c_0,
            "delta_s": float(self.switching.delta),
            "robust_limit": self._bound is not None,
        }

    def reset(self) -> None:
        self.gains_[:] = 0.0

    def torque(self, s: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """τ_c s + τ_0 sgn(s) and the Euler increment dt·(τ̇_c, τ̇_0) of (63)."""
        ss = float(s.dot(s))
        tc, t0 = self.gains_.tolist()
        tau = tc * s + t0 * self._phi(s)
        inc = np.array((-dt * self.c * ss, -dt * self.c_0 * math.sqrt(ss)))
        if self._bound is not None:  # keep the adaptive damping within the sampled-data limit
            new_c, new_0 = tc + inc[0], t0 + inc[1]
            total = -new_c - new_0 * self._inv_delta  # the two terms' slope at s = 0
            if total > self._bound:  # both scaled back onto −τ_c − τ_0/δ_s = bound
                k = self._bound / total
                inc[0] = k * new_c - tc
                inc[1] = k * new_0 - t0
        return tau, inc


def damping_bound(robot, K: np.ndarray, dt: float, limit: float = 1.0) -> float:
    """The largest extra damping τ [N·m·s/rad] with λ_max(D(q_ref)⁻¹ (K + τ I))·dt ≤ ``limit``:
    beyond the paper, ``robust_limit`` (default off the reference arm, and with a bounded
    adaptation rule) keeps the robust terms' adaptive gains of (62)–(63) and (80)–(81) within
    it, −τ_c − τ_0/δ_s ≤ τ, so that noise or delay, which keep ‖s‖ from reaching 0,
    cannot make them grow until the held-torque loop goes unstable (bisection on the monotone
    λ_max)."""
    import scipy.linalg

    D = robot.D(robot.q_reference)
    eye = np.eye(robot.nv)

    def rate(tau: float) -> float:
        return float(scipy.linalg.eigh(K + tau * eye, D, eigvals_only=True)[-1]) * dt

    if rate(0.0) >= limit:
        return 0.0
    lo, hi = 0.0, 1.0
    while rate(hi) < limit and hi < 1e12:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rate(mid) < limit else (lo, mid)
    return lo
