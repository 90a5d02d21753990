"""The ``pinadapt`` command line."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .errors import PinadaptError
from .parameters import Parameters
from .robot import EXAMPLE_ROBOTS, load_robot, reference_payload


def _fmt(a: np.ndarray) -> str:
    return np.array2string(np.asarray(a), precision=4, suppress_small=True, max_line_width=100)


def cmd_info(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, lock_joints=args.lock or ())
    unknown = args.unknown
    params = Parameters(robot, unknown, friction=args.friction)
    q = robot.q_reference
    print(f"robot {robot.name!r}: nq = {robot.nq}, nv = {robot.nv}, bodies = {robot.nb}")
    print(f"  URDF        {robot.urdf_path}")
    print(f"  joints      {', '.join(robot.joint_names)}")
    print(f"  bodies      {', '.join(robot.body_names)} (end body: {robot.end_body})")
    print(f"  effort lim  {_fmt(robot.effort_limit)}")
    print(f"\nat the reference configuration q = {_fmt(q)}:")
    print(f"D(q) =\n{_fmt(robot.D(q))}")
    print(f"G(q) = {_fmt(robot.G(q))}")
    print(f"potential energy = {robot.potential_energy(q):.4f} J")
    truth = None
    if robot.name == "two-link" and not robot.payloads:
        truth = params.theta(robot.with_payload(reference_payload()))
    print(f"\nunknown parameters ({params.kind}, p = {params.p}):")
    header = f"  {'name':32s} {'nominal':>12s}" + (
        f" {'with payload':>14s}" if truth is not None else ""
    )
    print(header)
    theta = params.theta()
    for k, name in enumerate(params.names):
        row = f"  {name:32s} {theta[k]:12.6g}"
        if truth is not None:
            row += f" {truth[k]:14.6g}"
        print(row)
    return 0


def cmd_robots(args: argparse.Namespace) -> int:
    print(f"{'two-link':28s} the paper's two-link arm of section 6 (shipped in robots/)")
    for name, entry in EXAMPLE_ROBOTS.items():
        print(f"{name:28s} {entry.description} (example-robot-data)")
    print("or any path to a .urdf file")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from .factory import list_laws

    laws = list_laws()
    width = max(len(n) for n, _, _ in laws)
    for name, section, summary in laws:
        print(f"{name:{width}s}  {section:13s} {summary}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pinadapt",
        description="Adaptive and robust adaptive control of robot manipulators on Pinocchio.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("info", help="print a robot's dynamics and its unknown parameters")
    p.add_argument("--robot", default="two-link", help="URDF path or robot name (pinadapt robots)")
    p.add_argument(
        "--unknown",
        default=None,
        help="unknown parameters: a link name, or 'base' (default: the paper's θ on the "
        "reference arm, else the end body's 10)",
    )
    p.add_argument("--friction", action="store_true", help="add viscous and Coulomb unknowns")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("list", help="list every law with its section of the paper")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("robots", help="list the robots known by name")
    p.set_defaults(func=cmd_robots)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args))
    except PinadaptError as exc:
        print(f"pinadapt: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
