"""The controller base: errors of §3.1, the linear feedback (10), and one sampled step.

Discretisation (documented once for every law): the controller is called every ``dt``; it
computes the torque from the state at the sample and advances its adaptive state over the
sample by forward Euler, x(k+1) = x(k) + dt·ẋ(k) (the laws with a prediction error take that
stiff term implicitly, see ``laws._predictors.implicit_increment``). First-order filters
λ/(p+λ) are advanced exactly over each sample (``laws._predictors``).

Hot path: a step is called at 1 kHz or more, so the laws fold dt into their gains once
(``_compute`` returns the increments dt·ẋ directly), keep diagonal gains as vectors, and use
``ndarray.dot``, which costs a third to a half of ``@`` on arrays this small.
"""

from __future__ import annotations

import abc
import math
import time
from typing import ClassVar

import numpy as np
import pinocchio as pin

from pinadapt.control.adaptation import Adaptation, Gradient
from pinadapt.control.gains import LinearGains
from pinadapt.control.laws.state import AdaptiveState, Signals
from pinadapt.control.projection.work import DEADLINE_RESERVE
from pinadapt.control.projection.worker import ConicWorker
from pinadapt.errors import ControllerError, GainError, ParameterError, PinadaptError, ShapeError
from pinadapt.model.parameters import Parameters
from pinadapt.validation import as_finite_scalar, as_vector

__all__ = ["Controller"]

_ndarray = np.ndarray
_clock = time.perf_counter
_f64 = np.dtype(np.float64)
_f64_scalar = np.float64


def diag_or_none(A: np.ndarray) -> np.ndarray | None:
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
    #: the rule that moves Θ̂ (:mod:`pinadapt.control.adaptation`); None for laws without a Θ̂
    rule: Gradient | None = None
    #: the prediction-error filters of the composite and indirect laws (None otherwise)
    predictor: object | None = None
    #: True for a law whose τ does not depend on q̈_d (its finiteness is then checked apart)
    _dv_unused: ClassVar[bool] = False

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
        self._lam = diag_or_none(gains.Lambda)
        self._k = diag_or_none(gains.K)
        self._pcc = diag_or_none(gains.P_cc)
        self._deadline: float | None = None
        self._projection_time = math.inf
        self.t = math.nan
        self.e = np.zeros(self.nv)
        self.de = np.zeros(self.nv)
        self.v = np.zeros(self.nv)
        self.dv = np.zeros(self.nv)
        self.s = np.zeros(self.nv)
        self.tau = np.zeros(self.nv)
        # the signals a step overwrites before it can fail: restored when it does
        names = ("e", "de", "s", "dv", "v", *self.signal_names)
        self._scratch = tuple(
            n
            for n in dict.fromkeys(names)
            if not isinstance(getattr(type(self), n, None), property)
        )
        pred = self.predictor
        self._signals = Signals(self._scratch, () if pred is None else pred.signals)
        self._take = self._signals.take
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, theta_hat: object | None = None) -> None:
        """Return to the initial adaptive state: Θ̂(0) = ``theta_hat`` (default Θ nominal),
        Θ_s(0) = 0, τ_c(0) = τ_0(0) = 0, filters restarted at the next step."""
        theta = self.theta0 if theta_hat is None else as_vector(theta_hat, self.p, "theta_hat")
        if self.rule is not None:
            self.rule.check_initial(theta)
        self._theta_reset = np.array(theta, dtype=float)
        self.t = math.nan
        # the rule that keeps a set (its work refilled, its bounds counted each step); the
        # paper's gradient rule needs neither
        self._bounded = self.rule if self.rule is not None and self.rule.bounded else None
        self.steps_ = 0
        self.failed_steps_ = 0
        self.overruns_ = 0
        self.deadline_misses_ = 0
        self.slowest_step_ = 0.0
        self.slowest_at_ = math.nan
        self._reset_state(np.array(theta, dtype=float))
        self._state_names = self.state.names()

    @property
    def deadline(self) -> float | None:
        """The wall-clock time [s] a step may take, or None (the default: a bounded rule's
        projections then spend :data:`~pinadapt.control.adaptation.Adaptation.work` units, so
        a run repeats bit for bit on any machine).

        With a deadline, each step's projections get the time the step has left, less
        :data:`~pinadapt.control.projection.work.DEADLINE_RESERVE` of the deadline for what
        follows them: a body not projected by then takes its step clipped to the bounds and
        cut short where its consistency binds, a point of the set found in closed form
        (counted as ``deadline_misses`` in :meth:`diagnostics`), and its next projection
        starts with the conic solve the miss cut short, so a hard case is finished over
        several steps. A step that ends after its deadline anyway (the law's own work, or the
        machine) is counted as ``deadline_overruns``. The arm runner sets it from the arm's
        period when it is None. Settable at any time; laws without a projection only count
        their overruns."""
        return self._deadline

    @deadline.setter
    def deadline(self, seconds: float | None) -> None:
        if seconds is not None:
            if isinstance(seconds, bool) or not isinstance(seconds, (int, float, np.floating)):
                raise GainError(f"deadline must be a time > 0 [s] or None, got {seconds!r}")
            seconds = float(seconds)
            if not (math.isfinite(seconds) and seconds > 0.0):
                raise GainError(f"deadline must be a time > 0 [s] or None, got {seconds!r}")
        if seconds is not None and self.rule is not None and self.rule.bounded:
            ConicWorker.start()  # the process for the conic solves a step has no time for
        self._deadline = seconds
        self._projection_time = math.inf if seconds is None else (1.0 - DEADLINE_RESERVE) * seconds

    def warm_up(self, q: object | None = None, steps: int = 50) -> float:
        """Do the controller's cold work now rather than in its first real steps: a bounded
        rule's solvers, run on points outside its set (each body's face solves and the conic
        solver, whose first calls load code and fill caches; with a :attr:`deadline`, each
        body's conic problem also set up and solved once by the process that takes the conic
        solves a step has no time for), and ``steps`` steps at the
        posture ``q`` (default the robot's reference) with a small moving desired motion; then
        the controller is reset to where it was before the call (its initial estimate kept).
        Returns the slowest of the last ten warm-up steps [s], what a steady step costs here
        (0.0 for ``steps`` = 0). The arm runner calls it before the first cycle."""
        robot = self.robot
        q = robot.q_reference if q is None else as_vector(q, robot.nq, "q")
        theta = self._theta_reset.copy()
        rule = self.rule
        if rule is not None and rule.bounded:
            rng = np.random.default_rng(0)
            for scale in (0.5, 4.0, 0.5, 4.0):  # twice each: a deferred conic solve runs
                y = theta + scale * (np.abs(theta) + 1.0) * rng.standard_normal(theta.size)
                rule.start_step()
                rule.project(y, theta)
            cset = getattr(rule, "set", None)
            if self._deadline is not None and cset is not None and ConicWorker.wait_ready():
                cset.warm_worker(y, rule.S)  # the process's first solve of each body's problem
        z = np.zeros(robot.nv)
        dq_d = np.zeros(robot.nv)
        q_d = np.array(q, dtype=float)
        took = []
        perf = time.perf_counter
        for k in range(int(steps)):
            w = 2.0 * math.pi * k / max(int(steps), 1)
            dq_d[:] = 0.01 * math.cos(w)
            q_d[:] = robot.integrate(q, 0.001 * math.sin(w) * np.ones(robot.nv))
            t0 = perf()
            self.step(k * self.dt, q, z, q_d, dq_d, z)
            took.append(perf() - t0)
        self.reset(theta)
        return max(took[-10:]) if took else 0.0

    @abc.abstractmethod
    def _reset_state(self, theta_hat: np.ndarray) -> None:
        """Set the law's adaptive state ``self.state`` (an :class:`AdaptiveState`), whose
        fields the increments returned by :meth:`_compute` advance, by name."""

    def _make_rule(self, adaptation: Adaptation | str | None, K: np.ndarray, dt: float) -> Gradient:
        """The adaptation rule of a Θ-adapting law with gain ``K`` and sample time ``dt``
        (before ``super().__init__``)."""
        if adaptation is None or (isinstance(adaptation, str) and adaptation == "gradient"):
            adaptation = Adaptation(names=self.params.names)
        if not isinstance(adaptation, Adaptation):
            raise ParameterError(
                f"adaptation must be 'gradient' or an Adaptation (make_controller(..., "
                f"adaptation='projection') builds one with its bounds), got {adaptation!r}"
            )
        self.adaptation = adaptation
        dt = as_finite_scalar(dt, "dt")  # checked again, with its sign, by __init__
        return adaptation.build(np.asarray(K, dtype=float), self.params.theta(), dt)

    def _estimate_theta(self) -> np.ndarray:
        """The parameter estimate that :meth:`estimate` reads (Θ̂; Θ_d for the combined law)."""
        th = getattr(self, "theta_hat_", None)
        if th is None:
            raise ControllerError(
                f"law {self.name!r} estimates no inertial parameters (its adaptive state is a "
                "switching gain or nothing): no estimate to read"
            )
        return th

    def estimate(self) -> dict[str, dict]:
        """For each unknown body, the current estimate as physical quantities.

        ``{body: {"estimate": BodyEstimate, "nominal": BodyEstimate, "payload": BodyEstimate}}``
        (:class:`pinadapt.model.physical.BodyEstimate`: mass [kg], centre of mass [m, body frame],
        inertia about the centre of mass [kg m²], smallest pseudo-inertia eigenvalue, whether it
        is physically consistent). ``payload`` is the estimate minus the nominal body, read the
        same way: the mass and centre of mass of an object the body picked up. Columns that are
        not unknown keep their nominal values.
        """
        from pinadapt.model.physical import read_out

        params = self.params
        if params.kind != "selection":
            raise ParameterError(
                "estimate() reads bodies out of a column selection; base parameters are "
                "combinations of several bodies (use unknown=<link> to read a body)"
            )
        pi = params.inertial_from_theta(self._estimate_theta())
        out = {}
        for b in sorted({int(c) // 10 for c in params.cols}):
            name = self.robot.body_names[b]
            blk, nom = pi[10 * b : 10 * b + 10], params.pi_nominal[10 * b : 10 * b + 10]
            out[name] = {
                "estimate": read_out(blk, name),
                "nominal": read_out(nom, name),
                "payload": read_out(blk - nom, name),
            }
        return out

    def _commit(self, tau: np.ndarray) -> None:  # noqa: B027 (an optional hook)
        """Keep what the step computed beyond the Euler increments (e.g. filter values)."""

    def signals(self) -> dict[str, np.ndarray]:
        """Copies of the signals of the last step (names in :attr:`signal_names`)."""
        return {k: np.array(getattr(self, k), dtype=float, copy=True) for k in self.signal_names}

    # ------------------------------------------------------------------ the step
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
        fresh array. Inputs are checked; a step that raises (a bad or non-finite input, a
        non-finite torque, a law's own error) advances nothing: the adaptive state, ``t``, the
        step count and the last step's signals are as before the call.
        """
        if (type(t) is not float and type(t) is not _f64_scalar) or t - t != 0.0:
            try:
                t = as_finite_scalar(t, "t")  # not a real number, NaN or infinite: raises
            except PinadaptError:
                self.failed_steps_ += 1
                raise
        nq, nv = self.nq, self.nv
        # float64 vectors of the right size pass at the cost of a few comparisons
        if not (
            type(q) is _ndarray
            and type(dq) is _ndarray
            and type(q_d) is _ndarray
            and type(dq_d) is _ndarray
            and type(ddq_d) is _ndarray
            and q.dtype is _f64
            and dq.dtype is _f64
            and q_d.dtype is _f64
            and dq_d.dtype is _f64
            and ddq_d.dtype is _f64
            and q.shape == q_d.shape == (nq,)
            and dq.shape == dq_d.shape == ddq_d.shape == (nv,)
        ):
            try:
                q, dq = as_vector(q, nq, "q"), as_vector(dq, nv, "dq")
                q_d, dq_d = as_vector(q_d, nq, "q_d"), as_vector(dq_d, nv, "dq_d")
                ddq_d = as_vector(ddq_d, nv, "ddq_d")
            except PinadaptError:  # refused for its shape or its values: a failed step too
                self.failed_steps_ += 1
                raise
        t_start = _clock()
        before = self._take(self)
        rule = self._bounded
        if rule is not None:
            rule.start_step(None if self._deadline is None else t_start + self._projection_time)
        try:
            tau, increments = self._step(q, dq, q_d, dq_d, ddq_d)
            # a non-finite input or state reaches τ, so one dot product checks it (q̈_d too,
            # through v̇, for a law whose τ does not use it); the increments are checked too
            # every 64 steps (one can overflow while τ is finite)
            if (
                not math.isfinite(tau.dot(tau))
                or (self._dv_unused and not math.isfinite(self.dv.dot(self.dv)))
                or (self.steps_ % 64 == 0 and not self._all_finite(increments, self._state_names))
            ):
                self._diagnose(t, q, dq, q_d, dq_d, ddq_d, tau)
        except Exception as exc:
            self._signals.restore(self, before)
            self.failed_steps_ += 1
            if isinstance(exc, PinadaptError):
                raise
            # only a PinadaptError leaves a step: a loop on the arm catches one family
            raise ControllerError(
                f"law {self.name!r} failed at t = {t}: {type(exc).__name__}: {exc}; the "
                "adaptive state was not advanced"
            ) from exc
        self.state.advance(increments, self._state_names)
        self._commit(tau)
        self.t = float(t)
        self.steps_ += 1
        self.tau = tau
        if rule is not None and rule.end_step(self._estimate_theta()) and self._deadline:
            self.deadline_misses_ += 1
        took = _clock() - t_start
        if self._deadline is not None and took > self._deadline:
            self.overruns_ += 1
        if took > self.slowest_step_:
            self.slowest_step_ = took
            self.slowest_at_ = self.t
        return tau

    def applied(self, tau: object) -> None:
        """Tell the controller the torque the arm received over the last step's sample, when it
        is not the one :meth:`step` returned: scaled by a start-up ramp, clipped at the effort
        limits, rate limited, held after a lost cycle. The laws whose estimator predicts the
        torque (``indirect``, ``composite``, the combined laws' Θ_d) filter this one instead,
        so that what the loop did to the torque is not read as a model error; for the others it
        changes nothing. :func:`pinadapt.arm.run` calls it every cycle; :func:`~pinadapt.sim.simulate`
        does not (its plant receives the step's torque, or a scenario's lag and limits as the
        unknown parts of the plant).

        ``tau`` has size nv, in the controller's convention (the whole rigid-body torque,
        including any gravity the arm adds itself). Raises
        :class:`~pinadapt.errors.ControllerError` before the first step after a reset.
        """
        if not (type(tau) is _ndarray and tau.dtype is _f64 and tau.shape == (self.nv,)):
            tau = as_vector(tau, self.nv, "tau")
        elif not math.isfinite(tau.dot(tau)):
            tau = as_vector(tau, self.nv, "tau")  # raises, naming the entry
        if self.steps_ == 0:
            raise ControllerError(
                "applied() names the torque the arm received for the last step, and no step "
                "has been taken since the controller's reset"
            )
        if self.predictor is not None:
            self.predictor.applied(tau)

    def diagnostics(self) -> dict:
        """What the controller did since its reset, for a user to read and a Result to keep:
        ``steps``, ``failed_steps`` (steps that raised and advanced nothing), the slowest
        step's wall time ``slowest_step_s`` and its time ``slowest_step_at``, and for a law
        that adapts Θ̂, its rule's report (``rule``; for a bounded rule the binding
        ``projections``, how each was solved — ``kept_face``, ``face``, ``conic``,
        ``polished`` —, ``budget_misses``: steps whose projection ran out of its work and took
        the closed-form point of the set instead, ``missed_steps``: the steps with at least one such body, and
        ``held``: each bound Θ̂ sat at with the share of the steps), and with a
        :attr:`deadline` (``deadline``, its value now), ``deadline_misses`` (the missed steps
        while one was set) and ``deadline_overruns`` (steps that took longer than it)."""
        out = {
            "law": self.name,
            "steps": int(self.steps_),
            "failed_steps": int(self.failed_steps_),
            "slowest_step_s": float(self.slowest_step_),
            "slowest_step_at": float(self.slowest_at_),
            "deadline": self._deadline,
        }
        out["deadline_misses"] = int(self.deadline_misses_)
        out["deadline_overruns"] = int(self.overruns_)
        if self.rule is not None:
            out.update(self.rule.diagnostics())
        return out

    def _step(self, q, dq, q_d, dq_d, ddq_d):
        # errors of §3.1: q̃, v = q̇_d − Λ q̃, s = q̇ − v
        e = q - q_d if self._euclidean else pin.difference(self._model, q_d, q)
        de = dq - dq_d
        lam = self._lam
        if lam is not None:
            s = de + lam * e
            dv = ddq_d - lam * de
        else:
            L = self.gains.Lambda
            s = de + L.dot(e)
            dv = ddq_d - L.dot(de)
        self.e, self.de, self.s, self.dv = e, de, s, dv
        self.v = dq - s
        return self._compute(q, dq, q_d, dq_d, ddq_d)

    @staticmethod
    def _all_finite(increments: AdaptiveState, names: tuple[str, ...]) -> bool:
        # x·x is finite only if every entry is (the step's hot dot product, not a cold ufunc);
        # an overflow of finite entries is told apart by the exact test
        for n in names:
            x = getattr(increments, n).ravel()
            if not math.isfinite(x.dot(x)) and not np.isfinite(x).all():
                return False
        return True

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
            f"law {self.name!r} produced a non-finite torque or adaptive state at t = {t}: "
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
        return self.gains.P_cc.dot(self.e) - self.gains.K.dot(self.s)

    @abc.abstractmethod
    def _compute(
        self, q: np.ndarray, dq: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Return τ and the increments dt·ẋ of ``self.state`` over the sample, as an
        :class:`AdaptiveState` of the same fields (the laws fold dt into their gains once, at
        construction)."""

    def options(self) -> dict:
        """The options that made this controller (JSON-serialisable)."""
        return {
            "law": self.name,
            "dt": self.dt,
            "theta0": self.theta0.tolist(),
            "deadline": self._deadline,
            **self.gains.to_dict(),
            **self._adaptation_options(),
        }

    def _adaptation_options(self) -> dict:
        spec = getattr(self, "adaptation", None)
        if spec is None:
            return {}
        if spec.kind == "gradient":
            return {"adaptation": "gradient"}
        out = spec.to_dict()
        gamma = getattr(getattr(self, "rule", None), "gamma", None)
        if spec.kind == "bregman" and gamma is not None:  # the γ resolved at construction
            out["bregman_gamma"] = np.asarray(gamma, dtype=float).tolist()
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, robot={self.robot.name!r}, p={self.p})"
