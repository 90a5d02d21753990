"""Time of one controller step() for every law, beside one raw computeJointTorqueRegressor call.

Each law first runs 500 steps in closed loop with its plant (the robot, semi-implicit Euler
substeps) to record the states it sees; the timed part replays those states into the same,
reset controller, so only step() is timed and the adaptive state evolves as on a real arm.

Run: python benchmarks/bench_step.py
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from _timing import per_call_us, print_table

import pinadapt as pa

ROBOTS = ["two-link", "ur5", "panda_arm"]
N = 500


def record(c, robot, q0, ref):
    m, d = robot.model, robot.model.createData()
    q, dq = q0.copy(), np.zeros(robot.nv)
    states = []
    for k in range(N):
        t = k * c.dt
        q_d, dq_d, ddq_d = ref(t)
        states.append((t, q.copy(), dq.copy(), q_d, dq_d, ddq_d))
        tau = c.step(t, q, dq, q_d, dq_d, ddq_d)
        for _ in range(4):
            dq = dq + 0.25 * c.dt * pin.aba(m, d, q, dq, tau)
            q = pin.integrate(m, q, 0.25 * c.dt * dq)
    return states


def bench_robot(name: str) -> list[list[str]]:
    robot = pa.load_robot(name)
    q_ref = robot.q_reference
    amp = 0.3 * np.ones(robot.nv)

    def ref(t):
        return (
            pin.integrate(robot.model, q_ref, amp * np.sin(2 * t)),
            2 * amp * np.cos(2 * t),
            -4 * amp * np.sin(2 * t),
        )

    q0 = robot.integrate(ref(0.0)[0], np.full(robot.nv, 0.05))
    m, d = robot.model, robot.model.createData()
    qa, dqa, aa = q0, np.full(robot.nv, 0.3), np.full(robot.nv, 0.2)
    raw = per_call_us(lambda: pin.computeJointTorqueRegressor(m, d, qa, dqa, aa))
    rows = []
    for law, _, _ in pa.list_laws():
        c = pa.make_controller(law, robot)
        states = record(c, robot, q0, ref)
        best = float("inf")
        for _ in range(5):
            c.reset()
            t0 = time.perf_counter()
            for s in states:
                c.step(*s)
            best = min(best, (time.perf_counter() - t0) / N * 1e6)
        rows.append([name, str(robot.nv), law, f"{best:.1f}", f"{raw:.2f}", f"{best / raw:.1f}x"])
    return rows


def main() -> None:
    rows = [row for name in ROBOTS for row in bench_robot(name)]
    print_table(["robot", "nv", "law", "step us", "raw regressor us", "ratio"], rows)
    for robot, nv, law, step, raw, ratio in rows:
        if law == "combined" and int(nv) >= 7:
            ok = float(step) < 40.0 and float(step) <= 8.0 * float(raw)
            print(
                f"\ncombined on {robot} ({nv} DOF): {step} us per step, {ratio} one raw call "
                f"(targets: < 40 us and <= 8x): {'met' if ok else 'NOT met'}"
            )


if __name__ == "__main__":
    main()
