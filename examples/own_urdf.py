"""Your own arm: a UR5 from its URDF picks up a 2 kg payload; two laws compared.

Gains are derived from the robot (see pinadapt.control.factory), the unknowns are the ten inertial
parameters of the wrist's last link, where the payload goes.

    python examples/own_urdf.py [OUT]
"""

import sys
from pathlib import Path

import numpy as np

import pinadapt as pa
from pinadapt.sim import PayloadEvent, Scenario, simulate
from pinadapt.sim.reference import MultiSine

out = Path(sys.argv[1] if len(sys.argv) > 1 else "own_urdf_out")
robot = pa.load_robot("ur5")  # or pa.load_robot("path/to/your_arm.urdf")
urdf = robot.urdf_path
print(f"loaded {urdf} ({robot.nv} joints, end body {robot.end_body})")

payload = pa.Payload(2.0, com=[0.0, 0.0, 0.05], inertia=np.diag([2e-3, 2e-3, 2e-3]))
scenario = Scenario(payloads=(PayloadEvent(1.0, payload, body="tool0"),))
reference = MultiSine(amplitudes=0.3, frequencies=(0.2, 0.45, 0.7), seed=1)

for law in ("direct", "vsa3", "combined"):
    ctrl = pa.make_controller(law, urdf=str(urdf))
    result = simulate(ctrl, reference, scenario=scenario, T=8.0)
    result.save(out / law)
    m = result.metrics
    print(
        f"{law:9s} {result.status}: RMS error after the pickup {m['rms_after_payload']:.4f} rad, "
        f"peak torque {m['effort_peak']:.1f} N·m"
    )
