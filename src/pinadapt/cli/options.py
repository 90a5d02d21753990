"""What the commands share: the option types and parsers, the per-joint options, the output
folders, the executor of the batch commands, and the parser that ends every error alike."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from pathlib import Path

import numpy as np

from pinadapt.errors import PinadaptError


def number(kind: str):
    """An argparse type: a finite float, ``kind`` "positive" (> 0) or "nonnegative" (≥ 0)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if kind == "positive" and v <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        if kind == "nonnegative" and v < 0:
            raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
        return v

    return parse


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return v


def prepare_out(text: str, force: bool, what: str, outputs: tuple[str, ...] = ()) -> Path:
    """Check ``--out`` before any long work: not a file, writable, and not an earlier result
    unless ``--force`` (which then removes the earlier ``outputs``, never other files)."""
    import tempfile

    out = Path(text).expanduser()
    if out.exists() and not out.is_dir():
        raise PinadaptError(f"--out {text!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise PinadaptError(
                f"--out {text!r} already exists and is not empty (an earlier {what}?): "
                "pass --force to replace it, or choose another folder"
            )
        from pinadapt.results import remove_outputs

        remove_outputs(out, outputs)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise PinadaptError(f"--out {text!r} is not writable: {exc.strerror or exc}") from None
    return out


def fmt(a: np.ndarray) -> str:
    return np.array2string(np.asarray(a), precision=4, suppress_small=True, max_line_width=100)


def per_joint(args: argparse.Namespace, name: str):
    """A per-joint option: one value (every joint), one per joint (a list), or None."""
    a = getattr(args, name, None)
    if not a:
        return None
    return a[0] if len(a) == 1 else list(a)


def armature(args: argparse.Namespace):
    """--armature A (every joint) or A1 … An (one per joint), or None."""
    return per_joint(args, "armature")


def add_per_joint(p: argparse.ArgumentParser, flag: str, kind: str, metavar: str, help: str):
    p.add_argument(flag, nargs="+", type=number(kind), default=None, metavar=metavar, help=help)


def defaults_of(fn) -> dict:
    """A function's keyword defaults: the CLI shows and passes them, they live in one place."""
    import inspect

    return {k: v.default for k, v in inspect.signature(fn).parameters.items()}


def add_unknown(p: argparse.ArgumentParser, what: str = "unknown parameters") -> None:
    p.add_argument(
        "--unknown",
        nargs="+",
        metavar="LINK",
        default=None,
        help=f"the {what}: one or more link names (ten parameters each), or 'base' "
        "(default: the paper's theta on the paper's arm, else the end body's ten; on a tree "
        "that branches at its base, every chain's end body)",
    )


def unknown(args: argparse.Namespace) -> object:
    """--unknown as Parameters takes it: None, one name, or a list of names."""
    u = args.unknown
    return u if u is None or len(u) > 1 else u[0]


def add_armature(p: argparse.ArgumentParser) -> None:
    add_per_joint(
        p,
        "--armature",
        "nonnegative",
        "KG_M2",
        "the drives' rotor inertia reflected to the joints [kg m^2]: one value for every "
        "joint or one per joint (a URDF has none; default none)",
    )


def parse_gain(text: str) -> tuple[str, object]:
    import json

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    try:
        val = json.loads(value)
    except json.JSONDecodeError:
        val = value  # a word, e.g. switching=sat
    return name.strip(), val


def parse_payload(text: str):
    from pinadapt.model.robot import Payload

    parts = [float(x) for x in text.replace(" ", "").split(",") if x]
    if len(parts) not in (1, 4):
        raise argparse.ArgumentTypeError(
            f"--payload takes MASS or MASS,X,Y,Z (kg, m in the link frame), got {text!r}"
        )
    return Payload.point(parts[0], parts[1:4] if len(parts) == 4 else (0.0, 0.0, 0.0))


def prepare_out_sweep(text: str) -> Path:
    """A sweep folder may hold the same sweep (it resumes); it must be a writable folder."""
    out = Path(text).expanduser()
    if out.is_dir() and any(out.iterdir()) and not (out / "sweep.json").is_file():
        raise PinadaptError(
            f"--out {text!r} is a non-empty folder that holds no sweep (no sweep.json): choose "
            "another folder (a sweep folder is reused to resume its sweep)"
        )
    return prepare_out(text, True, "sweep")


def engine_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--engine",
        default="pinocchio",
        choices=["pinocchio", "mujoco"],
        help="what integrates the plant: Pinocchio (default) or MuJoCo on the same URDF "
        "(pip install '.[mujoco]' in pinadapt's folder)",
    )


class Parser(argparse.ArgumentParser):
    """Bad arguments end like every other error: ``pinadapt: error: ...``, exit 2."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        verb = self.prog.removeprefix("pinadapt").strip()
        where = f"{verb}: " if verb else ""
        self.exit(2, f"pinadapt: error: {where}{message}\n")


def executor_for(address: str | None):
    if address is None:
        return None, None
    try:
        from distributed import Client
    except ImportError:
        raise PinadaptError(
            "--scheduler needs Dask's distributed: pip install '.[dask]' in pinadapt's folder"
        ) from None
    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise PinadaptError(
            f"--scheduler {address!r} did not answer within 10 s ({type(exc).__name__}: {exc})"
        ) from None
    return client, client.get_executor()


@contextlib.contextmanager
def scheduler(address: str | None):
    """The executor of a Dask scheduler (closed afterwards), or None for a local pool."""
    client, executor = executor_for(address)
    try:
        yield executor
    finally:
        if client is not None:
            client.close()
