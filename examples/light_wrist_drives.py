"""A light wrist and the drives' inertia: UR10 picks up its rated 10 kg, bare URDF against the
same arm with 0.1 kg m² of rotor inertia on every joint (what a geared drive reflects; a URDF
has no field for it, so pass it to load_robot).

    python examples/light_wrist_drives.py
"""

import numpy as np

import pinadapt as pa
from pinadapt.sim import simulate
from pinadapt.sim.realism import arm_reference, realistic_scenario

for label, robot in (
    ("bare URDF", pa.load_robot("ur10")),
    ("drives 0.1 kg m^2", pa.load_robot("ur10", armature=0.1)),
):
    scenario, _ = realistic_scenario(robot, ["pickup"])  # the rated payload at t = 1 s
    ctrl = pa.make_controller("direct", robot)  # gains derived from the robot, drives included
    result = simulate(ctrl, arm_reference(robot), scenario=scenario, T=10.0)
    after = result.e[result.t >= 1.0]
    per_joint = np.sqrt(np.mean(after**2, axis=0))
    print(
        f"{label:18s} {result.status}: worst joint {per_joint.max():.4f} rad "
        f"(joint {robot.joint_names[int(per_joint.argmax())]}), "
        f"last joint's feedback K = {np.diag(ctrl.gains.K)[-1]:.3f}"
    )
