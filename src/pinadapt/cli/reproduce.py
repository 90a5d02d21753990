"""``pinadapt reproduce``: the paper's study, its figures and its claims report."""

from __future__ import annotations

import argparse
import sys

from pinadapt.cli import options


def add(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="run the paper's study (Figs. 2-16): results, figures, report.md, claims.json",
        description="Run the paper's §6 study on its two-link arm: every figure's runs, the "
        "figures, report.md (each claim of the paper against what the runs measured), "
        "claims.json and a playback of the runs.",
    )
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument(
        "--T",
        type=options.number("positive"),
        default=20.0,
        help="seconds per run (default 20, the paper)",
    )
    p.add_argument("--figures", type=int, nargs="*", help="only these figures, e.g. 3 5 6")
    p.add_argument(
        "--jobs",
        type=options.positive_int,
        default=None,
        help="worker processes (default all cores)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument(
        "--force", action="store_true", help="replace an earlier study in --out (its outputs only)"
    )
    p.add_argument(
        "--no-extension",
        action="store_true",
        help="skip the re-runs of Figs. 7, 11, 12, 16 with adaptation=projection (not the paper's)",
    )
    options.engine_arg(p)
    p.set_defaults(func=run)


#: how the summary counts each verdict of pinadapt.study.claims.VERDICTS
COUNTED = {
    "holds": "hold",
    "holds in part": "hold in part",
    "does not hold": "do not",
    "not checked": "could not be checked",
}


def run(args: argparse.Namespace) -> int:
    from pinadapt.study import reproduce
    from pinadapt.study.runner import OUTPUTS

    options.prepare_out(args.out, args.force, "study", OUTPUTS)
    study = reproduce(
        args.out,
        T=args.T,
        figures=args.figures,
        jobs=args.jobs,
        plots=not args.no_plots,
        extension=not args.no_extension,
        engine=args.engine,
    )
    count = {v: sum(c.verdict == v for c in study.claims) for v in COUNTED}
    said = ", ".join(
        f"{n} {word}" for word, n in zip(COUNTED.values(), count.values(), strict=True) if n
    )
    print(
        f"{len(study.results)} runs, {len(study.failures)} raised; of {len(study.claims)} claims "
        f"{said or 'none judged'}"
    )
    for c in study.claims:
        print(f"  [{c.verdict:13s}] {c.statement}")
    if study.extension_claims:
        print('beyond the paper, with adaptation="projection" (Figs. 7, 11, 12, 16 re-run):')
        for c in study.extension_claims:
            print(f"  [{c.verdict:13s}] {c.statement}")
    print(
        f"report: {args.out}/report.md, claims: {args.out}/claims.json, figures: {args.out}/figures/"
    )
    if study.failures:
        print(
            f"pinadapt: error: {len(study.failures)} run(s) raised: {', '.join(sorted(study.failures))} "
            f"(tracebacks in {args.out}/failures.json)",
            file=sys.stderr,
        )
        return 1
    return 0
