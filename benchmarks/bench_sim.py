"""Wall time of one 20 s §6 run (10 000 control steps) per law on both engines (Pinocchio and,
when installed, MuJoCo), and of the whole reproduction; and simulate() against a floor loop of
its own: the same plant integrated the same way (RK4, 2 substeps a sample) and nothing else
(and that loop with the controller's step in it, for what the step itself costs).

Run: python benchmarks/bench_sim.py            (--floor: the floor comparison only)
"""

from __future__ import annotations

import math
import tempfile
import time

from _timing import print_table

import pinadapt as pa
from pinadapt.sim import paper_scenario, simulate
from pinadapt.study import reproduce

Q0 = (-math.pi / 2, 0.57)


def floor_loop(ctrl, T: float = 20.0, substeps: int = 2, with_step: bool = False) -> float:
    """Seconds of the bare loop: the plant by RK4 with ``substeps`` steps of Pinocchio's ABA a
    sample, the torque held over it — zero, or with ``with_step`` the controller's for the §6
    reference (an ABA costs the same whatever the state)."""
    import numpy as np
    import pinocchio as pin

    from pinadapt.sim.reference import ReferenceModel

    robot = ctrl.robot
    m, d = robot.model, robot.model.createData()
    n = round(T / ctrl.dt)
    Qd, dQd, ddQd = ReferenceModel().sample(robot, np.arange(n) * ctrl.dt)
    q, dq = np.array(Q0), np.zeros(robot.nv)
    h = ctrl.dt / substeps
    ctrl.reset()
    t0 = time.perf_counter()
    tau = np.zeros(robot.nv)
    for k in range(n):
        if with_step:
            tau = ctrl.step(k * ctrl.dt, q, dq, Qd[k], dQd[k], ddQd[k])
        for _ in range(substeps):
            a1 = pin.aba(m, d, q, dq, tau)
            q2, v2 = q + 0.5 * h * dq, dq + 0.5 * h * a1
            a2 = pin.aba(m, d, q2, v2, tau)
            q3, v3 = q + 0.5 * h * v2, dq + 0.5 * h * a2
            a3 = pin.aba(m, d, q3, v3, tau)
            q4, v4 = q + h * v3, dq + h * a3
            a4 = pin.aba(m, d, q4, v4, tau)
            q = q + (h / 6) * (dq + 2 * v2 + 2 * v3 + v4)
            dq = dq + (h / 6) * (a1 + 2 * a2 + 2 * a3 + a4)
    return time.perf_counter() - t0


def floor_comparison(law: str = "combined", rounds: int = 5) -> float:
    """simulate() over the floor loop for ``law`` (the smallest of ``rounds`` alternated runs
    of each); prints both and the ratio against the target of 2.5×."""
    ctrl = pa.make_controller(law, "two-link")
    sim_best = floor_best = step_best = math.inf
    for _ in range(rounds):
        floor_best = min(floor_best, floor_loop(ctrl))
        step_best = min(step_best, floor_loop(ctrl, with_step=True))
        ctrl.reset()
        t0 = time.perf_counter()
        simulate(ctrl, scenario=paper_scenario("ideal"), T=20.0, q0=Q0)
        sim_best = min(sim_best, time.perf_counter() - t0)
    ratio = sim_best / floor_best
    print(
        f"{law}, 20 s §6 run (smallest of {rounds}): simulate {sim_best:.3f} s; the plant's "
        f"loop alone {floor_best:.3f} s, with the controller's step {step_best:.3f} s; "
        f"simulate / plant loop {ratio:.2f}x (target <= 2.5x): {'met' if ratio <= 2.5 else 'NOT met'}"
    )
    return ratio


def main() -> None:
    import sys

    floor_comparison()
    if "--floor" in sys.argv:
        return
    try:
        import mujoco  # noqa: F401

        engines = ("pinocchio", "mujoco")
    except ImportError:
        engines = ("pinocchio",)
    rows = []
    ratios = []
    for law, _, _ in pa.list_laws():
        ctrl = pa.make_controller(law, "two-link")
        times = {}
        for engine in engines:
            best = math.inf
            for _ in range(3):
                ctrl.reset()
                t0 = time.perf_counter()
                r = simulate(
                    ctrl,
                    scenario=paper_scenario("ideal"),
                    T=20.0,
                    q0=(-math.pi / 2, 0.57),
                    engine=engine,
                )
                best = min(best, time.perf_counter() - t0)
            times[engine] = best
        row = [law, r.status, str(r.t.size), f"{times['pinocchio']:.3f}"]
        if "mujoco" in times:
            ratios.append(times["mujoco"] / times["pinocchio"])
            row.append(f"{times['mujoco']:.3f} ({ratios[-1]:.2f}x)")
        rows.append(row)
    header = ["law", "status", "steps", "pinocchio engine, s (best of 3)"]
    print_table(header + (["mujoco engine, s"] if len(engines) > 1 else []), rows)
    if ratios:
        worst = max(ratios)
        print(
            f"\nMuJoCo engine / Pinocchio engine: {min(ratios):.2f}x to {worst:.2f}x "
            f"(target <= 1.5x): {'met' if worst <= 1.5 else 'NOT met'}"
        )
    print()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        reproduce(None, T=20.0, progress=False, extension=False)
        paper = time.perf_counter() - t0
        t0 = time.perf_counter()
        reproduce(None, T=20.0, progress=False)
        runs = time.perf_counter() - t0
        t0 = time.perf_counter()
        reproduce(tmp, T=20.0, progress=False)
        full = time.perf_counter() - t0
    from pinadapt.study.runner import select

    n, m = len(select(None, False)), len(select(None, True))
    print_table(
        ["whole study (2 processes; figures' runs, ideal twins, probes)", "runs", "wall s"],
        [
            ["paper's runs only (--no-extension)", str(n), f"{paper:.1f}"],
            ["with the extension, runs only", str(m), f"{runs:.1f}"],
            ["with results, figures, report", str(m), f"{full:.1f}"],
        ],
    )
    print(f"\nthe whole study under 60 s: {'met' if full < 60 else 'NOT met'}")


if __name__ == "__main__":
    main()
