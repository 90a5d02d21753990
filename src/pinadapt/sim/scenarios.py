"""What a run meets, as data: a payload picked up at a time, the disturbance schedule of (83), the
actuator dynamics of (84), saturation and noise (:class:`Scenario`); the paper's three
scenarios; and what a run gets when the user names no reference or payload (the §6 reference
model and payload on the paper's arm, a multi-sine and a point mass elsewhere).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from pinadapt.control.preset import PAPER
from pinadapt.errors import (
    ParameterError,
    UnknownNameError,
    known_names_message,
)
from pinadapt.model.robot import Payload, Robot
from pinadapt.sim.reference import MultiSine, ReferenceModel


@dataclass(frozen=True)
class PayloadEvent:
    """At ``time`` [s] the plant picks up ``payload`` on link ``body`` (default the end body)."""

    time: float
    payload: Payload
    body: str | None = None

    def to_dict(self) -> dict:
        return {"time": self.time, "payload": self.payload.to_dict(), "body": self.body}


@dataclass(frozen=True)
class DisturbancePhase:
    """τ_d = viscous ⊙ q̇ + coulomb ⊙ sgn(q̇) + bias + sin_amp ⊙ sin(t) + cos_amp ⊙ cos(t) on
    [start, end) s. Each coefficient is a scalar or one value per joint [N·m·s/rad, N·m]."""

    start: float
    end: float
    viscous: object = 0.0
    coulomb: object = 0.0
    bias: object = 0.0
    sin_amp: object = 0.0
    cos_amp: object = 0.0

    def arrays(self, nv: int) -> tuple[np.ndarray, ...]:
        out = []
        for name in ("viscous", "coulomb", "bias", "sin_amp", "cos_amp"):
            a = np.asarray(getattr(self, name), dtype=float)
            a = np.full(nv, float(a)) if a.ndim == 0 else a
            if a.shape != (nv,):
                raise ParameterError(
                    f"disturbance {name} must be a scalar or {nv} values, got {a.shape}"
                )
            out.append(a)
        return tuple(out)

    def to_dict(self) -> dict:
        d = asdict(self)
        return {
            k: (np.asarray(v).tolist() if not isinstance(v, (int, float)) else v)
            for k, v in d.items()
        }


def paper_disturbances(nv: int = 2) -> tuple[DisturbancePhase, ...]:
    """The input disturbances (83) of §6, as read from the printed schedule.

    τ_di = k_i1 q̇_i + k_i2 sgn(q̇_i) + d_i(t): k_i1 is joint i's viscous and k_i2 its Coulomb
    coefficient. The text repeats indices (k21 twice in the first and third phases, "10 ≤ t" for
    the last phase); the reading that makes every phase well defined:

    ====================  ============  ============  =============================
    t [s]                 viscous       Coulomb       d(t)
    ====================  ============  ============  =============================
    [0, 1)                0             0.5           0
    [1, 5)                0             0             1
    [5, 10)               0.5           0.5           0.5
    [10, 15)              0.5           0             −1
    [15, 20]              (1, 0.5)      0             (1 + sin t, 1 + 0.5 cos t)
    ====================  ============  ============  =============================

    On an arm with ``nv`` ≠ 2 joints the last phase gives joint 1 the first joint's values and
    every other joint the second's.
    """
    first = np.zeros(nv)
    first[0] = 1.0
    rest = 1.0 - first
    return (
        DisturbancePhase(0.0, 1.0, coulomb=0.5),
        DisturbancePhase(1.0, 5.0, bias=1.0),
        DisturbancePhase(5.0, 10.0, viscous=0.5, coulomb=0.5, bias=0.5),
        DisturbancePhase(10.0, 15.0, viscous=0.5, bias=-1.0),
        DisturbancePhase(
            15.0,
            math.inf,
            viscous=(first + 0.5 * rest).tolist(),
            bias=1.0,
            sin_amp=first.tolist(),
            cos_amp=(0.5 * rest).tolist(),
        ),
    )


@dataclass(frozen=True)
class Scenario:
    """Everything that happens to the plant besides the controller's torque."""

    payloads: tuple[PayloadEvent, ...] = ()
    disturbances: tuple[DisturbancePhase, ...] = ()
    actuator_eta: object = 0.0  # η of (84) [s], scalar or per joint; 0: no actuator dynamics
    saturate: bool = False  # clip the torque at the URDF effort limits
    noise_q: float = 0.0  # std of the measurement noise on q [rad]
    noise_dq: float = 0.0  # std of the measurement noise on q̇ [rad/s]
    seed: int = 0
    name: str = "custom"
    #: position quantisation: counts per revolution (rad) or per metre (prismatic); 0: none
    encoder_counts: int = 0
    #: > 0: the controller's q̇ is a first-order filtered finite difference of the measured q with
    #: this cut-off [rad/s] (the true q̇ never reaches it); 0: the (noisy) true q̇
    velocity_cutoff: float = 0.0
    #: the torque reaches the plant this many samples late (computation delay); 0: none
    delay: int = 0
    #: plant joint friction the controller does not model, τ_f = f_v q̇ + f_c sgn(q̇) [N·m s, N·m]
    friction_viscous: object = 0.0
    friction_coulomb: object = 0.0
    #: an external wrench on a body: (start [s], duration [s], (f_x, f_y, f_z, m_x, m_y, m_z)
    #: [N, N·m] in world axes at the body's origin, body name or None for the end body)
    push: tuple | None = None
    #: an arm's command loop (:class:`~pinadapt.sim.arm_loop.ArmLoop`): the largest change of
    #: the command per second [N·m/s] (0: none) and the share of lost commands (seeded)
    torque_rate: float = 0.0
    lost_share: float = 0.0
    #: the sample time [s] the scenario's arm runs at (0: any): a controller for another dt is
    #: refused, and a sweep or bench makes its controllers for it
    period: float = 0.0

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "payloads": [p.to_dict() for p in self.payloads],
            "disturbances": [d.to_dict() for d in self.disturbances],
            "actuator_eta": np.asarray(self.actuator_eta, dtype=float).tolist(),
            "saturate": self.saturate,
            "noise_q": self.noise_q,
            "noise_dq": self.noise_dq,
            "seed": self.seed,
            "encoder_counts": int(self.encoder_counts),
            "velocity_cutoff": float(self.velocity_cutoff),
            "delay": int(self.delay),
            "friction_viscous": np.asarray(self.friction_viscous, dtype=float).tolist(),
            "friction_coulomb": np.asarray(self.friction_coulomb, dtype=float).tolist(),
            "torque_rate": float(self.torque_rate),
            "lost_share": float(self.lost_share),
            "period": float(self.period),
            "push": None
            if self.push is None
            else [
                float(self.push[0]),
                float(self.push[1]),
                list(map(float, self.push[2])),
                self.push[3],
            ],
        }

    @classmethod
    def from_dict(cls, d: dict) -> Scenario:
        """The Scenario of a :meth:`to_dict`: fields by name, missing ones at their default, an
        unknown key refused (a typo would otherwise be a scenario that silently differs)."""
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ParameterError(
                f"unknown scenario field(s) {bad}; the fields are: {', '.join(sorted(known))}"
            )
        kw = dict(d)
        kw["payloads"] = tuple(
            PayloadEvent(
                p["time"],
                Payload(
                    p["payload"]["mass"],
                    np.array(p["payload"]["com"]),
                    np.array(p["payload"]["inertia"]),
                ),
                p.get("body"),
            )
            for p in d.get("payloads", [])
        )
        kw["disturbances"] = tuple(DisturbancePhase(**x) for x in d.get("disturbances", []))
        if kw.get("push") is not None:
            start, duration, wrench, body = kw["push"]
            kw["push"] = (start, duration, tuple(wrench), body)
        return cls(**kw)


SCENARIOS = ("ideal", "disturbance", "unmodelled")


def paper_scenario(
    name: str = "ideal",
    eta: float = 0.1,
    *,
    payload: PayloadEvent | None = None,
    nv: int = 2,
) -> Scenario:
    """The §6 scenarios: a payload pickup (default the §6 payload at t = 1 s on the reference
    arm), plus the disturbances (83) or the actuator dynamics (84) with ``eta``."""
    if name not in SCENARIOS:
        raise UnknownNameError(known_names_message("scenario", name, SCENARIOS))
    from pinadapt.control.preset import PAPER

    pickup = (PayloadEvent(PAPER.payload_time, PAPER.payload()) if payload is None else payload,)
    if name == "ideal":
        return Scenario(pickup, name="ideal")
    if name == "disturbance":
        return Scenario(pickup, paper_disturbances(nv), name="disturbance")
    return Scenario(pickup, actuator_eta=eta, name=f"unmodelled (eta={eta:g})")


def default_reference(robot: Robot, seed: int = 0):
    """The reference trajectory a run follows when the user gives none: the §6 reference model
    on the paper's arm, else a multi-sine about the arm's reference posture."""
    return ReferenceModel() if PAPER.is_arm(robot) else MultiSine(seed=seed)


def default_pickup(
    robot: Robot,
    time: float | None = None,
    mass: float | None = None,
    com: object = None,
    body: str | None = None,
):
    """The payload event of a run when the user names no payload: the §6 payload at t = 1 s
    on the paper's arm (its mass scaled to ``mass`` if given), else a point mass of ``mass``
    (default 1 kg) at ``com`` (default the frame origin) of ``body`` (default the end body)."""
    t = PAPER.payload_time if time is None else float(time)
    if PAPER.is_arm(robot) and body in (None, PAPER.body):
        ref = PAPER.payload()
        payload = ref if mass is None else Payload(mass, ref.com, ref.inertia * (mass / ref.mass))
    else:
        payload = Payload.point(
            1.0 if mass is None else mass, (0.0, 0.0, 0.0) if com is None else com
        )
    return PayloadEvent(t, payload, body)
