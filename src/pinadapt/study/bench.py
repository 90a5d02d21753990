"""``pinadapt bench``: which law to trust on my arm — every law under each realistic effect.

```python
from pinadapt.study.bench import bench
b = bench("ur5", out="bench_ur5")  # every law × scenario, 10 s; 3 seeds where a seed matters
b.report_path, b.ranking[:3]
```

Each scenario is the payload pickup plus one effect of :mod:`pinadapt.sim.realism` (``pickup``
alone, ``pickup+lag``, ``pickup+encoders`` …), on the arm's own reference
(:func:`pinadapt.sim.realism.arm_reference`). Runs go through the sweep machinery
(:func:`pinadapt.study.sweep.sweep`): one Parquet row per run in ``out/table/``, resumable after a
kill, any ``concurrent.futures.Executor`` (Dask's for a cluster). ``out/report.md`` ranks the
laws per scenario and overall with the numbers, and ends with a recommendation that follows
from them; ``out/heatmap.png`` (law × scenario, diverged runs marked) and ``out/laws.png``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pinadapt.control.adaptation import ADAPTATIONS
from pinadapt.errors import ParameterError, UnknownNameError, known_names_message
from pinadapt.sim.engines import ENGINES
from pinadapt.sim.realism import REALISM

__all__ = ["DEFAULT_SCENARIOS", "BenchResult", "bench", "write_report"]

#: the pickup alone, then the pickup with each other effect
DEFAULT_SCENARIOS: tuple[str, ...] = (
    "pickup",
    *(f"pickup+{n}" for n in REALISM if n not in ("pickup", "saturation")),
)
#: a law its drives clip in more than this share of a scenario's samples (one in twenty) needs
#: more than they give: it is not recommended (a law clipped now and then by noise spikes, and
#: tracking, is; one held by the clip is not)
SATURATION_SHARE = 0.05
SEVERE = "pickup+lag-severe"
#: a run whose largest error after the pickup exceeds this [rad], half a turn, ran away: it
#: finished, but it is no survivor and counts as a failure of its law in that scenario
RUNAWAY = math.pi


@dataclass
class BenchResult:
    out: Path | None
    rows: list[dict]
    ranking: list[tuple[str, float]]  # (law, mean rank over the scenarios), best first
    recommendation: str
    report_path: Path | None = None
    #: the law (variant) the bench recommends; None when every law went wrong somewhere
    recommended: str | None = None


def _scenario_list(text: str) -> list[str]:
    names = [n for n in text.split("+") if n]
    for n in names:
        if n not in REALISM and n != "ideal":
            raise UnknownNameError(known_names_message("realism scenario", n, REALISM))
    return names


def bench(
    robot: object = "ur5",
    *,
    laws: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    seeds: int = 3,
    T: float = 10.0,
    engine: str | Sequence[str] = "pinocchio",
    adaptation: str | Sequence[str] | None = None,
    payload_max: float | None = None,
    armature: object = None,
    lock: Sequence[str] | None = None,
    unknown: object = None,
    effort_limit: object = None,
    out: str | Path | None = None,
    executor: Executor | None = None,
    jobs: int | None = None,
    progress: bool = True,
) -> BenchResult:
    """Run every law × scenario × seed on ``robot`` and rank the laws (see the module doc).

    ``scenarios``: names like ``"pickup+lag"`` (effects joined by ``+``; default
    :data:`DEFAULT_SCENARIOS`); ``adaptation``: the rule of the laws that adapt physical
    parameters (the others ignore it; default each law's own, see
    :func:`pinadapt.default_options`), or several (a list, or names joined by commas):
    then each such law runs with each rule and is ranked as ``law [rule]`` beside the others
    (the laws without physical parameters run once); ``engine``: likewise one engine or several
    (``law @engine``); ``seeds``: runs per law and scenario whose effects are seeded (the
    seed draws the noise, the model error and the arm loop's lost commands,
    :data:`pinadapt.sim.realism.SEEDED`; a scenario without them runs once);
    ``payload_max`` [kg]: the payload every scenario picks up and every law's defaults are built
    for (default the arm's rated payload, else 20 % of its moving mass);
    ``armature`` [kg m²]: the drives' rotor inertia, one number or one per joint (see
    :func:`pinadapt.load_robot`; a URDF has none, and on a light wrist it decides the verdicts).
    ``robot``: a name, a URDF path or a loaded :class:`~pinadapt.Robot` (its file, locked
    joints and armature are what the runs load); ``lock``: joints to hold at their reference
    position (a gripper's fingers); ``unknown``: the unknown parameters of every law (as
    :func:`pinadapt.make_controller` takes them; default the end body's ten);
    ``effort_limit`` [N·m]: the drives' torque limits, one number or one per joint (default the
    URDF's), at which every scenario clips the torque.
    """
    from pinadapt.control.factory import LAWS
    from pinadapt.model.loading import load_robot
    from pinadapt.model.robot import Robot
    from pinadapt.results import jsonable
    from pinadapt.sim.realism import is_seeded
    from pinadapt.study.sweep import sweep

    if isinstance(robot, Robot):  # the runs load it again in their workers: by file
        if robot.urdf_path is None:
            raise ParameterError(
                f"robot {robot.name!r} was not loaded from a URDF file: bench needs a name or a "
                "path its runs can load"
            )
        if lock is None and robot.locked_joints:
            lock = list(robot.locked_joints)
        if armature is None and np.any(robot.model.armature):
            armature = np.asarray(robot.model.armature, dtype=float).tolist()
        if effort_limit is None and not np.array_equal(
            robot.effort_limit, load_robot(robot.urdf_path, lock_joints=lock or ()).effort_limit
        ):
            effort_limit = robot.effort_limit.tolist()  # the user's, set on the loaded Robot
        robot = str(robot.urdf_path)
    robot = str(robot)
    laws = list(laws) if laws is not None else list(LAWS)
    for law in laws:
        if law not in LAWS:
            raise UnknownNameError(known_names_message("law", law, list(LAWS)))
    scenarios = list(scenarios) if scenarios is not None else list(DEFAULT_SCENARIOS)
    realism = [_scenario_list(s) for s in scenarios]
    if int(seeds) < 1:
        raise ParameterError(f"seeds must be a whole number >= 1, got {seeds!r}")
    if not (isinstance(T, (int, float)) and math.isfinite(T) and T > 1.0):
        raise ParameterError(f"T must be more than the pickup time 1 s, got {T!r}")
    rules = _names(adaptation, "adaptation", ADAPTATIONS)
    engines = _names(engine, "engine", ENGINES) or ["pinocchio"]
    base: dict = {"robot": robot, "T": float(T), "reference": "arm"}
    if lock:
        base["lock"] = [str(j) for j in lock]
    if unknown is not None:
        base["unknown"] = jsonable(unknown)
    robot_obj = load_robot(robot, armature=armature, lock_joints=lock or ())  # a clear error now
    if armature is not None:
        base["armature"] = jsonable(armature)
    if effort_limit is not None:
        robot_obj = robot_obj.with_effort_limit(effort_limit)  # a clear error now
        base["effort_limit"] = robot_obj.effort_limit.tolist()
    if payload_max is not None:
        from pinadapt.sim.realism import positive_mass

        m = positive_mass(payload_max, "payload_max")
        base["payload_mass"] = float(m)
        base["gains"] = {"payload_max": float(m)}
    adapting = [law for law in laws if "adaptation" in LAWS[law].options]
    rows: list[dict] = []
    for eng in engines:
        for i, rule in enumerate(rules or [None]):
            # the first rule runs every law; the others only the laws it changes
            group = laws if i == 0 else adapting
            if not group:
                continue
            variant = {**base, "engine": eng}
            if rule is not None:
                variant["adaptation"] = rule
            # a seed varies only the seeded effects: a scenario without one runs once
            found = []
            for seeded, seed_list in ((False, [0]), (True, list(range(int(seeds))))):
                part = [r for r in realism if is_seeded(r) == seeded]
                if part:
                    s = sweep(
                        variant,
                        grid={"law": group, "realism": part, "seed": seed_list},
                        out=out,
                        executor=executor,
                        workers=jobs,
                        progress=progress,
                    )
                    found += s.rows()
            order = {"+".join(r) or "ideal": i for i, r in enumerate(realism)}
            found.sort(key=lambda row: (group.index(row["law"]), order[_scenario_of(row)]))
            for row in found:
                label = row["law"]
                if len(rules) > 1 and row["law"] in adapting:
                    label += f" [{rule}]"
                if len(engines) > 1:
                    label += f" @{eng}"
                rows.append({**row, "variant": label})
    labels = list(dict.fromkeys(r["variant"] for r in rows))
    out_path = Path(out) if out is not None else None
    names = ["+".join(r) for r in realism]
    ranking, recommendation, best = _rank(rows, labels, names)
    if len(engines) > 1:
        # what to run on the arm does not depend on the simulator: the recommendation pools
        # each law's runs on every engine (a divergence on either counts)
        pooled = [{**r, "variant": r["variant"].rsplit(" @", 1)[0]} for r in rows]
        _, recommendation, best = _rank(
            pooled, list(dict.fromkeys(_label(r) for r in pooled)), names
        )
        recommendation += " (Pooled over the engines " + ", ".join(engines) + ".)"
    result = BenchResult(out_path, rows, ranking, recommendation, recommended=best)
    if out_path is not None:
        result.report_path = write_report(
            result,
            robot,
            float(T),
            int(seeds),
            ", ".join(engines),
            rules,
            payload_max,
            armature,
            effort_limit=effort_limit,
            robot_obj=robot_obj,
        )
    return result


def _names(value, what: str, known) -> list[str]:
    """One name, several (a sequence, or joined by commas) or None: a list, each checked."""
    if value is None:
        return []
    items = value.split(",") if isinstance(value, str) else list(value)
    names = [str(v).strip() for v in items if str(v).strip()]
    for n in names:
        if n not in known:
            raise UnknownNameError(known_names_message(what, n, known))
    if len(set(names)) != len(names):
        raise ParameterError(f"{what}: each name once, got {names}")
    return names


def _label(row: dict) -> str:
    """The row's law, with its rule and engine when the bench compared several."""
    return row.get("variant") or row["law"]


def _scenario_of(row: dict) -> str:
    import json

    v = row.get("realism")
    names = json.loads(v) if isinstance(v, str) else v
    return "+".join(names) if names else "ideal"


def _cells(rows, laws, scenarios):
    """(law, scenario) -> summary of its seeds."""
    cells = {}
    for law in laws:
        for sc in scenarios:
            rs = [r for r in rows if _label(r) == law and _scenario_of(r) == sc]
            ok = [r for r in rs if r["status"] == "ok"]

            def mean(key, ok=ok):
                vals = [float(r[key]) for r in ok if r.get(key) is not None and np.isfinite(r[key])]
                return float(np.mean(vals)) if vals else math.nan

            joints = [r.get("worst_joint") for r in ok if r.get("worst_joint")]
            cells[law, sc] = {
                "runs": len(rs),
                "diverged": sum(r["status"] == "diverged" for r in rs),
                "failed": sum(r["status"] in ("failed", "error") for r in rs),
                "ran_away": sum(
                    r["status"] == "ok"
                    and np.isfinite(r.get("max_after_payload", math.nan))
                    and float(r["max_after_payload"]) > RUNAWAY
                    for r in rs
                ),
                "diverged_at": [
                    round(float(r["diverged_at"]), 2)
                    for r in rs
                    if r["status"] == "diverged" and np.isfinite(r.get("diverged_at", math.nan))
                ],
                "rms": mean("rms_after_payload"),
                "worst": mean("worst_joint_rms"),
                "worst_joint": max(set(joints), key=joints.count) if joints else "",
                "max": mean("max_after_payload"),
                "settling": mean("settling_time"),
                "effort": mean("effort_rms"),
                "peak_ratio": mean("effort_peak_ratio"),
                "demand": max(
                    (
                        float(r["effort_demand_ratio"])
                        for r in rs
                        if np.isfinite(r.get("effort_demand_ratio", math.nan))
                    ),
                    default=math.nan,
                ),
                "saturated": max(
                    (
                        float(r["saturated_share"])
                        for r in rs
                        if np.isfinite(r.get("saturated_share", math.nan))
                    ),
                    default=math.nan,
                ),
                "chattering": mean("chattering"),
                "mass_error": mean("mass_error"),
            }
    return cells


def _score(cell) -> float:
    """Lower is better: a law that diverges or fails in any seed ranks after every law that
    does not (the RMS error after the pickup otherwise)."""
    return math.inf if _bad(cell) or not np.isfinite(cell["rms"]) else cell["rms"]


def _bad(cell) -> int:
    """The runs of a cell that diverged, failed or ran away."""
    return cell["diverged"] + cell["failed"] + cell["ran_away"]


def _what_went_wrong(cell) -> str:
    parts = [
        f"{cell[k]} {word}"
        for k, word in (("diverged", "diverged"), ("failed", "failed"), ("ran_away", "ran away"))
        if cell[k]
    ]
    return ", ".join(parts) + f" of {cell['runs']}"


def _rank(rows, laws, scenarios):
    cells = _cells(rows, laws, scenarios)
    ranks = {law: [] for law in laws}
    for sc in scenarios:
        # 1 + the number of laws better by more than rounding (1e-6 relative): ties (the two
        # engines' runs agree to ~1e-12, every law that diverged) share a rank
        scores = {law: _score(cells[law, sc]) for law in laws}
        for law in laws:
            ranks[law].append(1 + sum(v < scores[law] * (1 - 1e-6) for v in scores.values()))
    ranking = sorted(((law, float(np.mean(r))) for law, r in ranks.items()), key=lambda x: x[1])
    beyond = {law: _beyond_drives(cells, law, scenarios) for law, _ in ranking}
    robust = [
        law
        for law, _ in ranking
        if beyond[law] is None
        and all(_bad(cells[law, sc]) == 0 for sc in scenarios if sc != SEVERE)
    ]
    if robust:
        best = robust[0]
        rms = np.nanmean([cells[best, sc]["rms"] for sc in scenarios if sc != SEVERE])
        text = (
            f"Run `{best}`: no run of it diverged, failed or ran away outside the severe lag, and "
            "it has the best mean rank "
            f"({dict(ranking)[best]:.1f} over {len(scenarios)} scenarios; mean RMS error after "
            f"the pickup {rms:.4g} rad)."
        )
        if len(robust) > 1:
            text += f" Next: `{robust[1]}` (mean rank {dict(ranking)[robust[1]]:.1f})."
            order = [law for law, _ in ranking]
            skipped = [
                law
                for law in order[order.index(robust[0]) + 1 : order.index(robust[1])]
                if beyond[law] is None
            ]
            if skipped:
                text += (
                    " Passed over between them: "
                    + "; ".join(f"`{law}` ({_why_not(cells, law, scenarios)})" for law in skipped)
                    + "."
                )
    else:
        text = (
            "Every law diverged, or needed more torque than the drives give, in some scenario "
            "other than the severe lag: see the tables."
        )
    ahead = [law for law, _ in ranking]
    if robust:  # the laws ranked ahead of the recommended one
        ahead = ahead[: ahead.index(robust[0])]
    refused = [(law, beyond[law]) for law in ahead if beyond[law] is not None]
    if robust:  # ranked ahead of the recommended law, without a drive limit: runs went wrong
        refused += [(law, _why_not(cells, law, scenarios)) for law in ahead if beyond[law] is None]
    if refused:
        text += (
            " Not recommended although ranked ahead: "
            + "; ".join(f"`{law}` ({why})" for law, why in refused)
            + "."
        )
    if SEVERE in scenarios:
        survivors = [law for law in laws if _bad(cells[law, SEVERE]) == 0]
        text += " Under the severe lag (η = 0.1 s) " + (
            f"only {', '.join(survivors)} {'survives' if len(survivors) == 1 else 'survive'} "
            "(no run diverged, failed or ran away past "
            f"{RUNAWAY:.3g} rad)."
            if survivors
            else f"no law survives (each diverged, failed or ran away past {RUNAWAY:.3g} rad)."
        )
    return ranking, text, (robust[0] if robust else None)


def _why_not(cells, law, scenarios) -> str:
    """Why a law ranked well is not recommended: the scenarios in which runs went wrong."""
    bad = [
        f"{sc}: {_what_went_wrong(cells[law, sc])}"
        for sc in scenarios
        if sc != SEVERE and _bad(cells[law, sc])
    ]
    return "; ".join(bad) if bad else "no finished run in some scenario"


def _assumption_text(robot, armature) -> str:
    """What the report's arm assumes that a real arm may not: no drive inertia in its URDF,
    joints whose default feedback the sampled-data cap cuts (with the numbers)."""
    if robot is None:
        return ""
    from pinadapt.control.defaults import capped_joints

    out = ""
    if armature is None and not np.any(robot.model.armature):
        out += (
            " The URDF has no drive inertia (armature): a real drive adds its rotor's reflected "
            "inertia, which decides the verdicts on a light wrist (bench with armature=...)."
        )
    cut = capped_joints(robot)
    if cut:
        out += (
            " The sampled-data cap cuts the default feedback of "
            + ", ".join(f"{j} (K {k:.3g} of {t:.3g})" for j, t, k in cut)
            + "."
        )
    return out


def _beyond_drives(cells, law, scenarios) -> str | None:
    """Why ``law`` needs more than the drives give (clipped in more than SATURATION_SHARE of
    some scenario's samples, the severe lag aside), with the numbers; None when it does not."""
    worst = None
    for sc in scenarios:
        c = cells[law, sc]
        if sc != SEVERE and np.isfinite(c["saturated"]) and c["saturated"] > SATURATION_SHARE:
            if worst is None or c["saturated"] > worst[1]["saturated"]:
                worst = (sc, c)
    if worst is None:
        return None
    sc, c = worst
    return (
        f"it commanded {c['demand']:.3g}× the effort limit and its drives clipped it in "
        f"{100 * c['saturated']:.3g} % of the samples under {sc}"
    )


def _fmt(x) -> str:
    if isinstance(x, float):
        return "—" if not math.isfinite(x) else f"{x:.3g}"
    return str(x)


def summary_table(rows: list[dict]) -> str:
    """Law × scenario: the mean RMS error after the pickup [rad] (× where a seed diverged,
    failed or ran away), the laws in the order of their mean rank."""
    laws = list(dict.fromkeys(_label(r) for r in rows))
    scenarios = list(dict.fromkeys(_scenario_of(r) for r in rows))
    cells = _cells(rows, laws, scenarios)
    ranking, _, _ = _rank(rows, laws, scenarios)
    short = [sc.replace("pickup+", "+") for sc in scenarios]
    lines = ["| law | " + " | ".join(short) + " |", "|---" * (len(scenarios) + 1) + "|"]
    for law, _ in ranking:
        cs = [cells[law, sc] for sc in scenarios]
        lines.append(
            f"| {law} | " + " | ".join("×" if _bad(c) else f"{c['rms']:.3g}" for c in cs) + " |"
        )
    return "\n".join(lines)


def _rules_text(adaptation) -> str:
    rules = [adaptation] if isinstance(adaptation, str) else list(adaptation or [])
    if not rules:
        return (
            ", each law's default adaptation (the paper's gradient; projection for the "
            "indirect law, whose Theorem 3 needs D̂⁻¹ bounded)"
        )
    if len(rules) == 1:
        return f", adaptation {rules[0]!r} for the laws that adapt physical parameters"
    return (
        ", each law that adapts physical parameters once with each adaptation rule ("
        + ", ".join(repr(r) for r in rules)
        + "; ranked as `law [rule]`, `adaptation=...` in make_controller, `--adaptation` in "
        "the CLI), the others once"
    )


def _seeds_text(scenarios: list[str], seeds: int) -> str:
    """What the seeds of the report's runs vary, and which scenarios ran once."""
    from pinadapt.sim.realism import SEEDED, is_seeded

    once = [sc for sc in scenarios if not is_seeded(sc)]
    what = "the noise, the model error's factors and the arm loop's lost commands"
    if seeds == 1:
        return f"one seed each (a seed draws {what})"
    if not once:
        return f"{seeds} seeds each (a seed draws {what})"
    return (
        f"{seeds} seeds of each scenario with a seeded effect ({', '.join(SEEDED)}: a seed "
        f"draws {what}), one run of each without (a seed changes nothing there: "
        f"{', '.join(once)})"
    )


def write_report(
    result: BenchResult,
    robot: str,
    T: float,
    seeds: int,
    engine: str,
    adaptation,
    payload_max: float | None = None,
    armature: object = None,
    *,
    effort_limit: object = None,
    robot_obj=None,
):
    """``report.md``, ``heatmap.png`` and ``laws.png`` in the bench's folder."""
    out = result.out
    rows = result.rows
    laws = list(dict.fromkeys(_label(r) for r in rows))
    scenarios = list(dict.fromkeys(_scenario_of(r) for r in rows))
    cells = _cells(rows, laws, scenarios)
    kind = "laws" if len(laws) == len({r["law"] for r in rows}) else "law variants"
    engines = f"{engine} engines (`law @engine`)" if "," in engine else f"{engine} engine"
    lines = [
        f"# Which law on {robot}? — pinadapt bench",
        "",
        f"{len(rows)} runs of {T:g} s: {len(laws)} {kind} × {len(scenarios)} scenarios on the "
        f"{engines}, {_seeds_text(scenarios, seeds)}"
        + _rules_text(adaptation)
        + ". Reference: the arm's own multi-sine from rest (velocities within 30 % of the URDF "
        "limits); every scenario picks up "
        + (
            f"a {payload_max:g} kg payload (the laws' defaults built for it)"
            if payload_max is not None
            else "the rated payload"
        )
        + " at t = 1 s"
        + (
            ""
            if armature is None
            else f"; the drives' rotor inertia (armature) {np.asarray(armature).tolist()} kg m²"
        )
        + ". Every scenario clips the torque at the drives' limits ("
        + ("the given effort limits" if effort_limit is not None else "the URDF's effort limits")
        + f"); a law its drives clipped in more than {100 * SATURATION_SHARE:g} % of a "
        "scenario's samples (the severe lag aside) needs more than they give and is not "
        "recommended. Means over the seeds that finished; a law with a run that diverged, "
        f"failed (a non-finite torque, an error) or ran away (an error past {RUNAWAY:.3g} rad after "
        "the pickup) ranks after every law without one in that scenario."
        + _assumption_text(robot_obj, armature),
        "",
        "## Recommendation",
        "",
        result.recommendation,
        "",
        "## Mean RMS error after the pickup [rad] (× a run diverged, failed or ran away)",
        "",
        summary_table(rows),
        "",
        "## Overall ranking (mean rank over the scenarios)",
        "",
        "| rank | law | mean rank | runs that went wrong (scenario: what, diverged at t [s]) |",
        "|---|---|---|---|",
    ]
    for i, (law, mean_rank) in enumerate(result.ranking, 1):
        div = "; ".join(
            f"{sc}: {_what_went_wrong(cells[law, sc])}"
            + (f", at {cells[law, sc]['diverged_at']}" if cells[law, sc]["diverged_at"] else "")
            for sc in scenarios
            if _bad(cells[law, sc])
        )
        lines.append(f"| {i} | {law} | {mean_rank:.1f} | {div or 'none'} |")
    head = (
        "| law | RMS after pickup [rad] | worst joint (RMS) | max error | settling [s] | "
        "RMS τ | commanded peak τ / limit | clipped [% of samples] | chattering | "
        "payload mass error [share of the true] | diverged / failed / ran away |"
    )
    for sc in scenarios:
        lines += ["", f"## {sc}", "", head, "|---" * 11 + "|"]
        for law in sorted(laws, key=lambda law, sc=sc: _score(cells[law, sc])):
            c = cells[law, sc]
            div = f"{c['diverged']} / {c['failed']} / {c['ran_away']} of {c['runs']}" + (
                f", diverged at {c['diverged_at']} s" if c["diverged_at"] else ""
            )
            lines.append(
                f"| {law} | {_fmt(c['rms'])} | {c['worst_joint']} ({_fmt(c['worst'])}) | "
                f"{_fmt(c['max'])} | {_fmt(c['settling'])} | {_fmt(c['effort'])} | "
                f"{_fmt(c['demand'])} | {_fmt(100 * c['saturated'])} | "
                f"{_fmt(c['chattering'])} | {_fmt(c['mass_error'])} | "
                f"{div} |"
            )
    lines += _engine_lines(cells, laws, scenarios)
    lines += _riding_lines(rows)
    lines += [
        "",
        "Figures: `heatmap.png` (mean RMS error after the pickup, law × scenario, × = a run "
        "diverged, failed or ran away), `laws.png`. Every run's row: `table/` (Parquet), every Result: `runs/`.",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    _plots(cells, [law for law, _ in result.ranking], scenarios, out)  # best first
    return path


def _riding_lines(rows) -> list[str]:
    """The runs whose estimate sat at a bound for most of the run, and the runs whose
    projection ran out of its work in some steps (each law and scenario once, with the seeds)."""
    riding: dict[tuple[str, str, str], list] = {}
    misses: dict[tuple[str, str], float] = {}
    for r in rows:
        key = (_label(r), _scenario_of(r))
        text = r.get("riding") or ""
        if isinstance(text, str) and text:
            riding.setdefault((*key, text), []).append(r.get("seed"))
        m = r.get("budget_misses")
        if m is not None and np.isfinite(m) and m > 0:
            misses[key] = misses.get(key, 0.0) + float(m)
    out = []
    if riding:
        out += ["", "## Estimates that rode a bound", ""]
        out += [
            f"- {law}, {sc} (seeds {sorted(s for s in seeds if s is not None)}): {text}"
            for (law, sc, text), seeds in riding.items()
        ]
    if misses:
        out += [
            "",
            "## Steps whose projection ran out of its work (took a closed-form point of the set)",
            "",
        ]
        out += [f"- {law}, {sc}: {int(n)} steps over the seeds" for (law, sc), n in misses.items()]
    return out


def _engine_lines(cells, laws, scenarios) -> list[str]:
    """With several engines: per law, how far the engines' numbers are apart, and the
    scenarios where one diverged and another did not."""
    groups: dict[str, list[str]] = {}
    for law in laws:
        base = law.rpartition(" @")[0]
        if base:
            groups.setdefault(base, []).append(law)
    if not groups:
        return []
    out = [
        "",
        "## Engines",
        "",
        "The same runs on each engine: the largest relative difference of the mean RMS error "
        "after the pickup over the scenarios where every engine finished, and the scenarios "
        "where the verdicts differ (diverged on one engine, not on another).",
        "",
        "| law | largest relative difference | verdicts differ |",
        "|---|---|---|",
    ]
    for base, members in groups.items():
        diff, split = 0.0, []
        for sc in scenarios:
            cs = [cells[m, sc] for m in members]
            bad = [_bad(c) > 0 for c in cs]
            if any(bad) and not all(bad):
                split.append(sc)
            vals = [c["rms"] for c in cs]
            if not any(bad) and all(np.isfinite(vals)) and max(vals) > 0:
                diff = max(diff, (max(vals) - min(vals)) / max(vals))
        out.append(f"| {base} | {diff:.2g} | {', '.join(split) or 'none'} |")
    return out


def _plots(cells, laws, scenarios, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Z = np.array([[cells[law, sc]["rms"] for sc in scenarios] for law in laws])
    fig, ax = plt.subplots(figsize=(1.1 * len(scenarios) + 3, 0.45 * len(laws) + 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        im = ax.imshow(np.log10(Z), cmap="viridis_r", aspect="auto")
    ax.set_xticks(
        range(len(scenarios)),
        [s.replace("pickup+", "+") for s in scenarios],
        rotation=40,
        ha="right",
    )
    ax.set_yticks(range(len(laws)), laws)
    for i, law in enumerate(laws):
        for j, sc in enumerate(scenarios):
            c = cells[law, sc]
            txt = "×" if _bad(c) else f"{c['rms']:.2g}"
            ax.text(
                j, i, txt, ha="center", va="center", fontsize=7, color="r" if txt == "×" else "w"
            )
    fig.colorbar(im, ax=ax, label="log10 RMS error after pickup [rad]")
    ax.set_title("pinadapt bench: RMS error after the pickup (× diverged, failed or ran away)")
    fig.tight_layout()
    fig.savefig(out / "heatmap.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 0.4 * len(laws) + 1.5))
    means = [np.nanmean([cells[law, sc]["rms"] for sc in scenarios]) for law in laws]
    ax.barh(laws, means, color="C0")
    ax.set_xscale("log")
    ax.set_xlabel("mean RMS error after the pickup over the scenarios that finished [rad]")
    fig.tight_layout()
    fig.savefig(out / "laws.png", dpi=110)
    plt.close(fig)
