"""``pinadapt simulate``: one law on one arm, a metrics table, the saved Result."""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

import numpy as np

from pinadapt.cli import options
from pinadapt.control.preset import PAPER
from pinadapt.errors import BoundWarning, PinadaptError, riding_message
from pinadapt.model.loading import load_robot


def add(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="one run on any arm: prints a metrics table, saves the Result",
        description="Simulate one law on one arm. With no --robot: the reference arm, the §6 "
        "reference model, q(0) = (-pi/2, 0.57) and the §6 payload at t = 1 s.",
    )
    p.add_argument("--robot", default="two-link", help="URDF path or robot name (default two-link)")
    options.add_armature(p)
    p.add_argument("--law", default="combined", help="law name (pinadapt list); default combined")
    p.add_argument(
        "--scenario",
        default="ideal",
        choices=["ideal", "disturbance", "unmodelled"],
        help="the paper's scenario: ideal, a disturbance torque, or unmodelled actuator "
        "dynamics (see --eta); default %(default)s",
    )
    p.add_argument(
        "--eta",
        type=options.number("positive"),
        default=0.1,
        help="the actuators' time constant [s] of --scenario unmodelled; default %(default)s",
    )
    p.add_argument(
        "--payload",
        type=options.parse_payload,
        help="MASS or MASS,X,Y,Z: a point payload [kg, m in the link's frame] (default none)",
    )
    p.add_argument("--payload-body", default=None, help="link that picks it up (default end body)")
    p.add_argument(
        "--payload-time",
        type=options.number("nonnegative"),
        default=None,
        help="pickup time [s] (default 1)",
    )
    p.add_argument(
        "--T", type=options.number("positive"), default=20.0, help="duration [s] (default 20)"
    )
    p.add_argument(
        "--dt",
        type=options.number("positive"),
        default=0.002,
        help="sample time [s] (default 0.002)",
    )
    options.add_unknown(p)
    p.add_argument("--friction", action="store_true", help="adapt viscous and Coulomb friction")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.add_argument(
        "--adaptation",
        default=None,
        choices=["gradient", "projection", "bregman"],
        help="how the estimate moves: the paper's gradient, projection onto bounds and physical "
        "consistency, or the natural (Bregman) law; bounds by --gain theta_max=... (default the "
        "law's: gradient, projection for the indirect law off the reference arm)",
    )
    p.add_argument(
        "--gain",
        action="append",
        type=options.parse_gain,
        metavar="NAME=VALUE",
        help="a gain or option, e.g. --gain K_d=4 --gain 'theta_bar=[32,6,13]'",
    )
    p.add_argument("--out", required=True, help="folder for the Result")
    p.add_argument("--force", action="store_true", help="replace a Result already in --out")
    options.engine_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pinadapt.control.factory import make_controller
    from pinadapt.sim.scenarios import (
        PayloadEvent,
        default_pickup,
        default_reference,
        paper_scenario,
    )
    from pinadapt.sim.simulation import simulate
    from pinadapt.viz.plots import plot_run

    gains = dict(args.gain or [])
    flags = {"dt": "--dt", "unknown": "--unknown", "friction": "--friction"}
    clash = [f"{k} (use {flags[k]})" for k in gains if k in flags]
    if clash:
        raise PinadaptError(f"--gain cannot set {', '.join(clash)}")
    if args.payload_time is None:
        args.payload_time = (
            PAPER.payload_time
        )  # the §6 pickup (after the end of a shorter run: no pickup)
        if args.payload is not None and args.T <= args.payload_time:
            raise PinadaptError(
                f"--payload is picked up at t = {args.payload_time:g} s (--payload-time), "
                f"after the end of the run (--T {args.T:g}): lengthen --T or give an earlier "
                "--payload-time"
            )
    elif not args.payload_time <= args.T:
        raise PinadaptError(
            f"--payload-time {args.payload_time:g} is outside the run [0, {args.T:g}] s"
        )
    out_dir = options.prepare_out(
        args.out, args.force, "result", ("arrays.npz", "result.json", "run.png")
    )
    robot = load_robot(args.robot, lock_joints=args.lock or (), armature=options.armature(args))
    if args.adaptation is not None:
        gains["adaptation"] = args.adaptation
    ctrl = make_controller(
        args.law, robot, unknown=options.unknown(args), friction=args.friction, dt=args.dt, **gains
    )
    paper_arm = PAPER.is_arm(robot)
    if args.payload is not None:
        event = PayloadEvent(args.payload_time, args.payload, args.payload_body)
    else:
        event = default_pickup(robot, args.payload_time, body=args.payload_body)
    scenario = paper_scenario(args.scenario, args.eta, payload=event, nv=robot.nv)
    reference = default_reference(robot)
    q0 = PAPER.q0 if paper_arm else None
    with warnings.catch_warnings():  # said below, as a line of the report
        warnings.simplefilter("ignore", BoundWarning)
        result = simulate(
            ctrl,
            reference,
            scenario=scenario,
            T=args.T,
            q0=q0,
            label=f"{args.law} on {robot.name}",
            engine=args.engine,
        )
    out = result.save(out_dir)
    plot_run(result, Path(out) / "run.png")
    rule = getattr(getattr(ctrl, "rule", None), "kind", "gradient")
    adapt = "" if rule == "gradient" else f", adaptation {rule}"
    print(f"{args.law} on {robot.name}, scenario {scenario.name}{adapt}, {args.T:g} s:")
    print(_metrics_table(result))
    if result.estimate:
        print(_estimate_table(result, event, robot, args.T))
    print(_diagnostics_line(result.diagnostics))
    riding = riding_message(result.diagnostics)
    if riding:
        print(f"warning: {riding}")
    print(f"saved to {out}/ (arrays.npz, result.json, run.png)")
    return 0 if result.ok else 1


def _value(x: float, digits: int, missing: str = "—") -> str:
    return missing if math.isnan(x) else f"{x:.{digits}g}"


def _metrics_table(result) -> str:
    m = {k: v for k, v in result.metrics.items() if isinstance(v, float | int)}
    nan = math.nan
    rows = [
        ("status", result.status + (f" ({result.message})" if result.message else "")),
        ("RMS error [rad]", _value(m.get("rms_error", nan), 5)),
        ("max error [rad]", _value(m.get("max_error", nan), 5)),
        (
            "RMS error after payload [rad]",
            _value(m.get("rms_after_payload", nan), 5, "no pickup within the run"),
        ),
        ("RMS error, last 20 % [rad]", _value(m.get("rms_steady", nan), 5)),
        (
            "settling time (0.02 rad) [s]",
            _value(m.get("settling_time", nan), 4, "not settled within the run"),
        ),
        ("RMS torque [N·m]", _value(m.get("effort_rms", nan), 5)),
        ("peak torque [N·m]", _value(m.get("effort_peak", nan), 5)),
        ("chattering [N·m/s]", _value(m.get("chattering", nan), 5)),
    ]
    if "param_error" in m:
        rows.append(("parameter error (relative)", f"{m['param_error']:.4g}"))
    rows.append(("wall time [s]", f"{result.wall_time:.3f}"))
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:{w}s}  {b}" for a, b in rows)


def _estimate_table(result, event, robot=None, T=None) -> str:
    """The final estimate of each unknown body, and what the controller thinks it picked up;
    the true payload's centre of mass in the frame the estimate is read in (the joint body's,
    wherever the payload was attached)."""

    def vec(a) -> str:
        return "(" + ", ".join(f"{x:+.4f}" for x in a) + ")"

    lines = ["estimate at the end of the run (body frame):"]
    for body, parts in result.estimate.items():
        e, pl = parts["estimate"], parts["payload"]
        ok = "consistent" if e["consistent"] else "NOT physically consistent"
        lines.append(
            f"  {body}: mass {e['mass']:.4g} kg, com {vec(e['com'])} m, {ok} "
            f"(smallest pseudo-inertia eigenvalue {e['min_eigenvalue']:.3g})"
        )
        lines.append(f"    payload estimate: mass {pl['mass']:.4g} kg, com {vec(pl['com'])} m")
    if event is not None and T is not None and event.time >= T:
        lines.append(
            f"  no pickup within the run (T = {T:g} s; the payload time is {event.time:g} s)"
        )
    elif event is not None:
        p = event.payload
        where = f"on {event.body or 'the end body'}"
        com = np.asarray(p.com, dtype=float)
        if robot is not None:
            import pinocchio as pin

            name = event.body or robot.end_body
            frame = robot.model.frames[robot.model.getFrameId(name, pin.FrameType.BODY)]
            owner = robot.body_names[robot.body_index(name)]
            com = frame.placement.act(com)
            where = f"in {owner}'s frame" + (f" (attached to {name})" if name != owner else "")
        lines.append(
            f"  true payload at t = {event.time:g} s: mass {p.mass:.4g} kg, com {vec(com)} m "
            f"{where}"
        )
    return "\n".join(lines)


def _diagnostics_line(d: dict | None) -> str:
    """The controller's report in one line: its slowest step, and what its projections did."""
    if not d:
        return "diagnostics: none (the controller reports none)"
    text = (
        f"diagnostics: {d['steps']} steps, slowest {1e6 * d['slowest_step_s']:.0f} µs "
        f"(t = {d['slowest_step_at']:.3f} s)"
    )
    if "projections" in d:
        text += (
            f"; {d['projections']} projections bound (clipped {d.get('clipped', 0)}, kept face "
            f"{d['kept_face']}, face search "
            f"{d['face']}, conic {d['conic']} of which {d['polished']} made exact), "
            f"{d['budget_misses']} budget misses"
        )
    return text
