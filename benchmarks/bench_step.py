"""Time of one controller step() for every law, beside one raw computeJointTorqueRegressor call.

Laws that adapt physical parameters (direct, indirect, composite, combined, combined-robust) are
timed three times: with the paper's gradient update, with ``adaptation="projection"`` and, where
the unknowns are whole bodies (not on the two-link arm), with ``adaptation="bregman"``. Each
variant records its own closed loop, so the projection is timed on the states it really sees.

Each law first runs 500 steps in closed loop with its plant (the robot, semi-implicit Euler
substeps) to record the states it sees; the timed part replays those states into the same,
reset controller, so only step() is timed and the adaptive state evolves as on a real arm.

A second table gives, for every rule that can bind, what a real-time loop budgets for: the
number of times per 100 samples the rule changed a step (a projection that bound — the
combined law projects both Θ_d and Θ̂_c — or the natural law's mass bound), and the median,
99th percentile and largest step time (each step the fastest of five replays).

Run: python benchmarks/bench_step.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _timing import per_call_us, print_table, record_states, replay_each_us, replay_us

import pinadapt as pa

ROBOTS = ["two-link", "ur5", "panda_arm"]
N = 500
ADAPTATIONS = ("gradient", "projection", "bregman")


def record(c, robot, q0, ref):
    return record_states(c, robot, q0, ref, N)


#: rows of the step-time distribution table, filled by bench_robot
SPREAD: list[list[str]] = []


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
        adapts = "adaptation" in pa.LAWS[law].options
        times = {}
        for kind in ADAPTATIONS if adapts else ("gradient",):
            opts = {"adaptation": kind} if adapts else {}
            try:
                c = pa.make_controller(law, robot, **opts)
            except pa.ParameterError:  # bregman on column unknowns (two-link arm)
                continue
            states = record(c, robot, q0, ref)
            times[kind] = replay_us(c, states)
            if kind != "gradient":
                each = replay_each_us(c, states, repeat=5)
                c.reset()
                c.rule.active_ = 0
                for st in states:
                    c.step(*st)
                # projections (the combined law projects Θ_d and Θ̂_c) or mass-bound steps
                bound = 100.0 * c.rule.active_ / len(states)
                med, p99 = np.percentile(each, [50, 99])
                SPREAD.append(
                    [
                        name,
                        law,
                        kind,
                        f"{bound:.0f}",
                        f"{med:.1f}",
                        f"{p99:.1f}",
                        f"{each.max():.1f}",
                    ]
                )
        g = times["gradient"]
        row = [name, str(robot.nv), law, f"{g:.1f}"]
        for kind in ADAPTATIONS[1:]:
            row.append(f"{times[kind]:.1f} ({times[kind] / g:.2f}x)" if kind in times else "-")
        rows.append([*row, f"{raw:.2f}", f"{g / raw:.1f}x"])
    return rows


def main() -> None:
    rows = [row for name in ROBOTS for row in bench_robot(name)]
    header = ["robot", "nv", "law", "gradient us", "projection us", "bregman us"]
    print_table([*header, "raw regressor us", "gradient/raw"], rows)
    print()
    print("step time over the replay, rules that can bind (each step: the fastest of 5 replays)")
    spread = ["robot", "law", "rule", "acted /100 samples", "median us", "p99 us", "max us"]
    print_table(spread, SPREAD)
    print()
    for robot, nv, law, step, proj, breg, raw, ratio in rows:
        if int(nv) < 7:
            continue
        if law == "combined":
            ok = float(step) < 40.0 and float(step) <= 8.0 * float(raw)
            print(
                f"combined on {robot} ({nv} DOF): {step} us per step, {ratio} one raw call "
                f"(targets: < 40 us and <= 8x): {'met' if ok else 'NOT met'}"
            )
            p = float(proj.split()[0])
            print(f"combined + projection on {robot}: {p:.1f} us (target < 40 us): {_met(p < 40)}")
        if proj != "-":
            r = float(proj.split()[0]) / float(step)
            print(
                f"{law} projection/gradient on {robot}: {r:.2f}x (target <= 1.3x): {_met(r <= 1.3)}"
            )
        if breg != "-":
            r = float(breg.split()[0]) / float(step)
            print(f"{law} bregman/gradient on {robot}: {r:.2f}x (target <= 2x): {_met(r <= 2.0)}")


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


if __name__ == "__main__":
    main()
