"""The arm layer against franka-sim through pylibfranka, as a user's loop meets a Franka: the
FCI's reflexes enforced (communication constraints, motion limits), an FR3 built from the URDF
franka-sim ships, a 2 kg load on the flange whose weight the arm does not compensate. Skipped
with its reason where franka-sim's virtual environment or pylibfranka is absent (`.ci/run`
makes the first, the test extra installs the second)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from _running import LiveLine, stalled

import pinadapt as pa
from pinadapt.results import Result
from pinadapt.sim.franka_sim import FrankaSim, franka_sim_python

pytest.importorskip("pylibfranka", reason="pylibfranka is not installed (pip install '.[franka]')")
if franka_sim_python() is None:
    pytest.skip(
        "franka-sim is not installed (python -m venv .ci/franka-sim && "
        ".ci/franka-sim/bin/pip install franka-sim==1.1.7)",
        allow_module_level=True,
    )

from pinadapt.arm import FrankaArm, run
from pinadapt.sim.realism import arm_reference

LOAD = pa.Payload.point(2.0, [0.0, 0.0, 0.05])
#: the FCI's own stops: a run that ends in one of these is what the arm layer must prevent
REFLEXES = (
    "controller_torque_discontinuity",
    "tau_J_range_violation",
    "joint_velocity_violation",
    "communication_constraints_violation",
    "joint_reflex",
    "cartesian_reflex",
)


#: the laws each adaptation rule runs with: one of each family that adapts Θ̂ (the gradient
#: of (17), the prediction error of (45), the combined law's Θ_d with its VS term); every law
#: runs its default controller
RULE_LAWS = ("direct", "composite", "combined-robust")


def _pairs():
    out = [(law, None) for law in pa.LAWS]
    out += [(law, rule) for law in RULE_LAWS for rule in ("gradient", "projection", "bregman")]
    return out


@pytest.fixture(scope="module")
def fr3():
    with FrankaSim(payload=LOAD) as sim:
        yield sim


def _run(sim, law, rule, T, home=True, **kw):
    if home:
        sim.home()  # each run from the home posture, the arm recovered
    robot = sim.robot
    opts = {"adaptation": rule} if rule else {}
    ctrl = pa.make_controller(law, robot, dt=1e-3, **opts)
    ref = lambda q0: arm_reference(robot, base=q0, amplitude=0.2, speed=0.2)  # noqa: E731
    try:
        return run(FrankaArm("127.0.0.1", robot), ctrl, ref, T=T, **kw), None
    except pa.ArmError as exc:
        return exc.result, exc


#: the default controllers that must keep the FCI's 1 kHz loop on this machine: every law
#: (computed torque on the nominal model aside, which only serves as the benchmark's yardstick)
KEEP_UP = tuple(law for law in pa.LAWS if law != "computed-torque")


@pytest.mark.parametrize(("law", "rule"), _pairs(), ids=lambda x: str(x))
def test_no_law_meets_a_reflex_on_the_fr3(fr3, law, rule, recwarn):
    """Every law's default controller and every rule, 10 s: the arm never stops a run itself
    (no reflex); a run the runner stops is stopped by its own watchdog, safely."""
    for _attempt in range(3):  # a run a stall of the loaded machine ended is run again
        result, stopped = _run(fr3, law, rule, 10.0)
        assert result is not None
        if stopped is None or not stalled(stopped):
            break
    if stopped is not None:
        assert stopped.reflex == "" and stopped.cause in (
            "overruns",
            "lost_cycles",
            "step_error",
            "velocity_guard",
        )
        assert result.status == stopped.cause
    else:
        assert result.ok and result.metrics["cycles"] >= 9_000
    if rule is None and law in KEEP_UP:
        # the arm never stops these itself, nor do they fail: only a machine that stalls in
        # three runs in a row ends them early
        assert stopped is None or stalled(stopped), stopped
        if stopped is None and law != "pd":  # PD holds no model of the load: it only runs
            assert result.metrics["rms_error"] < 0.1, result.metrics["rms_error"]


def test_the_load_is_read_out(fr3):
    for _attempt in range(3):  # a run a stall of the loaded machine ended is run once more
        result, stopped = _run(fr3, "direct", None, 10.0)
        if stopped is None or not stalled(stopped):
            break
    assert stopped is None, stopped
    mass = result.estimate["link7"]["payload"]["mass"]
    assert abs(mass - LOAD.mass) <= 0.2 * LOAD.mass, mass


def test_a_libfranka_reflex_is_an_arm_error_that_names_it(fr3):
    fr3.home()
    arm = FrankaArm("127.0.0.1", fr3.robot)
    arm.connect()
    arm.start()
    arm.read()
    with pytest.raises(pa.ArmError) as info:
        for k in range(5):
            arm.write(np.full(7, 5.0 * (k + 1)))  # 5000 N·m/s
            arm.read()
    arm.stop()
    assert info.value.reflex == "controller_torque_discontinuity"
    assert "controller_torque_discontinuity" in str(info.value)
    fr3.home()  # the arm recovers and moves again after the reflex


def test_sigterm_mid_run_on_franka_sim_stops_and_saves(fr3, tmp_path):
    """SIGTERM in a running `pinadapt run` is a safe stop that saves the run. A start that a
    stall of this loaded machine faulted before the loop ran (the FCI's 20 lost cycles in a
    row, `communication_constraints_violation`) is not what is tested: it runs again, up to
    three times."""
    urdf = str(fr3.robot.urdf_path)
    for _ in range(3):
        fr3.home()
        proc = subprocess.Popen(
            [sys.executable, "-m", "pinadapt.cli", "run", "--arm", "franka:127.0.0.1", "--robot",
             urdf, "--armature", *map(str, fr3.drives["armature"]), "--law", "direct", "--T",
             "30", "--out", str(tmp_path / "run"), "--force"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        )  # fmt: skip
        live = LiveLine(proc)
        try:
            live.wait()
            break
        except AssertionError:
            proc.wait(timeout=60)
            if "communication_constraints_violation" not in live.join():
                raise
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode == 1, live.join()
    saved = Result.load(tmp_path / "run")
    assert saved.status == "signal_SIGTERM" and saved.t.size > 0


def test_the_server_killed_mid_run_is_an_arm_error_and_nothing_hangs(fr3, tmp_path):
    """The module's last test: it kills the module's server."""
    fr3.home()
    threading.Timer(2.0, fr3.kill).start()
    t0 = time.monotonic()
    _, stopped = _run(fr3, "pd", None, 20.0, out=tmp_path / "run", home=False)
    took = time.monotonic() - t0
    assert stopped is not None and stopped.cause in ("connection_lost", "arm_error"), stopped
    assert took < 30.0
    saved = Result.load(tmp_path / "run")
    assert not saved.ok and 0.0 < saved.t[-1] < 20.0
