"""The §6 study: its table of settings, a short reproduction in CI, the full one marked slow."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import pytest

import pinadapt as pa
from pinadapt.experiments import EXTENSION, FIGURES, STUDY, evaluate_claims, reproduce
from pinadapt.experiments import runner as reproduce_module

#: What this implementation finds for each claim of §6 (the report explains the "False" ones).
#: A change of behaviour that flips a verdict must show up here.
EXPECTED = {
    "ideal-kd": False,
    "vsa1-delta": True,
    "vsa2-bounds": True,
    "vsa3-gamma": True,
    "combined-gamma": True,
    "combined-alg2": False,
    "combined-best-ideal": False,
    "dist-alg3-robust": False,
    "dist-combined-best": False,
    "unmod-direct": False,
    "unmod-alg1-worst": False,
    "unmod-combined-best": False,
}

#: The same claims judged with the extension's projected runs of Figs. 7, 11, 12, 16 (beyond the
#: paper). The direct and combined laws survive every η, but the claims still do not hold: VSA
#: Algorithm 2 tracks better at η ≤ 0.15 and the direct law's error stays above 0.25 rad.
EXPECTED_EXTENSION = {
    "dist-alg3-robust": False,
    "dist-combined-best": False,
    "unmod-direct": False,
    "unmod-alg1-worst": False,
    "unmod-combined-best": False,
}


def test_study_table_covers_figures_2_to_16():
    assert sorted(FIGURES) == list(range(2, 17))
    assert {s.figure for s in STUDY} == set(FIGURES)
    assert len({s.key for s in STUDY}) == len(STUDY) == 46
    fig4 = {s.variant: dict(s.options)["theta_bar"] for s in STUDY if s.figure == 4}
    assert fig4 == {"i": (32.0, 6.0, 13.0), "ii": (16.0, 3.0, 6.5), "iii": (48.0, 9.0, 19.5)}
    etas = sorted(s.eta for s in STUDY if s.figure == 12)
    assert etas == [0.1, 0.15, 0.21]


def test_every_row_makes_a_valid_controller():
    for spec in STUDY:
        ctrl = pa.make_controller(spec.law, "two-link", **spec.kwargs())
        if spec.law in ("direct", "vsa1", "vsa2", "vsa3"):
            assert ctrl.feedforward == "nonpassive"  # the structure (82) of every §6 run


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    return reproduce(out, T=8.0, figures=[2, 3, 4, 5, 6], jobs=2, progress=False, playback=False)


def test_short_reproduction_checks_the_ideal_case_claims(short_study):
    claims = {c.id: c for c in short_study.claims}
    for cid in (
        "ideal-kd",
        "vsa1-delta",
        "vsa2-bounds",
        "vsa3-gamma",
        "combined-gamma",
        "combined-alg2",
        "combined-best-ideal",
    ):
        assert claims[cid].holds is EXPECTED[cid], (cid, claims[cid].evidence)
    # the disturbance and unmodelled claims need runs the short form skips
    assert claims["unmod-direct"].holds is None and "runs missing" in claims["unmod-direct"].detail


def test_short_reproduction_writes_its_outputs(short_study):
    out = short_study.out
    data = json.loads((out / "claims.json").read_text())
    assert {c["id"] for c in data["claims"]} == set(EXPECTED)
    report = (out / "report.md").read_text()
    assert "## Claims" in report and "Where the paper's claims do not hold here" in report
    assert "VSA Algorithm 1: a smaller δ tracks better but chatters more | 3 | **yes**" in report
    for fig in (2, 3, 4, 5, 6):
        assert (out / "figures" / f"fig{fig:02d}.png").stat().st_size > 10_000
    assert pa.results.Result.load(out / "runs" / "fig06_i").options["study"]["figure"] == 6


def test_extension_rows_are_the_projected_paper_rows():
    assert {s.figure for s in EXTENSION} == {7, 11, 12, 16}
    paper = {s.key: s for s in STUDY}
    for spec in EXTENSION:
        assert spec.key.startswith("ext") and spec.key not in paper
        orig = paper[spec.paper_key]
        assert dict(spec.options) == {**dict(orig.options), "adaptation": "projection"}
        assert (spec.law, spec.scenario, spec.eta) == (orig.law, orig.scenario, orig.eta)
        assert pa.make_controller(spec.law, "two-link", **spec.kwargs()).rule.kind == "projection"


def test_unmodelled_dynamics_claims_in_short_form(tmp_path):
    """Figs. 12-16 need the reference step at t = 10 s: 11 s runs, one η."""
    study = reproduce(
        tmp_path, T=11.0, figures=[12, 13, 14, 15, 16], jobs=2, progress=False, plots=False
    )
    direct, combined = study.results["fig12_ii"], study.results["fig16_ii"]
    assert direct.status == "diverged"  # η = 0.15: the paper's "unacceptable" — here it diverges
    assert combined.status == "diverged"  # and, unlike the paper, so does the combined law
    assert study.results["fig14_i"].status == "ok"  # VSA Algorithm 2 survives η = 0.1
    # beyond the paper: with projection both survive every η, through the step at t = 10 s
    for v in ("i", "ii", "iii"):
        assert study.results[f"ext12_{v}"].status == "ok"
        assert study.results[f"ext16_{v}"].status == "ok"
    # the paper's verdicts come from the paper's runs only
    paper = {k: r for k, r in study.results.items() if k.startswith("fig")}

    def verdicts(claims):
        return [(c.id, c.holds, c.detail) for c in claims]

    assert verdicts(study.claims) == verdicts(evaluate_claims(paper))
    ext = {c.id: c for c in study.extension_claims}
    assert set(ext) == set(EXPECTED_EXTENSION)
    assert ext["unmod-combined-best"].holds is False  # VSA Algorithm 2 still tracks better
    report = (tmp_path / "report.md").read_text()
    section = report.split("## Extension: bounded adaptation (beyond the paper)")[1]
    assert "| 16 (combined) | η = 0.15 | diverged at t = " in section
    assert "η = 0.21: the paper's laws: none; with projection also: Fig. 12" in section
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert {c["id"] for c in claims["extension_claims"]} == set(EXPECTED_EXTENSION)


def test_a_run_that_raises_is_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    real = reproduce_module.run_spec

    def flaky(spec, T):
        if spec.key == "fig05_ii":
            raise RuntimeError("injected failure")
        return real(spec, T)

    monkeypatch.setattr(reproduce_module, "run_spec", flaky)
    with ThreadPoolExecutor(2) as pool:
        study = reproduce(tmp_path, T=2.0, figures=[5], executor=pool, progress=False, plots=False)
    assert set(study.results) == {"fig05_i", "fig05_iii"}
    assert "injected failure" in study.failures["fig05_ii"]
    assert "fig05_ii" in json.loads((tmp_path / "failures.json").read_text())
    claims = {c.id: c for c in study.claims}
    assert claims["vsa3-gamma"].holds is None  # the missing run is said, not guessed


def test_unknown_figure_is_rejected():
    with pytest.raises(pa.UnknownNameError, match=r"unknown figure\(s\) \[1\]"):
        reproduce(None, figures=[1], progress=False)


@pytest.mark.slow
def test_full_reproduction_matches_the_recorded_verdicts(tmp_path):
    study = reproduce(tmp_path, T=20.0, progress=False)
    assert not study.failures
    assert {c.id: c.holds for c in study.claims} == EXPECTED
    assert {c.id: c.holds for c in study.extension_claims} == EXPECTED_EXTENSION
    assert all(study.results[k].ok for k in study.results if k.startswith(("ext12", "ext16")))
