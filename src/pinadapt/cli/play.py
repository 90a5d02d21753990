"""``pinadapt play``: a saved Result in meshcat, live or as one HTML file."""

from __future__ import annotations

import argparse
from pathlib import Path

from pinadapt.cli import options
from pinadapt.errors import PinadaptError


def add(sub) -> None:
    p = sub.add_parser(
        "play",
        help="play a saved Result in meshcat (live on localhost, or --html FILE)",
        description="Play a saved run: the arm as it moved, the desired motion as a translucent "
        "ghost, the end-effector paths, the payload from its pickup time.",
    )
    p.add_argument("dir", help="a folder written by Result.save / pinadapt simulate")
    p.add_argument("--html", metavar="FILE", help="write one self-contained HTML file instead")
    p.add_argument(
        "--speed",
        type=options.number("positive"),
        default=1.0,
        help="playback speed (1 = real time); default %(default)s",
    )
    p.add_argument(
        "--fps",
        type=options.number("positive"),
        default=30.0,
        help="frames per simulated second; default %(default)s",
    )
    p.add_argument(
        "--port",
        type=int,
        default=None,
        help="ZMQ port of the meshcat server to start (default: a free one)",
    )
    p.add_argument("--zmq-url", default=None, help="connect to a running meshcat server")
    p.add_argument("--no-wait", action="store_true", help="do not wait for a browser to connect")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pinadapt.results import Result
    from pinadapt.viz.playback import export_html, play

    Result.load(args.dir)  # a clear error for a folder without a readable Result
    if args.html:
        html = Path(args.html).expanduser()
        if html.is_dir():
            raise PinadaptError(
                f"--html {args.html!r} is a folder; give a file name, e.g. run.html"
            )
        if not html.parent.is_dir():
            raise PinadaptError(f"--html {args.html!r}: folder {str(html.parent)!r} does not exist")
        path = export_html(args.dir, args.html, fps=args.fps)
        print(f"wrote {path} (open it in any browser, offline)")
        return 0
    play(
        args.dir,
        speed=args.speed,
        fps=args.fps,
        port=args.port,
        zmq_url=args.zmq_url,
        wait=not args.no_wait,
    )
    return 0
