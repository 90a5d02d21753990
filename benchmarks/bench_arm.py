"""Every law on franka-sim through pylibfranka, as on a Franka: the FCI's communication
constraints and motion limits enforced, an FR3 built from franka-sim's URDF with its drives'
armature, damping and friction, and an unknown 2 kg load on the flange whose weight the arm
does not compensate. A PD run in the same session is the machine's own baseline of lost cycles
(franka-sim does not keep 1 kHz on a small machine), and computed torque on the nominal model
the baseline of tracking. Writes docs/benchmarks/arm.md.

    python benchmarks/bench_arm.py [--T 20] [--repeat 2] [--rules] [--laws direct combined-robust ...]

Needs pylibfranka (pip install ".[franka]") and franka-sim in a virtual environment of its own
(python -m venv .ci/franka-sim && .ci/franka-sim/bin/pip install franka-sim==1.1.7).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
from _report import CHOICE, provenance, write_page

import pinadapt as pa
from pinadapt.arm import FrankaArm, run
from pinadapt.sim.franka_sim import FrankaSim
from pinadapt.sim.realism import arm_reference

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "benchmarks" / "arm.md"
LOAD = pa.Payload.point(2.0, [0.0, 0.0, 0.05])
#: the criteria of the page: lost cycles at most the PD run's plus this [percentage points],
#: tracking this many times better than computed torque, the load read out within this share
LOST_MARGIN = 0.5
TRACKING = 3.0
LOAD_SHARE = 0.2
RULED = ("direct", "indirect", "composite", "combined", "combined-robust")


def one(sim, law, rule, T):
    sim.home()
    robot = sim.robot
    ctrl = pa.make_controller(law, robot, dt=1e-3, **({"adaptation": rule} if rule else {}))

    def ref(q0):
        return arm_reference(robot, base=q0, amplitude=0.2, speed=0.2)

    try:
        return run(FrankaArm("127.0.0.1", robot), ctrl, ref, T=T), None
    except pa.ArmError as exc:
        return exc.result, exc


def summary(result, stopped, T) -> dict:
    m = result.metrics if result is not None else {}
    last = result.t >= T - 10.0 if result is not None else None
    rms = (
        float(np.sqrt(np.mean(result.e[last] ** 2)))
        if result is not None and stopped is None and last.any()
        else math.nan
    )
    est = (result.estimate or {}) if result is not None else {}
    mass = next(iter(est.values()), {}).get("payload", {}).get("mass", math.nan)
    return {
        "status": "ok" if stopped is None else (stopped.reflex or stopped.cause),
        "ran": float(result.t[-1]) if result is not None and result.t.size else 0.0,
        "lost": 100.0 * (1.0 - m.get("command_success_rate", math.nan)),
        "p999": 1e3 * m.get("step_p999", math.nan),
        "max": 1e3 * m.get("step_max", math.nan),
        "first": 1e3 * m.get("first_step", math.nan),
        "rms": rms,
        "mass": mass if stopped is None else math.nan,
        "reflex": bool(stopped is not None and stopped.reflex),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=float, default=20.0, help="seconds per run (default 20)")
    ap.add_argument("--rules", action="store_true", help="every rule of the adapting laws")
    ap.add_argument("--laws", nargs="*", default=None, help="laws (default all)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each law, in rounds (default 2)")
    args = ap.parse_args()
    warnings.simplefilter("ignore", pa.AssumptionWarning)
    laws = args.laws or [x for x in pa.LAWS if x not in ("pd", "computed-torque")]
    cases = []
    for law in laws:
        cases.append((law, None))
        if args.rules and law in RULED:
            cases += [(law, r) for r in ("gradient", "projection", "bregman")]
    rows, out = [], {}
    with FrankaSim(payload=LOAD) as sim:
        # rounds of every law, PD in each: the machine's own lost cycles, which drift over a
        # session (a stall of the machine then meets every law of a round, not one law twice)
        for r in range(max(1, args.repeat)):
            for law, rule in [("pd", None), ("computed-torque", None), *cases]:
                result, stopped = one(sim, law, rule, args.T)
                s = summary(result, stopped, args.T)
                out.setdefault((law, rule), []).append(s)
                print(f"{law} [{rule or 'default'}] run {r + 1}: {s}", file=sys.stderr, flush=True)
    pd_lost = float(np.mean([s["lost"] for s in out[("pd", None)]]))
    ct_rms = float(np.mean([s["rms"] for s in out[("computed-torque", None)]]))
    meets = []

    def num(x, fmt):
        return format(x, fmt) if math.isfinite(x) else "–"

    for (law, rule), runs in out.items():
        base = law in ("pd", "computed-torque")
        good_runs = 0
        for i, s in enumerate(runs):
            ok = s["status"] == "ok" and s["ran"] >= args.T - 0.01
            lost_ok = s["lost"] <= pd_lost + LOST_MARGIN
            track_ok = s["rms"] * TRACKING <= ct_rms
            load_ok = abs(s["mass"] - LOAD.mass) <= LOAD_SHARE * LOAD.mass
            first_ok = s["first"] <= s["p999"]
            good_runs += ok and lost_ok and track_ok and load_ok
            mark = (lambda good: "") if base else (lambda good: "" if good else " ✗")
            rows.append([
                f"`{law}`" + (f" [{rule}]" if rule else ""), str(i + 1), s["status"],
                f"{s['ran']:.1f}", num(s["lost"], ".2f") + mark(lost_ok), num(s["p999"], ".3f"),
                num(s["max"], ".3f"), num(s["first"], ".3f") + mark(first_ok),
                num(s["rms"], ".4f") + mark(track_ok),
                num(s["mass"], ".3f") + ("" if load_ok or not math.isfinite(s["mass"]) else " ✗"),
            ])  # fmt: skip
        if not base and good_runs == len(runs):  # every run of the law met every criterion
            meets.append((max(s["rms"] for s in runs), law, rule))
    meets.sort()
    command = (
        "python benchmarks/bench_arm.py" + (" --rules" if args.rules else "")
        + ("" if args.T == 20.0 else f" --T {args.T:g}")
        + ("" if args.repeat == 2 else f" --repeat {args.repeat}")
    )  # fmt: skip
    if meets and args.laws is None:  # every law ran: the arm's default is the best of them
        _, law, rule = meets[0]
        choice = {"law": law, "adaptation": rule, "written": provenance(command).strip("*")}
        (ROOT / CHOICE).write_text(json.dumps(choice, indent=2) + "\n")
        chosen = f"`{law}`" + (f" [{rule}]" if rule else "") + ", the best of them,"
    else:
        old = json.loads((ROOT / CHOICE).read_text())
        chosen = f"`{old['law']}`" + (f" [{old['adaptation']}]" if old["adaptation"] else "")
        chosen += " (from an earlier run: this one " + (
            "met none)" if not meets else "ran some laws only)"
        )
    after = [
        f"Every law ran {max(1, args.repeat)} times, in rounds of every law with PD in each. "
        f"The PD runs lost {pd_lost:.2f} % of their command cycles on average in this session; "
        f"a run meets the page's criteria when it ran its {args.T:g} s without a stop, lost at "
        f"most {LOST_MARGIN} percentage points more, tracked at least {TRACKING:g} times better "
        f"than computed torque on the nominal model ({ct_rms:.4f} rad RMS over the last 10 s, "
        f"the mean of its runs) and read the load out within {LOAD_SHARE:.0%}; a law meets them "
        "when every run of it does. ✗ marks a criterion a run missed (the first step: above "
        "the run's p99.9); PD and computed torque are the baselines. A load of – : the law "
        "estimates no inertial parameters, or did not finish.",
        "",
        "Meeting every criterion in every run, best tracking (of its worse run) first: "
        + (", ".join(f"`{law}`" + (f" [{r}]" if r else "") for _, law, r in meets) or "none")
        + f". `pinadapt run` uses {chosen} when no law is named "
        "(`pinadapt.control.defaults.ARM_LAW`, which this benchmark writes).",
        "",
        "A status other than ok names what stopped the run: the arm's own reflex (none here "
        "unless the table names one), or the runner's watchdog (`overruns`: half of the last "
        "20 cycles computed longer than the period, the loop falling behind the arm, stopped "
        "before the arm's own limit of 20 lost cycles; `lost_cycles`: 15 of the arm's cycles "
        "lost in a row, a stall of the loop, stopped before the same limit; `velocity_guard`: a "
        "joint past 0.9 of its velocity limit; `step_error`: the law raised).",
    ]
    intro = (
        f"Each law's default controller (and with `--rules`, each adaptation rule) for {args.T:g} s "
        "on franka-sim's FR3 through pylibfranka, the FCI's reflexes enforced, with a 2 kg load "
        "5 cm off the flange that the arm does not compensate, following a multi-sine about the "
        "measured posture (0.2 rad, a fifth of the velocity limits). Lost cycles: 1 − the mean "
        "`control_command_success_rate` after the start-up ramp, in %. Steps: each cycle from "
        "the state read to the command written, in ms. Tracking: RMS error over the last 10 s, "
        "in rad. Load: the payload mass the law read out, in kg."
    )
    write_page(
        PAGE,
        "On the arm: every law on franka-sim",
        intro,
        [
            "law",
            "run",
            "status",
            "ran [s]",
            "lost [%]",
            "step p99.9 [ms]",
            "step max [ms]",
            "first step [ms]",
            "RMS, last 10 s [rad]",
            "load [kg]",
        ],
        rows,
        after,
        command=command,
    )
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
