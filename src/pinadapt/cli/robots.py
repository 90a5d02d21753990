"""``pinadapt robots``: the robots known by name."""

from __future__ import annotations

import argparse

from pinadapt.model.loading import EXAMPLE_ROBOTS


def add(sub) -> None:
    p = sub.add_parser(
        "robots",
        help="list the robots known by name",
        description="List the robots --robot takes by name (the paper's arm and the arms of "
        "example-robot-data), with their joints and end body; any other arm by its URDF path.",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(f"{'two-link':28s} the paper's two-link arm of section 6 (shipped in robots/)")
    for name, entry in EXAMPLE_ROBOTS.items():
        print(f"{name:28s} {entry.description} (example-robot-data)")
    print("or any path to a .urdf file")
    return 0
