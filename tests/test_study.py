"""The §6 study: its table of settings, a short reproduction in CI, the full one marked slow."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import pinadapt as pa
from pinadapt.study import EXTENSION, FIGURES, STUDY, evaluate_claims, reproduce
from pinadapt.study import runner as reproduce_module

#: What this implementation finds for each claim of §6, as judged in
#: pinadapt.study.claims (the report explains every verdict short of "holds").
#: A change of behaviour that flips a verdict must show up here.
EXPECTED = {
    "ideal-kd": "holds in part",  # K_d = 4I best in the reference-step peak, not by RMS
    "vsa1-delta": "holds",
    "vsa2-bounds": "holds",
    "vsa3-gamma": "holds",
    "combined-gamma": "holds",
    "combined-alg2": "holds in part",  # better tracking, far worse chattering
    "combined-best-ideal": "does not hold",
    "dist-alg3-robust": "does not hold",
    "dist-combined-best": "holds in part",  # good in steady state, not in transients
    "unmod-direct": "does not hold",
    "unmod-alg1-worst": "does not hold",
    "unmod-combined-best": "does not hold",
}

#: The same claims judged with the extension's projected runs of Figs. 7, 11, 12, 16 (beyond the
#: paper), each against its projected ideal twin: the direct law then becomes unacceptable
#: exactly from η = 0.15 (by the twin ratio), VSA Algorithm 1 is the least robust law, and the
#: combined law is best at η = 0.21 (VSA Algorithm 2 tracks better at η ≤ 0.15).
EXPECTED_EXTENSION = {
    "dist-alg3-robust": "does not hold",
    "dist-combined-best": "holds in part",
    "unmod-direct": "holds in part",
    "unmod-alg1-worst": "holds",
    "unmod-combined-best": "holds in part",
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
        # 8 s runs: a claim either gets its full-study verdict or says which window it lacks
        c = claims[cid]
        assert c.verdict == EXPECTED[cid] or (
            c.verdict == "not checked" and "beyond the runs' duration" in c.detail
        ), (cid, c.verdict, c.detail)
    reached = {cid for cid in claims if claims[cid].verdict != "not checked"}
    assert {"vsa1-delta", "vsa2-bounds", "vsa3-gamma", "combined-alg2"} <= reached
    # the disturbance and unmodelled claims need runs the short form skips
    assert claims["unmod-direct"].holds is None and "runs missing" in claims["unmod-direct"].detail


def test_short_reproduction_writes_its_outputs(short_study):
    out = short_study.out
    data = json.loads((out / "claims.json").read_text())
    assert {c["id"] for c in data["claims"]} == set(EXPECTED)
    report = (out / "report.md").read_text()
    assert "## Claims" in report
    assert (
        "VSA Algorithm 1: a smaller δ tracks better but chatters more (6.2-2) | 3 | **holds**"
        in report
    )
    # each claim quotes the paper and shows the metric table of the runs it used
    assert "> Figure 3 shows that the smaller the value of δ is chosen" in report
    assert (
        "| fig03_ii | " in report
        and "| run | whole rms [rad] | whole peak [rad] | pickup rms [rad]" in report
    )
    vsa1 = next(c for c in data["claims"] if c["id"] == "vsa1-delta")
    assert vsa1["runs"] == ["fig03_i", "fig03_ii", "fig03_iii"]
    assert set(vsa1["metrics"]["fig03_i"]) >= {"whole", "pickup", "step", "steady", "chattering"}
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
    paper = {k: r for k, r in study.results.items() if k.startswith(("fig", "twin", "probe"))}

    def verdicts(claims):
        return [(c.id, c.verdict, c.detail) for c in claims]

    assert verdicts(study.claims) == verdicts(evaluate_claims(paper))
    ext = {c.id: c for c in study.extension_claims}
    assert set(ext) == set(EXPECTED_EXTENSION)
    # the probes of the reasons ran: the lagged loop with Θ̂ frozen, the combined law without VS
    assert study.results["probe12_ii"].ok and study.results["probe16_i"].ok
    assert "probe12_ii" in next(c for c in study.claims if c.id == "unmod-direct").reason
    report = (tmp_path / "report.md").read_text()
    section = report.split("## Extension: bounded adaptation (beyond the paper)")[1]
    assert "| 16 (combined) | η = 0.15 | diverged at t = " in section
    assert "η = 0.21: the paper's laws: none; with projection also: Fig. 12" in section
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert {c["id"] for c in claims["extension_claims"]} == set(EXPECTED_EXTENSION)


def test_a_run_that_raises_is_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    real = reproduce_module.run_spec

    def flaky(spec, T, engine="pinocchio"):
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
    assert {c.id: c.verdict for c in study.claims} == EXPECTED
    assert {c.id: c.verdict for c in study.extension_claims} == EXPECTED_EXTENSION
    assert all(study.results[k].ok for k in study.results if k.startswith(("ext12", "ext16")))
    # every ratio is between runs whose saved options differ only in the effect
    _check_twins(study.results)
    # the docs' table of claims is the one this study's claims.json gives
    from pinadapt.study import readme

    block = readme.from_file(tmp_path / "claims.json")
    page = Path(__file__).parents[1] / "docs" / "benchmarks" / "study.md"
    assert readme.current(page) == block


def _check_twins(results):
    """Each disturbed or lagged run and its twin: the same law and controller options, the
    scenario the only difference (both read from the runs' saved options)."""
    from pinadapt.study.paper import TWIN_OF

    checked = 0
    for key, twin in TWIN_OF.items():
        if key not in results or twin not in results:
            continue
        a, b = results[key].options, results[twin].options
        assert a["controller"] == b["controller"], (key, twin)
        assert a["study"]["law"] == b["study"]["law"]
        assert a["study"]["options"] == b["study"]["options"]
        assert b["scenario"]["disturbances"] == [] and b["scenario"]["actuator_eta"] == 0.0
        assert a["scenario"] != b["scenario"]
        checked += 1
    return checked


def test_ratios_use_twins_that_differ_only_in_the_effect(tmp_path):
    study = reproduce(None, T=0.5, figures=[8, 13], jobs=2, progress=False)
    assert _check_twins(study.results) == 6  # 3 disturbed runs, 3 lagged runs, each with a twin
    assert {"twin08_i", "twin08_ii", "twin08_iii", "twin13_i"} <= set(study.results)


def test_window_metrics_on_a_synthetic_result():
    """q̃₁ = t on [0, 20) with dt = 0.5 s, q̃₂ = 0, τ a square wave of amplitude 2."""
    import numpy as np

    from pinadapt.results import Result
    from pinadapt.study.paper import window_metrics

    t = np.arange(0.0, 20.0, 0.5)
    e = np.stack([t, np.zeros_like(t)], axis=1)
    tau = np.stack([np.where(np.arange(t.size) % 2, 2.0, -2.0), np.zeros_like(t)], axis=1)
    z = np.zeros_like(e)
    r = Result(t, e, z, z, z, z, e, tau, tau, z, status="ok")
    w = window_metrics(r)
    pick = np.array([1.0, 1.5, 2.0, 2.5])  # the samples of [1, 3)
    assert w["pickup"]["rms"] == pytest.approx(np.sqrt(np.mean(pick**2) / 2))  # both joints
    assert w["pickup"]["peak"] == 2.5
    steady = np.r_[np.arange(7.0, 10.0, 0.5), np.arange(17.0, 20.0, 0.5)]
    assert w["steady"]["rms"] == pytest.approx(np.sqrt(np.mean(steady**2) / 2))
    assert w["step"]["peak"] == 12.5
    # τ₁ jumps by 4 at every sample of [2, 20): 35 jumps over 36 samples of 0.5 s
    assert w["chattering"] == pytest.approx(35 * 4 / (36 * 0.5))
    assert w["peak_torque"] == 2.0 and w["diverged_at"] is None
    r.status = "diverged"
    w = window_metrics(r)
    assert w["diverged_at"] == 19.5 and w["whole"]["rms"] is None


def test_a_diverged_runs_plot_is_scaled_to_before_the_blow_up(tmp_path):
    import numpy as np

    from pinadapt.results import Result
    from pinadapt.viz.plots import _blowup_limits, plot_figure

    t = np.arange(0.0, 10.0, 0.01)
    e = np.stack([np.sin(t), np.where(t > 9.8, np.exp(50 * (t - 9.8)), 0.1 * np.cos(t))], axis=1)
    z = np.zeros_like(e)
    r = Result(t, e, z, z, z, z, e, e, e, z, status="diverged")
    lo, hi = _blowup_limits(r, r.e)
    assert -1.5 < lo < -0.9 and 0.9 < hi < 1.5  # the blow-up (up to e^10) is left out
    r.status = "ok"
    assert _blowup_limits(r, r.e) is None
    r.status = "diverged"
    assert plot_figure([r], ["x"], "t", tmp_path / "f.png").stat().st_size > 10_000
