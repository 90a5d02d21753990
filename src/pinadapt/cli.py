"""The ``pinadapt`` command line."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from .errors import BoundWarning, PinadaptError, riding_message
from .parameters import Parameters
from .preset import PAPER
from .robot import EXAMPLE_ROBOTS, load_robot


def _number(kind: str):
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


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return v


def _prepare_out(text: str, force: bool, what: str, outputs: tuple[str, ...] = ()) -> Path:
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
        from .results import remove_outputs

        remove_outputs(out, outputs)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise PinadaptError(f"--out {text!r} is not writable: {exc.strerror or exc}") from None
    return out


def _fmt(a: np.ndarray) -> str:
    return np.array2string(np.asarray(a), precision=4, suppress_small=True, max_line_width=100)


def _per_joint(args: argparse.Namespace, name: str):
    """A per-joint option: one value (every joint), one per joint (a list), or None."""
    a = getattr(args, name, None)
    if not a:
        return None
    return a[0] if len(a) == 1 else list(a)


def _armature(args: argparse.Namespace):
    """--armature A (every joint) or A1 … An (one per joint), or None."""
    return _per_joint(args, "armature")


def _add_per_joint(p: argparse.ArgumentParser, flag: str, kind: str, metavar: str, help: str):
    p.add_argument(flag, nargs="+", type=_number(kind), default=None, metavar=metavar, help=help)


def _defaults_of(fn) -> dict:
    """A function's keyword defaults: the CLI shows and passes them, they live in one place."""
    import inspect

    return {k: v.default for k, v in inspect.signature(fn).parameters.items()}


def _add_unknown(p: argparse.ArgumentParser, what: str = "unknown parameters") -> None:
    p.add_argument(
        "--unknown",
        nargs="+",
        metavar="LINK",
        default=None,
        help=f"the {what}: one or more link names (ten parameters each), or 'base' "
        "(default: the paper's theta on the paper's arm, else the end body's ten; on a tree "
        "that branches at its base, every chain's end body)",
    )


def _unknown(args: argparse.Namespace) -> object:
    """--unknown as Parameters takes it: None, one name, or a list of names."""
    u = args.unknown
    return u if u is None or len(u) > 1 else u[0]


def _add_armature(p: argparse.ArgumentParser) -> None:
    _add_per_joint(
        p,
        "--armature",
        "nonnegative",
        "KG_M2",
        "the drives' rotor inertia reflected to the joints [kg m^2]: one value for every "
        "joint or one per joint (a URDF has none; default none)",
    )


def cmd_info(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, lock_joints=args.lock or (), armature=_armature(args))
    unknown = _unknown(args)
    params = Parameters(robot, unknown, friction=args.friction)
    q = robot.q_reference
    print(f"robot {robot.name!r}: nq = {robot.nq}, nv = {robot.nv}, bodies = {robot.nb}")
    print(f"  URDF        {robot.urdf_path}")
    print(f"  joints      {', '.join(robot.joint_names)}")
    print(f"  bodies      {', '.join(robot.body_names)} (end body: {robot.end_body})")
    print(f"  effort lim  {_fmt(robot.effort_limit)}")
    print(f"  known arm   {robot.arm or 'no (the generic defaults)'}")
    _print_assumptions(robot)
    print(f"\nat the reference configuration q = {_fmt(q)}:")
    print(f"D(q) =\n{_fmt(robot.D(q))}")
    print(f"G(q) = {_fmt(robot.G(q))}")
    print(f"potential energy = {robot.potential_energy(q):.4f} J")
    truth = None
    if PAPER.applies(params) and not robot.payloads:
        truth = params.theta(robot.with_payload(PAPER.payload()))
    print(f"\nunknown parameters ({params.kind}, p = {params.p}):")
    header = f"  {'name':32s} {'nominal':>12s}" + (
        f" {'with payload':>14s}" if truth is not None else ""
    )
    print(header)
    theta = params.theta()
    for k, name in enumerate(params.names):
        row = f"  {name:32s} {theta[k]:12.6g}"
        if truth is not None:
            row += f" {truth[k]:14.6g}"
        print(row)
    return 0


def _print_assumptions(robot) -> None:
    """What the defaults assume of this arm: the payload allowance and where it comes from, the
    drives' rotor inertia, the joints whose default feedback the sampled-data cap cuts."""
    from .defaults import allowance_assumption, capped_joints, payload_allowance

    M = payload_allowance(robot)
    said = allowance_assumption(robot)
    if said is not None:
        print(f"  payload     {M:.4g} kg assumed: {said}")
    else:
        print(f"  payload     {M:.4g} kg (the rated payload of {robot.arm}, RATED_PAYLOAD)")
    arm = np.asarray(robot.model.armature, dtype=float)
    if np.any(arm):
        print(f"  armature    {_fmt(arm)} kg m^2")
    else:
        print(
            "  armature    none in the URDF: a real drive adds its rotor's reflected inertia "
            "(--armature)"
        )
    cut = capped_joints(robot)
    if cut:
        print(
            "  feedback    the sampled-data cap (dt = 2 ms) cuts "
            + ", ".join(f"{j} to K = {k:.4g} (of {t:.4g})" for j, t, k in cut)
        )


def cmd_robots(args: argparse.Namespace) -> int:
    print(f"{'two-link':28s} the paper's two-link arm of section 6 (shipped in robots/)")
    for name, entry in EXAMPLE_ROBOTS.items():
        print(f"{name:28s} {entry.description} (example-robot-data)")
    print("or any path to a .urdf file")
    return 0


def cmd_excite(args: argparse.Namespace) -> int:
    import json

    from .excitation import design_excitation

    out = _prepare_out(args.out, args.force, "excitation", ("excitation.csv", "excitation.json"))
    robot = load_robot(args.robot, lock_joints=args.lock or ())
    ex = design_excitation(
        robot,
        harmonics=args.harmonics,
        frequency=args.frequency,
        range_share=args.range_share,
        velocity_share=args.velocity_share,
        effort_share=args.effort_share,
        maxiter=args.maxiter,
        seed=args.seed,
        progress=True,
    )
    csv = ex.write_csv(out / "excitation.csv", duration=args.T, rate=args.rate)
    (out / "excitation.json").write_text(json.dumps(ex.to_dict(), indent=1))
    print(
        f"excitation for {robot.name!r}: {args.harmonics} harmonics of {args.frequency:g} Hz "
        f"(period {ex.period:g} s), condition number {ex.condition_start:.4g} -> "
        f"{ex.condition:.4g} in {ex.iterations} iterations"
    )
    print(f"  {csv} ({args.T:g} s at {args.rate:g} Hz: t, q_, dq_, ddq_ per joint; from rest)")
    print(f"  {out / 'excitation.json'} (the trajectory: pinadapt.reference.reference_from_dict)")
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from .identification import identify

    out = _prepare_out(
        args.out, args.force, "identification",
        ("report.md", "parameters.toml", "fit.png"),
    )  # fmt: skip
    robot = load_robot(args.robot, lock_joints=args.lock or ())
    idn = identify(
        args.log,
        robot,
        friction=not args.no_friction,
        holdout=args.holdout,
        rate=args.rate,
        cutoff=args.cutoff,
        regularization=args.regularization,
        topic=args.topic,
    )
    paths = idn.write(out)
    v = idn.validation
    n_id = int(idn.identified.sum())
    print(
        f"identified {robot.name!r} from {idn.samples['n_fit']} samples "
        f"(condition number {idn.condition:.4g}; {n_id} of {idn.identified.size} base "
        "parameters identified)"
    )
    print(
        f"  held-out torque RMS error: URDF {v['all_urdf']:.4g} N·m, identified "
        f"{v['all_identified']:.4g} N·m ({v['all_identified'] / v['all_urdf']:.3g} of the URDF's)"
    )
    for key in ("report", "urdf", "toml", "figure"):
        print(f"  {paths[key]}")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from .factory import list_laws

    laws = list_laws()
    width = max(len(n) for n, _, _ in laws)
    for name, section, summary in laws:
        print(f"{name:{width}s}  {section:13s} {summary}")
    return 0


def _parse_gain(text: str) -> tuple[str, object]:
    import json

    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    try:
        val = json.loads(value)
    except json.JSONDecodeError:
        val = value  # a word, e.g. switching=sat
    return name.strip(), val


def _parse_payload(text: str):
    from .robot import Payload

    parts = [float(x) for x in text.replace(" ", "").split(",") if x]
    if len(parts) not in (1, 4):
        raise argparse.ArgumentTypeError(
            f"--payload takes MASS or MASS,X,Y,Z (kg, m in the link frame), got {text!r}"
        )
    return Payload.point(parts[0], parts[1:4] if len(parts) == 4 else (0.0, 0.0, 0.0))


def _metrics_table(result) -> str:
    m = result.metrics
    rows = [
        ("status", result.status + (f" ({result.message})" if result.message else "")),
        ("RMS error [rad]", f"{m.get('rms_error', float('nan')):.5g}"),
        ("max error [rad]", f"{m.get('max_error', float('nan')):.5g}"),
        ("RMS error after payload [rad]", f"{m.get('rms_after_payload', float('nan')):.5g}"),
        ("RMS error, last 20 % [rad]", f"{m.get('rms_steady', float('nan')):.5g}"),
        ("settling time (0.02 rad) [s]", f"{m.get('settling_time', float('nan')):.4g}"),
        ("RMS torque [N·m]", f"{m.get('effort_rms', float('nan')):.5g}"),
        ("peak torque [N·m]", f"{m.get('effort_peak', float('nan')):.5g}"),
        ("chattering [N·m/s]", f"{m.get('chattering', float('nan')):.5g}"),
    ]
    if "param_error" in m:
        rows.append(("parameter error (relative)", f"{m['param_error']:.4g}"))
    rows.append(("wall time [s]", f"{result.wall_time:.3f}"))
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:{w}s}  {b}" for a, b in rows)


def _estimate_table(result, event, robot=None, T=None) -> str:
    """The final estimate of each unknown body, and what the controller thinks it picked up;
    the true payload's centre of mass in the frame the estimate is read in (the joint body's,
    wherever the payload was attached)."""

    def vec(a) -> str:
        return "(" + ", ".join(f"{x:+.4f}" for x in a) + ")"

    lines = ["estimate at the end of the run (body frame):"]
    for body, parts in result.estimate.items():
        e, pl = parts["estimate"], parts["payload"]
        ok = "consistent" if e["consistent"] else "NOT physically consistent"
        lines.append(
            f"  {body}: mass {e['mass']:.4g} kg, com {vec(e['com'])} m, {ok} "
            f"(smallest pseudo-inertia eigenvalue {e['min_eigenvalue']:.3g})"
        )
        lines.append(f"    payload estimate: mass {pl['mass']:.4g} kg, com {vec(pl['com'])} m")
    if event is not None and T is not None and event.time >= T:
        lines.append(
            f"  no pickup within the run (T = {T:g} s; the payload time is {event.time:g} s)"
        )
    elif event is not None:
        p = event.payload
        where = f"on {event.body or 'the end body'}"
        com = np.asarray(p.com, dtype=float)
        if robot is not None:
            import pinocchio as pin

            name = event.body or robot.end_body
            frame = robot.model.frames[robot.model.getFrameId(name, pin.FrameType.BODY)]
            owner = robot.body_names[robot.body_index(name)]
            com = frame.placement.act(com)
            where = f"in {owner}'s frame" + (f" (attached to {name})" if name != owner else "")
        lines.append(
            f"  true payload at t = {event.time:g} s: mass {p.mass:.4g} kg, com {vec(com)} m "
            f"{where}"
        )
    return "\n".join(lines)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .defaults import default_pickup, default_reference
    from .factory import make_controller
    from .plots import plot_run
    from .sim import PayloadEvent, paper_scenario, simulate

    gains = dict(args.gain or [])
    flags = {"dt": "--dt", "unknown": "--unknown", "friction": "--friction"}
    clash = [f"{k} (use {flags[k]})" for k in gains if k in flags]
    if clash:
        raise PinadaptError(f"--gain cannot set {', '.join(clash)}")
    if args.payload_time is None:
        args.payload_time = (
            PAPER.payload_time
        )  # the §6 pickup (after the end of a shorter run: no pickup)
        if args.payload is not None and args.T <= args.payload_time:
            raise PinadaptError(
                f"--payload is picked up at t = {args.payload_time:g} s (--payload-time), "
                f"after the end of the run (--T {args.T:g}): lengthen --T or give an earlier "
                "--payload-time"
            )
    elif not args.payload_time <= args.T:
        raise PinadaptError(
            f"--payload-time {args.payload_time:g} is outside the run [0, {args.T:g}] s"
        )
    out_dir = _prepare_out(args.out, args.force, "result", ("arrays.npz", "result.json", "run.png"))
    robot = load_robot(args.robot, lock_joints=args.lock or (), armature=_armature(args))
    if args.adaptation is not None:
        gains["adaptation"] = args.adaptation
    ctrl = make_controller(
        args.law, robot, unknown=_unknown(args), friction=args.friction, dt=args.dt, **gains
    )
    paper_arm = PAPER.is_arm(robot)
    if args.payload is not None:
        event = PayloadEvent(args.payload_time, args.payload, args.payload_body)
    else:
        event = default_pickup(robot, args.payload_time, body=args.payload_body)
    scenario = paper_scenario(args.scenario, args.eta, payload=event, nv=robot.nv)
    reference = default_reference(robot)
    q0 = PAPER.q0 if paper_arm else None
    with warnings.catch_warnings():  # said below, as a line of the report
        warnings.simplefilter("ignore", BoundWarning)
        result = simulate(
            ctrl,
            reference,
            scenario=scenario,
            T=args.T,
            q0=q0,
            label=f"{args.law} on {robot.name}",
            engine=args.engine,
        )
    out = result.save(out_dir)
    plot_run(result, Path(out) / "run.png")
    rule = getattr(getattr(ctrl, "rule", None), "kind", "gradient")
    adapt = "" if rule == "gradient" else f", adaptation {rule}"
    print(f"{args.law} on {robot.name}, scenario {scenario.name}{adapt}, {args.T:g} s:")
    print(_metrics_table(result))
    if result.estimate:
        print(_estimate_table(result, event, robot, args.T))
    print(_diagnostics_line(result.diagnostics))
    riding = riding_message(result.diagnostics)
    if riding:
        print(f"warning: {riding}")
    print(f"saved to {out}/ (arrays.npz, result.json, run.png)")
    return 0 if result.ok else 1


def _diagnostics_line(d: dict | None) -> str:
    """The controller's report in one line: its slowest step, and what its projections did."""
    if not d:
        return "diagnostics: none (the controller reports none)"
    text = (
        f"diagnostics: {d['steps']} steps, slowest {1e6 * d['slowest_step_s']:.0f} µs "
        f"(t = {d['slowest_step_at']:.3f} s)"
    )
    if "projections" in d:
        text += (
            f"; {d['projections']} projections bound (kept face {d['kept_face']}, face search "
            f"{d['face']}, conic {d['conic']} of which {d['polished']} made exact), "
            f"{d['budget_misses']} budget misses"
        )
    return text


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .experiments import reproduce
    from .experiments.runner import OUTPUTS

    _prepare_out(args.out, args.force, "study", OUTPUTS)
    study = reproduce(
        args.out,
        T=args.T,
        figures=args.figures,
        jobs=args.jobs,
        plots=not args.no_plots,
        extension=not args.no_extension,
        engine=args.engine,
    )
    held = sum(c.verdict == "holds" for c in study.claims)
    part = sum(c.verdict == "holds in part" for c in study.claims)
    print(
        f"{len(study.results)} runs, {len(study.failures)} raised; of {len(study.claims)} claims "
        f"{held} hold, {part} hold in part"
    )
    for c in study.claims:
        print(f"  [{c.verdict:13s}] {c.statement}")
    if study.extension_claims:
        print('beyond the paper, with adaptation="projection" (Figs. 7, 11, 12, 16 re-run):')
        for c in study.extension_claims:
            print(f"  [{c.verdict:13s}] {c.statement}")
    print(
        f"report: {args.out}/report.md, claims: {args.out}/claims.json, figures: {args.out}/figures/"
    )
    if study.failures:
        print(
            f"pinadapt: error: {len(study.failures)} run(s) raised: {', '.join(sorted(study.failures))} "
            f"(tracebacks in {args.out}/failures.json)",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    from .playback import export_html, play
    from .results import Result

    Result.load(args.dir)  # a clear error for a folder without a readable Result
    if args.html:
        html = Path(args.html).expanduser()
        if html.is_dir():
            raise PinadaptError(
                f"--html {args.html!r} is a folder; give a file name, e.g. run.html"
            )
        if not html.parent.is_dir():
            raise PinadaptError(f"--html {args.html!r}: folder {str(html.parent)!r} does not exist")
        path = export_html(args.dir, args.html, fps=args.fps)
        print(f"wrote {path} (open it in any browser, offline)")
        return 0
    import signal

    def _terminate(signum, frame):  # SIGTERM unwinds like Ctrl-C: the viewer's server stops
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, _terminate)
    play(
        args.dir,
        speed=args.speed,
        fps=args.fps,
        port=args.port,
        zmq_url=args.zmq_url,
        wait=not args.no_wait,
    )
    return 0


def _executor_for(address: str | None):
    if address is None:
        return None, None
    try:
        from distributed import Client
    except ImportError:
        raise PinadaptError(
            "--scheduler needs Dask's distributed: pip install 'pinadapt[dask]'"
        ) from None
    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise PinadaptError(
            f"--scheduler {address!r} did not answer within 10 s ({type(exc).__name__}: {exc})"
        ) from None
    return client, client.get_executor()


@contextlib.contextmanager
def _scheduler(address: str | None):
    """The executor of a Dask scheduler (closed afterwards), or None for a local pool."""
    client, executor = _executor_for(address)
    try:
        yield executor
    finally:
        if client is not None:
            client.close()


def cmd_sweep(args: argparse.Namespace) -> int:
    import tomllib

    from .plots import plot_sweep
    from .sweep import sweep

    path = Path(args.config)
    if not path.is_file():
        raise PinadaptError(f"sweep config not found: {str(path)!r}")
    try:
        with open(path, "rb") as f:
            cfg = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PinadaptError(f"{path} is not a valid TOML file: {exc}") from None
    for section in ("base", "grid", "samples", "plot"):
        if section in cfg and not isinstance(cfg[section], dict):
            raise PinadaptError(f"[{section}] in {path} must be a table, got {cfg[section]!r}")
    out = _prepare_out_sweep(args.out)
    unknown = set(cfg) - {"base", "grid", "samples", "plot"}
    if unknown:
        raise PinadaptError(
            f"unknown section(s) {sorted(unknown)} in {path}; known: base, grid, samples, plot"
        )
    samples = {
        k: (tuple(v) if isinstance(v, list) else v) for k, v in cfg.get("samples", {}).items()
    }
    with _scheduler(args.scheduler) as executor:
        result = sweep(
            cfg.get("base", {}),
            grid=cfg.get("grid"),
            samples=samples or None,
            out=out,
            executor=executor,
            workers=args.jobs,
        )
    rows = result.rows()
    failed = [r for r in rows if r["status"] != "ok"]
    print(
        f"{len(rows)} of {len(result.runs)} runs in {args.out}/table "
        f"({len(result.new_rows)} new, {len(failed)} not ok)"
    )
    errors = [r for r in result.new_rows if r["status"] == "error"]
    if result.new_rows and len(errors) == len(result.new_rows):
        first = errors[0]["message"].splitlines()[0]
        print(f"pinadapt: error: every run raised; the first: {first}", file=sys.stderr)
        return 1
    plot = cfg.get("plot")
    if plot:
        out = plot_sweep(
            rows,
            plot["x"],
            plot.get("y"),
            plot.get("metrics", ["rms_after_payload"]),
            Path(args.out) / "sweep.png",
        )
        print(f"plot: {out}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import DEFAULT_SCENARIOS, bench

    out = _prepare_out_sweep(args.out)
    with _scheduler(args.scheduler) as executor:
        result = bench(
            args.robot,
            laws=args.laws,
            scenarios=args.scenarios or DEFAULT_SCENARIOS,
            seeds=args.seeds,
            T=args.T,
            engine=args.engine,
            adaptation=args.adaptation,
            payload_max=args.payload_max,
            armature=_armature(args),
            lock=args.lock,
            unknown=_unknown(args),
            effort_limit=_per_joint(args, "effort_limit"),
            out=out,
            executor=executor,
            jobs=args.jobs,
        )
    print(f"{len(result.rows)} runs in {args.out}/table; report: {result.report_path}")
    for i, (law, rank) in enumerate(result.ranking[:5], 1):
        print(f"  {i}. {law} (mean rank {rank:.1f})")
    print(result.recommendation)
    return 0


def _prepare_out_sweep(text: str) -> Path:
    """A sweep folder may hold the same sweep (it resumes); it must be a writable folder."""
    out = Path(text).expanduser()
    if out.is_dir() and any(out.iterdir()) and not (out / "sweep.json").is_file():
        raise PinadaptError(
            f"--out {text!r} is a non-empty folder that holds no sweep (no sweep.json): choose "
            "another folder (a sweep folder is reused to resume its sweep)"
        )
    return _prepare_out(text, True, "sweep")


def _engine_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--engine",
        default="pinocchio",
        choices=["pinocchio", "mujoco"],
        help="what integrates the plant: Pinocchio (default) or MuJoCo on the same URDF "
        "(pip install 'pinadapt[mujoco]')",
    )


class _Parser(argparse.ArgumentParser):
    """Bad arguments end like every other error: ``pinadapt: error: ...``, exit 2."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        verb = self.prog.removeprefix("pinadapt").strip()
        where = f"{verb}: " if verb else ""
        self.exit(2, f"pinadapt: error: {where}{message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pinadapt",
        description="Adaptive and robust adaptive control of robot manipulators on Pinocchio.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pinadapt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("info", help="print a robot's dynamics and its unknown parameters")
    p.add_argument("--robot", default="two-link", help="URDF path or robot name (pinadapt robots)")
    _add_unknown(p)
    p.add_argument("--friction", action="store_true", help="add viscous and Coulomb unknowns")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    _add_armature(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser(
        "simulate",
        help="one run on any arm: prints a metrics table, saves the Result",
        description="Simulate one law on one arm. With no --robot: the reference arm, the §6 "
        "reference model, q(0) = (-pi/2, 0.57) and the §6 payload at t = 1 s.",
    )
    p.add_argument("--robot", default="two-link", help="URDF path or robot name (default two-link)")
    _add_armature(p)
    p.add_argument("--law", default="combined", help="law name (pinadapt list); default combined")
    p.add_argument("--scenario", default="ideal", choices=["ideal", "disturbance", "unmodelled"])
    p.add_argument(
        "--eta",
        type=_number("positive"),
        default=0.1,
        help="actuator time constant for 'unmodelled'",
    )
    p.add_argument("--payload", type=_parse_payload, help="MASS or MASS,X,Y,Z: a point payload")
    p.add_argument("--payload-body", default=None, help="link that picks it up (default end body)")
    p.add_argument(
        "--payload-time",
        type=_number("nonnegative"),
        default=None,
        help="pickup time [s] (default 1)",
    )
    p.add_argument("--T", type=_number("positive"), default=20.0, help="duration [s] (default 20)")
    p.add_argument(
        "--dt", type=_number("positive"), default=0.002, help="sample time [s] (default 0.002)"
    )
    _add_unknown(p)
    p.add_argument("--friction", action="store_true", help="adapt viscous and Coulomb friction")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.add_argument(
        "--adaptation",
        default=None,
        choices=["gradient", "projection", "bregman"],
        help="how the estimate moves: the paper's gradient, projection onto bounds and physical "
        "consistency, or the natural (Bregman) law; bounds by --gain theta_max=... (default the "
        "law's: gradient, projection for the indirect law off the reference arm)",
    )
    p.add_argument(
        "--gain",
        action="append",
        type=_parse_gain,
        metavar="NAME=VALUE",
        help="a gain or option, e.g. --gain K_d=4 --gain 'theta_bar=[32,6,13]'",
    )
    p.add_argument("--out", required=True, help="folder for the Result")
    p.add_argument("--force", action="store_true", help="replace a Result already in --out")
    _engine_arg(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser(
        "reproduce",
        help="run the paper's study (Figs. 2-16): results, figures, report.md, claims.json",
    )
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument(
        "--T",
        type=_number("positive"),
        default=20.0,
        help="seconds per run (default 20, the paper)",
    )
    p.add_argument("--figures", type=int, nargs="*", help="only these figures, e.g. 3 5 6")
    p.add_argument(
        "--jobs", type=_positive_int, default=None, help="worker processes (default all cores)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument(
        "--force", action="store_true", help="replace an earlier study in --out (its outputs only)"
    )
    p.add_argument(
        "--no-extension",
        action="store_true",
        help="skip the re-runs of Figs. 7, 11, 12, 16 with adaptation=projection (not the paper's)",
    )
    _engine_arg(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "play",
        help="play a saved Result in meshcat (live on localhost, or --html FILE)",
        description="Play a saved run: the arm as it moved, the desired motion as a translucent "
        "ghost, the end-effector paths, the payload from its pickup time.",
    )
    p.add_argument("dir", help="a folder written by Result.save / pinadapt simulate")
    p.add_argument("--html", metavar="FILE", help="write one self-contained HTML file instead")
    p.add_argument(
        "--speed", type=_number("positive"), default=1.0, help="playback speed (1 = real time)"
    )
    p.add_argument(
        "--fps", type=_number("positive"), default=30.0, help="frames per simulated second"
    )
    p.add_argument("--port", type=int, default=None, help="ZMQ port of the meshcat server to start")
    p.add_argument("--zmq-url", default=None, help="connect to a running meshcat server")
    p.add_argument("--no-wait", action="store_true", help="do not wait for a browser to connect")
    p.set_defaults(func=cmd_play)

    p = sub.add_parser(
        "sweep",
        help="a grid or Monte Carlo sweep from a TOML config; resumes where it stopped",
        description="Run a sweep: [base] options, [grid] lists, [samples] distributions, [plot] "
        "x/y/metrics. Rows go to OUT/table/ as runs finish; rerunning skips finished runs.",
    )
    p.add_argument("config", help="the sweep's TOML file (see examples/sweep_combined.toml)")
    p.add_argument("--out", required=True, help="output folder (the table and each run)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address (pinadapt[dask])")
    p.add_argument(
        "--jobs", type=_positive_int, default=None, help="worker processes (default all cores)"
    )
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "bench",
        help="which law on my arm: every law x realistic scenario x seed, ranked (report.md)",
        description="Run every law under the payload pickup plus each realistic effect (lag, "
        "saturation, encoders, noise, delay, friction, model error, push) on an arm and rank "
        "them; resumable (rerun the same command to finish a killed bench).",
    )
    p.add_argument("--robot", default="ur5", help="URDF path or robot name (default ur5)")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock (a gripper's)")
    _add_unknown(p, "unknown parameters of every law")
    _add_armature(p)
    _add_per_joint(
        p,
        "--effort-limit",
        "positive",
        "NM",
        "the drives' torque limits [N m] every scenario clips at: one value for every joint or "
        "one per joint (default the URDF's effort limits)",
    )
    p.add_argument("--out", required=True, help="output folder (table, runs, report, figures)")
    p.add_argument("--laws", nargs="*", default=None, help="laws to compare (default all)")
    p.add_argument(
        "--scenarios",
        nargs="*",
        default=None,
        help="scenarios as effects joined by +, e.g. pickup pickup+lag (default: pickup and "
        "pickup+each effect)",
    )
    p.add_argument(
        "--T", type=_number("positive"), default=10.0, help="seconds per run (default 10)"
    )
    p.add_argument("--seeds", type=_positive_int, default=3, help="runs per law and scenario")
    p.add_argument(
        "--adaptation",
        nargs="+",
        default=None,
        choices=["gradient", "projection", "bregman"],
        help="the rule of the laws that adapt physical parameters (default each law's own: the "
        "paper's gradient, projection for the indirect law off the reference arm); several "
        "(e.g. gradient projection) rank each such law once per rule, as 'law [rule]'",
    )
    p.add_argument(
        "--payload-max",
        type=_number("positive"),
        default=None,
        help="payload [kg] picked up and designed for (default the arm's rated payload, else "
        "20%% of its moving mass)",
    )
    p.add_argument("--jobs", type=_positive_int, default=None, help="worker processes")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address (pinadapt[dask])")
    p.add_argument(
        "--engine",
        nargs="+",
        default=["pinocchio"],
        choices=["pinocchio", "mujoco"],
        help="what integrates the plant (default pinocchio); several rank every law once per "
        "engine, as 'law @engine' (mujoco: pip install 'pinadapt[mujoco]')",
    )
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser(
        "excite",
        help="design an excitation trajectory for identification (a Fourier series)",
        description="Design a finite Fourier series trajectory that minimises the condition "
        "number of the arm's stacked base regressor within shares of its joint ranges, "
        "velocity and effort limits, starting at rest in the reference posture; writes "
        "excitation.csv (t, q, dq, ddq per joint) and excitation.json.",
    )
    p.add_argument("--robot", default="ur5", help="URDF path or robot name (default ur5)")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an earlier excitation in --out")
    from .excitation import design_excitation

    ex = _defaults_of(design_excitation)
    p.add_argument("--harmonics", type=int, default=ex["harmonics"],
                   help="harmonics per joint (default %(default)s)")  # fmt: skip
    p.add_argument("--frequency", type=_number("positive"), default=ex["frequency"],
                   help="fundamental frequency [Hz] (default %(default)s)")  # fmt: skip
    for name, what in (("range", "of the room to the nearer joint limit"),
                       ("velocity", "of the velocity limits"), ("effort", "of the effort limits")):  # fmt: skip
        p.add_argument(f"--{name}-share", type=_number("positive"), default=ex[f"{name}_share"],
                       help=f"the share {what} the trajectory may use (default %(default)s)")  # fmt: skip
    p.add_argument("--maxiter", type=int, default=ex["maxiter"],
                   help="SLSQP iterations per start (default %(default)s)")  # fmt: skip
    p.add_argument("--seed", type=int, default=ex["seed"], help="seed of the random starts")
    p.add_argument("--T", type=_number("positive"), default=30.0,
                   help="seconds written to excitation.csv (default 30)")  # fmt: skip
    p.add_argument("--rate", type=_number("positive"), default=500.0,
                   help="samples per second in excitation.csv (default 500)")  # fmt: skip
    p.set_defaults(func=cmd_excite)

    p = sub.add_parser(
        "identify",
        help="identify the arm's inertial parameters and friction from a joint log",
        description="Least squares on the base parameters (with standard errors) and a "
        "physically consistent identification (Clarabel) from a ROS 2 bag (JointState), a "
        "CSV, an NPZ or a saved Result; validated on the held-out end of the log against the "
        "URDF. Writes report.md, parameters.toml, <robot>_identified.urdf and fit.png.",
    )
    p.add_argument("log", help="the log: a ROS 2 bag folder (or .mcap/.db3), .csv, .npz or a "
                   "Result folder")  # fmt: skip
    p.add_argument("--robot", required=True, help="the URDF (path or name): the prior")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an earlier identification")
    p.add_argument("--topic", default=None, help="the JointState topic of a bag that has several")
    from .identification import identify

    idf = _defaults_of(identify)
    p.add_argument("--holdout", type=_number("positive"), default=idf["holdout"],
                   help="the share at the end of the log kept for validation "
                   "(default %(default)s)")  # fmt: skip
    p.add_argument("--rate", type=_number("positive"), default=None,
                   help="resample at this rate [Hz] (default the log's)")  # fmt: skip
    p.add_argument("--cutoff", type=_number("positive"), default=idf["cutoff"],
                   help="the zero-phase filter's cut-off [Hz] (default %(default)s)")  # fmt: skip
    p.add_argument("--regularization", type=_number("nonnegative"), default=idf["regularization"],
                   help="the weight of the distance to the URDF's values "
                   "(default %(default)s)")  # fmt: skip
    p.add_argument("--no-friction", action="store_true", help="identify no joint friction")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("list", help="list every law with its section of the paper")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("robots", help="list the robots known by name")
    p.set_defaults(func=cmd_robots)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args))
    except PinadaptError as exc:
        print(f"pinadapt: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pinadapt: interrupted", file=sys.stderr)
        return 130
    except (OSError, MemoryError) as exc:  # the file system or the machine, not the input
        print(f"pinadapt: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: say so in one line (PINADAPT_TRACEBACK=1 shows it)
        if os.environ.get("PINADAPT_TRACEBACK"):
            raise
        print(
            f"pinadapt: error: internal error ({type(exc).__name__}: {exc}); this is a bug, "
            "please report it with the command (PINADAPT_TRACEBACK=1 prints the traceback)",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
