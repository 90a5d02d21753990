"""The realism scenarios act on the signal they name, and the bench ranks laws from its runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

import pinadapt as pa
from pinadapt.sim import Scenario, simulate
from pinadapt.sim.realism import (
    ENCODER_COUNTS,
    REALISM,
    VELOCITY_CUTOFF,
    arm_reference,
    perturbed_robot,
    rated_payload,
    realistic_scenario,
)
from pinadapt.sim.simulation import _Sensor


@pytest.fixture(scope="module")
def ur5():
    return pa.load_robot("ur5")


def test_encoders_quantise_at_the_stated_step(ur5):
    sc, _ = realistic_scenario(ur5, ["encoders"])
    sensor = _Sensor(ur5, sc, 0.002, np.random.default_rng(0))
    step = 2 * math.pi / ENCODER_COUNTS
    q = ur5.q_reference + np.random.default_rng(1).uniform(-1, 1, ur5.nv)
    qm, _ = sensor.measure(q, np.zeros(ur5.nv))
    counts = (qm - pin.neutral(ur5.model)) / step
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(qm - q).max() <= step / 2 + 1e-12


def test_the_velocity_estimate_follows_its_filter(ur5):
    """q = q0 + v t: the raw difference is v from the second sample on, and the first-order
    filter gives v (1 − a^k) with a = exp(−ω_c dt); the true q̇ is never returned."""
    dt, v = 0.002, np.linspace(0.1, 0.6, ur5.nv)
    sensor = _Sensor(ur5, Scenario(velocity_cutoff=VELOCITY_CUTOFF), dt, np.random.default_rng(0))
    a = math.exp(-VELOCITY_CUTOFF * dt)
    for k in range(12):
        _, dqm = sensor.measure(ur5.q_reference + v * k * dt, np.full(ur5.nv, 99.0))
        np.testing.assert_allclose(dqm, v * (1 - a**k), rtol=1e-9, atol=1e-12)


def test_noise_on_the_position_has_its_stated_size(ur5):
    sc, _ = realistic_scenario(ur5, ["noise"], seed=3)
    sensor = _Sensor(ur5, sc, 0.002, np.random.default_rng(3))
    d = [sensor.measure(ur5.q_reference, np.zeros(ur5.nv))[0] - ur5.q_reference for _ in range(400)]
    assert np.std(d) == pytest.approx(1e-3, rel=0.1)


def test_delay_friction_and_push_act_on_the_plant(ur5):
    sc, _ = realistic_scenario(ur5, ["delay", "friction", "push"], T=2.0)
    res = simulate(pa.make_controller("pd", ur5), arm_reference(ur5), scenario=sc, T=2.0)
    assert res.ok
    # one sample late: the joints get the torque of the previous sample
    np.testing.assert_array_equal(res.tau_joint[1:], res.tau[:-1])
    np.testing.assert_array_equal(res.tau_joint[0], np.zeros(ur5.nv))
    lim = ur5.effort_limit
    friction = 0.01 * lim * res.dq + 0.02 * lim * np.sign(res.dq)
    outside = (res.t < 1.0) | (res.t >= 1.2)
    np.testing.assert_allclose(res.tau_dist[outside], friction[outside], atol=1e-12)
    # during the push: minus Jᵀ w of the end body's wrench, in world axes at its origin
    data = ur5.model.createData()
    frame = ur5.model.getFrameId(ur5.end_body)
    w = np.array([20.0, 0, 0, 0, 0, 2.0])
    for k in np.flatnonzero((res.t >= 1.0) & (res.t < 1.2))[::20]:
        J = pin.computeFrameJacobian(ur5.model, data, res.q[k], frame, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(res.tau_dist[k], friction[k] - J.T @ w, atol=1e-10)


def test_the_perturbed_model_is_consistent_and_within_20_percent(ur5):
    wrong = perturbed_robot(ur5, 0.2, seed=5)
    ratios = []
    for j in range(1, ur5.model.njoints):
        a = ur5.model.inertias[j].toDynamicParameters()
        b = wrong.model.inertias[j].toDynamicParameters()
        assert pa.physical.is_consistent(b, tol=1e-12)
        nz = np.abs(a) > 1e-12
        ratios += list(b[nz] / a[nz])
    assert 0.8 <= min(ratios) and max(ratios) <= 1.2 and np.std(ratios) > 0.01
    assert ur5.model.inertias[1].mass != wrong.model.inertias[1].mass
    # the controller gets the wrong model, the plant stays the truth
    c = pa.make_controller("direct", wrong)
    assert simulate(c, arm_reference(ur5), plant=ur5, T=0.5).ok


def test_the_arm_reference_starts_at_rest_inside_the_limits(ur5):
    ref = arm_reference(ur5)
    t = np.arange(0, 20, 0.002)
    Q, dQ, _ = ref.sample(ur5, t)
    np.testing.assert_allclose(Q[0], ur5.q_reference)
    np.testing.assert_allclose(dQ[0], 0.0, atol=1e-15)
    assert np.all(np.abs(dQ) <= 0.3 * ur5.velocity_limit + 1e-12)
    assert np.all(Q >= ur5.model.lowerPositionLimit) and np.all(Q <= ur5.model.upperPositionLimit)


def test_pickup_is_the_rated_payload_and_names_are_checked(ur5):
    sc, err = realistic_scenario(ur5, ["pickup", "model-error"])
    assert sc.payloads[0].payload.mass == rated_payload(ur5) == 5.0 and err == 0.2
    assert set(REALISM) >= {"pickup", "lag", "encoders", "delay", "friction", "push"}
    with pytest.raises(pa.UnknownNameError, match="unknown realism scenario 'wind'"):
        realistic_scenario(ur5, ["wind"])


def test_a_short_bench_from_the_cli_and_its_resume(tmp_path, capsys):
    from pinadapt.cli import main

    out = tmp_path / "b"
    argv = ["bench", "--robot", "ur5", "--out", str(out), "--laws", "pd", "direct",
            "--scenarios", "pickup", "pickup+lag-severe", "--seeds", "1", "--T", "2", "--jobs", "2"]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "report:" in text and "Run `" in text
    report = (out / "report.md").read_text()
    assert "## Recommendation" in report and "## pickup+lag-severe" in report
    assert (out / "heatmap.png").stat().st_size > 10_000
    from pinadapt.study.sweep import read_table

    rows = read_table(out)
    assert len(rows) == 4 and {r["law"] for r in rows} == {"pd", "direct"}
    assert {json.loads(r["realism"])[-1] for r in rows} == {"pickup", "lag-severe"}
    # a killed bench resumes: remove two rows, rerun, only those two run again
    for f in sorted((out / "table").glob("*.parquet"))[:2]:
        f.unlink()
    from pinadapt.study.bench import bench

    again = bench("ur5", laws=["pd", "direct"], scenarios=["pickup", "pickup+lag-severe"],
                  seeds=1, T=2.0, out=out, jobs=2, progress=False)  # fmt: skip
    assert len(again.rows) == 4


def test_the_bench_compares_adaptation_rules_and_engines(tmp_path, capsys):
    """Several rules and engines are bench dimensions: each law that adapts physical
    parameters runs once per rule (``law [rule]``), every law once per engine (``law
    @engine``); the others once per engine. The report compares the engines, and the
    recommendation pools them (what to run on the arm does not depend on the simulator)."""
    import pyarrow.parquet as pq

    from pinadapt.cli import main
    from pinadapt.study.bench import bench

    out = tmp_path / "b"
    argv = ["bench", "--robot", "ur5", "--out", str(out), "--laws", "pd", "direct",
            "--scenarios", "pickup", "--seeds", "1", "--T", "1.5", "--jobs", "2",
            "--adaptation", "gradient", "projection", "--engine", "pinocchio", "mujoco"]  # fmt: skip
    assert main(argv) == 0
    assert "(Pooled over the engines pinocchio, mujoco.)" in capsys.readouterr().out
    rows = pq.read_table(out / "table.parquet").to_pylist()
    got = sorted((r["law"], json.loads(r["options"]).get("adaptation"),
                  json.loads(r["options"]).get("engine", "pinocchio")) for r in rows)  # fmt: skip
    assert got == sorted(
        [("pd", "gradient", e) for e in ("pinocchio", "mujoco")]
        + [("direct", a, e) for a in ("gradient", "projection") for e in ("pinocchio", "mujoco")]
    )
    report = (out / "report.md").read_text()
    for label in ("pd @mujoco", "direct [gradient] @pinocchio", "direct [projection] @mujoco"):
        assert f"| {label} |" in report
    engines = report.split("## Engines")[1]
    for line in engines.splitlines():
        if line.startswith("| direct") or line.startswith("| pd"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            assert float(cells[1]) < 1e-9 and cells[2] == "none", line
    # the rule changes the direct law's numbers; the engine does not
    res = bench("ur5", laws=["direct"], scenarios=["pickup"], seeds=1, T=1.5, out=out,
                adaptation="gradient,projection", engine=["pinocchio", "mujoco"], jobs=2,
                progress=False)  # fmt: skip
    by = {r["variant"]: r["rms_after_payload"] for r in res.rows}
    assert len(by) == 4 and len(res.rows) == 4  # resumed: nothing ran twice, nothing mixed in
    assert by["direct [gradient] @pinocchio"] == pytest.approx(by["direct [gradient] @mujoco"])
    assert by["direct [gradient] @pinocchio"] != pytest.approx(by["direct [projection] @pinocchio"])
    with pytest.raises(pa.UnknownNameError, match="unknown adaptation 'natural'"):
        bench("ur5", laws=["pd"], adaptation="gradient,natural", progress=False)
    with pytest.raises(pa.ParameterError, match="each name once"):
        bench("ur5", laws=["pd"], engine=["mujoco", "mujoco"], progress=False)


def test_the_bench_picks_up_and_designs_for_the_users_payload(tmp_path, capsys):
    """--payload-max sets the mass every scenario picks up and the laws' payload_max."""
    from pinadapt.cli import main
    from pinadapt.results import Result
    from pinadapt.study.sweep import read_table

    out = tmp_path / "b"
    argv = ["bench", "--robot", "ur5", "--out", str(out), "--laws", "direct", "--scenarios",
            "pickup", "--seeds", "1", "--T", "1.5", "--jobs", "1", "--payload-max", "1.5"]  # fmt: skip
    assert main(argv) == 0
    (row,) = read_table(out)
    opts = json.loads(row["options"])
    assert opts["payload_mass"] == 1.5 and opts["gains"] == {"payload_max": 1.5}
    assert "a 1.5 kg payload" in (out / "report.md").read_text()
    (run,) = sorted((out / "runs").iterdir())
    truth = Result.load(run).theta_true
    assert truth[-1][0] - truth[0][0] == pytest.approx(1.5)  # the end body gained 1.5 kg
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:  # argparse: a clear message, exit 2
        main([*argv[:-1], "-1"])
    assert stop.value.code == 2 and "--payload-max" in capsys.readouterr().err
    with pytest.raises(pa.ParameterError, match="payload_mass must be a mass > 0"):
        realistic_scenario(pa.load_robot("ur5"), ["pickup"], payload_mass=0.0)


def test_the_bench_and_simulate_take_the_drives_armature(tmp_path, capsys):
    """--armature (one value, or one per joint) reaches every run of a bench and the report
    says it; simulate takes it too; a wrong count is a clear error."""
    from pinadapt.cli import main
    from pinadapt.study.sweep import read_table

    out = tmp_path / "b"
    argv = ["bench", "--robot", "ur5", "--out", str(out), "--laws", "pd", "--scenarios",
            "pickup", "--seeds", "1", "--T", "1.5", "--jobs", "1", "--armature", "0.1"]  # fmt: skip
    assert main(argv) == 0
    (row,) = read_table(out)
    assert json.loads(row["options"])["armature"] == 0.1
    assert "rotor inertia (armature) 0.1 kg m²" in (out / "report.md").read_text()
    run = tmp_path / "s"
    assert main(["simulate", "--robot", "ur5", "--law", "pd", "--T", "0.3", "--out", str(run),
                 "--armature", *["0.1"] * 6]) == 0  # fmt: skip
    assert pa.results.Result.load(run).options["armature"] == [0.1] * 6  # kept in the Result
    capsys.readouterr()
    assert main(["info", "--robot", "ur5", "--armature", "0.1", "0.2"]) == 2
    assert "expected shape (6,), got (2,)" in capsys.readouterr().err


def test_the_robust_terms_stop_at_the_sampled_limit(ur5):
    """Under noise ‖s‖ never reaches 0 and τ̇_c = −c‖s‖² grows the robust law's damping until
    the held-torque loop breaks: the paper's law (``robust_limit=False``) diverges. With the
    default off the reference arm (and with any bounded rule) the damping of the two terms
    together, −τ_c − τ_0/δ_s, stops at the sampled-data limit λ_max(D⁻¹(K + τ I))·dt = 1 and
    the law runs through (with each term at the limit alone, the xArm7's combined-robust law
    with projection diverged under the 5 ms drive lag, and at 1.3 s under a one-sample delay)."""
    import dataclasses

    import scipy.linalg

    sc, _ = realistic_scenario(ur5, ["pickup", "noise"], seed=0)
    sc = dataclasses.replace(sc, saturate=False)  # drives that clip would hide the blow-up
    ref = arm_reference(ur5)
    paper = pa.make_controller("combined-robust", ur5, robust_limit=False)
    assert paper.robust.bound is None
    assert simulate(paper, ref, scenario=sc, T=10.0).status == "diverged"
    D = ur5.D(ur5.q_reference)
    for options in ({}, {"adaptation": "projection", "robust_limit": None}):
        c = pa.make_controller("combined-robust", ur5, **options)
        lam = scipy.linalg.eigh(c.gains.K + c.robust.bound * np.eye(ur5.nv), D, eigvals_only=True)[
            -1
        ]
        assert lam * c.dt == pytest.approx(1.0, rel=1e-6)
        res = simulate(c, ref, scenario=sc, T=10.0)
        assert res.ok and res.metrics["rms_after_payload"] < 0.05, options
        # the two terms together: τ_c s + τ_0 sgn(s) has the slope τ_c + τ_0/δ_s at s = 0
        tc, t0 = c.robust.gains_
        assert -tc - t0 / 0.01 <= c.robust.bound * (1 + 1e-12), (tc, t0)
    vsa = pa.make_controller("vsa1", ur5, robust=True)
    assert vsa.robust.bound == pytest.approx(c.robust.bound)
    # on the reference arm the paper's law is unbounded unless the rule is
    assert pa.make_controller("combined-robust").robust.bound is None
    assert pa.make_controller("combined-robust", adaptation="projection").robust.bound > 0


# ---------------------------------------------------------------------------- defaults on any arm
#: the bar of the defaults: RMS error after a rated-payload pickup on every joint [rad]
DEFAULTS_BAR = 0.02
#: the laws the rule is about (every adaptive law of the paper's §3)
DEFAULTS_LAWS = ("direct", "composite", "combined", "indirect")


#: the drives' rotor inertia the armature tests give every joint [kg m²]: MuJoCo Menagerie's
#: UR10e and xArm7 models use this value (untuned, by their notes); a URDF has none
ARMATURE = 0.1


def _worst_joint_after_pickup(robot, law, **options):
    sc, _ = realistic_scenario(robot, ["pickup"])
    ctrl = pa.make_controller(law, robot, **options)
    res = simulate(ctrl, arm_reference(robot), scenario=sc, T=10.0)
    assert res.ok, f"{robot.name} {law}: {res.status} {res.message}"
    return float(np.sqrt(np.mean(res.e[res.t >= 1.0] ** 2, axis=0)).max())


def _defaults_rule(name, laws=DEFAULTS_LAWS):
    robot = pa.load_robot(name)
    ct = _worst_joint_after_pickup(robot, "computed-torque")
    for law in laws:
        worst = _worst_joint_after_pickup(robot, law)
        assert worst <= DEFAULTS_BAR, f"{name} {law}: worst joint {worst:.4f} rad"
        assert worst < ct, f"{name} {law}: {worst:.4f} rad, computed torque {ct:.4f}"
        if law == "indirect":
            # and against computed torque with the indirect law's own (stiffer) feedback: the
            # gain is the estimator's, not the feedback's
            c = pa.make_controller("indirect", robot)
            same = _worst_joint_after_pickup(robot, "computed-torque", K_v=c.K_v, K_p=c.K_p)
            assert worst < 0.2 * same, f"{name}: {worst:.4f} rad, same-feedback CT {same:.4f}"


@pytest.mark.parametrize("name", ["ur5", "panda_arm", "kinova"])
def test_the_defaults_track_a_rated_payload_on_every_joint(name):
    """Item 4 of the bench's rule: with no gains given, the adaptive laws track the arm's rated
    payload (UR5 5 kg, Panda 3 kg, Kinova 20 % of its mass) picked up at t = 1 s to 0.02 rad RMS
    on every joint over the 9 s after it, better than computed torque with the nominal model."""
    _defaults_rule(name)


def _known(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "law"),
    [
        ("ur3", "direct"),
        ("ur3", "composite"),
        ("ur3", "combined"),
        ("ur3", "indirect"),
        pytest.param(
            "ur10",
            "direct",
            marks=_known("0.026 rad: 10 kg on a 5e-4 kg m² wrist (met with drives)"),
        ),
        pytest.param("ur10", "composite", marks=_known("0.028 rad")),
        pytest.param("ur10", "combined", marks=_known("0.025 rad")),
        pytest.param("ur10", "indirect", marks=_known("0.051 rad")),
        ("z1", "direct"),
        ("z1", "composite"),
        ("z1", "combined"),
        ("z1", "indirect"),
        ("xarm7", "direct"),
        ("xarm7", "composite"),
        ("xarm7", "combined"),
        ("xarm7", "indirect"),
    ],
)
def test_the_defaults_track_a_rated_payload_on_the_other_arms(name, law):
    """The same rule on the other fixed-base arms of example-robot-data; the known misses are
    strict xfails (they fail loudly once met) and are in the README's table."""
    _defaults_rule(name, (law,))


def test_ur10s_miss_is_its_urdfs_missing_drive_inertia():
    """UR10's bare wrist (5·10⁻⁴ kg m² about its axis) caps its feedback at 2 ms, and the direct
    law misses the bar there (a strict xfail above); with rotor inertias of 0.1 kg m² on every
    joint (what a geared drive reflects; load_robot's armature) the defaults meet it."""
    robot = pa.load_robot("ur10", armature=ARMATURE)
    worst = _worst_joint_after_pickup(robot, "direct")
    ct = _worst_joint_after_pickup(robot, "computed-torque")
    assert worst <= DEFAULTS_BAR < ct, (worst, ct)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur10", "xarm7"])
@pytest.mark.parametrize("law", DEFAULTS_LAWS)
def test_with_drive_inertia_the_light_wrists_meet_the_bar(name, law):
    """The defaults rule on the two arms whose bare wrists miss it or ride the sampled limit,
    with rotor inertias of 0.1 kg m² per joint (armature): every adaptive law meets it."""
    robot = pa.load_robot(name, armature=ARMATURE)
    ct = _worst_joint_after_pickup(robot, "computed-torque")
    worst = _worst_joint_after_pickup(robot, law)
    assert worst <= DEFAULTS_BAR and worst < ct, (worst, ct)


def test_the_default_feedback_follows_the_loaded_inertia_within_the_sampled_limit(ur5):
    """K = k_s diag(D_loaded(q_ref)) with the payload allowance, each joint cut to a common
    bandwidth where λ_max(D⁻¹K) dt would pass the margin; payload_max moves it."""
    from pinadapt.control import defaults

    xarm = pa.load_robot("xarm7")
    for robot in (ur5, xarm):
        params = pa.Parameters(robot)
        K = np.asarray(defaults.law_options(params, "direct")["P_ll"]) / 0.8
        target = defaults.FEEDBACK_RATE * np.diag(defaults.loaded_robot(robot).D(robot.q_reference))
        assert np.all(K <= target * (1 + 1e-12))
        ratio, _ = defaults.sampled_limit(robot, K, 0.002)
        assert ratio <= defaults.SAMPLED_MARGIN * (1 + 1e-9)
        if robot is ur5:  # no joint needs the cap: K is the loaded target itself
            assert np.allclose(K, target)
            assert target[5] > 1.5 * defaults.FEEDBACK_RATE * robot.D(robot.q_reference)[5, 5]
        else:  # the xArm7's 1e-4 kg m² wrist is cut, the shoulder keeps its target
            assert K[6] < 0.5 * target[6] and K[1] == pytest.approx(target[1])
            assert ratio == pytest.approx(defaults.SAMPLED_MARGIN, rel=1e-3)
    light = pa.default_options(pa.Parameters(ur5), "direct", payload_max=0.0)["P_ll"]
    heavy = pa.default_options(pa.Parameters(ur5), "direct", payload_max=10.0)["P_ll"]
    assert np.all(np.asarray(heavy) > np.asarray(light))
    c = pa.make_controller("pd", ur5, payload_max=0.0)
    assert np.allclose(np.diag(c.gains.P_ll), light)
    with pytest.raises(pa.GainError, match="payload_max must be a mass >= 0"):
        pa.make_controller("direct", ur5, payload_max=-1.0)


def test_the_default_adaptation_rates_by_kind_and_their_sampled_cap(ur5):
    """Mass and first moments adapt at γ = 70 /s (a payload's weight acts through them), the
    rotational inertias at 2 /s, the combined laws' VS gains at 0.2 /s; at a slow sample rate
    the fast rate is lowered until the adaptation loop's ω_a dt is at the margin."""
    from pinadapt.control import defaults

    params = pa.Parameters(ur5)
    for dt, fast in ((0.002, True), (0.01, False)):
        o = defaults.law_options(params, "direct", dt)
        K = np.asarray(o["P_ll"]) / 0.8
        c_w, _ = defaults.regressor_scales(params, K)
        rate = np.asarray(o["K_d"]) * c_w
        kinds = [n.rpartition(".")[2] for n in params.names]
        grav = np.array([k == "m" or k.startswith("mc") for k in kinds])
        assert np.allclose(rate[~grav], defaults.ADAPT_RATE)
        assert np.allclose(np.asarray(o["P_s"]) * c_w, defaults.ADAPT_RATE)
        assert np.allclose(np.asarray(o["K_d_slow"]) * c_w, defaults.ADAPT_RATE)
        combined = defaults.law_options(params, "combined", dt)["P_s"]
        assert np.allclose(np.asarray(combined) * c_w, defaults.ADAPT_RATE_VS_COMBINED)
        if fast:
            assert np.allclose(rate[grav], defaults.ADAPT_RATE_GRAVITY)
        else:
            assert defaults.ADAPT_RATE < rate[grav][0] < defaults.ADAPT_RATE_GRAVITY
            _, _, states = defaults.regressor_scales(params, K, keep=True)
            omega = max(
                np.sqrt(np.linalg.eigvals(np.linalg.solve(D, (W * o["K_d"]) @ W.T)).real.max())
                for D, W in states
            )
            assert omega * dt == pytest.approx(defaults.ADAPT_MARGIN, rel=2e-3)


def test_the_projection_box_bounds_a_light_wrists_inertia_for_the_sampled_loop():
    """Under velocity noise the gradient law's inertia estimate about a joint drifts up (the
    mean of q̈_r,j s_j is −Λσ²) until D̂ Λ dt ≫ d_j breaks the held loop; the default projection
    box stops I_aa at INERTIA_MARGIN d_j / (Λ dt). xArm7 (last joint 1.4e-4 kg m²) with its
    rated payload and 1 mrad noise: gradient diverges, projection runs the 10 s."""
    from pinadapt.control import defaults

    robot = pa.load_robot("xarm7")
    params = pa.Parameters(robot)
    ((k, bound),) = defaults.sampled_inertia_bound(params, 0.002, 4.0)
    assert params.names[k] == "link7.I_zz"
    d7 = min(1.0 / np.linalg.inv(robot.D(q))[6, 6] for q in defaults.postures(robot))
    assert bound == pytest.approx(defaults.INERTIA_MARGIN * d7 / (4.0 * 0.002))
    assert 0.005 < bound < 0.012  # a 3.5 kg payload within ~5 cm of the axis fits
    c = pa.make_controller("direct", robot, adaptation="projection")
    assert c.rule.set.hi[k] == pytest.approx(bound)  # the law's projection set
    assert defaults.default_adaptation(params, dt=0.002, Lambda=4.0).theta_max[k] == bound
    # a 1 ms loop doubles the bound; a user's theta_max wins
    assert defaults.default_adaptation(params, dt=0.001, Lambda=4.0).theta_max[k] == (
        pytest.approx(2 * bound)
    )
    mine = defaults.default_adaptation(params, theta_max=1.0)
    assert mine.theta_max[k] == 1.0
    sc, _ = realistic_scenario(robot, ["pickup", "noise"], seed=0)
    ref = arm_reference(robot)
    grad = simulate(pa.make_controller("direct", robot), ref, scenario=sc, T=10.0)
    assert grad.status == "diverged"
    theta = grad.signals["theta_hat"][:, k]
    assert theta[np.searchsorted(grad.t, 0.8)] > 5 * params.theta()[k]  # drift before the pickup
    proj = simulate(c, ref, scenario=sc, T=10.0)
    assert proj.ok
    assert proj.signals["theta_hat"][:, k].max() <= bound * (1 + 1e-9)


def test_the_indirect_defaults_weight_the_error_and_project(ur5):
    """The indirect law off the reference arm: R = diag(1/D_ii(q_ref)) with mean 1, the
    gradient estimator at 70 s⁻¹ for masses and first moments and 0.05 s⁻¹ for the rest (in
    the metric E[W_jᵀ R W_j]), the feedback 2 Λ_c r / Λ_c² r, and the projection. The weighting
    pays under noise: unweighted, UR5's error under 1 mrad of position noise is 6× larger."""
    from pinadapt.control.defaults import regressor_scales

    c = pa.make_controller("indirect", ur5)
    d = np.diag(c.params.inertia_matrix(ur5.q_reference, c.theta0))
    np.testing.assert_allclose(np.diag(c.R), (1 / d) / np.mean(1 / d))
    assert c.estimator == "gradient" and c.rule.kind == "projection"
    c_w, _ = regressor_scales(c.params, 1.0 / np.diag(c.R))
    rate = np.diag(c.K_d) * c_w
    kinds = [n.rpartition(".")[2] for n in c.params.names]
    for k, kind in enumerate(kinds):
        expected = 70.0 if kind == "m" or kind.startswith("mc") else 0.05
        assert rate[k] == pytest.approx(expected, rel=1e-9), c.params.names[k]
    loaded = pa.control.defaults.loaded_robot(ur5)
    r = np.diag(loaded.D(ur5.q_reference)) / np.diag(ur5.D(ur5.q_reference))
    r = np.clip(r, 1.0, 0.2 / (2 * 20.0 * 0.002))
    np.testing.assert_allclose(np.diag(c.K_v), 40.0 * r)
    np.testing.assert_allclose(np.diag(c.K_p), 400.0 * r)
    assert (r > 1.0).all()

    import dataclasses

    clipped, _ = realistic_scenario(ur5, ["pickup", "noise"], seed=0)

    def worst(sc, **options):
        res = simulate(
            pa.make_controller("indirect", ur5, **options), arm_reference(ur5), scenario=sc, T=10.0
        )
        assert res.ok, res.message
        return float(np.sqrt(np.mean(res.e[res.t >= 1.0] ** 2, axis=0)).max())

    # the weighting against none, on drives that do not clip (on drives that do, the unweighted
    # law's estimate blows up at 1.6 s, and the bench's saturation columns show the weighted one
    # asking more than UR5's drives give under noise)
    free = dataclasses.replace(clipped, saturate=False)
    assert worst(free) < 0.25 * worst(free, R=1.0)


def test_every_scenario_clips_at_the_drives_and_reports_the_demand(ur5):
    """Real drives saturate: every realism scenario clips the torque at the effort limits, and
    simulate reports what the law commanded before the clip (its peak against the limit, the
    share of samples clipped). A limit of a tenth of the URDF's is exceeded at once."""
    for names in (["pickup"], ["pickup", "noise"], []):
        sc, _ = realistic_scenario(ur5, names)
        assert sc.saturate
    weak = ur5.with_effort_limit(0.1 * ur5.effort_limit)
    sc, _ = realistic_scenario(weak, ["pickup"])
    res = simulate(pa.make_controller("direct", weak), arm_reference(weak), scenario=sc, T=1.5)
    m = res.metrics
    assert m["effort_demand_ratio"] > 1.0 and 0.0 < m["saturated_share"] <= 1.0
    assert np.all(np.abs(res.tau) <= weak.effort_limit + 1e-12)  # the plant got the clipped τ
    strong = ur5.with_effort_limit(1e6)
    sc, _ = realistic_scenario(strong, ["pickup"])
    res = simulate(pa.make_controller("direct", strong), arm_reference(strong), scenario=sc, T=1.5)
    assert res.metrics["saturated_share"] == 0.0 and res.metrics["effort_demand_ratio"] < 1e-3
    with pytest.raises(pa.ParameterError, match=r"effort_limit must be one number > 0 or 6"):
        ur5.with_effort_limit([1.0, 2.0])
    with pytest.raises(pa.ParameterError, match="effort_limit"):
        ur5.with_effort_limit(-1.0)


def test_a_law_the_drives_cannot_follow_is_not_recommended():
    """The ranking: the best-ranked law that its drives clipped in more than 5 % of a scenario's
    samples is passed over, and the recommendation says why, with the numbers."""
    from pinadapt.study.bench import _rank

    def row(law, sc, rms, share, demand):
        return {"variant": law, "law": law, "realism": json.dumps(sc.split("+")), "status": "ok",
                "rms_after_payload": rms, "saturated_share": share,
                "effort_demand_ratio": demand}  # fmt: skip

    rows = [row("indirect", "pickup", 1e-4, 0.0, 0.9), row("indirect", "pickup+push", 1e-3, 0.08, 12.8),
            row("direct", "pickup", 1e-3, 0.0, 0.5), row("direct", "pickup+push", 2e-3, 0.0, 0.8)]  # fmt: skip
    ranking, text, best = _rank(rows, ["indirect", "direct"], ["pickup", "pickup+push"])
    assert best == "direct"
    assert ranking[0][0] == "indirect"  # still ranked by its error
    assert text.startswith("Run `direct`")
    assert (
        "`indirect` (it commanded 12.8× the effort limit" in text and "8 % of the samples" in text
    )


def test_the_bench_takes_the_users_effort_limits_and_says_what_the_urdf_lacks(tmp_path):
    from pinadapt.study.bench import bench

    res = bench("ur5", laws=["pd"], scenarios=["pickup"], seeds=1, T=1.5, jobs=1,
                effort_limit=20.0, out=tmp_path / "b", progress=False)  # fmt: skip
    (row,) = res.rows
    assert row["saturated_share"] > 0.0  # 20 N·m: the shoulder cannot hold the arm
    report = (tmp_path / "b" / "report.md").read_text()
    assert "the given effort limits" in report and "no drive inertia" in report
    assert "clipped [% of samples]" in report


def test_the_bench_runs_a_scenario_without_a_seeded_effect_once(tmp_path):
    from pinadapt.sim.realism import SEEDED, is_seeded
    from pinadapt.study.bench import bench

    assert is_seeded("pickup+noise") and is_seeded(["pickup", "model-error"])
    assert not is_seeded("pickup+lag+friction") and not is_seeded("ideal")
    assert set(SEEDED) == {"noise", "model-error", "arm"}
    res = bench("ur5", laws=["pd"], scenarios=["pickup+noise", "pickup"], seeds=2, T=1.5,
                jobs=1, out=tmp_path / "b", progress=False)  # fmt: skip
    runs = [(r["realism"], r["seed"]) for r in res.rows]
    assert sorted(runs) == sorted(
        [('["pickup", "noise"]', 0), ('["pickup", "noise"]', 1), ('["pickup"]', 0)]
    ), runs
    assert res.rows[0]["realism"] == '["pickup", "noise"]'  # the order given
    noisy = [r["rms_after_payload"] for r in res.rows if "noise" in r["realism"]]
    assert noisy[0] != noisy[1]  # what the seeds vary does vary
    report = (tmp_path / "b" / "report.md").read_text()
    assert "3 runs of 1.5 s" in report
    assert "2 seeds of each scenario with a seeded effect" in report
    assert "a seed changes nothing there: pickup)" in report


def test_the_cli_bench_takes_effort_limits(tmp_path, capsys):
    from pinadapt.cli import main

    out = tmp_path / "b"
    argv = ["bench", "--robot", "ur5", "--out", str(out), "--laws", "pd", "--scenarios", "pickup",
            "--seeds", "1", "--T", "1.5", "--jobs", "1", "--effort-limit", "20"]  # fmt: skip
    assert main(argv) == 0
    assert "the given effort limits" in (out / "report.md").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:  # argparse names the value; exit status 2
        main(["bench", "--robot", "ur5", "--out", str(tmp_path / "c"), "--effort-limit", "-1"])
    assert exc.value.code == 2
    assert "expected a positive number, got '-1'" in capsys.readouterr().err


def test_the_cli_benches_a_tree_that_branches_at_its_base(tmp_path, capsys):
    """Solo's legs by path: the default unknowns (each leg's end body) and an explicit set of
    several links from --unknown both reach every law and every run finishes."""
    from pinadapt.cli import main
    from pinadapt.study.sweep import read_table

    solo = str(pa.model.urdf.example_robot_data_dir() / "solo_description/robots/solo12.urdf")
    for name, extra in (("a", []), ("b", ["--unknown", "FL_LOWER_LEG", "HR_LOWER_LEG"])):
        out = tmp_path / name
        argv = ["bench", "--robot", solo, "--out", str(out), "--laws", "direct", "--scenarios",
                "pickup", "--seeds", "1", "--T", "1.5", "--jobs", "1", *extra]  # fmt: skip
        assert main(argv) == 0
        (row,) = read_table(out)
        assert row["status"] == "ok"
        unknown = json.loads(row["options"])["unknown"]
        assert unknown == (["FL_LOWER_LEG", "HR_LOWER_LEG"] if extra else None)
    capsys.readouterr()


def test_the_indirect_law_on_panda_keeps_tracking_with_every_rule(tmp_path, capsys):
    """With the payload in the hand (link 7), the indirect law tracks the CLI's default pickup
    on Panda with the gradient and the natural rule alike; with the finger as the end body the
    natural rule diverged at 1.14 s and the gradient peaked at 25 kN·m."""
    from pinadapt.cli import main

    for rule in ("gradient", "bregman"):
        argv = ["simulate", "--robot", "panda", "--law", "indirect", "--adaptation", rule,
                "--T", "2", "--out", str(tmp_path / rule)]  # fmt: skip
        assert main(argv) == 0
        text = capsys.readouterr().out
        assert "status                         ok" in text, rule
        assert "panda_link7: mass" in text
        peak = float(text.split("peak torque [N·m]")[1].split()[0])
        assert peak < 100.0, rule  # the drives' largest limit is 87 N·m


def test_the_recommendation_calls_a_failed_or_runaway_run_what_it_is():
    """A failed run and a run whose error ran past RUNAWAY are no survivors of the severe lag,
    and a law passed over between the recommended one and the next has its reason."""
    from pinadapt.study.bench import RUNAWAY, SEVERE, _rank

    def row(law, sc, rms, status="ok", peak=0.1):
        return {"variant": law, "law": law, "realism": json.dumps(sc.split("+")),
                "status": status, "rms_after_payload": rms, "max_after_payload": peak,
                "saturated_share": 0.0, "effort_demand_ratio": 0.5}  # fmt: skip

    scs = ["pickup", "pickup+push", SEVERE]
    rows = [
        row("direct", "pickup", 1e-3),
        row("direct", "pickup+push", 1e-3),
        row("direct", SEVERE, 60.0, peak=10 * RUNAWAY),  # finished, but ran away
        row("composite", "pickup", 1.5e-3),
        row("composite", "pickup+push", math.nan, status="failed"),  # a non-finite torque
        row("composite", SEVERE, 0.2),
        row("indirect", "pickup", 5e-3),
        row("indirect", "pickup+push", 2e-3),
        row("indirect", SEVERE, math.nan, status="failed"),
    ]
    ranking, text, best = _rank(rows, ["direct", "composite", "indirect"], scs)
    assert best == "direct"
    assert [law for law, _ in ranking] == ["direct", "composite", "indirect"]
    assert text.startswith("Run `direct`: no run of it diverged, failed or ran away")
    assert "Next: `indirect`" in text
    assert "Passed over between them: `composite` (pickup+push: 1 failed of 1)." in text
    assert text.endswith(
        "Under the severe lag (η = 0.1 s) only composite survives (no run diverged, failed or "
        "ran away past 3.14 rad)."
    )
    # every law went wrong somewhere: none is recommended, though the text names laws
    rows[1] = row("direct", "pickup+push", math.nan, status="failed")
    rows[7] = row("indirect", "pickup+push", 5.0, peak=2 * RUNAWAY)
    ranking, text, best = _rank(rows, ["direct", "composite", "indirect"], scs)
    assert best is None and text.startswith("Every law diverged")
    assert "Run `" not in text


def test_the_arm_loop_limits_the_commands_rate_and_loses_its_share(ur5):
    """The ``arm`` effect: the controller at the arm's period, its command (the torque less the
    arm's weight) changing by at most 1000 N·m/s · dt per sample, 3 % of the commands lost (the
    plant holds the one before), joint friction; the controller is told what was sent."""
    from pinadapt.sim.realism import ARM_LOST_SHARE, ARM_PERIOD, ARM_TORQUE_RATE

    sc, _ = realistic_scenario(ur5, ["pickup", "arm"], T=3.0)
    assert (sc.period, sc.torque_rate, sc.lost_share) == (1e-3, 1000.0, 0.03)
    assert np.any(np.asarray(sc.friction_coulomb) > 0)
    with pytest.raises(pa.ParameterError, match=r"make it with dt=0\.001"):
        simulate(pa.make_controller("direct", ur5), arm_reference(ur5), scenario=sc, T=1.0)
    ctrl = pa.make_controller("direct", ur5, dt=ARM_PERIOD)
    told = []
    own = ctrl.applied
    ctrl.applied = lambda tau: (told.append(np.array(tau, copy=True)), own(tau))[1]
    res = simulate(ctrl, arm_reference(ur5), scenario=sc, T=3.0)
    assert res.ok and len(told) == res.t.size
    g = np.array([ur5.G(q) for q in res.q])
    sent = np.array(told) - g  # the commands, as a Franka's FCI receives them
    applied = res.tau - g
    step = np.abs(np.diff(np.vstack([np.zeros(ur5.nv), sent]), axis=0)).max()
    assert step <= ARM_TORQUE_RATE * ARM_PERIOD * (1 + 1e-9)
    held = np.flatnonzero(np.abs(applied - sent).max(axis=1) > 1e-9)
    assert res.metrics["lost_cycles"] == held.size  # every difference is a lost command
    assert abs(held.size / res.t.size - ARM_LOST_SHARE) < 0.01, held.size
    after = held[held > 0]
    np.testing.assert_allclose(applied[after], applied[after - 1], atol=1e-9)
    assert res.metrics["rate_limited_share"] > 0  # the first samples' jump at least
    assert res.metrics["rms_error"] < 0.05, res.metrics["rms_error"]


def test_the_bench_runs_the_arm_loop_at_its_period(tmp_path):
    from pinadapt.study.bench import DEFAULT_SCENARIOS, bench

    assert "pickup+arm" in DEFAULT_SCENARIOS
    b = bench("ur5", laws=["pd", "indirect"], scenarios=["pickup+arm"], seeds=1, T=2.0,
              out=tmp_path / "b", jobs=1, progress=False)  # fmt: skip
    assert all(r["status"] == "ok" for r in b.rows), [r["message"] for r in b.rows]
    assert {json.loads(r["options"])["dt"] for r in b.rows} == {0.001}  # the arm's period
    assert "## pickup+arm" in b.report_path.read_text()
