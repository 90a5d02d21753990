"""Desired trajectories: the §6 reference model, a persistently exciting multi-sine, a function.

Every reference is sampled once, before a simulation, at the controller's sample times:
``sample(robot, times) -> (q_d, dq_d, ddq_d)`` with shapes (N, nq), (N, nv), (N, nv). Positions
are q_base ⊕ x_d(t), so the same reference serves arms with continuous joints. ``to_dict()``
gives the JSON a Result stores to remake it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import scipy.linalg

from pinadapt.errors import ParameterError, ShapeError, UnknownNameError, known_names_message
from pinadapt.model.robot import Robot
from pinadapt.validation import as_vector

__all__ = [
    "ArmReference",
    "FourierSeries",
    "FunctionReference",
    "MultiSine",
    "ReferenceModel",
    "reference_from_dict",
]


def _base(robot: Robot, base: object | None) -> np.ndarray:
    return robot.q_reference.copy() if base is None else as_vector(base, robot.nq, "base")


@dataclass
class ReferenceModel:
    """q̈_d + 2ξω q̇_d + ω² x_d = ω² r(t) per joint, r piecewise constant (§6).

    ``steps`` is a list of (start time [s], r) with r of size nv (or a scalar for all joints).
    The model starts at rest at ``x0`` (default 0) and is propagated exactly over each sample
    (matrix exponential for a held r), so its samples carry no integration error.
    The §6 default: ξ = 0.707, ω = 4, r = (1, 1.5) for t < 10 s, (−1, −1.5) after.
    """

    steps: list[tuple[float, object]] = field(
        default_factory=lambda: [(0.0, [1.0, 1.5]), (10.0, [-1.0, -1.5])]
    )
    xi: float = 0.707
    omega: float = 4.0
    x0: object | None = None
    base: object | None = None

    kind = "reference-model"

    def _r(self, nv: int) -> tuple[np.ndarray, np.ndarray]:
        starts = np.array([s for s, _ in self.steps], dtype=float)
        if np.any(np.diff(starts) <= 0):
            raise ParameterError(f"reference steps must start at increasing times, got {starts}")
        rs = []
        for _, r in self.steps:
            a = np.asarray(r, dtype=float)
            a = np.full(nv, float(a)) if a.ndim == 0 else a
            if a.shape != (nv,):
                raise ShapeError(
                    f"reference step r has the wrong shape: expected ({nv},), got {a.shape}"
                )
            rs.append(a)
        return starts, np.array(rs)

    def sample(self, robot: Robot, times: np.ndarray):
        nv = robot.nv
        starts, rs = self._r(nv)
        w, z = float(self.omega), float(self.xi)
        dt = float(times[1] - times[0]) if times.size > 1 else 0.0
        A = np.array([[0.0, 1.0], [-(w**2), -2 * z * w]])
        # exact discretisation of ẋ = A x + [0, ω² r] for a held r: x⁺ = Φ x + Γ r
        M = scipy.linalg.expm(np.block([[A, np.array([[0.0], [w**2]])], [np.zeros((1, 3))]]) * dt)
        Phi, Gam = M[:2, :2], M[:2, 2]
        x = np.zeros((2, nv))
        if self.x0 is not None:
            x[0] = as_vector(self.x0, nv, "x0")
        seg = np.searchsorted(starts, times, side="right") - 1
        R = np.where((seg >= 0)[:, None], rs[np.maximum(seg, 0)], 0.0)  # r held at each sample
        traj = np.empty((times.size, 2, nv))
        k = 0
        while k < times.size:  # one held r at a time: Γ r is the same within it
            end = k + 1
            while end < times.size and seg[end] == seg[k]:
                end += 1
            gr = np.outer(Gam, R[k])
            for j in range(k, end):
                traj[j] = x
                x = Phi @ x + gr
            k = end
        X, dX = traj[:, 0], traj[:, 1]
        ddX = w**2 * (R - X) - 2 * z * w * dX
        return _positions(robot, self.base, X), dX, ddX

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "steps": [[float(s), np.asarray(r, dtype=float).tolist()] for s, r in self.steps],
            "xi": self.xi,
            "omega": self.omega,
            "x0": None if self.x0 is None else np.asarray(self.x0, dtype=float).tolist(),
            "base": None if self.base is None else np.asarray(self.base, dtype=float).tolist(),
        }


@dataclass
class MultiSine:
    """x_d(t) = Σ_k a_k ⊙ sin(2π f_k t + φ_k): smooth and persistently exciting.

    ``amplitudes`` (rad) and ``phases`` have shape (K, nv) or broadcast to it; ``frequencies``
    (Hz) shape (K,). With ``seed`` set and phases None, phases are drawn reproducibly.
    """

    amplitudes: object = 0.3
    frequencies: object = (0.2, 0.45, 0.7)
    phases: object | None = None
    seed: int = 0
    base: object | None = None

    kind = "multisine"

    def _arrays(self, nv: int):
        f = np.asarray(self.frequencies, dtype=float).reshape(-1)
        a = np.broadcast_to(np.asarray(self.amplitudes, dtype=float), (f.size, nv))
        if self.phases is None:
            ph = np.random.default_rng(self.seed).uniform(0, 2 * np.pi, (f.size, nv))
        else:
            ph = np.broadcast_to(np.asarray(self.phases, dtype=float), (f.size, nv))
        return a, 2 * np.pi * f[:, None], ph

    def sample(self, robot: Robot, times: np.ndarray):
        a, w, ph = self._arrays(robot.nv)
        arg = w[None] * times[:, None, None] + ph[None]
        X = (a * np.sin(arg)).sum(1)
        dX = (a * w * np.cos(arg)).sum(1)
        ddX = (-a * w**2 * np.sin(arg)).sum(1)
        return _positions(robot, self.base, X), dX, ddX

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "amplitudes": np.asarray(self.amplitudes, dtype=float).tolist(),
            "frequencies": np.asarray(self.frequencies, dtype=float).tolist(),
            "phases": None if self.phases is None else np.asarray(self.phases, float).tolist(),
            "seed": self.seed,
            "base": None if self.base is None else np.asarray(self.base, dtype=float).tolist(),
        }


@dataclass
class FourierSeries:
    """A finite Fourier series about ``base``, the excitation trajectory of identification:

    x_d,i(t) = Σ_l a_il/(l ω) sin(l ω t) − b_il/(l ω) cos(l ω t) + c_i,   ω = 2π ``frequency``,

    ``a`` and ``b`` of shape (H, nv) (H harmonics), c = Σ_l b_il/(l ω) so that x_d(0) = 0. It is
    periodic with period 1/``frequency``; :func:`pinadapt.identify.excitation.design_excitation` picks
    coefficients that also start it at rest (q̇_d(0) = q̈_d(0) = 0).
    """

    a: object
    b: object
    frequency: float = 0.1
    base: object | None = None

    kind = "fourier"

    def sample(self, robot: Robot, times: np.ndarray):
        a = np.asarray(self.a, dtype=float)
        b = np.asarray(self.b, dtype=float)
        if a.shape != b.shape or a.ndim != 2 or a.shape[1] != robot.nv:
            raise ShapeError(
                f"a Fourier series needs a and b of one shape (H, nv = {robot.nv}), got "
                f"{a.shape} and {b.shape}"
            )
        w = 2 * np.pi * float(self.frequency)
        lw = w * np.arange(1, a.shape[0] + 1)[:, None]  # (H, 1)
        arg = lw[None] * times[:, None, None]  # (N, H, 1)
        s, c = np.sin(arg), np.cos(arg)
        X = (a / lw * s - b / lw * c).sum(1) + (b / lw).sum(0)
        dX = (a * c + b * s).sum(1)
        ddX = (-a * lw * s + b * lw * c).sum(1)
        return _positions(robot, self.base, X), dX, ddX

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "a": np.asarray(self.a, dtype=float).tolist(),
            "b": np.asarray(self.b, dtype=float).tolist(),
            "frequency": float(self.frequency),
            "base": None if self.base is None else np.asarray(self.base, dtype=float).tolist(),
        }


@dataclass
class FunctionReference:
    """A user function ``fn(t) -> (q_d, dq_d, ddq_d)`` (sizes nq, nv, nv)."""

    fn: Callable[[float], tuple[object, object, object]]
    name: str = "function"

    kind = "function"

    def sample(self, robot: Robot, times: np.ndarray):
        Q = np.empty((times.size, robot.nq))
        dQ = np.empty((times.size, robot.nv))
        ddQ = np.empty((times.size, robot.nv))
        for k, t in enumerate(times):
            q, dq, ddq = self.fn(float(t))
            Q[k] = as_vector(q, robot.nq, "q_d")
            dQ[k] = as_vector(dq, robot.nv, "dq_d")
            ddQ[k] = as_vector(ddq, robot.nv, "ddq_d")
        return Q, dQ, ddQ

    def to_dict(self) -> dict:
        return {"kind": self.kind, "name": self.name}


@dataclass(frozen=True)
class ArmReference:
    """q_d(t) = q0 + Σ_k a_k ⊙ (1 − cos(ω_k t)): from rest at q0 (q̇_d(0) = 0), smooth and
    persistently exciting; ``amplitudes`` (K, nv) [rad], ``frequencies`` (K,) [rad/s]."""

    amplitudes: object
    frequencies: object
    base: object

    kind = "arm"

    def sample(self, robot: Robot, times: np.ndarray):
        a = np.asarray(self.amplitudes, dtype=float)
        w = np.asarray(self.frequencies, dtype=float)[:, None]
        arg = w[None] * times[:, None, None]
        X = (a * (1.0 - np.cos(arg))).sum(1)
        dX = (a * w * np.sin(arg)).sum(1)
        ddX = (a * w**2 * np.cos(arg)).sum(1)
        q0 = as_vector(self.base, robot.nq, "base")
        if robot.nq == robot.nv:
            Q = q0 + X
        else:
            Q = np.array([pin.integrate(robot.model, q0, x) for x in X])
        return Q, dX, ddX

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "amplitudes": np.asarray(self.amplitudes, dtype=float).tolist(),
            "frequencies": np.asarray(self.frequencies, dtype=float).tolist(),
            "base": np.asarray(self.base, dtype=float).tolist(),
        }


def _positions(robot: Robot, base: object | None, X: np.ndarray) -> np.ndarray:
    q0 = _base(robot, base)
    if robot.nq == robot.nv:
        return q0 + X
    return np.array([pin.integrate(robot.model, q0, x) for x in X])


def reference_from_dict(d: dict):
    """Remake a reference from its ``to_dict()`` (not for a FunctionReference)."""
    kind = d.get("kind")
    if kind == "reference-model":
        return ReferenceModel(
            steps=[(s, r) for s, r in d["steps"]],
            xi=d["xi"],
            omega=d["omega"],
            x0=d.get("x0"),
            base=d.get("base"),
        )
    if kind == "multisine":
        return MultiSine(
            d["amplitudes"], d["frequencies"], d.get("phases"), d.get("seed", 0), d.get("base")
        )
    if kind == "fourier":
        return FourierSeries(d["a"], d["b"], d["frequency"], d.get("base"))
    if kind == "arm":
        return ArmReference(d["amplitudes"], d["frequencies"], d["base"])
    raise UnknownNameError(
        known_names_message(
            "reference kind", kind, ("reference-model", "multisine", "fourier", "arm")
        )
    )
