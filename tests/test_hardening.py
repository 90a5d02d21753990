"""Bad input at the public boundary: a clear error naming what is wrong, and nothing corrupted."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pinadapt as pa
from pinadapt.model.urdf import chain_urdf


def _state(c):
    """Everything a step may change: the adaptive state, t, the step count, the signals."""
    out = {"t": c.t, "steps": c.steps_}
    for k, v in vars(c).items():
        if k.endswith("_") and isinstance(v, np.ndarray):
            out[k] = v.copy()
    for k, v in c.signals().items():
        out["signal " + k] = v
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert np.array_equal(a[k], b[k], equal_nan=True), k
        else:
            assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # numpy on the inf input
@pytest.mark.parametrize("law", [name for name, _, _ in pa.list_laws()])
def test_a_failing_step_advances_nothing(law):
    c = pa.make_controller(law, "two-link")
    rng = np.random.default_rng(1)
    z = np.zeros(2)
    for k in range(5):
        c.step(0.002 * k, 0.1 * rng.normal(size=2), 0.1 * rng.normal(size=2), z, z, z)
    q, dq = 0.1 * rng.normal(size=2), 0.1 * rng.normal(size=2)
    before = _state(c)
    for bad_t, err in ((None, pa.ShapeError), (math.nan, pa.NonFiniteError), ("x", pa.ShapeError)):
        with pytest.raises(err, match="t must be"):
            c.step(bad_t, q, dq, z, z, z)
        _same(before, _state(c))
    with pytest.raises(pa.NonFiniteError, match="ddq_d contains a non-finite value at index 1"):
        c.step(0.01, q, dq, z, z, np.array([0.0, np.inf]))
    _same(before, _state(c))
    with pytest.raises(pa.ShapeError, match=r"dq has the wrong shape: expected \(2,\), got \(3,\)"):
        c.step(0.01, q, np.zeros(3), z, z, z)
    _same(before, _state(c))
    # every refused step is counted as failed, and none as a step
    assert c.diagnostics()["failed_steps"] == 5 and c.diagnostics()["steps"] == 5
    # and the next good step is the one an untouched controller would take
    twin = pa.make_controller(law, "two-link")
    rng = np.random.default_rng(1)
    for k in range(5):
        twin.step(0.002 * k, 0.1 * rng.normal(size=2), 0.1 * rng.normal(size=2), z, z, z)
    np.testing.assert_array_equal(c.step(0.01, q, dq, z, z, z), twin.step(0.01, q, dq, z, z, z))


def _urdf(tmp_path, text, name="arm.urdf"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_mimic_joint_is_refused_unless_locked(tmp_path):
    text = chain_urdf(3).replace(
        '<joint name="joint3" type="revolute">',
        '<joint name="joint3" type="revolute"><mimic joint="joint2" multiplier="1"/>',
    )
    path = _urdf(tmp_path, text)
    with pytest.raises(
        pa.RobotLoadError, match=r"'joint3' mimics 'joint2'.*lock_joints=\['joint3'\]"
    ):
        pa.load_robot(path)
    assert pa.load_robot(path, lock_joints=["joint3"]).nv == 2
    # the example arm whose fingers are coupled loads with the mimicking finger locked
    assert "panda_finger_joint2" in pa.load_robot("panda").locked_joints


I_OK = '<inertia ixx="0.1" iyy="0.1" izz="0.01" ixy="0" ixz="0" iyz="0"/>'


@pytest.mark.parametrize(
    ("inertial", "message"),
    [
        (f'<inertial><mass value="-1"/>{I_OK}</inertial>', r"link 'link2' .*mass -1 kg < 0"),
        (f'<inertial><mass value="nan"/>{I_OK}</inertial>', r"link 'link2' .*not finite"),
        (
            '<inertial><mass value="1"/><inertia ixx="-0.1" iyy="0.1" izz="0.01" ixy="0" '
            'ixz="0" iyz="0"/></inertial>',
            r"link 'link2' .*principal moment of inertia is negative",
        ),
        (
            '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.1" ixy="0" '
            'ixz="0" iyz="0"/></inertial>',
            r"link 'link2' .*triangle inequality",
        ),
        (f'<inertial><mass value="abc"/>{I_OK}</inertial>', r"link 'link2' .*not a number"),
        ("", r"joint 'joint2' \(link 'link2'.*has mass 0 kg"),
        (
            '<inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" '
            'iyz="0"/></inertial>',
            r"joint 'joint2' \(link 'link2'.*has mass 0 kg",
        ),
    ],
)
def test_an_impossible_link_fails_at_load_naming_it(tmp_path, inertial, message):
    path = _urdf(tmp_path, chain_urdf(3, links={2: inertial}))
    with pytest.raises(pa.RobotLoadError, match=message):
        pa.load_robot(path)


def test_the_inertia_check_has_a_documented_opt_out(tmp_path):
    # a massless virtual link between two joints: legal, and D stays positive definite here
    path = _urdf(tmp_path, chain_urdf(3, links={2: ""}))
    robot = pa.load_robot(path, check_inertia=False)
    assert np.linalg.eigvalsh(robot.D(robot.random_configuration(np.random.default_rng(0))))[0] > 0


def test_every_example_arm_loads():
    for name in ["two-link", *pa.EXAMPLE_ROBOTS]:
        assert pa.load_robot(name).nv >= 2


# --------------------------------------------------------------------------- saved results
@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    from pinadapt.sim import simulate

    res = simulate(pa.make_controller("direct", "two-link"), T=0.2)
    return res, res.save(tmp_path_factory.mktemp("run") / "run")


def _copy(saved, tmp_path):
    import shutil

    dst = tmp_path / "copy"
    shutil.copytree(saved[1], dst)
    return dst


def _rewrite(folder, **arrays):
    z = dict(np.load(folder / "arrays.npz"))
    z.update(arrays)
    np.savez(folder / "arrays.npz", **z)


def _with_nan(a):
    a = a.copy()
    a[7] = np.nan
    return a


def test_a_saved_result_loads_as_saved(saved):
    res, folder = saved
    back = pa.results.Result.load(folder)
    np.testing.assert_array_equal(back.q, res.q)
    assert back.status == res.status


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda f: _rewrite(f, q=np.load(f / "arrays.npz")["q"][:-3]), r"arrays\.npz: q has shape"),
        (
            lambda f: _rewrite(f, tau=_with_nan(np.load(f / "arrays.npz")["tau"])),
            r"arrays\.npz: tau has 2 NaN/inf values where the saved run had 0",
        ),
        (
            lambda f: (f / "arrays.npz").write_bytes((f / "arrays.npz").read_bytes()[:500]),
            r"arrays\.npz cannot be read .*truncated or damaged",
        ),
        (
            lambda f: (f / "result.json").write_text('{"format": "pinadapt-result/1", '),
            r"result\.json is not valid JSON",
        ),
        (
            lambda f: (f / "result.json").write_text('{"format": "pinadapt-result/1"}'),
            r"result\.json lacks the entries",
        ),
        (
            lambda f: (f / "result.json").write_bytes(b"\x89PNG\x00\xff"),
            r"result\.json is not valid JSON",
        ),
    ],
)
def test_a_damaged_result_is_one_clear_error(saved, tmp_path, damage, message):
    folder = _copy(saved, tmp_path)
    damage(folder)
    with pytest.raises(pa.ResultError, match=message):
        pa.results.Result.load(folder)


def test_a_bit_flip_in_the_arrays_is_caught(saved, tmp_path):
    folder = _copy(saved, tmp_path)
    data = bytearray((folder / "arrays.npz").read_bytes())
    data[len(data) // 3] ^= 0x10
    (folder / "arrays.npz").write_bytes(bytes(data))
    with pytest.raises(pa.ResultError, match=r"arrays\.npz"):
        pa.results.Result.load(folder)


# --------------------------------------------------------------------------- the CLI
def _cli(capsys, *argv):
    from pinadapt.cli import main

    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--out", "{tmp}/r", "--gain", "K_d=abc"], "gain K_d must be a number"),
        (
            ["simulate", "--out", "{tmp}/r", "--gain", "dt=0.01"],
            r"--gain cannot set dt \(use --dt\)",
        ),
        (["simulate", "--out", "{tmp}/r", "--T", "2", "--payload-time", "5"], "outside the run"),
        (["simulate", "--out", "{tmp}/r", "--T", "1e12"], "GiB of recorded arrays"),
        (
            ["simulate", "--out", "{tmp}/r", "--T", "-1"],
            "simulate: argument --T: expected a positive",
        ),
        (["simulate", "--out", "{tmp}/file"], "is a file, not a folder"),
        (["reproduce", "--out", "{tmp}/s", "--jobs", "0"], "positive whole number"),
        (["reproduce", "--out", "{tmp}/s", "--T", "-1"], "expected a positive number"),
        (["play", "{tmp}/nothing"], "no pinadapt Result in"),
        (["play", "{tmp}/nothing", "--fps", "nan"], "expected a finite number"),
        (["sweep", "{tmp}/bad.toml", "--out", "{tmp}/w"], "is not a valid TOML file"),
        (["sweep", "{tmp}/binary.toml", "--out", "{tmp}/w"], "is not a valid TOML file"),
        (["sweep", "{tmp}/scalar.toml", "--out", "{tmp}/w"], "must be a list of values"),
        (["sweep", "{tmp}/kd.toml", "--out", "{tmp}/w"], r"gains \['Kd'\] are not options"),
        (["sweep", "{tmp}/scalar.toml", "--out", "{tmp}/file"], "is a file, not a folder"),
        (["simulate", "--out", "{tmp}/r", "--robot", "nosuch"], "unknown robot 'nosuch'"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / "file").write_text("x")
    (tmp_path / "bad.toml").write_text("[grid\nx = 1")
    (tmp_path / "binary.toml").write_bytes(b"\x00\xff\xfe binary")
    (tmp_path / "scalar.toml").write_text('[base]\nlaw = "direct"\n[grid]\n"gains.K_d" = 3\n')
    (tmp_path / "kd.toml").write_text('[base]\nlaw = "direct"\n[grid]\n"gains.Kd" = [1, 2]\n')
    code, err = _cli(capsys, *[a.format(tmp=tmp_path) for a in argv])
    assert code == 2
    assert "pinadapt: error:" in err
    import re

    assert re.search(message, err), err


def test_cli_refuses_to_overwrite_a_result_without_force(tmp_path, capsys):
    out = str(tmp_path / "r")
    assert _cli(capsys, "simulate", "--out", out, "--T", "0.2")[0] == 0
    code, err = _cli(capsys, "simulate", "--out", out, "--T", "0.2")
    assert code == 2 and "already exists and is not empty" in err and "--force" in err
    assert _cli(capsys, "simulate", "--out", out, "--T", "0.3", "--force")[0] == 0
    assert pa.results.Result.load(out).t[-1] == pytest.approx(0.298)


def test_cli_sweep_whose_runs_all_fail_exits_non_zero(tmp_path, capsys):
    cfg = tmp_path / "neg.toml"
    cfg.write_text('[base]\nlaw = "direct"\nT = 0.2\n[grid]\n"gains.K_d" = [-1, -2]\n')
    code, err = _cli(capsys, "sweep", str(cfg), "--out", str(tmp_path / "w"), "--jobs", "1")
    assert code == 1 and "every run raised" in err and "GainError" in err


def test_a_rerun_study_keeps_nothing_stale_and_says_whether_it_finished(tmp_path):
    import json

    from pinadapt.study import reproduce

    reproduce(tmp_path, T=0.5, figures=[5], jobs=1, progress=False, plots=False, playback=False)
    (tmp_path / "failures.json").write_text("{}")  # as an earlier failing study left it
    (tmp_path / "mine.txt").write_text("a user's file")
    reproduce(tmp_path, T=0.5, figures=[3], jobs=1, progress=False, plots=False, playback=False)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "fig03_i",
        "fig03_ii",
        "fig03_iii",
    ]
    assert not (tmp_path / "failures.json").exists() and (tmp_path / "mine.txt").exists()
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["finished"] == [
        "fig03_i",
        "fig03_ii",
        "fig03_iii",
    ]
    assert "report.md" in manifest["files"]


def test_an_interrupted_study_is_marked(tmp_path, monkeypatch):
    import json

    from pinadapt.study import reproduce, runner

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "write_outputs", boom)
    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path, T=0.2, figures=[5], jobs=1, progress=False)
    assert json.loads((tmp_path / "manifest.json").read_text())["status"] == "interrupted"


def test_reproduce_refuses_a_non_positive_duration():
    from pinadapt.study import reproduce

    with pytest.raises(pa.ParameterError, match="T must be positive"):
        reproduce(None, T=-1, figures=[5], progress=False)


def test_a_scheduler_that_does_not_answer_is_a_clear_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    cfg = tmp_path / "s.toml"
    cfg.write_text('[base]\nlaw = "direct"\nT = 0.02\n[grid]\n"gains.K_d" = [1, 2]\n')
    code, err = _cli(
        capsys, "sweep", str(cfg), "--out", str(tmp_path / "w"), "--scheduler", "tcp://127.0.0.1:9"
    )
    assert code == 2 and "did not answer within 10 s" in err


def test_the_cli_says_its_version(capsys):
    from pinadapt.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"pinadapt {pa.__version__}"


def test_simulate_prints_what_the_projections_did(tmp_path, capsys):
    """`pinadapt simulate` ends its report with the controller's diagnostics, and with a
    warning line when the estimate rode a bound for most of the run."""
    from pinadapt.cli import main

    argv = ["simulate", "--robot", "ur5", "--law", "direct", "--adaptation", "projection"]
    argv += ["--payload", "2,0,0,0.05", "--T", "2", "--out", str(tmp_path / "r")]
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0
    line = next(x for x in out.splitlines() if x.startswith("diagnostics: "))
    assert "1000 steps" in line and "projections bound" in line and "budget misses" in line
    tight = [*argv[:-2], "--gain", "theta_max=0.5", "--out", str(tmp_path / "s")]
    assert main(tight) in (0, 1)
    assert "warning: the estimate rode a bound for most of the run" in capsys.readouterr().out


def test_unknown_name_messages_use_plurals():
    from pinadapt.errors import known_names_message

    assert "known bodies: 'a', 'b'" in known_names_message("body", "x", ["a", "b"])
    assert "known laws: 'direct'" in known_names_message("law", "x", ["direct"])
    with pytest.raises(pa.UnknownNameError, match="known bodies"):
        pa.load_robot("ur5").body_index("no_such_link")


def test_simulate_says_when_the_pickup_is_outside_the_run(tmp_path, capsys):
    """A run shorter than the default pickup time says there was no pickup (and does not
    print a true payload beside an estimate); an explicit --payload after the run's end is an
    error; the true payload's centre of mass is given in the frame the estimate is read in."""
    from pinadapt.cli import main

    base = ["simulate", "--robot", "ur5", "--law", "direct", "--adaptation", "projection"]
    assert main([*base, "--T", "0.5", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "no pickup within the run (T = 0.5 s" in out and "true payload" not in out
    code, err = _cli(capsys, *base, "--payload", "2", "--T", "0.5", "--out", str(tmp_path / "b"))
    assert code == 2 and "after the end of the run (--T 0.5)" in err
    argv = [*base, "--payload", "2,0,0,0.05", "--payload-body", "tool0", "--T", "2"]
    assert main([*argv, "--out", str(tmp_path / "c")]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "true payload" in x)
    # tool0 sits 0.0823 m along wrist_3_link's y axis: the payload's 5 cm along tool0's z
    assert "in wrist_3_link's frame (attached to tool0)" in line
    com = [float(v) for v in line.split("com (")[1].split(")")[0].split(",")]
    robot = pa.load_robot("ur5")
    import pinocchio as pin

    frame = robot.model.frames[robot.model.getFrameId("tool0", pin.FrameType.BODY)]
    np.testing.assert_allclose(com, frame.placement.act(np.array([0, 0, 0.05])), atol=1e-4)


def test_a_malformed_urdf_is_one_error_and_no_parser_noise(tmp_path, capfd):
    """The error says what is missing, and urdfdom's C++ lines are not printed before it."""
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        '<robot name="bad"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.raises(pa.RobotLoadError, match=r"<limit> of a .*revolute.* joint is missing"):
        pa.load_robot(bad)
    assert capfd.readouterr().err == ""


def test_every_command_has_a_description_and_every_option_a_help_with_its_default():
    """`pinadapt COMMAND --help` describes the command, and each option says what it is and,
    when it has one, its default."""
    import argparse

    from pinadapt.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, p in sub.choices.items():
        if not p.description:
            missing.append(f"{name}: no description")
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            what = f"{name} {'/'.join(a.option_strings) or a.dest}"
            if not a.help:
                missing.append(f"{what}: no help")
            elif (
                a.option_strings
                and a.default not in (None, False, argparse.SUPPRESS)
                and "default" not in a.help
            ):
                missing.append(f"{what}: its default {a.default!r} unsaid")
    assert not missing, missing


def test_a_warning_on_the_command_line_is_one_line_without_source(tmp_path):
    """An AssumptionWarning from `pinadapt simulate` (no rated payload known for the arm) is
    printed as one line naming the warning, not as Python's file:line and its source."""
    import subprocess
    import sys

    urdf = tmp_path / "chain.urdf"
    urdf.write_text(chain_urdf(3))
    argv = ["simulate", "--robot", str(urdf), "--law", "pd", "--T", "0.05"]
    proc = subprocess.run(
        [sys.executable, "-m", "pinadapt.cli", *argv, "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    err = proc.stderr
    lines = [x for x in err.splitlines() if "AssumptionWarning" in x]
    assert lines and lines[0].startswith("pinadapt: AssumptionWarning: "), err
    assert not any(".py:" in x for x in err.splitlines()), err


def test_info_reads_each_joint_with_its_unit(capsys):
    """`pinadapt info` gives a continuous joint's angle, not its (cos, sin), and a prismatic
    joint's position and effort in metres and newtons."""
    from pinadapt.cli import main

    assert main(["info", "--robot", "double_pendulum_continuous"]) == 0
    out = capsys.readouterr().out
    assert "at the reference configuration (joint1 0 rad, joint2 0 rad)" in out
    assert main(["info", "--robot", "panda"]) == 0
    out = capsys.readouterr().out
    assert "panda_joint1 87 N·m" in out and "panda_finger_joint1 100 N" in out
    assert "panda_finger_joint1 0.001 m" in out and "[" not in out.split("D(q)")[0]


def test_a_report_value_reads_as_words_not_python():
    """The study report writes no Python repr: nothing is "—", a yes/no is a word, a list its
    items, a mapping its pairs, an infinity "diverged"."""
    from pinadapt.study.claims import Claim
    from pinadapt.study.runner import _claim_sections, _fmt

    assert _fmt(None) == "—" and _fmt(True) == "yes" and _fmt(False) == "no"
    assert _fmt([None, 10.476, math.inf]) == "—, 10.48, diverged"
    assert _fmt({"Fig. 7": 0.05593, "0.1": [1.0, math.nan]}) == "Fig. 7: 0.05593; 0.1: 1, —"
    c = Claim("x", "6.2", "a claim", (2,))
    c.evidence = {"diverged at [s] direct": [None, 10.476], "best": {"Fig. 2": 0.1}}
    text = "\n".join(_claim_sections([c]))
    assert "None" not in text and "{" not in text and "[None" not in text
    assert "- diverged at [s] direct: —, 10.48" in text


def test_simulate_says_a_run_that_never_settles_in_words(tmp_path, capsys):
    from pinadapt.cli import main

    main(["simulate", "--law", "pd", "--T", "0.1", "--out", str(tmp_path / "r")])
    out = capsys.readouterr().out
    assert "settling time (0.02 rad) [s]" in out and " nan" not in out


def test_the_study_summary_counts_every_verdict():
    """`pinadapt reproduce` prints how many claims hold, hold in part, do not hold and could
    not be checked: its words cover every verdict a claim can have."""
    from pinadapt.cli.reproduce import COUNTED
    from pinadapt.study.claims import VERDICTS

    assert set(COUNTED) == set(VERDICTS.values())
