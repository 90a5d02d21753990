"""Writes a benchmark's Markdown page into the docs: its table, with the date, the machine's
CPU and the commit it measured, so that a number in the docs is always a rerun, never an edit."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path


def machine() -> str:
    """The CPU model and the number of cores (from /proc/cpuinfo where there is one)."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


#: the arm's default law, which benchmarks/bench_arm.py writes (as the benchmarks write their pages)
CHOICE = "src/pinadapt/control/arm_choice.json"


def commit() -> str:
    """The commit measured (with ``+dirty`` when the code it measured had changes: src/ and
    benchmarks/ beside :data:`CHOICE`, which a benchmark writes, and pyproject.toml)."""
    top = Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=top, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            [
                "git",
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                "src",
                "benchmarks",
                "pyproject.toml",
                f":!{CHOICE}",
            ],
            cwd=top,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except OSError:
        return "unknown"
    return (rev or "unknown") + ("+dirty" if dirty else "")


def provenance(command: str) -> str:
    """The line under a page's title: the script, the date, the machine and the commit."""
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return (
        f"*Written by `{command}` on {stamp}; {machine()}; commit {commit()}. "
        "Do not edit by hand: rerun the script.*"
    )


def table(header: list[str], rows: list[list[str]]) -> str:
    bad = [r for r in rows if len(r) != len(header)]
    if bad:  # a page whose rows do not fit its header reads wrong: refuse to write it
        raise ValueError(f"a row has {len(bad[0])} cells, the header {len(header)}: {bad[0]}")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def write_page(
    path: Path,
    title: str,
    intro: str,
    header: list[str],
    rows: list[list[str]],
    after: list[str] = (),  # type: ignore[assignment]
    *,
    command: str,
) -> None:
    """Write ``path``: a title, the provenance line, ``intro``, the table and ``after``."""
    text = [
        f"# {title}",
        "",
        provenance(command),
        "",
        intro,
        "",
        table(header, rows),
        "",
        *after,
        "",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(text))
    import headlines  # the README's headlines quote the pages: refreshed with each

    headlines.refresh()
