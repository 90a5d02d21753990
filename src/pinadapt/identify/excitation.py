"""Excitation trajectories for identification: a finite Fourier series per joint whose
coefficients minimise the condition number of the stacked base regressor.

:func:`design_excitation` optimises the coefficients a, b of a
:class:`~pinadapt.sim.reference.FourierSeries` (H harmonics of ``frequency``) with SLSQP
(``scipy.optimize``, at most ``maxiter`` iterations from each of ``starts`` seeded random
starts, the best kept) so that, over one period sampled at
``samples`` instants, cond([Y_b(q, q̇, q̈)  F(q̇)]) is smallest, Y_b the base regressor and F the
viscous and Coulomb friction columns, subject to, at every instant:

- ``|q_i − q_ref,i|`` ≤ ``range_share`` of the room between the reference posture and the nearer
  joint limit (π for a joint without limits);
- ``|q̇_i|`` ≤ ``velocity_share`` of the URDF's velocity limit;
- ``|τ_i|`` ≤ ``effort_share`` of the URDF's effort limit, τ the URDF model's torque.

The coefficients are restricted to a subspace where the trajectory starts at rest in the
reference posture (q(0) = q_ref, q̇(0) = q̈(0) = 0), so it can be played on the arm from there
without a ramp. The result is checked on a grid ten times finer and shrunk until every limit
holds there too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinadapt.errors import ParameterError
from pinadapt.identify.logs import joint_angles
from pinadapt.model.parameters import Parameters
from pinadapt.model.robot import Robot
from pinadapt.sim.reference import FourierSeries

__all__ = ["Excitation", "design_excitation"]


@dataclass
class Excitation:
    """A designed excitation: the trajectory (a Reference for ``simulate``) and what the design
    reached. ``condition`` is cond of the stacked base regressor (friction columns included)
    over one period; ``limits`` the bounds in force, per joint."""

    trajectory: FourierSeries
    condition: float
    condition_start: float
    iterations: int
    limits: dict = field(default_factory=dict)
    robot: Robot | None = None

    @property
    def period(self) -> float:
        return 1.0 / self.trajectory.frequency

    def sample(self, duration: float, rate: float = 500.0):
        """(t, q, q̇, q̈) over ``duration`` seconds at ``rate`` Hz."""
        t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
        return (t, *self.trajectory.sample(self.robot, t))

    def write_csv(self, path: str | Path, duration: float | None = None, rate: float = 500.0):
        """Write t, q_<joint>, dq_<joint>, ddq_<joint> (one period by default) for an arm's own
        trajectory player."""
        duration = self.period if duration is None else float(duration)
        t, q, dq, ddq = self.sample(duration, rate)
        names = self.robot.joint_names
        if self.robot.nq != self.robot.nv:
            m = self.robot.model
            q = joint_angles(q, [m.nqs[j] for j in range(1, m.njoints)])
        header = ["t"] + [f"{p}_{n}" for p in ("q", "dq", "ddq") for n in names]
        np.savetxt(
            path, np.column_stack([t, q, dq, ddq]), delimiter=",", header=",".join(header),
            comments="", fmt="%.10g",
        )  # fmt: skip
        return Path(path)

    def to_dict(self) -> dict:
        return {
            "trajectory": self.trajectory.to_dict(),
            "condition": self.condition,
            "condition_start": self.condition_start,
            "iterations": self.iterations,
            "limits": {k: np.asarray(v).tolist() for k, v in self.limits.items()},
        }


def _cond(W: np.ndarray) -> float:
    """cond(W) = √(λ_max/λ_min) of WᵀW (a few columns, many rows: much cheaper than an SVD)."""
    lam = np.linalg.eigvalsh(W.T @ W)
    return math.sqrt(lam[-1] / lam[0]) if lam[0] > 0 else math.inf


def _null(rows: np.ndarray) -> np.ndarray:
    """An orthonormal basis of {x : rows x = 0}."""
    _, s, vt = np.linalg.svd(rows)
    return vt[np.sum(s > 1e-12) :].T


def design_excitation(
    robot: Robot | str,
    *,
    harmonics: int = 5,
    frequency: float = 0.1,
    range_share: float = 0.5,
    velocity_share: float = 0.5,
    effort_share: float = 0.5,
    friction: bool = True,
    samples: int = 100,
    maxiter: int = 40,
    starts: int = 3,
    seed: int = 0,
    progress: bool = False,
) -> Excitation:
    """Design an excitation for ``robot`` (see the module doc)."""
    import scipy.optimize

    from pinadapt.model.loading import load_robot

    robot = load_robot(robot)
    H = int(harmonics)
    if H < 3:
        raise ParameterError(f"harmonics must be >= 3 (two go to starting at rest), got {H}")
    for name, v in (("range_share", range_share), ("velocity_share", velocity_share),
                    ("effort_share", effort_share)):  # fmt: skip
        if not (np.isfinite(v) and 0 < v <= 1):
            raise ParameterError(f"{name} must lie in (0, 1], got {v!r}")
    if not (np.isfinite(frequency) and frequency > 0):
        raise ParameterError(f"frequency must be > 0 [Hz], got {frequency!r}")
    nv, m = robot.nv, robot.model
    data = m.createData()
    base = Parameters(robot, "base")
    cols = base.cols
    pi = robot.inertial_parameters()
    q_ref = robot.q_reference

    # the room each joint has (tangent space: a continuous joint has no limits)
    room = np.full(nv, math.pi)
    for j in range(1, m.njoints):
        if m.nqs[j] != 1:
            continue
        i, iv = m.idx_qs[j], m.idx_vs[j]
        lo, hi = m.lowerPositionLimit[i], m.upperPositionLimit[i]
        if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
            room[iv] = min(q_ref[i] - lo, hi - q_ref[i])
    if np.any(room <= 0):
        k = int(np.argmin(room))
        raise ParameterError(
            f"the reference posture of {robot.name!r} sits at a limit of {robot.joint_names[k]!r}"
        )
    x_max = range_share * room
    v_lim = np.array(m.velocityLimit, float)
    v_max = velocity_share * np.where(v_lim > 0, v_lim, 3.0)
    e_lim = robot.effort_limit
    tau_max = effort_share * np.where(e_lim > 0, e_lim, np.inf)
    g0 = pin.computeGeneralizedGravity(m, data, q_ref)
    if np.any(np.abs(g0) >= tau_max):
        k = int(np.argmax(np.abs(g0) / tau_max))
        raise ParameterError(
            f"holding the reference posture of {robot.name!r} takes {abs(g0[k]):.3g} N·m at "
            f"{robot.joint_names[k]!r}, more than effort_share × its limit ({tau_max[k]:.3g})"
        )

    Na = _null(np.ones((1, H)))  # Σ a_l = 0: q̇(0) = 0
    Nb = _null(np.arange(1, H + 1, dtype=float)[None])  # Σ l b_l = 0: q̈(0) = 0
    na, nb_ = Na.shape[1], Nb.shape[1]

    def coeffs(z: np.ndarray):
        Z = z.reshape(nv, na + nb_)
        return Na @ Z[:, :na].T, Nb @ Z[:, na:].T  # (H, nv) each

    def trajectory(z: np.ndarray, scale: float = 1.0) -> FourierSeries:
        a, b = coeffs(z)
        return FourierSeries(scale * a, scale * b, frequency, q_ref.copy())

    def evaluate(z: np.ndarray, n: int):
        t = np.linspace(0.0, 1.0 / frequency, n, endpoint=False)
        q, dq, ddq = trajectory(z).sample(robot, t)
        W, tau = [], []
        for k in range(n):
            Y = pin.computeJointTorqueRegressor(m, data, q[k], dq[k], ddq[k])
            tau.append(Y @ pi)
            W.append(Y[:, cols])
        W = np.vstack(W)
        if friction:
            F = np.zeros((n * nv, 2 * nv))
            idx = np.arange(n)[:, None] * nv + np.arange(nv)[None]
            F[idx.ravel(), np.tile(np.arange(nv), n)] = dq.ravel()
            F[idx.ravel(), nv + np.tile(np.arange(nv), n)] = np.sign(dq).ravel()
            W = np.hstack([W, F])
        X = q - q_ref if robot.nq == nv else np.array([pin.difference(m, q_ref, x) for x in q])
        return W, X, dq, np.array(tau)

    cache: dict[bytes, tuple] = {}
    best = {"cost": math.inf, "z": None}  # the best feasible point any evaluation met

    def at(z):
        key = z.tobytes()
        if key not in cache:
            if len(cache) > 4:
                cache.clear()
            W, X, dq, tau = evaluate(z, samples)
            cost = math.log(_cond(W))
            slack = np.concatenate([  # one constraint per joint and instant: smooth in z
                (1.0 - np.abs(X) / x_max).ravel(),
                (1.0 - np.abs(dq) / v_max).ravel(),
                (1.0 - np.abs(tau) / tau_max).ravel(),
            ])  # fmt: skip
            cache[key] = (cost, slack)
            if slack.min() >= 0 and cost < best["cost"]:
                best.update(cost=cost, z=z.copy())
        return cache[key]

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=starts * maxiter, desc="excitation", unit="it")
    count = [0]

    def step(_z):
        count[0] += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(cond=f"{math.exp(best['cost']):.3g}")

    rng = np.random.default_rng(seed)
    first = math.nan
    for _ in range(int(starts)):  # the problem is not convex: a few random starts
        z = rng.standard_normal(nv * (na + nb_)) * 0.1
        for _ in range(60):  # a feasible start: shrink a random one
            if at(z)[1].min() >= 0:
                break
            z *= 0.7
        else:
            raise ParameterError(f"found no feasible excitation for {robot.name!r} near q_ref")
        first = math.exp(at(z)[0]) if math.isnan(first) else first
        res = scipy.optimize.minimize(
            lambda x: at(x)[0], z, method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda x: at(x)[1]}],
            options={"maxiter": int(maxiter), "ftol": 1e-4}, callback=step,
        )  # fmt: skip
        found = res.x.copy()
        for _ in range(60):  # SLSQP may end outside the limits: shrink it in (at() keeps
            if at(found)[1].min() >= 0:  # the best feasible point it meets)
                break
            found *= 0.97
    if bar is not None:
        bar.close()
    start = first
    best = best["z"] if best["z"] is not None else z
    # the limits on a grid ten times finer: shrink until they hold there too
    scale = 1.0
    for _ in range(50):
        _, X, dq, tau = evaluate(best * scale, 10 * samples)
        if (
            (np.abs(X).max(0) <= x_max).all()
            and (np.abs(dq).max(0) <= v_max).all()
            and (np.abs(tau).max(0) <= tau_max).all()
        ):
            break
        scale *= 0.98
    return Excitation(
        trajectory=trajectory(best * scale),
        condition=_cond(evaluate(best * scale, samples)[0]),
        condition_start=float(start),
        iterations=int(count[0]),
        limits={"position": x_max, "velocity": v_max, "effort": tau_max},
        robot=robot,
    )
