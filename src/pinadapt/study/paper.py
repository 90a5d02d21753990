"""The paper's simulation study (§6, Figs. 2–16) as one table of settings, and its claims.

Every figure is rows of :data:`STUDY`: law, scenario and the gains given in the text and the
captions. All runs use the reference arm, the payload at t = 1 s, q(0) = (−π/2, 0.57) (the
initial errors (−1.57, 0.57) from a reference at rest at 0), dt = 2 ms, 20 s, Θ̂(0) the
no-payload values, and the feed-forward of (82) (the non-passive W_c) for every law.

Readings where the text is silent or ambiguous (also in the report):

- Fig. 2 shows "four different K_d" without their values; the study uses I, 4I, 10I (the values of
  Fig. 7) and 20I.
- Fig. 8 (VSA Algorithm 1 with disturbances, P_s = I) gives no variants; it uses Fig. 3's δ.
- Fig. 11 (combined with disturbances, K_d = 4I) mentions "three groups of P_s and Γ1"; it uses
  Fig. 10's groups (I, I), (4I, 2I), (4I, 8I).
- Figs. 12–16 use η = 0.1, 0.15, 0.21 (the three values of the text); "δ = 0.00" in captions is
  read as 0.001, the value everywhere else.
- VSA Algorithm 1 in Figs. 3, 8, 13 uses the switching s/(|s|+δ) of (75), since δ is varied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pinadapt.control.factory import make_controller
from pinadapt.results import Result
from pinadapt.sim.scenarios import paper_scenario
from pinadapt.sim.simulation import simulate

__all__ = [
    "EXTENSION",
    "FIGURES",
    "PROBES",
    "STUDY",
    "TWINS",
    "TWIN_OF",
    "RunSpec",
    "run_spec",
    "window_metrics",
]

Q0 = (-math.pi / 2, 0.57)
BOUNDS = {
    "i": (32.0, 6.0, 13.0),
    "ii": (16.0, 3.0, 6.5),
    "iii": (48.0, 9.0, 19.5),
}

FIGURES: dict[int, str] = {
    2: "Direct adaptive control (ideal case)",
    3: "VSA control, Algorithm 1 (P_s = 4I)",
    4: "VSA control, Algorithm 2 (Γ1 = 2I, P_s = 4I, δ = 0.001)",
    5: "VSA control, Algorithm 3 (P_s = 4I, δ = 0.001)",
    6: "Combined direct adaptive and VSA control (K_d = 4I, P_s = 4I, δ = 0.001)",
    7: "Direct adaptive control with input disturbances",
    8: "VSA, Algorithm 1 with input disturbances (P_s = I)",
    9: "VSA, Algorithm 2 with input disturbances (P_s = I, δ = 0.001)",
    10: "VSA, Algorithm 3 with input disturbances (δ = 0.001)",
    11: "Combined direct adaptive and VSA control with input disturbances (K_d = 4I)",
    12: "Direct adaptive control with unmodelled dynamics (K_d = I)",
    13: "VSA, Algorithm 1 with unmodelled dynamics (P_s = I, δ = 0.1)",
    14: "VSA, Algorithm 2 with unmodelled dynamics (P_s = Γ1 = I, δ = 0.001, Θ̄ = (32, 6, 13))",
    15: "VSA, Algorithm 3 with unmodelled dynamics (P_s = Γ1 = I, δ = 0.001)",
    16: "Combined direct adaptive and VSA control with unmodelled dynamics (K_d = P_s = Γ1 = I)",
}


@dataclass(frozen=True)
class RunSpec:
    """One run of the study: a variant of a figure."""

    figure: int
    variant: str  # "i", "ii", ...
    label: str  # what differs, e.g. "K_d = 4I"
    law: str
    scenario: str = "ideal"
    eta: float = 0.0
    options: tuple[tuple[str, object], ...] = field(default_factory=tuple)
    extension: str = ""  # beyond the paper: the adaptation rule that replaces the paper's
    role: str = ""  # "" a run of the figure; "twin" its ideal twin; "probe" a check of a reason

    @property
    def key(self) -> str:
        prefix = {"": "fig", "twin": "twin", "probe": "probe"}[self.role]
        if self.extension:
            prefix = "ext" if not self.role else "e" + prefix
        return f"{prefix}{self.figure:02d}_{self.variant}"

    @property
    def paper_key(self) -> str:
        """The key of the paper's run this one re-runs (itself for a paper run)."""
        return f"fig{self.figure:02d}_{self.variant}"

    def kwargs(self) -> dict:
        return dict(self.options)

    def to_dict(self) -> dict:
        return {
            "figure": self.figure,
            "variant": self.variant,
            "label": self.label,
            "law": self.law,
            "scenario": self.scenario,
            "eta": self.eta,
            "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.options},
            "extension": self.extension,
            "role": self.role,
        }


def _r(fig, var, label, law, scen="ideal", eta=0.0, **opts) -> RunSpec:
    if law in ("direct", "vsc", "vsa1", "vsa2", "vsa3"):
        opts.setdefault("feedforward", "nonpassive")  # (82)
    return RunSpec(fig, var, label, law, scen, eta, tuple(sorted(opts.items())))


ROMAN = ("i", "ii", "iii", "iv")
ETAS = (0.1, 0.15, 0.21)


def _study() -> list[RunSpec]:
    rows: list[RunSpec] = []
    # ideal case
    for v, kd in zip(ROMAN, (1.0, 4.0, 10.0, 20.0), strict=True):
        rows.append(_r(2, v, f"K_d = {kd:g}I", "direct", K_d=kd))
    for v, d in zip(ROMAN, (0.001, 0.05, 0.2), strict=False):
        rows.append(_r(3, v, f"δ = {d:g}", "vsa1", P_s=4.0, delta=d))
    for v in ("i", "ii", "iii"):
        b = BOUNDS[v]
        rows.append(_r(4, v, f"Θ̄ = {b}", "vsa2", Gamma_1=2.0, P_s=4.0, delta=0.001, theta_bar=b))
    for v, g in zip(ROMAN, (0.2, 2.0, 8.0), strict=False):
        rows.append(_r(5, v, f"Γ1 = {g:g}I", "vsa3", P_s=4.0, delta=0.001, Gamma_1=g))
    common6 = {"K_d": 4.0, "P_s": 4.0, "delta": 0.001}
    rows.append(_r(6, "i", "Algorithm 3, Γ1 = I", "combined", Gamma_1=1.0, **common6))
    rows.append(_r(6, "ii", "Algorithm 3, Γ1 = 2I", "combined", Gamma_1=2.0, **common6))
    rows.append(
        _r(6, "iii", "Algorithm 2, Γ1 = 2I, Θ̄ = (48, 9, 19.5)", "combined", Gamma_1=2.0,
           algorithm=2, theta_bar=BOUNDS["iii"], **common6)
    )  # fmt: skip
    # input disturbances (83)
    D = "disturbance"
    for v, kd in zip(ROMAN, (1.0, 4.0, 10.0), strict=False):
        rows.append(_r(7, v, f"K_d = {kd:g}I", "direct", D, K_d=kd))
    for v, d in zip(ROMAN, (0.001, 0.05, 0.2), strict=False):
        rows.append(_r(8, v, f"δ = {d:g}", "vsa1", D, P_s=1.0, delta=d))
    for v, g, b in (("i", 2.0, "i"), ("ii", 8.0, "i"), ("iii", 2.0, "iii")):
        rows.append(
            _r(9, v, f"Γ1 = {g:g}I, Θ̄ = {BOUNDS[b]}", "vsa2", D, P_s=1.0, delta=0.001,
               Gamma_1=g, theta_bar=BOUNDS[b])
        )  # fmt: skip
    groups = (("i", 1.0, 1.0), ("ii", 4.0, 2.0), ("iii", 4.0, 8.0))
    for v, ps, g in groups:
        rows.append(
            _r(10, v, f"P_s = {ps:g}I, Γ1 = {g:g}I", "vsa3", D, P_s=ps, Gamma_1=g, delta=0.001)
        )
    for v, ps, g in groups:
        rows.append(
            _r(11, v, f"P_s = {ps:g}I, Γ1 = {g:g}I", "combined", D, K_d=4.0, P_s=ps, Gamma_1=g,
               delta=0.001)
        )  # fmt: skip
    # unmodelled dynamics (84)
    U = "unmodelled"
    for v, eta in zip(ROMAN, ETAS, strict=False):
        lab = f"η = {eta:g}"
        rows.append(_r(12, v, lab, "direct", U, eta, K_d=1.0))
        rows.append(_r(13, v, lab, "vsa1", U, eta, P_s=1.0, delta=0.1))
        rows.append(
            _r(14, v, lab, "vsa2", U, eta, P_s=1.0, Gamma_1=1.0, delta=0.001, theta_bar=BOUNDS["i"])
        )
        rows.append(_r(15, v, lab, "vsa3", U, eta, P_s=1.0, Gamma_1=1.0, delta=0.001))
        rows.append(_r(16, v, lab, "combined", U, eta, K_d=1.0, P_s=1.0, Gamma_1=1.0, delta=0.001))
    return sorted(rows, key=lambda r: (r.figure, r.variant))


#: Every run of the study, one row per variant of each figure.
STUDY: tuple[RunSpec, ...] = tuple(_study())

#: Figures whose law adapts physical parameters under disturbances (83) or lag (84): the direct
#: law (Figs. 7, 12) and the combined law (Figs. 11, 16). Figs. 8–10 and 13–15 are VSA laws,
#: whose switching gains are not physical parameters.
EXTENSION_FIGURES = (7, 11, 12, 16)


def _extension() -> list[RunSpec]:
    rows = []
    for spec in STUDY:
        if spec.figure in EXTENSION_FIGURES:
            opts = tuple(sorted((*spec.options, ("adaptation", "projection"))))
            rows.append(
                RunSpec(
                    spec.figure,
                    spec.variant,
                    f"{spec.label}, projection",
                    spec.law,
                    spec.scenario,
                    spec.eta,
                    opts,
                    extension="projection",
                )
            )
    return rows


def _twins(specs) -> tuple[list[RunSpec], dict[str, str]]:
    """For every run with disturbances (83) or lag (84): the same law and options in the ideal
    scenario — an existing run when one already is that twin (e.g. Fig. 7 i is Fig. 2 i with
    the disturbances), else a new ``twinNN_v`` run. Returns (new runs, {run key: twin key})."""
    ideal = {(s.law, s.options, s.extension): s.key for s in specs if s.scenario == "ideal"}
    new: dict[tuple, RunSpec] = {}
    twin_of = {}
    for spec in specs:
        if spec.scenario == "ideal":
            continue
        sig = (spec.law, spec.options, spec.extension)
        if sig in ideal:
            twin_of[spec.key] = ideal[sig]
            continue
        if sig not in new:
            new[sig] = RunSpec(
                spec.figure,
                spec.variant,
                f"{spec.label}, without the {spec.scenario} effect",
                spec.law,
                "ideal",
                0.0,
                spec.options,
                extension=spec.extension,
                role="twin",
            )
        twin_of[spec.key] = new[sig].key
    return list(new.values()), twin_of


#: The loaded arm's true Θ (the §6 payload on link 2), for the probe with frozen estimates
THETA_LOADED = (31.36, 5.89792, 12.544)


def _probes() -> list[RunSpec]:
    """Runs that test the most likely reasons of the claims that do not hold (report, §6.3)."""
    U = "unmodelled"
    return [
        # the lagged loop itself: Fig. 12's direct law at η = 0.15 with Θ̂ frozen at the truth
        RunSpec(
            12, "ii", "η = 0.15, Θ̂ frozen at the loaded arm's Θ (K_d = 1e-9 I)", "direct", U,
            0.15, tuple(sorted({"K_d": 1e-9, "feedforward": "nonpassive",
                                "theta0": THETA_LOADED}.items())), role="probe",
        ),
        # the combined law of Fig. 16 without its VS part (P_s → 0): the direct law
        RunSpec(
            16, "i", "η = 0.1, VS part off (P_s = 1e-9 I)", "combined", U, 0.1,
            tuple(sorted({"K_d": 1.0, "P_s": 1e-9, "Gamma_1": 1.0, "delta": 0.001}.items())),
            role="probe",
        ),
    ]  # fmt: skip


#: Beyond the paper, labelled so in the report: the runs of :data:`EXTENSION_FIGURES` again with
#: ``adaptation="projection"`` (the default bounds on the reference arm, 0 ≤ θ1, θ2, |θ3| ≤ 13 and
#: Θ̂ ≤ Θ̄ = (32, 6, 13); the combined law's Θ̂_c projected and |Θ_s| bounded), same gains.
EXTENSION: tuple[RunSpec, ...] = tuple(_extension())

#: The ideal twins of the disturbed and lagged runs (new runs only), and the twin of every such
#: run (paper's and extension's): a ratio "with the effect / without it" uses exactly these.
_twin_list, TWIN_OF = _twins(list(STUDY) + list(EXTENSION))
TWINS: tuple[RunSpec, ...] = tuple(_twin_list)
#: Runs that test a reason given in the report (not figures of the paper).
PROBES: tuple[RunSpec, ...] = tuple(_probes())

#: The windows a claim may speak of (s): the pickup transient, the transient after the
#: reference step at 10 s, the steady state before each change, the whole run after the pickup.
WINDOWS: dict[str, tuple[tuple[float, float], ...]] = {
    "pickup": ((1.0, 3.0),),
    "step": ((10.0, 13.0),),
    "steady": ((7.0, 10.0), (17.0, 20.0)),
    "whole": ((1.0, 20.0),),
}


def window_metrics(result: Result) -> dict:
    """Per window of :data:`WINDOWS`: the RMS and the peak of |q̃| (all joints), and over
    [2, T) the chattering (total variation of τ per second) and the peak |τ|; the time of
    divergence (None for a run that finished). A run shorter than 20 s has its "whole" window
    cut at its end, and no value (None) for a window it did not reach."""
    t = result.t
    e = np.abs(result.e)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    T = float(t[-1]) + dt if t.size else 0.0
    out: dict = {}
    for name, spans in WINDOWS.items():
        if name == "whole":
            spans = ((spans[0][0], min(spans[0][1], T)),)
        if not result.ok or spans[-1][1] > T + 1e-9:
            out[name] = {"rms": None, "peak": None}
            continue
        mask = np.zeros(t.size, dtype=bool)
        for a, b in spans:
            mask |= (t >= a - 1e-9) & (t < b - 1e-9)
        if not mask.any():
            out[name] = {"rms": None, "peak": None}
            continue
        out[name] = {
            "rms": float(np.sqrt(np.mean(e[mask] ** 2))),
            "peak": float(e[mask].max()),
        }
    tau = result.tau[t >= 2.0]
    if result.ok and tau.shape[0] > 1:
        out["chattering"] = float(np.abs(np.diff(tau, axis=0)).sum() / (tau.shape[0] * dt))
        out["peak_torque"] = float(np.abs(tau).max())
    else:
        out["chattering"] = out["peak_torque"] = None
    out["diverged_at"] = None if result.ok else (float(t[-1]) if t.size else 0.0)
    return out


def run_spec(spec: RunSpec, T: float = 20.0, engine: str = "pinocchio") -> Result:
    """Run one row of the study (reference arm, §6 scenario) on ``engine`` and return its
    Result, with the window metrics of :func:`window_metrics` in ``metrics["windows"]``."""
    ctrl = make_controller(spec.law, "two-link", **spec.kwargs())
    res = simulate(
        ctrl,
        scenario=paper_scenario(spec.scenario, spec.eta or 0.1),
        T=T,
        q0=Q0,
        label=f"Fig. {spec.figure} {spec.variant}) {spec.label}",
        engine=engine,
    )
    res.options["study"] = spec.to_dict()
    res.metrics["windows"] = window_metrics(res)
    return res
