"""``pinadapt reproduce``: run the §6 study in parallel, write results, figures, report, claims."""

from __future__ import annotations

import json
import math
import traceback
from collections.abc import Iterable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

from ..parallel import run_all
from ..results import Result
from .paper import FIGURES, STUDY, Claim, RunSpec, evaluate_claims, run_spec

__all__ = ["StudyResult", "reproduce"]


@dataclass
class StudyResult:
    results: dict[str, Result]
    failures: dict[str, str]  # key -> traceback of a run that raised
    claims: list[Claim]
    out: Path | None


def _run(
    spec: RunSpec, T: float, out: Path | None = None, plots: bool = True
) -> tuple[str, Result | None, str]:
    """One run in a worker: simulate, and with ``out`` save the Result and its run.png there."""
    try:
        res = run_spec(spec, T)
    except Exception:  # one failing run must not lose the others
        return spec.key, None, traceback.format_exc()
    if out is not None:
        folder = res.save(out / "runs" / spec.key)
        if plots:
            from ..plots import plot_run

            plot_run(res, folder / "run.png")
    return spec.key, res, ""


def select(figures: Iterable[int] | None = None) -> list[RunSpec]:
    if figures is None:
        return list(STUDY)
    wanted = set(figures)
    bad = wanted - set(FIGURES)
    if bad:
        from ..errors import UnknownNameError

        raise UnknownNameError(
            f"unknown figure(s) {sorted(bad)}; the study has Figs. {sorted(FIGURES)}"
        )
    return [s for s in STUDY if s.figure in wanted]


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
) -> StudyResult:
    """Run the study (all figures, or ``figures``) for ``T`` seconds per run.

    Runs go to a process pool of ``jobs`` workers (default: all cores), or to ``executor`` (any
    ``concurrent.futures.Executor``). With ``out`` set, writes ``runs/<key>/`` (each Result and
    its ``run.png``: errors, torques, Θ̂ against Θ, Θ_s), ``figures/figNN.png`` (the paper's
    panels), ``report.md``, ``claims.json`` and the playback ``fig06_combined.html`` of the
    combined law of Fig. 6; a run that raises is recorded in ``failures.json`` and the study
    goes on.
    """
    specs = select(figures)
    results: dict[str, Result] = {}
    failures: dict[str, str] = {}
    out_path = Path(out) if out is not None else None

    def on_result(value) -> str:
        key, res, err = value
        if res is None:
            failures[key] = err
            return "error"
        results[key] = res
        return res.status

    run_all(
        _run,
        [(s, T, out_path, plots) for s in specs],
        on_result,
        executor=executor,
        workers=jobs,
        desc="reproduce §6",
        progress=progress,
    )
    claims = evaluate_claims(results)
    study = StudyResult(results, failures, claims, out_path)
    if out_path is not None:
        write_outputs(study, T, plots=plots, playback=playback)
    return study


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
            {"T": T, "claims": [c.to_dict() for c in study.claims]}, indent=2, allow_nan=True
        )
    )
    figs = sorted({int(k[3:5]) for k in study.results})
    if plots:
        from ..plots import plot_figure

        for fig in figs:
            keys = sorted(k for k in study.results if k.startswith(f"fig{fig:02d}_"))
            rs = [study.results[k] for k in keys]
            labels = [
                f"{k.split('_')[1]}) {study.results[k].options['study']['label']}" for k in keys
            ]
            plot_figure(
                rs, labels, f"Fig. {fig}. {FIGURES[fig]}", out / "figures" / f"fig{fig:02d}.png"
            )
    if playback and "fig06_ii" in study.results:
        try:
            from ..playback import export_html

            export_html(study.results["fig06_ii"], out / "fig06_combined.html")
        except ImportError:  # playback not available in this build
            pass
    (out / "report.md").write_text(render_report(study, T))


def _fmt(x) -> str:
    if isinstance(x, float):
        if math.isinf(x):
            return "diverged"
        return f"{x:.4g}"
    return str(x)


def render_report(study: StudyResult, T: float) -> str:
    claims = study.claims
    n_hold = sum(c.holds is True for c in claims)
    n_fail = sum(c.holds is False for c in claims)
    lines = [
        "# Reproduction of the paper's simulation study (§6, Figs. 2–16)",
        "",
        f"{len(study.results)} runs of {T:g} s on the reference two-link arm (payload picked up at "
        "t = 1 s, q̃(0) = (−1.57, 0.57), dt = 2 ms, the feed-forward of (82)). "
        f"{n_hold} of {len(claims)} claims hold here, {n_fail} do not"
        + (
            f", {len(claims) - n_hold - n_fail} could not be checked."
            if len(claims) - n_hold - n_fail
            else "."
        ),
        "",
        "Tracking is the RMS of q̃ (both joints) over [1, T) s, from the pickup on; chattering is the "
        "total variation of τ per second over [2, T) s, after the initial transient. A diverged run "
        "counts as the worst.",
        "",
        "## Claims",
        "",
        "| claim | figures | holds here | numbers |",
        "|---|---|---|---|",
    ]
    for c in claims:
        verdict = {True: "**yes**", False: "**no**", None: "not checked"}[c.holds]
        ev = "; ".join(f"{k}: {_fmt(v)}" for k, v in c.evidence.items())
        lines.append(f"| {c.statement} | {', '.join(map(str, c.figures))} | {verdict} | {ev} |")
    failing = [c for c in claims if c.holds is False]
    if failing:
        lines += ["", "## Where the paper's claims do not hold here", ""]
        for c in failing:
            lines.append(
                f"- **{c.statement}**{f' ({c.detail})' if c.detail else ''}. "
                f"{c.reason or 'No explanation was found.'}"
            )
    lines += [
        "",
        "## Runs",
        "",
        "| run | law | variant | status | RMS [1,T) | max error | chattering [2,T) | RMS torque |",
        "|---|---|---|---|---|---|---|---|",
    ]
    from ..results import windowed

    for key in sorted(study.results):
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
    lines += ["", "## Readings of the paper", "", _READINGS]
    return "\n".join(lines) + "\n"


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
