"""Property-based fuzzing of the public surface (Hypothesis): every call works or raises one of
pinadapt's own exceptions; a failed step leaves the controller bit-identical; the CLI ends with
exit 0 or ``pinadapt: error:`` (exit 1 or 2), never a traceback."""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinadapt as pa
from pinadapt.model.urdf import chain_urdf
from pinadapt.sim import simulate

#: CI runs a fixed set of examples; PINADAPT_FUZZ=N runs N fresh random ones per test instead
_HUNT = int(os.environ.get("PINADAPT_FUZZ", "0"))
FUZZ = settings(
    max_examples=_HUNT or 40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=not _HUNT,  # the same examples every run: CI is reproducible
)

numbers = st.one_of(
    st.floats(-1e3, 1e3, allow_nan=False),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, math.nan, math.inf, -math.inf]),
)
masses = st.one_of(st.floats(0.05, 20.0), st.sampled_from([-1.0, 0.0, math.nan, math.inf, 1e-12]))
moments = st.one_of(st.floats(1e-4, 1.0), st.sampled_from([-0.1, 0.0, math.nan, 50.0]))


@st.composite
def chains(draw):
    n = draw(st.integers(1, 6))
    joint_type = draw(st.sampled_from(["revolute", "continuous", "prismatic", "revolute"]))
    axes = draw(
        st.lists(
            st.sampled_from(["0 0 1", "0 1 0", "1 0 0", "1 1 0", "0 0 0"]), min_size=1, max_size=4
        )
    )
    links = {}
    for k in range(1, n + 1):
        if draw(st.booleans()):
            m, a, b, c = draw(masses), draw(moments), draw(moments), draw(moments)
            links[k] = (
                f'<inertial><origin xyz="0 0 0.1"/><mass value="{m}"/>'
                f'<inertia ixx="{a}" iyy="{b}" izz="{c}" ixy="0" ixz="0" iyz="0"/></inertial>'
            )
    return chain_urdf(
        n, axes=axes, joint_type=joint_type, links=links, length=draw(st.floats(0.05, 1.0))
    )


def _load(text: str):
    folder = Path(tempfile.mkdtemp())
    (folder / "arm.urdf").write_text(text)
    return pa.load_robot(folder / "arm.urdf")


@FUZZ
@given(chains())
def test_any_chain_loads_or_says_why(text):
    try:
        robot = _load(text)
    except pa.PinadaptError:
        return
    assert robot.nv >= 1
    rng = np.random.default_rng(0)
    D = robot.D(robot.random_configuration(rng))
    assert np.isfinite(D).all()


LAW_NAMES = [name for name, _, _ in pa.list_laws()]
GAINS = ["K_d", "P_ll", "P_cc", "Gamma", "P_s", "delta", "Gamma_1", "lambda_f", "theta_bar", "dt"]


@st.composite
def options(draw):
    opts = {}
    for name in draw(st.lists(st.sampled_from(GAINS), max_size=3, unique=True)):
        opts[name] = draw(st.one_of(numbers, st.just("abc"), st.lists(numbers, max_size=4)))
    if draw(st.booleans()):
        opts["adaptation"] = draw(st.sampled_from(["gradient", "projection", "bregman", "nope"]))
    return opts


def _snapshot(c):
    out = {"t": c.t, "steps": c.steps_}
    for k, v in vars(c).items():
        if k.endswith("_") and isinstance(v, np.ndarray):
            out[k] = v.copy()
    out.update({f"signal {k}": v for k, v in c.signals().items()})
    return out


def _identical(a, b):
    assert a.keys() == b.keys()
    for k, v in a.items():
        if isinstance(v, np.ndarray):
            assert v.shape == b[k].shape and np.array_equal(v, b[k], equal_nan=True), k
        else:
            assert v == b[k] or (v != v and b[k] != b[k]), k


states = st.lists(numbers, min_size=0, max_size=4)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@FUZZ
@given(
    st.sampled_from(["two-link", "ur5", "chain3"]),
    st.sampled_from(LAW_NAMES),
    options(),
    st.lists(st.tuples(numbers, states, states), min_size=1, max_size=4),
)
def test_controllers_and_steps_work_or_raise_their_own_errors(robot, law, opts, steps):
    if robot == "chain3":
        robot = _load(chain_urdf(3))
    try:
        c = pa.make_controller(law, robot, **opts)
    except pa.PinadaptError:
        return
    n, nq = c.nv, c.nq
    rng = np.random.default_rng(0)
    z = np.zeros(n)
    for k in range(3):  # a few steps first, so the state is not the initial one
        before = _snapshot(c)
        try:
            c.step(
                k * c.dt,
                c.robot.q_reference + 0.01 * rng.normal(size=nq),
                0.01 * rng.normal(size=n),
                c.robot.q_reference,
                z,
                z,
            )
        except pa.PinadaptError:  # e.g. a gain of 1e300: a clear error, and nothing advanced
            _identical(before, _snapshot(c))
            return
    for t, qv, dqv in steps:
        q = np.resize(np.asarray(qv, dtype=float), nq) if len(qv) else np.zeros(nq + 1)
        dq = np.resize(np.asarray(dqv, dtype=float), n) if len(dqv) else z
        before = _snapshot(c)
        try:
            tau = c.step(t, q, dq, c.robot.q_reference, z, z)
        except pa.PinadaptError:
            _identical(before, _snapshot(c))
            continue
        assert tau.shape == (n,) and np.isfinite(tau).all()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(FUZZ, max_examples=_HUNT or 15)
@given(
    st.sampled_from(LAW_NAMES),
    options(),
    st.sampled_from([0.01, 0.05, -1.0, 0.0, math.nan, 1e-9]),
)
def test_simulate_works_or_raises_its_own_errors(law, opts, T):
    try:
        c = pa.make_controller(law, "two-link", **opts)
        res = simulate(c, T=T)
    except pa.PinadaptError:
        return
    assert res.status in ("ok", "diverged", "failed")


# --------------------------------------------------------------------------- the CLI
def _tokens(tmp: Path):
    return {
        "simulate": [
            ["--law", st.sampled_from([*LAW_NAMES, "nope"])],
            ["--robot", st.sampled_from(["two-link", "ur5", "nope", str(tmp / "missing.urdf")])],
            ["--T", st.sampled_from(["0.02", "0", "-1", "nan", "abc", "1e15"])],
            ["--dt", st.sampled_from(["0.002", "0", "-0.1", "x"])],
            [
                "--gain",
                st.sampled_from(["K_d=4", "K_d=abc", "Kd=1", "dt=0.1", "noequals", "K_d=[1,2]"]),
            ],
            ["--scenario", st.sampled_from(["ideal", "unmodelled", "bogus"])],
            ["--payload", st.sampled_from(["2", "2,0,0,0.1", "x", "1,2"])],
            ["--payload-time", st.sampled_from(["0.01", "5", "-1", "inf"])],
            ["--adaptation", st.sampled_from(["projection", "bregman", "nope"])],
            ["--unknown", st.sampled_from(["link2", "nope", "base"])],
        ],
        "reproduce": [
            ["--T", st.sampled_from(["0.02", "-1", "0", "nan"])],
            ["--figures", st.sampled_from(["5", "1", "99", "x"])],
            ["--jobs", st.sampled_from(["1", "0", "-2", "x"])],
        ],
        "play": [
            ["--fps", st.sampled_from(["30", "0", "nan", "-1"])],
            ["--speed", st.sampled_from(["1", "0", "inf"])],
        ],
        "sweep": [["--jobs", st.sampled_from(["1", "0"])]],
        "info": [
            ["--robot", st.sampled_from(["two-link", "ur5", "nope"])],
            ["--unknown", st.sampled_from(["link2", "nope"])],
        ],
    }


@settings(FUZZ, max_examples=_HUNT or 30)
@given(st.data())
def test_the_cli_never_shows_a_traceback(tmp_path_factory, data):
    from pinadapt.cli import main

    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "file").write_text("x")
    (tmp / "cfg.toml").write_text(
        '[base]\nlaw = "direct"\nT = 0.02\n[grid]\n"gains.K_d" = [1, -1]\n'
    )
    (tmp / "bad.toml").write_text("[grid\n")
    tokens = _tokens(tmp)
    verb = data.draw(st.sampled_from(sorted(tokens)))
    argv = [verb]
    if verb == "play":
        argv += [data.draw(st.sampled_from([str(tmp / "nothing"), str(tmp / "file")]))]
        argv += ["--html", data.draw(st.sampled_from([str(tmp / "p.html"), str(tmp)]))]
    if verb == "sweep":
        argv += [
            data.draw(
                st.sampled_from(
                    [str(tmp / "cfg.toml"), str(tmp / "bad.toml"), str(tmp / "no.toml")]
                )
            )
        ]
    if verb in ("simulate", "reproduce", "sweep"):
        argv += ["--out", data.draw(st.sampled_from([str(tmp / "out"), str(tmp / "file")]))]
    if verb == "reproduce":
        argv += ["--no-plots", "--figures", "5", "--T", "0.02", "--jobs", "1"]
    for flag, values in data.draw(st.lists(st.sampled_from(tokens[verb]), max_size=3)):
        argv += [flag, data.draw(values)]
    if verb == "simulate" and "--T" not in argv:
        argv += ["--T", "0.02"]
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    text = err.getvalue()
    assert "Traceback" not in text, (argv, text)
    assert "internal error" not in text, (argv, text)
    assert code in (0, 1, 2), (argv, code, text)
    if code != 0:
        assert "pinadapt: error:" in text, (argv, text)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(FUZZ, max_examples=_HUNT or 25)
@given(
    st.integers(-5, 2**20),
    st.one_of(st.floats(0, 1e4), st.sampled_from([-1.0, math.nan, math.inf])),
    st.integers(-2, 3),
    st.one_of(st.floats(0, 5), st.sampled_from([-0.1, math.nan])),
    st.one_of(
        st.none(),
        st.tuples(
            st.floats(0, 1),
            st.floats(-0.1, 0.3),
            st.lists(numbers, min_size=5, max_size=7),
            st.sampled_from([None, "link2", "nope"]),
        ),
    ),
    st.sampled_from(["pinocchio", "mujoco"]),
)
def test_realistic_scenarios_work_or_raise_their_own_errors(
    counts, cutoff, delay, fric, push, engine
):
    from pinadapt.sim import Scenario

    try:
        sc = Scenario(
            encoder_counts=counts,
            velocity_cutoff=cutoff,
            delay=delay,
            friction_viscous=fric,
            friction_coulomb=fric,
            push=push,
            actuator_eta=0.01,
            saturate=True,
        )
        res = simulate(pa.make_controller("direct", "two-link"), scenario=sc, T=0.05, engine=engine)
    except pa.PinadaptError:
        return
    assert res.status in ("ok", "diverged", "failed")
