"""Identification from a simulated log, on UR5 and Panda: what it recovers and what it costs.

The plant is the shipped URDF with every body's mass distribution changed by a seeded ±20 %
(scaled and stretched, consistent), joint friction (viscous 0.5 % and Coulomb 1 % of each
joint's effort limit), integrated by the MuJoCo engine; the log is 30 s at 500 Hz of the
designed excitation with 1 mrad / 0.01 rad/s noise on q and q̇. Identified with the shipped
URDF as the prior. Writes docs/benchmarks/identification.md.

Run: python benchmarks/bench_identify.py
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
from _report import write_page

import pinadapt as pa
from pinadapt.identify.excitation import design_excitation
from pinadapt.identify.identification import identify, simulated_log, write_urdf
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, perturbed_robot, realistic_scenario

DOCS = Path(__file__).resolve().parents[1] / "docs"
ARMS = ("ur5", "panda_arm")
LAWS = ("direct", "combined-robust")


def rigid_ratio(res, plant, idn, robot):
    """Held-out rigid-body torque RMS error of the identified and of the shipped model, on the
    plant's true states (the last 30 % of the log)."""
    ddq = np.gradient(res.dq, res.t, axis=0)
    models = [plant.model, idn.model(), robot.model]
    datas = [m.createData() for m in models]
    e_id, e_urdf = [], []
    for i in range(int(0.7 * res.t.size), res.t.size - 2, 3):
        x = (res.q[i], res.dq[i], ddq[i])
        t = pin.rnea(models[0], datas[0], *x)
        e_id.append(pin.rnea(models[1], datas[1], *x) - t)
        e_urdf.append(pin.rnea(models[2], datas[2], *x) - t)
    return float(np.sqrt(np.mean(np.square(e_id)))), float(np.sqrt(np.mean(np.square(e_urdf))))


def main() -> None:
    warnings.simplefilter("ignore", pa.AssumptionWarning)
    rows, track = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name in ARMS:
            robot = pa.load_robot(name)
            t0 = time.perf_counter()
            ex = design_excitation(robot)
            t_design = time.perf_counter() - t0
            truth = perturbed_robot(robot, 0.2, seed=3, reshape=True)
            urdf = write_urdf(truth, truth.inertial_parameters(), Path(tmp) / f"{name}.urdf")
            plant = pa.load_robot(str(urdf), lock_joints=robot.locked_joints)
            fv, fc = 0.005 * robot.effort_limit, 0.01 * robot.effort_limit
            log, res = simulated_log(plant, ex.trajectory, viscous=fv, coulomb=fc, engine="mujoco")
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                idn = identify(log, robot)
                times.append(time.perf_counter() - t0)
            r_id, r_urdf = rigid_ratio(res, plant, idn, robot)
            nb = idn.base_T.shape[0]
            ok = idn.identified[:nb]
            theta = idn.base_T @ plant.inertial_parameters()
            rel = np.abs(idn.theta_wls[:nb] - theta) / np.maximum(np.abs(theta), 1e-12)
            v = idn.validation
            rows.append([
                name, f"{robot.nv}", f"{ex.condition_start:.3g} → {ex.condition:.3g}",
                f"{t_design:.1f}", f"{min(times):.2f}", f"{r_urdf:.3g}", f"{r_id:.3g}",
                f"{r_id / r_urdf:.3f}", f"{v['all_identified'] / v['all_urdf']:.3f}",
                f"{int(ok.sum())} of {nb}", f"{100 * rel[ok].max():.2f}",
                f"{idn.min_eigenvalues().min():.2g}",
            ])  # fmt: skip
            print(name, rows[-1], flush=True)
            scenario, _ = realistic_scenario(plant, ["pickup"])
            scenario = dataclasses.replace(scenario, friction_viscous=fv, friction_coulomb=fc)
            reference = arm_reference(robot)
            for law in LAWS:
                errs = []
                for model_robot in (robot, idn.identified_robot()):
                    ctrl = pa.make_controller(law, model_robot, friction=True)
                    out = simulate(ctrl, reference, plant=plant, scenario=scenario, T=10.0)
                    errs.append(out.metrics["rms_error"])
                track.append([name, law, f"{errs[0]:.4g}", f"{errs[1]:.4g}",
                              f"{errs[1] / errs[0]:.2f}"])  # fmt: skip
                print(name, law, track[-1], flush=True)
    from _report import table

    write_page(
        DOCS / "benchmarks" / "identification.md",
        "Identification from a log",
        "The plant: the shipped URDF with every body's mass distribution changed by a seeded "
        "±20 % (scaled and stretched: consistent), viscous and Coulomb joint friction (0.5 % "
        "and 1 % of each joint's effort limit), integrated by the MuJoCo engine. The log: 30 s "
        "at 500 Hz of the designed excitation, with 1 mrad and 0.01 rad/s of noise on the "
        "logged q and q̇. The prior: the shipped URDF. *Rigid-body error*: RMS over all joints "
        "of the model's torque minus the plant's on the held-out last 30 % (true states); "
        "*held-out ratio*: the same for the logged torque (friction and noise included); "
        "*identified*: base parameters whose relative standard error is below 2 %, and their "
        "largest error against the plant's. Identification time: the best of three runs of "
        "`identify` on the log.",
        [
            "arm",
            "nv",
            "condition (start → designed)",
            "design [s]",
            "identify [s]",
            "rigid-body error, URDF [N·m]",
            "identified [N·m]",
            "ratio",
            "held-out ratio",
            "identified",
            "their largest error [%]",
            "smallest pseudo-inertia eigenvalue",
        ],
        rows,
        [
            "",
            "## The pickup on the plant, with the shipped and with the identified model",
            "",
            "The bench's pickup (its reference, the rated payload at 1 s, the plant's "
            "friction), 10 s; each law adapts the end body's ten parameters and the joints' "
            "friction, starting from the model's values. RMS tracking error [rad]:",
            "",
            table(["arm", "law", "shipped URDF", "identified URDF", "ratio"], track),
        ],
        command="python benchmarks/bench_identify.py",
    )


if __name__ == "__main__":
    sys.exit(main())
