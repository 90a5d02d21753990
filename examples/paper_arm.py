"""The paper's two-link arm end to end: the combined law against direct adaptive control.

Runs both laws on the §6 ideal scenario (payload picked up at t = 1 s), prints their metrics,
saves each Result and a plot of each run under OUT (default ./paper_arm_out).

    python examples/paper_arm.py [OUT]
"""

import math
import sys
from pathlib import Path

import pinadapt as pa
from pinadapt.sim import paper_scenario, simulate
from pinadapt.viz.plots import plot_run

out = Path(sys.argv[1] if len(sys.argv) > 1 else "paper_arm_out")
for law in ("direct", "combined"):
    options = {"feedforward": "nonpassive"} if law == "direct" else {}  # (82), as in §6
    ctrl = pa.make_controller(law, urdf="two-link", **options)
    result = simulate(ctrl, scenario=paper_scenario("ideal"), T=20.0, q0=(-math.pi / 2, 0.57))
    result.save(out / law)
    plot_run(result, out / f"{law}.png")
    m = result.metrics
    print(
        f"{law:9s} RMS error after the pickup {m['rms_after_payload']:.4f} rad, "
        f"chattering {m['chattering']:.0f} N·m/s, final parameter error {m['param_error']:.2%}"
    )
print(f"results and plots in {out}/")
