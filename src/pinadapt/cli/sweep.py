"""``pinadapt sweep``: a grid or Monte Carlo sweep from a TOML file, resumable."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pinadapt.cli import options
from pinadapt.errors import PinadaptError


def add(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="a grid or Monte Carlo sweep from a TOML config; resumes where it stopped",
        description="Run a sweep: [base] options, [grid] lists, [samples] distributions, [plot] "
        "x/y/metrics. Rows go to OUT/table/ as runs finish; rerunning skips finished runs.",
    )
    p.add_argument("config", help="the sweep's TOML file (see examples/sweep_combined.toml)")
    p.add_argument("--out", required=True, help="output folder (the table and each run)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address (the dask extra)")
    p.add_argument(
        "--jobs",
        type=options.positive_int,
        default=None,
        help="worker processes (default all cores)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import tomllib

    from pinadapt.study.sweep import sweep
    from pinadapt.viz.plots import plot_sweep

    path = Path(args.config)
    if not path.is_file():
        raise PinadaptError(f"sweep config not found: {str(path)!r}")
    try:
        with open(path, "rb") as f:
            cfg = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PinadaptError(f"{path} is not a valid TOML file: {exc}") from None
    for section in ("base", "grid", "samples", "plot"):
        if section in cfg and not isinstance(cfg[section], dict):
            raise PinadaptError(f"[{section}] in {path} must be a table, got {cfg[section]!r}")
    out = options.prepare_out_sweep(args.out)
    unknown = set(cfg) - {"base", "grid", "samples", "plot"}
    if unknown:
        raise PinadaptError(
            f"unknown section(s) {sorted(unknown)} in {path}; known: base, grid, samples, plot"
        )
    samples = {
        k: (tuple(v) if isinstance(v, list) else v) for k, v in cfg.get("samples", {}).items()
    }
    with options.scheduler(args.scheduler) as executor:
        result = sweep(
            cfg.get("base", {}),
            grid=cfg.get("grid"),
            samples=samples or None,
            out=out,
            executor=executor,
            workers=args.jobs,
        )
    rows = result.rows()
    failed = [r for r in rows if r["status"] != "ok"]
    print(
        f"{len(rows)} of {len(result.runs)} runs in {args.out}/table "
        f"({len(result.new_rows)} new, {len(failed)} not ok)"
    )
    errors = [r for r in result.new_rows if r["status"] == "error"]
    if result.new_rows and len(errors) == len(result.new_rows):
        first = errors[0]["message"].splitlines()[0]
        print(f"pinadapt: error: every run raised; the first: {first}", file=sys.stderr)
        return 1
    plot = cfg.get("plot")
    if plot:
        out = plot_sweep(
            rows,
            plot["x"],
            plot.get("y"),
            plot.get("metrics", ["rms_after_payload"]),
            Path(args.out) / "sweep.png",
        )
        print(f"plot: {out}")
    return 0
