"""A simulated arm behind the arm interface: the project's own plant in a process of its own,
served like a Franka's FCI, so that any URDF's loop can be rehearsed before the real arm.

The plant (an :mod:`~pinadapt.sim.engines` engine on the URDF, with a :class:`Scenario`'s
payload and friction) runs in a separate process. In real time (the default) it steps against
the wall clock, one period per tick: it takes the newest command that arrived since the last
tick, holds the last one when none did and counts a lost cycle, and faults the motion after
``lost_limit`` lost cycles in a row (``communication_constraints_violation``), as the FCI does.
A stall of its own process delays its clock, state and answer alike, as the FCI counts in
cycles: only the client's late answers are lost cycles.
A command beyond the effort limits (``tau_J_range_violation``) or whose change is beyond the
torque-rate limit (``controller_torque_discontinuity``), or a joint past its velocity limit
(``joint_velocity_violation``) faults it too. It adds the arm's own weight (that of the URDF
without the payload) to every command, as the FCI does, unless ``adds_gravity=False``.

In lock step (``realtime=False``) the plant waits for every command: no cycle is ever lost and
a run repeats bit for bit, for tests.
"""

from __future__ import annotations

import multiprocessing as mp
import time

import numpy as np
import pinocchio as pin

from pinadapt.arm.interface import Arm, ArmLimits, ArmState
from pinadapt.errors import ArmError, ParameterError
from pinadapt.model.loading import load_robot
from pinadapt.model.robot import Robot
from pinadapt.sim.engines import make_engine
from pinadapt.sim.scenarios import Scenario

__all__ = ["FAULTS", "SimulatedArm"]

#: the faults the simulated arm reports, named as the FCI names them
FAULTS = (
    "communication_constraints_violation",
    "tau_J_range_violation",
    "controller_torque_discontinuity",
    "joint_velocity_violation",
)
_START, _CLOSE, _FINISH = -1.0, -2.0, 1.0
#: seconds the client waits for a state before it calls the arm gone
STATE_TIMEOUT = 2.0
#: the window of the success rate [cycles], as libfranka's
RATE_WINDOW = 100


class SimulatedArm(Arm):
    """``robot``: the arm (a :class:`~pinadapt.Robot` loaded from a URDF; its path, locked
    joints and armature are what the plant process loads). ``scenario``: what the plant meets
    (its payload events, friction; times from the start of the motion), ``engine``
    (``"pinocchio"`` or ``"mujoco"``), ``period`` [s], ``q0`` the posture it starts in (default
    the robot's reference), ``limits`` (default the URDF's effort and velocity limits and
    1000 N·m/s, a Franka's), ``adds_gravity`` (default True, as a Franka), ``realtime``
    (False: lock step), ``lost_limit`` (the lost cycles in a row that fault the motion)."""

    def __init__(
        self,
        robot: Robot,
        *,
        scenario: Scenario | None = None,
        engine: str = "pinocchio",
        period: float = 1e-3,
        q0: object = None,
        limits: ArmLimits | None = None,
        adds_gravity: bool = True,
        realtime: bool = True,
        lost_limit: int = 20,
    ) -> None:
        if robot.urdf_path is None:
            raise ParameterError(
                f"the simulated arm loads its plant from a URDF; robot {robot.name!r} has none"
            )
        if not 0.0 < float(period) <= 0.1:
            raise ParameterError(f"period must be in (0, 0.1] s, got {period!r}")
        self.robot = robot
        self.scenario = scenario or Scenario(name="arm")
        self.engine = engine
        self.period = float(period)
        self.q0 = robot.q_reference.copy() if q0 is None else np.asarray(q0, dtype=float)
        self.limits = limits or ArmLimits.from_robot(robot, torque_rate=1000.0)
        self.adds_gravity = bool(adds_gravity)
        self.realtime = bool(realtime)
        self.lost_limit = int(lost_limit)
        self.name = f"sim:{robot.name}" + ("" if self.realtime else " (lock step)")
        self.state = ArmState(robot.nq, robot.nv)
        self._model = robot.model.copy()
        self._data = self._model.createData()
        nq, nv = robot.nq, robot.nv
        self._in = np.zeros(4 + nq + 2 * nv)  # k, t, q, dq, tau, success rate, fault
        self._out = np.zeros(2 + nv)  # k, flag, tau
        self._conn = None
        self._proc = None
        self._k = -1

    # ------------------------------------------------------------------ the arm
    def connect(self) -> ArmState:
        # fork: the plant's process needs nothing re-imported (spawn would run a user's script
        # again, where it lacks the ``if __name__ == "__main__"`` guard)
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        mine, theirs = ctx.Pipe(duplex=True)
        r = self.robot
        spec = {
            "urdf": str(r.urdf_path),
            "lock": list(r.locked_joints),
            "armature": np.asarray(r.model.armature, dtype=float).tolist(),
            "scenario": self.scenario,
            "engine": self.engine,
            "period": self.period,
            "q0": self.q0,
            "limits": self.limits,
            "adds_gravity": self.adds_gravity,
            "realtime": self.realtime,
            "lost_limit": self.lost_limit,
        }
        self._proc = ctx.Process(target=_serve, args=(theirs, spec), daemon=True)
        self._proc.start()
        theirs.close()
        self._conn = mine
        self._receive(timeout=60.0)  # loading the plant takes a moment
        return self.state

    def start(self) -> None:
        self._out[:] = 0.0
        self._out[1] = _START
        self._send()

    def read(self) -> ArmState:
        self._receive(STATE_TIMEOUT)
        return self.state

    def write(self, tau: np.ndarray, last: bool = False) -> None:
        out = self._out
        out[0] = self._k
        out[1] = _FINISH if last else 0.0
        out[2:] = tau
        self._send()

    def stop(self) -> None:
        conn, self._conn = self._conn, None
        proc, self._proc = self._proc, None
        if conn is not None:
            try:
                self._out[1] = _CLOSE
                conn.send_bytes(self._out)
            except (OSError, ValueError):
                pass
            conn.close()
        if proc is not None:
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5.0)

    def gravity(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        if self.adds_gravity:
            out[:] = pin.computeGeneralizedGravity(self._model, self._data, q)
        else:
            out[:] = 0.0
        return out

    def describe(self) -> dict:
        return {
            **super().describe(),
            "engine": self.engine,
            "realtime": self.realtime,
            "lost_limit": self.lost_limit,
            "scenario": self.scenario.to_dict(),
        }

    # ------------------------------------------------------------------ the pipe
    def _send(self) -> None:
        try:
            self._conn.send_bytes(self._out)
        except (OSError, ValueError, AttributeError):
            raise ArmError("the simulated arm's process is gone", cause="connection_lost") from None

    def _receive(self, timeout: float) -> None:
        conn = self._conn
        try:
            if conn is None or not conn.poll(timeout):
                raise ArmError(
                    f"the simulated arm sent no state for {timeout:g} s", cause="connection_lost"
                )
            conn.recv_bytes_into(self._in)
            while conn.poll(0.0):  # the newest state, as the arm's UDP stream gives it
                conn.recv_bytes_into(self._in)
        except (EOFError, OSError):
            raise ArmError("the simulated arm's process is gone", cause="connection_lost") from None
        x, s = self._in, self.state
        nq, nv = s.q.size, s.dq.size
        self._k = x[0]
        s.t = float(x[1])
        s.q[:] = x[2 : 2 + nq]
        s.dq[:] = x[2 + nq : 2 + nq + nv]
        s.tau[:] = x[2 + nq + nv : 2 + nq + 2 * nv]
        s.success_rate = float(x[2 + nq + 2 * nv])
        code = int(x[3 + nq + 2 * nv])
        s.error = FAULTS[code - 1] if code else ""


def _serve(conn, spec) -> None:
    """The plant's process: the loop of the module docstring."""
    robot = load_robot(spec["urdf"], lock_joints=spec["lock"], armature=spec["armature"])
    period, limits = spec["period"], spec["limits"]
    engine = make_engine(spec["engine"])
    engine.start(robot, spec["scenario"], period)
    model = robot.model.copy()
    data = model.createData()
    nq, nv = robot.nq, robot.nv
    q = np.array(spec["q0"], dtype=float)
    dq = np.zeros(nv)
    U = np.zeros(nv)  # the command held
    applied = np.zeros(nv)
    cmd = np.zeros(2 + nv)
    out = np.zeros(4 + nq + 2 * nv)
    received = np.ones(RATE_WINDOW, dtype=bool)
    rate_max = limits.torque_rate * period * (1.0 + 1e-9)
    eff = limits.effort * (1.0 + 1e-9)
    fault = 0
    running = False

    def publish(k: float, t: float) -> None:
        out[0], out[1] = k, t
        out[2 : 2 + nq] = q
        out[2 + nq : 2 + nq + nv] = dq
        out[2 + nq + nv : 2 + nq + 2 * nv] = applied
        out[2 + nq + 2 * nv] = received.mean()
        out[3 + nq + 2 * nv] = fault
        conn.send_bytes(out)

    try:
        publish(-1.0, 0.0)
        while not running:  # idle: the arm holds itself until torque control starts
            conn.recv_bytes_into(cmd)
            if cmd[1] == _CLOSE:
                return
            running = cmd[1] == _START
        realtime = spec["realtime"]
        lost_row = 0
        k = 0
        since = 1  # cycles since the last command arrived
        t_start = time.perf_counter()
        g = np.zeros(nv)
        while True:
            t = k * period
            if k > 0:
                got = False
                while True:  # every command since the last tick, in the order they came
                    if realtime and not conn.poll(0.0):
                        break
                    conn.recv_bytes_into(cmd)
                    if cmd[1] == _CLOSE:
                        return
                    got = True
                    new = cmd[2:]
                    if not fault and (np.abs(new) > eff).any():
                        fault = 2
                    elif not fault and (np.abs(new - U) > rate_max * since).any():
                        fault = 3
                    U[:] = new
                    since = 1
                    if cmd[1] == _FINISH or not realtime:
                        break
                received[k % RATE_WINDOW] = got
                if got:
                    lost_row = 0
                    if cmd[1] == _FINISH:
                        break
                else:
                    lost_row += 1
                    since += 1
                    if lost_row >= spec["lost_limit"] and not fault:
                        fault = 1
            if spec["adds_gravity"]:
                g[:] = pin.computeGeneralizedGravity(model, data, q)
            np.add(U, g, out=applied)
            if not fault and (np.abs(dq) > limits.velocity).any():
                fault = 4
            publish(float(k), t)
            if fault:
                break
            q, dq = engine.advance(t, q, dq, applied)
            k += 1
            if realtime:
                wait = t_start + k * period - time.perf_counter()
                if wait > 0.0:
                    time.sleep(wait)
                elif wait < -period:  # the arm itself fell behind (its process stalled): its
                    # clock waits with it, so that its next state gives the client a whole
                    # period, and its own stall delays state and answer alike (never a lost
                    # cycle of the client's, as the FCI counts in cycles)
                    t_start -= wait
        # a fault or the end of the motion: the arm holds itself; answer reads until closed
        while True:
            conn.recv_bytes_into(cmd)
            if cmd[1] == _CLOSE:
                return
            publish(float(k), k * period)
    except (EOFError, OSError, BrokenPipeError):
        return
    finally:
        conn.close()
