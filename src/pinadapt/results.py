"""The outcome of one simulation, its metrics, and save/load as npz + JSON.

A saved Result is a folder with ``arrays.npz`` (every time series, NumPy's format) and
``result.json`` (status, options that made the run, metrics, names): readable without pinadapt::

    import json, numpy as np
    arrays = np.load("run/arrays.npz"); meta = json.load(open("run/result.json"))
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import PinadaptError

__all__ = ["Result", "compute_metrics"]

_ARRAYS = ("t", "q", "dq", "q_d", "dq_d", "ddq_d", "e", "tau", "tau_joint", "tau_dist")
FORMAT = "pinadapt-result/1"


class ResultError(PinadaptError, FileNotFoundError):
    """A folder holds no (readable) Result."""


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
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    theta_true: np.ndarray | None = None
    status: str = "ok"
    message: str = ""
    options: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    wall_time: float = 0.0
    names: dict = field(default_factory=dict)
    #: the controller's final estimate per unknown body (``Controller.estimate()`` as dicts:
    #: estimate, nominal and payload, each with mass, com, inertia_com, consistency), or None
    estimate: dict | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def law(self) -> str:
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
            "status": self.status,
            "message": self.message,
            "options": self.options,
            "metrics": _jsonable(self.metrics),
            "wall_time": self.wall_time,
            "names": self.names,
            "signals": sorted(self.signals),
            "estimate": _jsonable(self.estimate),
        }
        (folder / "result.json").write_text(json.dumps(meta, indent=2, allow_nan=True))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> Result:
        folder = Path(folder)
        meta_path, arr_path = folder / "result.json", folder / "arrays.npz"
        if not meta_path.is_file() or not arr_path.is_file():
            raise ResultError(
                f"no pinadapt Result in {str(folder)!r}: expected result.json and arrays.npz"
            )
        meta = json.loads(meta_path.read_text())
        if meta.get("format") != FORMAT:
            raise ResultError(f"{meta_path} is not a {FORMAT} file (format {meta.get('format')!r})")
        with np.load(arr_path) as z:
            arrays = {k: z[k] for k in z.files}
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
        )

    def summary(self) -> str:
        m = self.metrics
        return (
            f"{self.options.get('label') or self.law}: {self.status}, "
            f"rms error {m.get('rms_error', math.nan):.4g} rad, max {m.get('max_error', math.nan):.4g} rad, "
            f"chattering {m.get('chattering', math.nan):.4g} N·m/s"
        )


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def compute_metrics(r: Result, payload_time: float | None = None, settle_tol: float = 0.02) -> dict:
    """Metrics of a run. Errors in rad over all joints (RMS of every element), torques in N·m.

    - ``rms_error``, ``max_error``: whole run;
    - ``rms_after_payload``, ``max_after_payload``: from the payload pickup on;
    - ``rms_steady``: the last 20 % of the run;
    - ``settling_time``: first time after which max |q̃| stays below ``settle_tol`` rad;
    - ``effort_rms`` (RMS of τ) and ``effort_peak`` (max |τ|);
    - ``chattering``: total variation of τ per second, Σ_k ‖τ(k+1) − τ(k)‖₁ / duration;
    - ``param_error``: ‖Θ̂ − Θ‖ / ‖Θ‖ at the end, when the law has Θ̂ and Θ is known.
    """
    t, e, tau = r.t, r.e, r.tau
    if t.size == 0:
        return {"samples": 0}
    out: dict = {"samples": int(t.size), "duration": float(t[-1] - t[0]) if t.size > 1 else 0.0}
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
