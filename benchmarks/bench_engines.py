"""The two engines side by side: how far apart a run's trajectories end on Pinocchio and on
MuJoCo, and what each engine's run costs. Same controller, scenario and RK4 steps; only the
dynamics code differs. Writes docs/benchmarks/engines.md.

Run: python benchmarks/bench_engines.py
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
from _report import write_page

import pinadapt as pa
from pinadapt.sim import PayloadEvent, Scenario, paper_scenario, simulate
from pinadapt.sim.reference import MultiSine

PAGE = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "engines.md"
Q0 = (-math.pi / 2, 0.57)


def cases():
    """(label, controller factory, simulate keywords) of each comparison."""
    paper = {"T": 20.0, "q0": Q0}
    yield (
        "§6 direct law, ideal",
        lambda: pa.make_controller("direct"),
        {
            "scenario": paper_scenario("ideal"),
            **paper,
        },
    )
    yield (
        "§6 direct law, disturbances (83)",
        lambda: pa.make_controller("direct"),
        {
            "scenario": paper_scenario("disturbance"),
            **paper,
        },
    )
    yield (
        "§6 direct law K_d = I, lag (84) η = 0.1",
        lambda: pa.make_controller("direct", K_d=1.0),
        {"scenario": paper_scenario("unmodelled", 0.1), **paper},
    )
    yield (
        "§6 combined law, ideal",
        lambda: pa.make_controller("combined"),
        {
            "scenario": paper_scenario("ideal"),
            **paper,
        },
    )
    ur5 = pa.load_robot("ur5")
    yield (
        "UR5 direct law, 2 kg pickup on tool0",
        lambda: pa.make_controller("direct", ur5),
        {
            "reference": MultiSine(amplitudes=0.3),
            "scenario": Scenario(
                (PayloadEvent(1.0, pa.Payload.point(2.0, (0, 0, 0.05)), "tool0"),)
            ),
            "T": 8.0,
        },
    )
    panda = pa.load_robot("panda_arm")
    yield (
        "Panda direct law, 1 kg pickup",
        lambda: pa.make_controller("direct", panda),
        {
            "reference": MultiSine(amplitudes=0.3),
            "scenario": Scenario((PayloadEvent(1.0, pa.Payload.point(1.0, (0, 0, 0.05))),)),
            "T": 8.0,
        },
    )


def main() -> None:
    rows = []
    for label, make, kw in cases():
        runs, walls = [], []
        for engine in ("pinocchio", "mujoco"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                runs.append(simulate(make(), engine=engine, **kw))
                walls.append(time.perf_counter() - t0)
        a, b = runs
        m = min(a.t.size, b.t.size)
        gap_q = float(np.abs(a.q[:m] - b.q[:m]).max())
        gap_tau = float(np.abs(a.tau_joint[:m] - b.tau_joint[:m]).max())
        rms = abs(a.metrics["rms_error"] - b.metrics["rms_error"])
        rows.append(
            [
                label,
                f"{a.status} / {b.status}",
                f"{gap_q:.1e}",
                f"{gap_tau:.1e}",
                f"{rms:.1e}",
                f"{walls[0]:.2f}",
                f"{walls[1]:.2f}",
                f"{walls[1] / walls[0]:.2f}",
            ]
        )
        print(" | ".join(rows[-1]), flush=True)
    write_page(
        PAGE,
        "The two engines: agreement and cost",
        "Each run twice, its plant integrated by Pinocchio and by MuJoCo with the same "
        "controller, scenario and RK4 steps (2 a sample). The largest difference over the run "
        "of the joint angles and of the torque that reached the joints, the difference of the "
        "two runs' RMS error, and each run's wall time (one run each, on this machine).",
        [
            "run",
            "status (Pinocchio / MuJoCo)",
            "max Δq [rad]",
            "max Δτ [N·m]",
            "Δ RMS error [rad]",
            "Pinocchio [s]",
            "MuJoCo [s]",
            "MuJoCo / Pinocchio",
        ],
        rows,
        [
            "A smooth law's runs agree to rounding. A law with a sharp switching function "
            "(the combined law's δ = 0.001) amplifies rounding differences after its "
            "transients; its metrics still agree. `tests/test_engines.py` asserts the "
            "agreement of the smooth runs and the combined law's metrics.",
        ],
        command="python benchmarks/bench_engines.py",
    )
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
