"""``pinadapt identify``: the arm's inertial parameters and friction from a joint log."""

from __future__ import annotations

import argparse

from pinadapt.cli import options
from pinadapt.model.loading import load_robot


def add(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify the arm's inertial parameters and friction from a joint log",
        description="Least squares on the base parameters (with standard errors) and a "
        "physically consistent identification (Clarabel) from a ROS 2 bag (JointState), a "
        "CSV, an NPZ or a saved Result; validated on the held-out end of the log against the "
        "URDF. Writes report.md, parameters.toml, <robot>_identified.urdf and fit.png. A CSV "
        "has a column t [s] and, per joint, q_<joint> [rad or m], dq_<joint> [rad/s or m/s] "
        "and tau_<joint> [N·m or N]; an NPZ the arrays t, q, dq, tau and joint_names. Short "
        "gaps in the log are bridged, longer ones split it into segments identified together.",
    )
    p.add_argument("log", help="the log: a ROS 2 bag folder (or .mcap/.db3), .csv, .npz or a "
                   "Result folder")  # fmt: skip
    p.add_argument("--robot", required=True, help="the URDF (path or name): the prior")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an earlier identification")
    p.add_argument("--topic", default=None, help="the JointState topic of a bag that has several")
    from pinadapt.identify.identification import identify

    idf = options.defaults_of(identify)
    p.add_argument("--holdout", type=options.number("positive"), default=idf["holdout"],
                   help="the share at the end of the log kept for validation "
                   "(default %(default)s)")  # fmt: skip
    p.add_argument("--rate", type=options.number("positive"), default=None,
                   help="resample at this rate [Hz] (default the log's)")  # fmt: skip
    p.add_argument("--cutoff", type=options.number("positive"), default=idf["cutoff"],
                   help="the zero-phase filter's cut-off [Hz] (default %(default)s)")  # fmt: skip
    p.add_argument("--regularization", type=options.number("nonnegative"), default=idf["regularization"],
                   help="the weight of the distance to the URDF's values "
                   "(default %(default)s)")  # fmt: skip
    p.add_argument("--no-friction", action="store_true", help="identify no joint friction")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pinadapt.identify.identification import identify

    out = options.prepare_out(
        args.out, args.force, "identification",
        ("report.md", "parameters.toml", "fit.png"),
    )  # fmt: skip
    robot = load_robot(args.robot, lock_joints=args.lock or ())
    idn = identify(
        args.log,
        robot,
        friction=not args.no_friction,
        holdout=args.holdout,
        rate=args.rate,
        cutoff=args.cutoff,
        regularization=args.regularization,
        topic=args.topic,
    )
    paths = idn.write(out)
    v = idn.validation
    n_id = int(idn.identified.sum())
    print(
        f"identified {robot.name!r} from {idn.samples['n_fit']} samples "
        f"(condition number {idn.condition:.4g}; {n_id} of {idn.identified.size} base "
        "parameters identified)"
    )
    print(
        f"  held-out torque RMS error: URDF {v['all_urdf']:.4g} N·m, identified "
        f"{v['all_identified']:.4g} N·m ({v['all_identified'] / v['all_urdf']:.3g} of the URDF's)"
    )
    from pinadapt.identify.identification import gaps_text

    for line in gaps_text(idn.samples)[:-1]:
        print(f"  {line}")
    for key in ("report", "urdf", "toml", "figure"):
        print(f"  {paths[key]}")
    return 0
