"""The loop that runs a controller on an arm: one cycle per arm period, and every way out safe.

Each cycle, :func:`~pinadapt.arm.run` reads the arm (blocking until it sends its state), takes the
reference's sample for the arm's clock, has the controller step, takes off the weight the arm
adds itself, scales the torque by the start-up ramp, clips it at the arm's effort limits and
its change at the arm's torque-rate limit (both counted, never silent), writes it, tells the
controller what the arm received (:meth:`~pinadapt.Controller.applied`: a law that
predicts the torque must not read the ramp or a limit as a model error), and records the
cycle. Before the first cycle the controller is warmed up (its solvers set up, its first
projections and steps done, then reset), so that the first real cycle costs what a steady one
does; the reference must start where the arm is, at rest.

The run ends at ``T``, or early, always the same way: the torque is ramped out from the last
good command (the arm then holds itself), the motion is ended, the arm disconnected, the record
so far kept (and saved when ``out`` is given), and an :class:`~pinadapt.errors.ArmError` naming
the cause is raised. The causes: the arm's own error (a reflex, the connection lost), an
exception in the controller's step, a non-finite torque, the loop falling behind the arm
(``overruns`` of the last 2 × ``overruns`` cycles computed longer than the period: the runner
stops before the arm would), a stall of the loop (``lost_in_a_row`` of the arm's cycles lost in
a row, read from its clock: again before the arm's own limit), a joint faster than
``velocity_guard`` of its limit, a live reference that went stale, SIGINT or SIGTERM. A cycle
whose compute took longer than ``budget`` (a share of the period) is an overrun, counted. A
controller without a :attr:`~pinadapt.Controller.deadline` gets ``budget`` × the
period as its step's deadline for the run (its own is restored after it).

The garbage collector is paused for the loop, the process's memory locked (``mlockall``, where
the system allows it: the Result's options say whether it did), BLAS held to one thread for the
run (:func:`~pinadapt.control.threads.one_blas_thread`: a small solve handed to threads that a
busy machine does not schedule took milliseconds), and the cycle writes into arrays made before
it.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pinadapt.arm.interface import Arm
from pinadapt.arm.live import LiveReference
from pinadapt.control.laws.base import Controller
from pinadapt.control.record import SignalRecorder, final_estimate, result_names
from pinadapt.control.threads import blas_threads, one_blas_thread
from pinadapt.errors import ArmError, ParameterError, PinadaptError
from pinadapt.interrupts import Interrupts
from pinadapt.results import Result, compute_metrics
from pinadapt.validation import as_finite_scalar

__all__ = ["RUN_DEFAULTS", "run"]

#: The runner's defaults (each a keyword of :func:`~pinadapt.arm.run`): the start-up ramp [s] (short: while
#: it scales the law's torque, the arm sags under a load the law is still learning and an
#: adaptive estimate winds up, then overshoots; the torque-rate limit keeps the start bumpless
#: on its own); the ramp-out [s]; ``overruns``: a run stops when that many of the last twice
#: as many cycles computed longer than the period (the loop falls behind the arm: the FCI
#: stops after 20 lost cycles, the runner first); ``lost_in_a_row``: a run stops when the arm's
#: clock has jumped past that many of its states in a row without an answer (a stall of the
#: loop: the FCI stops at 20, the runner first, with the room one more late answer needs); the
#: share of a joint's velocity limit that
#: stops a run; how far [rad] the reference may start from the measured posture; the compute
#: budget as a share of the period (a cycle over it is an overrun, counted); the age [s] past
#: which a live reference is stale; the warm-up steps.
RUN_DEFAULTS = {
    "ramp": 0.02,
    "ramp_out": 0.1,
    "overruns": 10,
    "lost_in_a_row": 15,
    "velocity_guard": 0.9,
    "start_tolerance": 1e-3,
    "budget": 0.5,
    "stale_after": 0.05,
    "warm_up": 50,
}
#: one epsilon inside the arm's torque-rate limit, as libfranka's own limiter keeps it
RATE_MARGIN = 1.0 - 1e-6
#: the causes a run can stop for other than the arm's own reflex (``signal_<NAME>`` too): the
#: runner's guards and watchdog, the arm's interface, and errors of the loop itself
STOP_CAUSES = (
    "wrong_arm",
    "arm_error",
    "arm_refused",
    "connection_lost",
    "non_finite_torque",
    "internal_error",
    "lost_cycles",
    "stale_reference",
    "step_error",
    "overruns",
    "velocity_guard",
)


class _Stop(Exception):
    """Ends the loop: ``cause`` names why; ``arm_error`` is the arm's own error name."""

    def __init__(self, cause: str, message: str, arm_error: str = "") -> None:
        super().__init__(message)
        self.cause = cause
        self.arm_error = arm_error


def _reference_arrays(controller, reference, q0, times):
    """The reference sampled at the cycles' times, starting where the arm is, at rest."""
    robot = controller.robot
    if reference is None:  # hold the measured posture
        n = times.size
        return np.tile(q0, (n, 1)), np.zeros((n, robot.nv)), np.zeros((n, robot.nv)), 0.0, 0.0
    if not hasattr(reference, "sample") and callable(reference):
        reference = reference(q0.copy())
    if not hasattr(reference, "sample"):
        raise ParameterError(
            "reference must be None (hold the measured posture), a reference with "
            "sample(robot, times), or a function of the measured posture that makes one, got "
            f"{type(reference).__name__}"
        )
    Q, dQ, ddQ = (np.asarray(a, dtype=float) for a in reference.sample(robot, times))
    gap = float(np.abs(robot.difference(Q[0], q0)).max())
    speed = float(np.abs(dQ[0]).max())
    return Q, dQ, ddQ, gap, speed


def run(
    arm: Arm,
    controller: Controller,
    reference: object = None,
    *,
    T: float,
    out: str | Path | None = None,
    ramp: float = RUN_DEFAULTS["ramp"],
    ramp_out: float = RUN_DEFAULTS["ramp_out"],
    overruns: int = RUN_DEFAULTS["overruns"],
    lost_in_a_row: int = RUN_DEFAULTS["lost_in_a_row"],
    velocity_guard: float = RUN_DEFAULTS["velocity_guard"],
    start_tolerance: float = RUN_DEFAULTS["start_tolerance"],
    budget: float = RUN_DEFAULTS["budget"],
    stale_after: float = RUN_DEFAULTS["stale_after"],
    warm_up: int = RUN_DEFAULTS["warm_up"],
    dry_run: bool = False,
    progress: Callable[[dict], None] | None = None,
    options: dict | None = None,
) -> Result:
    """Run ``controller`` on ``arm`` for ``T`` seconds of the arm's clock; the run as a
    :class:`~pinadapt.results.Result` (see the module docstring for the cycle and the ways
    out).

    ``reference``: None to hold the measured posture; a reference (``sample(robot, times)``)
    that starts at the measured posture, at rest; a function of the measured posture that
    returns one; or a :class:`~pinadapt.arm.LiveReference` that another thread feeds.
    ``controller.dt`` must be the arm's period. ``dry_run`` does the whole start-up (connect,
    read, reference, warm-up, the first torque computed) and commands nothing. ``progress`` is
    called about twice a second with the run so far (cycles, lost cycles, slowest step, largest
    error). ``options`` are stored in the Result beside the run's own.
    """
    T = as_finite_scalar(T, "T")
    if not T > 0.0:
        raise ParameterError(f"T must be positive, got {T} s")
    if not isinstance(controller, Controller):
        raise ParameterError(
            f"run takes a pinadapt controller (make_controller), got {type(controller).__name__}"
        )
    if not 0.0 < velocity_guard <= 1.0:
        raise ParameterError(f"velocity_guard must be in (0, 1], got {velocity_guard}")
    if int(overruns) < 1:
        raise ParameterError(f"overruns must be at least 1, got {overruns}")
    if isinstance(lost_in_a_row, bool) or int(lost_in_a_row) < 1:
        raise ParameterError(f"lost_in_a_row must be at least 1, got {lost_in_a_row!r}")
    period = float(arm.period)
    if abs(controller.dt - period) > 1e-9 * period:
        raise ParameterError(
            f"the controller was made for dt = {controller.dt} s and the arm's period is "
            f"{period} s: make it with make_controller(..., dt={period})"
        )
    robot = controller.robot
    record = _Record(robot, controller, math.floor(T / period + 1e-9) + 1)
    stop: _Stop | None = None
    started = locked = False
    handlers = Interrupts()
    own_deadline = controller.deadline
    if own_deadline is None:  # the step's budget is the arm's: restored after the run
        controller.deadline = float(budget) * period
    threads = contextlib.ExitStack()  # one BLAS thread for the run, restored after it
    threads.enter_context(one_blas_thread())
    try:
        state = arm.connect()
        if state.q.size != robot.nq or state.dq.size != robot.nv:
            raise _Stop(
                "wrong_arm",
                f"the arm has nq = {state.q.size}, nv = {state.dq.size}; the controller's robot "
                f"{robot.name!r} has nq = {robot.nq}, nv = {robot.nv}",
            )
        if state.error:
            raise _Stop("arm_error", f"the arm is in error: {state.error}", state.error)
        q0 = state.q.copy()
        live = reference if isinstance(reference, LiveReference) else None
        if live is None:
            Q, dQ, ddQ, gap, speed = _reference_arrays(controller, reference, q0, record.times)
            if gap > start_tolerance or speed > start_tolerance:
                raise ParameterError(
                    f"the reference starts {gap:.3g} rad from the arm's posture and at "
                    f"{speed:.3g} rad/s; it must start where the arm is, at rest (within "
                    f"{start_tolerance} rad): make it from the measured posture"
                )
        else:
            live.start(q0, robot.nv)
            Q = dQ = ddQ = None
        record.options = {
            "robot": robot.name,  # what playback and identification remake the arm from
            "urdf": str(robot.urdf_path) if robot.urdf_path else None,
            "locked_joints": list(robot.locked_joints),
            "armature": np.asarray(robot.model.armature, dtype=float).tolist(),
            **(options or {}),
            **arm.describe(),
            "controller": controller.options(),
            "T": T,
            "run": {
                "ramp": ramp,
                "ramp_out": ramp_out,
                "overruns": int(overruns),
                "lost_in_a_row": int(lost_in_a_row),
                "velocity_guard": velocity_guard,
                "budget": budget,
                "step_deadline": controller.deadline,
                "warm_up": int(warm_up),
                "dry_run": bool(dry_run),
                "blas_threads": blas_threads(),
            },
            "q0": q0.tolist(),
            "reference": "live" if live is not None else _describe(reference),
        }
        if dry_run:
            record.warm_step = controller.warm_up(q0, steps=int(warm_up))
            tau = controller.step(0.0, q0, state.dq, *_sample(Q, dQ, ddQ, live, 0, 0.0))
            if not np.isfinite(tau).all():
                raise _Stop("non_finite_torque", f"the first torque is not finite: {tau}")
            record.first_tau = tau
            controller.reset()
            _quiet_stop(arm)
            return record.finish("ok", "dry run: nothing commanded", arm, out)
        handlers.install()
        record.options["run"]["memory_locked"] = locked = _lock_memory()
        gc.disable()
        limits = {
            "ramp": float(ramp),
            "overruns": int(overruns),
            "lost_in_a_row": int(lost_in_a_row),
            "velocity_guard": float(velocity_guard),
            "budget": float(budget),
            "stale_after": float(stale_after),
        }
        # everything the cycles write into is made here: with the pages locked a new array is
        # faulted in and zeroed as it is made (the watchdog's ring of 2 × 10⁶ cycles took
        # 10 ms), which after the arm's start would be cycles it never got an answer for
        cycles = _cycles(arm, controller, record, (Q, dQ, ddQ, live), handlers, limits, progress)
        # the last thing before the arm's first cycle, so that nothing in between (locking
        # the pages touches every one of them) leaves the step's code and data cold again
        record.warm_step = controller.warm_up(q0, steps=int(warm_up))
        arm.start()
        started = True
        cycles()
    except _Stop as exc:
        stop = exc
    except ArmError as exc:
        stop = _Stop(exc.cause or "arm_error", str(exc), exc.reflex)
    except PinadaptError as exc:
        if not started:  # refused before commanding anything: the error itself
            _quiet_stop(arm)
            raise
        stop = _Stop("internal_error", f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # a driver's or a controller's bug: still a safe stop
        stop = _Stop("internal_error", f"{type(exc).__name__}: {exc}")
    finally:
        handlers.restore()
        controller.deadline = own_deadline
        try:
            if stop is not None and started and not stop.arm_error:
                _ramp_out(arm, record, ramp_out, period)  # still within the loop's conditions
        finally:
            gc.enable()
            if locked:
                _unlock_memory()
            threads.close()
    if stop is not None:
        _quiet_stop(arm)
        result = record.finish(stop.arm_error or stop.cause, str(stop), arm, out)
        raise ArmError(
            f"the run stopped at t = {record.t_last():.3f} s: {stop}",
            cause=stop.cause,
            reflex=stop.arm_error,
            result=result,
        )
    _quiet_stop(arm)
    return record.finish("ok", "", arm, out)


def _describe(reference) -> object:
    if reference is None:
        return "hold"
    to_dict = getattr(reference, "to_dict", None)
    return to_dict() if to_dict is not None else type(reference).__name__


def _sample(Q, dQ, ddQ, live, k, t):
    if live is not None:
        return live.sample(t)
    return Q[k], dQ[k], ddQ[k]


def _cycles(arm, controller, record, reference, handlers, opts, progress):
    """The cycles, as a call made ready before the arm starts (every array they write into
    made here); the call raises _Stop to end early."""
    Q, dQ, ddQ, live = reference
    n = record.n
    period = record.period
    nv = controller.robot.nv
    g = np.zeros(nv)
    cmd = np.zeros(nv)
    prev = np.zeros(nv)  # what the arm holds before the first command: nothing of ours
    eff = arm.limits.effort
    dmax = arm.limits.torque_rate * (period * RATE_MARGIN)
    limits = arm.limits
    guard = opts["velocity_guard"]
    v_lo, v_hi = np.empty(nv), np.empty(nv)
    lo, hi = np.empty(nv), np.empty(nv)
    ramp = opts["ramp"]
    budget = opts["budget"] * period
    max_late = opts["overruns"]
    max_lost = opts["lost_in_a_row"]
    stale = opts["stale_after"]
    recent = np.zeros(2 * max_late, dtype=np.int64)  # the last cycles: late or not, a ring
    perf = time.perf_counter
    isfinite = math.isfinite
    adds_gravity = arm.adds_gravity
    mag = np.empty(nv)  # scratch: no array is made in a cycle
    got = np.empty(nv)
    mask = np.empty(nv, dtype=bool)

    def over(a, b) -> bool:
        np.greater(a, b, out=mask)
        return bool(mask.any())

    def run() -> None:
        lost_run = 0  # the arm's states missed in a row (its clock jumped past them)
        next_report = perf() + 0.5
        behind, slot = 0, 0
        t0 = None
        k_prev = -1
        while True:
            st = arm.read()
            if t0 is None:
                t0 = st.t
            t = st.t - t0
            k = int(t / period + 0.5)
            if k <= k_prev:  # the arm's clock did not advance: a repeated state
                k = k_prev + 1
            if st.error:  # the cycles its clock jumped past before it stopped count as lost
                record.lost += k - k_prev - 1
                raise _Stop("arm_error", f"the arm reports {st.error}", st.error)
            if k >= n:  # the end: this cycle's answer ends the motion with the last command
                arm.write(prev, last=True)
                return
            skipped = k - k_prev - 1
            k_prev = k
            if skipped:
                record.lost += skipped
                lost_run += skipped
                if lost_run >= max_lost:
                    raise _Stop(
                        "lost_cycles",
                        f"{lost_run} of the arm's cycles lost in a row (its clock jumped past states "
                        f"the loop never answered; the limit is {max_lost}): the loop stalled",
                    )
            else:
                lost_run = 0
            if handlers.caught:
                raise _Stop(f"signal_{handlers.caught}", f"{handlers.caught} received")
            begin = perf()
            if live is not None:
                age = live.age()
                if age > stale:
                    raise _Stop(
                        "stale_reference",
                        f"the live reference is {age:.3f} s old (limit {stale} s)",
                    )
                q_d, dq_d, ddq_d = live.sample(t)
            else:
                q_d, dq_d, ddq_d = Q[k], dQ[k], ddQ[k]
            try:
                tau = controller.step(t, st.q, st.dq, q_d, dq_d, ddq_d)
            except Exception as exc:  # a step's every error stops the arm safely
                raise _Stop(
                    "step_error", f"the controller's step raised {type(exc).__name__}: {exc}"
                ) from None
            if not isfinite(float(tau.dot(tau))):  # one product carries any NaN or inf
                raise _Stop("non_finite_torque", f"the controller's torque is not finite: {tau}")
            if adds_gravity:
                arm.gravity(st.q, g)
                np.subtract(tau, g, out=cmd)
            else:
                cmd[:] = tau
            if t < ramp:  # the start-up ramp: from what the arm holds to the law's torque
                x = t / ramp
                np.multiply(cmd, x * x * (3.0 - 2.0 * x), out=cmd)
            np.abs(cmd, out=mag)
            clipped = over(mag, eff)
            if clipped:
                np.clip(cmd, -eff, eff, out=cmd)
            np.subtract(prev, dmax, out=lo)
            np.add(prev, dmax, out=hi)
            limited = over(lo, cmd) or over(cmd, hi)
            if limited:
                np.clip(cmd, lo, hi, out=cmd)
            arm.write(cmd)
            prev[:] = cmd
            # what the arm received, in the controller's convention: a law that predicts the
            # torque must not read the ramp, a clip or the rate limit as a model error
            if adds_gravity:
                np.add(cmd, g, out=got)
                controller.applied(got)
            else:
                controller.applied(cmd)
            took = perf() - begin
            record.take(k, t, st, q_d, dq_d, ddq_d, tau, cmd, took, clipped, limited)
            if took > budget:
                record.overruns += 1
            # falling behind: of the last 2N cycles, N computed longer than the period (a single
            # stall of the machine is one late cycle: the arm skips the states it missed)
            late = took > period
            behind += late - recent[slot]
            recent[slot] = late
            slot = (slot + 1) % recent.size
            if behind >= max_late:
                raise _Stop(
                    "overruns",
                    f"{behind} of the last {recent.size} cycles computed longer than the period "
                    f"{period * 1e3:.3g} ms: the loop falls behind the arm",
                )
            limits.velocity_bounds(st.q, v_lo, v_hi)  # the arm's envelope at q
            np.multiply(v_lo, guard, out=v_lo)
            np.multiply(v_hi, guard, out=v_hi)
            if over(st.dq, v_hi) or over(v_lo, st.dq):
                j = int(np.argmax(np.maximum(st.dq - v_hi, v_lo - st.dq)))
                raise _Stop(
                    "velocity_guard",
                    f"joint {controller.robot.joint_names[j]!r} at {st.dq[j]:.3g} rad/s, past "
                    f"{guard:g} of what the arm allows there [{v_lo[j] / guard:.3g}, "
                    f"{v_hi[j] / guard:.3g}] rad/s",
                )
            if progress is not None and begin > next_report:
                next_report = begin + 0.5
                progress(record.live())

    return run


def _ramp_out(arm, record, seconds, period) -> None:
    """From the last command to nothing over ``seconds``, rate-limited, then end the motion;
    a failure on the way ends it where it is (the arm holds itself)."""
    last = record.last_sent()
    steps = max(1, round(seconds / period))
    dmax = arm.limits.torque_rate * (period * RATE_MARGIN)
    cmd = last.copy()
    try:
        for i in range(steps):
            arm.read()
            target = last * (1.0 - (i + 1) / steps)
            np.clip(target, cmd - dmax, cmd + dmax, out=cmd)
            arm.write(cmd, last=i == steps - 1)
    except Exception:  # (the arm is gone or faulted: stop() below hands it over)
        pass


def _libc():
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name, use_errno=True) if name else None


def _lock_memory() -> bool:
    """Lock the process's pages in memory for the loop (``mlockall``), as a real-time loop
    should: a page of code or data the kernel reclaimed would cost the cycle that touches it a
    read from disk. Best effort: False where the system refuses (no privilege, no libc)."""
    try:
        libc = _libc()
        return bool(libc) and libc.mlockall(1 | 2) == 0  # MCL_CURRENT | MCL_FUTURE
    except (OSError, AttributeError):
        return False


def _unlock_memory() -> None:
    try:
        _libc().munlockall()
    except (OSError, AttributeError):
        pass


def _quiet_stop(arm) -> None:
    try:
        arm.stop()
    except Exception:  # (stop never raises; a driver that does is ignored here)
        pass


class _Record:
    """Every cycle's row, in arrays made before the loop."""

    def __init__(self, robot, controller, n: int) -> None:
        self.n = n
        self.robot = robot
        self.controller = controller
        self.period = controller.dt
        self.times = np.arange(n) * controller.dt
        nq, nv = robot.nq, robot.nv
        self.t = np.full(n, np.nan)
        self.q = np.full((n, nq), np.nan)
        self.dq = np.full((n, nv), np.nan)
        self.q_d = np.full((n, nq), np.nan)
        self.dq_d = np.full((n, nv), np.nan)
        self.ddq_d = np.full((n, nv), np.nan)
        self.tau = np.full((n, nv), np.nan)
        self.tau_meas = np.full((n, nv), np.nan)
        self.tau_sent = np.full((n, nv), np.nan)
        self.step_time = np.full(n, np.nan)
        self.success = np.full(n, np.nan)
        self.clipped = np.zeros(n, dtype=bool)
        self.limited = np.zeros(n, dtype=bool)
        self.filled = np.zeros(n, dtype=bool)
        self.signals = SignalRecorder(controller, n, controller.signal_names)
        self.lost = 0
        self.overruns = 0
        self.k_last = -1
        self.options: dict = {}
        self.warm_step = math.nan
        self.first_tau = None
        self.wall0 = time.perf_counter()

    def take(self, k, t, st, q_d, dq_d, ddq_d, tau, sent, took, clipped, limited) -> None:
        self.t[k] = t
        self.q[k] = st.q
        self.dq[k] = st.dq
        self.q_d[k] = q_d
        self.dq_d[k] = dq_d
        self.ddq_d[k] = ddq_d
        self.tau[k] = tau
        self.tau_meas[k] = st.tau
        self.tau_sent[k] = sent
        self.step_time[k] = took
        self.success[k] = st.success_rate
        self.clipped[k] = clipped
        self.limited[k] = limited
        self.filled[k] = True
        self.signals.take(k)
        self.k_last = k

    def last_sent(self) -> np.ndarray:
        if self.k_last < 0:
            return np.zeros(self.robot.nv)
        return self.tau_sent[self.k_last].copy()

    def t_last(self) -> float:
        return float(self.t[self.k_last]) if self.k_last >= 0 else 0.0

    def live(self) -> dict:
        k = self.k_last
        rows = self.filled[: k + 1]
        e = np.abs(self.q[: k + 1][rows] - self.q_d[: k + 1][rows])
        return {
            "t": self.t_last(),
            "cycles": int(rows.sum()),
            "lost_cycles": int(self.lost),
            "slowest_step": float(np.nanmax(self.step_time[: k + 1])) if k >= 0 else 0.0,
            "largest_error": float(e.max()) if e.size else 0.0,
            "success_rate": float(self.success[k]) if k >= 0 else 1.0,
        }

    def finish(self, status: str, message: str, arm, out) -> Result:
        rows = np.flatnonzero(self.filled)
        robot = self.robot
        e = (
            np.array(
                [
                    robot.difference(qd, q)
                    for q, qd in zip(self.q[rows], self.q_d[rows], strict=True)
                ]
            )
            if rows.size
            else np.zeros((0, robot.nv))
        )
        signals = self.signals.arrays(rows)
        signals.update(
            tau_sent=self.tau_sent[rows],
            step_time=self.step_time[rows, None],
            success_rate=self.success[rows, None],
            clipped=self.clipped[rows, None].astype(float),
            rate_limited=self.limited[rows, None].astype(float),
        )
        result = Result(
            t=self.t[rows],
            q=self.q[rows],
            dq=self.dq[rows],
            q_d=self.q_d[rows],
            dq_d=self.dq_d[rows],
            ddq_d=self.ddq_d[rows],
            e=e.reshape(-1, robot.nv),
            tau=self.tau[rows],
            tau_joint=self.tau_meas[rows],
            tau_dist=np.zeros((rows.size, robot.nv)),
            signals=signals,
            status=status,
            message=message,
            options={**self.options, "kind": "arm"},
            wall_time=time.perf_counter() - self.wall0,
            names=result_names(robot, self.controller.params),
        )
        metrics = compute_metrics(result)
        metrics.update(self._arm_metrics(rows))
        result.metrics = metrics
        result.estimate = final_estimate(self.controller)
        result.diagnostics = self.controller.diagnostics()
        run = self.options.get("run", {})
        if "step_deadline" in run:  # the run's, whatever the controller has after it
            result.diagnostics["deadline"] = run["step_deadline"]
        if out is not None:
            result.save(out)
        return result

    def _arm_metrics(self, rows) -> dict:
        steps = self.step_time[rows]
        after = self.t[rows] >= float(self.options.get("run", {}).get("ramp", 0.0))
        rate = self.success[rows][after] if after.any() else self.success[rows]
        n = max(rows.size, 1)
        pct = (lambda p: float(np.percentile(steps, p))) if steps.size else (lambda p: math.nan)
        return {
            "cycles": int(rows.size),
            "lost_cycles": int(self.lost),
            "command_success_rate": float(np.mean(rate)) if rate.size else math.nan,
            "step_median": pct(50),
            "step_p999": pct(99.9),
            "step_max": float(steps.max()) if steps.size else math.nan,
            "first_step": float(steps[0]) if steps.size else math.nan,
            "warm_up_step": float(self.warm_step),
            "overruns": int(self.overruns),
            "clipped_share": float(self.clipped[rows].sum() / n),
            "rate_limited_share": float(self.limited[rows].sum() / n),
        }
