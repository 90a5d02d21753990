"""Every default pinadapt derives from the arm: one public function per decision, each with its
reason in its docstring. :func:`pinadapt.make_controller` calls them; a law class built
directly fills the options it is not given from them too (:class:`LawDefaults`), so the two
agree. On the paper's setup (:data:`pinadapt.PAPER`) every default is the paper's own
number; elsewhere the paper's ratios are kept and the scales come from the robot. The docs'
page "How the defaults are derived" explains each rule and its reason.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from pinadapt.control.adaptation import ADAPTATIONS, DEFAULT_WORK, Adaptation
from pinadapt.control.gains import LinearGains
from pinadapt.control.preset import PAPER
from pinadapt.errors import GainError, ParameterError, UnknownNameError, known_names_message
from pinadapt.model.parameters import Parameters
from pinadapt.model.robot import PARAMETER_COLUMNS, Robot
from pinadapt.validation import as_finite_scalar

__all__ = [
    "ADAPT_MARGIN",
    "ADAPT_RATE",
    "ADAPT_RATE_GRAVITY",
    "ADAPT_RATE_VS_COMBINED",
    "ARM_ADAPTATION",
    "ARM_CHOICE",
    "ARM_LAW",
    "BREGMAN_RATE",
    "CT_MARGIN",
    "CT_RATE",
    "FEEDBACK_RATE",
    "FILTER_RATE",
    "INDIRECT_MARGIN",
    "INDIRECT_SLOW_RATE",
    "INERTIA_MARGIN",
    "PAYLOAD_GYRATION",
    "POSTURE_SPREAD",
    "RATED_PAYLOAD",
    "ROBUST_FRACTION",
    "SAMPLED_MARGIN",
    "LawDefaults",
    "adaptation_rates",
    "allowance_assumption",
    "bare_inertia",
    "body_box",
    "capped_feedback",
    "capped_joints",
    "computed_torque_gains",
    "default_adaptation",
    "fast_columns",
    "law_options",
    "loaded_robot",
    "payload_allowance",
    "postures",
    "regressor_scales",
    "robust_gains",
    "robust_limit",
    "sampled_inertia_bound",
    "sampled_limit",
    "switching_bounds",
    "whole_bodies",
]

#: what benchmarks/bench_arm.py chose for an arm's loop (beyond the paper): among the laws that
#: met every criterion of its page on franka-sim's FCI loop with an unknown load, the one that
#: tracked best; written by that benchmark beside this module (a rerun, never an edit)
ARM_CHOICE: dict[str, Any] = json.loads(Path(__file__).with_name("arm_choice.json").read_text())
#: the law and adaptation rule ``pinadapt run`` puts on an arm when the user names none (the
#: rule None: the law's own)
ARM_LAW: str = ARM_CHOICE["law"]
#: its adaptation rule (None: the law's own)
ARM_ADAPTATION: str | None = ARM_CHOICE["adaptation"]

#: Rated payload [kg] of the arms known by name (manufacturers' data sheets).
RATED_PAYLOAD: dict[str, float] = {
    "ur3": 3.0,
    "ur5": 5.0,
    "ur10": 10.0,
    "panda": 3.0,
    "panda_arm": 3.0,
    "xarm7": 3.5,
    "baxter": 2.2,  # per arm
    "two-link": 20.0,  # the §6 payload
}


def _kind(col: str) -> str:
    return "m" if col == "m" else ("mc" if col.startswith("mc") else "I")


#: the largest λ_max(D(q)⁻¹ K) · dt the default feedback may reach (the held-torque loop
#: s⁺ ≈ (I − dt D⁻¹ K) s is stable below 2; 0.5 leaves room for the position loop and lag)
SAMPLED_MARGIN = 0.5
#: k_s [1/s]: the default feedback is K = k_s · diag(D_loaded(q_ref)) before the sampled cap
FEEDBACK_RATE = 10.0
#: radius of gyration [m] of the payload allowance about the end body's frame origin (a
#: payload of mass ``payload_max`` whose mass lies about 5 cm from the flange, in any direction)
PAYLOAD_GYRATION = 0.05
#: γ [1/s]: the default adaptation rate of the mass and first-moment unknowns (what a payload's
#: weight acts through) and of every other unknown (rotational inertias, friction) and of the
#: VSA laws' P_s
ADAPT_RATE_GRAVITY = 70.0
#: the slow rate γ [1/s] (see ADAPT_RATE_GRAVITY)
ADAPT_RATE = 2.0
#: γ_s [1/s] of the combined laws' VS gains P_s: a robustness margin on top of a Θ_d that learns
#: the payload within a second (a fast smoothed switch rings at the sample rate on a very
#: light last joint)
ADAPT_RATE_VS_COMBINED = 0.2
#: the largest ω_a · dt of the adaptation loop (ω_a² = λ_max(D⁻¹ W K_d Wᵀ), the frequency at
#: which the gradient law's integral action rings); the mass rate is lowered to respect it
ADAPT_MARGIN = 0.5
#: [1/s] the largest rate at which the natural (Bregman) rule scales a body's pseudo-inertia
#: (beyond the paper): its rate J(P̂)/γ grows as P̂ ⊗ P̂, so a payload many times the last
#: link's mass makes ṁ ∝ m² and, sampled, the estimate escapes within a few steps; at 50 /s
#: it still grows 50-fold in 80 ms
BREGMAN_RATE = 50.0


#: Λ_c [1/s]: the bandwidth of the computed-torque form's feedback K_v = 2 Λ_c r, K_p = Λ_c² r
CT_RATE = 20.0
#: the largest K_v dt of that feedback (r is capped at CT_MARGIN / (2 Λ_c dt))
CT_MARGIN = 0.2
#: γ [1/s] of the indirect law's estimator for every unknown but masses and first moments
INDIRECT_SLOW_RATE = 0.05


#: the indirect law's floor on the smallest eigenvalue of D̂(q), as a fraction of the nominal
#: D(q_ref)'s (below it the law moves Θ̂ back towards Θ̂(0))
INDIRECT_MARGIN = 0.2
#: λ_f [rad/s] of the prediction-error filters (composite, indirect, the combined law's Θ_d)
FILTER_RATE = 10.0
#: the robust terms' adaptive gains as a fraction of the mean feedback: c = c_0 = 0.1 mean K
ROBUST_FRACTION = 0.1


def robust_gains(K: np.ndarray) -> float:
    """c = c_0 of the robust terms (62)–(63), (80)–(81): :data:`ROBUST_FRACTION` × the mean of
    diag K (the paper gives none; on its arm, 1.25 of K = 12.5): the gain they add grows at a
    rate set by the law's own feedback."""
    K = np.asarray(K, dtype=float)
    return ROBUST_FRACTION * float(np.mean(np.diag(K) if K.ndim == 2 else K))


def robust_limit(params: Parameters, bounded: bool) -> bool:
    """Whether the robust terms' gains stop at the sampled-data damping limit (beyond the
    paper): always off the paper's setup; on it only with a bounded adaptation rule, so the
    paper's own runs stay the paper's."""
    return bool(bounded) if PAPER.applies(params) else True


#: half-width [rad] of the postures about q_ref at which the sampled-data limits are checked
POSTURE_SPREAD = 0.3


def postures(robot, n: int = 8, seed: int = 1) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    w = POSTURE_SPREAD
    return [robot.q_reference] + [
        robot.integrate(robot.q_reference, rng.uniform(-w, w, robot.nv)) for _ in range(n)
    ]


def sampled_limit(robot, K: np.ndarray, dt: float, n: int = 8, seed: int = 1):
    """(largest λ_max(D(q)⁻¹ K) dt over q_ref and ``n`` postures within ±0.3 rad of it, the
    joint that the fastest mode moves most)."""
    worst, joint = 0.0, 0
    for q in postures(robot, n, seed):
        w, V = scipy.linalg.eigh(np.diag(K), robot.D(q))  # K v = λ D v
        if w[-1] > worst:
            worst, joint = float(w[-1]), int(np.argmax(np.abs(V[:, -1])))
    return worst * dt, joint


def bare_inertia(robot) -> np.ndarray:
    """d_j = min over the postures of :func:`sampled_limit` of 1 / (D(q)⁻¹)_jj: joint j's
    inertia with the other joints free."""
    return np.min([1.0 / np.diag(np.linalg.inv(robot.D(q))) for q in postures(robot)], axis=0)


def capped_feedback(robot, target: np.ndarray, dt: float) -> np.ndarray:
    """The feedback diag(K) = min(target_j, κ d_j) with the largest κ that keeps
    λ_max(D(q)⁻¹ K) dt ≤ :data:`SAMPLED_MARGIN` at the postures of :func:`sampled_limit`;
    d_j = min over them of 1 / (D(q)⁻¹)_jj, joint j's inertia with the others free. Joints
    whose target is below the cap keep it; the lightest are cut to a common bandwidth
    (water-filling), instead of scaling every joint down with the fastest."""
    target = np.asarray(target, dtype=float)
    if sampled_limit(robot, target, dt)[0] <= SAMPLED_MARGIN:
        return target
    d = bare_inertia(robot)
    lo, hi = 0.0, float(np.max(target / d))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if sampled_limit(robot, np.minimum(target, mid * d), dt)[0] <= SAMPLED_MARGIN:
            lo = mid
        else:
            hi = mid
    return np.minimum(target, lo * d)


def capped_joints(robot: Robot, dt: float = 0.002, payload_max: object = None):
    """[(joint name, target K_jj, capped K_jj)] of the joints whose default feedback the
    sampled-data cap of :func:`capped_feedback` cuts (empty on the paper's arm, whose gains are
    the paper's)."""
    if PAPER.is_arm(robot):
        return []
    target = FEEDBACK_RATE * np.diag(loaded_robot(robot, payload_max).D(robot.q_reference))
    K = capped_feedback(robot, target, dt)
    return [
        (robot.joint_names[j], float(target[j]), float(K[j]))
        for j in np.flatnonzero(K < target * (1 - 1e-12))
    ]


def loaded_robot(robot: Robot, payload_max: object = None) -> Robot:
    """The robot with its payload allowance on the end body: mass M = ``payload_max`` (default
    :func:`payload_allowance`) at the frame origin with radius of gyration
    :data:`PAYLOAD_GYRATION` about every axis — what the default feedback is scaled by."""
    from pinadapt.model.robot import Payload

    M = payload_allowance(robot, payload_max)
    if M <= 0:
        return robot
    return robot.with_payload(Payload(M, np.zeros(3), M * PAYLOAD_GYRATION**2 * np.eye(3)))


def fast_columns(params: Parameters) -> np.ndarray:
    """Which unknowns are masses or first moments (what a payload's weight acts through)."""
    fast = np.zeros(params.p, dtype=bool)
    for k, name in enumerate(params.names[: params.n_inertial]):
        fast[k] = _kind(name.rstrip("+").rpartition(".")[2]) in ("m", "mc")
    return fast


def computed_torque_gains(robot: Robot, dt: float, payload_max: object) -> dict[str, Any]:
    """K_v = 2 Λ_c r, K_p = Λ_c² r of the computed-torque form (module docstring)."""
    lam = min(CT_RATE, CT_MARGIN / (2.0 * dt))
    q = robot.q_reference
    ratio = np.diag(loaded_robot(robot, payload_max).D(q)) / np.diag(robot.D(q))
    r = np.clip(ratio, 1.0, max(1.0, CT_MARGIN / (2.0 * lam * dt)))
    return {"K_v": 2.0 * lam * r, "K_p": lam**2 * r}


def adaptation_rates(params: Parameters, K: np.ndarray, dt: float):
    """(K_d, K_d_slow, r_w): K_d_j = γ_j / E[W_jᵀ K⁻¹ W_j] with γ_j = :data:`ADAPT_RATE_GRAVITY`
    for mass and first-moment unknowns and :data:`ADAPT_RATE` for the rest, the fast rate
    lowered until ω_a dt ≤ :data:`ADAPT_MARGIN`; K_d_slow every unknown at :data:`ADAPT_RATE`
    (the VS gains P_s are scaled from it, and bregman's γ is matched to it)."""
    c_w, r_w, states = regressor_scales(params, K, keep=True)
    c_w = np.maximum(c_w, 1e-9 * max(c_w.max(), 1e-300))
    fast = fast_columns(params)
    slow = ADAPT_RATE / c_w
    rate = ADAPT_RATE_GRAVITY
    for _ in range(20):  # ω_a² is about linear in the rate
        K_d = np.where(fast, rate / c_w, slow)
        omega = max(
            np.sqrt(max(np.linalg.eigvals(np.linalg.solve(D, (W * K_d) @ W.T)).real.max(), 0))
            for D, W in states
        )
        if omega * dt <= ADAPT_MARGIN * (1 + 1e-3) or rate <= ADAPT_RATE:
            break
        rate = max(ADAPT_RATE, rate * (ADAPT_MARGIN / (omega * dt)) ** 2)
    return K_d, slow.copy(), r_w


def _as_parameters(params: object) -> Parameters:
    if isinstance(params, Parameters):
        return params
    from pinadapt.model.loading import load_robot

    if isinstance(params, (Robot, str)) or hasattr(params, "__fspath__"):
        return Parameters(load_robot(params))  # type: ignore[arg-type]
    raise ParameterError(
        "default_options takes a Parameters, a Robot, a robot name or a URDF path, got "
        f"{type(params).__name__}"
    )


def law_options(
    params: Parameters,
    law: str | None = None,
    dt: float = 0.002,
    *,
    payload_max: object = None,
) -> dict[str, Any]:
    """The default options of law ``law`` (or of every law) for ``params`` at sample time
    ``dt`` (see the module docstring). ``params``: a :class:`~pinadapt.Parameters`, or a robot (a
    :class:`~pinadapt.Robot`, an example-robot-data name or a URDF path) with its default unknowns.
    The law's name is checked by :func:`pinadapt.default_options`, which the users call."""
    params = _as_parameters(params)
    dt = as_finite_scalar(dt, "dt")
    if dt <= 0:
        raise GainError(f"dt (the sample time) must be positive, got {dt!r}")
    if PAPER.applies(params):
        lam = 4.0
        out: dict[str, Any] = PAPER.options(law)
    else:
        lam = 4.0
        robot = params.robot
        theta = params.theta()
        loaded = loaded_robot(robot, payload_max)
        K = capped_feedback(robot, FEEDBACK_RATE * np.diag(loaded.D(robot.q_reference)), dt)
        P_cc = 0.2 * lam * K
        out = {"P_ll": 0.8 * K, "P_cc": P_cc, "Gamma": lam * P_cc}
        K_d, slow, r_w = adaptation_rates(params, K, dt)
        vs = ADAPT_RATE_VS_COMBINED if law in ("combined", "combined-robust") else ADAPT_RATE
        out.update(
            K_d=K_d,
            K_d_slow=slow,  # every unknown at ADAPT_RATE: what bregman's γ is matched to
            P_s=slow * (vs / ADAPT_RATE),
            Gamma_1=1.0,
            delta=np.maximum(1e-3 * np.sqrt(r_w), 1e-9),
            theta_bar=switching_bounds(params, theta),
            c=robust_gains(K),
            c_0=robust_gains(K),
        )
    out.update(K_p=lam**2, K_v=2 * lam, lambda_f=FILTER_RATE, R=1.0)
    # beyond the paper: Algorithm 1's switching gains kept within Θ̄ off the paper's setup
    # (see pinadapt.control.laws.vsa); the paper's arm keeps the paper's unbounded law
    out["theta_s_max"] = out["theta_bar"] if law == "vsa1" and not PAPER.applies(params) else None
    if law == "composite" and not PAPER.applies(params):
        # the prediction term −K_d W_fᵀ R e_f keeps the slow rate it had before the masses
        # adapted fast: R = ADAPT_RATE / ADAPT_RATE_GRAVITY
        out["R"] = ADAPT_RATE / ADAPT_RATE_GRAVITY
    if law == "indirect":
        # the paper gives no gains for §3.2 (see the module docstring). The prediction error is
        # weighted by R = diag(1/D_ii(q_ref)) normalised to mean 1 on every arm
        d = np.diag(params._inertia_matrix(params.robot.q_reference, params.theta()))
        inv = 1.0 / d
        R = inv / inv.mean()
        if not PAPER.applies(params):
            # the gradient estimator, masses and first moments fast, the rest slow, in the
            # metric of the weighted error; the computed-torque feedback of the loaded arm
            out.update(computed_torque_gains(params.robot, dt, payload_max))
            c_w, _ = regressor_scales(params, 1.0 / R)  # E[W_jᵀ R W_j]
            c_w = np.maximum(c_w, 1e-9 * max(c_w.max(), 1e-300))
            rate = np.where(fast_columns(params), ADAPT_RATE_GRAVITY, INDIRECT_SLOW_RATE)
            out.update(
                estimator="gradient",
                forgetting=0.0,
                K_d=rate / c_w,
                K_d_slow=ADAPT_RATE / c_w,  # bregman's γ is matched to it, as for the other laws
                margin=INDIRECT_MARGIN,
                R=R,
                adaptation="projection",
            )
        else:
            # on the reference arm (the §6 study's runs, unchanged): least squares with
            # P(0) = 90 / E[‖W_j‖²] per column and bounded-gain forgetting 1 /s
            K = np.diag(LinearGains.create(params.nv, out["P_ll"], out["P_cc"], out["Gamma"]).K)
            _, r_w = regressor_scales(params, K)
            out.update(
                estimator="least-squares",
                forgetting=PAPER.indirect_forgetting,
                K_d=PAPER.indirect_p0 / np.maximum(r_w, 1e-9 * r_w.max()),
                margin=INDIRECT_MARGIN,
                R=R,
            )
    return out


class LawDefaults:
    """The defaults of one law on one arm at one sample time, computed on first use: what the
    factory passes, and what a law class built directly fills in for an option left None (so
    the two agree)."""

    def __init__(self, params: Parameters, law: str, dt: float = 0.002, payload_max=None):
        self.params, self.law, self.dt, self.payload_max = params, law, float(dt), payload_max
        self._options: dict[str, Any] | None = None

    @property
    def options(self) -> dict[str, Any]:
        if self._options is None:
            self._options = law_options(
                self.params, self.law, self.dt, payload_max=self.payload_max
            )
        return self._options

    def fill(self, key: str, given: object) -> Any:
        """``given``, or the default of ``key`` when it is None."""
        return self.options[key] if given is None else given

    def switching(self, kind: str | None = None, delta: object = None, alpha: object = None):
        """The switching function of a VS law: ``kind`` default ``"sgn"`` for the VSC law (the
        paper's) and the smoothed ``"frac"`` s/(abs(s)+δ) of (75) for the others, δ default the
        law's (:func:`law_options`'s ``delta``), α default 1."""
        from pinadapt.control.smoothing import Switching

        kind = kind or ("sgn" if self.law == "vsc" else "frac")
        return Switching(kind, self.fill("delta", delta), alpha or 1.0)

    def adaptation(self, Lambda: float, kind: str | None = None, **spec) -> Adaptation:
        """The law's adaptation rule: ``kind`` (default the law's, :func:`law_options`'s
        ``adaptation``, else the paper's ``"gradient"``) with the bounds of
        :func:`default_adaptation`; ``Lambda`` is the largest eigenvalue of the law's Λ.
        The indirect law keeps ε = 0.5 (it inverts D̂); bregman's γ is matched to the slow
        rule K_d_slow unless ``K_d`` was given (``spec["K_d_given"]``)."""
        K_d_given = bool(spec.pop("K_d_given", False))
        kind = kind or self.options.get("adaptation") or "gradient"
        if kind == "gradient":
            given = sorted(k for k, v in spec.items() if v is not None)
            if given:
                from pinadapt.errors import ParameterError

                raise ParameterError(
                    f"option(s) {', '.join(given)} bound the adaptation, which is 'gradient' "
                    "(the paper's, unbounded): add adaptation='projection' or 'bregman'"
                )
            return Adaptation(names=self.params.names)
        if spec.get("epsilon") is None and self.law == "indirect":
            spec["epsilon"] = 0.5
        spec.pop("payload_max", None)
        rule = default_adaptation(
            self.params, kind, payload_max=self.payload_max, dt=self.dt, Lambda=Lambda, **spec
        )
        if kind == "bregman" and not K_d_given and "K_d_slow" in self.options:
            rule.match = np.asarray(self.options["K_d_slow"], dtype=float)
        return rule


def regressor_scales(
    params: Parameters, K: np.ndarray, n: int = 64, seed: int = 0, keep: bool = False
):
    """(E[W_jᵀ K⁻¹ W_j], E[‖W_j‖²]) per column over ``n`` random states near q_ref (unit-variance
    velocities and accelerations), and with ``keep`` the (D(q), W) of every state."""
    robot = params.robot
    rng = np.random.default_rng(seed)
    c = np.zeros(params.p)
    r = np.zeros(params.p)
    states = []
    for _ in range(n):
        q = robot.integrate(robot.q_reference, rng.uniform(-0.3, 0.3, robot.nv))
        dq, v, dv = (rng.standard_normal(robot.nv) for _ in range(3))
        W, _ = params._passive(q, dq, v, dv)
        c += np.einsum("ij,i,ij->j", W, 1.0 / K, W)
        r += np.einsum("ij,ij->j", W, W)
        if keep:
            states.append((robot.D(q), W.copy()))
    if keep:
        return c / n, r / n, states
    return c / n, r / n


def switching_bounds(params: Parameters, theta: np.ndarray) -> np.ndarray:
    """Θ̄ of the VS laws off the reference arm: Θ̄_j = 2 abs(Θ_nom,j) + ¼ max abs(Θ_nom) over the
    same body and kind (mass, first moments, inertias), so that a nominally zero parameter
    still gets a bound; friction columns at least 1."""
    bar = 2.0 * np.abs(theta)
    groups: dict[tuple[str, str], list[int]] = {}
    for k, name in enumerate(params.names[: params.n_inertial]):
        body, _, col = name.rstrip("+").rpartition(".")
        groups.setdefault((body, _kind(col) if col in PARAMETER_COLUMNS else col), []).append(k)
    for idx in groups.values():
        bar[idx] += 0.25 * np.abs(theta[idx]).max()
    for k in range(params.n_inertial, params.p):  # friction: nominally zero, allow 1 unit
        bar[k] = max(bar[k], 1.0)
    return bar


# ---------------------------------------------------------------------------- bounded adaptation
def payload_allowance(robot: Robot, payload_max: object = None) -> float:
    """The payload [kg] the defaults are built for: ``payload_max`` when given (≥ 0), else the
    rated payload of a known arm (:data:`RATED_PAYLOAD`, by :attr:`~pinadapt.Robot.arm`: what
    the URDF holds, not its name), else 20 % of its moving mass — what an arm of that size can be
    expected to carry, so its wrist's feedback allows for it. The last case is an assumption:
    :func:`allowance_assumption` words it, and :func:`pinadapt.make_controller` warns with it."""
    if payload_max is not None:
        m = float(payload_max)  # type: ignore[arg-type]
        if not np.isfinite(m) or m < 0:
            raise GainError(f"payload_max must be a mass >= 0 [kg], got {payload_max!r}")
        return m
    if robot.arm in RATED_PAYLOAD:
        return RATED_PAYLOAD[robot.arm]
    masses = robot.inertial_parameters()[0::10]
    return 0.2 * float(masses[list(robot.chain_of(robot.end_body))].sum())


def allowance_assumption(robot: Robot, payload_max: object = None) -> str | None:
    """The sentence that says which payload allowance the defaults assumed and how to give the
    real one, or None when the user gave it or the arm's rated payload is known."""
    if payload_max is not None or robot.arm in RATED_PAYLOAD:
        return None
    M = payload_allowance(robot)
    return (
        f"pinadapt knows no rated payload for robot {robot.name!r}: its default feedback "
        f"assumes a payload allowance of {M:.3g} kg (20 % of the moving mass that carries "
        f"{robot.end_body!r}); give the arm's "
        "rated payload with payload_max=<kg> (CLI: --gain payload_max=<kg>)"
    )


#: the signs a body's ten parameters always have (m ≥ 0 and the inertia about the frame
#: origin's diagonal ≥ 0), the default lower bounds where no pseudo-inertia LMI holds them
_SIGN_LO = np.array([0.0, -np.inf, -np.inf, -np.inf, 0.0, -np.inf, 0.0, -np.inf, -np.inf, 0.0])


def body_box(pi: np.ndarray, m_max: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on the ten parameters of any body of mass <= m_max within ``radius`` of the frame
    origin (see the module docstring)."""
    m = float(pi[0])
    sigma_tr = 0.5 * float(pi[4] + pi[6] + pi[9])  # tr Σ = ½ tr Ī
    rho = np.sqrt(max(sigma_tr, 0.0) / m) if m > 0 else 0.0
    R = max(radius, 2.0 * rho)
    hbar, ibar = m_max * R, m_max * R * R
    lo = np.array([0.0, -hbar, -hbar, -hbar, 0.0, -0.5 * ibar, 0.0, -0.5 * ibar, -0.5 * ibar, 0.0])
    hi = np.array([m_max, hbar, hbar, hbar, ibar, 0.5 * ibar, ibar, 0.5 * ibar, 0.5 * ibar, ibar])
    return lo, hi


def default_adaptation(
    params: Parameters,
    kind: str = "projection",
    *,
    theta_min: object = None,
    theta_max: object = None,
    payload_max: object = None,
    payload_radius: object = None,
    epsilon: object = None,
    bregman_gamma: object = None,
    bregman_rate: object = None,
    projection_work: object = None,
    dt: float = 0.002,
    Lambda: float = 4.0,
) -> Adaptation:
    """The ``adaptation`` option resolved for ``params``: the user's bounds where given (a scalar
    for every unknown, or one value each), the rules of the module docstring elsewhere. ``dt``
    and ``Lambda`` (the largest eigenvalue of the law's Λ) set the sampled-data bound on a
    light body's inertia about its own joint axis (:func:`sampled_inertia_bound`).
    ``projection_work``: the step's work budget (:class:`~pinadapt.control.adaptation.Adaptation`'s
    ``work``); ``bregman_rate``: the natural rule's rate limit (default :data:`BREGMAN_RATE`;
    ``math.inf``: none)."""

    if kind not in ADAPTATIONS:
        raise UnknownNameError(known_names_message("adaptation", kind, ADAPTATIONS))
    p, robot = params.p, params.robot
    theta = params.theta()
    if PAPER.applies(params):
        lo, hi = PAPER.bounds()
    else:
        pi = params.pi_nominal
        full_lo, full_hi = np.tile(_SIGN_LO, robot.nb), np.full(pi.size, np.inf)
        if payload_radius is not None:  # the user's statement of what the arm may carry
            M = payload_allowance(robot, payload_max)
            radius = float(payload_radius)  # type: ignore[arg-type]
            if not np.isfinite(radius) or radius <= 0:
                raise GainError(f"payload_radius must be a length > 0 [m], got {payload_radius!r}")
            for b in range(robot.nb):
                blk = pi[10 * b : 10 * b + 10]
                full_lo[10 * b : 10 * b + 10], full_hi[10 * b : 10 * b + 10] = body_box(
                    blk, 1.5 * float(blk[0]) + M, radius
                )
        ni = params.n_inertial
        if params.kind == "selection":
            lo_i, hi_i = full_lo[params.cols], full_hi[params.cols]
        else:  # interval image under the base map θ = T π (a zero entry contributes nothing)
            T = params.T
            with np.errstate(invalid="ignore"):
                lo_i = np.where(T > 0, T * full_lo, np.where(T < 0, T * full_hi, 0.0)).sum(axis=1)
                hi_i = np.where(T > 0, T * full_hi, np.where(T < 0, T * full_lo, 0.0)).sum(axis=1)
        lo = np.concatenate([lo_i, np.zeros(p - ni)])
        hi = np.concatenate([hi_i, np.full(p - ni, np.inf)])
        for k, bound in sampled_inertia_bound(params, dt, Lambda):
            if theta[k] < bound < hi[k]:
                hi[k] = bound
    lo = _bound_vector(theta_min, p, "theta_min", lo)
    hi = _bound_vector(theta_max, p, "theta_max", hi)
    bad = np.flatnonzero(lo >= hi)
    if bad.size:
        k = int(bad[0])
        raise GainError(
            f"theta_min must be below theta_max for every unknown: {params.names[k]} has "
            f"theta_min = {lo[k]:.6g} >= theta_max = {hi[k]:.6g}"
        )
    bodies = whole_bodies(params)
    if epsilon is None:
        eps = np.full(len(bodies), 0.1)
    else:
        eps = np.broadcast_to(np.asarray(epsilon, dtype=float), (len(bodies),)).copy()
        if not (np.isfinite(eps).all() and (eps >= 0).all() and (eps < 1).all()):
            raise GainError(
                f"epsilon must be a fraction in [0, 1) of the nominal pseudo-inertia, got "
                f"{np.asarray(epsilon).tolist()}"
            )
    return Adaptation(
        kind,
        lo,
        hi,
        [(robot.body_names[b], idx) for b, idx in bodies],
        eps,
        None if bregman_gamma is None else np.asarray(bregman_gamma, dtype=float),
        params.names,
        work=DEFAULT_WORK if projection_work is None else projection_work,  # type: ignore[arg-type]
        rate=BREGMAN_RATE if bregman_rate is None else bregman_rate,  # type: ignore[arg-type]
    )


#: the largest D̂_jj Λ dt / d_j the default projection box allows on a light body's own joint
INERTIA_MARGIN = 0.5
_AXIS_COLUMN = {
    a + c: "I_" + c.lower() * 2 for a in ("R", "RUB") for c in "XYZ"
}  # revolute (and unbounded, continuous) joints about a coordinate axis


def sampled_inertia_bound(params: Parameters, dt: float, Lambda: float):
    """(position in Θ, bound) on the inertia about its own joint's axis of every whole unknown
    body whose joint is revolute about a coordinate axis: I_aa ≤ INERTIA_MARGIN d_j / (Λ dt),
    d_j the bare joint's inertia with the others free (min over the postures of
    :func:`sampled_limit`). D̂ q̈_r holds −D̂ Λ q̃̇, a velocity gain of D̂ Λ on a joint whose
    true inertia may be the bare d_j (before a pickup, or a payload on the axis): above
    2 d_j / (Λ dt) the held loop rings; under velocity noise the gradient law's inertia estimate
    drifts up without limit (a bias, −Λσ² in the mean of q̈_r,j s_j), so the box stops it at a
    quarter of that. On the xArm7 (d_7 = 1.4e-4 kg m²) this is 0.0087 kg m² — a 3.5 kg payload
    within 5 cm of the last axis; UR5's and Panda's light joints are far from it."""
    if params.kind != "selection" or dt <= 0 or Lambda <= 0:
        return []
    robot = params.robot
    model = robot.model
    bodies = whole_bodies(params)
    if not bodies:
        return []
    d = bare_inertia(robot)
    out = []
    for b, idx in bodies:
        joint = model.joints[b + 1]
        axis = joint.shortname().replace("JointModel", "")
        if axis not in _AXIS_COLUMN:
            continue
        col = PARAMETER_COLUMNS.index(_AXIS_COLUMN[axis])
        out.append((int(idx[col]), INERTIA_MARGIN * float(d[joint.idx_v]) / (Lambda * dt)))
    return out


def _bound_vector(value: object, p: int, name: str, default: np.ndarray) -> np.ndarray:
    if value is None:
        return default
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(p, float(a))
    if a.shape != (p,) or np.isnan(a).any():
        raise GainError(
            f"{name} must be a number or {p} numbers (one per unknown), got "
            f"{np.asarray(value).tolist()}"
        )
    return a


def whole_bodies(params: Parameters) -> list[tuple[int, np.ndarray]]:
    """(body index, positions in Θ of its ten columns in Pinocchio's order) for every body whose
    ten parameters are all unknown (selections only)."""
    if params.kind != "selection":
        return []
    pos = {int(c): k for k, c in enumerate(params.cols)}
    out = []
    for b in sorted({int(c) // 10 for c in params.cols}):
        cols = range(10 * b, 10 * b + 10)
        if all(c in pos for c in cols):
            out.append((b, np.array([pos[c] for c in cols], dtype=int)))
    return out
