"""Time per call of every regressor form, beside one raw computeJointTorqueRegressor call.

Run: python benchmarks/bench_regressors.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _timing import per_call_us, print_table

import pinadapt as pa

ROBOTS = ["two-link", "ur5", "panda_arm"]


def bench_robot(name: str) -> list[list[str]]:
    robot = pa.load_robot(name)
    params = pa.Parameters(robot)  # default unknowns (paper's θ / end body's 10)
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng)
    dq, v, dv = (rng.standard_normal(robot.nv) for _ in range(3))
    s = dq - v
    m, d = robot.model, robot.model.createData()
    raw = per_call_us(lambda: pin.computeJointTorqueRegressor(m, d, q, dq, dv))
    forms = {
        "passive": lambda: params._passive(q, dq, v, dv),
        "passive (checked)": lambda: params.passive(q, dq, v, dv),
        "nonpassive": lambda: params._nonpassive(q, dq, s, dv),
        "plain": lambda: params._plain(q, dq, dv),
        "energy": lambda: params._energy(q, dq),
        "momentum": lambda: params._momentum(q, dq),
    }
    rows = []
    for form, fn in forms.items():
        t = per_call_us(fn)
        rows.append([name, str(robot.nv), form, f"{t:.2f}", f"{raw:.2f}", f"{t / raw:.2f}x"])
    return rows


def main() -> None:
    rows = [row for name in ROBOTS for row in bench_robot(name)]
    print_table(["robot", "nv", "form", "us/call", "raw regressor us", "ratio"], rows)


if __name__ == "__main__":
    main()
