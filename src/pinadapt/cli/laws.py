"""``pinadapt list``: every law with its section of the paper."""

from __future__ import annotations

import argparse


def add(sub) -> None:
    p = sub.add_parser(
        "list",
        help="list every law with its section of the paper",
        description="List every law by the name make_controller and --law take, with its "
        "section of the paper and one line on what it does.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pinadapt.control.factory import list_laws

    laws = list_laws()
    width = max(len(n) for n, _, _ in laws)
    for name, section, summary in laws:
        print(f"{name:{width}s}  {section:13s} {summary}")
    return 0
