"""What a real arm adds to a simulation, as named, composable scenarios for any robot.

``realistic_scenario(robot, ["pickup", "lag", "encoders"], seed=0)`` builds one
:class:`~pinadapt.sim.Scenario` with every effect named (each acts on the signal it says):

=================  ===========================================================================
``pickup``         the end body picks up a payload at t = 1 s: mass the arm's rated payload
                   (:data:`pinadapt.control.defaults.RATED_PAYLOAD`, else 20 % of the arm's moving mass),
                   a point mass 5 cm off the body frame along z
``lag``            actuator dynamics (84), η Ż = −Z + U, with a drive time constant of 5 ms
``lag-severe``     the same with the paper's η = 0.1 s
``saturation``     kept for older sweep files: every scenario clips the torque at the drives'
                   limits (the URDF's effort limits, or ``Robot.with_effort_limit``)
``encoders``       positions quantised at 2^17 counts per revolution; the velocity is a
                   first-order filtered finite difference of them (cut-off 200 rad/s), the true
                   q̇ never reaches the controller
``noise``          Gaussian noise (σ = 1 mrad, seeded) on the measured position, the velocity
                   from the same filtered difference
``delay``          the torque reaches the plant one sample late (computation delay)
``friction``       viscous (1 % of the effort limit per rad/s) and Coulomb (2 % of the effort
                   limit) joint friction in the plant, not in the controller's model
``model-error``    every link's mass distribution in the controller's model scaled by a seeded
                   factor in [0.8, 1.2] (the pseudo-inertia scaled: consistent, every parameter
                   within ±20 %); see :func:`perturbed_robot`
``push``           a 20 N push along world x with 2 N·m about z on the end body for 0.2 s from
                   t = T/2
``arm``            an arm's command loop, as a Franka's FCI runs it (beyond the paper): the
                   controller at the arm's period (1 ms), the change of its command (the
                   torque less the arm's own weight) limited to 1000 N·m/s, 3 % of the
                   commands lost (the arm holds the one before; seeded), and the joint
                   friction of ``friction``; the controller is told what was sent
                   (:mod:`pinadapt.sim.arm_loop`)
=================  ===========================================================================

``arm_reference(robot)`` is the reference a user would run: a joint-space multi-sine from rest
at the robot's reference posture, its amplitudes inside the joint limits and its velocities
within 30 % of the URDF's velocity limits.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinadapt.errors import ParameterError, UnknownNameError, known_names_message
from pinadapt.model.physical import from_pseudo_inertia, pseudo_inertia
from pinadapt.model.robot import Payload, Robot
from pinadapt.sim.reference import ArmReference
from pinadapt.validation import as_vector

__all__ = [
    "REALISM",
    "SEEDED",
    "ArmReference",
    "arm_reference",
    "is_seeded",
    "perturbed_robot",
    "realistic_scenario",
]

#: the effects a scenario can name (see the module doc)
REALISM = (
    "pickup",
    "lag",
    "lag-severe",
    "saturation",
    "encoders",
    "noise",
    "delay",
    "friction",
    "model-error",
    "push",
    "arm",
)
#: the effects a seed varies (the noise drawn, the model error's factors, the lost commands);
#: a scenario without one of them runs the same for every seed
SEEDED = ("noise", "model-error", "arm")
ENCODER_COUNTS = 2**17
VELOCITY_CUTOFF = 200.0  # rad/s, the velocity estimator's first-order filter
DRIVE_ETA = 0.005  # s
SEVERE_ETA = 0.1  # s, the paper's
NOISE_Q = 1e-3  # rad
MODEL_ERROR = 0.2
#: the ``arm`` effect: a Franka's FCI loop — its period [s], its torque-rate limit [N·m/s], and
#: a share of lost commands: what franka-sim lost with a trivial PD client on a 2-core machine
#: (2.2–3.4 %), pessimistic for an arm's own real-time computer
ARM_PERIOD = 1e-3
ARM_TORQUE_RATE = 1000.0
ARM_LOST_SHARE = 0.03


def is_seeded(names: str | list[str] | tuple[str, ...]) -> bool:
    """Whether a seed changes the scenario ``names`` (a name, ``"a+b"`` or a list of names):
    True when it has an effect of :data:`SEEDED`."""
    if isinstance(names, str):
        names = names.split("+")
    return any(n in SEEDED for n in names)


def rated_payload(robot: Robot) -> float:
    """The arm's rated payload [kg] when known, else 20 % of its moving mass (the payload
    allowance of :func:`pinadapt.control.defaults.payload_allowance`)."""
    from pinadapt.control.defaults import payload_allowance

    return payload_allowance(robot)


def positive_mass(value: object, name: str) -> float:
    """``value`` as a mass > 0 [kg], or a ParameterError naming ``name``."""
    bad = isinstance(value, bool)
    try:
        m = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        bad = True
    if bad or not (math.isfinite(m) and m > 0):
        raise ParameterError(f"{name} must be a mass > 0 [kg], got {value!r}")
    return m


def realistic_scenario(
    robot: Robot,
    names: str | list[str] | tuple[str, ...],
    *,
    seed: int = 0,
    T: float = 10.0,
    payload_fraction: float = 1.0,
    payload_mass: float | None = None,
):
    """One Scenario with every named effect of :data:`~pinadapt.sim.realism.REALISM` (``"ideal"`` or ``[]``: none),
    and the model-error fraction to apply to the controller's model (0 when not named).
    ``payload_mass`` [kg] replaces the pickup's rated payload × ``payload_fraction``."""
    from pinadapt.sim.scenarios import PayloadEvent, Scenario

    names = [names] if isinstance(names, str) else list(names)
    names = [n for n in names if n != "ideal"]
    bad = [n for n in names if n not in REALISM]
    if bad:
        raise UnknownNameError(known_names_message("realism scenario", bad[0], REALISM))
    nv = robot.nv
    limit = robot.effort_limit
    kw: dict = {"name": "+".join(names) or "ideal", "seed": int(seed)}
    if "pickup" in names:
        if payload_mass is None:
            mass = payload_fraction * rated_payload(robot)
        else:
            mass = positive_mass(payload_mass, "payload_mass")
        kw["payloads"] = (PayloadEvent(1.0, Payload.point(mass, (0.0, 0.0, 0.05))),)
    if "lag" in names or "lag-severe" in names:
        kw["actuator_eta"] = SEVERE_ETA if "lag-severe" in names else DRIVE_ETA
    kw["saturate"] = True  # every scenario: real drives clip at their limits
    if "encoders" in names:
        kw["encoder_counts"] = ENCODER_COUNTS
        kw["velocity_cutoff"] = VELOCITY_CUTOFF
    if "noise" in names:
        kw["noise_q"] = NOISE_Q
        kw["velocity_cutoff"] = VELOCITY_CUTOFF
    if "delay" in names:
        kw["delay"] = 1
    if "arm" in names:
        kw.update(period=ARM_PERIOD, torque_rate=ARM_TORQUE_RATE, lost_share=ARM_LOST_SHARE)
    if "friction" in names or "arm" in names:
        kw["friction_viscous"] = 0.01 * limit
        kw["friction_coulomb"] = 0.02 * limit
    if "push" in names:
        kw["push"] = (0.5 * T, 0.2, (20.0, 0.0, 0.0, 0.0, 0.0, 2.0), None)
    del nv
    return Scenario(**kw), (MODEL_ERROR if "model-error" in names else 0.0)


def perturbed_robot(
    robot: Robot, fraction: float = MODEL_ERROR, seed: int = 0, *, reshape: bool = False
) -> Robot:
    """A copy of ``robot`` whose every moving body's inertia is scaled by a seeded factor in
    [1 − fraction, 1 + fraction]: P(π) ↦ f P(π), physically consistent, every one of the ten
    parameters within ±fraction of the nominal. The controller's wrong model of the arm.

    ``reshape``: also stretch each body along its frame's axes by seeded factors in
    [1 − fraction/2, 1 + fraction/2] (P ↦ f D P D, D = diag(d_x, d_y, d_z, 1)), which moves its
    centre of mass and changes the shape of its inertia: a mass distribution that is not the
    URDF's scaled, still consistent (a congruence keeps P positive semi-definite)."""
    if not 0.0 <= fraction < 1.0:
        raise ParameterError(f"model-error fraction must be in [0, 1), got {fraction}")
    rng = np.random.default_rng([int(seed), 7])
    model = robot.model.copy()
    for j in range(1, model.njoints):
        f = 1.0 + fraction * rng.uniform(-1.0, 1.0)
        pi = f * model.inertias[j].toDynamicParameters()
        if reshape:
            D = np.diag([*(1.0 + 0.5 * fraction * rng.uniform(-1.0, 1.0, 3)), 1.0])
            pi = from_pseudo_inertia(D @ pseudo_inertia(pi) @ D)
        model.inertias[j] = pin.Inertia.FromDynamicParameters(pi)
    return robot.with_model(model)


def arm_reference(
    robot: Robot,
    *,
    speed: float = 0.3,
    frequencies=(0.6, 1.3, 2.1),
    amplitude: float = 0.3,
    base: object = None,
) -> ArmReference:
    """The bench's reference: amplitudes a_kj = A_j / K with A_j the smaller of ``amplitude``
    [rad], a quarter of the joint's range about the base, and the amplitude whose peak speed
    Σ_k a_k ω_k is ``speed`` × the joint's URDF velocity limit; from rest at the base (default
    q_ref; an arm's run starts it at the measured posture)."""
    w = np.asarray(frequencies, dtype=float)
    q0 = robot.q_reference if base is None else as_vector(base, robot.nq, "base")
    m = robot.model
    A = np.full(robot.nv, float(amplitude))
    vlim = robot.velocity_limit
    for j in range(1, m.njoints):
        iv, iq = m.idx_vs[j], m.idx_qs[j]
        if m.nqs[j] == 1:  # a bounded joint: stay inside a quarter of its range
            lo, hi = m.lowerPositionLimit[iq], m.upperPositionLimit[iq]
            if math.isfinite(lo) and math.isfinite(hi) and hi > lo:
                room = min(q0[iq] - lo, hi - q0[iq], 0.25 * (hi - lo))
                A[iv] = min(A[iv], max(room, 0.0) / 2.0)  # 1 − cos reaches 2 a
        if vlim[iv] > 0 and math.isfinite(vlim[iv]):
            A[iv] = min(A[iv], speed * vlim[iv] * w.size / w.sum())
    a = np.tile(A / w.size, (w.size, 1))
    return ArmReference(a, w, q0.copy())
