"""The rules that move Θ̂: the paper's gradient, projection onto a bounded convex set, and the
natural (Bregman) adaptation law on the pseudo-inertia. Every Θ-adapting law calls one rule.

A law computes its Euclidean increment ΔΘ̂ = −dt K g over a sample (g = Wᵀs, plus the prediction
term of the composite and indirect laws, K its adaptation gain), then hands it to its rule:

``"gradient"`` (:class:`Gradient`, the default)
    Θ̂(k+1) = Θ̂(k) + ΔΘ̂: the paper's updates, unchanged (the same array is returned).
``"projection"`` (:class:`Projection`; Ioannou & Sun, *Robust Adaptive Control*, 1996, §4.10)
    Θ̂(k+1) = Π_C(Θ̂(k) + ΔΘ̂) onto the closed convex set C of
    :class:`~pinadapt.control.projection.convex.ConvexSet` (``pinadapt.control.projection``,
    with the solvers) — bounds
    θ_min ≤ Θ ≤ θ_max and, for every body whose ten parameters are all unknown, the physically
    consistent set with a margin, P(π_b) ⪰ ε_b P(π_nom,b). The projection is exact in the metric of the law's
    Lyapunov function, ‖x‖²_{K⁻¹} (K = K_d; the information matrix P⁻¹ of the least-squares
    indirect estimator), which is what keeps V̇_a ≤ its unprojected value: for any Θ in C,
    ‖Π_C(y) − Θ‖_{K⁻¹} ≤ ‖y − Θ‖_{K⁻¹}.
``"bregman"`` (:class:`Bregman`; Lee, Kwon & Park, IROS 2018; Boffi & Slotine, Neural Comput.
    2021) the natural adaptation law: the term ½ Θ̃ᵀ K⁻¹ Θ̃ of V_a replaced per body by γ_b times
    the log-det Bregman divergence of the pseudo-inertia, which gives Ṗ̂ = −(1/γ_b) P̂ B(g) P̂
    with B(g) the symmetric 4×4 matrix that satisfies tr(B(g) P(δπ)) = gᵀ δπ for every δπ (so
    vec B = PSEUDO_INV ᵀ g, see below). It keeps P̂ ≻ 0 by construction; a sample is the
    exponential-map step P̂⁺ = L expm(−(dt/γ) Lᵀ B(g) L) Lᵀ (L the Cholesky factor of P̂; equal
    to the P̂^½ form, since P̂^½ = L U with U orthogonal), which stays in the cone for any step.
    Mass bounds are kept by the exact Bregman projection onto m_min ≤ m ≤ m_max,
    P̂ ← (P̂⁻¹ + λ e₄e₄ᵀ)⁻¹, which also never increases the divergence to a Θ inside the bounds.

Why B(g) is that matrix: with P(π).ravel() = M π (:data:`pinadapt.model.physical.PSEUDO_MAP`), the
Bregman term's time derivative is γ tr(P̂⁻¹ Ṗ̂ P̂⁻¹ (P̂ − P)) = −tr(B P(Θ̃)) = −vec(B)ᵀ M Θ̃,
which must equal −gᵀ Θ̃ to cancel the sᵀ W Θ̃ of V̇: Mᵀ vec(B) = g with B = Σ b_j E_j, i.e.
vec(B) = M (MᵀM)⁻¹ g = pinv(M)ᵀ g. ``tests/test_adaptation.py`` checks tr(B P(δπ)) = gᵀ δπ.

A prediction-error law (composite, indirect) integrates its stiff term implicitly (backward
Euler). The Bregman rule reads the law's increment as the gradient it applied,
g = −K⁻¹ ΔΘ̂ / dt (exactly Wᵀs for the direct law), so the implicit treatment carries over.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dpotrf, dsyevd

from pinadapt.control.projection.convex import ConvexSet
from pinadapt.control.projection.work import CONIC_NEED, FACE_SHARE, POLISH_SHARE, Work
from pinadapt.errors import (
    ControllerError,
    GainError,
    ParameterError,
    UnknownNameError,
    known_names_message,
)
from pinadapt.model.physical import PSEUDO_INV, PSEUDO_MAP

__all__ = [
    "ADAPTATIONS",
    "DEFAULT_WORK",
    "Adaptation",
    "Bregman",
    "ConvexSet",
    "Gradient",
    "Projection",
]

ADAPTATIONS = ("gradient", "projection", "bregman")
#: Without a rate (``Adaptation.rate`` None) the natural law's exponential-map step scales P̂
#: by at most e^8 ≈ 3000 in any direction per sample: in exact arithmetic any step stays in the
#: cone, but a factor e^-40 already makes P̂ singular in floating point.
_MAX_LOG_STEP = 8.0
#: a body's estimate whose pseudo-inertia's trace has grown this many times its nominal's has
#: run away (a rate-limited runaway grows by e^(rate · dt) a step and would take long to lose
#: positive definiteness in rounding): the step says so instead of steering with it
_RUNAWAY = 1e6

_BADJ = PSEUDO_INV.T  # vec B(g) = _BADJ @ g

#: the work one step may spend on its projections by default, in the units of
#: :data:`pinadapt.control.projection.work.COST`: the face solves' share, one conic solve and the face solve
#: that makes its answer exact (``benchmarks/bench_realtime.py`` measures what it costs)
DEFAULT_WORK = FACE_SHARE + CONIC_NEED + POLISH_SHARE


# ---------------------------------------------------------------------------- rules
class Gradient:
    """The paper's update: the law's increment unchanged."""

    kind = "gradient"
    #: whether the rule keeps the law's adaptive gains bounded (Θ_s, the robust terms' damping)
    bounded = False

    def __init__(self) -> None:
        self.active_ = 0

    def start_step(self, deadline_at: float | None = None) -> None:
        """Called by the law at the start of every step (a bounded rule refills its work;
        ``deadline_at``: the ``time.perf_counter()`` by which its projections must end)."""

    def end_step(self, theta: np.ndarray) -> bool:
        """Called by the law after a step advanced Θ̂ to ``theta`` (the bounds it holds);
        True when the step's projection ran out of its budget."""
        return False

    def check_initial(self, theta: np.ndarray) -> None:
        pass

    def diagnostics(self) -> dict:
        """What the rule did since the last reset (nothing, for the paper's gradient)."""
        return {"rule": self.kind}

    def increment(self, theta: np.ndarray, inc: np.ndarray, S: np.ndarray | None = None):
        return inc

    def retract(self, theta: np.ndarray, step: np.ndarray) -> np.ndarray:
        """``theta + step`` (a bounded rule keeps it in its set)."""
        return theta + step

    def bound_switching(self, theta_s: np.ndarray, inc_s: np.ndarray) -> np.ndarray:
        return inc_s


class _SetRule(Gradient):
    """A rule with a set C: Θ̂ starts in it; the combined law's Θ̂_c is projected onto it and
    its switching gains Θ_s are kept within the width of C's bounds."""

    bounded = True

    def __init__(
        self,
        cset: ConvexSet,
        S: np.ndarray,
        nominal: np.ndarray,
        width: np.ndarray,
        work: float = DEFAULT_WORK,
    ) -> None:
        super().__init__()
        self.set = cset
        self.S = S  # the metric K⁻¹ (a diagonal as a vector)
        self.nominal = nominal
        self._s_bound = width  # |Θ_s| ≤ the width of the bounds (inf where unbounded)
        self._inside = None
        self.work = float(work)
        self._work = Work(self.work)
        p = nominal.size
        # a bound counts as held within rounding of it (the rules land on it to ~1e-15)
        with np.errstate(invalid="ignore"):  # ±inf stays ±inf
            self._lo_tol = cset.lo + 1e-9 * (1.0 + np.abs(cset.lo))
            self._hi_tol = cset.hi - 1e-9 * (1.0 + np.abs(cset.hi))
        self.held_lo_ = np.zeros(p, dtype=np.int64)  # steps with Θ̂_k at θ_min,k
        self.held_hi_ = np.zeros(p, dtype=np.int64)
        self._at = np.zeros(p, dtype=bool)  # the step's comparison, without an allocation
        self.steps_ = 0
        self.missed_steps_ = 0  # steps in which a projection ran out and kept a point of C
        self._misses_before = 0

    def start_step(self, deadline_at: float | None = None) -> None:
        """Refill the step's budget: its work units, or, with a deadline, the time up to it
        (the work then uncounted)."""
        w = self._work
        if deadline_at is None:
            w.left, w.deadline, w.span = self.work, None, math.inf
        else:
            w.left, w.deadline = math.inf, deadline_at
            w.span = deadline_at - time.perf_counter()
        self._misses_before = self.set.stats.budget_misses

    def end_step(self, theta: np.ndarray) -> bool:
        """Count the step (and the bounds ``theta`` holds); True when a projection of it ran
        out of its budget and kept a point of the set."""
        self.steps_ += 1
        missed = self.set.stats.budget_misses != self._misses_before
        if missed:
            self.missed_steps_ += 1
        if self.set._has_box:
            at = self._at
            np.less_equal(theta, self._lo_tol, out=at)
            self.held_lo_ += at
            np.greater_equal(theta, self._hi_tol, out=at)
            self.held_hi_ += at
        return missed

    def diagnostics(self) -> dict:
        """Since the last reset: the projections (:class:`pinadapt.control.projection.ProjectionStats`),
        the work per step, and each bound Θ̂ sat at, with the share of the steps."""
        n = max(self.steps_, 1)
        held = []
        names = self.set.names
        for k in np.flatnonzero(self.held_lo_ | self.held_hi_):
            for cnt, which, val in (
                (self.held_lo_[k], "theta_min", self.set.lo[k]),
                (self.held_hi_[k], "theta_max", self.set.hi[k]),
            ):
                if cnt:
                    held.append(
                        {
                            "parameter": names[k],
                            "bound": which,
                            "value": float(val),
                            "fraction": float(cnt) / n,
                        }
                    )
        held.sort(key=lambda h: -h["fraction"])
        return {
            "rule": self.kind,
            "work_per_step": self.work,
            **self.set.stats.to_dict(),
            "missed_steps": int(self.missed_steps_),
            "retracted": int(getattr(self, "retracted_", 0)),
            "held": held,
        }

    def check_initial(self, theta: np.ndarray) -> None:
        self.set.forget()  # a reset: no face kept from the run before
        self.set.prepare(self.S)
        self.held_lo_[:] = 0
        self.held_hi_[:] = 0
        self.steps_ = 0
        self.missed_steps_ = 0
        self.active_ = 0
        self.retracted_ = 0
        bad = self.set.violations(theta)
        if bad:
            raise ParameterError(
                f"adaptation {self.kind!r}: the initial estimate theta0 is outside the set it "
                "must stay in: " + "; ".join(bad)
            )
        # a strictly interior point: a conic answer just outside the set is mixed with it
        for cand in (theta, self.nominal, self._pushed(theta)):
            if cand is not None and self.set.strictly_inside(cand):
                self._inside = np.array(cand, dtype=float)
                return
        raise ParameterError(
            f"adaptation {self.kind!r}: the set has no interior near theta0 (bounds of zero "
            "width, or a body whose pseudo-inertia is at its margin epsilon): widen theta_min/"
            "theta_max or lower epsilon"
        )

    def _pushed(self, theta: np.ndarray) -> np.ndarray | None:
        lo, hi = self.set.lo, self.set.hi
        w = np.where(np.isfinite(hi - lo), hi - lo, 1.0 + np.abs(theta))
        x = np.clip(theta, lo + 1e-6 * w, hi - 1e-6 * w)
        return x

    def _start(self, theta: np.ndarray) -> np.ndarray:
        """A point near ``theta`` (in C) whose slack is at least 1e-6 of the interior point's
        (C is convex and its slack concave, so the mix is strictly inside)."""
        return theta + 1e-6 * (self._inside - theta)

    def project(
        self,
        y: np.ndarray,
        theta: np.ndarray,
        S: np.ndarray | None = None,
        slot: int = 0,
        member=None,
    ):
        if not math.isfinite(float(np.abs(y).sum())):
            # a non-finite step (an overflowing input or gain): returned as it is, so that the
            # law's step sees it in τ and raises, advancing nothing
            return np.full_like(y, math.nan)
        self.active_ += 1
        S = self.S if S is None else S
        try:
            return self.set.project(
                y,
                S,
                lambda: self._start(theta),
                slot,
                member,
                fallback=lambda b: self._toward(theta, y, b, S),
                work=self._work,
            )
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            if np.isfinite(y).all() and float(np.abs(y).max()) < 1e150:
                raise  # a failure on sensible numbers is a bug: do not hide it
            return np.full_like(y, math.nan)  # y overflows the solvers: the step raises

    def _toward(
        self, theta: np.ndarray, y: np.ndarray, b: int | None = None, S: np.ndarray | None = None
    ) -> np.ndarray:
        """What a step whose projection ran out takes, a point of the set found in closed
        form. For the whole point (a full metric): y clipped to the bounds, then as far along
        the way from ``theta`` to it as each body's consistency allows
        (:meth:`ConvexSet.retract`). With ``b``, body b's part alone, for a body whose
        projection :meth:`ConvexSet.project` did not find in a diagonal metric ``S`` (no test
        of the other bodies, no step of theirs): :meth:`ConvexSet.near_body`, which also
        moves an estimate on a face of its set along the face, where the cut would keep it."""
        s = self.set
        if b is None:
            return s.retract(theta, np.minimum(np.maximum(y, s.lo), s.hi) - theta)
        sl = s.body_slice(b)
        return s.near_body(b, theta[sl], y[sl], (self.S if S is None else S)[sl])

    def retract(self, theta: np.ndarray, step: np.ndarray) -> np.ndarray:
        """``theta + step`` with each body's (and each free coordinate's) share of ``step``
        scaled down just enough to stay in the set (:meth:`ConvexSet.retract`); ``theta`` is
        in the set."""
        out = self.set.retract(theta, step)
        if out is not theta and not np.array_equal(out, theta + step):
            self.retracted_ += 1
        return out

    def bound_switching(self, theta_s: np.ndarray, inc_s: np.ndarray) -> np.ndarray:
        b = self._s_bound
        new = theta_s + inc_s
        if (np.abs(new) <= b).all():
            return inc_s
        return np.clip(new, -b, b) - theta_s


class Projection(_SetRule):
    """Θ̂(k+1) = Π_C(Θ̂(k) + ΔΘ̂), exact in the law's metric K⁻¹ (see the module docstring)."""

    kind = "projection"

    def increment(self, theta: np.ndarray, inc: np.ndarray, S: np.ndarray | None = None):
        y = theta + inc
        member = self.set.membership(y)
        if member is None:
            return inc
        return self._landing(theta, self.project(y, theta, S, member=member))

    def _landing(self, theta: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The increment that takes Θ̂ to x, such that ``theta + increment`` (the law's update)
        is in the set too: (x − θ) + θ can differ from x in the last bit, outside a bound x
        sits on; such an entry is moved by ulps, and a cone left by rounding is re-entered by
        mixing in a share of a point strictly inside."""
        inc = x - theta
        cset = self.set
        z = theta + inc
        if not math.isfinite(float(np.abs(z).sum())) or cset.contains(z):
            return inc
        for _ in range(4):
            over, under = z > cset.hi, z < cset.lo
            if not (over.any() or under.any()):
                break
            inc = np.where(over, np.nextafter(inc, -np.inf), inc)
            inc = np.where(under, np.nextafter(inc, np.inf), inc)
            z = theta + inc
        if cset.contains(z):
            return inc
        inner = self._start(theta)
        for t in (1e-12, 1e-10, 1e-8, 1e-6):
            inc = (x + t * (inner - x)) - theta
            if cset.contains(theta + inc):
                return inc
        return inner - theta


class Bregman(_SetRule):
    """The natural adaptation law on each body's pseudo-inertia (see the module docstring)."""

    kind = "bregman"

    def __init__(
        self,
        cset: ConvexSet,
        S: np.ndarray,
        nominal: np.ndarray,
        width: np.ndarray,
        bodies: list[tuple[str, np.ndarray, float, float]],
        gamma: np.ndarray,
        work: float = DEFAULT_WORK,
        max_log_step: float = _MAX_LOG_STEP,
    ) -> None:
        super().__init__(cset, S, nominal, width, work)
        self.gamma = np.asarray(gamma, dtype=float)
        self.max_log_step = float(max_log_step)  # the rate: P̂ scaled by at most e^this a step
        # (idx, 1/γ, m_min, m_max, the trace of P past which the estimate has run away)
        self._bodies = [
            (
                idx,
                1.0 / g,
                mlo,
                mhi,
                _RUNAWAY * float(np.trace(PSEUDO_MAP.dot(nominal[idx]).reshape(4, 4))),
            )
            for (_, idx, mlo, mhi), g in zip(bodies, self.gamma, strict=True)
        ]
        self.names = [b[0] for b in bodies]
        self.limited_ = 0

    def diagnostics(self) -> dict:
        """What every rule with a set reports (the projections, the bounds held), and
        ``rate_limited``: the body-steps whose natural step was shortened to the rule's rate."""
        return {**super().diagnostics(), "rate_limited": int(self.limited_)}

    def check_initial(self, theta: np.ndarray) -> None:
        for name, (idx, *_) in zip(self.names, self._bodies, strict=True):
            P = (PSEUDO_MAP @ theta[idx]).reshape(4, 4)
            lam = float(np.linalg.eigvalsh(P)[0])
            if lam <= 0:
                raise ParameterError(
                    f"adaptation 'bregman' needs a physically consistent initial estimate: body "
                    f"{name!r} has a pseudo-inertia with smallest eigenvalue {lam:.4g} <= 0 in "
                    "theta0"
                )
        self.limited_ = 0
        super().check_initial(theta)  # the mass bounds and the margin

    def increment(self, theta: np.ndarray, inc: np.ndarray, S: np.ndarray | None = None):
        S = self.S if S is None else S
        u = S * inc if S.ndim == 1 else S.dot(inc)  # u = K⁻¹ ΔΘ̂ = −dt g
        if not math.isfinite(u.dot(u)):
            return np.full_like(inc, math.nan)  # the law's step sees it and raises
        out = np.empty_like(inc)
        for b, (idx, inv_gamma, mlo, mhi, runaway) in enumerate(self._bodies):
            P = PSEUDO_MAP.dot(theta[idx]).reshape(4, 4)
            L, info = dpotrf(P, lower=1, clean=1)
            if info != 0 or P[0, 0] + P[1, 1] + P[2, 2] + P[3, 3] > runaway:
                what = (  # only rounding can make P̂ indefinite: the estimate has run away
                    "lost positive definiteness in rounding"
                    if info != 0
                    else f"grown {_RUNAWAY:.0e}-fold from the nominal"
                )
                raise ControllerError(
                    f"bregman: body {self.names[b]!r}'s estimate has {what} (its mass is "
                    f"{P[3, 3]:.3g} kg): the estimate diverged; lower the adaptation gain or "
                    "bound the mass (theta_max, payload_max)"
                )
            B = _BADJ.dot(u[idx]).reshape(4, 4)  # B(−dt g)
            X = L.T.dot(B).dot(L)
            X *= inv_gamma
            w, V, info = dsyevd(X, compute_v=1, lower=1)[:3]  # w ascending
            big = max(-w[0], w[3])
            if big > self.max_log_step:  # the rate: the whole step shortened, its direction kept
                w *= self.max_log_step / big
                self.limited_ += 1
            Pn = L.dot(V * np.exp(w)).dot(V.T).dot(L.T)  # L expm(−(dt/γ) Lᵀ B(g) L) Lᵀ
            m = Pn[3, 3]
            if m > mhi or m < mlo:  # exact Bregman projection onto the mass bound
                mt = mhi if m > mhi else mlo
                lam = (m - mt) / (m * mt)
                col = Pn[:, 3].copy()
                Pn -= (lam / (1.0 + lam * m)) * np.outer(col, col)
                self.active_ += 1
            # pinv(M) reads only the symmetric part (M's columns are symmetric matrices), so
            # the rounding asymmetry of Pn needs no symmetrising
            out[idx] = PSEUDO_INV.dot(Pn.ravel()) - theta[idx]
        return out


# ---------------------------------------------------------------------------- the option
@dataclass
class Adaptation:
    """The ``adaptation`` option of a law, with its set resolved (see
    :func:`pinadapt.control.defaults.default_adaptation` for the defaults).

    ``theta_min``/``theta_max``: bounds per unknown (±inf allowed); ``epsilon``: per body
    whose ten parameters are all unknown, the margin of P(π) ⪰ ε P(π_nom) (a fraction ≥ 0 of
    the nominal body's pseudo-inertia; 0 is plain consistency); ``gamma``: the natural
    law's γ per such body (``"bregman"``; None: matched to the law's gain, see :meth:`build`,
    or to ``match`` when given — the robot-derived defaults match it to their slow rate, every
    unknown at 2 /s: matched to the fast rate of masses and first moments, J(P̂)/γ would move
    the rotational inertias of a light wrist just as fast).

    ``work``: what one step may spend on its projections, in the units of
    :data:`pinadapt.control.projection.work.COST` (counted, so a simulation's numbers do not depend on the
    machine's speed); when the projection is not found within it, Θ̂ takes for that step the
    update clipped to the bounds and cut short where a body's consistency binds (a point of
    the set, in closed form; the projection itself when only bounds bind) and the miss is
    counted. A controller made with a
    ``deadline`` gives its projections the time left to it instead (a run then depends on the
    machine; see :attr:`pinadapt.Controller.deadline`).
    """

    kind: str = "gradient"
    theta_min: np.ndarray | None = None
    theta_max: np.ndarray | None = None
    bodies: list[tuple[str, np.ndarray]] = field(default_factory=list)
    epsilon: np.ndarray | None = None
    gamma: np.ndarray | None = None
    names: tuple[str, ...] = ()
    match: np.ndarray | None = None
    work: float = DEFAULT_WORK
    rate: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ADAPTATIONS:
            raise UnknownNameError(known_names_message("adaptation", self.kind, ADAPTATIONS))
        w = self.work
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not w > 0 or w != w:
            raise GainError(f"work must be a number of units > 0, got {w!r}")
        self.work = float(w)
        r = self.rate
        if r is not None:
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not r > 0 or r != r:
                raise GainError(f"bregman_rate must be a rate > 0 [1/s] or None, got {r!r}")
            self.rate = float(r)

    def build(self, K: np.ndarray, nominal: np.ndarray, dt: float) -> Gradient:
        """The rule for a law with adaptation gain ``K`` (p × p), nominal Θ ``nominal`` and
        sample time ``dt`` [s]."""
        if self.kind == "gradient":
            return Gradient()
        p = K.shape[0]
        lo = np.full(p, -np.inf) if self.theta_min is None else self.theta_min
        hi = np.full(p, np.inf) if self.theta_max is None else self.theta_max
        eps = np.zeros(len(self.bodies)) if self.epsilon is None else self.epsilon
        S = np.linalg.inv(K)
        S = 0.5 * (S + S.T)
        d = np.diag(S).copy()
        S = d if np.array_equal(S, np.diag(d)) else S
        # P(π_b) ⪰ ε_b P(π_nom,b)  ⇔  π_b − ε_b π_nom,b is a physical body
        lmis = [
            (n, idx, float(e) * nominal[idx]) for (n, idx), e in zip(self.bodies, eps, strict=True)
        ]
        w = hi - lo
        width = np.where(np.isfinite(w), w, np.inf)
        if self.kind == "projection":
            cset = ConvexSet(lo, hi, lmis, self.names)
            return Projection(cset, S, nominal, width, self.work)
        # bregman: every unknown in a whole body; the set for Θ̂_c keeps only the mass bounds
        covered = np.zeros(p, dtype=bool)
        for _, idx in self.bodies:
            covered[idx] = True
        if not covered.all():
            bad = [self.names[k] for k in np.flatnonzero(~covered)]
            raise ParameterError(
                "adaptation 'bregman' adapts whole bodies (all ten parameters of a link): "
                f"{', '.join(bad)} {'is' if len(bad) == 1 else 'are'} not part of one; use "
                "unknown=<link name> (or a list of links), or adaptation='projection'"
            )
        mlo, mhi = np.full(p, -np.inf), np.full(p, np.inf)
        breg = []
        for n, idx in self.bodies:
            k = idx[0]
            mlo[k], mhi[k] = max(lo[k], 0.0), hi[k]
            breg.append((n, idx, float(mlo[k]), float(mhi[k])))
        cset = ConvexSet(mlo, mhi, lmis, self.names)
        gamma = self.gamma
        if gamma is None:
            Sm = S if self.match is None else 1.0 / np.asarray(self.match, dtype=float)
            gamma = np.array([_matched_gamma(Sm, nominal, idx) for _, idx in self.bodies])
        gamma = np.broadcast_to(np.asarray(gamma, dtype=float), (len(self.bodies),)).copy()
        if not (np.isfinite(gamma).all() and (gamma > 0).all()):
            raise GainError(f"gamma must be positive, got {gamma.tolist()}")
        lim = _MAX_LOG_STEP if self.rate is None else min(_MAX_LOG_STEP, self.rate * float(dt))
        return Bregman(cset, S, nominal, width, breg, gamma, self.work, lim)

    def to_dict(self) -> dict:
        """The option as :func:`pinadapt.make_controller` takes it (its keyword names)."""

        def arr(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()

        out = {
            "adaptation": self.kind,
            "theta_min": arr(self.theta_min),
            "theta_max": arr(self.theta_max),
            "epsilon": arr(self.epsilon),
            "projection_work": self.work,
        }
        if self.kind == "bregman":
            out["bregman_gamma"] = arr(self.gamma)
            out["bregman_rate"] = self.rate
        return out


def natural_gain(P: np.ndarray) -> np.ndarray:
    """The 10 × 10 matrix J(P̂) with π̇ = −(1/γ) J g under Ṗ̂ = −(1/γ) P̂ B(g) P̂."""
    cols = []
    for k in range(10):
        B = _BADJ[:, k].reshape(4, 4)
        cols.append(PSEUDO_INV @ (P @ B @ P).ravel())
    return np.array(cols).T


def _matched_gamma(S: np.ndarray, nominal: np.ndarray, idx: np.ndarray) -> float:
    """The smallest γ with J(P̂0)/γ ⪯ K near the nominal estimate: the natural law moves Θ̂ no
    faster than the Euclidean law with gain K = S⁻¹ in any direction, so a K that suits the
    sample time suits the natural law too (γ = λ_max(S^½ J S^½))."""
    P = (PSEUDO_MAP @ nominal[idx]).reshape(4, 4)
    J = natural_gain(P)
    J = 0.5 * (J + J.T)
    Sb = np.diag(S[idx]) if S.ndim == 1 else S[np.ix_(idx, idx)]
    w, V = np.linalg.eigh(Sb)
    half = (V * np.sqrt(w)) @ V.T
    return float(np.linalg.eigvalsh(half @ J @ half)[-1])
