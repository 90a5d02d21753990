"""The arm layer on the simulated arm: a run within the arm's limits from a bumpless start, and
every way out of a run provoked — an exception in the step, a non-finite torque, slow steps
(counted, then the watchdog), the arm's own faults, a joint too fast, a stale live reference,
SIGTERM and SIGINT, the arm's process killed — each a safe stop with an ArmError that names
the cause, nothing left running, and the run so far saved."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _running import LiveLine

import pinadapt as pa
from pinadapt.arm import ArmLimits, LiveReference, run
from pinadapt.results import Result
from pinadapt.sim.arm import SimulatedArm
from pinadapt.sim.realism import arm_reference
from pinadapt.sim.scenarios import PayloadEvent, Scenario

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3


@pytest.fixture(scope="module")
def robot():
    return pa.load_robot("ur5")


def _arm(robot, **kw):
    load = Scenario((PayloadEvent(0.0, pa.Payload.point(1.0, [0.0, 0.0, 0.05])),), name="load")
    return SimulatedArm(robot, scenario=kw.pop("scenario", load), **kw)


def _ctrl(robot, law="direct", **kw):
    return pa.make_controller(law, robot, dt=DT, payload_max=5.0, **kw)


def _reference(robot):
    return lambda q0: arm_reference(robot, base=q0, amplitude=0.1, speed=0.1)


def test_a_run_keeps_the_arms_limits_from_a_bumpless_start(robot, tmp_path):
    arm = _arm(robot, realtime=False)
    ctrl = _ctrl(robot)
    r = run(
        arm, ctrl, _reference(robot), T=1.5, out=tmp_path / "run", ramp=0.3, overruns=NO_WATCHDOG
    )
    assert r.ok and r.metrics["cycles"] == 1501 and r.metrics["lost_cycles"] == 0
    sent = r.signals["tau_sent"]
    dmax = arm.limits.torque_rate * DT
    # the first command is one rate step from nothing, and no step is larger than the limit
    assert (np.abs(sent[0]) <= dmax + 1e-12).all()
    assert (np.abs(np.diff(sent, axis=0)) <= dmax * (1 + 1e-9)).all()
    assert (np.abs(sent) <= arm.limits.effort).all()
    # the reference starts where the arm is, at rest; the arm adds its own weight
    np.testing.assert_allclose(r.q_d[0], r.q[0], atol=1e-12)
    np.testing.assert_allclose(r.dq_d[0], 0.0, atol=1e-12)
    g = pa.load_robot("ur5").G(r.q[-1])
    np.testing.assert_allclose(r.tau[-1] - sent[-1], g, rtol=1e-9, atol=1e-9)
    assert r.metrics["rms_error"] < 0.02, r.metrics["rms_error"]
    from pinadapt.results import ARM_METRICS, METRICS

    assert ARM_METRICS <= set(r.metrics) <= set(METRICS)
    back = Result.load(tmp_path / "run")
    np.testing.assert_array_equal(back.tau, r.tau)
    assert back.options["kind"] == "arm" and back.options["arm"].startswith("sim:")
    assert arm._proc is None  # the plant's process is gone


def test_lock_step_runs_repeat_bit_for_bit(robot):
    a, b = (
        run(
            _arm(robot, realtime=False),
            _ctrl(robot),
            _reference(robot),
            T=0.4,
            overruns=NO_WATCHDOG,
        )
        for _ in range(2)
    )
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.q, b.q)


def test_the_step_gets_the_arms_budget_for_the_run_and_keeps_its_own(robot):
    """A controller without a deadline runs with ``budget`` × the period as its step's (in the
    Result's options and diagnostics) and has none again after the run; one with its own keeps
    it."""
    ctrl = _ctrl(robot, adaptation="projection")
    r = run(_arm(robot, realtime=False), ctrl, _reference(robot), T=0.2, budget=0.4)
    assert r.options["run"]["step_deadline"] == pytest.approx(0.4 * DT)
    assert r.options["controller"]["deadline"] == pytest.approx(0.4 * DT)
    assert r.diagnostics["deadline"] == pytest.approx(0.4 * DT)
    assert r.diagnostics["deadline_misses"] <= r.diagnostics["missed_steps"]
    assert ctrl.deadline is None
    own = _ctrl(robot, adaptation="projection", deadline=3e-4)
    r = run(_arm(robot, realtime=False), own, _reference(robot), T=0.2)
    assert r.options["run"]["step_deadline"] == 3e-4 and own.deadline == 3e-4


def test_the_run_steps_on_one_blas_thread_and_restores_the_process(robot):
    """BLAS is held to one thread while the run steps (a small solve handed to threads a busy
    machine does not schedule took milliseconds), and the process has its own again after it,
    also after a run that stopped."""
    from pinadapt.control.threads import blas_threads

    before = blas_threads()
    ctrl = _ctrl(robot, adaptation="projection")
    seen = []
    own = ctrl.step

    def step(*a):
        if not seen:
            seen.append(blas_threads())
        return own(*a)

    ctrl.step = step
    r = run(_arm(robot, realtime=False), ctrl, _reference(robot), T=0.1)
    assert seen == [1] and r.options["run"]["blas_threads"] == 1
    assert blas_threads() == before
    ctrl.step = lambda *a: (_ for _ in ()).throw(RuntimeError("boom"))
    with pytest.raises(pa.ArmError):
        run(_arm(robot, realtime=False), ctrl, _reference(robot), T=0.1)
    assert blas_threads() == before


def test_the_controller_is_told_what_the_arm_received(robot):
    """Each cycle the runner tells the controller the torque the arm got (``applied``): the
    command after the start-up ramp and the limits, with the weight the arm adds itself. A
    law that predicts the torque (indirect) then reads no model error into the ramp."""
    ctrl = _ctrl(robot, law="indirect", adaptation="gradient")
    told = []
    own = ctrl.applied
    ctrl.applied = lambda tau: (told.append(np.array(tau, copy=True)), own(tau))[1]
    r = run(
        _arm(robot, realtime=False), ctrl, _reference(robot), T=0.5, ramp=0.2,
        overruns=NO_WATCHDOG,
    )  # fmt: skip
    assert r.ok and len(told) == r.metrics["cycles"]
    g = np.array([robot.G(q) for q in r.q[: len(told)]])
    np.testing.assert_allclose(told, r.signals["tau_sent"][: len(told)] + g, atol=1e-9)
    assert not np.allclose(told[:100], r.tau[:100])  # the ramp: not the law's torque
    assert r.metrics["rms_error"] < 0.02, r.metrics["rms_error"]


#: the runner's own watchdog of a loop falling behind measures wall time: off in the lock-step
#: tests that provoke something else, so that a stall of a loaded machine cannot stop them
NO_WATCHDOG = 10**6


def _stopped(robot, ctrl, tmp_path, reference=None, **kw) -> pa.ArmError:
    kw.setdefault("overruns", NO_WATCHDOG)
    arm = kw.pop("arm", None) or _arm(robot, realtime=kw.pop("realtime", False))
    with pytest.raises(pa.ArmError) as info:
        run(arm, ctrl, reference, T=kw.pop("T", 2.0), out=tmp_path / "run", **kw)
    err = info.value
    assert arm._proc is None and arm._conn is None  # nothing left running
    saved = Result.load(tmp_path / "run")  # the run so far, saved
    assert saved.status == (err.reflex or err.cause) and not saved.ok
    assert saved.t.size == err.result.t.size
    return err


def _failing_step(ctrl, after: float, how):
    step = ctrl.step

    def bad(t, *args):
        if t >= after:
            return how(t, *args)
        return step(t, *args)

    ctrl.step = bad
    return ctrl


def test_an_exception_in_the_step_is_a_safe_stop(robot, tmp_path):
    def boom(t, *args):
        raise RuntimeError("a bug in the law")

    err = _stopped(robot, _failing_step(_ctrl(robot), 0.2, boom), tmp_path)
    assert err.cause == "step_error" and "a bug in the law" in str(err)
    assert 0.19 <= err.result.t[-1] <= 0.2


def test_a_non_finite_torque_is_a_safe_stop(robot, tmp_path):
    err = _stopped(
        robot, _failing_step(_ctrl(robot), 0.1, lambda t, *a: np.full(6, np.nan)), tmp_path
    )
    assert err.cause == "non_finite_torque"
    assert np.isfinite(err.result.signals["tau_sent"]).all()  # nothing non-finite was sent


def test_slow_steps_are_counted_then_stop_the_run(robot, tmp_path):
    ctrl = _ctrl(robot)
    step = ctrl.step
    state = {"n": 0}

    def slow(t, *args):
        state["n"] += 1
        if t >= 0.1 and state["n"] % 50 == 0:
            time.sleep(0.002)  # one late step in fifty: counted, not stopped
        if 0.3 <= t < 0.4:
            time.sleep(0.0003)  # over the budget, within the period: counted, not stopped
        if t >= 0.5:
            time.sleep(0.002)  # every step late: the watchdog
        return step(t, *args)

    ctrl.step = slow
    err = _stopped(robot, ctrl, tmp_path, overruns=10, budget=0.2)
    assert err.cause == "overruns"
    # the isolated late ones and a hundred over the budget counted; then the loop fell behind
    assert err.result.metrics["overruns"] >= 7 + 100
    assert 0.4 <= err.result.t[-1] <= 0.55 and "falls behind" in str(err)


def test_lost_cycles_are_counted_and_twenty_in_a_row_fault_the_arm(robot, tmp_path):
    ctrl = _ctrl(robot)
    step = ctrl.step

    def late(t, *args):
        if t >= 0.3:
            time.sleep(0.03)  # thirty periods: the arm holds the last torque, then faults
        return step(t, *args)

    ctrl.step = late
    for attempt in range(3):  # a stall of this loaded machine of 20 cycles before the late
        (tmp_path / str(attempt)).mkdir()  # steps faults the arm first: run it again
        err = _stopped(robot, ctrl, tmp_path / str(attempt), realtime=True, overruns=10**6)
        if err.result.t.size and err.result.t[-1] >= 0.3 - 2 * DT:
            break
    assert err.reflex == "communication_constraints_violation"
    assert err.result.t[-1] >= 0.3 - 2 * DT, err.result.t[-1:]
    # the states the loop never saw, those the fault state jumped past included: of the arm's
    # 20 commands lost, the last is that of a state the loop read, too late
    assert err.result.metrics["lost_cycles"] >= 19


def test_a_stall_of_the_loop_stops_the_run_before_the_arm_faults(robot, tmp_path):
    """Two stalls of 9 ms in a row leave the arm without an answer for 16 cycles: the runner
    stops (``lost_in_a_row`` 15) before the arm's 20; one such stall is counted, not stopped."""
    ctrl = _ctrl(robot)
    step = ctrl.step
    calls = {}

    def stalls(t, *args):
        if 0.2 <= t < 0.21 and not calls.get("one"):
            calls["one"] = True
            time.sleep(0.009)  # one stall: 8 states missed, counted
        if t >= 0.4:
            time.sleep(0.009)  # a stall on every step: 8 + 8 in a row
        return step(t, *args)

    ctrl.step = stalls
    tries = []  # each attempt's stop, for the message should all of them fault the arm
    for attempt in range(3):  # a stall of this loaded machine longer than the arm's 20 cycles
        calls.clear()  # in one piece faults the arm before any count can: run it again
        (tmp_path / str(attempt)).mkdir()
        err = _stopped(robot, ctrl, tmp_path / str(attempt), realtime=True, overruns=10**6)
        t = err.result.t
        tries.append((str(err), t.size, float(t[-1]) if t.size else None, calls.get("one")))
        if err.reflex != "communication_constraints_violation":
            break
    assert err.cause == "lost_cycles" and err.reflex == "", tries
    assert "lost in a row" in str(err) and "the limit is 15" in str(err)
    assert 0.4 <= err.result.t[-1] <= 0.45
    # the one stall's missed states counted (about 8: fewer when the arm's own process was
    # held up in the same milliseconds, its clock then advancing less), then the 15 in a row
    t = err.result.t
    jumped = np.rint(np.diff(t) / DT).astype(int) - 1
    first = int(jumped[(t[:-1] >= 0.19) & (t[:-1] < 0.25)].sum())
    assert first >= 5, first
    assert err.result.metrics["lost_cycles"] >= first + 15, (first, err.result.metrics)
    assert err.result.options["run"]["lost_in_a_row"] == 15
    with pytest.raises(pa.ParameterError, match="lost_in_a_row must be at least 1, got 0"):
        run(_arm(robot, realtime=False), _ctrl(robot), _reference(robot), T=0.1, lost_in_a_row=0)


def test_the_simulated_arm_faults_a_torque_jump_as_the_fci_does(robot):
    arm = _arm(robot, realtime=False)
    arm.connect()
    arm.start()
    arm.read()
    arm.write(np.zeros(6))
    assert arm.read().error == ""
    arm.write(np.full(6, 5.0))  # 5 N·m in 1 ms: 5000 N·m/s
    assert arm.read().error == "controller_torque_discontinuity"
    arm.stop()


def test_a_joint_too_fast_is_a_safe_stop(robot, tmp_path):
    err = _stopped(robot, _ctrl(robot), tmp_path, _reference(robot), velocity_guard=0.005)
    assert err.cause == "velocity_guard" and "rad/s" in str(err)


def test_the_arm_faults_a_joint_past_its_limit(robot, tmp_path):
    arm = _arm(robot, realtime=False)
    lim = arm.limits
    arm.limits = ArmLimits(lim.effort, lim.torque_rate, np.full(6, 0.02))
    err = _stopped(robot, _ctrl(robot), tmp_path, _reference(robot), arm=arm, velocity_guard=1.0)
    assert err.reflex == "joint_velocity_violation"


def test_a_stale_live_reference_is_a_safe_stop(robot, tmp_path):
    live = LiveReference()

    def feed():  # fed for a while, then the feeder dies
        time.sleep(0.3)
        for _ in range(20):
            live.put(robot.q_reference)
            time.sleep(0.005)

    threading.Thread(target=feed, daemon=True).start()
    arm = _arm(robot, realtime=True, lost_limit=NO_WATCHDOG)  # only the reference ends it
    err = _stopped(robot, _ctrl(robot), tmp_path, live, arm=arm, stale_after=0.05)
    assert err.cause == "stale_reference"


def test_the_arm_process_killed_mid_run_is_a_clear_error(robot, tmp_path):
    arm = _arm(robot, realtime=True, lost_limit=NO_WATCHDOG)  # only the kill ends it
    threading.Timer(0.8, lambda: arm._proc.kill()).start()
    t0 = time.monotonic()
    err = _stopped(robot, _ctrl(robot), tmp_path, arm=arm, T=5.0)
    assert err.cause == "connection_lost"
    assert time.monotonic() - t0 < 10.0  # nothing hangs


def test_a_reference_that_does_not_start_at_the_arm_is_refused(robot):
    arm = _arm(robot, realtime=False)
    with pytest.raises(pa.ParameterError, match="must start where the arm is"):
        run(arm, _ctrl(robot), arm_reference(robot, base=robot.q_reference + 0.1), T=0.5)
    assert arm._proc is None


def test_a_controller_for_another_period_is_refused(robot):
    with pytest.raises(pa.ParameterError, match=r"dt=0\.001"):
        run(_arm(robot), pa.make_controller("pd", robot, dt=0.002), None, T=0.5)


def test_a_dry_run_commands_nothing(robot, tmp_path):
    arm = _arm(robot, realtime=False)
    r = run(arm, _ctrl(robot), None, T=1.0, dry_run=True)
    assert r.ok and r.t.size == 0 and r.options["run"]["dry_run"]
    assert arm._proc is None  # disconnected


def _cli(tmp_path, *extra):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    args = [sys.executable, "-m", "pinadapt.cli", "run", "--arm", "sim", "--robot", "ur5",
            "--law", "direct", "--gain", "payload_max=5", "--payload", "1,0,0,0.05",
            "--out", str(tmp_path / "run"), *extra]  # fmt: skip
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_run_stops_the_arm_and_saves_the_run(tmp_path, sig):
    import psutil

    proc = _cli(tmp_path, "--T", "60", "--lock-step")
    live = LiveLine(proc)
    live.wait()
    children = psutil.Process(proc.pid).children(recursive=True)
    assert children, "the simulated arm's process"
    proc.send_signal(sig)
    out = proc.stdout.read().decode()
    proc.wait(timeout=60)
    err = live.join()
    assert proc.returncode == 1, err
    assert f"signal_{sig.name}" in out and sig.name in err
    saved = Result.load(tmp_path / "run")
    assert saved.status == f"signal_{sig.name}" and 0.5 < saved.t[-1] < 30.0
    time.sleep(0.5)
    assert not [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]


def test_the_cli_dry_run_and_its_errors(tmp_path):
    proc = _cli(tmp_path, "--dry-run")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    assert "dry run: nothing commanded" in out.decode()
    from pinadapt.cli import main

    assert main(["run", "--arm", "franka", "--robot", "ur5", "--out", str(tmp_path / "x")]) == 2
    assert main(["run", "--arm", "elsewhere", "--robot", "ur5", "--out", str(tmp_path / "y")]) == 2


def test_the_cli_saves_the_run_and_its_bag_for_identification(tmp_path):
    proc = _cli(tmp_path, "--T", "1", "--lock-step", "--bag")
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err.decode()
    text = out.decode()
    assert "command success rate" in text and "lost cycles" in text
    from pinadapt.identify.logs import read_log

    saved = Result.load(tmp_path / "run")
    bag = read_log(tmp_path / "run" / "bag")
    assert bag.joint_names == tuple(saved.names["joints"]) and bag.t.size == saved.t.size
    np.testing.assert_allclose(bag.q, saved.q, atol=1e-12)
    np.testing.assert_allclose(bag.tau, saved.tau_joint, atol=1e-9)


def test_the_simulated_arm_on_mujoco_follows_the_pinocchio_one(robot):
    pytest.importorskip("mujoco")
    runs = [
        run(
            _arm(robot, realtime=False, engine=e),
            _ctrl(robot),
            _reference(robot),
            T=0.5,
            overruns=NO_WATCHDOG,
        )
        for e in ("pinocchio", "mujoco")
    ]
    assert all(r.ok for r in runs)
    np.testing.assert_allclose(runs[0].q, runs[1].q, atol=1e-6)


def test_the_franka_velocity_envelope_closes_at_the_position_limits():
    from pinadapt.arm import FRANKA_LIMITS

    spec = FRANKA_LIMITS["fr3"]
    lim = ArmLimits(
        spec["effort"], spec["torque_rate"], spec["velocity"],
        spec["position"], spec["velocity_offset"], spec["deceleration"],
    )  # fmt: skip
    q_lo, q_hi = (np.array(x) for x in spec["position"])
    v, off, d = (np.array(spec[k]) for k in ("velocity", "velocity_offset", "deceleration"))
    lo, hi = np.empty(7), np.empty(7)
    mid = 0.5 * (q_lo + q_hi)
    lim.velocity_bounds(mid, lo, hi)
    np.testing.assert_allclose(hi, np.minimum(v, np.sqrt(2 * d * (q_hi - mid)) - off))
    np.testing.assert_allclose(lo, -np.minimum(v, np.sqrt(2 * d * (mid - q_lo)) - off))
    lim.velocity_bounds(q_hi, lo, hi)  # at the upper limit it may only move down
    np.testing.assert_array_equal(hi, 0.0)
    assert (lo < 0).all()
    plain = ArmLimits(spec["effort"], spec["torque_rate"], spec["velocity"])
    plain.velocity_bounds(q_hi, lo, hi)
    np.testing.assert_array_equal(hi, v)
    with pytest.raises(pa.ParameterError, match="together"):
        ArmLimits(spec["effort"], spec["torque_rate"], spec["velocity"], spec["position"])


def test_an_arm_run_plays_back_like_a_simulated_one(robot, tmp_path):
    from pinadapt.viz.playback import export_html
    from pinadapt.viz.plots import plot_run

    r = run(
        _arm(robot, realtime=False), _ctrl(robot), _reference(robot), T=0.3, overruns=NO_WATCHDOG
    )
    html = export_html(r, tmp_path / "play.html")
    assert html.stat().st_size > 100_000
    plot_run(r, tmp_path / "run.png")
    assert (tmp_path / "run.png").stat().st_size > 10_000


def test_every_cause_a_run_can_stop_for_is_named_apart_from_the_arms_reflexes():
    """The bench and the README tell the arm's own reflexes from the runner's stops by
    :data:`~pinadapt.arm.runner.STOP_CAUSES`: every cause the runner and the arm's interface
    name is in it (a new one left out would be reported as a reflex of the arm)."""
    from pinadapt.arm import franka, runner

    named = set()
    for mod in (runner, franka):
        text = Path(mod.__file__).read_text()
        named |= set(re.findall(r'_Stop\(\s*"([a-z_]+)"', text))
        named |= set(re.findall(r'\bcause = "([a-z_]+)"', text))
    assert {"overruns", "lost_cycles", "velocity_guard", "connection_lost"} <= named
    assert named <= set(runner.STOP_CAUSES), named - set(runner.STOP_CAUSES)


def test_nothing_is_made_between_the_arms_start_and_its_first_answer(robot):
    """The cycles' arrays are made before the arm starts: with the pages locked a new array is
    faulted in and zeroed as it is made, and the watchdog's ring for ``overruns`` 10⁶ (16 MB)
    made after the start took the arm's first 10 ms, half the cycles it waits for an answer."""
    import tracemalloc

    arm, ctrl = _arm(robot, realtime=False), _ctrl(robot)
    start, write = arm.start, arm.write
    seen = []

    def started():
        tracemalloc.reset_peak()
        seen.append(tracemalloc.get_traced_memory()[0])
        start()

    def written(tau, last=False):
        if len(seen) == 1:
            seen.append(tracemalloc.get_traced_memory()[1])
        write(tau, last)

    arm.start, arm.write = started, written
    tracemalloc.start()
    try:
        run(arm, ctrl, _reference(robot), T=0.05, overruns=NO_WATCHDOG)
    finally:
        tracemalloc.stop()
    assert len(seen) == 2
    made = seen[1] - seen[0]
    assert made < 256 * 1024, f"{made} bytes made between the arm's start and its first answer"


def test_the_warm_up_is_the_last_thing_before_the_arms_first_cycle(robot, monkeypatch):
    """The controller is warmed up after the pages are locked (which touches every one of
    them and leaves the step's code and data cold) and right before the arm starts; a dry run
    warms up once too."""
    from pinadapt.arm import runner

    events = []

    def logged(name, f):
        def call(*a, **k):
            events.append(name)
            return f(*a, **k)

        return call

    monkeypatch.setattr(runner, "_lock_memory", logged("lock", runner._lock_memory))
    for dry in (False, True):
        events.clear()
        arm, ctrl = _arm(robot, realtime=False), _ctrl(robot)
        ctrl.warm_up = logged("warm_up", ctrl.warm_up)
        arm.start = logged("start", arm.start)
        r = run(arm, ctrl, _reference(robot), T=0.05, overruns=NO_WATCHDOG, dry_run=dry)
        assert events == (["warm_up"] if dry else ["lock", "warm_up", "start"]), events
        assert r.metrics["warm_up_step"] > 0.0
