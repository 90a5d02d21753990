"""The robot-derived defaults (pinadapt.control.defaults), each against what its docstring promises."""

from __future__ import annotations

import numpy as np
import pytest

import pinadapt as pa
from pinadapt.control import defaults as D
from pinadapt.control.preset import PAPER
from pinadapt.sim.reference import ReferenceModel


@pytest.fixture(scope="module")
def ur5():
    return pa.load_robot("ur5")


def test_payload_allowance(ur5):
    assert D.payload_allowance(ur5) == D.RATED_PAYLOAD["ur5"] == 5.0
    assert D.payload_allowance(ur5, 2.5) == 2.5
    z1 = pa.load_robot("z1")  # no rated payload on record: 20 % of the moving mass
    assert D.payload_allowance(z1) == pytest.approx(0.2 * z1.inertial_parameters()[0::10].sum())
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(pa.GainError, match="payload_max must be a mass >= 0"):
            D.payload_allowance(ur5, bad)


def test_loaded_robot_carries_the_allowance_at_the_flange(ur5):
    loaded = D.loaded_robot(ur5)
    dm = loaded.inertial_parameters()[0::10].sum() - ur5.inertial_parameters()[0::10].sum()
    assert dm == pytest.approx(5.0)
    assert D.loaded_robot(ur5, 0.0) is ur5


def test_capped_feedback_respects_the_sampled_margin():
    """The cap holds λ_max(D⁻¹ K) dt at the margin where the target breaks it, and leaves a
    target that is inside it alone."""
    xarm = pa.load_robot("xarm7")
    target = D.FEEDBACK_RATE * np.diag(D.loaded_robot(xarm).D(xarm.q_reference))
    assert D.sampled_limit(xarm, target, 0.002)[0] > D.SAMPLED_MARGIN
    K = D.capped_feedback(xarm, target, 0.002)
    assert D.sampled_limit(xarm, K, 0.002)[0] == pytest.approx(D.SAMPLED_MARGIN, rel=1e-3)
    assert np.all(K <= target) and np.sum(K < target) <= 3  # the wrist joints only
    small = 0.1 * K
    np.testing.assert_array_equal(D.capped_feedback(xarm, small, 0.002), small)


def test_adaptation_rates_per_column(ur5):
    """Masses and first moments at the fast rate, the rest at the slow one, both measured in
    the regressor's metric E[W_jᵀ K⁻¹ W_j]."""
    params = pa.Parameters(ur5)
    K = np.full(ur5.nv, 5.0)
    K_d, slow, _ = D.adaptation_rates(params, K, 0.002)
    c_w, _ = D.regressor_scales(params, K)
    fast = D.fast_columns(params)
    assert fast.tolist() == [True] * 4 + [False] * 6  # m, mc_x, mc_y, mc_z; then inertias
    np.testing.assert_allclose((K_d * c_w)[fast], D.ADAPT_RATE_GRAVITY)
    np.testing.assert_allclose((K_d * c_w)[~fast], D.ADAPT_RATE)
    np.testing.assert_allclose(slow * c_w, D.ADAPT_RATE)


def test_switching_bounds_cover_twice_the_nominal(ur5):
    params = pa.Parameters(ur5)
    theta = params.theta()
    bar = D.switching_bounds(params, theta)
    assert np.all(bar >= 2 * np.abs(theta) - 1e-15)
    assert np.all(bar[1:4] >= 0.25 * np.abs(theta[1:4]).max())  # first moments, nominally ~0


def test_body_box_holds_the_body_and_a_payload_within_reach():
    pi = pa.load_robot("ur5").inertial_parameters()[-10:]
    lo, hi = D.body_box(pi, 1.5 * pi[0] + 5.0, 0.25)
    loaded = pi + pa.Payload.point(5.0, (0.0, 0.0, 0.2)).to_inertia().toDynamicParameters()
    assert np.all(lo <= pi) and np.all(pi <= hi)
    assert np.all(lo <= loaded) and np.all(loaded <= hi)


def test_whole_bodies_and_the_paper_setup():
    params = pa.Parameters(pa.load_robot("two-link"))
    assert PAPER.applies(params) and D.whole_bodies(params) == []
    ur5 = pa.Parameters(pa.load_robot("ur5"))
    ((body, idx),) = D.whole_bodies(ur5)
    assert not PAPER.applies(ur5) and idx.tolist() == list(range(10))
    assert ur5.robot.body_names[body] == "wrist_3_link"


def test_the_factory_takes_its_defaults_from_here(ur5):
    params = pa.Parameters(ur5)
    opts = D.law_options(params, "direct", 0.002)
    ctrl = pa.make_controller("direct", ur5)
    np.testing.assert_array_equal(np.diag(ctrl.K_d), opts["K_d"])
    np.testing.assert_allclose(np.diag(ctrl.gains.P_ll), opts["P_ll"])


_REQUIRED = {
    "direct": ("K_d",),
    "indirect": ("K_d", "K_v", "K_p"),
    "composite": ("K_d",),
    "vsc": (),
    "vsa1": ("P_s",),
    "vsa2": ("P_s",),
    "vsa3": ("P_s",),
    "combined": ("K_d", "P_s"),
    "combined-robust": ("K_d", "P_s"),
}


@pytest.mark.parametrize("robot", ["two-link", "ur5"])
@pytest.mark.parametrize("law", list(_REQUIRED))
def test_a_law_class_built_directly_agrees_with_the_factory(robot, law):
    """One layer of defaults: a law class given only the gains that define it (and the
    factory's linear gains) fills in every other option as the factory does."""
    params = pa.Parameters(pa.load_robot(robot))
    made = pa.make_controller(law, params=params)
    entry = pa.LAWS[law]
    opts = D.law_options(params, law, made.dt)
    given = {k: opts[k] for k in _REQUIRED[law]}
    direct = entry.cls(pa.Parameters(pa.load_robot(robot)), made.gains, **entry.fixed, **given)
    assert direct.options() == made.options()


def test_no_default_bound_excludes_the_truth(tmp_path):
    """The §6 arm under another name (a gram heavier first link, so not the paper's arm), its
    paper's unknowns of link 2 and the §6 gains given: the indirect law's default rule off the
    paper's arm (the projection) has no upper bound the user did not give, so it tracks as the
    unbounded gradient rule does (it used to stop the mass at a 22.5 kg guess while the payload
    makes link 2 31.4 kg: 0.35 rad RMS)."""
    import re

    from pinadapt.sim import PayloadEvent, paper_scenario, simulate

    text = (pa.model.urdf.robots_dir() / "two_link.urdf").read_text()
    mass = re.findall(r'<mass value="([^"]*)"', text)[0]
    path = tmp_path / "arm.urdf"
    path.write_text(text.replace(f'<mass value="{mass}"', f'<mass value="{float(mass) + 1e-3}"'))
    robot = pa.load_robot(str(path))
    assert robot.arm is None
    gains = dict(P_ll=10, P_cc=10, Gamma=40, K_d=4, K_v=8, K_p=16)
    rms = {}
    for rule in ("projection", "gradient"):
        with pytest.warns(pa.AssumptionWarning, match="allowance of 5.45 kg"):
            ctrl = pa.make_controller(
                "indirect", robot, unknown=PAPER.unknowns, adaptation=rule, **gains
            )
        if rule == "projection":
            assert np.isposinf(ctrl.rule.set.hi[:2]).all()  # m2 and I_yy: no guessed ceiling
        sc = paper_scenario("ideal", payload=PayloadEvent(1.0, PAPER.payload(), "link2"))
        res = simulate(ctrl, ReferenceModel(), scenario=sc, T=6.0, q0=PAPER.q0)
        assert res.ok
        rms[rule] = float(np.sqrt(np.mean(res.e[res.t >= 4.0] ** 2)))
    assert rms["projection"] <= rms["gradient"] * (1 + 1e-6) + 1e-9
    assert rms["projection"] < 1e-3


def test_the_default_bounds_are_the_signs_and_the_users_statement(ur5):
    """Off the paper's arm the default set is physical consistency (the LMI with its margin)
    and the signs every body has (m ≥ 0, the diagonal of its inertia ≥ 0); a payload_radius is
    the user's statement of what the arm may carry, and builds the box of body_box."""
    params = pa.Parameters(ur5)
    rule = D.default_adaptation(params, dt=0.002, Lambda=4.0)
    finite_hi = np.flatnonzero(np.isfinite(rule.theta_max))
    sampled = [k for k, _ in D.sampled_inertia_bound(params, 0.002, 4.0)]
    assert finite_hi.tolist() == sampled  # only the sampled-data limit on the joint's axis
    assert np.array_equal(np.isfinite(rule.theta_min), np.isin(np.arange(10), [0, 4, 6, 9]))
    boxed = D.default_adaptation(params, payload_radius=0.25, payload_max=5.0)
    lo, _ = D.body_box(params.pi_nominal[-10:], 1.5 * params.pi_nominal[-10] + 5.0, 0.25)
    assert np.all(np.isfinite(boxed.theta_max)) and boxed.theta_min.tolist() == lo.tolist()


def test_the_arms_default_law_is_the_one_its_benchmark_chose():
    """``pinadapt run``'s default is what benchmarks/bench_arm.py wrote (a law and a rule it
    takes, made on the FR3's loop), and the arm's benchmark page names the same law as the
    best of the laws that met its criteria."""
    from pathlib import Path

    from pinadapt.control.factory import LAWS

    assert D.ARM_LAW in LAWS, D.ARM_CHOICE
    assert D.ARM_ADAPTATION in (None, *pa.control.adaptation.ADAPTATIONS)
    if D.ARM_ADAPTATION is not None:
        assert "adaptation" in LAWS[D.ARM_LAW].options
    assert D.ARM_CHOICE["written"].startswith("Written by `python benchmarks/bench_arm.py")
    page = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "arm.md"
    line = next(x for x in page.read_text().splitlines() if x.startswith("Meeting every"))
    chosen = f"`{D.ARM_LAW}`" + (f" [{D.ARM_ADAPTATION}]" if D.ARM_ADAPTATION else "")
    assert f"uses {chosen}" in line, line
    if f"uses {chosen}, the best of them," in line:  # this run chose it: the first it lists
        first = line.split(": ", 1)[1].split(".", 1)[0].split(", ")[0]
        assert first == chosen, (first, chosen)
    else:  # a run in which no law met every criterion keeps the choice it had
        assert "from an earlier run" in line, line
