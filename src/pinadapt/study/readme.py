"""The table of claims from a study's ``claims.json``, and its block in a Markdown page.

``python benchmarks/bench_study.py`` writes the docs' page of the study with this table between
``<!-- claims:begin -->`` and ``<!-- claims:end -->``;

    python -m pinadapt.study.readme results/claims.json PAGE.md

rewrites that block of any page from a study run with ``pinadapt reproduce``; without a page
path it prints the table.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

BEGIN, END = "<!-- claims:begin -->", "<!-- claims:end -->"
_BOLD = {
    "holds": "**holds**",
    "holds in part": "**holds in part**",
    "does not hold": "**does not hold**",
    "not checked": "not checked",
}


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|")


def table(claims: list[dict], extension: list[dict] | None = None) -> str:
    """The README's table: each claim, its verdict, what decided it; and, where the study ran
    the extension, the verdict with the projected laws."""
    ext = {c["id"]: c["verdict"] for c in extension or []}
    head = "| claim of §6 | figures | verdict | detail |"
    rule = "|---|---|---|---|"
    if ext:
        head = "| claim of §6 | figures | verdict | with projection (beyond the paper) | detail |"
        rule = "|---|---|---|---|---|"
    lines = [head, rule]
    for c in claims:
        figs = ", ".join(str(f) for f in c["figures"])
        cells = [f"{c['statement']} ({c['section']})", figs, _BOLD[c["verdict"]]]
        if ext:
            cells.append(_BOLD[ext[c["id"]]] if c["id"] in ext else "—")
        cells.append(c.get("detail") or "")
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return "\n".join(lines)


def from_file(claims_json: str | Path) -> str:
    data = json.loads(Path(claims_json).read_text())
    return table(data["claims"], data.get("extension_claims"))


def rewrite(readme: str | Path, block: str, begin: str = BEGIN, end: str = END) -> bool:
    """Put ``block`` between the markers ``begin`` and ``end`` of ``readme`` (by default the
    claims table's); True if the file changed."""
    path = Path(readme)
    text = path.read_text()
    if begin not in text or end not in text:
        raise SystemExit(f"{path} has no {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    new = f"{head}{begin}\n{block}\n{end}{tail}"
    if new != text:
        path.write_text(new)
    return new != text


def current(readme: str | Path, begin: str = BEGIN, end: str = END) -> str:
    """The block now in ``readme`` between the markers (by default the claims table)."""
    text = Path(readme).read_text()
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print(__doc__)
        return 2
    block = from_file(args[0])
    if len(args) > 1:
        changed = rewrite(args[1], block)
        print(f"{args[1]}: {'updated' if changed else 'already up to date'}")
    else:
        print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
