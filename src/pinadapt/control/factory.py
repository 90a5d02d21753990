"""``make_controller(name, urdf=..., **options)``: the registry of laws.

Every default it fills in comes from :mod:`pinadapt.control.defaults` (the feedback, the adaptation
rates, the VS gains, the indirect law's gains, the bounds), each a public function there with
its reason; this module only checks the options a law takes and builds it.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np

from pinadapt.control.defaults import (
    BREGMAN_RATE,
    RATED_PAYLOAD,
    LawDefaults,
    allowance_assumption,
    default_adaptation,
    law_options,
    payload_allowance,
)
from pinadapt.control.gains import LinearGains
from pinadapt.control.laws.base import Controller
from pinadapt.control.laws.baselines import PD, ComputedTorque
from pinadapt.control.laws.combined import Combined
from pinadapt.control.laws.composite import Composite
from pinadapt.control.laws.direct import Direct
from pinadapt.control.laws.indirect import Indirect
from pinadapt.control.laws.vsa import VSA
from pinadapt.control.laws.vsc import VSC
from pinadapt.errors import (
    AssumptionWarning,
    GainError,
    PinadaptError,
    UnknownNameError,
    known_names_message,
)
from pinadapt.model.loading import load_robot
from pinadapt.model.parameters import Parameters
from pinadapt.model.robot import Robot

__all__ = [
    "COMMON_OPTIONS",
    "LAWS",
    "RATED_PAYLOAD",
    "default_adaptation",
    "default_options",
    "list_laws",
    "make_controller",
]

#: The options of bounded adaptation, on every law that adapts physical parameters.
ADAPT_OPTIONS = (
    "adaptation",
    "theta_min",
    "theta_max",
    "payload_radius",
    "epsilon",
    "bregman_gamma",
    "bregman_rate",
    "projection_work",
)

_SWITCH = ("switching", "delta", "alpha")
_ROBUST = ("robust", "c", "c_0", "delta_s", "robust_limit")
_COMBINED = (
    "K_d",
    "P_s",
    "Gamma_1",
    *_SWITCH,
    "algorithm",
    "theta_bar",
    "theta_d_law",
    "lambda_f",
    "R",
    *ADAPT_OPTIONS,
)


@dataclasses.dataclass(frozen=True)
class LawEntry:
    cls: type[Controller]
    fixed: dict[str, Any]
    options: tuple[str, ...]
    section: str
    summary: str


LAWS: dict[str, LawEntry] = {
    "direct": LawEntry(Direct, {}, ("K_d", "feedforward", *ADAPT_OPTIONS), "§3.1", Direct.summary),
    "indirect": LawEntry(
        Indirect,
        {},
        (
            "K_d",
            "K_v",
            "K_p",
            "lambda_f",
            "estimator",
            "forgetting",
            "margin",
            "R",
            *ADAPT_OPTIONS,
        ),
        "§3.2",
        Indirect.summary,
    ),
    "composite": LawEntry(
        Composite,
        {},
        ("K_d", "lambda_f", "R", "prediction", "feedforward", *ADAPT_OPTIONS),
        "§3.3",
        Composite.summary,
    ),
    "vsc": LawEntry(VSC, {}, ("theta_bar", *_SWITCH, "feedforward"), "Thm 5", VSC.summary),
    "vsa1": LawEntry(
        VSA,
        {"algorithm": 1},
        ("P_s", *_SWITCH, *_ROBUST, "theta_s_max", "feedforward"),
        "§4.2, Alg. 1",
        "VSA Algorithm 1: theta_s' = -P_s F1 F, theta_v = F1 theta_s (55)-(57); "
        "robust=True adds (62)-(63)",
    ),
    "vsa2": LawEntry(
        VSA,
        {"algorithm": 2},
        ("P_s", "Gamma_1", "theta_bar", *_SWITCH, *_ROBUST, "theta_s_max", "feedforward"),
        "§4.2, Alg. 2",
        "VSA Algorithm 2: theta_s' = -Gamma_1 (theta_s + theta_bar) - P_s F1 F, needs bounds",
    ),
    "vsa3": LawEntry(
        VSA,
        {"algorithm": 3},
        ("P_s", "Gamma_1", *_SWITCH, *_ROBUST, "theta_s_max", "feedforward"),
        "§4.2, Alg. 3",
        "VSA Algorithm 3: theta_s' = -Gamma_1 theta_s - P_s F1 F (leakage)",
    ),
    "combined": LawEntry(Combined, {}, (*_COMBINED, *_ROBUST), "§5.1", Combined.summary),
    "combined-robust": LawEntry(
        Combined,
        {"robust": True},
        (*_COMBINED, *_ROBUST[1:]),
        "§5.2",
        "robust combined direct + VSA: (69)-(76) plus tau_c s + tau_0 sgn(s), (80)-(81)",
    ),
    "pd": LawEntry(PD, {}, (), "baseline", PD.summary),
    "computed-torque": LawEntry(
        ComputedTorque, {}, ("K_v", "K_p"), "baseline", ComputedTorque.summary
    ),
}

#: The options every law takes.
COMMON_OPTIONS = ("P_ll", "P_cc", "Gamma", "mu", "dt", "theta0", "payload_max", "deadline")


#: What each option of :func:`make_controller` is, by the paper's symbol where it has one. A
#: gain given as a scalar is that multiple of the identity, a 1-D array a diagonal, a 2-D array
#: is taken as given. The docs' page of the laws and their options is written from this table.
OPTION_DOCS: dict[str, str] = {
    "dt": "the sample time [s]: the period at which ``step`` is called",
    "theta0": "Θ̂(0), the initial estimate (default the URDF's, the nominal Θ)",
    "payload_max": "the payload [kg] the feedback is sized for (default the arm's rated one)",
    "P_ll": "P_ll of the linear feedback (10), symmetric positive definite",
    "P_cc": "P_cc of the linear feedback (10), symmetric positive definite",
    "Gamma": "Γ of (10); Λ = P_cc⁻¹ Γ shapes s = q̃̇ + Λ q̃",
    "mu": "μ of (8)–(9), the decay rate V ≤ V(0) e^{−2μt} of Lemma 1 (0: none)",
    "K_d": "K_d, the adaptation gain of (17) (the estimator's gain, or P(0), on the indirect law)",
    "feedforward": '``"passive"`` (9), (14) or ``"nonpassive"`` (8), the form of (82)',
    "K_v": "K_v, the velocity feedback of the computed-torque part",
    "K_p": "K_p, the position feedback of the computed-torque part",
    "lambda_f": "λ_f [1/s] of the filters λ_f/(p + λ_f) of the prediction error (20)–(23)",
    "estimator": '``"gradient"`` (25) or ``"least-squares"`` (26)',
    "forgetting": "the forgetting rate μ_f [1/s] of the least-squares estimator (26)",
    "margin": (
        "the smallest eigenvalue of D̂ kept, as a share of the nominal D(q_ref)'s: below it Θ̂ "
        "is moved back towards Θ̂(0) (the law inverts D̂)"
    ),
    "R": "R, the weight of the prediction error in the update (24)–(26), (45)",
    "prediction": '``"energy"``, the scalar e_fa of (41)–(44), or ``"vector"``, e_f of (24)',
    "theta_bar": "Θ̄, the known bounds |Θ| ≤ Θ̄ of the VS laws (50), Algorithm 2",
    "switching": (
        'the switching function of §4.4: ``"sgn"``, ``"sat"`` (sat(s/δ)), ``"frac"`` '
        '(s/(|s| + δ)) or ``"exp"`` (s/(|s| + δ e^{−α|s|}))'
    ),
    "delta": "δ, the boundary layer of the switching function",
    "alpha": 'α of the ``"exp"`` switching function',
    "P_s": "P_s, the adaptation gain of the switching bounds Θ_s (Algorithms 1–3)",
    "Gamma_1": "Γ1, the leakage of Algorithms 2 and 3",
    "theta_s_max": (
        "beyond the paper: the largest |Θ_s|, a cap on the switching gains (default Θ̄ for "
        "Algorithm 1 off the paper's setup, else none)"
    ),
    "algorithm": "the VSA algorithm (1, 2 or 3) of the combined law's Θ_s",
    "theta_d_law": '``"direct"`` (17) or ``"composite"`` (45) for the combined law\'s Θ_d',
    "robust": "adds τ_c s + τ_0 sgn(s) with adaptive τ_c, τ_0 (62)–(63), (80)–(81)",
    "c": "c of (63), (81): the adaptation rate of τ_c",
    "c_0": "c_0 of (63), (81): the adaptation rate of τ_0",
    "delta_s": "the boundary layer of sgn(s) in the robust term [rad/s]",
    "robust_limit": (
        "beyond the paper: keep τ_c and τ_0 within the damping the sampled loop tolerates"
    ),
    "adaptation": (
        '``"gradient"`` (the paper\'s update), ``"projection"`` or ``"bregman"`` (beyond the '
        "paper; see Bounded and physically consistent adaptation)"
    ),
    "theta_min": "the lower bound of each unknown, one number or one per unknown",
    "theta_max": "the upper bound of each unknown, one number or one per unknown",
    "payload_radius": (
        "the radius [m] from a body's frame within which a payload's centre of mass may lie: "
        "with it every body gets a box of bounds for ``payload_max``"
    ),
    "epsilon": "the margin of P(π) ⪰ ε P(π_nom) for each whole unknown body",
    "bregman_gamma": "γ of the natural (Bregman) rule",
    "bregman_rate": (
        "beyond the paper: the largest rate [1/s] at which the natural rule scales a body's "
        f"pseudo-inertia (default {BREGMAN_RATE:g} /s; ``math.inf``: unlimited)"
    ),
    "projection_work": "the projection's work budget per step, in solver iterations",
    "deadline": (
        "the wall-clock time a step may take [s] (None: the projection's work units); a "
        "projection it cuts short takes a closed-form point of the set, counted (beyond the paper)"
    ),
}


def list_laws() -> list[tuple[str, str, str]]:
    """(name, section of the paper, one-line description) of every law."""
    return [(name, e.section, e.summary) for name, e in LAWS.items()]


def default_options(
    params: object,
    law: str | None = None,
    dt: float = 0.002,
    *,
    payload_max: object = None,
) -> dict[str, Any]:
    """The default options of law ``law`` (or of every law) for ``params`` at sample time
    ``dt``, as :func:`make_controller` would use them (how each is derived:
    :mod:`pinadapt.control.defaults`). ``params``: a :class:`~pinadapt.Parameters`, or a robot (a
    :class:`~pinadapt.Robot`, an example-robot-data name or a URDF path) with its default unknowns."""
    if law is not None and law not in LAWS:
        raise UnknownNameError(known_names_message("law", law, tuple(LAWS)))
    return law_options(params, law, dt, payload_max=payload_max)


# ---------------------------------------------------------------------------- factory
def make_controller(
    name: str,
    urdf: str | Robot | None = None,
    *,
    unknown: object = None,
    friction: bool | list[str] = False,
    params: Parameters | None = None,
    **options: Any,
) -> Controller:
    """Make the controller ``name`` for a robot.

    Parameters
    ----------
    name
        A law of :func:`list_laws` (``pinadapt list``).
    urdf
        A URDF path, an example-robot-data name, or a loaded :class:`~pinadapt.Robot`; default the
        reference two-link arm.
    unknown, friction
        The unknown parameters (see :class:`~pinadapt.model.parameters.Parameters`); default the
        paper's three on the reference arm, else the ten of the end body.
    params
        A ready :class:`~pinadapt.Parameters` instead of ``urdf``/``unknown``/``friction``; it must not be
        shared with another controller.
    **options
        ``dt`` (default 0.002 s), ``theta0`` (Θ̂(0), default the nominal Θ), the gains by the
        paper's symbols (``P_ll``, ``P_cc``, ``Gamma``, ``mu``, ``K_d``, ``P_s``, ``Gamma_1``,
        ``delta``, ``theta_bar``, ``lambda_f``, ``R``, ``c``, ``c_0``; a scalar is that multiple
        of the identity, an array is taken as given) and the law's own switches
        (``feedforward``, ``switching``, ``robust``, ``prediction``, ``estimator`` …).
    """
    if name not in LAWS:
        raise UnknownNameError(known_names_message("law", name, tuple(LAWS)))
    entry = LAWS[name]
    for key, value in entry.fixed.items():  # a law's fixed choice, as its options() report it
        if key in options:
            given = options.pop(key)
            if given != value:
                raise GainError(
                    f"law {name!r} fixes {key}={value!r}, got {key}={given!r}: the laws of "
                    "`pinadapt list` name each choice"
                )
    allowed = set(COMMON_OPTIONS) | set(entry.options)
    bad = sorted(set(options) - allowed)
    if bad:
        raise UnknownNameError(
            f"unknown option {bad[0]!r} for law {name!r}; its options are: "
            + ", ".join(sorted(allowed))
        )
    if params is None:
        robot = load_robot("two-link" if urdf is None else urdf)
        params = Parameters(robot, unknown, friction=friction)
    try:
        return _build(name, entry, params, allowed, options)
    except PinadaptError:
        raise
    except (TypeError, ValueError, ArithmeticError) as exc:  # a wrong kind of value, deep down
        given = ", ".join(f"{k}={v!r}" for k, v in sorted(options.items()))
        raise GainError(
            f"law {name!r}: an option has a value of the wrong kind ({exc}); given: {given}"
        ) from None


def _build(name, entry, params, allowed, options):
    from pinadapt.validation import as_finite_scalar

    dt = as_finite_scalar(options.get("dt", 0.002), "dt")
    if dt <= 0:
        raise GainError(f"dt (the sample time) must be positive, got {dt!r}")
    payload_max = options.get("payload_max")
    if payload_max is not None:
        payload_allowance(params.robot, payload_max)  # a clear error before anything else
    assumption = allowance_assumption(params.robot, payload_max)
    if assumption is not None:
        warnings.warn(assumption, AssumptionWarning, stacklevel=3)
    law_defaults = LawDefaults(params, name, dt, payload_max)
    defaults = law_defaults.options
    opts = {k: options.get(k, defaults.get(k)) for k in allowed if k in options or k in defaults}
    opts.pop("payload_max", None)
    gains = LinearGains.create(
        params.nv, opts.pop("P_ll"), opts.pop("P_cc"), opts.pop("Gamma"), options.get("mu", 0.0)
    )
    opts.pop("mu", None)
    kwargs: dict[str, Any] = {"dt": options.get("dt", 0.002), "theta0": options.get("theta0")}
    deadline = opts.pop("deadline", None)
    opts.pop("dt", None)
    opts.pop("theta0", None)
    if "adaptation" in allowed:
        spec = {k: opts.pop(k, None) for k in ADAPT_OPTIONS}
        lam_max = float(np.linalg.eigvals(gains.Lambda).real.max())
        kwargs["adaptation"] = law_defaults.adaptation(
            lam_max, spec.pop("adaptation"), K_d_given="K_d" in options, **spec
        )
    if "switching" in allowed:
        kwargs["switching"] = law_defaults.switching(
            opts.pop("switching", None), opts.pop("delta", None), opts.pop("alpha", None)
        )
    kwargs.update({k: v for k, v in opts.items() if k in entry.options})
    kwargs.update(entry.fixed)
    controller = entry.cls(params, gains, **kwargs)
    controller.deadline = deadline
    return controller
