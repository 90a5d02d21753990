"""The README's headline results, taken from the pages the benchmark scripts wrote.

Each headline quotes its page's numbers and links the page with the commit and the date it
measured; nothing here is typed. Every benchmark script refreshes the block when it writes its
page (``_report.write_page``), and a test checks that the README's block is the one these pages
give. By hand:

Run: python benchmarks/headlines.py
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

from pinadapt.arm.runner import STOP_CAUSES
from pinadapt.study import readme as readme_block

ROOT = Path(__file__).resolve().parents[1]
PAGES = ROOT / "docs" / "benchmarks"
README = ROOT / "README.md"
BEGIN, END = "<!-- headlines:begin -->", "<!-- headlines:end -->"
_STAMP = re.compile(r"on (\d{4}-\d\d-\d\d) \d\d:\d\d UTC; [^;]*; commit ([0-9a-f]+(?:\+dirty)?)\.")


def _page(name: str) -> str:
    return (PAGES / name).read_text()


def _source(name: str) -> str:
    """The link to a page, with the commit and the date its script measured."""
    m = _STAMP.search(_page(name))
    when = f", commit {m.group(2)}, {m.group(1)}" if m else ""
    return f"([{name[:-3]}](docs/benchmarks/{name}){when})"


def _table(name: str, after: str = "") -> list[dict[str, str]]:
    """The first Markdown table of a page (after the line ``after``), as rows of dicts."""
    text = _page(name)
    if after:
        text = text.split(after, 1)[1]
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    rows, header = [], None
    for ln in lines:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if header is None:
            header = cells
        elif set(ln) <= set("|-: "):
            continue
        elif len(cells) == len(header):
            rows.append(dict(zip(header, cells, strict=True)))
        else:
            break  # the next table
    return rows


def headlines() -> list[str]:
    out = []
    m = re.search(
        r"Of the paper's (\d+) claims, (\d+) hold here, (\d+) hold in part, (\d+) do not",
        _page("study.md"),
    )
    if m:
        out.append(
            f"- **The paper's claims**: of the {m.group(1)} claims of §6, {m.group(2)} hold, "
            f"{m.group(3)} hold in part and {m.group(4)} do not, judged on matched runs "
            + _source("study.md")
            + "."
        )
    rows = _table("engines.md")
    smooth = [r for r in rows if "combined" not in r["run"]]
    if smooth:
        gap = max(float(r["max Δq [rad]"]) for r in smooth)
        ratios = [float(r["MuJoCo / Pinocchio"]) for r in rows]
        out.append(
            f"- **Two engines**: a smooth law's run on MuJoCo follows the same run on Pinocchio "
            f"to {gap:.0e} rad; a MuJoCo run takes {min(ratios):.2f}–{max(ratios):.2f}× as long "
            + _source("engines.md")
            + "."
        )
    rows = _table("recommendations.md")
    if rows:
        recs = "; ".join(f"{r['arm']}: {r['recommended']}" for r in rows)
        out.append(
            "- **Which law the bench recommends** (every law in every realistic scenario, the "
            f"drives' limits enforced): {recs} " + _source("recommendations.md") + "."
        )
    rows = [
        r
        for r in _table("realtime.md")
        if r["law"] == "direct" and r["rule"] == "gradient" and r["scenario"] == "pickup"
    ]
    if rows:
        steps = ", ".join(f"{r['robot']} {r['median µs']} µs (slowest {r['max µs']})" for r in rows)
        out.append(
            f"- **The real-time step**: the direct law's median step {steps}; every law and rule, "
            "with its worst cases and the projection's budget misses "
            + _source("realtime.md")
            + "."
        )
    rows = _table("identification.md")
    if rows:
        ident = ", ".join(
            f"{r['arm']} {r['ratio']} in {r['identify [s]']} s" for r in rows if "ratio" in r
        )
        out.append(
            "- **Identification from a log**: the identified model's held-out rigid-body error "
            f"as a share of the URDF's, and the time to identify it: {ident} "
            + _source("identification.md")
            + "."
        )
    arm = ROOT / "docs" / "benchmarks" / "arm.md"
    m = (
        re.search(r"Meeting every criterion in every run, [^:]*: ([^.]*)\.", arm.read_text())
        if (arm.is_file())
        else None
    )
    rows = _table("arm.md") if m else []
    if rows:
        pd = [float(r["lost [%]"]) for r in rows if r["law"] == "`pd`"]
        reflexes = sorted(  # the runner's own stops are not the arm's reflexes
            {
                r["law"]
                for r in rows
                if r["status"] != "ok"
                and r["status"] not in STOP_CAUSES
                and not r["status"].startswith("signal_")
            }
        )
        out.append(
            "- **On the arm** (every law on franka-sim through pylibfranka, the FCI's reflexes "
            f"enforced, an unknown 2 kg load, {len(pd)} runs of each): meeting every criterion "
            f"in every run {m.group(1)}; "
            + (f"the PD runs lost {_span(pd)} % of the cycles; " if pd else "")
            + ("no run met a reflex " if not reflexes else f"reflexes: {', '.join(reflexes)} ")
            + _source("arm.md")
            + "."
        )
    return out


def _span(values: list[float]) -> str:
    """``a–b`` to two decimals, or ``a`` alone when both round alike."""
    lo, hi = f"{min(values):.2f}", f"{max(values):.2f}"
    return lo if lo == hi else f"{lo}–{hi}"


def block() -> str:
    """The headlines as Markdown bullets wrapped at 100 columns."""
    wrap = textwrap.TextWrapper(width=100, subsequent_indent="  ", break_on_hyphens=False)
    return "\n".join(wrap.fill(h) for h in headlines())


def current(readme: Path = README) -> str:
    """The headlines now in the README."""
    return readme_block.current(readme, BEGIN, END)


def refresh(readme: Path = README) -> bool:
    """Rewrite the README's block from the pages; True if it changed."""
    return readme_block.rewrite(readme, block(), BEGIN, END)


if __name__ == "__main__":
    print("README.md: " + ("updated" if refresh() else "already up to date"))
