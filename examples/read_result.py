"""Read a saved Result — with pinadapt, and with plain numpy + json (no pinadapt needed).

python examples/read_result.py RESULT_FOLDER
"""

import json
import sys
from pathlib import Path

import numpy as np

folder = Path(sys.argv[1] if len(sys.argv) > 1 else "paper_arm_out/combined")

# 1. without pinadapt: arrays.npz and result.json
arrays = np.load(folder / "arrays.npz")
meta = json.loads((folder / "result.json").read_text())
print("law:", meta["options"]["controller"]["law"], "| status:", meta["status"])
print("arrays:", ", ".join(f"{k}{arrays[k].shape}" for k in sorted(arrays.files)))
t, e = arrays["t"], arrays["e"]
print(f"final error {np.abs(e[-1]).max():.2e} rad at t = {t[-1]:.3f} s")

# 2. with pinadapt: a Result object with metrics and the options that made it
from pinadapt.results import Result  # noqa: E402

r = Result.load(folder)
print(r.summary())
if "theta_hat" in r.signals:
    print(
        "final estimate:",
        np.round(r.signals["theta_hat"][-1], 4),
        "true:",
        np.round(r.theta_true[-1], 4),
    )
