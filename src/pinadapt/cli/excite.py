"""``pinadapt excite``: an excitation trajectory for identification."""

from __future__ import annotations

import argparse

from pinadapt.cli import options
from pinadapt.model.loading import load_robot


def add(sub) -> None:
    p = sub.add_parser(
        "excite",
        help="design an excitation trajectory for identification (a Fourier series)",
        description="Design a finite Fourier series trajectory that minimises the condition "
        "number of the arm's stacked base regressor within shares of its joint ranges, "
        "velocity and effort limits, starting at rest in the reference posture; writes "
        "excitation.csv (t, q, dq, ddq per joint) and excitation.json.",
    )
    p.add_argument("--robot", default="ur5", help="URDF path or robot name (default ur5)")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an earlier excitation in --out")
    from pinadapt.identify.excitation import design_excitation

    ex = options.defaults_of(design_excitation)
    p.add_argument("--harmonics", type=int, default=ex["harmonics"],
                   help="harmonics per joint (default %(default)s)")  # fmt: skip
    p.add_argument("--frequency", type=options.number("positive"), default=ex["frequency"],
                   help="fundamental frequency [Hz] (default %(default)s)")  # fmt: skip
    for name, what in (("range", "of the room to the nearer joint limit"),
                       ("velocity", "of the velocity limits"), ("effort", "of the effort limits")):  # fmt: skip
        p.add_argument(f"--{name}-share", type=options.number("positive"), default=ex[f"{name}_share"],
                       help=f"the share {what} the trajectory may use (default %(default)s)")  # fmt: skip
    p.add_argument("--maxiter", type=int, default=ex["maxiter"],
                   help="SLSQP iterations per start (default %(default)s)")  # fmt: skip
    p.add_argument(
        "--seed",
        type=int,
        default=ex["seed"],
        help="seed of the random starts (default %(default)s)",
    )
    p.add_argument("--T", type=options.number("positive"), default=30.0,
                   help="seconds written to excitation.csv (default 30)")  # fmt: skip
    p.add_argument("--rate", type=options.number("positive"), default=500.0,
                   help="samples per second in excitation.csv (default 500)")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from pinadapt.identify.excitation import design_excitation

    out = options.prepare_out(
        args.out, args.force, "excitation", ("excitation.csv", "excitation.json")
    )
    robot = load_robot(args.robot, lock_joints=args.lock or ())
    ex = design_excitation(
        robot,
        harmonics=args.harmonics,
        frequency=args.frequency,
        range_share=args.range_share,
        velocity_share=args.velocity_share,
        effort_share=args.effort_share,
        maxiter=args.maxiter,
        seed=args.seed,
        progress=True,
    )
    csv = ex.write_csv(out / "excitation.csv", duration=args.T, rate=args.rate)
    (out / "excitation.json").write_text(json.dumps(ex.to_dict(), indent=1))
    print(
        f"excitation for {robot.name!r}: {args.harmonics} harmonics of {args.frequency:g} Hz "
        f"(period {ex.period:g} s), condition number {ex.condition_start:.4g} -> "
        f"{ex.condition:.4g} in {ex.iterations} iterations"
    )
    print(f"  {csv} ({args.T:g} s at {args.rate:g} Hz: t, q_, dq_, ddq_ per joint; from rest)")
    print(
        f"  {out / 'excitation.json'} (the trajectory: pinadapt.sim.reference.reference_from_dict)"
    )
    return 0
