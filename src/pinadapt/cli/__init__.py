"""The ``pinadapt`` command line: one module per command (``add`` puts its parser on the
command line, ``run`` runs it), the option parsers they share in :mod:`.options`."""

from __future__ import annotations

import argparse
import os
import sys

from pinadapt.cli import (
    bench,
    excite,
    identify,
    info,
    laws,
    options,
    play,
    reproduce,
    robots,
    run,
    simulate,
    sweep,
)
from pinadapt.errors import PinadaptError

COMMANDS = (info, simulate, run, reproduce, play, sweep, bench, excite, identify, laws, robots)


def build_parser() -> argparse.ArgumentParser:
    parser = options.Parser(
        prog="pinadapt",
        description="Adaptive and robust adaptive control of robot manipulators on Pinocchio.",
    )
    from pinadapt import __version__

    parser.add_argument("--version", action="version", version=f"pinadapt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    for command in COMMANDS:
        command.add(sub)
    return parser


def _one_line(message, category, filename, lineno, line=None) -> str:
    """A warning as the command line prints it: its class and its text, one line, no source."""
    return f"pinadapt: {category.__name__}: {message}\n"


def main(argv: list[str] | None = None) -> int:
    import warnings

    warnings.formatwarning = _one_line
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args))
    except PinadaptError as exc:
        print(f"pinadapt: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pinadapt: interrupted", file=sys.stderr)
        return 130
    except (OSError, MemoryError) as exc:  # the file system or the machine, not the input
        print(f"pinadapt: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: say so in one line (PINADAPT_TRACEBACK=1 shows it)
        if os.environ.get("PINADAPT_TRACEBACK"):
            raise
        print(
            f"pinadapt: error: internal error ({type(exc).__name__}: {exc}); this is a bug, "
            "please report it with the command (PINADAPT_TRACEBACK=1 prints the traceback)",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
