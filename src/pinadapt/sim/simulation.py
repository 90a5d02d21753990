"""Sampled-data simulation: a controller called every dt, its torque held, the plant integrated.

The plant is its own model — the truth: a :class:`~pinadapt.model.robot.Robot` plus events, never the
controller's model. Between samples the plant's state (q, q̇) is integrated by classical RK4
with ``substeps`` steps per sample (default 2, h = 1 ms at dt = 2 ms); the actuator state of
(84), η Ż = −Z + U with U held, is integrated exactly inside each RK4 stage. The integration
error is tested in ``tests/test_sim.py``: over a 20 s free swing of the reference arm (τ = 0)
the energy drifts by 3·10⁻¹⁰ of the swing's energy at the default step (9·10⁻⁹ with one
substep), asserted below 10⁻⁸.

Effects, all as data in a :class:`Scenario`:

- payload pickup at a time (:class:`PayloadEvent`): the plant becomes the robot with the payload;
- disturbances (83), ``τ_d = k_v ⊙ q̇ + k_c ⊙ sgn(q̇) + d(t)`` on a schedule of
  :class:`DisturbancePhase` (see :func:`paper_disturbances` for how the printed schedule was read),
  entering (1) as D q̈ + C q̇ + G + τ_d = τ;
- unmodelled actuator dynamics (84), η Ż = −Z + U, U the controller's torque, Z the joint torque;
- optional torque saturation at the URDF's effort limits, and Gaussian measurement noise on
  q and q̇ (seeded).

A run that diverges (non-finite state, |q̇| above ``max_velocity``, or a ControllerError) stops
with ``status`` "diverged" or "failed" and keeps everything computed up to there.

Besides the law's own signals, a Result records ``V``, the Lyapunov function (5) of the sample,
½ sᵀ D(q) s + ½ q̃ᵀ P_cc q̃, with the plant's true inertia (the controller cannot know it).
"""

from __future__ import annotations

import math
import os
import time
import warnings

import numpy as np
import pinocchio as pin

from pinadapt.control.laws.base import Controller
from pinadapt.control.record import SignalRecorder, final_estimate, result_names
from pinadapt.control.threads import one_blas_thread
from pinadapt.errors import (
    BoundWarning,
    ControllerError,
    ParameterError,
    PinadaptError,
    riding_message,
)
from pinadapt.model.robot import Robot
from pinadapt.results import Result, compute_metrics
from pinadapt.sim.arm_loop import ArmLoop
from pinadapt.sim.engines import Engine, make_engine
from pinadapt.sim.scenarios import Scenario
from pinadapt.validation import as_finite_scalar, as_vector


class _Sensor:
    """What the controller measures: q with noise and encoder quantisation, and q̇ either the
    true one (with noise) or a first-order filtered finite difference of the measured q."""

    def __init__(self, robot: Robot, scenario: Scenario, dt: float, rng) -> None:
        self.robot, self.sc, self.dt, self.rng = robot, scenario, float(dt), rng
        counts = int(scenario.encoder_counts)
        if counts < 0:
            raise ParameterError(f"encoder_counts must be >= 0, got {counts}")
        self.res = 2.0 * math.pi / counts if counts else 0.0
        self.cutoff = float(scenario.velocity_cutoff)
        if not math.isfinite(self.cutoff) or self.cutoff < 0:
            raise ParameterError(f"velocity_cutoff must be >= 0 rad/s, got {self.cutoff}")
        if int(scenario.delay) < 0:
            raise ParameterError(
                f"delay must be a whole number of samples >= 0, got {scenario.delay}"
            )
        self.a = math.exp(-self.cutoff * self.dt) if self.cutoff else 0.0
        self.neutral = pin.neutral(robot.model)
        self.prev = None
        self.v = np.zeros(robot.nv)

    def measure(self, q: np.ndarray, dq: np.ndarray):
        sc, model = self.sc, self.robot.model
        qm = q
        if sc.noise_q > 0:
            qm = pin.integrate(model, q, self.rng.normal(0, sc.noise_q, self.robot.nv))
        if self.res:  # each coordinate to the nearest count
            x = pin.difference(model, self.neutral, qm)
            qm = pin.integrate(model, self.neutral, np.round(x / self.res) * self.res)
        if self.cutoff:
            raw = (
                np.zeros(self.robot.nv)
                if self.prev is None
                else pin.difference(model, self.prev, qm) / self.dt
            )
            self.v = self.a * self.v + (1.0 - self.a) * raw
            self.prev = qm
            return qm, self.v.copy()
        dqm = dq + self.rng.normal(0, sc.noise_dq, self.robot.nv) if sc.noise_dq > 0 else dq
        return qm, dqm


def _check_memory(n: int, controller, T: float, dt: float) -> None:
    """Refuse a run whose recorded arrays cannot fit in this machine's memory."""
    robot = getattr(controller, "robot", None)
    nv = robot.nv if robot is not None else 1
    p = getattr(getattr(controller, "params", None), "p", 0)
    need = n * 8.0 * (14 * nv + 4 * p + 2)  # the series of a Result, signals and V
    try:
        free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not a POSIX system
        return
    if need > 0.8 * free:
        raise ParameterError(
            f"T = {T:g} s at dt = {dt:g} s is {n} samples, about {need / 2**30:.1f} GiB of "
            f"recorded arrays; this machine has {free / 2**30:.1f} GiB free: shorten T or split "
            "the run"
        )


def _warms_up(controller) -> bool:
    """A controller that keeps a wall-clock deadline and has not stepped since it was made or
    reset: its warm-up loses nothing of its state."""
    return (
        isinstance(controller, Controller)
        and controller.deadline is not None
        and controller.steps_ == 0
    )


def simulate(
    controller,
    reference=None,
    *,
    plant: Robot | None = None,
    scenario: Scenario | None = None,
    T: float = 20.0,
    q0: object | None = None,
    dq0: object | None = None,
    substeps: int = 2,
    max_velocity: float = 1e3,
    record_signals: bool = True,
    label: str = "",
    engine: str | Engine | None = None,
) -> Result:
    """Run ``controller`` against ``plant`` for ``T`` seconds and return a :class:`~pinadapt.results.Result`.

    A controller with a wall-clock ``deadline`` that has not stepped since it was made or
    reset is warmed up (:meth:`~pinadapt.Controller.warm_up`, at ``q0``) right before the
    first step, as :func:`pinadapt.arm.run` does before the arm's first cycle: the run's own
    set-up leaves the step's code and data cold otherwise, and the first step then
    costs several steady ones. A controller without a deadline is not touched (its runs
    repeat bit for bit), nor is one that has stepped (its state is the run's to continue).

    Parameters
    ----------
    controller
        Anything with ``dt`` and ``step(t, q, dq, q_d, dq_d, ddq_d) -> tau``; its ``signals()``
        (if any) are recorded each sample.
    reference
        A reference (:mod:`pinadapt.sim.reference`); default the §6 reference model on a two-joint arm,
        a multi-sine elsewhere.
    plant
        The truth before any event; default the controller's nominal robot.
    scenario
        Payload events, disturbances, actuator dynamics, saturation, noise.
    q0, dq0
        Initial state; default q_d(0) and 0 (the §6 study passes q(0) = (−π/2, 0.57)).
    engine
        What integrates the plant: ``"pinocchio"`` (default), ``"mujoco"`` (the same URDF
        compiled by MuJoCo, the mujoco extra) or an :class:`~pinadapt.sim.engines.Engine`
        (:mod:`pinadapt.sim.engines`); ``substeps`` RK4 steps per sample either way.
    """
    dt = as_finite_scalar(getattr(controller, "dt", None), "controller.dt")
    robot = plant if plant is not None else getattr(controller, "robot", None)
    if not isinstance(robot, Robot):
        raise ParameterError("simulate needs a plant Robot (or a controller that has .robot)")
    ctrl_robot = getattr(controller, "robot", None)
    if ctrl_robot is not None and ctrl_robot.joint_names != robot.joint_names:
        raise ParameterError(
            f"the controller was made for joints {ctrl_robot.joint_names}, the plant has {robot.joint_names}"
        )
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        hint = (
            " (realistic_scenario returns a pair: the Scenario and the model-error fraction)"
            if isinstance(scenario, tuple) and scenario and isinstance(scenario[0], Scenario)
            else ""
        )
        raise ParameterError(
            f"scenario must be a pinadapt.sim.Scenario, got {type(scenario).__name__}{hint}"
        )
    if reference is not None and not callable(getattr(reference, "sample", None)):
        raise ParameterError(
            "reference must be a pinadapt.sim.reference reference (with sample(robot, times)), got "
            f"{type(reference).__name__}"
        )
    period = float(scenario.period)
    if period and abs(dt - period) > 1e-9 * period:
        raise ParameterError(
            f"scenario {scenario.name!r} runs at the arm's period {period:g} s; the controller "
            f"was made for dt = {dt:g} s (make it with dt={period:g})"
        )
    T = as_finite_scalar(T, "T")
    n = round(T / dt)
    if n <= 0:
        raise ParameterError(f"T = {T} s is shorter than one sample of {dt} s")
    _check_memory(n, controller, T, dt)
    if reference is None:
        from pinadapt.sim.scenarios import default_reference

        reference = default_reference(robot)
    times = np.arange(n) * dt
    Qd, dQd, ddQd = reference.sample(robot, times)
    nq, nv = robot.nq, robot.nv
    q = Qd[0].copy() if q0 is None else as_vector(q0, nq, "q0").copy()
    dq = np.zeros(nv) if dq0 is None else as_vector(dq0, nv, "dq0").copy()
    eng = make_engine(engine, substeps)
    eng.start(robot, scenario, dt)
    rng = np.random.default_rng(scenario.seed)

    rec = {
        "q": np.full((n, nq), np.nan),
        "dq": np.full((n, nv), np.nan),
        "tau": np.full((n, nv), np.nan),
        "tau_joint": np.full((n, nv), np.nan),
        "tau_dist": np.full((n, nv), np.nan),
    }
    quiet = eng.quiet  # no τ_d in this scenario: its row stays zero
    if quiet:
        rec["tau_dist"] = np.zeros((n, nv))
    status, message = "ok", ""
    gains = getattr(controller, "gains", None)
    lyapunov = record_signals and gains is not None and hasattr(controller, "s")
    P_cc = gains.P_cc if lyapunov else None
    V = np.full((n, 1), np.nan) if lyapunov else None
    # a pinadapt law names its signals: read as attributes, no dictionary of copies a step
    names = (
        getattr(controller, "signal_names", None) if isinstance(controller, Controller) else None
    )
    recorder = SignalRecorder(controller, n, names)
    wall0 = time.perf_counter()
    k_done = 0
    sensor = _Sensor(robot, scenario, dt, rng)
    loop = ArmLoop(robot, scenario, dt)  # an arm's command loop, when the scenario has one
    tell = loop.active and callable(getattr(controller, "applied", None))
    delayed = [np.zeros(nv)] * int(scenario.delay)  # torques on their way to the plant
    limit = eng.limit  # the effort limits when the scenario saturates, else None
    demand, clipped = 0.0, 0  # the commanded torque's peak / limit; samples clipped
    with one_blas_thread():  # small BLAS calls handed to threads stall on a busy machine
        if _warms_up(controller):  # right before the first step, as the arm runner does
            controller.warm_up(q)
        for k in range(n):
            t = times[k]
            qm, dqm = sensor.measure(q, dq)  # what the controller sees
            try:
                U = controller.step(t, qm, dqm, Qd[k], dQd[k], ddQd[k])
            except ControllerError as exc:
                status, message = "failed", f"controller error at t = {t:.4f} s: {exc}"
                break
            except PinadaptError as exc:
                status, message = "failed", f"at t = {t:.4f} s: {exc}"
                break
            if limit is not None:
                over = float(np.max(np.abs(U) / limit))
                demand = max(demand, over)
                clipped += over > 1.0
            U = eng.saturate(np.asarray(U, dtype=float))
            if loop.active:  # what the runner sends, and what the arm then applies
                sent, U = loop.apply(qm, U)
                if tell:
                    controller.applied(sent)
            rec["q"][k], rec["dq"][k], rec["tau"][k] = q, dq, U
            if delayed:  # the plant gets the torque computed ``delay`` samples ago
                delayed.append(U)
                U = delayed.pop(0)
            rec["tau_joint"][k] = eng.joint_torque(U)
            if not quiet:
                rec["tau_dist"][k] = eng.disturbance_at(t, dq, q)
            if record_signals:
                recorder.take(k)
                if lyapunov:
                    # V of (5) with the plant's true inertia: ½ sᵀ D(q) s + ½ q̃ᵀ P_cc q̃
                    s_k, e_k = controller.s, controller.e
                    D = eng.mass_matrix(t, q)
                    V[k, 0] = 0.5 * s_k.dot(D).dot(s_k) + 0.5 * e_k.dot(P_cc).dot(e_k)
            k_done = k + 1
            q, dq = eng.advance(t, q, dq, U)  # the plant over [t, t + dt] with U held
            # one dot product carries a NaN or inf of q; |q̇| beyond the limit (or NaN) fails too
            if not (math.isfinite(q.dot(q)) and np.abs(dq).max() <= max_velocity):
                status = "diverged"
                message = (
                    f"the plant diverged between t = {t:.4f} and {t + dt:.4f} s "
                    f"(|dq| > {max_velocity:g} rad/s or non-finite)"
                )
                break
    wall = time.perf_counter() - wall0
    m = k_done
    truth = None
    params = getattr(controller, "params", None)
    if params is not None:
        thetas = [params.theta(r) for r in eng.robots]
        truth = np.array([thetas[eng.index(t)] for t in times[:m]])
    options = {
        "controller": controller.options()
        if hasattr(controller, "options")
        else {"law": type(controller).__name__},
        "robot": robot.name,
        "urdf": str(robot.urdf_path) if robot.urdf_path else None,
        "locked_joints": list(robot.locked_joints),
        "armature": np.asarray(robot.model.armature, dtype=float).tolist(),
        "reference": reference.to_dict(),
        "scenario": scenario.to_dict(),
        "T": T,
        "dt": dt,
        "substeps": eng.substeps,
        "engine": eng.to_dict(),
        "q0": (Qd[0] if q0 is None else np.asarray(q0, float)).tolist(),
        "dq0": (np.zeros(nv) if dq0 is None else np.asarray(dq0, float)).tolist(),
        "label": label,
    }
    e = (
        np.array([robot.difference(Qd[k], rec["q"][k]) for k in range(m)])
        if nq != nv
        else rec["q"][:m] - Qd[:m]
    )
    result = Result(
        t=times[:m],
        q=rec["q"][:m],
        dq=rec["dq"][:m],
        q_d=Qd[:m],
        dq_d=dQd[:m],
        ddq_d=ddQd[:m],
        e=e,
        tau=rec["tau"][:m],
        tau_joint=rec["tau_joint"][:m],
        tau_dist=rec["tau_dist"][:m],
        signals={**recorder.arrays(m), **({"V": V[:m]} if V is not None else {})},
        theta_true=truth,
        status=status,
        message=message,
        options=options,
        wall_time=wall,
        names=result_names(robot, params),
    )
    result.metrics = compute_metrics(
        result, payload_time=eng.switch_times[0] if eng.switch_times else None
    )
    if limit is not None and m:
        # what the law asked of the drives, before they clipped it
        result.metrics["effort_demand_ratio"] = demand
        result.metrics["saturated_share"] = clipped / m
    if loop.active and m:  # counted, as the runner counts them on an arm
        result.metrics["rate_limited_share"] = loop.limited / m
        result.metrics["lost_cycles"] = float(loop.lost_cycles)
    result.estimate = final_estimate(controller)
    diag = getattr(controller, "diagnostics", None)
    result.diagnostics = diag() if callable(diag) else None
    riding = riding_message(result.diagnostics)
    if riding:
        name = getattr(controller, "name", type(controller).__name__)
        warnings.warn(f"{name}: {riding}", BoundWarning, stacklevel=2)
    return result
