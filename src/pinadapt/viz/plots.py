"""Figures from Results (matplotlib, no display needed): paper-style panels and per-run plots."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pinadapt.results import Result

__all__ = ["plot_figure", "plot_run", "plot_sweep"]


def _save(fig, path: str | Path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _every(r: Result, every: int) -> slice:
    return slice(None, None, max(1, every))


def _blowup_limits(r: Result, values: np.ndarray) -> tuple[float, float] | None:
    """For a diverged run: y-limits from the part before the blow-up (the samples up to the
    last 5 % of the run, at least 0.1 s before it ended), so the reader sees what happened
    before it; None for a finished run."""
    if r.status == "ok" or values.size == 0 or r.t.size < 4:
        return None
    t_end = float(r.t[-1])
    keep = r.t <= min(t_end - 0.1, r.t[0] + 0.95 * (t_end - r.t[0]))
    if keep.sum() < 2:
        return None
    v = values[keep]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    lo, hi = float(v.min()), float(v.max())
    pad = 0.15 * (hi - lo) + 1e-9
    return lo - pad, hi + pad


def _mark_blowup(ax, r: Result, values: np.ndarray) -> None:
    lim = _blowup_limits(r, values)
    if lim is None:
        return
    ax.set_ylim(*lim)
    ax.axvline(float(r.t[-1]), color="r", ls=":", lw=1.0)
    ax.annotate(
        f"{r.status} at {r.t[-1]:.2f} s (scaled to before)",
        xy=(float(r.t[-1]), lim[1]),
        xytext=(-4, -10),
        textcoords="offset points",
        ha="right",
        fontsize=7,
        color="r",
    )


def plot_figure(
    results: Sequence[Result], labels: Sequence[str], title: str, path: str | Path, every: int = 10
) -> Path:
    """The paper's panel layout: one row per variant, tracking errors (left) and control inputs
    (right) for each joint, every ``every``-th sample as in §6."""
    n = len(results)
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.4 * n + 0.8), squeeze=False, sharex=True)
    for row, (r, lab) in enumerate(zip(results, labels, strict=True)):
        sl = _every(r, every)
        ax_e, ax_u = axes[row]
        for j in range(r.e.shape[1]):
            ax_e.plot(r.t[sl], r.e[sl, j], lw=0.9, label=f"q̃{j + 1}")
            ax_u.plot(r.t[sl], r.tau[sl, j], lw=0.7, label=f"τ{j + 1}")
        status = "" if r.status == "ok" else f"  [{r.status} at t = {r.t[-1]:.2f} s]"
        ax_e.set_ylabel(f"{lab}\nerror [rad]", fontsize=8)
        ax_u.set_ylabel("input [N·m]", fontsize=8)
        ax_e.set_title(f"{lab}: tracking errors{status}", fontsize=9)
        ax_u.set_title(f"{lab}: control inputs", fontsize=9)
        for ax in (ax_e, ax_u):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
        lim = np.percentile(np.abs(r.tau), 99.5) if r.tau.size else 1.0
        ax_u.set_ylim(-1.2 * lim - 1e-9, 1.2 * lim + 1e-9)
        _mark_blowup(ax_e, r, r.e)
        _mark_blowup(ax_u, r, r.tau)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _save(fig, path, 110)


def plot_run(r: Result, path: str | Path, every: int = 5) -> Path:
    """One run: joint errors, torques, Θ̂ against the true Θ, and the adaptive gains Θ_s."""
    sl = _every(r, every)
    panels = ["errors", "torques"]
    th = r.signals.get("theta_hat")
    if th is not None and th.size:
        panels.append("theta")
    ts = r.signals.get("theta_s")
    if ts is not None and ts.size:
        panels.append("theta_s")
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.3 * len(panels) + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    names = r.names.get("parameters", [])
    for ax, kind in zip(axes, panels, strict=True):
        if kind == "errors":
            for j in range(r.e.shape[1]):
                ax.plot(r.t[sl], r.e[sl, j], lw=0.9, label=f"q̃{j + 1}")
            ax.set_ylabel("error [rad]")
        elif kind == "torques":
            for j in range(r.tau.shape[1]):
                ax.plot(r.t[sl], r.tau[sl, j], lw=0.7, label=f"τ{j + 1}")
            ax.set_ylabel("torque [N·m]")
        elif kind == "theta":
            for k in range(th.shape[1]):
                (line,) = ax.plot(
                    r.t[sl], th[sl, k], lw=0.9, label=names[k] if k < len(names) else f"θ{k + 1}"
                )
                if r.theta_true is not None:
                    ax.plot(r.t[sl], r.theta_true[sl, k], ls="--", lw=0.8, color=line.get_color())
            ax.set_ylabel("Θ̂ (dashed: true)")
        else:
            for k in range(ts.shape[1]):
                ax.plot(
                    r.t[sl], ts[sl, k], lw=0.9, label=names[k] if k < len(names) else f"θs{k + 1}"
                )
            ax.set_ylabel("Θ_s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
        shown = {"errors": r.e, "torques": r.tau, "theta": th, "theta_s": ts}[kind]
        _mark_blowup(ax, r, shown)
    axes[-1].set_xlabel("t [s]")
    title = r.options.get("label") or r.law
    fig.suptitle(f"{title} ({r.status})", fontsize=10)
    # fixed margins: tight_layout would draw the figure once more (a third of the time of a
    # study's per-run figure)
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.1, right=0.98, top=1 - 0.45 / h, bottom=0.45 / h, hspace=0.3)
    return _save(fig, path, 100)


def plot_sweep(
    rows: Sequence[dict], x: str, y: str | None, metrics: Sequence[str], path: str | Path
) -> Path:
    """Metrics of a sweep against one or two swept options: lines for one, heat maps for two.
    Runs that did not end "ok" are left blank."""
    import math

    def val(r, k):
        v = r.get(k)
        return float(v) if isinstance(v, (int, float)) and r.get("status") == "ok" else math.nan

    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 4.2), squeeze=False)
    xs = sorted({r[x] for r in rows})
    if y is None:
        for ax, m in zip(axes[0], metrics, strict=True):
            ax.plot(
                xs,
                [np.nanmean([val(r, m) for r in rows if r[x] == v] or [math.nan]) for v in xs],
                "o-",
            )
            ax.set_xlabel(x)
            ax.set_ylabel(m)
            ax.grid(alpha=0.3)
    else:
        ys = sorted({r[y] for r in rows})
        for ax, m in zip(axes[0], metrics, strict=True):
            Z = np.full((len(ys), len(xs)), np.nan)
            for r in rows:
                Z[ys.index(r[y]), xs.index(r[x])] = val(r, m)
            im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
            ax.set_xlabel(x)
            ax.set_ylabel(y)
            ax.set_title(m)
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if np.isfinite(Z[i, j]):
                        ax.text(
                            j, i, f"{Z[i, j]:.3g}", ha="center", va="center", fontsize=7, color="w"
                        )
            fig.colorbar(im, ax=ax)
    fig.tight_layout()
    return _save(fig, path, 100)
