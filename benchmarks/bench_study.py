"""The paper's study (§6) in full, and its page in the docs: every claim's verdict, the runs'
metrics, the extension with bounded adaptation and the paper-style figures.

Runs ``pinadapt.study.reproduce`` (79 runs of 20 s, a minute or two on two cores) and
writes docs/benchmarks/study.md with the figures in docs/benchmarks/study/. The claims table sits
between markers that the slow test compares with a fresh study's.

Run: python benchmarks/bench_study.py [--jobs N]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import headlines
from _report import provenance

from pinadapt.study import readme, reproduce

DOCS = Path(__file__).resolve().parents[1] / "docs" / "benchmarks"
PAGE = DOCS / "study.md"
FIGURES = DOCS / "study"


def page(study: Path, command: str) -> str:
    """The docs page of the study in folder ``study`` (its report.md and claims.json)."""
    report = (study / "report.md").read_text().splitlines()
    intro_end = report.index("## Claims")
    intro = "\n".join(report[1:intro_end]).strip("\n").splitlines()
    # the report's own claims table is replaced by the one with the extension's column
    first_claim = next(i for i, line in enumerate(report) if line.startswith("### "))
    body = report[first_claim:]
    figures = sorted(p.name for p in (study / "figures").glob("*.png"))
    lines = [
        "# The paper's study, reproduced",
        "",
        provenance(command),
        "",
        *intro,
        "",
        "How each claim is judged, and what the ideal twins and the probes are, is on the page "
        "[The paper's study and the claims report](../explanations/study.md).",
        "",
        "## Claims",
        "",
        readme.BEGIN,
        readme.from_file(study / "claims.json"),
        readme.END,
        "",
        "## The figures",
        "",
        "Each panel as in the paper (figNN: the paper's runs; extNN: the extension's projected "
        "runs, beyond the paper).",
        "",
    ]
    for name in figures:
        lines += [f"![{name[:-4]}](study/{name})", ""]
    lines += ["## Each claim", "", *body, ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "study"
        study = reproduce(src, T=20.0, jobs=args.jobs, playback=False)
        if study.failures:
            raise SystemExit(f"runs raised: {sorted(study.failures)}; the page is not written")
        command = "python benchmarks/bench_study.py"
        text = page(src, command)
        if FIGURES.exists():
            shutil.rmtree(FIGURES)
        FIGURES.mkdir(parents=True)
        for png in (src / "figures").glob("*.png"):
            shutil.copy2(png, FIGURES / png.name)
        PAGE.write_text(text)
    headlines.refresh()  # the README's headline quotes this page
    print(f"wrote {PAGE} and {len(list(FIGURES.glob('*.png')))} figures")


if __name__ == "__main__":
    main()
