"""``pinadapt run``: a controller on an arm (a Franka through its FCI, or the simulated arm),
with a live line, a summary and the saved Result."""

from __future__ import annotations

import argparse
import sys
import warnings

from pinadapt.cli import options
from pinadapt.errors import ArmError, AssumptionWarning, PinadaptError
from pinadapt.model.loading import load_robot


def add(sub) -> None:
    from pinadapt.arm.runner import RUN_DEFAULTS
    from pinadapt.control.defaults import ARM_ADAPTATION, ARM_LAW

    p = sub.add_parser(
        "run",
        help="run a controller on an arm: a Franka (franka:HOST) or the simulated arm (sim)",
        description="Run a law on an arm at its own period: the reference starts at the "
        "measured posture, the torque ramps in, the arm's limits are kept (clipping and rate "
        "limiting counted), a watchdog stops the run safely (a step that raises or is slow "
        "too often, a non-finite torque, a joint too fast, the arm's own error, SIGINT or "
        "SIGTERM), and the run is saved as a Result either way. Check a setup with --dry-run "
        "and --arm sim first.",
    )
    p.add_argument(
        "--arm",
        required=True,
        metavar="ARM",
        help="franka:HOST (a Franka's FCI at HOST; pip install '.[franka]' in pinadapt's folder) or sim (the "
        "project's own plant in a process of its own, at the arm's period)",
    )
    p.add_argument("--robot", required=True, help="the arm's URDF (path or robot name)")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock (a gripper's)")
    options.add_armature(p)
    options.add_unknown(p)
    p.add_argument(
        "--law",
        default=None,
        help=f"law name (pinadapt list); default {ARM_LAW}, the law the arm's benchmark chose "
        "for a 1 kHz loop (docs: benchmarks, on the arm)",
    )
    p.add_argument(
        "--adaptation",
        default=None,
        choices=["gradient", "projection", "bregman"],
        help=f"how the estimate moves (default {ARM_ADAPTATION or 'its own'} with the default "
        "law, else the law's own)",
    )
    p.add_argument(
        "--gain",
        action="append",
        type=options.parse_gain,
        metavar="NAME=VALUE",
        help="a gain or option of the law, e.g. --gain K_d=2",
    )
    p.add_argument(
        "--T", type=options.number("positive"), default=10.0, help="duration [s] (default 10)"
    )
    p.add_argument(
        "--reference",
        default="arm",
        choices=["arm", "hold"],
        help="arm: a smooth multi-sine about the measured posture, from rest (default); hold: "
        "hold the measured posture",
    )
    p.add_argument(
        "--amplitude",
        type=options.number("positive"),
        default=0.2,
        help="the arm reference's largest amplitude per joint [rad] (default 0.2)",
    )
    p.add_argument(
        "--speed",
        type=options.number("positive"),
        default=0.2,
        help="the arm reference's peak speed as a share of each joint's velocity limit "
        "(default 0.2)",
    )
    p.add_argument(
        "--model",
        default="fr3",
        choices=["fr3", "panda"],
        help="the Franka's model, for the FCI's limits (default fr3)",
    )
    p.add_argument(
        "--payload",
        type=options.parse_payload,
        default=None,
        help="--arm sim: MASS or MASS,X,Y,Z [kg, m in the link's frame], a load on the end body "
        "the controller does not know (default none)",
    )
    options.engine_arg(p)
    p.add_argument(
        "--lock-step",
        action="store_true",
        help="--arm sim: the plant waits for every command (no lost cycle, repeatable)",
    )
    p.add_argument(
        "--ramp",
        type=options.number("positive"),
        default=RUN_DEFAULTS["ramp"],
        help=f"the start-up ramp of the torque [s] (default {RUN_DEFAULTS['ramp']})",
    )
    p.add_argument("--out", required=True, help="folder for the Result")
    p.add_argument("--force", action="store_true", help="replace a Result already in --out")
    p.add_argument("--bag", action="store_true", help="also write the run as a ROS 2 bag (OUT/bag)")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="connect, read, make the reference, warm the controller up and compute the first "
        "torque, commanding nothing",
    )
    p.set_defaults(func=run)


def _arm(args, robot):
    kind, _, host = args.arm.partition(":")
    if kind == "franka":
        from pinadapt.arm.franka import FrankaArm

        if not host:
            raise PinadaptError("--arm franka needs the FCI's address: --arm franka:HOST")
        return FrankaArm(host, robot, model=args.model)
    if kind == "sim" and not host:
        from pinadapt.sim.arm import SimulatedArm
        from pinadapt.sim.scenarios import PayloadEvent, Scenario

        events = () if args.payload is None else (PayloadEvent(0.0, args.payload),)
        return SimulatedArm(
            robot,
            scenario=Scenario(events, name="arm"),
            engine=args.engine,
            realtime=not args.lock_step,
        )
    raise PinadaptError(f"--arm must be franka:HOST or sim, got {args.arm!r}")


def _live(report: dict) -> None:
    print(
        f"\r  t {report['t']:6.2f} s  cycles {report['cycles']:6d}  lost {report['lost_cycles']:4d}"
        f"  slowest step {1e3 * report['slowest_step']:6.3f} ms  largest error "
        f"{report['largest_error']:.4f} rad ",
        end="",
        file=sys.stderr,
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    from pinadapt.arm.runner import run as run_on_arm
    from pinadapt.control.defaults import ARM_ADAPTATION, ARM_LAW
    from pinadapt.control.factory import make_controller
    from pinadapt.sim.realism import arm_reference

    if args.payload is not None and not args.arm.startswith("sim"):
        raise PinadaptError("--payload is the simulated arm's load (--arm sim)")
    out_dir = options.prepare_out(
        args.out, args.force, "result", ("arrays.npz", "result.json", "bag")
    )
    robot = load_robot(args.robot, lock_joints=args.lock or (), armature=options.armature(args))
    arm = _arm(args, robot)
    gains = dict(args.gain or [])
    if "dt" in gains:
        raise PinadaptError("--gain cannot set dt: it is the arm's period")
    law = args.law or ARM_LAW
    rule = args.adaptation or (ARM_ADAPTATION if args.law is None else None)
    if rule is not None:
        gains["adaptation"] = rule
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always", AssumptionWarning)
        ctrl = make_controller(law, robot, unknown=options.unknown(args), dt=arm.period, **gains)
    for w in said:
        print(f"note: {w.message}")
    if args.reference == "arm":

        def reference(q0):
            return arm_reference(robot, base=q0, amplitude=args.amplitude, speed=args.speed)

    else:
        reference = None
    print(
        f"{law} ({rule or 'its own rule'}) on {arm.name}, {args.T:g} s, reference {args.reference}"
    )
    try:
        result = run_on_arm(
            arm,
            ctrl,
            reference,
            T=args.T,
            out=out_dir,
            ramp=args.ramp,
            dry_run=args.dry_run,
            progress=None if args.dry_run else _live,
        )
        stopped = None
    except ArmError as exc:
        result, stopped = exc.result, exc
    if not args.dry_run:
        print(file=sys.stderr)
    if result is None:
        raise stopped
    if args.bag and result.t.size:
        from pinadapt.identify.logs import read_log, write_bag

        write_bag(read_log(result), out_dir / "bag")
    print(_summary(result))
    if stopped is not None:
        print(f"pinadapt: stopped: {stopped}", file=sys.stderr)
        print(f"the run so far is saved to {out_dir}/")
        return 1
    print(f"saved to {out_dir}/")
    return 0


def _summary(result) -> str:
    m = result.metrics
    nan = float("nan")

    def ms(*keys) -> str:
        return " / ".join(f"{1e3 * m.get(k, nan):.3f}" for k in keys)

    rows = [
        ("status", result.status + (f" ({result.message})" if result.message else "")),
        ("cycles", f"{m.get('cycles', 0)}"),
        ("lost cycles", f"{m.get('lost_cycles', 0)}"),
        ("command success rate", f"{m.get('command_success_rate', nan):.4f}"),
        ("step median / p99.9 / max [ms]", ms("step_median", "step_p999", "step_max")),
        ("first step / warm-up step [ms]", ms("first_step", "warm_up_step")),
        ("overruns", f"{m.get('overruns', 0)}"),
        ("clipped cycles", f"{m.get('clipped_share', 0.0):.2%}"),
        ("rate-limited cycles", f"{m.get('rate_limited_share', 0.0):.2%}"),
        ("RMS error [rad]", f"{m.get('rms_error', nan):.5g}"),
        ("max error [rad]", f"{m.get('max_error', nan):.5g}"),
        ("peak torque [N·m]", f"{m.get('effort_peak', nan):.5g}"),
    ]
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:{w}s}  {b}" for a, b in rows)
