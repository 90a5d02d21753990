"""Sweeps and Monte Carlo studies: many ``simulate`` runs from one base, on any Executor.

```python
from pinadapt.study.sweep import sweep
s = sweep({"law": "combined", "T": 5.0},
          grid={"gains.Gamma_1": [0.5, 1, 2], "payload_mass": [10, 20, 30]},
          out="sweep1")
s.rows()          # one dict per run: options, status, metrics
```

Options of a run (the base, then the grid point, then the random sample):

=====================  =============================================================
``robot``              URDF path or robot name (default ``"two-link"``)
``law``                a law of :func:`pinadapt.list_laws` (default ``"combined"``)
``gains``              a mapping of gains/options for ``make_controller``; single gains
                       are swept as ``"gains.NAME"``
``unknown``,           unknown parameters (see Parameters)
``friction``
``scenario``           ``"ideal"``, ``"disturbance"`` or ``"unmodelled"`` (§6)
``eta``                actuator time constant for ``"unmodelled"`` [s]
``disturbance_scale``  factor on every coefficient of the (83) schedule
``payload_mass``       [kg]: on the reference arm the §6 payload scaled to this mass,
                       elsewhere a point mass at ``payload_com`` on ``payload_body``
``payload_time``       pickup time [s] (default 1)
``T``, ``dt``          duration and sample time [s]
``seed``               seed of the reference (multi-sine off the reference arm)
``adaptation``         ``"gradient"`` (the paper's), ``"projection"`` or ``"bregman"``
                       (see :mod:`pinadapt.control.adaptation`); its bounds are gains:
                       ``gains.theta_max``, ``gains.payload_max`` …; default the law's
                       own (gradient; projection for the indirect law off the
                       reference arm)
``engine``             ``"pinocchio"`` (default) or ``"mujoco"``: what integrates the
                       plant (:mod:`pinadapt.sim.engines`)
``realism``            scenario names of :data:`pinadapt.sim.realism.REALISM` (a list, or one
                       name, ``"ideal"`` for none) in place of ``scenario``/``payload_*``;
                       ``seed`` seeds them (noise, the model error)
``reference``          ``"arm"``: :func:`pinadapt.sim.realism.arm_reference` (velocity-limited,
                       from rest); default the §6 model on the reference arm, else a multi-sine
``armature``           the drives' rotor inertia [kg m²], one number or one per joint
                       (``load_robot(..., armature=)``); default none, the URDF's arm
``lock``               joints held at their reference position (``load_robot(...,
                       lock_joints=)``: a gripper's fingers, say); default none
``effort_limit``       the drives' torque limits [N·m], one number or one per joint
                       (:meth:`Robot.with_effort_limit`); default the URDF's
=====================  =============================================================

``samples`` draws N runs from distributions — ``("uniform", lo, hi)``, ``("loguniform", lo,
hi)``, ``("normal", mean, std)``, ``("choice", [..])``, ``("randint", lo, hi)`` — run i with
``numpy.random.default_rng([seed, i])``, so every run is reproducible alone; with a grid, every
grid point gets the N samples.

On disk (``out``): ``table/`` holds one Parquet file per finished run (read them together with
:func:`read_table`; ``table.parquet`` is written merged at the end) and ``runs/<run_id>/`` each
run's Result, written by the worker that ran it (on a cluster, ``out`` must be shared). A
run's id is a hash of its options: an interrupted sweep restarted on the same folder skips
every run whose row is there, so it never runs one twice nor loses one. A run that raises is a
row with status ``"error"`` and its message; one that diverges, a row with status
``"diverged"``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
import traceback
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt.errors import (
    BoundWarning,
    ParameterError,
    UnknownNameError,
    known_names_message,
    riding_message,
)
from pinadapt.results import jsonable
from pinadapt.study.parallel import run_all

__all__ = ["SweepResult", "expand", "read_table", "run_one", "sweep"]

KEYS = (
    "robot",
    "law",
    "gains",
    "unknown",
    "friction",
    "scenario",
    "eta",
    "disturbance_scale",
    "payload_mass",
    "payload_com",
    "payload_body",
    "payload_time",
    "T",
    "dt",
    "seed",
    "adaptation",
    "engine",
    "realism",
    "reference",
    "armature",
    "lock",
    "effort_limit",
)
#: keys with a default that is left out of a run's options (and so of its id) unless set, so
#: that adding them kept the ids of earlier sweeps
OPTIONAL = {
    "adaptation": None,
    "engine": "pinocchio",
    "realism": None,
    "reference": None,
    "armature": None,
    "lock": None,
    "effort_limit": None,
}
DEFAULTS: dict[str, Any] = {
    "robot": "two-link",
    "law": "combined",
    "gains": {},
    "unknown": None,
    "friction": False,
    "scenario": "ideal",
    "eta": 0.1,
    "disturbance_scale": 1.0,
    "payload_mass": None,
    "payload_com": [0.0, 0.0, 0.0],
    "payload_body": None,
    "payload_time": 1.0,
    "T": 20.0,
    "dt": 0.002,
    "seed": 0,
}
METRICS = (
    "rms_error",
    "max_error",
    "rms_after_payload",
    "max_after_payload",
    "rms_steady",
    "settling_time",
    "effort_rms",
    "effort_peak",
    "chattering",
    "param_error",
)
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "choice", "randint")


def _check_key(key: str) -> None:
    if key.startswith("gains.") and len(key) > 6:
        return
    if key not in KEYS:
        raise UnknownNameError(known_names_message("sweep option", key, (*KEYS, "gains.NAME")))


def _set(opts: dict, key: str, value: Any) -> None:
    _check_key(key)
    if key.startswith("gains."):
        opts["gains"] = {**opts.get("gains", {}), key[6:]: value}
    else:
        opts[key] = value


def _check_distribution(spec: Any, key: str) -> None:
    """A clear error for a distribution that cannot be drawn from."""
    if not isinstance(spec, (list, tuple)) or not spec or spec[0] not in DISTRIBUTIONS:
        raise ParameterError(
            f"sample {key!r} must be (distribution, ...) with a distribution of {DISTRIBUTIONS}, got {spec!r}"
        )
    kind, args = spec[0], list(spec[1:])
    if kind == "choice":
        if len(args) != 1 or not isinstance(args[0], (list, tuple)) or not args[0]:
            raise ParameterError(f"sample {key!r}: choice takes one non-empty list, got {spec!r}")
        return
    if len(args) != 2 or not all(
        isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args
    ):
        raise ParameterError(f"sample {key!r}: {kind} takes two finite numbers, got {spec!r}")
    lo, hi = args
    if kind in ("uniform", "loguniform", "randint") and not lo < hi:
        raise ParameterError(f"sample {key!r}: {kind} needs lo < hi, got lo = {lo}, hi = {hi}")
    if kind == "loguniform" and lo <= 0:
        raise ParameterError(f"sample {key!r}: loguniform needs lo > 0, got {lo}")
    if kind == "normal" and hi < 0:
        raise ParameterError(f"sample {key!r}: normal needs a standard deviation >= 0, got {hi}")


def _draw(spec: Any, rng: np.random.Generator, key: str) -> Any:
    _check_distribution(spec, key)
    kind, args = spec[0], spec[1:]
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
    if kind == "normal":
        return float(rng.normal(args[0], args[1]))
    if kind == "randint":
        return int(rng.integers(args[0], args[1]))
    choices = list(args[0])
    return jsonable(choices[int(rng.integers(len(choices)))])


def run_id(opts: Mapping) -> str:
    text = json.dumps(jsonable(dict(opts)), sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def expand(
    base: Mapping | None = None,
    grid: Mapping[str, Sequence] | None = None,
    samples: Mapping | None = None,
) -> list[dict]:
    """Every run's full options (with ``index`` and the swept ``varied`` keys), in order."""
    opts0 = {k: jsonable(v) for k, v in DEFAULTS.items()}
    for k, v in (base or {}).items():
        _set(opts0, k, jsonable(v))
    grid = dict(grid or {})
    for k, values in grid.items():
        _check_key(k)
        if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Sequence):
            raise ParameterError(
                f"grid {k!r} must be a list of values to sweep, got {values!r} (a single value "
                "goes in the base)"
            )
        if len(values) == 0:
            raise ParameterError(f"grid {k!r} is empty: give at least one value")
    points = [
        dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())
    ] or [{}]
    samples = dict(samples or {})
    n_raw, seed_raw = samples.pop("n", 0), samples.pop("seed", 0)
    if isinstance(n_raw, bool) or not isinstance(n_raw, (int, np.integer)) or n_raw < 0:
        raise ParameterError(f"samples n must be a whole number >= 0, got {n_raw!r}")
    if isinstance(seed_raw, bool) or not isinstance(seed_raw, (int, np.integer)) or seed_raw < 0:
        raise ParameterError(f"samples seed must be a whole number >= 0, got {seed_raw!r}")
    n, seed = int(n_raw), int(seed_raw)
    for k, spec in samples.items():
        _check_key(k)
        _check_distribution(spec, k)
    if samples and n == 0:
        raise ParameterError(
            f"samples {sorted(samples)} are given but n = 0: set n, the number of draws"
        )
    runs = []
    for point in points:
        draws = range(n) if n > 0 else [None]
        for i in draws:
            opts = json.loads(json.dumps(opts0))
            varied = {}
            for k, v in point.items():
                _set(opts, k, jsonable(v))
                varied[k] = jsonable(v)
            if i is not None:
                rng = np.random.default_rng([seed, i])
                for k, spec in samples.items():
                    val = _draw(spec, rng, k)
                    _set(opts, k, val)
                    varied[k] = val
                varied["sample"] = i
            runs.append({"options": opts, "varied": varied})
    for idx, r in enumerate(runs):
        r["index"] = idx
        r["run_id"] = run_id(r["options"])
    ids = [r["run_id"] for r in runs]
    if len(set(ids)) != len(ids):
        raise ParameterError("the sweep has two identical runs: give distinct grid values or seeds")
    return runs


def _scenario(opts: dict, robot):
    from pinadapt.sim.scenarios import default_pickup, paper_scenario

    event = default_pickup(
        robot, opts["payload_time"], opts["payload_mass"], opts["payload_com"], opts["payload_body"]
    )
    sc = paper_scenario(opts["scenario"], opts["eta"], payload=event, nv=robot.nv)
    k = float(opts["disturbance_scale"])
    if sc.disturbances and k != 1.0:
        scale = ("viscous", "coulomb", "bias", "sin_amp", "cos_amp")
        phases = tuple(
            dataclasses.replace(p, **{f: np.asarray(getattr(p, f), dtype=float) * k for f in scale})
            for p in sc.disturbances
        )
        sc = dataclasses.replace(sc, disturbances=phases)  # every other field as it was
    return sc


def run_one(run: Mapping) -> tuple[dict, Any]:
    """Simulate one run of a sweep; returns (row, Result or None). Never raises."""
    opts = run["options"]
    row: dict[str, Any] = {"index": run["index"], "run_id": run["run_id"]}
    row.update(
        {k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in run["varied"].items()}
    )
    row["options"] = json.dumps(opts, sort_keys=True)
    t0 = time.perf_counter()
    try:
        from pinadapt.control.factory import make_controller
        from pinadapt.control.preset import PAPER
        from pinadapt.model.loading import load_robot
        from pinadapt.sim.scenarios import default_reference
        from pinadapt.sim.simulation import simulate

        robot = load_robot(
            opts["robot"], armature=opts.get("armature"), lock_joints=opts.get("lock") or ()
        )
        if opts.get("effort_limit") is not None:  # the user's drives instead of the URDF's
            robot = robot.with_effort_limit(opts["effort_limit"])
        plant = robot
        realism = opts.get("realism")
        scenario = None
        if realism is not None:
            from pinadapt.sim.realism import perturbed_robot, realistic_scenario

            scenario, model_error = realistic_scenario(
                robot,
                realism,
                seed=int(opts["seed"]),
                T=float(opts["T"]),
                payload_mass=opts.get("payload_mass"),
            )
            if model_error:
                robot = perturbed_robot(robot, model_error, int(opts["seed"]))
        dt = opts["dt"]
        if scenario is not None and scenario.period:  # an arm's loop runs at its own period
            dt = scenario.period
            row["options"] = json.dumps({**opts, "dt": dt}, sort_keys=True)
        extra = {}
        adaptation = opts.get("adaptation", OPTIONAL["adaptation"])
        from pinadapt.control.factory import LAWS

        law_opts = LAWS[opts["law"]].options if opts["law"] in LAWS else ()
        if adaptation is not None and "adaptation" in law_opts:
            extra["adaptation"] = adaptation  # laws without physical parameters ignore it
        ctrl = make_controller(
            opts["law"],
            robot,
            unknown=opts["unknown"],
            friction=opts["friction"],
            dt=dt,
            **opts["gains"],
            **extra,
        )
        if opts.get("reference") == "arm":
            from pinadapt.sim.realism import arm_reference

            ref, q0 = arm_reference(plant), None
        else:
            ref = default_reference(robot, seed=int(opts["seed"]))
            q0 = PAPER.q0 if PAPER.is_arm(robot) else None
        with warnings.catch_warnings():  # a bound the estimate rode: the row's "riding"
            warnings.simplefilter("ignore", BoundWarning)
            res = simulate(
                ctrl,
                ref,
                plant=plant,
                scenario=scenario if scenario is not None else _scenario(opts, robot),
                T=opts["T"],
                q0=q0,
                label=run["run_id"],
                engine=opts.get("engine", OPTIONAL["engine"]),
            )
        row.update(status=res.status, message=res.message)
        for m in METRICS:
            v = res.metrics.get(m)
            row[m] = float(v) if v is not None else math.nan
        row.update(_bench_metrics(res, plant))
    except Exception as exc:  # a failing run is a row, not the end of the sweep
        res = None
        row.update(
            status="error", message=f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}"
        )
        for m in METRICS:
            row[m] = math.nan
        row.update({k: math.nan for k in BENCH_METRICS}, worst_joint="", riding="")
    row["wall_time"] = time.perf_counter() - t0
    return row, res


def _preflight(runs: list[dict]) -> None:
    """Errors that every run would meet, before any runs: an unknown law or robot, a gain the
    law does not take (each distinct law and set of gain names is checked once)."""
    from pinadapt.control.factory import COMMON_OPTIONS, LAWS

    common = set(COMMON_OPTIONS) - {
        "dt"
    }  # the gains every law takes (dt is a sweep key of its own)
    seen = set()
    for r in runs:
        o = r["options"]
        key = (str(o["robot"]), str(o["law"]), tuple(sorted(o["gains"])))
        if key in seen:
            continue
        seen.add(key)
        if o["law"] not in LAWS:
            raise UnknownNameError(known_names_message("law", o["law"], list(LAWS)))
        allowed = set(LAWS[o["law"]].options) | common
        bad = [g for g in o["gains"] if g not in allowed]
        if bad:
            raise UnknownNameError(
                f"gains {bad} are not options of law {o['law']!r} (sweep key 'gains.{bad[0]}'); "
                f"its options are: {', '.join(sorted(allowed))}"
            )
    from pinadapt.model.loading import load_robot
    from pinadapt.sim.engines import make_engine

    pairs = {
        (
            str(r["options"]["robot"]),
            json.dumps(r["options"].get("armature")),
            json.dumps(r["options"].get("lock")),
        )
        for r in runs
    }
    for robot, armature, lock in pairs:
        # a clear RobotLoadError / UnknownNameError / ParameterError before any run
        load_robot(robot, armature=json.loads(armature), lock_joints=json.loads(lock) or ())
    for engine in {str(r["options"].get("engine", OPTIONAL["engine"])) for r in runs}:
        make_engine(engine)  # an unknown engine, or MuJoCo not installed


BENCH_METRICS = (
    "worst_joint_rms",
    "worst_joint",
    "effort_peak_ratio",
    "effort_demand_ratio",
    "saturated_share",
    "mass_error",
    "diverged_at",
    "budget_misses",
    "riding",
)


def _bench_metrics(res, plant) -> dict:
    """Row entries a bench reads: the worst joint's RMS error after the pickup (and which), the
    peak torque as a fraction of the effort limit, the payload-mass estimate's relative error
    (when the law estimates the carrying body), the time of divergence."""
    out: dict[str, Any] = {k: math.nan for k in BENCH_METRICS}
    out["worst_joint"] = ""
    diag = res.diagnostics or {}
    out["budget_misses"] = float(diag.get("budget_misses", 0))
    out["riding"] = riding_message(diag) or ""
    t = res.t
    after = t >= 1.0
    if res.ok and after.any():
        per = np.sqrt(np.mean(res.e[after] ** 2, axis=0))
        j = int(np.argmax(per))
        out["worst_joint_rms"], out["worst_joint"] = float(per[j]), plant.joint_names[j]
    lim = plant.effort_limit
    if res.tau.size and np.all(lim > 0):
        out["effort_peak_ratio"] = float(np.max(np.abs(res.tau) / lim))
    events = (res.options.get("scenario") or {}).get("payloads") or []
    est = res.estimate or {}
    if events and est:
        truth = float(events[0]["payload"]["mass"])
        body = next(iter(est.values()))
        out["mass_error"] = abs(float(body["payload"]["mass"]) - truth) / truth
    for key in ("effort_demand_ratio", "saturated_share"):
        if key in (res.metrics or {}):
            out[key] = float(res.metrics[key])
    out["diverged_at"] = float(t[-1]) if (not res.ok and t.size) else math.nan
    return out


@dataclass
class SweepResult:
    out: Path | None
    runs: list[dict]
    new_rows: list[dict]

    def rows(self) -> list[dict]:
        """Every finished row of this sweep's runs (this call's and earlier calls'), by index
        (a folder may hold other sweeps' rows too, as a bench's does)."""
        if self.out is None:
            return sorted(self.new_rows, key=lambda r: r["index"])
        ids = {r["run_id"] for r in self.runs}
        return [r for r in read_table(self.out) if r["run_id"] in ids]


def _write_row(out: Path, row: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = out / "table"
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([row])
    tmp = folder / f".{row['index']:06d}-{row['run_id']}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, folder / f"{row['index']:06d}-{row['run_id']}.parquet")


def read_table(out: str | Path) -> list[dict]:
    """The rows of a sweep folder (one dict per finished run), sorted by index."""
    import pyarrow.parquet as pq

    folder = Path(out) / "table"
    rows = []
    for f in sorted(folder.glob("*.parquet")) if folder.is_dir() else []:
        rows.extend(pq.read_table(f).to_pylist())
    return sorted(rows, key=lambda r: r["index"])


def _done(out: Path) -> set[str]:
    folder = out / "table"
    if not folder.is_dir():
        return set()
    return {f.stem.split("-", 1)[1] for f in folder.glob("*.parquet")}


def _job(run: dict, out: Path | None, save_runs: bool) -> tuple[dict, Any]:
    """One run in a worker. With ``out``, the worker saves the run's arrays itself (on a cluster
    ``out`` must be a shared folder) and sends back only its row; the parent then writes the
    row, last, so that a row on disk always means a finished, saved run."""
    row, res = run_one(run)
    if out is None:
        return row, res
    if res is not None and save_runs:
        res.save(out / "runs" / row["run_id"])
    return row, None


def sweep(
    base: Mapping | None = None,
    *,
    grid: Mapping[str, Sequence] | None = None,
    samples: Mapping | None = None,
    out: str | Path | None = None,
    executor: Executor | None = None,
    workers: int | None = None,
    save_runs: bool = True,
    progress: bool = True,
) -> SweepResult:
    """Run every combination of ``grid`` (and/or ``samples``) over ``base``; see the module doc.

    ``executor``: any ``concurrent.futures.Executor`` (default a process pool of ``workers``,
    all cores); for a cluster, ``distributed.Client(address).get_executor()``.
    """
    runs = expand(base, grid, samples)
    _preflight(runs)
    out_path = Path(out) if out is not None else None
    done = _done(out_path) if out_path is not None else set()
    todo = [r for r in runs if r["run_id"] not in done]
    if out_path is not None:
        out_path.mkdir(parents=True, exist_ok=True)
        (out_path / "sweep.json").write_text(
            json.dumps(
                {
                    "base": jsonable(dict(base or {})),
                    "grid": jsonable(dict(grid or {})),
                    "samples": jsonable(dict(samples or {})),
                    "runs": len(runs),
                },
                indent=2,
            )
        )
    new_rows: list[dict] = []

    def on_result(value) -> str:
        row, _ = value
        if out_path is not None:
            _write_row(out_path, row)  # last: a row on disk means the run is finished
        new_rows.append(row)
        return "ok" if row["status"] == "ok" else row["status"]

    run_all(
        _job,
        [(r, out_path, save_runs) for r in todo],
        on_result,
        executor=executor,
        workers=workers,
        desc="sweep",
        progress=progress,
    )
    if out_path is not None and {r["run_id"] for r in runs} <= _done(out_path):
        # every run of this sweep is on disk (a bench puts several sweeps in one folder): the
        # merged table holds every row there
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pylist(read_table(out_path)), out_path / "table.parquet")
    return SweepResult(out_path, runs, new_rows)
