"""Step time on serial chains of 2 to 50 links with the end body unknown, beside one ``rnea`` call.

Chains from :func:`pinadapt.model.urdf.chain_urdf` (0.3 m, 1 kg rods). For each length: one
``pin.rnea`` call, then the direct law (passive form, the default off the paper's arm, and the
non-passive form) and the combined law, each replaying 300 recorded closed-loop states (PD on
the same chain makes the states, so every law is timed on the same motion; best of 5). With a
fixed set of unknown bodies every step should grow like the RNEA, i.e. linearly in n: the
ratio to ``rnea`` should stay flat.

Run: python benchmarks/bench_chain.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from _timing import per_call_us, print_table, record_states, replay_us

import pinadapt as pa

LENGTHS = (2, 7, 14, 28, 50)
N = 300
LAWS = (("direct", {}), ("direct", {"feedforward": "nonpassive"}), ("combined", {}))


def record(robot):
    """The states of PD on the chain tracking a slow sinusoid on every joint."""
    k = np.arange(robot.nv)

    def ref(t):
        return (
            robot.integrate(robot.q_reference, 0.05 * np.sin(t + k)),
            0.05 * np.cos(t + k),
            -0.05 * np.sin(t + k),
        )

    return record_states(pa.make_controller("pd", robot), robot, robot.q_reference, ref, N)


def main() -> None:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in LENGTHS:
            path = Path(tmp) / f"chain{n}.urdf"
            path.write_text(pa.model.urdf.chain_urdf(n))
            robot = pa.load_robot(path)
            m, d = robot.model, robot.model.createData()
            qa, va = robot.q_reference, np.full(n, 0.1)
            rnea = per_call_us(lambda m=m, d=d, qa=qa, va=va: pin.rnea(m, d, qa, va, va))
            states = record(robot)
            row = [str(n), f"{rnea:.2f}"]
            for law, opts in LAWS:
                best = replay_us(pa.make_controller(law, robot, **opts), states)
                row.append(f"{best:.1f} ({best / rnea:.1f}x)")
            rows.append(row)
    header = ["links", "rnea us", "direct us", "direct non-passive us", "combined us"]
    print_table(header, rows)
    r7 = next(r for r in rows if r[0] == "7")
    r50 = next(r for r in rows if r[0] == "50")
    rnea_growth = float(r50[1]) / float(r7[1])
    print(f"\nrnea grows {rnea_growth:.2f}x from 7 to 50 links")
    for k, name in enumerate(header[2:]):
        step7, step50 = (float(r[2 + k].split()[0]) for r in (r7, r50))
        ratio7, ratio50 = step7 / float(r7[1]), step50 / float(r50[1])
        grows = ratio50 / ratio7
        verdict = "linear or better" if grows <= 2.0 else "grows faster than rnea"
        print(
            f"{name}: {step7:.1f} -> {step50:.1f} us ({step50 / step7:.2f}x); ratio to rnea "
            f"{ratio7:.1f}x -> {ratio50:.1f}x, i.e. x{grows:.2f} (target: within 2x): {verdict}"
        )


if __name__ == "__main__":
    main()
