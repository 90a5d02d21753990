"""Reference pages written from the code at every docs build (never by hand): the laws and
their options with the defaults they get, and a Result's fields and metric keys."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np


def _value(v) -> str:
    """An option's value, short: a diagonal matrix as its diagonal, numbers to 4 digits."""
    if isinstance(v, (list, tuple)) and v and not isinstance(v[0], str):
        a = np.asarray(v, dtype=float)
        if a.ndim == 2 and a.shape[0] == a.shape[1]:
            d = np.diag(a)
            if np.allclose(a, np.diag(d)):
                if np.allclose(d, d[0]):
                    return f"{d[0]:.4g} I"
                return "diag(" + ", ".join(f"{x:.4g}" for x in d) + ")"
            return "a full matrix"
        if a.ndim == 1:
            return "(" + ", ".join(f"{x:.4g}" for x in a) + ")"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, str):
        return f"`{v}`"
    return f"`{v}`" if isinstance(v, bool) or v is None else str(v)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def laws_page(path: Path) -> None:
    import pinadapt as pa
    from pinadapt.control.factory import COMMON_OPTIONS, LAWS, OPTION_DOCS

    robots = {"the paper's arm": pa.load_robot("two-link"), "UR5": pa.load_robot("ur5")}
    lines = [
        "# Laws and their options",
        "",
        "*Generated from `pinadapt.control.factory.LAWS` and `OPTION_DOCS` at every docs build; each "
        "default is what `make_controller(law, robot).options()` returns.*",
        "",
        "Every law takes the common options "
        + ", ".join(f"`{k}`" for k in COMMON_OPTIONS)
        + " and its own below; an option a law does not have is refused with the list of its "
        "options. A gain given as a scalar is that multiple of the identity, a 1-D array a "
        "diagonal, a 2-D array is taken as given. Diagonal defaults are shown by their "
        "diagonal. On the paper's arm with its three unknowns the defaults are the paper's; on "
        "any other arm they are derived from the robot (UR5 here, with its default unknowns); "
        "how, and why, is on the page "
        "[How the defaults are derived](../explanations/defaults.md). A — is an option that "
        "is off, or has no value of its own, unless given: the bounds under the paper's "
        "gradient rule, the robust terms' rates without `robust=True`, α without the "
        '`"exp"` switching function.',
        "",
        "## The common options",
        "",
        "| option | meaning |",
        "|---|---|",
    ]
    lines += [f"| `{k}` | {_cell(OPTION_DOCS[k])} |" for k in COMMON_OPTIONS]
    for name, entry in LAWS.items():
        opts = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for label, robot in robots.items():
                opts[label] = pa.make_controller(name, robot).options()
        lines += [
            "",
            f"## `{name}`",
            "",
            f"{entry.section}: {_cell(entry.summary)}.",
            "",
        ]
        own = [k for k in entry.options if k not in COMMON_OPTIONS]
        shown = ["P_ll", "P_cc", "Gamma", *own]
        if entry.fixed:
            fixed = ", ".join(f"`{k}={v!r}`" for k, v in entry.fixed.items())
            lines += [f"Fixed: {fixed}.", ""]
        lines += [
            "| option | meaning | " + " | ".join(f"default on {k}" for k in robots) + " |",
            "|---|---|" + "---|" * len(robots),
        ]
        for k in shown:
            cells = [_value(opts[label].get(k)) if k in opts[label] else "—" for label in robots]
            lines.append(f"| `{k}` | {_cell(OPTION_DOCS[k])} | " + " | ".join(cells) + " |")
    _write(path, lines)


def result_page(path: Path) -> None:
    from pinadapt.results import METRICS

    lines = [
        "# Result: its fields and metrics",
        "",
        "*The metric table is generated from `pinadapt.results.METRICS` at every docs build.*",
        "",
        "{py:func}`pinadapt.sim.simulate` returns a {py:class}`~pinadapt.results.Result`; "
        "`Result.save(dir)` writes it as `arrays.npz` (every time series, one row per sample) "
        "and `result.json` (everything else), and `Result.load(dir)` reads it back, checked.",
        "",
        "```{eval-rst}",
        ".. autoclass:: pinadapt.results.Result",
        "   :members: t, q, dq, q_d, dq_d, ddq_d, e, tau, tau_joint, tau_dist, signals, "
        "theta_true, status, message, options, metrics, wall_time, names, estimate, "
        "diagnostics, ok, law, save, load, summary",
        "```",
        "",
        "## Metric keys",
        "",
        "`result.metrics` is a {py:class}`~pinadapt.results.Metrics` dict: `metrics[key]` with "
        "a key the run does not have raises {py:class}`~pinadapt.errors.UnknownNameError` "
        "naming the keys it has, and `metrics.get(key)` returns None.",
        "",
        "| key | meaning |",
        "|---|---|",
    ]
    lines += [f"| `{k}` | {_cell(v)} |" for k, v in METRICS.items()]
    lines += [
        "",
        "A sweep's and a bench's table rows carry these metrics and a few of their own "
        "(each run's options, `status`, `mass_error`, `effort_peak_ratio`, `diverged_at`); "
        "see {py:func}`pinadapt.study.sweep.sweep`.",
    ]
    _write(path, lines)


def _write(path: Path, lines: list[str]) -> None:
    text = "\n".join(lines) + "\n"
    if not path.is_file() or path.read_text() != text:  # unchanged: no rebuild of the page
        path.write_text(text)


#: the packages whose versions the install page gives (distribution names), with what each is for
VERSIONED = (
    ("pin", "Pinocchio: every model and regressor"),
    ("example-robot-data", "the named arms' URDFs and meshes"),
    ("numpy", "arrays"),
    ("scipy", "linear algebra, filters, SLSQP"),
    ("clarabel", "the conic solves (projection, identification)"),
    ("meshcat", "3-D playback"),
    ("matplotlib", "plots"),
    ("rosbags", "ROS 2 bags"),
    ("mujoco", "extra `mujoco`: the second plant engine"),
    ("pylibfranka", "extra `franka`: a Franka's FCI"),
    ("distributed", "extra `dask`: sweeps on a cluster"),
)


def versions_page(path: Path) -> None:
    """The versions of the packages this build of the docs ran with (so: tested with)."""
    import platform
    from importlib import metadata

    rows = []
    for dist, what in VERSIONED:
        try:
            v = metadata.version(dist)
        except metadata.PackageNotFoundError:
            v = "not installed in this build"
        rows.append(f"| `{dist}` | {v} | {what} |")
    text = [
        f"Python {platform.python_version()} on {platform.system()} {platform.machine()}.",
        "",
        "| package | version | for |",
        "|---|---|---|",
        *rows,
        "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(text))
