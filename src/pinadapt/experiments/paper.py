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

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..factory import make_controller
from ..results import Result, windowed
from ..sim import paper_scenario, simulate

__all__ = ["EXTENSION", "FIGURES", "STUDY", "RunSpec", "run_spec"]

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

    @property
    def key(self) -> str:
        if self.extension:
            return f"ext{self.figure:02d}_{self.variant}"
        return f"fig{self.figure:02d}_{self.variant}"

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


#: Beyond the paper, labelled so in the report: the runs of :data:`EXTENSION_FIGURES` again with
#: ``adaptation="projection"`` (the default bounds on the reference arm, 0 ≤ θ1, θ2, |θ3| ≤ 13 and
#: Θ̂ ≤ Θ̄ = (32, 6, 13); the combined law's Θ̂_c projected and |Θ_s| bounded), same gains.
EXTENSION: tuple[RunSpec, ...] = tuple(_extension())


def run_spec(spec: RunSpec, T: float = 20.0, engine: str = "pinocchio") -> Result:
    """Run one row of the study (reference arm, §6 scenario) on ``engine`` and return its
    Result."""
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
    return res


# ---------------------------------------------------------------------------- claims
@dataclass
class Claim:
    """A qualitative statement of §6 and whether the runs here confirm it."""

    id: str
    section: str
    statement: str
    figures: tuple[int, ...]
    holds: bool | None = None  # None: the runs needed are missing
    evidence: dict = field(default_factory=dict)
    detail: str = ""
    reason: str = ""  # the most likely reason when it does not hold

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "section": self.section,
            "statement": self.statement,
            "figures": list(self.figures),
            "holds": self.holds,
            "evidence": self.evidence,
            "detail": self.detail,
            "reason": self.reason,
        }


ACCEPTABLE_MAX_ERROR = 0.25  # rad, max |q̃| over [2, 20] s for "acceptable" tracking (§6.3)


class _Metrics:
    """Windowed metrics of the study's results, by run key."""

    def __init__(self, results: dict[str, Result]) -> None:
        self.results = results

    def has(self, *keys: str) -> bool:
        return all(k in self.results for k in keys)

    def ok(self, key: str) -> bool:
        return self.results[key].status == "ok"

    def rms(self, key: str, start: float = 1.0, end: float = math.inf) -> float:
        r = self.results[key]
        if r.status != "ok":
            return math.inf
        return windowed(r, start, end)["rms_error"]

    def chat(self, key: str, start: float = 2.0, end: float = math.inf) -> float:
        r = self.results[key]
        if r.status != "ok":
            return math.inf
        return windowed(r, start, end)["chattering"]

    def max_err(self, key: str, start: float = 2.0) -> float:
        r = self.results[key]
        if r.status != "ok":
            return math.inf
        return windowed(r, start, math.inf)["max_error"]

    def effort(self, key: str, start: float = 1.0) -> float:
        r = self.results[key]
        w = r.t >= start
        return float(np.sqrt(np.mean(r.tau[w] ** 2))) if w.any() else math.nan

    def two_windows(self, key: str, a: tuple[float, float], b: tuple[float, float]) -> float:
        if self.results[key].status != "ok":
            return math.inf
        return float(np.sqrt(0.5 * (self.rms(key, *a) ** 2 + self.rms(key, *b) ** 2)))


def _f(x: float) -> float | str:
    return "diverged" if math.isinf(x) else round(float(x), 5)


def _monotone(xs: list[float], increasing: bool) -> bool:
    return all((b > a) if increasing else (b < a) for a, b in itertools.pairwise(xs))


def evaluate_claims(results: dict[str, Result]) -> list[Claim]:
    """Check every claim of §6 that the available runs allow (see the report for the windows):
    tracking = RMS of q̃ over [1, 20) s (from the payload pickup on), chattering = total
    variation of τ per second over [2, 20) s (after the initial transient)."""
    M = _Metrics(results)
    claims: list[Claim] = []

    def add(c: Claim, keys: list[str], fn) -> None:
        if M.has(*keys):
            fn(c)
        else:
            c.detail = "runs missing: " + ", ".join(k for k in keys if k not in results)
        claims.append(c)

    # --- ideal case
    def kd(c):
        keys = ["fig02_i", "fig02_ii", "fig02_iii", "fig02_iv"]
        rms = [M.rms(k) for k in keys]
        c.evidence = {"rms K_d=1,4,10,20": [_f(x) for x in rms]}
        best = keys[int(np.argmin(rms))]
        c.holds = best == "fig02_ii" and rms[3] >= rms[1]
        c.detail = f"lowest RMS at {best}"

    add(
        Claim(
            "ideal-kd",
            "6.2-1",
            "Increasing K_d does not improve direct adaptive tracking; K_d = 4I tracks best",
            (2,),
        ),
        ["fig02_i", "fig02_ii", "fig02_iii", "fig02_iv"],
        kd,
    )

    def vsa1(c):
        keys = ["fig03_i", "fig03_ii", "fig03_iii"]
        rms, ch = [M.rms(k) for k in keys], [M.chat(k) for k in keys]
        c.evidence = {
            "rms δ=0.001,0.05,0.2": [_f(x) for x in rms],
            "chattering": [_f(x) for x in ch],
        }
        c.holds = _monotone(rms, True) and _monotone(ch, False)

    add(
        Claim(
            "vsa1-delta",
            "6.2-2",
            "VSA Algorithm 1: a smaller δ tracks better but chatters more",
            (3,),
        ),
        ["fig03_i", "fig03_ii", "fig03_iii"],
        vsa1,
    )

    def vsa2(c):
        r = {v: M.rms(f"fig04_{v}") for v in ("i", "ii", "iii")}
        h = {v: M.chat(f"fig04_{v}") for v in ("i", "ii", "iii")}
        c.evidence = {
            "rms i (32,6,13), ii (16,3,6.5), iii (48,9,19.5)": [
                _f(r[v]) for v in ("i", "ii", "iii")
            ],
            "chattering": [_f(h[v]) for v in ("i", "ii", "iii")],
        }
        larger = r["iii"] <= 1.25 * r["i"] and h["iii"] > h["i"]
        smaller = r["ii"] > r["i"] and h["ii"] < h["i"]
        c.holds = larger and smaller
        parts = ("holds" if larger else "fails", "holds" if smaller else "fails")
        c.detail = f"larger bounds part {parts[0]}, smaller bounds part {parts[1]}"

    add(
        Claim(
            "vsa2-bounds",
            "6.2-3",
            "VSA Algorithm 2: larger bounds keep the tracking and chatter more; "
            "smaller bounds chatter less and track worse",
            (4,),
        ),
        ["fig04_i", "fig04_ii", "fig04_iii"],
        vsa2,
    )

    def vsa3(c):
        keys = ["fig05_i", "fig05_ii", "fig05_iii"]
        rms, ch = [M.rms(k) for k in keys], [M.chat(k) for k in keys]
        c.evidence = {"rms Γ1=0.2,2,8": [_f(x) for x in rms], "chattering": [_f(x) for x in ch]}
        c.holds = _monotone(rms, True) and _monotone(ch, False)

    add(
        Claim(
            "vsa3-gamma",
            "6.2-4",
            "VSA Algorithm 3: a larger Γ1 chatters less but tracks worse",
            (5,),
        ),
        ["fig05_i", "fig05_ii", "fig05_iii"],
        vsa3,
    )

    def comb_g(c):
        r1, r2 = M.rms("fig06_i"), M.rms("fig06_ii")
        h1, h2 = M.chat("fig06_i"), M.chat("fig06_ii")
        c.evidence = {"rms Γ1=I, 2I": [_f(r1), _f(r2)], "chattering": [_f(h1), _f(h2)]}
        c.holds = h2 < h1 and r2 >= r1

    add(
        Claim(
            "combined-gamma",
            "6.2-5",
            "Combined law: a larger Γ1 smooths the inputs at a slight cost in tracking",
            (6,),
        ),
        ["fig06_i", "fig06_ii"],
        comb_g,
    )

    def comb_a2(c):
        r = [M.rms(f"fig06_{v}") for v in ("i", "ii", "iii")]
        c.evidence = {"rms i (Alg.3 Γ1=I), ii (Alg.3 Γ1=2I), iii (Alg.2)": [_f(x) for x in r]}
        c.holds = r[2] >= min(r[0], r[1])

    add(
        Claim(
            "combined-alg2",
            "6.2-5",
            "Combining direct adaptive control with VSA Algorithm 2 gives no benefit over Algorithm 3",
            (6,),
        ),
        ["fig06_i", "fig06_ii", "fig06_iii"],
        comb_a2,
    )

    def best_ideal(c):
        best = {}
        for fig in (2, 3, 4, 5, 6):
            keys = [k for k in results if k.startswith(f"fig{fig:02d}_")]
            best[fig] = min(M.rms(k) for k in keys)
        comb = min(M.rms("fig06_i"), M.rms("fig06_ii"))
        c.evidence = {f"best rms Fig. {f}": _f(v) for f, v in best.items()}
        c.holds = all(comb <= best[f] for f in (2, 3, 4, 5))
        order = sorted(best, key=best.get)
        c.detail = "ranking by best variant: " + " < ".join(f"Fig. {f}" for f in order)

    add(
        Claim(
            "combined-best-ideal",
            "6.2",
            "The combined direct + VSA (Algorithm 3) law performs best in the ideal case",
            (2, 3, 4, 5, 6),
        ),
        [f"fig{f:02d}_i" for f in (2, 3, 4, 5, 6)] + ["fig06_ii"],
        best_ideal,
    )

    # --- disturbances
    pairs = {
        "direct": ("fig02_ii", "fig07_ii"),
        "vsa1": ("fig03_i", "fig08_i"),
        "vsa2": ("fig04_i", "fig09_i"),
        "vsa3": ("fig05_ii", "fig10_ii"),
        "combined": ("fig06_ii", "fig11_ii"),
    }

    def robust_alg3(c):
        ratio = {law: M.rms(b) / M.rms(a) for law, (a, b) in pairs.items()}
        c.evidence = {f"rms(disturbed)/rms(ideal) {law}": _f(v) for law, v in ratio.items()}
        c.holds = min(ratio, key=ratio.get) == "vsa3"
        c.detail = "least degraded: " + min(ratio, key=ratio.get)

    add(
        Claim(
            "dist-alg3-robust",
            "6.2 (disturbances)",
            "VSA Algorithm 3 is the most robust to the input disturbances",
            (7, 8, 9, 10, 11),
        ),
        [k for pair in pairs.values() for k in pair],
        robust_alg3,
    )

    def dist_best(c):
        trans, steady = {}, {}
        for fig in (7, 8, 9, 10, 11):
            keys = [k for k in results if k.startswith(f"fig{fig:02d}_")]
            trans[fig] = min(M.two_windows(k, (1.0, 3.0), (10.0, 12.0)) for k in keys)
            steady[fig] = min(M.two_windows(k, (7.0, 10.0), (17.0, 20.0)) for k in keys)
        c.evidence = {
            "transient rms [1,3)+[10,12) best per figure": {
                f"Fig. {f}": _f(v) for f, v in trans.items()
            },
            "steady rms [7,10)+[17,20) best per figure": {
                f"Fig. {f}": _f(v) for f, v in steady.items()
            },
        }
        t_ok = min(trans, key=trans.get) == 11
        s_ok = min(steady, key=steady.get) == 11
        c.holds = t_ok and s_ok
        best_t, best_s = min(trans, key=trans.get), min(steady, key=steady.get)
        c.detail = f"transient best: Fig. {best_t}, steady best: Fig. {best_s}"

    add(
        Claim(
            "dist-combined-best",
            "6.2 (disturbances)",
            "The combined law is best under disturbances, in transient and in steady state",
            (7, 8, 9, 10, 11),
        ),
        [f"fig{f:02d}_i" for f in (7, 8, 9, 10, 11)],
        dist_best,
    )

    # --- unmodelled dynamics
    def unmod_direct(c):
        acc = {
            eta: M.ok(f"fig12_{v}") and M.max_err(f"fig12_{v}") < ACCEPTABLE_MAX_ERROR
            for v, eta in zip(ROMAN, ETAS, strict=False)
        }
        eff = {
            eta: (M.effort(f"fig12_{v}"), M.effort(f"fig16_{v}"))
            for v, eta in zip(ROMAN, ETAS, strict=False)
        }
        c.evidence = {
            "acceptable (max |e| over [2,20] s < 0.25 rad) at η=0.1,0.15,0.21": [
                acc[e] for e in ETAS
            ],
            "max error direct": [_f(M.max_err(f"fig12_{v}")) for v in ROMAN[:3]],
            "rms torque direct vs combined": {str(e): [_f(a), _f(b)] for e, (a, b) in eff.items()},
        }
        threshold = acc[0.1] and not acc[0.15] and not acc[0.21]
        larger = all(
            M.ok(f"fig16_{v}") and eff[e][0] > eff[e][1]
            for v, e in zip(ROMAN, ETAS, strict=False)
            if e >= 0.15
        )
        c.holds = threshold and larger
        stated = "as stated" if threshold else "differs"
        c.detail = f"acceptability threshold {stated}; larger inputs than combined: {larger}"

    add(
        Claim(
            "unmod-direct",
            "6.3-1",
            "Direct adaptive control becomes unacceptable for η ≥ 0.15 and uses larger inputs "
            "than the combined law",
            (12, 16),
        ),
        [f"fig12_{v}" for v in ROMAN[:3]] + [f"fig16_{v}" for v in ROMAN[:3]],
        unmod_direct,
    )

    def unmod_rank(c, target_fig: int, worst: bool):
        ok_all = True
        ev = {}
        for v, eta in zip(ROMAN, ETAS, strict=False):
            vals = {fig: M.rms(f"fig{fig}_{v}") for fig in range(12, 17)}
            ev[f"η={eta:g} rms Fig. 12..16"] = [_f(vals[f]) for f in range(12, 17)]
            pick = max(vals, key=vals.get) if worst else min(vals, key=vals.get)
            if worst:
                ok_all &= vals[target_fig] == max(vals.values())
            else:
                ok_all &= pick == target_fig
        c.evidence = ev
        c.holds = ok_all

    add(
        Claim(
            "unmod-alg1-worst",
            "6.3-2",
            "VSA Algorithm 1 is the least robust to unmodelled dynamics",
            (12, 13, 14, 15, 16),
        ),
        [f"fig{f}_{v}" for f in range(12, 17) for v in ROMAN[:3]],
        lambda c: unmod_rank(c, 13, worst=True),
    )
    add(
        Claim(
            "unmod-combined-best",
            "6.3-5",
            "The combined law performs best under unmodelled dynamics",
            (12, 13, 14, 15, 16),
        ),
        [f"fig{f}_{v}" for f in range(12, 17) for v in ROMAN[:3]],
        lambda c: unmod_rank(c, 16, worst=False),
    )
    for c in claims:
        if c.holds is False:
            c.reason = REASONS.get(c.id, "")
    return claims


#: The most likely reason when a claim does not hold here (written from the runs' numbers; the
#: report shows it only for a claim that fails).
REASONS: dict[str, str] = {
    "ideal-kd": (
        "The text does not give Fig. 2's four K_d (I, 4I, 10I, 20I are assumed here). In this "
        "simulation the error after the pickup keeps shrinking up to K_d = 10I and only then grows "
        '(20I adds input chattering), so the optimum sits higher than 4I; the paper\'s "best" may '
        "also weigh the inputs, which grow with K_d."
    ),
    "combined-alg2": (
        "With Algorithm 2 the bounds Θ_s settle near −Θ̄ = −(48, 9, 19.5) instead of decaying to 0, a "
        "permanent switching gain: tracking improves, but the inputs chatter over 100 times more "
        '(see the runs table). The paper\'s "no benefit" is best read as that trade, and its '
        "argument (Θ_s does not converge to 0) is confirmed; in tracking terms alone it does not hold."
    ),
    "combined-best-ideal": (
        "With Algorithm 3 the leakage Γ1 drives Θ_s to 0 after the transient, so the combined law "
        "settles to the direct law with the same K_d; VSA Algorithm 2 with bounds close to the "
        "true parameters (Fig. 4 i) and the direct law with a larger K_d track better, at the price "
        "of more chattering. The combined law is best only counting its Algorithm 2 variant, or "
        "when chattering is weighed in."
    ),
    "dist-alg3-robust": (
        "The disturbances of (83) are a few N·m against about 100 N·m of payload torque, so every "
        "law's tracking changes by a few percent at most and the ranking by degradation is decided "
        "by noise-level differences; VSA Algorithm 3 also tracks poorly already in the ideal case "
        '(its leakage leaves a steady error), which the paper\'s "robust" may have meant as '
        '"unchanged".'
    ),
    "dist-combined-best": (
        "As in the ideal case, after its transient the combined law behaves like the direct law "
        "with K_d = 4I; VSA Algorithm 2 with near-true bounds (Fig. 9) has the smaller transient "
        "error and the direct law (Fig. 7) the smaller steady error here."
    ),
    "unmod-direct": (
        "The direct law diverges for η ≥ 0.15 as the paper says, but at η = 0.1 its error after "
        "t = 2 s already goes well above the 0.25 rad taken as acceptable here; the input "
        "comparison cannot be made because the combined law diverges too."
    ),
    "unmod-alg1-worst": (
        "VSA Algorithm 1 with δ = 0.1 survives η = 0.1; the least robust law here is the combined "
        "law, which diverges at every η."
    ),
    "unmod-combined-best": (
        "The combined law diverges at every η (at the reference step at t ≈ 10.3 s for η = 0.1 and "
        "0.15). Checked: a smoother switching (δ = 0.1 or 1) diverges the same way, while the same "
        "law without its VS part (P_s → 0, i.e. the direct law) runs through at η = 0.1; so it is "
        "the adaptive switching gain Θ_s, which grows with the lag-induced error, that destabilises "
        "the lagged loop. The most robust law here is VSA Algorithm 2 with the bounds (32, 6, 13). "
        "The paper gives no integration details for (84), which may explain the difference."
    ),
}
