"""One exception family. Each is also a built-in, so ``except ValueError`` keeps working."""

from __future__ import annotations


class PinadaptError(Exception):
    """Base class of every error pinadapt raises on purpose."""


class ShapeError(PinadaptError, ValueError):
    """An array has the wrong shape for the robot or the law."""


class NonFiniteError(PinadaptError, ValueError):
    """An input contains NaN or infinity."""


class RobotLoadError(PinadaptError, ValueError):
    """A URDF could not be found or parsed, or describes a robot pinadapt cannot control."""


class UnknownNameError(PinadaptError, KeyError):
    """A robot, body, joint, parameter column or law name is not known.

    The message lists the names that are known.
    """

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class GainError(PinadaptError, ValueError):
    """A gain is not of the kind the paper requires (e.g. not symmetric positive definite)."""


class ParameterError(PinadaptError, ValueError):
    """An invalid choice of unknown parameters or an invalid payload."""


def known_names_message(kind: str, name: object, known: list[str] | tuple[str, ...]) -> str:
    """The one message format for every unknown-name error."""
    shown = ", ".join(repr(k) for k in known)
    return f"unknown {kind} {name!r}; known {_plural(kind)}: {shown}"


def _plural(noun: str) -> str:
    """'body' -> 'bodies', 'law' -> 'laws' (the last word of ``noun``)."""
    if noun.endswith("y") and noun[-2:-1] not in ("a", "e", "i", "o", "u"):
        return noun[:-1] + "ies"
    return noun + "s"


class ControllerError(PinadaptError, RuntimeError):
    """A law cannot go on: a non-finite torque, or an estimated inertia that is not positive
    definite where the law needs its inverse (indirect law, Theorem 3)."""


class ResultError(PinadaptError, FileNotFoundError):
    """A folder holds no readable Result: a file missing, truncated, damaged or inconsistent.
    The message names the file and what is wrong."""


class AssumptionWarning(UserWarning):
    """A default was derived from an assumption the user may want to replace (e.g. the payload
    allowance of an arm pinadapt does not know); the message says which and how."""


class BoundWarning(UserWarning):
    """An estimate sat at one of its bounds for most of a run: the bound may exclude the truth
    (a default bound guessed from a payload allowance, say). The message names the parameter,
    the bound and the share of the run."""


#: the share of a run's steps at a bound from which simulate, the CLI and the bench warn
RIDING_SHARE = 0.5


def riding_message(diagnostics: dict, share: float = RIDING_SHARE) -> str | None:
    """One sentence naming every bound an estimate sat at for more than ``share`` of the steps
    (from a controller's :meth:`~pinadapt.Controller.diagnostics`), or None."""
    held = [h for h in (diagnostics or {}).get("held", []) if h["fraction"] > share]
    if not held:
        return None
    parts = [
        f"{h['parameter']} at {h['bound']} = {h['value']:.6g} in {100 * h['fraction']:.0f} % "
        "of the steps"
        for h in held
    ]
    return (
        "the estimate rode a bound for most of the run: " + "; ".join(parts) + ". A bound "
        "that the truth lies beyond holds the estimate there; give theta_min/theta_max "
        "(or payload_max with payload_radius, which set the box) that contain the real values"
    )


class LogError(PinadaptError, ValueError):
    """A joint log cannot be read or used: a file that is not a log, a joint it lacks, time
    that goes back, a gap. The message names the file, the joint or the time."""


class ArmError(PinadaptError, RuntimeError):
    """A run on an arm stopped before its end, or an arm refused: the message says why.
    ``cause`` names it (``arm_error`` for the arm's own error, ``connection_lost``,
    ``step_error``, ``non_finite_torque``, ``overruns``, ``velocity_guard``,
    ``stale_reference``, ``signal_SIGINT`` / ``signal_SIGTERM`` …), ``reflex`` the arm's
    error names as it reported them (empty when the arm reported none), and ``result`` the run
    up to the stop (a :class:`~pinadapt.results.Result`, saved where the run was to be saved;
    None when the run had not started)."""

    def __init__(self, message: str, *, cause: str = "", reflex: str = "", result=None) -> None:
        super().__init__(message)
        self.cause = cause
        self.reflex = reflex
        self.result = result
