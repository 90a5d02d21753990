"""The claims of §6, each judged as the paper words it, on matched runs, every metric shown.

Each :class:`Claim` carries the paper's sentence (with its section), the metric(s) its wording
implies and why, a verdict — **holds**, **holds in part** or **does not hold** — and the table
of every window metric (``pinadapt.study.paper.window_metrics``) of every run it used,
so a reader can judge by another metric. Ratios "with the effect / without it" divide a run by
its ideal twin (``pinadapt.study.paper.TWIN_OF``): the same law and options without
the disturbances or the lag. Where a claim does not hold, the report gives the most likely
reason, backed where one exists by a probe run (``pinadapt.study.paper.PROBES``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from pinadapt.results import Result
from pinadapt.study.paper import ETAS, ROMAN, TWIN_OF

__all__ = ["QUOTES", "REASONS", "Claim", "evaluate_claims"]

VERDICTS = {True: "holds", "part": "holds in part", False: "does not hold", None: "not checked"}

#: The acceptable degradation under the lag of (84): a law whose RMS error over [1, 20) s is
#: more than this many times its ideal twin's (or that diverges) has become "unacceptable".
ACCEPTABLE_RATIO = 2.0
#: "Good" performance in a window: within this factor of the best law's error there.
GOOD_FACTOR = 2.0


@dataclass
class Claim:
    """A statement of §6 and whether the runs here confirm it."""

    id: str
    section: str
    statement: str
    figures: tuple[int, ...]
    holds: bool | None = None  # True only when it holds in full; None: the runs are missing
    partial: bool = False  # holds in part (some of what it says, or by some of its metrics)
    evidence: dict = field(default_factory=dict)
    detail: str = ""
    reason: str = ""  # the most likely reason when it does not hold in full
    quote: str = ""  # the paper's own sentence
    metric: str = ""  # which metric its wording implies, and why
    runs: list[str] = field(default_factory=list)  # every run it used (twins included)
    table: dict = field(default_factory=dict)  # run -> its window metrics

    @property
    def verdict(self) -> str:
        if self.holds is None:
            return VERDICTS[None]
        return VERDICTS[True] if self.holds else VERDICTS["part" if self.partial else False]

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "section": self.section,
            "statement": self.statement,
            "quote": self.quote,
            "metric": self.metric,
            "figures": list(self.figures),
            "holds": self.holds,
            "partial": self.partial,
            "verdict": self.verdict,
            "evidence": self.evidence,
            "detail": self.detail,
            "reason": self.reason,
            "runs": self.runs,
            "metrics": self.table,
        }


#: claim id -> (the paper's sentence, the metric its wording implies and why)
QUOTES: dict[str, tuple[str, str]] = {
    "ideal-kd": (
        "From Fig. 2, we see that the tracking performance is not improved with increasing the "
        "gains of the integral parameters, since the big payload is changed. The simulation "
        "results show that K_d = 4I gives the best tracking performance. (§6.2, 1)",
        "tracking after the payload change: the RMS error over [1, 20) s, and the peak error of "
        "the pickup transient [1, 3) and of the reference-step transient [10, 13); holds when "
        "K_d = 4I is best by all three, in part when by some",
    ),
    "vsa1-delta": (
        "Figure 3 shows that the smaller the value of δ is chosen, the better the tracking "
        "performance, but the worse the chattering of the inputs. (§6.2, 2)",
        "tracking: RMS error over [1, 20) s; chattering: total variation of τ per second over "
        "[2, 20) s; holds when both orderings hold, in part when one does",
    ),
    "vsa2-bounds": (
        "If we increase the values of the parameters, the tracking performance is maintained, but "
        "the chattering becomes worse (Fig. 4 iii)). If we decrease the values of the parameters, "
        "the chattering is reduced, but the tracking performance becomes worse (Fig. 4 ii)). "
        "(§6.2, 3)",
        "RMS error over [1, 20) s ('maintained': within 25 % of Fig. 4 i) and chattering; "
        "holds when both halves hold, in part when one does",
    ),
    "vsa3-gamma": (
        "The larger Γ1 reduces the chattering of the input, but increases the tracking errors. "
        "(§6.2, 4)",
        "chattering over [2, 20) s and RMS error over [1, 20) s; in part when one ordering holds",
    ),
    "combined-gamma": (
        "When Γ1 is increased, the control inputs become more smooth with a slight sacrifice in "
        "the transition of the tracking errors (comparing Figs 6 (i) and (ii)). (§6.2, 5)",
        "smoothness: chattering over [2, 20) s; 'the transition': the RMS error of the pickup "
        "transient [1, 3); in part when one holds",
    ),
    "combined-alg2": (
        "When the direct adaptive control algorithm is combined with VSA control algorithm 2, no "
        "benefit is obtained (Fig 6 iii)). (§6.2, 5)",
        "'benefit' in tracking (RMS error over [1, 20) s) or in smoothness (chattering): holds "
        "when Algorithm 2 improves neither, in part when it improves one and worsens the other",
    ),
    "combined-best-ideal": (
        "Comparing the above five types of control algorithms, the combined direct adaptive and "
        "VSA — algorithm 3 control method shows the most promising performance (Fig. 6). (§6.2)",
        "'performance' as tracking (RMS error over [1, 20) s) and smoothness (chattering) of each "
        "figure's best variant: holds when the combined law tracks best, in part when no other "
        "law is better in both",
    ),
    "dist-alg3-robust": (
        "The VSA control algorithm 3 has the best robustness, while the combined adaptive control "
        "gives good performance for both transient and steady state tracking performances. "
        "(§6.2, disturbances)",
        "robustness: the RMS error over [1, 20) s of each disturbed run divided by its ideal twin "
        "(same law, same options, no disturbance), averaged over each figure's variants; holds "
        "when Algorithm 3's ratio is the smallest",
    ),
    "dist-combined-best": (
        "… while the combined adaptive control gives good performance for both transient and "
        "steady state tracking performances. (§6.2, disturbances)",
        "'good': within 2× of the best law in the transient windows (pickup [1, 3) and "
        "reference step [10, 13), RMS) and in the steady windows [7, 10) ∪ [17, 20); holds "
        "when both, in part when one",
    ),
    "unmod-direct": (
        "The direct adaptive control becomes unacceptable when η ≥ 0.15 I and the control inputs "
        "are larger than those of the combined adaptive control. (§6.3)",
        "'unacceptable': the run diverges, or its RMS error over [1, 20) s is more than 2× its "
        "ideal twin's (the same law without the lag; an absolute threshold fails even without "
        "it); inputs: RMS torque over [1, 20) s against the combined law where both finish; "
        "holds when both parts hold, in part when one does",
    ),
    "unmod-alg1-worst": (
        "The VSA control algorithm 1 shows the worst robustness to the unmodelled dynamics. (§6.3)",
        "robustness per law: how many of the three η it survives, then the mean ratio of its RMS "
        "error over [1, 20) s to its ideal twin's; holds when Algorithm 1 ranks last",
    ),
    "unmod-combined-best": (
        "Comparing all the simulation results under the same unmodelled dynamics effects, the "
        "combined adaptive control algorithm provides the best performance. (§6.3)",
        "the RMS error over [1, 20) s at each η (a diverged run counts as the worst); holds when "
        "the combined law is best at every η, in part when at some",
    ),
}


class _Unreached(Exception):
    """A claim needs a window beyond the runs' duration (the short form of the study)."""


class _M:
    """Window metrics of the results, by run key (inf for a diverged run)."""

    def __init__(self, results: dict[str, Result], twin_of: dict[str, str]) -> None:
        self.results = results
        self.twin_of = twin_of
        self.used: list[str] = []

    def _use(self, key: str) -> Result:
        if key not in self.used:
            self.used.append(key)
        return self.results[key]

    def has(self, *keys: str) -> bool:
        return all(k in self.results for k in keys)

    def ok(self, key: str) -> bool:
        return self._use(key).ok

    def w(self, key: str, window: str, what: str = "rms") -> float:
        r = self._use(key)
        if not r.ok:
            return math.inf
        v = ((r.metrics.get("windows") or {}).get(window) or {}).get(what)
        if v is None:  # a finished run that is too short for the window
            raise _Unreached(window)
        return float(v)

    def chat(self, key: str) -> float:
        r = self._use(key)
        v = (r.metrics.get("windows") or {}).get("chattering")
        return math.inf if v is None else float(v)

    def effort(self, key: str) -> float:
        r = self._use(key)
        m = r.t >= 1.0
        return float(np.sqrt(np.mean(r.tau[m] ** 2))) if m.any() else math.nan

    def diverged_at(self, key: str) -> float | None:
        return (self._use(key).metrics.get("windows") or {}).get("diverged_at")

    def twin(self, key: str) -> str:
        return self.twin_of[key]

    def ratio(self, key: str) -> float:
        """RMS over [1, 20) s with the effect / its ideal twin's (inf when it diverged)."""
        return self.w(key, "whole") / self.w(self.twin(key), "whole")


def _f(x: float | None) -> float | str | None:
    if x is None:
        return None
    return "diverged" if math.isinf(x) else round(float(x), 5)


def _yes(b: bool) -> str:
    return "yes" if b else "no"


def _monotone(xs: list[float], increasing: bool) -> bool:
    return all((b > a) if increasing else (b < a) for a, b in itertools.pairwise(xs))


def _two(c: Claim, a: bool, b: bool) -> None:
    c.holds = a and b
    c.partial = (a or b) and not (a and b)


def evaluate_claims(
    results: dict[str, Result], twin_of: dict[str, str] | None = None
) -> list[Claim]:
    """Judge every claim of §6 that the available runs allow (see :data:`QUOTES` for the
    metrics each uses). ``twin_of`` maps each disturbed or lagged run to its ideal twin
    (default ``pinadapt.study.paper.TWIN_OF``)."""
    twin_of = TWIN_OF if twin_of is None else twin_of
    claims: list[Claim] = []

    def add(c: Claim, keys: list[str], fn) -> None:
        keys = list(keys) + [twin_of[k] for k in keys if k in twin_of and k.startswith("fig")]
        c.quote, c.metric = QUOTES[c.id]
        if all(k in results for k in keys):
            M = _M(results, twin_of)
            try:
                fn(c, M)
            except _Unreached as exc:
                c.holds, c.partial, c.evidence = None, False, {}
                c.detail = f"needs the window '{exc.args[0]}', beyond the runs' duration"
            c.runs = M.used
            c.table = {k: results[k].metrics.get("windows") for k in M.used}
        else:
            c.detail = "runs missing: " + ", ".join(k for k in keys if k not in results)
        claims.append(c)

    fig = lambda f, v: f"fig{f:02d}_{v}"  # noqa: E731

    # --- ideal case
    def kd(c, M):
        keys = [fig(2, v) for v in ROMAN]
        whole = [M.w(k, "whole") for k in keys]
        pick = [M.w(k, "pickup", "peak") for k in keys]
        step = [M.w(k, "step", "peak") for k in keys]
        c.evidence = {
            "rms [1,20) K_d=1,4,10,20": [_f(x) for x in whole],
            "peak [1,3)": [_f(x) for x in pick],
            "peak [10,13)": [_f(x) for x in step],
        }
        best = {
            n: int(np.argmin(v)) == 1 for n, v in (("rms", whole), ("pickup", pick), ("step", step))
        }
        c.holds = all(best.values())
        c.partial = any(best.values()) and not c.holds
        by = ", ".join(n for n, b in best.items() if b)
        c.detail = f"K_d = 4I best by: {by}" if by else "K_d = 4I best by no measure"

    add(Claim("ideal-kd", "6.2-1", "Increasing K_d does not improve direct adaptive tracking; "
              "K_d = 4I tracks best", (2,)), [fig(2, v) for v in ROMAN], kd)  # fmt: skip

    def ordering(f, variants, labels, rms_increasing: bool, chat_increasing: bool):
        """Along the variants: the RMS error and the chattering in the stated directions."""

        def fn(c, M):
            keys = [fig(f, v) for v in variants]
            rms, ch = [M.w(k, "whole") for k in keys], [M.chat(k) for k in keys]
            c.evidence = {
                f"rms [1,20) {labels}": [_f(x) for x in rms],
                "chattering": [_f(x) for x in ch],
            }
            a, b = _monotone(rms, rms_increasing), _monotone(ch, chat_increasing)
            _two(c, a, b)
            c.detail = (
                f"tracking order {'as stated' if a else 'differs'}, "
                f"chattering order {'as stated' if b else 'differs'}"
            )

        return fn

    add(Claim("vsa1-delta", "6.2-2", "VSA Algorithm 1: a smaller δ tracks better but chatters "
              "more", (3,)), [fig(3, v) for v in ROMAN[:3]],
        ordering(3, ROMAN[:3], "δ=0.001,0.05,0.2", True, False))  # fmt: skip

    def vsa2(c, M):
        r = {v: M.w(fig(4, v), "whole") for v in ROMAN[:3]}
        h = {v: M.chat(fig(4, v)) for v in ROMAN[:3]}
        c.evidence = {
            "rms [1,20) i (32,6,13), ii (16,3,6.5), iii (48,9,19.5)": [_f(r[v]) for v in ROMAN[:3]],
            "chattering": [_f(h[v]) for v in ROMAN[:3]],
        }
        larger = r["iii"] <= 1.25 * r["i"] and h["iii"] > h["i"]
        smaller = r["ii"] > r["i"] and h["ii"] < h["i"]
        _two(c, larger, smaller)
        word = {True: "holds", False: "fails"}
        c.detail = f"larger bounds part {word[larger]}, smaller bounds part {word[smaller]}"

    add(Claim("vsa2-bounds", "6.2-3", "VSA Algorithm 2: larger bounds keep the tracking and "
              "chatter more; smaller bounds chatter less and track worse", (4,)),
        [fig(4, v) for v in ROMAN[:3]], vsa2)  # fmt: skip

    add(Claim("vsa3-gamma", "6.2-4", "VSA Algorithm 3: a larger Γ1 chatters less but tracks "
              "worse", (5,)), [fig(5, v) for v in ROMAN[:3]],
        ordering(5, ROMAN[:3], "Γ1=0.2,2,8", True, False))  # fmt: skip

    def comb_g(c, M):
        a, b = fig(6, "i"), fig(6, "ii")
        r1, r2 = M.w(a, "pickup"), M.w(b, "pickup")
        h1, h2 = M.chat(a), M.chat(b)
        c.evidence = {"rms [1,3) Γ1=I, 2I": [_f(r1), _f(r2)], "chattering": [_f(h1), _f(h2)]}
        _two(c, h2 < h1, r2 >= r1)
        c.detail = (
            f"chattering {h1:.4g} -> {h2:.4g} N·m/s, pickup-transient RMS {r1:.4g} -> {r2:.4g} rad"
        )

    add(Claim("combined-gamma", "6.2-5", "Combined law: a larger Γ1 smooths the inputs at a "
              "slight cost in tracking", (6,)), [fig(6, "i"), fig(6, "ii")], comb_g)  # fmt: skip

    def comb_a2(c, M):
        keys = [fig(6, v) for v in ROMAN[:3]]
        r, h = [M.w(k, "whole") for k in keys], [M.chat(k) for k in keys]
        c.evidence = {
            "rms [1,20) i (Alg.3 Γ1=I), ii (Alg.3 Γ1=2I), iii (Alg.2)": [_f(x) for x in r],
            "chattering": [_f(x) for x in h],
        }
        better_track = r[2] < min(r[0], r[1])
        better_smooth = h[2] < min(h[0], h[1])
        c.holds = not better_track and not better_smooth
        c.partial = better_track != better_smooth
        c.detail = (
            f"Algorithm 2 tracks {'better' if better_track else 'no better'} and chatters "
            f"{'less' if better_smooth else 'more'}"
        )

    add(Claim("combined-alg2", "6.2-5", "Combining direct adaptive control with VSA Algorithm 2 "
              "gives no benefit over Algorithm 3", (6,)), [fig(6, v) for v in ROMAN[:3]],
        comb_a2)  # fmt: skip

    def best_ideal(c, M):
        best, chat = {}, {}
        for f in (2, 3, 4, 5, 6):
            keys = [k for k in results if k.startswith(f"fig{f:02d}_")]
            if f == 6:
                keys = [fig(6, "i"), fig(6, "ii")]  # the Algorithm 3 law of the claim
            k = min(keys, key=lambda k: M.w(k, "whole"))
            best[f], chat[f] = M.w(k, "whole"), M.chat(k)
        c.evidence = {f"best rms [1,20) Fig. {f}": _f(v) for f, v in best.items()}
        c.evidence.update({f"its chattering Fig. {f}": _f(v) for f, v in chat.items()})
        c.holds = all(best[6] <= best[f] for f in (2, 3, 4, 5))
        dominated = any(best[f] < best[6] and chat[f] < chat[6] for f in (2, 3, 4, 5))
        c.partial = not c.holds and not dominated
        c.detail = "ranking by tracking: " + " < ".join(
            f"Fig. {f}" for f in sorted(best, key=best.get)
        )

    add(Claim("combined-best-ideal", "6.2", "The combined direct + VSA (Algorithm 3) law "
              "performs best in the ideal case", (2, 3, 4, 5, 6)),
        [fig(f, "i") for f in (2, 3, 4, 5, 6)] + [fig(6, "ii")], best_ideal)  # fmt: skip

    # --- disturbances
    laws = {7: "direct", 8: "vsa1", 9: "vsa2", 10: "vsa3", 11: "combined"}

    def robust_alg3(c, M):
        ratio = {laws[f]: float(np.mean([M.ratio(fig(f, v)) for v in ROMAN[:3]])) for f in laws}
        c.evidence = {f"rms(disturbed)/rms(ideal twin) {law}": _f(v) for law, v in ratio.items()}
        c.holds = min(ratio, key=ratio.get) == "vsa3"
        c.detail = "least degraded: " + min(ratio, key=ratio.get)

    add(Claim("dist-alg3-robust", "6.2 (disturbances)", "VSA Algorithm 3 is the most robust to "
              "the input disturbances", tuple(laws)), [fig(f, v) for f in laws for v in ROMAN[:3]],
        robust_alg3)  # fmt: skip

    def dist_good(c, M):
        trans, steady = {}, {}
        for f in laws:
            keys = [fig(f, v) for v in ROMAN[:3]]
            trans[f] = min(
                math.sqrt(0.5 * (M.w(k, "pickup") ** 2 + M.w(k, "step") ** 2)) for k in keys
            )
            steady[f] = min(M.w(k, "steady") for k in keys)
        c.evidence = {
            "transient rms [1,3)+[10,13), best per figure": {
                f"Fig. {f}": _f(v) for f, v in trans.items()
            },
            "steady rms [7,10)+[17,20), best per figure": {
                f"Fig. {f}": _f(v) for f, v in steady.items()
            },
        }
        t_ok = trans[11] <= GOOD_FACTOR * min(trans.values())
        s_ok = steady[11] <= GOOD_FACTOR * min(steady.values())
        _two(c, t_ok, s_ok)
        c.detail = (
            f"combined within {GOOD_FACTOR:g}× of the best: transient {_yes(t_ok)} "
            f"({trans[11] / min(trans.values()):.2f}× the best), steady {_yes(s_ok)} "
            f"({steady[11] / min(steady.values()):.2f}× the best)"
        )

    add(Claim("dist-combined-best", "6.2 (disturbances)", "The combined law gives good "
              "performance under disturbances, in transient and in steady state", tuple(laws)),
        [fig(f, v) for f in laws for v in ROMAN[:3]], dist_good)  # fmt: skip

    # --- unmodelled dynamics
    lagged = {12: "direct", 13: "vsa1", 14: "vsa2", 15: "vsa3", 16: "combined"}

    def unmod_direct(c, M):
        acc = {}
        for v, eta in zip(ROMAN, ETAS, strict=False):
            k = fig(12, v)
            acc[eta] = M.ok(k) and M.ratio(k) <= ACCEPTABLE_RATIO
        eff = {
            eta: (M.effort(fig(12, v)), M.effort(fig(16, v)))
            for v, eta in zip(ROMAN, ETAS, strict=False)
        }
        c.evidence = {
            f"acceptable (finished, rms ≤ {ACCEPTABLE_RATIO:g}× its ideal twin) at η=0.1,0.15,0.21": [
                acc[e] for e in ETAS
            ],
            "rms(lagged)/rms(ideal twin) direct": [_f(M.ratio(fig(12, v))) for v in ROMAN[:3]],
            "diverged at [s] direct": [M.diverged_at(fig(12, v)) for v in ROMAN[:3]],
            "diverged at [s] combined": [M.diverged_at(fig(16, v)) for v in ROMAN[:3]],
            "rms torque direct vs combined": {str(e): [_f(a), _f(b)] for e, (a, b) in eff.items()},
        }
        threshold = acc[0.1] and not acc[0.15] and not acc[0.21]
        comparable = [
            (v, e)
            for v, e in zip(ROMAN, ETAS, strict=False)
            if M.ok(fig(12, v)) and M.ok(fig(16, v))
        ]
        larger = bool(comparable) and all(eff[e][0] > eff[e][1] for _, e in comparable)
        _two(c, threshold, larger)
        c.detail = (
            f"threshold {'as stated' if threshold else 'differs'}; larger inputs than combined: "
            + (
                _yes(larger)
                if comparable
                else "not comparable (one of the two diverges at every η)"
            )
        )

    add(Claim("unmod-direct", "6.3-1", "Direct adaptive control becomes unacceptable for "
              "η ≥ 0.15 and uses larger inputs than the combined law", (12, 16)),
        [fig(12, v) for v in ROMAN[:3]] + [fig(16, v) for v in ROMAN[:3]], unmod_direct)  # fmt: skip

    def worst_alg1(c, M):
        score = {}
        for f, law in lagged.items():
            keys = [fig(f, v) for v in ROMAN[:3]]
            survived = sum(M.ok(k) for k in keys)
            ratios = [M.ratio(k) for k in keys if M.ok(k)]
            score[law] = (survived, -float(np.mean(ratios)) if ratios else -math.inf)
        c.evidence = {
            f"{law}: survives / mean rms ratio to twin": [s, _f(-r)]
            for law, (s, r) in score.items()
        }
        worst = min(score, key=score.get)
        c.holds = worst == "vsa1"
        c.detail = f"least robust: {worst}"

    add(Claim("unmod-alg1-worst", "6.3-2", "VSA Algorithm 1 is the least robust to unmodelled "
              "dynamics", tuple(lagged)), [fig(f, v) for f in lagged for v in ROMAN[:3]],
        worst_alg1)  # fmt: skip

    def comb_best(c, M):
        wins = []
        for v, eta in zip(ROMAN, ETAS, strict=False):
            vals = {f: M.w(fig(f, v), "whole") for f in lagged}
            c.evidence[f"η={eta:g} rms [1,20) Fig. 12..16"] = [_f(vals[f]) for f in lagged]
            wins.append(min(vals, key=vals.get) == 16 and math.isfinite(vals[16]))
        c.holds = all(wins)
        c.partial = any(wins) and not c.holds
        best_at = ", ".join(f"{e:g}" for e, w in zip(ETAS, wins, strict=False) if w)
        c.detail = f"combined best at η = {best_at}" if best_at else "combined best at no η"

    add(Claim("unmod-combined-best", "6.3-5", "The combined law performs best under unmodelled "
              "dynamics", tuple(lagged)), [fig(f, v) for f in lagged for v in ROMAN[:3]],
        comb_best)  # fmt: skip

    probes = {k: r for k, r in results.items() if k.startswith("probe")}
    for c in claims:
        if c.holds is False:
            c.reason = _reason(c.id, probes)
    return claims


def _reason(cid: str, probes: dict[str, Result]) -> str:
    text = REASONS.get(cid, "")
    frozen, novs = probes.get("probe12_ii"), probes.get("probe16_i")
    if cid in ("unmod-direct", "unmod-combined-best", "unmod-alg1-worst"):
        if frozen is not None:
            text += (
                f" Probe probe12_ii — Fig. 12's direct law at η = 0.15 with Θ̂ frozen at the loaded "
                f"arm's Θ: {frozen.status}"
                + (" through 20 s, so the lagged loop itself is stable and the divergence comes "
                   "from the adaptation." if frozen.ok else ".")
            )  # fmt: skip
        if novs is not None:
            text += (
                f" Probe probe16_i — Fig. 16's combined law at η = 0.1 with its VS part off "
                f"(P_s → 0): {novs.status}"
                + (", so the switching gain is what destabilises the lagged combined law." if novs.ok else ".")
            )  # fmt: skip
    return text


#: The most likely reason when a claim does not hold here (written from the runs' numbers).
REASONS: dict[str, str] = {
    "ideal-kd": (
        "The text does not give Fig. 2's four K_d (I, 4I, 10I, 20I are assumed here). By RMS the "
        "error after the pickup keeps shrinking up to K_d = 10I; K_d = 4I is best in some windows "
        "only (see the metric table); the paper's 'best' may also weigh the inputs, which grow "
        "with K_d."
    ),
    "combined-alg2": (
        "With Algorithm 2 the bounds Θ_s settle near −Θ̄ = −(48, 9, 19.5) instead of decaying to "
        "0, a permanent switching gain: tracking improves, but the inputs chatter over 100 times "
        "more. The paper's argument (Θ_s does not converge to 0) is confirmed; 'no benefit' holds "
        "for the smoothness, not for the tracking."
    ),
    "combined-best-ideal": (
        "With Algorithm 3 the leakage Γ1 drives Θ_s to 0 after the transient, so the combined law "
        "settles to the direct law with the same K_d; VSA Algorithm 2 with bounds close to the "
        "true parameters (Fig. 4 i) and the direct law with a larger K_d track better, at the "
        "price of more chattering."
    ),
    "dist-alg3-robust": (
        "The disturbances of (83) are a few N·m against about 100 N·m of payload torque: with "
        "matched twins every law's error changes by a few percent, and the ranking is decided by "
        "small differences."
    ),
    "dist-combined-best": (
        "After its transient the combined law behaves like the direct law with K_d = 4I; VSA "
        "Algorithm 2 with near-true bounds (Fig. 9) has the smallest transient error."
    ),
    "unmod-direct": (
        "The direct law diverges for η ≥ 0.15 as the paper says (see the times of divergence); "
        "the input comparison cannot be made where the combined law diverges too."
    ),
    "unmod-alg1-worst": (
        "VSA Algorithm 1 with δ = 0.1 survives η = 0.1; the least robust law here is the combined "
        "law, which diverges at every η."
    ),
    "unmod-combined-best": (
        "The combined law diverges at every η (at the reference step at t ≈ 10.3 s for η = 0.1 "
        "and 0.15); a smoother switching (δ = 0.1 or 1) diverges the same way. The most robust "
        "law here is VSA Algorithm 2 with the bounds (32, 6, 13). The paper gives no integration "
        "details for (84), which may explain the difference."
    ),
}
