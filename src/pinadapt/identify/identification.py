"""Identification of an arm's inertial parameters and joint friction from a joint log.

:func:`identify` takes a log (anything :func:`pinadapt.identify.logs.read_log` reads), a robot whose URDF
is the prior, and gives an :class:`Identification`:

1. The log is prepared (:func:`pinadapt.identify.logs.prepare`: resampled, zero-phase filtered, q̈ from
   the filtered q̇; short gaps bridged, segments cut at long ones) and split: the first
   ``1 − holdout`` identifies, the rest validates.
2. **Least squares on the base parameters**: τ − A q̈ = [Y_b F] [θ_b; f], Y_b the base
   regressor (:class:`~pinadapt.model.parameters.Parameters` ``"base"``), F the viscous and Coulomb
   friction columns, A the URDF's armature. Ordinary least squares, then weighted least squares
   with each joint's rows weighted by the inverse of its OLS residual's standard deviation; the
   standard errors are the WLS covariance's, widened for the filter (its residuals are
   correlated over rate / (2 cutoff) samples, so that many fewer are independent). A parameter
   whose relative standard error is below :data:`IDENTIFIED_RSE` is called identified.
3. **Physically consistent identification**: the full parameters π (ten per body) and the
   friction f minimise the same weighted residual plus ``regularization`` × the distance to the
   URDF's values, subject to every body's pseudo-inertia P(π_j) ⪰ ε I (a mass distribution) and
   f ≥ 0, and optional bounds on a body's mass; a convex problem (a QP with 4 × 4 PSD cones)
   solved by Clarabel. The distance is measured in each body's own units (mass over its URDF
   mass, first moment over m·L, inertia over m·L², L = :data:`LENGTH_SCALE`) and the weight is
   relative to the data's (trace of the normal matrix over that of the distance), so the
   default is one number for any arm. Directions the data cannot tell stay at the URDF's values.
4. **Validation** on the held-out part: the torque predicted by the consistent model and by the
   URDF's, per joint, against the log.

The result writes a Markdown report, the parameters as TOML, and a URDF with the identified
inertials (and ``<dynamics damping friction>``) that :func:`pinadapt.load_robot` and
:func:`pinadapt.make_controller` take.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinadapt.errors import LogError, ParameterError
from pinadapt.identify.logs import BRIDGE, DEFAULT_CUTOFF, Samples, prepare, read_log
from pinadapt.model.loading import load_robot
from pinadapt.model.parameters import Parameters
from pinadapt.model.physical import min_eigenvalue
from pinadapt.model.robot import PARAMETER_COLUMNS, Robot

__all__ = [
    "EPSILON",
    "IDENTIFIED_RSE",
    "LENGTH_SCALE",
    "REGULARIZATION",
    "Identification",
    "identify",
    "regressor",
    "simulated_log",
    "write_urdf",
]

#: A base parameter is identified when its relative standard error is below this.
IDENTIFIED_RSE = 0.02
#: The length that makes a body's first moment and inertia comparable with its mass [m].
LENGTH_SCALE = 0.1
#: The default weight of the distance to the URDF's values (relative to the data's).
REGULARIZATION = 1e-4
#: The margin of physical consistency: P(π_j) ⪰ EPSILON · I [kg m², kg].
EPSILON = 1e-8


def regressor(robot: Robot, samples: Samples, *, friction: bool = True):
    """(Y, F, τ): the full inertial regressor (N·nv × 10·nb), the friction columns
    (N·nv × 2·nv, viscous then Coulomb; None without friction) and the torque less the known
    armature term, stacked sample by sample."""
    m, d = robot.model, robot.model.createData()
    N, nv = samples.t.size, robot.nv
    Y = np.empty((N * nv, 10 * robot.nb))
    for k in range(N):
        Y[k * nv : (k + 1) * nv] = pin.computeJointTorqueRegressor(
            m, d, samples.q[k], samples.dq[k], samples.ddq[k]
        )
    tau = (samples.tau - samples.ddq * np.asarray(m.armature)[None]).ravel()
    F = None
    if friction:
        F = np.zeros((N * nv, 2 * nv))
        rows = np.arange(N * nv)
        joint = np.tile(np.arange(nv), N)
        F[rows, joint] = samples.dq.ravel()
        F[rows, nv + joint] = np.sign(samples.dq).ravel()
    return Y, F, tau


@dataclass
class Identification:
    """What :func:`identify` found. ``pi`` (10·nb) and ``friction`` (nv, 2: viscous [N·m·s],
    Coulomb [N·m]) are the physically consistent model; ``base_names``, ``theta_ols``,
    ``theta_wls`` and ``std_error`` the least-squares base parameters (friction last);
    ``validation`` the held-out torque errors; see :meth:`report`."""

    robot: Robot
    pi: np.ndarray
    friction: np.ndarray
    pi_prior: np.ndarray
    base_names: list[str]
    base_T: np.ndarray
    theta_ols: np.ndarray
    theta_wls: np.ndarray
    std_error: np.ndarray
    condition: float
    fit: dict
    validation: dict
    samples: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ derived
    @property
    def identified(self) -> np.ndarray:
        """Which least-squares parameters (base, then friction) the data identified."""
        rse = self.std_error / np.maximum(np.abs(self.theta_wls), 1e-12)
        return rse < IDENTIFIED_RSE

    @property
    def theta_consistent(self) -> np.ndarray:
        """The consistent model's base parameters (friction last), comparable with theta_wls."""
        return np.concatenate([self.base_T @ self.pi, self._friction_vector()])

    def _friction_vector(self) -> np.ndarray:
        return self.friction.T.ravel() if self.settings.get("friction", True) else np.zeros(0)

    def min_eigenvalues(self) -> np.ndarray:
        """The smallest pseudo-inertia eigenvalue of each identified body (≥ 0: consistent)."""
        return np.array(
            [min_eigenvalue(self.pi[10 * j : 10 * j + 10]) for j in range(len(self.pi) // 10)]
        )

    def model(self) -> pin.Model:
        """The robot's Pinocchio model with the identified inertias and friction."""
        m = self.robot.model.copy()
        for j in range(1, m.njoints):
            m.inertias[j] = pin.Inertia.FromDynamicParameters(self.pi[10 * (j - 1) : 10 * j])
        m.damping = self.friction[:, 0].copy()
        m.friction = self.friction[:, 1].copy()
        return m

    def identified_robot(self) -> Robot:
        """The robot with the identified model (same joints, locks and posture)."""
        return self.robot.with_model(self.model())

    # ------------------------------------------------------------------ writing
    def write(self, out: str | Path) -> dict[str, Path]:
        """Write report.md, parameters.toml, <robot>_identified.urdf and fit.png into ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "urdf": write_urdf(
                self.robot,
                self.pi,
                out / f"{self.robot.name}_identified.urdf",
                friction=self.friction,
            ),
            "toml": self.write_toml(out / "parameters.toml"),
            "figure": self.plot(out / "fit.png"),
        }
        paths["report"] = out / "report.md"
        paths["report"].write_text(self.report(paths))
        return paths

    def write_toml(self, path: str | Path) -> Path:
        lines = [
            "# Identified by pinadapt.identify: inertial parameters per body (Pinocchio's",
            "# columns, inertia about the joint origin, in the joint frame) and friction per joint.",
            f'robot = "{self.robot.name}"',
            "",
        ]
        for j, body in enumerate(self.robot.body_names):
            lines.append(f'[body."{body}"]')
            for c, v in zip(PARAMETER_COLUMNS, self.pi[10 * j : 10 * j + 10], strict=True):
                lines.append(f"{c} = {v:.10g}")
            lines.append("")
        for i, joint in enumerate(self.robot.joint_names):
            lines.append(f'[joint."{joint}"]')
            lines.append(f"viscous = {self.friction[i, 0]:.10g}")
            lines.append(f"coulomb = {self.friction[i, 1]:.10g}")
            lines.append("")
        Path(path).write_text("\n".join(lines))
        return Path(path)

    def plot(self, path: str | Path) -> Path:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        v = self.validation
        names = self.robot.joint_names
        x = np.arange(len(names))
        fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(names) + 2), 3.6))
        ax.bar(x - 0.2, v["rms_urdf"], 0.4, label="URDF")
        ax.bar(x + 0.2, v["rms_identified"], 0.4, label="identified (consistent)")
        ax.set_xticks(x, names, rotation=30, ha="right")
        ax.set_ylabel("held-out torque RMS error [N·m]")
        ax.legend()
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return Path(path)

    def report(self, paths: dict | None = None) -> str:
        v, f = self.validation, self.fit
        names = self.robot.joint_names
        ident = self.identified
        s = self.samples
        lines = [
            f"# Identification of {self.robot.name}",
            "",
            f"*Written by pinadapt identify on {_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC "
            f"from {s.get('source', 'a log')}.*",
            "",
            f"{s['n_fit']} samples identify and {s['n_holdout']} validate (the last "
            f"{100 * self.settings['holdout']:g} %), at {s['rate']:g} Hz, filtered at "
            f"{s['cutoff']:g} Hz. Condition number of the weighted base regressor: "
            f"{self.condition:.4g}.",
            "",
            *gaps_text(s),
            "## Held-out torque, per joint",
            "",
            "| joint | RMS τ [N·m] | URDF's error | identified's error | ratio |",
            "|---|---|---|---|---|",
        ]
        for i, n in enumerate(names):
            r = v["rms_identified"][i] / v["rms_urdf"][i] if v["rms_urdf"][i] > 0 else math.nan
            lines.append(
                f"| {n} | {v['rms_tau'][i]:.4g} | {v['rms_urdf'][i]:.4g} | "
                f"{v['rms_identified'][i]:.4g} | {r:.3g} |"
            )
        lines += [
            f"| all | {v['all_tau']:.4g} | {v['all_urdf']:.4g} | {v['all_identified']:.4g} | "
            f"{v['all_identified'] / v['all_urdf']:.3g} |",
            "",
            "## Fit on the identification part",
            "",
            "| joint | residual RMS, WLS [N·m] | residual RMS, consistent [N·m] |",
            "|---|---|---|",
        ]
        for i, n in enumerate(names):
            lines.append(f"| {n} | {f['rms_wls'][i]:.4g} | {f['rms_consistent'][i]:.4g} |")
        unident = [n for n, ok in zip(self.base_names, ident, strict=True) if not ok]
        lines += [
            "",
            "## Base parameters",
            "",
            f"{int(ident.sum())} of {ident.size} least-squares parameters are identified "
            f"(relative standard error below {100 * IDENTIFIED_RSE:g} %). The data could not "
            "identify: " + (", ".join(f"`{n}`" for n in unident) if unident else "none") + ". "
            "Where it could not, the consistent model stays near the URDF's values.",
            "",
            "| parameter | WLS | standard error | consistent | URDF |",
            "|---|---|---|---|---|",
        ]
        prior = np.concatenate([self.base_T @ self.pi_prior,
                                np.zeros(len(self.base_names) - self.base_T.shape[0])])  # fmt: skip
        cons = self.theta_consistent
        for k, n in enumerate(self.base_names):
            lines.append(
                f"| `{n}` | {self.theta_wls[k]:.5g} | {self.std_error[k]:.2g} | {cons[k]:.5g} | "
                f"{prior[k]:.5g} |"
            )
        lam = self.min_eigenvalues()
        lines += [
            "",
            "## Physical consistency",
            "",
            f"Every body's smallest pseudo-inertia eigenvalue is at least {lam.min():.3g} "
            f"(the margin is {EPSILON:g}); Clarabel: {self.solver.get('status', '')}, "
            f"{self.solver.get('iterations', 0)} iterations, "
            f"{1e3 * self.solver.get('seconds', 0.0):.1f} ms.",
        ]
        if paths:
            lines += ["", "Files: " + ", ".join(f"`{p.name}`" for p in paths.values() if p)]
        return "\n".join(lines) + "\n"


def gaps_text(samples: dict) -> list[str]:
    """The report's paragraph on the log's gaps (bridged, segments, pieces left out), as
    lines ending with a blank one; none for a log without gaps."""
    bridged = samples.get("bridged") or []
    segments = samples.get("segments") or []
    dropped = samples.get("dropped") or []
    if not (bridged or dropped or len(segments) > 1):
        return []
    parts = []
    if bridged:
        parts.append(
            f"{len(bridged)} gap(s) of the log, {1e3 * min(bridged):.3g}–{1e3 * max(bridged):.3g} "
            f"ms long, were bridged by interpolation (up to {1e3 * BRIDGE / samples['cutoff']:.3g}"
            " ms is bridged at this cut-off)."
        )
    if len(segments) > 1:
        spans = ", ".join(f"{a:.4g}–{b:.4g} s" for a, b in segments)
        parts.append(
            f"Longer gaps cut it into {len(segments)} segments, identified together: {spans}."
        )
    if dropped:
        spans = ", ".join(f"{a:.4g}–{b:.4g} s" for a, b in dropped)
        parts.append(f"Too short for the filter and left out: {spans}.")
    return [" ".join(parts), ""]


def identify(
    log: object,
    robot: Robot | str,
    *,
    friction: bool = True,
    holdout: float = 0.3,
    rate: float | None = None,
    cutoff: float = DEFAULT_CUTOFF,
    regularization: float = REGULARIZATION,
    mass_bounds: dict[str, tuple[float, float]] | None = None,
    topic: str | None = None,
    lock_joints: tuple[str, ...] = (),
) -> Identification:
    """Identify ``robot``'s inertial parameters (and joint friction) from ``log`` (see the
    module doc). ``robot``: a Robot, a name or a URDF path (the prior); ``mass_bounds``:
    {body: (min, max) [kg]} for the consistent problem."""
    robot = load_robot(robot, lock_joints=lock_joints) if not isinstance(robot, Robot) else robot
    if not (np.isfinite(holdout) and 0 < holdout < 1):
        raise ParameterError(f"holdout must lie in (0, 1), got {holdout!r}")
    if not (np.isfinite(regularization) and regularization >= 0):
        raise ParameterError(f"regularization must be >= 0, got {regularization!r}")
    raw = read_log(log, topic=topic)
    samples = prepare(raw, robot, rate=rate, cutoff=cutoff)
    fit, hold = samples.split(holdout)
    nv, nb = robot.nv, robot.nb
    base = Parameters(robot, "base")
    Y, F, tau = regressor(robot, fit, friction=friction)
    Wb = Y[:, base.cols] if F is None else np.hstack([Y[:, base.cols], F])

    # least squares on the base parameters: ordinary, then weighted per joint
    theta_ols, *_ = np.linalg.lstsq(Wb, tau, rcond=None)
    r = (tau - Wb @ theta_ols).reshape(-1, nv)
    sigma = np.sqrt((r**2).sum(0) / max(r.shape[0] - Wb.shape[1] / nv, 1.0))
    sigma = np.maximum(sigma, 1e-9 * max(float(np.abs(tau).max()), 1.0))
    w = np.tile(1.0 / sigma, fit.t.size)
    Ww, tw = Wb * w[:, None], tau * w
    theta_wls, *_ = np.linalg.lstsq(Ww, tw, rcond=None)
    rw = tw - Ww @ theta_wls
    dof = max(Ww.shape[0] - Ww.shape[1], 1)
    # the filtered residuals are correlated over about rate / (2 cutoff) samples: that many
    # fewer independent ones than rows, which widens the standard errors by its square root
    cov = float(rw @ rw) / dof * np.linalg.pinv(Ww.T @ Ww) * max(1.0, fit.rate / (2 * fit.cutoff))
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    condition = float(np.linalg.cond(Ww))

    # physically consistent: the full parameters, weighted, regularised towards the URDF
    Yw = Y * w[:, None]
    Fw = None if F is None else F * w[:, None]
    pi_prior = robot.inertial_parameters()
    pi, fr, solver = _consistent(robot, Yw, Fw, tw, pi_prior, regularization, mass_bounds)
    friction_arr = np.zeros((nv, 2)) if fr is None else fr.reshape(2, nv).T

    # fit and held-out validation
    res_wls = (tau - Wb @ theta_wls).reshape(-1, nv)
    pred_c = Y @ pi + (0.0 if F is None else F @ fr)
    res_c = (tau - pred_c).reshape(-1, nv)
    rms = lambda a: np.sqrt((a**2).mean(0))  # noqa: E731
    Yh, Fh, tauh = regressor(robot, hold, friction=friction)
    pred_h = Yh @ pi + (0.0 if Fh is None else Fh @ fr)
    eh_id = (tauh - pred_h).reshape(-1, nv)
    eh_urdf = (tauh - Yh @ pi_prior).reshape(-1, nv)
    T_h = tauh.reshape(-1, nv)
    names = list(base.names)
    if friction:
        names += [f"{j}.f_v" for j in robot.joint_names] + [f"{j}.f_c" for j in robot.joint_names]
    return Identification(
        robot=robot,
        pi=pi,
        friction=friction_arr,
        pi_prior=pi_prior,
        base_names=names,
        base_T=base.T,
        theta_ols=theta_ols,
        theta_wls=theta_wls,
        std_error=std,
        condition=condition,
        fit={"rms_wls": rms(res_wls), "rms_consistent": rms(res_c), "sigma_ols": sigma},
        validation={
            "rms_tau": rms(T_h),
            "rms_urdf": rms(eh_urdf),
            "rms_identified": rms(eh_id),
            "all_tau": float(np.sqrt((T_h**2).mean())),
            "all_urdf": float(np.sqrt((eh_urdf**2).mean())),
            "all_identified": float(np.sqrt((eh_id**2).mean())),
        },
        samples={
            "source": raw.source or "a log",
            "n_fit": int(fit.t.size),
            "n_holdout": int(hold.t.size),
            "rate": samples.rate,
            "cutoff": samples.cutoff,
            "nb": nb,
            "bridged": list(samples.bridged),
            "segments": [list(x) for x in samples.segments],
            "dropped": [list(x) for x in samples.dropped],
        },
        settings={"friction": friction, "holdout": holdout, "regularization": regularization},
        solver=solver,
    )


def _consistent(robot, Yw, Fw, tw, pi_prior, regularization, mass_bounds):
    """min ‖Yw π + Fw f − tw‖² + λ ‖S (π − π₀)‖² s.t. P(π_j) ⪰ ε I, f ≥ 0, m_j within bounds."""
    import time

    import clarabel
    import scipy.sparse as sp

    from pinadapt.control.projection.conic import SV

    nb = robot.nb
    npi = 10 * nb
    nf = 0 if Fw is None else Fw.shape[1]
    n = npi + nf
    A = Yw if Fw is None else np.hstack([Yw, Fw])
    scale = 1.0 / A.shape[0]
    H = scale * (A.T @ A)
    g = scale * (A.T @ tw)
    # the distance to the URDF in each body's own units
    s = np.zeros(n)
    L = LENGTH_SCALE
    for j in range(nb):
        mj = max(float(pi_prior[10 * j]), 1e-3)
        s[10 * j] = 1.0 / mj**2
        s[10 * j + 1 : 10 * j + 4] = 1.0 / (mj * L) ** 2
        s[10 * j + 4 : 10 * j + 10] = 1.0 / (mj * L * L) ** 2
    s[npi:] = 0.0  # friction: no prior, the data decide (f ≥ 0)
    lam = regularization * np.trace(H[:npi, :npi]) / s[:npi].sum()
    x0 = np.concatenate([pi_prior, np.zeros(nf)])
    P = 2.0 * (H + lam * np.diag(s))
    q = -2.0 * (g + lam * s * x0)
    # cones: friction ≥ 0, mass bounds, one PSD cone per body
    rows_A, rows_b, cones = [], [], []
    if nf:
        Af = np.zeros((nf, n))
        Af[:, npi:] = -np.eye(nf)
        rows_A.append(Af)
        rows_b.append(np.zeros(nf))
    if mass_bounds:
        Am, bm = [], []
        for body, (lo, hi) in mass_bounds.items():
            j = robot.body_index(body)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise ParameterError(
                    f"mass bounds of {body!r} must be 0 <= min <= max, got {(lo, hi)}"
                )
            e = np.zeros(n)
            e[10 * j] = 1.0
            Am += [-e, e]
            bm += [-lo, hi]
        rows_A.append(np.array(Am))
        rows_b.append(np.array(bm))
    nonneg = sum(a.shape[0] for a in rows_A)
    if nonneg:
        cones.append(clarabel.NonnegativeConeT(nonneg))
    eye_svec = np.array([1.0 if i == j else 0.0 for j in range(4) for i in range(j + 1)])
    for j in range(nb):
        Ap = np.zeros((10, n))
        Ap[:, 10 * j : 10 * j + 10] = -SV
        rows_A.append(Ap)
        rows_b.append(-EPSILON * eye_svec)  # s = svec P(π_j) − ε svec I ∈ PSD
        cones.append(clarabel.PSDTriangleConeT(4))
    Acon = sp.csc_matrix(np.vstack(rows_A))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = 200
    settings.time_limit = 30.0
    t0 = time.perf_counter()
    solver = clarabel.DefaultSolver(
        sp.csc_matrix(np.triu(P)), q, Acon, np.concatenate(rows_b), cones, settings
    )
    sol = solver.solve()
    seconds = time.perf_counter() - t0
    status = str(sol.status)
    if "Solved" not in status:
        raise LogError(
            f"the consistent identification did not converge (Clarabel: {status}); the log may "
            "not excite the arm (see the condition number), or the mass bounds exclude every "
            "consistent model"
        )
    x = np.asarray(sol.x)
    return (
        x[:npi],
        (x[npi:] if nf else None),
        {"status": status, "iterations": int(sol.iterations), "seconds": seconds, "lambda": lam},
    )


def write_urdf(robot: Robot, pi: np.ndarray, path: str | Path, *, friction=None) -> Path:
    """Write ``robot``'s URDF with the inertial parameters ``pi`` (10 per body, Pinocchio's
    order, in the joint frame): each body's whole inertia goes on its joint's child link, the
    links fixed to that body lose theirs (Pinocchio merges them into the body), so loading the
    file with the same locked joints gives back ``pi``. ``friction`` (nv, 2) becomes each
    joint's ``<dynamics damping friction>``. Relative mesh paths are made absolute."""
    from lxml import etree

    if robot.urdf_path is None:
        raise ParameterError(f"robot {robot.name!r} has no URDF to write identified values into")
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (10 * robot.nb,):
        raise ParameterError(f"pi must have 10 × {robot.nb} entries, got shape {pi.shape}")
    tree = etree.parse(str(robot.urdf_path))
    root = tree.getroot()
    links = {el.get("name"): el for el in root.findall("link")}
    m = robot.model
    merged = set()
    for f in m.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint > 0:
            merged.add(f.name)
    for j, body in enumerate(robot.body_names):
        for name in merged:
            if robot.body_index(name) == j and name != body and name in links:
                old = links[name].find("inertial")
                if old is not None:
                    links[name].remove(old)
        el = links.get(body)
        if el is None:
            raise ParameterError(f"the URDF has no link {body!r} for body {j}")
        old = el.find("inertial")
        if old is not None:
            el.remove(old)
        inertia = pin.Inertia.FromDynamicParameters(pi[10 * j : 10 * j + 10])
        # the body's frame is its joint's; the child link's frame is the same in a URDF
        c, Ic = inertia.lever, inertia.inertia
        new = etree.SubElement(el, "inertial")
        etree.SubElement(new, "origin", xyz=" ".join(f"{v:.12g}" for v in c), rpy="0 0 0")
        etree.SubElement(new, "mass", value=f"{inertia.mass:.12g}")
        etree.SubElement(
            new, "inertia",
            ixx=f"{Ic[0, 0]:.12g}", ixy=f"{Ic[0, 1]:.12g}", ixz=f"{Ic[0, 2]:.12g}",
            iyy=f"{Ic[1, 1]:.12g}", iyz=f"{Ic[1, 2]:.12g}", izz=f"{Ic[2, 2]:.12g}",
        )  # fmt: skip
    if friction is not None:
        fr = np.asarray(friction, dtype=float).reshape(robot.nv, 2)
        joints = {el.get("name"): el for el in root.findall("joint")}  # not a transmission's
        for i, jn in enumerate(robot.joint_names):
            el = joints[jn]
            dyn = el.find("dynamics")
            if dyn is None:
                dyn = etree.SubElement(el, "dynamics")
            dyn.set("damping", f"{fr[i, 0]:.10g}")
            dyn.set("friction", f"{fr[i, 1]:.10g}")
    base = Path(robot.urdf_path).parent
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        if fn and "://" not in fn and not Path(fn).is_absolute():
            mesh.set("filename", str((base / fn).resolve()))
    path = Path(path)
    tree.write(str(path), xml_declaration=True, encoding="utf-8", pretty_print=True)
    return path


class _Tracker:
    """The arm's own joint controller in a simulated log: inverse dynamics of the plant's model
    with its friction, plus a PD in torque units (gains per joint from its effort limit)."""

    def __init__(self, plant: Robot, viscous, coulomb, dt: float) -> None:
        self.robot, self.dt = plant, dt
        self.model, self.data = plant.model, plant.model.createData()
        self.fv, self.fc = np.asarray(viscous, float), np.asarray(coulomb, float)
        self.kp = 0.5 * plant.effort_limit  # N·m per rad
        self.kd = 0.05 * plant.effort_limit  # N·m per rad/s

    def step(self, t, q, dq, q_d, dq_d, ddq_d):
        e = pin.difference(self.model, q, q_d)
        tau = pin.rnea(self.model, self.data, q, dq, ddq_d)
        return tau + self.fv * dq_d + self.fc * np.sign(dq_d) + self.kp * e + self.kd * (dq_d - dq)


def simulated_log(
    plant: Robot,
    reference,
    *,
    T: float = 30.0,
    rate: float = 500.0,
    viscous: object = 0.0,
    coulomb: object = 0.0,
    noise_q: float = 1e-3,
    noise_dq: float = 1e-2,
    seed: int = 0,
    engine: str = "pinocchio",
):
    """A joint log of ``plant`` following ``reference`` (an excitation's trajectory) for ``T``
    seconds at ``rate`` Hz, as an arm's controller would record it: the plant's joint friction
    ``viscous`` [N·m·s] and ``coulomb`` [N·m] (per joint or one number), white noise of
    ``noise_q`` [rad] and ``noise_dq`` [rad/s] on the logged q and q̇ (the torque is the one the
    drives applied). The arm's own tracking controller knows its plant (inverse dynamics with
    friction, and a stiff PD), so the log follows the trajectory; what the plant is, the
    identification does not see. Returns (log, result): a :class:`~pinadapt.identify.logs.JointLog` and
    the noise-free :class:`~pinadapt.results.Result`."""
    from pinadapt.identify.logs import JointLog, joint_angles
    from pinadapt.sim.scenarios import Scenario
    from pinadapt.sim.simulation import simulate

    nv = plant.nv
    fv = np.broadcast_to(np.asarray(viscous, float), (nv,)).copy()
    fc = np.broadcast_to(np.asarray(coulomb, float), (nv,)).copy()
    ctrl = _Tracker(plant, fv, fc, 1.0 / rate)
    scenario = Scenario(friction_viscous=fv, friction_coulomb=fc, name="log")
    res = simulate(ctrl, reference, plant=plant, scenario=scenario, T=T, engine=engine,
                   record_signals=False, label=f"log of {plant.name}")  # fmt: skip
    if res.status != "ok":
        raise LogError(f"the simulated log of {plant.name!r} failed: {res.message}")
    rng = np.random.default_rng(seed)
    q = joint_angles(res.q, res.names["joint_nq"])
    log = JointLog(
        res.t.copy(),
        q + noise_q * rng.standard_normal(q.shape),
        res.dq + noise_dq * rng.standard_normal(res.dq.shape),
        res.tau_joint.copy(),
        plant.joint_names,
        f"simulated log of {plant.name}",
    )
    return log, res
