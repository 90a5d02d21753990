"""``pinadapt reproduce``: run the §6 study in parallel, write results, figures, report, claims."""

from __future__ import annotations

import json
import math
import traceback
from collections.abc import Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

from pinadapt.results import Result
from pinadapt.study.claims import Claim, evaluate_claims
from pinadapt.study.paper import (
    EXTENSION,
    EXTENSION_FIGURES,
    FIGURES,
    PROBES,
    STUDY,
    TWIN_OF,
    TWINS,
    RunSpec,
    run_spec,
)
from pinadapt.study.parallel import run_all

__all__ = ["StudyResult", "reproduce"]


@dataclass
class StudyResult:
    results: dict[str, Result]
    failures: dict[str, str]  # key -> traceback of a run that raised
    claims: list[Claim]
    out: Path | None
    #: the claims on Figs. 7–16 judged again with the extension's projected runs in place of the
    #: paper's (beyond the paper; empty without the extension)
    extension_claims: list[Claim] = field(default_factory=list)

    def paper_results(self) -> dict[str, Result]:
        """The paper's runs, their twins and the probes (what the paper's claims are judged on)."""
        return {k: r for k, r in self.results.items() if k.startswith(("fig", "twin", "probe"))}

    def extension_results(self) -> dict[str, Result]:
        return {k: r for k, r in self.results.items() if k.startswith("ext")}


def _run(
    spec: RunSpec, T: float, out: Path | None = None, plots: bool = True, engine: str = "pinocchio"
) -> tuple[str, Result | None, str]:
    """One run in a worker: simulate, and with ``out`` save the Result and its run.png there."""
    try:
        res = run_spec(spec, T) if engine == "pinocchio" else run_spec(spec, T, engine)
    except Exception:  # one failing run must not lose the others
        return spec.key, None, traceback.format_exc()
    if out is not None:
        folder = res.save(out / "runs" / spec.key)
        if plots and not spec.role:  # twins and probes feed the claims; no figure each
            from pinadapt.viz.plots import plot_run

            plot_run(res, folder / "run.png")
    return spec.key, res, ""


def select(figures: Iterable[int] | None = None, extension: bool = False) -> list[RunSpec]:
    """The study's runs of ``figures`` (all by default), and with ``extension`` the projected
    re-runs of those among Figs. 7, 11, 12, 16; then the ideal twin of every disturbed or
    lagged run among them (when it is not one of them already) and the probes of the figures."""
    specs = list(STUDY) + (list(EXTENSION) if extension else [])
    if figures is not None:
        wanted = set(figures)
        bad = wanted - set(FIGURES)
        if bad:
            from pinadapt.errors import UnknownNameError

            raise UnknownNameError(
                f"unknown figure(s) {sorted(bad)}; the study has Figs. {sorted(FIGURES)}"
            )
        specs = [s for s in specs if s.figure in wanted]
    keys = {s.key for s in specs}
    by_key = {s.key: s for s in (*STUDY, *EXTENSION, *TWINS)}
    for s in list(specs):
        twin = TWIN_OF.get(s.key)
        if twin is not None and twin not in keys:
            specs.append(by_key[twin])
            keys.add(twin)
    specs += [p for p in PROBES if p.figure in {s.figure for s in specs if not s.role}]
    return specs


def extension_claims(results: dict[str, Result]) -> list[Claim]:
    """The claims on Figs. 7–16 that involve a projected figure, judged with the extension's
    runs in place of the paper's runs of the direct and combined laws (the VSA runs unchanged)."""
    swapped = {k: r for k, r in results.items() if k.startswith(("fig", "twin", "etwin"))}
    projected = {k: r for k, r in results.items() if k.startswith("ext")}
    if not projected:
        return []
    twin_of = dict(TWIN_OF)
    for k, r in projected.items():
        swapped["fig" + k[3:]] = r
        twin_of["fig" + k[3:]] = TWIN_OF[k]  # the projected run's own twin (projected, ideal)
    return [
        c
        for c in evaluate_claims(swapped, twin_of)
        if set(c.figures) & set(EXTENSION_FIGURES) and min(c.figures) >= 7
    ]


def reproduce(
    out: str | Path | None = "results",
    *,
    T: float = 20.0,
    figures: Iterable[int] | None = None,
    jobs: int | None = None,
    executor: Executor | None = None,
    progress: bool = True,
    plots: bool = True,
    playback: bool = True,
    extension: bool = True,
    engine: str = "pinocchio",
) -> StudyResult:
    """Run the study (all figures, or ``figures``) for ``T`` seconds per run.

    With ``extension`` (default) the runs of Figs. 7, 11, 12 and 16 among them are also run with
    ``adaptation="projection"`` (keys ``extNN_v``; beyond the paper, reported apart, the paper's
    runs and verdicts unchanged). ``engine``: ``"pinocchio"`` or ``"mujoco"`` integrates every
    run's plant (:mod:`pinadapt.sim.engines`).

    Runs go to a process pool of ``jobs`` workers (default: all cores), or to ``executor`` (any
    ``concurrent.futures.Executor``). With ``out`` set, writes ``runs/<key>/`` (each Result and
    its ``run.png``: errors, torques, Θ̂ against Θ, Θ_s), ``figures/figNN.png`` (the paper's
    panels), ``report.md``, ``claims.json`` and the playback ``fig06_combined.html`` of the
    combined law of Fig. 6; a run that raises is recorded in ``failures.json`` and the study
    goes on. The folder gets a clean state first (an earlier study's outputs, and only those, are
    removed) and ``manifest.json`` says whether the study is running, complete or was
    interrupted, with every run it finished and every file it wrote.
    """
    from pinadapt.errors import ParameterError
    from pinadapt.validation import as_finite_scalar

    T = as_finite_scalar(T, "T")
    if T <= 0:
        raise ParameterError(f"T must be positive (seconds per run), got {T:g}")
    from pinadapt.sim.engines import make_engine

    make_engine(engine)  # an unknown engine, or MuJoCo not installed: an error before any run
    specs = select(figures, extension)
    results: dict[str, Result] = {}
    failures: dict[str, str] = {}
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        _clean(out_path)
        _manifest(out_path, "running", T, specs)

    def on_result(value) -> str:
        key, res, err = value
        if res is None:
            failures[key] = err
            return "error"
        results[key] = res
        return res.status

    try:
        run_all(
            _run,
            [(s, T, out_path, plots, engine) for s in specs],
            on_result,
            executor=executor,
            workers=jobs,
            desc="reproduce §6",
            progress=progress,
        )
        paper = {k: r for k, r in results.items() if k.startswith(("fig", "twin", "probe"))}
        study = StudyResult(results, failures, evaluate_claims(paper), out_path)
        study.extension_claims = extension_claims(results)
        if out_path is not None:
            write_outputs(study, T, plots=plots, playback=playback)
    except BaseException:
        if out_path is not None:  # what is on disk is an unfinished study, and says so
            _manifest(out_path, "interrupted", T, specs, results, failures)
        raise
    if out_path is not None:
        _manifest(out_path, "complete", T, specs, results, failures)
    return study


#: what a study writes into its folder; a new study removes the earlier one's first
OUTPUTS = (
    "runs",
    "figures",
    "report.md",
    "claims.json",
    "failures.json",
    "fig06_combined.html",
    "manifest.json",
)


def _clean(out: Path) -> None:
    """Remove an earlier study's outputs (only those), so nothing stale survives a rerun."""
    from pinadapt.results import remove_outputs

    remove_outputs(out, OUTPUTS)


def _manifest(out: Path, status: str, T: float, specs, results=None, failures=None) -> None:
    """``manifest.json``: the study's settings, whether it finished, and every file it made."""
    import time

    out.mkdir(parents=True, exist_ok=True)
    files = sorted(
        str(p.relative_to(out))
        for name in OUTPUTS[:-1]
        for p in ([out / name] if (out / name).is_file() else (out / name).rglob("*"))
        if p.is_file()
    )
    data = {
        "status": status,  # running, complete or interrupted
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "T": T,
        "runs": [s.key for s in specs],
        "finished": sorted(results or {}),
        "raised": sorted(failures or {}),
        "files": files,
    }
    (out / "manifest.json").write_text(json.dumps(data, indent=2))


def write_outputs(
    study: StudyResult, T: float, *, plots: bool = True, playback: bool = True
) -> None:
    out = study.out
    assert out is not None
    out.mkdir(parents=True, exist_ok=True)
    if study.failures:
        (out / "failures.json").write_text(json.dumps(study.failures, indent=2))
    (out / "claims.json").write_text(
        json.dumps(
            {
                "T": T,
                "claims": [c.to_dict() for c in study.claims],
                "extension_claims": [c.to_dict() for c in study.extension_claims],
            },
            indent=2,
            allow_nan=True,
        )
    )
    figs = sorted({int(k[3:5]) for k in study.results if k.startswith(("fig", "ext"))})
    if plots:
        from pinadapt.viz.plots import plot_figure

        for fig in figs:
            for prefix, title in (("fig", ""), ("ext", "Beyond the paper, projection: ")):
                keys = sorted(k for k in study.results if k.startswith(f"{prefix}{fig:02d}_"))
                if not keys:
                    continue
                rs = [study.results[k] for k in keys]
                labels = [
                    f"{k.split('_')[1]}) {study.results[k].options['study']['label']}" for k in keys
                ]
                plot_figure(
                    rs,
                    labels,
                    f"{title}Fig. {fig}. {FIGURES[fig]}",
                    out / "figures" / f"{prefix}{fig:02d}.png",
                )
    if playback and "fig06_ii" in study.results:
        try:
            from pinadapt.viz.playback import export_html

            export_html(study.results["fig06_ii"], out / "fig06_combined.html")
        except ImportError:  # playback not available in this build
            pass
    (out / "report.md").write_text(render_report(study, T))


def _fmt(x) -> str:
    """A value as a reader reads it: a number to four digits, a diverged run's infinity as
    "diverged", nothing as "—", a yes or no, a list as its items, a mapping as its pairs."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if math.isinf(x):
            return "diverged"
        return "—" if math.isnan(x) else f"{x:.4g}"
    if isinstance(x, list | tuple):
        return ", ".join(_fmt(v) for v in x)
    if isinstance(x, dict):
        return "; ".join(f"{_fmt(k)}: {_fmt(v)}" for k, v in x.items())
    return str(x).replace("|", "\\|")  # a table cell: | inside text would end it


_VERDICT_MD = {
    "holds": "**holds**",
    "holds in part": "**holds in part**",
    "does not hold": "**does not hold**",
    "not checked": "not checked",
}
_WINDOW_COLS = (
    ("whole", "rms"),
    ("whole", "peak"),
    ("pickup", "rms"),
    ("pickup", "peak"),
    ("step", "rms"),
    ("step", "peak"),
    ("steady", "rms"),
    ("steady", "peak"),
)


def _metric_header() -> list[str]:
    cols = [f"{w} {m} [rad]" for w, m in _WINDOW_COLS]
    cols += ["chattering [N·m/s]", "peak τ [N·m]", "diverged at [s]"]
    return ["| run | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]


def _metric_row(key: str, win: dict | None) -> str:
    win = win or {}
    cells = [_fmt((win.get(w) or {}).get(m)) for w, m in _WINDOW_COLS]
    cells += [_fmt(win.get("chattering")), _fmt(win.get("peak_torque"))]
    div = win.get("diverged_at")
    cells.append("—" if div is None else f"{div:.2f}")
    return f"| {key} | " + " | ".join(cells) + " |"


def claims_table(claims: list[Claim]) -> list[str]:
    """The summary table of claims (the report's and the README's)."""
    lines = ["| claim (§) | figures | verdict | detail |", "|---|---|---|---|"]
    for c in claims:
        lines.append(
            f"| {c.statement} ({c.section}) | {', '.join(map(str, c.figures))} | "
            f"{_VERDICT_MD[c.verdict]} | {_fmt(c.detail)} |"
        )
    return lines


def _claim_sections(claims: list[Claim], level: str = "###") -> list[str]:
    lines = []
    for c in claims:
        lines += [
            "",
            f"{level} {c.statement} — {_VERDICT_MD[c.verdict]}",
            "",
            f"> {c.quote}",
            "",
            f"Judged by: {c.metric}.",
        ]
        if c.detail:
            lines += ["", f"Result: {c.detail}."]
        if c.evidence:
            lines += ["", *(f"- {_fmt(k)}: {_fmt(v)}" for k, v in c.evidence.items())]
        if c.reason and c.verdict != "holds":
            lines += ["", f"Most likely reason: {c.reason}"]
        if c.table:
            lines += ["", *_metric_header()]
            lines += [_metric_row(k, w) for k, w in c.table.items()]
    return lines


def render_report(study: StudyResult, T: float) -> str:
    claims = study.claims
    count = {v: sum(c.verdict == v for c in claims) for v in _VERDICT_MD}
    lines = [
        "# Reproduction of the paper's simulation study (§6, Figs. 2–16)",
        "",
        f"{len(study.results)} runs of {T:g} s on the reference two-link arm (payload picked up at "
        "t = 1 s, q̃(0) = (−1.57, 0.57), dt = 2 ms, the feed-forward of (82)): the figures' runs, "
        "the ideal twin of every disturbed or lagged run (the same law and options without the "
        "effect), and probes that test the reasons given. Of the paper's "
        f"{len(claims)} claims, {count['holds']} hold here, {count['holds in part']} hold in "
        f"part, {count['does not hold']} do not"
        + (f", {count['not checked']} could not be checked." if count["not checked"] else "."),
        "",
        "Each claim below quotes the paper, says which metric its wording implies, and shows every "
        "window metric of every run it used: RMS and peak |q̃| over the whole run after the "
        "pickup [1, 20), the pickup transient [1, 3), the reference-step transient [10, 13) and "
        "the steady windows [7, 10) ∪ [17, 20); chattering (total variation of τ per second) and "
        "peak |τ| over [2, 20); the time of divergence. A diverged run counts as the worst.",
        "",
        "## Claims",
        "",
        *claims_table(claims),
        *_claim_sections(claims),
        "",
        "## Runs",
        "",
        "| run | law | variant | status | RMS [1,T) | max error | chattering [2,T) | RMS torque |",
        "|---|---|---|---|---|---|---|---|",
    ]
    from pinadapt.results import windowed

    for key in sorted(study.paper_results()):
        r = study.results[key]
        w1, w2 = windowed(r, 1.0, math.inf), windowed(r, 2.0, math.inf)
        lines.append(
            f"| {key} | {r.options['study']['law']} | {r.options['study']['label']} | {r.status} | "
            f"{_fmt(w1['rms_error'])} | {_fmt(r.metrics.get('max_error'))} | {_fmt(w2['chattering'])} | "
            f"{_fmt(r.metrics.get('effort_rms'))} |"
        )
    if study.failures:
        lines += ["", "## Runs that raised", ""] + [
            f"- {k}: see failures.json" for k in sorted(study.failures)
        ]
    lines += _extension_section(study)
    lines += ["", "## Readings of the paper", "", _READINGS]
    return "\n".join(lines) + "\n"


def _extension_section(study: StudyResult) -> list[str]:
    """The report's section on the projected re-runs: not the paper's, and said so."""
    from pinadapt.results import windowed

    ext = study.extension_results()
    if not ext:
        return []
    lines = [
        "",
        "## Extension: bounded adaptation (beyond the paper)",
        "",
        "Not part of the paper. The runs of the laws that adapt physical parameters under the "
        "disturbances (83) and the lag (84) — the direct law (Figs. 7, 12) and the combined law "
        '(Figs. 11, 16) — again with `adaptation="projection"`, same gains: Θ̂ projected onto '
        "0 ≤ θ1 ≤ 32, 0 ≤ θ2 ≤ 6, |θ3| ≤ 13 (the paper's Θ̄ = (32, 6, 13) as bounds), for the "
        "combined law the estimate Θ̂_c = Θ_d + F2 Θ_s the torque uses, with |Θ_s| bounded by "
        "the width of those bounds. The paper's runs and verdicts above are unchanged.",
        "",
        "| figure | variant | paper: status | RMS [1,T) | max error [2,T) | chattering [2,T) "
        "| projection: status | RMS [1,T) | max error [2,T) | chattering [2,T) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cells(r: Result | None) -> list[str]:
        if r is None:
            return ["not run", "", "", ""]
        w1, w2 = windowed(r, 1.0, math.inf), windowed(r, 2.0, math.inf)
        if r.status != "ok":
            return [f"{r.status} at t = {r.t[-1]:.2f} s", "", "", ""]
        return [r.status, _fmt(w1["rms_error"]), _fmt(w2["max_error"]), _fmt(w2["chattering"])]

    for key in sorted(ext):
        r = ext[key]
        spec = r.options["study"]
        paper = study.results.get("fig" + key[3:])
        lab = spec["label"].removesuffix(", projection")
        row = [f"{spec['figure']} ({spec['law']})", lab, *cells(paper), *cells(r)]
        lines.append("| " + " | ".join(row) + " |")
    lag = [k for k in sorted(ext) if ext[k].options["study"]["scenario"] == "unmodelled"]
    if lag:
        lines += ["", "Laws that run the whole lagged (84) run, without and with projection:", ""]
        for v in sorted({k.split("_")[1] for k in lag}):
            eta = ext[f"ext12_{v}"].options["study"]["eta"] if f"ext12_{v}" in ext else None
            paper = [
                f"Fig. {f} ({study.results[f'fig{f}_{v}'].options['study']['law']})"
                for f in range(12, 17)
                if f"fig{f}_{v}" in study.results and study.results[f"fig{f}_{v}"].ok
            ]
            proj = paper + [
                f"Fig. {k[3:5]} ({ext[k].options['study']['law']}, projection)"
                for k in lag
                if k.endswith(f"_{v}") and ext[k].ok
            ]
            head = f"η = {eta:g}" if eta is not None else f"variant {v}"
            lines.append(
                f"- {head}: the paper's laws: {', '.join(paper) or 'none'}; "
                f"with projection also: {', '.join(proj[len(paper) :]) or 'none'}."
            )
    lines += [
        "",
        "### §6.2–6.3 claims judged again with the projected laws",
        "",
        "The same checks as above, with the projected runs in place of the paper's runs of "
        "Figs. 7, 11, 12 and 16, each divided by its own ideal twin (projected too); the VSA runs "
        "of Figs. 8–10 and 13–15 as they are.",
        "",
        "| claim | paper's laws | projected laws | detail (projected) |",
        "|---|---|---|---|",
    ]
    paper_verdict = {c.id: c.verdict for c in study.claims}
    for c in study.extension_claims:
        lines.append(
            f"| {c.statement} | {_VERDICT_MD[paper_verdict.get(c.id, 'not checked')]} | "
            f"{_VERDICT_MD[c.verdict]} | {_fmt(c.detail)} |"
        )
    lines += _claim_sections(study.extension_claims, "####")
    return lines


_READINGS = """\
- Disturbances (83): k_i1 is joint i's viscous and k_i2 its Coulomb coefficient; the repeated
  indices of the text are read so that every phase is defined: [0,1) Coulomb 0.5; [1,5) bias 1;
  [5,10) viscous 0.5, Coulomb 0.5, bias 0.5; [10,15) viscous 0.5, bias −1; [15,20] viscous
  (1, 0.5), bias (1 + sin t, 1 + 0.5 cos t) (the text's second "10 ≤ t" read as 15).
- Unmodelled dynamics (84): η Ż = −Z + U with η = 0.1, 0.15, 0.21 for every figure 12–16.
- Fig. 2's four K_d are I, 4I, 10I (Fig. 7's values) and 20I; Fig. 8 reuses Fig. 3's δ; Fig. 11
  reuses Fig. 10's (P_s, Γ1) groups; captions' "δ = 0.00" is read as 0.001.
- The payload makes link 2 m2 = 31.36 kg, I2 = 0.88 kg m², l_c2 = 0.4 m (the text), so the true
  Θ goes from (11.36, 0.707, 2.454) to (31.36, 5.898, 12.544); Θ̂(0) is the no-payload Θ.
- τ_l = −(P_ll + P_cc Γ⁻¹ P_cc) s + P_cc q̃ (the sign of (10) that gives (12)–(13)).
"""
