"""``pinadapt bench``: every law under realistic scenarios on one arm, ranked."""

from __future__ import annotations

import argparse

from pinadapt.cli import options


def add(sub) -> None:
    from pinadapt.study.bench import DEFAULT_SCENARIOS

    effects = ", ".join(s.split("+", 1)[1] for s in DEFAULT_SCENARIOS if "+" in s)
    p = sub.add_parser(
        "bench",
        help="which law on my arm: every law x realistic scenario x seed, ranked (report.md)",
        description=f"Run every law under the payload pickup alone and with each realistic "
        f"effect ({effects}), the drives' effort limits enforced in every scenario, on an arm "
        "and rank them; resumable (rerun the same command to finish a killed bench).",
    )
    p.add_argument("--robot", default="ur5", help="URDF path or robot name (default ur5)")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock (a gripper's)")
    options.add_unknown(p, "unknown parameters of every law")
    options.add_armature(p)
    options.add_per_joint(
        p,
        "--effort-limit",
        "positive",
        "NM",
        "the drives' torque limits [N m] every scenario clips at: one value for every joint or "
        "one per joint (default the URDF's effort limits)",
    )
    p.add_argument("--out", required=True, help="output folder (table, runs, report, figures)")
    p.add_argument("--laws", nargs="*", default=None, help="laws to compare (default all)")
    p.add_argument(
        "--scenarios",
        nargs="*",
        default=None,
        help="scenarios as effects joined by +, e.g. pickup pickup+lag (default: pickup and "
        "pickup+each effect)",
    )
    p.add_argument(
        "--T", type=options.number("positive"), default=10.0, help="seconds per run (default 10)"
    )
    p.add_argument(
        "--seeds",
        type=options.positive_int,
        default=3,
        help="runs per law and scenario with a seeded effect (a seed draws the noise, the model "
        "error and the arm loop's lost commands; the other scenarios run once); "
        "default %(default)s",
    )
    p.add_argument(
        "--adaptation",
        nargs="+",
        default=None,
        choices=["gradient", "projection", "bregman"],
        help="the rule of the laws that adapt physical parameters (default each law's own: the "
        "paper's gradient, projection for the indirect law off the reference arm); several "
        "(e.g. gradient projection) rank each such law once per rule, as 'law [rule]'",
    )
    p.add_argument(
        "--payload-max",
        type=options.number("positive"),
        default=None,
        help="payload [kg] picked up and designed for (default the arm's rated payload, else "
        "20%% of its moving mass)",
    )
    p.add_argument(
        "--jobs",
        type=options.positive_int,
        default=None,
        help="worker processes (default: one per core this process may use)",
    )
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address (the dask extra)")
    p.add_argument(
        "--engine",
        nargs="+",
        default=["pinocchio"],
        choices=["pinocchio", "mujoco"],
        help="what integrates the plant (default pinocchio); several rank every law once per "
        "engine, as 'law @engine' (mujoco: pip install '.[mujoco]' in pinadapt's folder)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pinadapt.study.bench import DEFAULT_SCENARIOS, bench

    out = options.prepare_out_sweep(args.out)
    with options.scheduler(args.scheduler) as executor:
        result = bench(
            args.robot,
            laws=args.laws,
            scenarios=args.scenarios or DEFAULT_SCENARIOS,
            seeds=args.seeds,
            T=args.T,
            engine=args.engine,
            adaptation=args.adaptation,
            payload_max=args.payload_max,
            armature=options.armature(args),
            lock=args.lock,
            unknown=options.unknown(args),
            effort_limit=options.per_joint(args, "effort_limit"),
            out=out,
            executor=executor,
            jobs=args.jobs,
        )
    print(f"{len(result.rows)} runs in {args.out}/table; report: {result.report_path}")
    for i, (law, rank) in enumerate(result.ranking[:5], 1):
        print(f"  {i}. {law} (mean rank {rank:.1f})")
    print(result.recommendation)
    return 0
