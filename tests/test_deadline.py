"""A step's deadline (``make_controller(..., deadline=...)``): checked at the boundary, kept in
``options()``, a projection it cuts short takes a closed-form point of the set and is counted, a body whose
conic solve no step has time for is handed to the worker process and finished there, and
without a deadline nothing changes."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest

import pinadapt as pa
from pinadapt.control.projection import conic, convex
from pinadapt.control.projection.work import DEADLINE_RESERVE, Work
from pinadapt.control.projection.worker import ConicWorker
from pinadapt.errors import BoundWarning
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, realistic_scenario


@pytest.mark.parametrize("bad", [0.0, -1e-3, math.nan, math.inf, "1ms", True, [1e-3]])
def test_a_bad_deadline_is_a_gain_error(bad):
    with pytest.raises(pa.GainError, match="deadline must be a time > 0"):
        pa.make_controller("direct", "ur5", deadline=bad)
    ctrl = pa.make_controller("pd", "two-link")
    with pytest.raises(pa.GainError, match=repr(bad).replace("[", r"\[").replace("]", r"\]")):
        ctrl.deadline = bad
    assert ctrl.deadline is None


@pytest.mark.parametrize("law", ["direct", "combined-robust", "indirect", "pd", "vsa1"])
def test_every_law_takes_a_deadline_and_options_remake_it(law):
    ctrl = pa.make_controller(law, "ur5", dt=1e-3, deadline=5e-4)
    opts = ctrl.options()
    assert opts["deadline"] == 5e-4
    again = pa.make_controller(opts.pop("law"), "ur5", **opts)
    assert again.deadline == 5e-4 and again.options() == ctrl.options()
    d = ctrl.diagnostics()
    assert d["deadline"] == 5e-4 and d["deadline_misses"] == 0 and d["deadline_overruns"] == 0


def _outside(ctrl):
    """A point well outside the rule's set, from the nominal estimate."""
    rng = np.random.default_rng(1)
    th0 = ctrl.theta0
    return th0, th0 + 4.0 * (np.abs(th0) + 1.0) * rng.standard_normal(th0.size)


def _answered(job) -> None:
    """Wait until the worker process has answered ``job`` (its start takes a second or so)."""
    for _ in range(1000):
        if ConicWorker.ready(job):
            return
        time.sleep(0.01)


def _timed(ctrl, theta, point, seconds=0.05):
    """The rule's projection of ``point`` in a step with ``seconds`` left (``theta`` the last
    estimate, also the point a miss takes)."""
    rule = ctrl.rule
    w = Work(math.inf, time.perf_counter() + seconds, span=seconds)
    return rule.set.project(point, rule.S, lambda: rule._start(theta), fallback=theta, work=w)


def _missed_then_answered(m, ctrl, theta, y) -> None:
    """With the face solves failing (patched on ``m``, a monkeypatch context), a timed
    projection of y that misses and hands the body over; then wait for the worker's answer."""
    m.setattr(convex, "face_at", lambda *a, **k: None)
    m.setattr(convex, "face_project", lambda *a, **k: None)
    _timed(ctrl, theta, y)
    _answered(ctrl.rule.set._memo[0][0]["job"])


def test_a_cut_projection_keeps_the_last_estimate_and_the_next_resumes_it(monkeypatch):
    """With faces that fail and no time for a conic solve, the step keeps its point of the
    set (a miss) and hands the body to the worker process; the step after takes the
    process's answer and makes it exact: the projection the unlimited solve gives."""
    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    rule, cset = ctrl.rule, ctrl.rule.set
    theta, y = _outside(ctrl)
    exact = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
    cset.forget()
    monkeypatch.setattr(convex, "face_at", lambda *a, **k: None)
    monkeypatch.setattr(convex, "face_project", lambda *a, **k: None)
    monkeypatch.setattr(conic.ConicClock, "seconds", 1e3)  # no step has time for one
    w = Work(math.inf, time.perf_counter() + 0.05, span=0.05)
    x = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=w)
    np.testing.assert_array_equal(x, theta)  # the miss: the last estimate, a point of C
    assert cset.stats.budget_misses == 1 and cset.contains(x)
    job = cset._memo[0][0]["job"]
    _answered(job)  # the worker process's solve (its start takes a second or so)
    w = Work(math.inf, time.perf_counter() + 0.05, span=0.05)
    x2 = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=w)
    assert cset.stats.conic == 1 and cset.stats.polished == 1 and cset.contains(x2)
    np.testing.assert_allclose(x2, exact, rtol=1e-9, atol=1e-12)
    assert "job" not in cset._memo[0][0]


def test_an_answer_with_no_time_left_for_its_face_solve_is_moved_to_the_point_now(monkeypatch):
    """When the time left is shorter than a face solve takes (PolishClock), the worker's answer
    (the projection of a point handed over earlier) is moved along its face by what the
    updates added since, cut into the set, and the body handed over again: the step's
    estimate follows its own point, never an earlier one's projection."""
    from pinadapt.control.projection import work as work_module

    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    rule, cset = ctrl.rule, ctrl.rule.set
    theta, y = _outside(ctrl)
    exact = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
    cset.forget()
    monkeypatch.setattr(convex, "face_at", lambda *a, **k: None)
    monkeypatch.setattr(convex, "face_project", lambda *a, **k: None)
    monkeypatch.setattr(conic.ConicClock, "seconds", 1e3)
    polished = []
    monkeypatch.setattr(convex, "_polish", lambda *a, **k: polished.append(1))
    w = Work(math.inf, time.perf_counter() + 0.05, span=0.05)
    cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=w)
    job = cset._memo[0][0]["job"]
    _answered(job)
    monkeypatch.setattr(work_module.PolishClock, "seconds", 1e3)  # no step has time for one
    cset._memo[0][0][convex._UNTIL] = 2  # not the answer a probe follows (see the next test)
    w = Work(math.inf, time.perf_counter() + 0.05, span=0.05)
    x = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=w)
    assert not polished and cset.stats.conic == 1 and cset.stats.polished == 0
    assert cset.contains(x) and not np.array_equal(x, theta)
    np.testing.assert_allclose(x, exact, rtol=1e-3, atol=1e-5)  # to the conic tolerance
    assert cset._memo[0][0]["job"][2] != job[2]  # this point handed over in its turn
    assert work_module.PolishClock.seconds < 1e3  # it decays with each answer taken so
    # a later point: its estimate is no farther from it, in the law's metric, than the earlier
    # point's projection is, and in the set
    job = cset._memo[0][0]["job"]
    _answered(job)
    y2 = y + 0.01 * (np.abs(y) + 1e-3)
    w = Work(math.inf, time.perf_counter() + 0.05, span=0.05)
    x2 = cset.project(y2, rule.S, lambda: rule._start(theta), fallback=theta, work=w)
    S = rule.S
    assert cset.contains(x2) and cset.stats.conic == 2
    assert (y2 - x2) @ (S * (y2 - x2)) <= (y2 - exact) @ (S * (y2 - exact)) * (1 + 1e-6)


def test_a_probe_after_an_answer_gives_the_face_solves_a_whole_step(monkeypatch):
    """An answer taken without its face solve is not always followed by the next hand-over:
    every so many answers (at first every one) the next projection has no answer to take and
    tries the face solves with the whole step. One that fails misses once, hands the point
    over and doubles the answers before the next probe (the next answer is handed over
    again); one that succeeds is the exact projection and leaves them as they are."""
    from pinadapt.control.projection import work as work_module

    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    rule, cset = ctrl.rule, ctrl.rule.set
    theta, y = _outside(ctrl)
    exact = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
    cset.forget()
    monkeypatch.setattr(conic.ConicClock, "seconds", 1e3)  # no step has time for one
    monkeypatch.setattr(work_module.PolishClock, "seconds", 1e3)  # nor for a polish

    def project(point):
        return _timed(ctrl, theta, point)

    with monkeypatch.context() as m:
        _missed_then_answered(m, ctrl, theta, y)  # a miss, handed over, answered
        memo = cset._memo[0][0]
        project(y)  # the answer, and a probe next: nothing handed over
        assert cset.stats.conic == 1 and "job" not in memo and memo["probe"]
        misses = cset.stats.budget_misses
        np.testing.assert_array_equal(project(y), theta)  # the probe fails: a miss
        assert cset.stats.budget_misses == misses + 1 and "probe" not in memo
        assert memo[convex._EVERY] == 2 and memo[convex._UNTIL] == 2
        _answered(memo["job"])
        project(y)  # the first of two answers before the next probe: handed over again
        assert cset.stats.conic == 2 and "job" in memo and "probe" not in memo
        _answered(memo["job"])
        project(y)  # the second: the probe's turn
        assert cset.stats.conic == 3 and "job" not in memo and memo["probe"]
    x = project(y)  # the face solves work: the probe finds the exact projection
    assert "probe" not in memo and memo[convex._EVERY] == 2 and cset.stats.kept_face == 1
    np.testing.assert_allclose(x, exact, rtol=1e-9, atol=1e-12)


def test_a_polish_the_deadline_stopped_is_not_tried_on_as_little_time_again(monkeypatch):
    """A face solve on a worker answer that the deadline stopped sets the polish clock to
    more than the time it had (PolishClock.SHORT of it), so a later answer with no more time
    left is taken as it is instead of a face solve that would be stopped again."""
    from pinadapt.control.projection import work as work_module

    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    cset = ctrl.rule.set
    theta, y = _outside(ctrl)
    monkeypatch.setattr(conic.ConicClock, "seconds", 1e3)
    monkeypatch.setattr(work_module.PolishClock, "seconds", 0.0)
    had = []

    def slow_polish(y, S, lo, hi, off, memo, work, *done):  # runs out the step's time
        had.append(work.seconds_left())
        while work.seconds_left() > 0.0:
            pass
        return None

    with monkeypatch.context() as m:
        _missed_then_answered(m, ctrl, theta, y)
        m.setattr(convex, "_polish", slow_polish)
        x = _timed(ctrl, theta, y, 0.02)
    assert len(had) == 1 and cset.contains(x)
    assert work_module.PolishClock.seconds >= work_module.PolishClock.SHORT * had[0] > had[0]


def test_the_face_solve_on_an_answer_is_decided_once_the_answer_is_read(monkeypatch):
    """Whether a worker answer gets the face solve that makes it exact is decided after the
    answer is read, on the time then left: reading it takes time, and a face solve started on
    the time before the read was stopped by the deadline. An answer taken as it is lowers the
    polish clock by IDLE_DECAY alone (a stopped face solve is tried again only after hundreds
    of answers)."""
    from pinadapt.control.projection import work as work_module

    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    cset = ctrl.rule.set
    theta, y = _outside(ctrl)
    monkeypatch.setattr(conic.ConicClock, "seconds", 1e3)
    clock = 0.01
    monkeypatch.setattr(work_module.PolishClock, "seconds", clock)
    polished = []
    take = ConicWorker.take

    def slow_take(job, **kw):  # the read leaves less time than the clock asks for
        out = take(job, **kw)
        end = time.perf_counter() + 0.02
        while time.perf_counter() < end:
            pass
        return out

    with monkeypatch.context() as m:
        _missed_then_answered(m, ctrl, theta, y)
        m.setattr(convex, "_polish", lambda *a, **k: polished.append(1))
        m.setattr(ConicWorker, "take", slow_take)
        x = _timed(ctrl, theta, y, 0.025)  # 25 ms before the read, 5 ms after it
    assert not polished and cset.stats.conic == 1 and cset.contains(x)
    assert work_module.PolishClock.seconds == clock * work_module.PolishClock.IDLE_DECAY


def test_a_late_answer_leaves_its_face_for_the_next_projection(monkeypatch):
    """A worker answer taken with no time for its face solve leaves the face it lies on, read
    off the answer, as the body's kept face: the same face the exact projection finds, so a
    later projection with time for one face solve is exact on it (a kept-face solve)."""
    from pinadapt.control.projection import work as work_module

    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    rule, cset = ctrl.rule, ctrl.rule.set
    theta, y = _outside(ctrl)
    exact = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
    rank, h_lo, h_hi = cset._memo[0][0]["face"][:3]  # the face the exact projection is on
    cset.forget()
    monkeypatch.setattr(conic.ConicClock, "seconds", 1e3)  # no step has time for one
    with monkeypatch.context() as m:
        _missed_then_answered(m, ctrl, theta, y)
        m.setattr(work_module.PolishClock, "seconds", 1e3)  # no time for the face solve
        _timed(ctrl, theta, y)
    memo = cset._memo[0][0]
    assert cset.stats.conic == 1 and cset.stats.polished == 0
    # the answer and its eigenvalues are kept; the face is read off them by the projection
    # that tries it
    done, w = memo["face_src"]
    idx = cset.bodies[0][1]
    face = convex._face_of(done, cset.lo[idx], cset.hi[idx], w)
    assert face[0] == rank
    np.testing.assert_array_equal(face[1], h_lo)
    np.testing.assert_array_equal(face[2], h_hi)
    assert "job" not in memo and memo["probe"]  # (the first answer: a probe follows)
    w = Work(math.inf, time.perf_counter() + 0.05, span=0.05)
    x = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=w)
    assert cset.stats.kept_face == 1 and cset.stats.conic == 1
    np.testing.assert_allclose(x, exact, rtol=1e-9, atol=1e-12)


def test_an_answer_moves_along_its_face_and_not_out_of_it():
    """The move of an earlier projection by a later update keeps it on the face's tangent
    cone, through a change along the face's normals alone (S⁻¹ Mᵀ vec(u_i u_jᵀ), U the face's
    null vectors, M the pseudo-inertia map): Uᵀ P(move) U is the positive part of
    Uᵀ P(update) U, and, on a face of rank k > 1, zero for the move that stays on the face.
    An update into the cone is taken whole."""
    from pinadapt.model.physical import PSEUDO_MAP

    ctrl, rule, cset = _two_bodies()
    rng = np.random.default_rng(3)
    theta, ranks, inward, both = ctrl.theta0, set(), 0, 0
    for _ in range(12):
        far = theta + 3.0 * (np.abs(theta) + 0.1) * rng.standard_normal(theta.size)
        x = cset.project(far, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
        for _, idx, off in cset.bodies:
            S, xb, normal = rule.S[idx], x[idx], (far - x)[idx]
            w, V = np.linalg.eigh((PSEUDO_MAP @ (xb - off)).reshape(4, 4))
            k = int((w <= 1e-6 * w[3]).sum())
            assert 1 <= k <= 3
            ranks.add(k)
            U = V[:, :k]
            N = np.array(
                [
                    PSEUDO_MAP.T @ np.outer(U[:, i], U[:, j]).ravel()
                    for i in range(k)
                    for j in range(k)
                ]
            )

            def block(d, U=U):
                return U.T @ (PSEUDO_MAP @ d).reshape(4, 4) @ U

            wander = 1e-4 * rng.standard_normal(10) * (np.abs(xb) + 1e-3)
            shift = wander + 1e-3 * normal  # out of the cone
            lam, Q = np.linalg.eigh(block(shift))
            assert lam[0] < 0.0
            moved = convex._moved(xb, shift, S, w, V)
            tol = 1e-9 * np.abs(block(shift)).max()
            pos = (Q * np.maximum(lam, 0.0)) @ Q.T
            if len(moved) == 1:  # the move that keeps the positive part, and only it
                assert k == 1 or lam[-1] <= 0.0
            else:  # and the one that stays on the face
                assert k > 1 and lam[-1] > 0.0
                both += 1
                np.testing.assert_allclose(block(moved[1] - xb), 0.0, atol=tol)
            np.testing.assert_allclose(block(moved[0] - xb), pos, atol=tol)
            for m in moved:  # S (m − x − shift) is in the span of the normals
                c = S * (m - xb - shift)
                lamb = np.linalg.lstsq(N.T, c, rcond=None)[0]
                np.testing.assert_allclose(N.T @ lamb, c, atol=1e-9 * np.abs(c).max())
            into = wander - 1e-3 * normal
            if np.linalg.eigvalsh(block(into))[0] >= 0.0:
                inward += 1
                (m,) = convex._moved(xb, into, S, w, V)
                np.testing.assert_array_equal(m, xb + into)
    assert ranks >= {2, 3} and inward >= 5 and both >= 3


def test_a_miss_is_counted_once_per_step_and_every_sample_stays_in_the_set():
    """A deadline no projection can meet (1 ns): every binding step takes the closed-form
    point of the set; deadline_misses counts those steps, each a point of the set, and the
    estimate still follows its updates (it is not frozen at the last estimate)."""
    robot = pa.load_robot("ur5")
    ctrl = pa.make_controller("direct", robot, adaptation="projection", deadline=1e-9)
    scen, _ = realistic_scenario(robot, ["pickup"], T=1.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BoundWarning)
        res = simulate(ctrl, arm_reference(robot), scenario=scen, T=1.5)
    d = res.diagnostics
    th = res.signals["theta_hat"]
    assert all(ctrl.rule.set.contains(t) for t in th)
    assert d["deadline_misses"] == d["missed_steps"] > 0
    assert d["deadline_overruns"] > 0  # every step is over 1 ns
    # the steps whose estimate did not move at all: a frozen estimate makes them all of the
    # missed steps; which steps miss depends on when the worker's answers come (measured:
    # 27–50 % of the misses in 13 runs), so the bound is two thirds
    same = int((np.abs(np.diff(th, axis=0)).max(axis=1) == 0.0).sum())
    assert same < 2 * d["deadline_misses"] // 3


def test_a_miss_takes_the_update_clipped_and_cut_short_where_consistency_binds():
    """The point a missed projection takes: with only bounds violated, the clip (the exact
    projection in the diagonal metric); with a body's consistency violated too, the way from
    the last estimate to the clipped update, cut where the body's pseudo-inertia reaches its
    margin — in the set, on its boundary, and no nearer the last estimate than it must be."""
    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    rule, cset = ctrl.rule, ctrl.rule.set
    theta = ctrl.theta0.copy()
    lo, hi = cset.lo, cset.hi
    k = int(np.flatnonzero(np.isfinite(hi))[0])  # the last body's I_zz, bounded above
    y = theta.copy()
    y[[4, 6]] += 1.0  # I_xx, I_yy: room for I_zz in the triangle inequality
    y[k] = hi[k] + 1.0  # past its bound: the clip is in the set
    assert ctrl.params.names[k].endswith("I_zz") and not cset.contains(y)
    assert cset.contains(np.minimum(np.maximum(y, lo), hi))
    x = rule._toward(theta, y)
    exact = cset.project(y, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
    np.testing.assert_allclose(x, exact, rtol=1e-9, atol=1e-12)
    assert x[k] == hi[k]
    th, y = _outside(ctrl)  # far outside: bounds and consistency both violated
    x = rule._toward(th, y)
    assert cset.contains(x) and not np.array_equal(x, th)
    clipped = np.minimum(np.maximum(y, lo), hi)
    d = clipped - th
    assert not cset.contains(th + 1.01 * (x - th)) or np.allclose(x, clipped)
    # along the clipped update, per body: x − θ is a non-negative multiple of d
    for _, idx, _ in cset.bodies:
        dd, xx = d[idx], (x - th)[idx]
        t = float(xx.dot(dd) / dd.dot(dd))
        assert -1e-12 <= t <= 1.0 + 1e-12
        np.testing.assert_allclose(xx, t * dd, atol=1e-12)


def test_without_a_deadline_a_run_repeats_to_the_last_bit():
    """The default budget is counted, not timed: two runs, one after a controller that had a
    deadline in the same process, give the same torques to the last bit."""
    robot = pa.load_robot("ur5")
    scen, _ = realistic_scenario(robot, ["pickup"], T=1.5)

    def run(**opts):
        c = pa.make_controller("direct", robot, adaptation="projection", **opts)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BoundWarning)
            return simulate(c, arm_reference(robot), scenario=scen, T=1.5)

    a = run()
    run(deadline=3e-4)
    b = run()
    np.testing.assert_array_equal(a.tau, b.tau)
    assert a.diagnostics["deadline"] is None and a.diagnostics["deadline_misses"] == 0


def test_the_projection_gets_the_deadline_less_the_reserve():
    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", deadline=1e-3)
    w = ctrl.rule._work
    t0 = time.perf_counter()
    ctrl.rule.start_step(t0 + ctrl._projection_time)
    assert ctrl._projection_time == pytest.approx((1.0 - DEADLINE_RESERVE) * 1e-3)
    assert w.left == math.inf and w.deadline == pytest.approx(t0 + 6e-4)
    ctrl.rule.start_step(None)
    assert w.deadline is None and w.left == ctrl.rule.work


@pytest.mark.parametrize("how", ["exit", "kill"])
def test_the_worker_process_ends_with_the_process_that_started_it(how):
    """The conic worker of a controller with a deadline is gone when its process exits, or is
    killed (its pipe closes, and it ends on reading that)."""
    import os
    import signal
    import subprocess
    import sys

    code = (
        "import sys, time, pinadapt as pa\n"
        "from pinadapt.control.projection.worker import ConicWorker\n"
        "c = pa.make_controller('direct', 'panda_arm', adaptation='projection', deadline=5e-4)\n"
        "assert ConicWorker.wait_ready()\n"
        "print(ConicWorker._proc.pid, flush=True)\n" + ("time.sleep(60)\n" if how == "kill" else "")
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pid = int(proc.stdout.readline())
    if how == "kill":
        proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    for _ in range(200):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        try:  # reaped by init, or a zombie of ours: both count as gone once it exited
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split()[2] == "Z":
                    break
        except OSError:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, signal.SIGKILL)
        raise AssertionError(f"the worker {pid} outlived its parent ({how})")


def test_a_worker_that_died_makes_its_jobs_and_later_hand_overs_misses_not_errors():
    """Killed while it holds a job, the worker process gives that job no answer (take: None,
    not False for ever), later hand-overs are refused, and the steps of a controller with a
    deadline go on, each estimate in its set (in a process of its own: the worker is one per
    process)."""
    import subprocess
    import sys

    code = """
import os, signal, time
import numpy as np
import pinadapt as pa
from pinadapt.control.projection import convex
from pinadapt.control.projection.worker import ConicWorker
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, realistic_scenario

ctrl = pa.make_controller("direct", "ur5", adaptation="projection", dt=1e-3, deadline=5e-4)
ctrl.warm_up()
rule, cset = ctrl.rule, ctrl.rule.set
_, idx, off = cset.bodies[0]
y = rule.nominal.copy()
y[idx[0]] = -1.0  # a negative mass: outside its set
job = ConicWorker.submit(y[idx], rule.S[idx], cset.lo[idx], cset.hi[idx], off)
assert job is not None
os.kill(ConicWorker._proc.pid, signal.SIGKILL)
out = False
for _ in range(500):
    out = ConicWorker.take(job)
    if out is not False:
        break
    time.sleep(0.01)
assert out is None and ConicWorker._dead, out
assert ConicWorker.submit(y[idx], rule.S[idx], cset.lo[idx], cset.hi[idx], off) is None
convex.face_at = convex.face_project = lambda *a, **k: None  # every projection hands over
scenario, _ = realistic_scenario(ctrl.robot, ["pickup"], T=1.5)
res = simulate(ctrl, arm_reference(ctrl.robot), scenario=scenario, T=1.5)
d = ctrl.diagnostics()
assert res.ok and d["deadline_misses"] > 0, (res.status, d["deadline_misses"])
assert cset.contains(ctrl.theta_hat)
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


def test_a_problem_that_is_not_a_number_fails_its_job_and_the_next_is_solved():
    """A hand-over whose point holds a NaN is answered as a failure (take: None), and the
    worker goes on to the next hand-over instead of looking at that slot for ever."""
    ctrl = pa.make_controller("direct", "ur5", adaptation="projection", dt=1e-3, deadline=5e-4)
    ctrl.warm_up()
    rule, cset = ctrl.rule, ctrl.rule.set
    _, idx, off = cset.bodies[0]
    args = (rule.S[idx], cset.lo[idx], cset.hi[idx], off)
    y = rule.nominal.copy()[idx]
    bad = y.copy()
    bad[3] = math.nan
    job = ConicWorker.submit(bad, *args)
    assert job is not None
    _answered(job)
    assert ConicWorker.take(job) is None
    y[0] = -1.0  # a negative mass: outside its set, solvable
    job = ConicWorker.submit(y, *args)
    assert job is not None
    _answered(job)
    out = ConicWorker.take(job)
    assert out is not None and out is not False
    x, _ = out
    assert x[0] >= cset.lo[idx][0] - 1e-9


def test_one_blas_thread_holds_blas_to_one_thread_and_restores_it():
    """The block runs on one BLAS thread; the process's own count is back after it (also when
    the block raises), and ``simulate`` steps the controller inside such a block."""
    from pinadapt.control.threads import blas_threads

    before = blas_threads()
    with pa.one_blas_thread():
        assert blas_threads() == 1
    assert blas_threads() == before
    with pytest.raises(KeyError), pa.one_blas_thread():
        raise KeyError("x")
    assert blas_threads() == before
    robot = pa.load_robot("two-link")
    ctrl = pa.make_controller("direct", robot)
    seen = []
    own = ctrl.step
    ctrl.step = lambda *a: (seen.append(blas_threads()) if not seen else None, own(*a))[1]
    assert simulate(ctrl, T=0.05).ok
    assert seen == [1] and blas_threads() == before


def test_a_serving_process_keeps_one_blas_thread_for_good():
    """The conic worker, a sweep's worker and the benchmarks hold BLAS to one thread for the
    whole process (in a child process here, so this one keeps its own)."""
    import subprocess
    import sys

    code = (
        "from pinadapt.control.threads import blas_threads, one_blas_thread_for_good\n"
        "import numpy\n"
        "one_blas_thread_for_good()\n"
        "print(blas_threads())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1"


def test_warm_up_with_a_deadline_has_the_worker_solve_each_body_once():
    """With a deadline, warm_up hands each body's problem to the worker process and waits for
    its answer: the process's first solve of a problem (its set-up) is not a run's."""
    ctrl = pa.make_controller(
        "direct", "panda_arm", adaptation="projection", dt=1e-3, deadline=5e-4
    )
    ctrl.warm_up()
    rule, cset = ctrl.rule, ctrl.rule.set
    assert cset.bodies
    for _, idx, off in cset.bodies:
        pid, _ = ConicWorker.prepare(rule.S[idx], cset.lo[idx], cset.hi[idx], off)
        assert pid in ConicWorker._sent and pid not in ConicWorker._busy


def test_simulate_warms_a_fresh_controller_with_a_deadline_up_right_before_its_first_step():
    """As the arm runner does before the arm's first cycle: a controller with a deadline that
    has not stepped is warmed up once, at the run's initial posture, after everything else the
    run sets up and before its first step; one without a deadline, or one that has stepped
    (its state is the run's to continue), is not."""
    robot = pa.load_robot("ur5")
    ref = arm_reference(robot)
    q0 = ref.sample(robot, np.zeros(1))[0][0]

    def traced(deadline, stepped=False):
        ctrl = pa.make_controller("direct", robot, dt=1e-3, deadline=deadline)
        events, warming = [], []
        warm, step = ctrl.warm_up, ctrl.step

        def warm_up(q, *a, **k):
            events.append(("warm_up", np.array(q)))
            warming.append(True)  # its own steps are not the run's
            try:
                return warm(q, *a, **k)
            finally:
                warming.clear()

        def stepping(*a):
            if not warming:
                events.append(("step", None))
            return step(*a)

        if stepped:
            step(0.0, q0.copy(), np.zeros(robot.nv), q0, np.zeros(robot.nv), np.zeros(robot.nv))
        ctrl.warm_up, ctrl.step = warm_up, stepping
        res = simulate(ctrl, ref, T=0.01, record_signals=False)
        assert res.ok
        return events, ctrl

    events, ctrl = traced(5e-4)
    assert [e for e, _ in events[:1]] == ["warm_up"] and events[1:] == [("step", None)] * 10
    np.testing.assert_array_equal(events[0][1], q0)
    assert ctrl.steps_ == 10
    events, _ = traced(None)
    assert [e for e, _ in events] == ["step"] * 10
    events, ctrl = traced(5e-4, stepped=True)
    assert [e for e, _ in events] == ["step"] * 10
    assert ctrl.steps_ == 11


def test_a_conic_solve_the_deadline_stopped_raises_its_clock(monkeypatch):
    """A conic solve that the deadline stops sets the conic clock to more than the time it
    had, so that the steps after do not start one on as little time again (each would be
    stopped, a miss, in turn)."""
    ctrl = pa.make_controller("direct", "panda_arm", adaptation="projection", dt=1e-3)
    cset = ctrl.rule.set
    _, y = _outside(ctrl)
    _, idx, off = cset.bodies[0]
    solver = conic.body_conic(ctrl.rule.S[idx], cset.lo[idx], cset.hi[idx], off)
    solver.solve(y[idx], Work())  # (its first solve, untimed)
    monkeypatch.setattr(conic.ConicClock, "seconds", 0.0)

    class Expiring(Work):  # 1 µs left when the solve starts, none after: stopped for certain
        def seconds_left(self):
            self.calls = getattr(self, "calls", 0) + 1
            return 1e-6 if self.calls == 1 else -1.0

    t0 = time.perf_counter()
    assert solver.solve(y[idx], Expiring()) is None
    took = time.perf_counter() - t0
    assert conic.ConicClock.SHORT * 1e-6 <= conic.ConicClock.seconds
    assert conic.ConicClock.seconds <= conic.ConicClock.SHORT * took


def _two_bodies():
    ctrl = pa.make_controller(
        "direct", "ur5", adaptation="projection", unknown=["wrist_2_link", "wrist_3_link"]
    )
    assert len(ctrl.rule.set.bodies) == 2
    return ctrl, ctrl.rule, ctrl.rule.set


def _dist(a, b, S):
    r = a - b
    return float(np.sqrt(r.dot(S * r)))


def test_a_missed_bodys_point_is_in_its_set_and_no_farther_than_its_last_estimate():
    """The point a missed body takes is computed for that body alone, a point of its set
    (its bounds and the set's own Cholesky test), never farther from the update in the law's
    metric than the last estimate, and either the moved and lifted point or the body's part
    of the closed form for the whole estimate (y clipped, then cut from the last estimate by
    each body's consistency), on a set of two bodies; from the nominal estimate (strictly
    inside) toward far updates both happen."""
    ctrl, rule, cset = _two_bodies()
    rng = np.random.default_rng(4)
    theta = ctrl.theta0
    missed, lifted, cuts = 0, 0, 0
    for _ in range(40):
        y = theta + 3.0 * (np.abs(theta) + 0.1) * rng.standard_normal(theta.size)
        whole = rule._toward(theta, y)
        assert cset.contains(whole)
        for b, (_, idx, off) in enumerate(cset.bodies):
            lo, hi, S = cset.lo[idx], cset.hi[idx], rule.S[idx]
            if convex.cone_ok(np.clip(y[idx], lo, hi), off):
                continue  # (a body whose clipped point is in its set is never missed)
            missed += 1
            x = rule._toward(theta, y, b)
            assert convex.cone_ok(x, off) and (lo <= x).all() and (x <= hi).all()
            assert _dist(x, y[idx], S) <= _dist(theta[idx], y[idx], S)
            if np.array_equal(x, whole[idx]):
                cuts += 1
            else:
                lifted += 1
    assert missed >= 20 and lifted >= 5 and cuts >= 1, (missed, lifted, cuts)


def test_a_missed_body_on_a_face_follows_its_projection_to_second_order():
    """From an estimate that is an exact projection (on a face of its body's set, of rank
    one to three, where the cut toward a further update hardly moves), the missed body's
    point moves along the face. Its distance to the exact projection of the update, relative
    to how far that projection moved (the cut's: about 1), is under three quarters on every
    body, and where the projection stays on the estimate's face it falls with the step
    (second order: to a quarter when the step does). Measured on these seeds: 24 of 29
    bodies; the 5 others leave a null direction of the face (rank three to two, two to one),
    at 0.03–0.57 whatever the step."""
    ctrl, rule, cset = _two_bodies()
    rng = np.random.default_rng(7)
    S = rule.S
    theta0 = ctrl.theta0
    ratios = []
    for _ in range(15):
        far = theta0 + 3.0 * (np.abs(theta0) + 0.1) * rng.standard_normal(theta0.size)
        x = cset.project(far, S, lambda: rule._start(theta0), fallback=theta0, work=Work(1e9))
        out = (far - x) / np.linalg.norm(far - x)  # the face's normal at x, in the metric
        along = rng.standard_normal(x.size) * (np.abs(x) + 0.01)
        along /= np.linalg.norm(along)
        per = []
        for h in (1e-3, 2.5e-4):
            y = x + h * np.linalg.norm(x) * (out + along)
            exact = cset.project(y, S, lambda x=x: rule._start(x), fallback=x, work=Work(1e9))
            row = []
            for b, (_, idx, off) in enumerate(cset.bodies):
                if convex.cone_ok(np.clip(y[idx], cset.lo[idx], cset.hi[idx]), off):
                    row.append(math.nan)  # (in its set once clipped: never missed)
                    continue
                got = rule._toward(x, y, b)
                assert convex.cone_ok(got, off)
                assert (cset.lo[idx] <= got).all() and (got <= cset.hi[idx]).all()
                row.append(_dist(got, exact[idx], S[idx]) / _dist(exact[idx], x[idx], S[idx]))
            per.append(row)
        ratios.append(per)
    r = np.array(ratios)  # (trial, step, body)
    kept = np.isfinite(r).all(axis=1)  # (trial, body): outside its set at both steps
    assert kept.sum() >= 20
    r0, r1 = r[:, 0][kept], r[:, 1][kept]
    assert (r0 < 0.75).all() and (r1 < 0.75).all()
    assert (r1 <= 0.35 * r0).sum() >= 0.7 * r0.size


def test_the_cut_from_an_estimate_on_a_face_of_rank_two_stays_in_the_set():
    """Exact projections of far points land on faces of rank two, where the pencil the cut
    solves is ill-conditioned; the cut (``ConvexSet.retract_body``) from such a point toward
    a nearby update is still a point the set's own Cholesky test accepts, every time."""
    ctrl = pa.make_controller(
        "direct", "ur5", adaptation="projection", unknown=["wrist_2_link", "wrist_3_link"]
    )
    rule, cset = ctrl.rule, ctrl.rule.set
    rng = np.random.default_rng(5)
    theta, tried = ctrl.theta0, 0
    for _ in range(30):
        far = theta + 3.0 * (np.abs(theta) + 0.1) * rng.standard_normal(theta.size)
        x = cset.project(far, rule.S, lambda: rule._start(theta), fallback=theta, work=Work(1e9))
        y = x + 0.05 * (np.abs(x) + 0.01) * rng.standard_normal(x.size)
        for b, (_, idx, off) in enumerate(cset.bodies):
            clipped = np.clip(y[idx], cset.lo[idx], cset.hi[idx])
            if convex.cone_ok(clipped, off):
                continue
            tried += 1
            assert convex.cone_ok(cset.retract_body(b, x[idx], clipped - x[idx]), off)
            assert convex.cone_ok(rule._toward(x, y, b), off)
    assert tried >= 30
