"""The outcome of one simulation, its metrics, and save/load as npz + JSON.

A saved Result is a folder with ``arrays.npz`` (every time series, NumPy's format) and
``result.json`` (status, options that made the run, metrics, names): readable without pinadapt::

    import json, numpy as np
    arrays = np.load("run/arrays.npz"); meta = json.load(open("run/result.json"))
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt.errors import ResultError, UnknownNameError

__all__ = [
    "ARM_METRICS",
    "METRICS",
    "Metrics",
    "Result",
    "ResultError",
    "compute_metrics",
    "jsonable",
    "remove_outputs",
]

#: rad: the band of the ``settling_time`` metric
SETTLE_TOL = 0.02

#: Every key a Result's ``metrics`` can hold, with its unit and meaning. Errors are of
#: q̃ = q ⊖ q_d in rad, over every joint (the RMS of every element); torques in N·m (N for a
#: prismatic joint), as the law commanded them.
METRICS: dict[str, str] = {
    "samples": "number of samples of the run",
    "duration": "s: t at the last sample minus t at the first",
    "rms_error": "rad: RMS of q̃ over the whole run",
    "max_error": "rad: largest |q̃| of any joint over the whole run",
    "rms_error_joint": "rad: list, the RMS of q̃ of each joint over the whole run",
    "payload_time": "s: the time of the first payload event (runs with one)",
    "rms_after_payload": "rad: RMS of q̃ from the first payload event on (runs with one)",
    "max_after_payload": "rad: largest |q̃| from the first payload event on (runs with one)",
    "rms_steady": "rad: RMS of q̃ over the last 20 % of the run",
    "settling_time": (
        f"s: the first time after which max |q̃| stays below {SETTLE_TOL:g} rad (NaN: never settles)"
    ),
    "effort_rms": "N·m: RMS of the commanded τ",
    "effort_peak": "N·m: largest |τ| commanded",
    "effort_demand_ratio": (
        "the largest |τ_j| / limit_j the law commanded before the drives clipped it "
        "(runs whose scenario saturates)"
    ),
    "saturated_share": (
        "the share of samples in which the drives clipped some joint "
        "(runs whose scenario saturates)"
    ),
    "chattering": "N·m/s: total variation of τ per second, Σ_k ‖τ(k+1) − τ(k)‖₁ / duration",
    "param_error": ("‖Θ̂ − Θ‖ / ‖Θ‖ at the last sample (laws with Θ̂, when the true Θ is known)"),
    # a run on an arm (pinadapt.arm.run): ARM_METRICS
    "cycles": "arm runs: the cycles the runner answered",
    "lost_cycles": (
        "arm runs: the arm's cycles the runner did not answer (its clock skipped them); in a "
        "simulation with an arm's loop (the arm effect), the commands the arm did not get"
    ),
    "command_success_rate": (
        "arm runs: the mean, after the start-up ramp, of the share of commands the arm reports "
        "it received in time (libfranka's control_command_success_rate)"
    ),
    "step_median": "s, arm runs: the median cycle compute, from the state read to the command sent",
    "step_p999": "s, arm runs: the 99.9th percentile of the cycle compute",
    "step_max": "s, arm runs: the longest cycle compute",
    "first_step": "s, arm runs: the first cycle's compute",
    "warm_up_step": "s, arm runs: the slowest of the controller's last warm-up steps",
    "overruns": "arm runs: the cycles whose compute took longer than the runner's budget",
    "clipped_share": "arm runs: the share of cycles whose command was clipped at the effort limits",
    "rate_limited_share": (
        "arm runs (and simulations with an arm's loop): the share of cycles whose command's "
        "change was cut at the torque-rate limit"
    ),
}


class Metrics(dict):
    """A run's metrics: a dict of the keys of :data:`METRICS` that apply to the run.

    ``metrics[key]`` with a key the run does not have raises :class:`~pinadapt.errors.UnknownNameError` naming
    the keys it has (and, for a key no run has, every key of :data:`METRICS`); ``get`` returns
    None as for any dict.
    """

    def __missing__(self, key):
        if key in METRICS:
            raise UnknownNameError(
                f"this run has no metric {key!r} ({METRICS[key]}); it has {sorted(self)}"
            )
        raise UnknownNameError(
            f"unknown metric {key!r}; a run's metrics are {sorted(METRICS)} "
            f"(this run has {sorted(self)})"
        )


_ARRAYS = ("t", "q", "dq", "q_d", "dq_d", "ddq_d", "e", "tau", "tau_joint", "tau_dist")
FORMAT = "pinadapt-result/1"


@dataclass
class Result:
    """Time series of a run (rows are samples), the options that made it, and its metrics.

    ``e`` is q̃ = q ⊖ q_d; ``tau`` the controller's torque, ``tau_joint`` the torque that reached
    the joints (after the actuator of (84)), ``tau_dist`` the disturbance τ_d of (83).
    ``signals`` holds the law's signals (``theta_hat``, ``theta_s``, ``s`` …) per sample and
    ``theta_true`` the plant's true Θ per sample (it changes at a payload pickup).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_d: np.ndarray
    dq_d: np.ndarray
    ddq_d: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    tau_joint: np.ndarray
    tau_dist: np.ndarray
    #: the law's signals, one row per sample: ``theta_hat`` (Θ̂), ``theta_s``, ``theta_v``,
    #: ``s``, ``e_fa`` … as the law's ``signals()`` names them, and ``V`` of (5) with the
    #: plant's true inertia
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    #: the plant's true Θ of the controller's unknowns at every sample (it changes at a payload
    #: pickup), or None when the controller has no unknowns
    theta_true: np.ndarray | None = None
    #: ``"ok"``, ``"diverged"`` (the state or torque left any bound) or ``"failed"`` (the
    #: controller raised); a run that stops keeps every sample up to there
    status: str = "ok"
    #: why a run stopped, empty when it ran to the end
    message: str = ""
    #: everything that made the run: the controller's law and options, the scenario, the
    #: reference, T, dt, the engine, the seed (enough to run it again)
    options: dict = field(default_factory=dict)
    #: the run's metrics, keys of :data:`METRICS` (:class:`Metrics`)
    metrics: dict = field(default_factory=dict)
    #: seconds the simulation took
    wall_time: float = 0.0
    #: ``joints`` (names), ``joint_nq`` (configuration size of each joint) and ``parameters``
    #: (the names of Θ's columns)
    names: dict = field(default_factory=dict)
    #: the controller's final estimate per unknown body (``Controller.estimate()`` as dicts:
    #: estimate, nominal and payload, each with mass, com, inertia_com, consistency), or None
    estimate: dict | None = None
    #: what the controller reported of its run (``Controller.diagnostics()``: steps, the
    #: slowest step, the projections and how they were solved, budget misses, bounds held)
    diagnostics: dict | None = None

    def __setattr__(self, name, value) -> None:
        if name == "metrics" and not isinstance(value, Metrics):
            value = Metrics(value)
        super().__setattr__(name, value)

    @property
    def ok(self) -> bool:
        """True when the run ran to its end (``status == "ok"``)."""
        return self.status == "ok"

    @property
    def law(self) -> str:
        """The name of the law that ran (``"?"`` when the options do not say)."""
        return self.options.get("controller", {}).get("law", "?")

    # ------------------------------------------------------------------ persistence
    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        for k, v in self.signals.items():
            arrays[f"signal.{k}"] = v
        if self.theta_true is not None:
            arrays["theta_true"] = self.theta_true
        np.savez(folder / "arrays.npz", **arrays)
        meta = {
            "format": FORMAT,
            "samples": int(self.t.size),
            # where the run itself had NaN/inf: load() refuses arrays that differ from this
            "nonfinite": {k: int(np.size(v) - np.isfinite(v).sum()) for k, v in arrays.items()},
            "status": self.status,
            "message": self.message,
            "options": self.options,
            "metrics": jsonable(self.metrics),
            "wall_time": self.wall_time,
            "names": self.names,
            "signals": sorted(self.signals),
            "estimate": jsonable(self.estimate),
            "diagnostics": jsonable(self.diagnostics),
        }
        (folder / "result.json").write_text(json.dumps(meta, indent=2, allow_nan=True))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> Result:
        """Read a saved Result, checking it: a broken, truncated or inconsistent folder raises
        :class:`~pinadapt.errors.ResultError` naming the file and what is wrong."""
        folder = Path(folder)
        meta_path, arr_path = folder / "result.json", folder / "arrays.npz"
        if not meta_path.is_file() or not arr_path.is_file():
            raise ResultError(
                f"no pinadapt Result in {str(folder)!r}: expected result.json and arrays.npz"
            )
        try:
            meta = json.loads(meta_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ResultError(f"{meta_path} is not valid JSON: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise ResultError(f"{meta_path} is not a {FORMAT} file (format {got!r})")
        missing = [
            k for k in ("status", "message", "options", "metrics", "wall_time") if k not in meta
        ]
        if missing:
            raise ResultError(f"{meta_path} lacks the entries {missing}")
        try:
            with np.load(arr_path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (zipfile.BadZipFile, EOFError, ValueError, OSError, KeyError) as exc:
            raise ResultError(
                f"{arr_path} cannot be read ({type(exc).__name__}: {exc}): truncated or damaged"
            ) from None
        _check_arrays(arrays, meta, arr_path)
        signals = {k[len("signal.") :]: v for k, v in arrays.items() if k.startswith("signal.")}
        return cls(
            **{k: arrays[k] for k in _ARRAYS},
            signals=signals,
            theta_true=arrays.get("theta_true"),
            status=meta["status"],
            message=meta["message"],
            options=meta["options"],
            metrics=meta["metrics"],
            wall_time=meta["wall_time"],
            names=meta.get("names", {}),
            estimate=meta.get("estimate"),
            diagnostics=meta.get("diagnostics"),
        )

    def summary(self) -> str:
        m = self.metrics
        return (
            f"{self.options.get('label') or self.law}: {self.status}, "
            f"rms error {m.get('rms_error', math.nan):.4g} rad, max {m.get('max_error', math.nan):.4g} rad, "
            f"chattering {m.get('chattering', math.nan):.4g} N·m/s"
        )


def _check_arrays(arrays: dict[str, np.ndarray], meta: dict, path: Path) -> None:
    """Every series present, one row per sample, vectors of one width, and NaN/inf only where
    the saved run had them."""
    missing = [k for k in _ARRAYS if k not in arrays]
    if missing:
        raise ResultError(f"{path} lacks the arrays {missing}")
    t = arrays["t"]
    if t.ndim != 1:
        raise ResultError(f"{path}: t has shape {t.shape}, expected one dimension")
    n = t.size
    if "samples" in meta and meta["samples"] != n:
        raise ResultError(f"{path}: t has {n} samples, result.json says {meta['samples']}")
    for k, v in arrays.items():
        if v.ndim == 0 or v.shape[0] != n:
            raise ResultError(
                f"{path}: {k} has shape {v.shape}, expected {n} rows (one per sample of t)"
            )
    for group in (("q", "q_d"), ("dq", "dq_d", "ddq_d", "e", "tau", "tau_joint", "tau_dist")):
        widths = {k: arrays[k].shape[1:] for k in group}
        if len(set(widths.values())) > 1:
            raise ResultError(f"{path}: inconsistent widths {widths}")
    recorded = meta.get("nonfinite")
    for k, v in arrays.items():
        bad = int(np.size(v) - np.isfinite(v).sum())
        expected = (recorded or {}).get(
            k, 0 if recorded is not None or meta["status"] == "ok" else bad
        )
        if bad != expected:
            raise ResultError(
                f"{path}: {k} has {bad} NaN/inf values where the saved run had {expected}"
            )


def jsonable(v: Any) -> Any:
    """``v`` with NumPy arrays and scalars made lists and numbers, tuples lists, and mapping
    keys strings: what ``json.dumps`` takes (a Result's metrics, a sweep's options)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): jsonable(x) for k, x in v.items()}
    return v


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def compute_metrics(
    r: Result, payload_time: float | None = None, settle_tol: float = SETTLE_TOL
) -> dict:
    """The metrics of a run, as :class:`Metrics`: every key of :data:`METRICS` that applies
    to it, except the two of a saturating scenario, which :func:`pinadapt.sim.simulate` adds.

    ``payload_time`` starts the ``*_after_payload`` window; ``settle_tol`` (rad) is the band of
    ``settling_time``.
    """
    t, e, tau = r.t, r.e, r.tau
    if t.size == 0:
        return Metrics(samples=0)
    out = Metrics()
    out |= {"samples": int(t.size), "duration": float(t[-1] - t[0]) if t.size > 1 else 0.0}
    out["rms_error"] = _rms(e)
    out["max_error"] = float(np.abs(e).max())
    out["rms_error_joint"] = np.sqrt(np.mean(e**2, axis=0)).tolist()
    if payload_time is not None:
        w = t >= payload_time
        out["payload_time"] = payload_time
        out["rms_after_payload"] = _rms(e[w])
        out["max_after_payload"] = float(np.abs(e[w]).max()) if w.any() else math.nan
    w = t >= t[0] + 0.8 * (t[-1] - t[0])
    out["rms_steady"] = _rms(e[w])
    big = np.flatnonzero(np.abs(e).max(axis=1) >= settle_tol)
    if big.size == 0:
        out["settling_time"] = float(t[0])
    elif big[-1] + 1 < t.size:
        out["settling_time"] = float(t[big[-1] + 1])
    else:
        out["settling_time"] = math.nan  # never settles within the run
    out["effort_rms"] = _rms(tau)
    out["effort_peak"] = float(np.abs(tau).max())
    dur = max(out["duration"], 1e-12)
    out["chattering"] = float(np.abs(np.diff(tau, axis=0)).sum() / dur) if t.size > 1 else 0.0
    th = r.signals.get("theta_hat")
    if th is not None and r.theta_true is not None and th.shape == r.theta_true.shape and th.size:
        truth = r.theta_true[-1]
        out["param_error"] = float(
            np.linalg.norm(th[-1] - truth) / max(np.linalg.norm(truth), 1e-300)
        )
    return out


def windowed(r: Result, start: float, end: float) -> dict:
    """RMS and max error, and chattering, over [start, end) s."""
    w = (r.t >= start) & (r.t < end)
    if not w.any():
        return {"rms_error": math.nan, "max_error": math.nan, "chattering": math.nan}
    tau = r.tau[w]
    dur = max(float(r.t[w][-1] - r.t[w][0]), 1e-12)
    return {
        "rms_error": _rms(r.e[w]),
        "max_error": float(np.abs(r.e[w]).max()),
        "chattering": float(np.abs(np.diff(tau, axis=0)).sum() / dur) if tau.shape[0] > 1 else 0.0,
    }


def remove_outputs(folder: Path, names) -> None:
    """Delete the named files and folders of an earlier output in ``folder`` (only those)."""
    import shutil

    for name in names:
        p = Path(folder) / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


#: the metrics only a run on an arm has (:func:`pinadapt.arm.run`)
ARM_METRICS = frozenset(k for k, v in METRICS.items() if v.startswith(("arm runs", "s, arm runs")))
