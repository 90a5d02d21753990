"""The docs' hand-written pages state no measured number: a measurement lives on a page that a
script in benchmarks/ writes (with its date, CPU and commit), or is computed by a tutorial at
build time. These checks catch the usual shapes of a number typed by hand. The development
log is history, dated, and keeps what was measured when each change was made."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: pages a script writes (their provenance line says which), and the docs build's own output
GENERATED = ("benchmarks", "bench", "reference", "_build", "jupyter_execute")

HISTORY = "development-log.md"

PATTERNS = {
    "a step time": re.compile(r"\d(?:[\d.,]*)\s*(?:µs|us)\b"),
    "a measured duration": re.compile(
        r"(?i)\b(?:took|takes|costs?|median|slowest|runs? in)\W+(?:\w+\W+){0,2}~?\d[\d.,–-]*\s*"
        r"(?:ms|s)\b"
    ),
    "a speed-up or ratio": re.compile(r"\d(?:\.\d+)?\s?×(?!\s?\d)"),
    "a power of ten": re.compile(r"\d\s?·\s?10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]"),
    "a measurement on this machine": re.compile(r"(?i)on this machine|measured\W{0,3}\d"),
    "a small number in exponent form": re.compile(r"(?<![\w.])\d(?:\.\d+)?e-\d+\b"),
}


def hand_written_pages() -> list[Path]:
    pages = [ROOT / "README.md", *(p for p in DOCS.glob("*.md") if p.name != HISTORY)]
    for folder in DOCS.iterdir():
        if folder.is_dir() and folder.name not in GENERATED:
            pages += sorted(folder.glob("*.md"))
    return pages


def prose(text: str) -> str:
    """The page without its code (fenced blocks, a tutorial's cells, inline code) and without
    the README's headlines, which benchmarks/headlines.py quotes from the generated pages."""
    text = re.sub(r"<!-- headlines:begin -->.*?<!-- headlines:end -->", "", text, flags=re.S)
    text = re.sub(r"^(```|~~~).*?^\1", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def test_the_hand_written_pages_are_found():
    names = {p.name for p in hand_written_pages()}
    assert {"README.md", "index.md", "controllers.md", "laws.md", "paper-study.md"} <= names


@pytest.mark.parametrize("page", hand_written_pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_hand_written_page_types_no_measured_number(page):
    text = prose(page.read_text())
    found = [
        f"{kind}: {m.group(0)!r} in …{text[max(m.start() - 40, 0) : m.end() + 20]!r}…"
        for kind, rx in PATTERNS.items()
        for m in rx.finditer(text)
    ]
    assert not found, "\n".join(found)


def test_the_checks_catch_what_they_are_for():
    typed = (
        "its median is 25–45 µs; the design takes 17 s; it ran 1.5× faster; it drifts by 3·10⁻¹⁰ of its energy; "
        "measured: 0.3 rad; they agree to 2e-15"
    )
    kinds = {kind for kind, rx in PATTERNS.items() if rx.search(typed)}
    assert kinds == set(PATTERNS)
    assert not any(
        rx.search("a 4×4 PSD cone, K_d = 4I, dt = 2 ms, steps over 0.5 ms")
        for rx in (PATTERNS["a speed-up or ratio"], PATTERNS["a power of ten"])
    )


def test_the_defaults_page_quotes_the_code_constants_it_names():
    """Every constant of pinadapt.control.defaults that the defaults page names beside a number has
    that value in the code (cm and % converted), and the rated payloads it lists are the
    table's, so a changed constant fails here, not in a reader's hands."""
    import pinadapt.control.defaults as d

    text = (DOCS / "explanations" / "defaults.md").read_text()
    number = re.compile(r"(\d+(?:\.\d+)?)\s*(cm|%)?[^\d`]{0,40}$")
    checked, seen = 0, set()
    for m in re.finditer(r"`([A-Z][A-Z_]+)`", text):
        name = m.group(1)
        assert hasattr(d, name), f"the page names {name}, which pinadapt.control.defaults lacks"
        value = getattr(d, name)
        if not isinstance(value, float):
            continue
        before = number.search(text[max(m.start() - 60, 0) : m.start()])
        if before is None and name in seen:  # named again without its value
            continue
        assert before, f"no number is quoted before {name}"
        seen.add(name)
        quoted = float(before.group(1)) * {"cm": 0.01, "%": 0.01, None: 1.0}[before.group(2)]
        assert quoted == pytest.approx(value), (name, quoted, value)
        checked += 1
    assert checked >= 10
    listed = dict(re.findall(r"(UR3|UR5|UR10|Panda|xArm7|Baxter) (\d+(?:\.\d+)?) kg", text))
    assert listed and all(
        d.RATED_PAYLOAD[arm.lower()] == float(kg) for arm, kg in listed.items()
    ), listed


def test_the_readmes_headlines_are_the_ones_the_benchmark_pages_give():
    """A benchmark rerun rewrites its page and the README's headlines together; a page changed
    without them (or a headline edited by hand) fails here."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("headlines", ROOT / "benchmarks" / "headlines.py")
    headlines = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(headlines)
    assert len(headlines.headlines()) == 6  # every page it quotes was found and read
    assert headlines.current() == headlines.block()


def _cli_lines():
    """Every ``pinadapt …`` command in a shell block of the README and the docs' pages (a
    trailing comment and line continuations taken off), with where it is."""
    import shlex

    root = Path(__file__).resolve().parents[1]
    pages = [root / "README.md", *sorted((root / "docs").rglob("*.md"))]
    out = []
    for page in pages:
        if "_build" in page.parts:
            continue
        text = page.read_text()
        for block in re.finditer(r"^```(?:bash|console|sh)\n(.*?)^```", text, re.S | re.M):
            body = block.group(1).replace("\\\n", " ")
            for line in body.splitlines():
                line = line.strip().removeprefix("$ ")
                if not line.startswith("pinadapt "):
                    continue
                argv = shlex.split(line, comments=True)
                out.append(pytest.param(argv[1:], id=f"{page.name}:{' '.join(argv[1:3])}"))
    return out


@pytest.mark.parametrize("argv", _cli_lines())
def test_every_command_line_in_the_docs_is_one_the_cli_takes(argv):
    """The CLI's own parser takes every command the docs show (a renamed option or a value it
    refuses fails here, not in a reader's shell)."""
    from pinadapt.cli import build_parser

    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse refuses with exit status 2
        pytest.fail(f"the CLI refuses `pinadapt {' '.join(argv)}` (exit {exc.code})")


def test_the_command_lines_are_found():
    assert len(_cli_lines()) >= 20


def _title(path: Path) -> str:
    """A page's title: its first level-one heading (after a notebook's front matter)."""
    for line in path.read_text().splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return ""


def test_every_page_has_a_title_of_its_own():
    pages = [
        p
        for p in DOCS.rglob("*.md")
        if not p.relative_to(DOCS).as_posix().startswith(("_build/", "jupyter_execute/"))
        and p.name != "versions.md"  # a table the install page includes
    ]
    titles: dict[str, list[str]] = {}
    for p in pages:
        titles.setdefault(_title(p), []).append(p.relative_to(DOCS).as_posix())
    assert "" not in titles, titles.get("")
    same = {t: ps for t, ps in titles.items() if len(ps) > 1}
    assert not same, same


#: the pages a benchmark script writes, each with a provenance line naming its commit
BENCH_PAGES = sorted([*(DOCS / "benchmarks").glob("*.md"), *(DOCS / "bench").glob("*.md")])
PROVENANCE = re.compile(r"commit ([0-9a-f]{7,40})(\+dirty)?")


@pytest.mark.parametrize("page", BENCH_PAGES, ids=lambda p: str(p.relative_to(DOCS)))
def test_every_benchmark_page_comes_from_a_clean_commit(page):
    """A page measured on code that no commit holds (``+dirty``) cannot be reproduced: rerun
    its script on a clean tree."""
    found = PROVENANCE.findall(page.read_text())
    assert found, f"{page.name} names no commit it was measured on"
    assert not any(dirty for _, dirty in found), f"{page.name} was measured on a dirty tree"
    if not (ROOT / ".git").exists():  # a checkout without its history: nothing to look up
        return
    for rev, _ in set(found):  # and a commit of this history, not one that never landed
        known = subprocess.run(
            ["git", "merge-base", "--is-ancestor", rev, "HEAD"], cwd=ROOT, capture_output=True
        )
        assert known.returncode == 0, f"{page.name} names commit {rev}, not one of this history"


def test_the_clean_commit_check_catches_a_dirty_page():
    assert PROVENANCE.findall("on 2026-12-17; commit c683e6a+dirty. Do not")[0][1] == "+dirty"
    assert PROVENANCE.findall("commit 4054bc6. Do not")[0] == ("4054bc6", "")
