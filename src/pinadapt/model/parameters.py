"""Which inertial parameters are unknown, and every regressor form the paper's laws need.

A :class:`~pinadapt.Parameters` object splits the robot's parameters into the unknown Θ (size p) and a
known remainder, and evaluates, for any state, a regressor W (nv × p) and the known torque w0
(nv,) so that ``W @ Θ + w0`` equals one of:

===============  ==========================================  ===================
method           W Θ + w0 =                                  paper
===============  ==========================================  ===================
``passive``      D v̇ + C(q, q̇) v + G                        (9), (37), (55)
``nonpassive``   −½ Ḋ s + D v̇ + C(q, q̇) q̇ + G              (8), (69), (82)
``plain``        D q̈ + C q̇ + G                              Property 9
``energy``       ½ q̇ᵀ D q̇ + potential energy (a row)         Property 11, (41)
``momentum``     D q̇  and  −Ḋ q̇ + C q̇ + G, whose sum        (20)–(22)
                 ``d/dt(Yp) + Z`` is the plain regressor
===============  ==========================================  ===================

(plus friction, Property 4, when asked for). All come from Pinocchio's
``computeJointTorqueRegressor`` (Y(q, x, a) π = D a + C(q, x) x + G), its energy regressors,
and the joint Jacobians with their time variation; every identity is exact (no finite
differences) and is tested in ``tests/test_parameters.py``.

How each form is computed (Y is the joint-torque regressor, π the stacked body parameters):

- passive: C(q, x) y is the polarisation of the quadratic form Q(x) = C(q, x) x, so with Y₀ the
  regressor of a copy of the model without gravity
  ``W = Y(q, (q̇+v)/2, v̇) − Y₀(q, (q̇−v)/2, 0)``: Q((q̇+v)/2) − Q((q̇−v)/2) = C(q, q̇) v, and
  G + D v̇ come from the first call alone. Two regressor calls and one subtraction.
- Ḋ x: D = Σ_j J_jᵀ I_j J_j with J_j the body Jacobian in the joint frame, so
  Ḋ x = Σ_j J̇_jᵀ (I_j J_j x) + J_jᵀ (I_j J̇_j x); each term is linear in π_j through
  ``bodyRegressor``. Only the bodies with unknown columns are evaluated; the known part comes
  from ``computeCoriolisMatrix`` (Ḋ = C + Cᵀ).
- nonpassive: ``Y(q, q̇, v̇) − ½ Ḋs-regressor``. When the unknowns are whole bodies (a model of
  the known part exists) no regressor of the whole robot is needed: the known part is that
  model's RNEA − ½ (C + Cᵀ) s, and an unknown body's columns of Y are J_jᵀ Φ_j with Φ_j its
  wrench regressor (``jointBodyRegressor``) from the same RNEA pass.
- D(q; Θ): the nominal CRBA plus Σ_j J_jᵀ M(π̂_j − π_j) J_j over the unknown bodies, M the
  spatial inertia matrix, linear in the ten parameters.
- momentum: D q̇ from the regressor of a zero-gravity copy of the model; Z = Y(q, q̇, 0) − Ḋ q̇.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin
import scipy.linalg

from pinadapt.errors import ParameterError, UnknownNameError, known_names_message
from pinadapt.model.loading import load_robot
from pinadapt.model.robot import PARAMETER_COLUMNS, Robot
from pinadapt.validation import as_vector

__all__ = ["FRICTION_KINDS", "Parameters"]

#: from this many joints on, the passive form with whole bodies unknown is computed body by body
#: (RNEA of the known part + each unknown body's wrench regressor, O(n)) instead of from two
#: regressors of the whole robot (O(n²)); both agree to rounding (tests/test_parameters.py)
PASSIVE_BY_BODIES_NV = 9

#: Friction columns per joint (Property 4): viscous f_v q̇ and Coulomb f_c sgn(q̇).
FRICTION_KINDS = ("viscous", "coulomb")

_Pair = tuple[np.ndarray, np.ndarray]


class Parameters:
    """The unknown parameters Θ of a robot and the regressors that multiply them.

    Parameters
    ----------
    robot
        A :class:`~pinadapt.model.robot.Robot` (or anything :func:`load_robot` accepts). Its inertial
        parameters are the *nominal* ones: everything not unknown is taken from it as known.
    unknown
        Which parameters are unknown:

        - ``None``: the robot's default (the paper's θ1..θ3 on the reference arm, else all ten
          columns of the end body, where a payload goes);
        - a link name: all ten of Pinocchio's columns of that body;
        - a list of link names;
        - a mapping ``{link: columns}``, columns from :data:`~pinadapt.model.robot.PARAMETER_COLUMNS` or ``"all"``,
          e.g. ``{"link2": ["m", "I_yy", "mc_x"]}`` for the paper's (θ1, θ2, θ3);
        - ``"base"``: every body, reduced to base (identifiable) parameters;
        - ``()`` / ``{}``: no inertial unknowns (e.g. friction only).
    friction
        ``False``, ``True`` (viscous and Coulomb on every joint), or a subset of
        :data:`~pinadapt.model.parameters.FRICTION_KINDS`. Friction columns come after the inertial ones.
    base_seed
        Seed of the random states used to find base parameters.

    Attributes
    ----------
    p : int
        Number of unknowns.
    names : tuple of str
        A name per unknown, ``"link.column"`` or ``"joint.f_v"`` / ``"joint.f_c"``.
    """

    def __init__(
        self,
        robot: Robot | str,
        unknown: object = None,
        *,
        friction: bool | Sequence[str] = False,
        base_seed: int = 0,
    ) -> None:
        robot = load_robot(robot)
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self._model_ng = self.model.copy()
        self._model_ng.gravity = pin.Motion.Zero()
        self._data_ng = self._model_ng.createData()
        self.nv = robot.nv
        self.nq = robot.nq
        self.pi_nominal = robot.inertial_parameters()
        nfull = self.pi_nominal.size

        if unknown is None:
            ends = robot.end_bodies  # every chain's end body: one on a serial arm
            unknown = robot.default_unknowns or (ends[0] if len(ends) == 1 else list(ends))
        self.spec = unknown
        if isinstance(unknown, str) and unknown == "base":
            self.kind = "base"
            cols, T, names = self._base_parameters(base_seed)
            pi0 = np.zeros(nfull)
        else:
            self.kind = "selection"
            cols, names = self._selection(unknown)
            T = np.zeros((cols.size, nfull))
            T[np.arange(cols.size), cols] = 1.0
            pi0 = self.pi_nominal.copy()
            pi0[cols] = 0.0
        self.cols = cols
        self.T = T
        self.pi0 = pi0
        self.n_inertial = cols.size

        self.friction = _friction_kinds(friction)
        fnames = [
            f"{j}.{'f_v' if k == 'viscous' else 'f_c'}"
            for k in self.friction
            for j in robot.joint_names
        ]
        self.names = tuple(names) + tuple(fnames)
        self.p = len(self.names)

        # Bodies (1-based joint ids) whose columns are unknown: the Ḋ regressor needs only them.
        self._bodies = np.unique(cols // 10) + 1 if cols.size else np.zeros(0, dtype=int)
        block_of = {int(b): k for k, b in enumerate(self._bodies)}
        self._cols_in_blocks = np.array(
            [10 * block_of[int(c // 10) + 1] + c % 10 for c in cols], dtype=int
        )
        block_full = (
            np.concatenate([np.arange(10 * (b - 1), 10 * b) for b in self._bodies])
            if (self._bodies.size)
            else np.zeros(0, dtype=int)
        )
        self._block_full = block_full
        outside = np.ones(nfull, dtype=bool)
        outside[block_full] = False
        # Ḋ(π0) x = Ḋ(π_nom) x − R_blocks (π_nom − π0)_blocks, or R_blocks π0_blocks when π0
        # vanishes outside the blocks (then no Coriolis call is needed).
        self._pi0_outside = bool(np.any(pi0[outside] != 0.0))
        self._dpi_blocks = (self.pi_nominal - pi0)[block_full]
        self._pi0_blocks = pi0[block_full]
        self._has_pi0 = bool(np.any(pi0 != 0.0))
        # Φ(a) = bodyRegressor(0, a) is linear in a: Φ(a).ravel() = E60 @ a (one small matvec)
        zero = pin.Motion.Zero()
        E60 = np.stack(
            [pin.bodyRegressor(zero, pin.Motion(np.eye(6)[k])) for k in range(6)], axis=-1
        ).reshape(60, 6)
        # [J; J̇] x = [u; w]  ↦  [Φ(w); Φ(u)], so that Ḋ-block = [J; J̇]ᵀ [Φ(J̇x); Φ(Jx)]
        self._E_swap = np.zeros((120, 12))
        self._E_swap[:60, 6:] = E60
        self._E_swap[60:, :6] = E60
        self._E_nhalf = -0.5 * self._E_swap  # for the −½ Ḋ s of the non-passive form
        self._E_M = _spatial_inertia_map()
        # the drives' rotor inertia (model.armature, see load_robot): a known term A q̈ of every
        # form. Pinocchio's RNEA, CRBA and kinetic energy include it, its regressors do not:
        # the regressor kernels add it to w0, the known-part RNEA ones have it already
        arm = np.asarray(self.model.armature, dtype=float)
        self._armature = arm.copy() if np.any(arm != 0.0) else None
        self._body_ids = [int(b) for b in self._bodies]
        self._JJ = np.empty((12, self.nv))
        self._blocks_identity = np.array_equal(
            self._cols_in_blocks, np.arange(10 * self._bodies.size)
        )
        # When every body's known part is either its nominal inertia or nothing (whole bodies
        # unknown), a copy of the model with those bodies emptied gives Ḋ(π0) = C + Cᵀ directly.
        self._model_known = None
        if self._pi0_outside:
            blocks_ok = all(
                np.array_equal(pi0[10 * b : 10 * b + 10], self.pi_nominal[10 * b : 10 * b + 10])
                or not np.any(pi0[10 * b : 10 * b + 10])
                for b in range(robot.nb)
            )
            if blocks_ok:
                mk = self.model.copy()
                for b in range(robot.nb):
                    if not np.any(pi0[10 * b : 10 * b + 10]):
                        mk.inertias[b + 1] = pin.Inertia.Zero()
                self._model_known, self._data_known = mk, mk.createData()
                mkn = mk.copy()
                mkn.gravity = pin.Motion.Zero()
                self._model_known_ng, self._data_known_ng = mkn, mkn.createData()
        # the passive form by bodies costs O(n) but has a larger constant than the two
        # whole-robot regressor calls (O(n²)); benchmarks/bench_chain.py finds the cross-over
        self._passive_bodies = self._model_known is not None and self.nv >= PASSIVE_BY_BODIES_NV
        # hot-path helpers: a contiguous column range selects by a view, buffers avoid allocations
        contiguous = cols.size > 0 and np.array_equal(cols, np.arange(cols[0], cols[0] + cols.size))
        self._slice = slice(int(cols[0]), int(cols[0]) + cols.size) if contiguous else None
        self._xbuf = np.empty((2, self.nv))
        self._x0, self._x1 = self._xbuf[0], self._xbuf[1]
        self._zero_nv = np.zeros(self.nv)
        self._neg_half = np.full(self.nv, -0.5)

    # ------------------------------------------------------------------ construction
    def _selection(self, unknown: object) -> tuple[np.ndarray, list[str]]:
        robot = self.robot
        if isinstance(unknown, str):
            spec: list[tuple[str, object]] = [(unknown, "all")]
        elif isinstance(unknown, Mapping):
            spec = list(unknown.items())
        elif isinstance(unknown, Iterable):
            spec = [(b, "all") for b in unknown]
        else:
            raise ParameterError(
                "unknown must be None, 'base', a link name, a list of link names or a mapping "
                f"{{link: columns}}, got {unknown!r}"
            )
        cols: list[int] = []
        names: list[str] = []
        for body, which in spec:
            if not isinstance(body, str):
                raise ParameterError(f"body names must be strings, got {body!r}")
            b = robot.body_index(body)
            if isinstance(which, str) and which == "all":
                columns: Sequence[str] = PARAMETER_COLUMNS
            elif isinstance(which, str):
                columns = [which]
            else:
                columns = list(which)  # type: ignore[call-overload]
            for c in columns:
                if c not in PARAMETER_COLUMNS:
                    raise UnknownNameError(
                        known_names_message("parameter column", c, PARAMETER_COLUMNS)
                    )
                k = 10 * b + PARAMETER_COLUMNS.index(c)
                if k in cols:
                    raise ParameterError(
                        f"parameter {robot.body_names[b]}.{c} is chosen twice (link {body!r})"
                    )
                cols.append(k)
                names.append(f"{robot.body_names[b]}.{c}")
        return np.array(cols, dtype=int), names

    def _base_parameters(self, seed: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Base parameters by QR with column pivoting of stacked random regressors."""
        robot, m, d = self.robot, self.model, self.data
        rng = np.random.default_rng(seed)
        nfull = 10 * robot.nb
        nsamples = int(np.ceil(3 * nfull / robot.nv)) + 10
        rows = []
        for _ in range(nsamples):
            q = robot.random_configuration(rng)
            rows.append(
                pin.computeJointTorqueRegressor(
                    m, d, q, rng.standard_normal(robot.nv), rng.standard_normal(robot.nv)
                )
            )
        Y = np.vstack(rows)
        # Columns that vanish (up to rounding) carry no parameter; scaling them to unit norm
        # would turn rounding noise into a spurious direction, so they are dropped first.
        norms = np.linalg.norm(Y, axis=0)
        live = np.flatnonzero(norms > 1e-9 * norms.max())
        _, R, piv = scipy.linalg.qr(Y[:, live] / norms[live], mode="economic", pivoting=True)
        diag = np.abs(np.diag(R))
        rank = int(np.sum(diag > 1e-9 * diag[0]))
        ind = np.sort(live[piv[:rank]])
        dep = np.setdiff1d(np.arange(nfull), ind)
        beta, *_ = np.linalg.lstsq(Y[:, ind], Y[:, dep], rcond=None)
        beta[np.abs(beta) < 1e-10] = 0.0
        resid = np.abs(Y[:, dep] - Y[:, ind] @ beta).max() if dep.size else 0.0
        if resid > 1e-8 * max(1.0, np.abs(Y).max()):
            raise ParameterError(f"base-parameter reduction failed (residual {resid:.3g})")
        T = np.zeros((rank, nfull))
        T[np.arange(rank), ind] = 1.0
        T[:, dep] = beta
        names = []
        for r, k in enumerate(ind):
            name = f"{robot.body_names[k // 10]}.{PARAMETER_COLUMNS[k % 10]}"
            if np.any(beta[r] != 0.0):
                name += "+"  # a combination with dependent columns (see Parameters.T)
            names.append(name)
        return ind, T, names

    # ------------------------------------------------------------------ parameter values
    def theta(self, robot: Robot | None = None) -> np.ndarray:
        """True Θ of ``robot`` (default: the nominal robot) in these coordinates.

        ``robot`` must have the same structure, e.g. the nominal robot with a payload attached.
        Friction values come from the URDF ``<dynamics damping friction>`` (model.damping,
        model.friction).
        """
        robot = self.robot if robot is None else robot
        if robot.joint_names != self.robot.joint_names:
            raise ParameterError(
                f"robot {robot.name!r} has joints {robot.joint_names}, these parameters were "
                f"made for {self.robot.joint_names}"
            )
        theta = self.T @ robot.inertial_parameters()
        extra = []
        for k in self.friction:
            extra.append(
                np.array(robot.model.damping if k == "viscous" else robot.model.friction, float)
            )
        return np.concatenate([theta, *extra]) if extra else theta

    def inertial_from_theta(self, theta: object) -> np.ndarray:
        """The full π (10·nb) that the known part and ``theta`` make (selections only)."""
        theta = as_vector(theta, self.p, "theta")
        if self.kind != "selection":
            raise ParameterError(
                "inertial_from_theta needs a column selection, not base parameters"
            )
        pi = self.pi0.copy()
        pi[self.cols] = theta[: self.n_inertial]
        return pi

    # ------------------------------------------------------------------ checked public forms
    def _check(self, q: object, *vs: tuple[object, str]) -> tuple[np.ndarray, ...]:
        out = [as_vector(q, self.nq, "q")]
        out += [as_vector(v, self.nv, name) for v, name in vs]
        return tuple(out)

    def passive(
        self, q: object, dq: object, v: object, dv: object
    ) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0) with W Θ + w0 = D(q) v̇ + C(q, q̇) v + G(q) [+ F(q̇)], eq. (9)/(37)."""
        return self._passive(*self._check(q, (dq, "dq"), (v, "v"), (dv, "dv")))

    def nonpassive(
        self, q: object, dq: object, s: object, dv: object
    ) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0) with W Θ + w0 = −½ Ḋ s + D v̇ + C(q, q̇) q̇ + G [+ F(q̇)], eq. (8)/(69)."""
        return self._nonpassive(*self._check(q, (dq, "dq"), (s, "s"), (dv, "dv")))

    def plain(self, q: object, dq: object, ddq: object) -> tuple[np.ndarray, np.ndarray]:
        """(Y, y0) with Y Θ + y0 = D q̈ + C q̇ + G [+ F(q̇)], Property 9."""
        return self._plain(*self._check(q, (dq, "dq"), (ddq, "ddq")))

    def energy(self, q: object, dq: object) -> tuple[np.ndarray, float]:
        """(w_H, w_H0), a row and a scalar with w_H Θ + w_H0 = ½ q̇ᵀ D q̇ + potential energy.

        Property 11. Friction columns are zero here: their power q̇ᵀ F(q̇) is in
        :meth:`power_loss`. With base parameters the energy is exact up to a constant (the
        potential energy of a body that no joint can lift is not identifiable); differences of
        energy, and so every filtered prediction error, are exact.
        """
        return self._energy(*self._check(q, (dq, "dq")))

    def power_loss(self, dq: object) -> np.ndarray:
        """Row r with r Θ = q̇ᵀ F(q̇), the power that friction takes (zero without friction)."""
        return self._power_loss(as_vector(dq, self.nv, "dq"))

    def momentum(
        self, q: object, dq: object
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Yp, yp0, Z, z0) with Yp Θ + yp0 = D q̇ and Z Θ + z0 = −Ḋ q̇ + C q̇ + G [+ F(q̇)].

        d/dt(Yp) + Z is the plain regressor, so the filtered regressor of (20) needs no q̈:
        W_f = λ (Yp − f(Yp)) + f(Z) with f = λ/(p+λ) started at f(Yp)(0) = Yp(0).
        """
        return self._momentum(*self._check(q, (dq, "dq")))

    def inertia_times(self, q: object, x: object) -> _Pair:
        """(Yd, yd0) with Yd Θ + yd0 = D(q) x."""
        q, x = self._check(q, (x, "x"))
        return self._inertia_times(q, x)

    def inertia_matrix(self, q: object, theta: object) -> np.ndarray:
        """D(q; Θ): the inertia matrix the parameters Θ (with the known part) give, for any Θ
        (linear in it; a non-physical Θ gives the D its regressors would)."""
        q = as_vector(q, self.nq, "q")
        D = self._inertia_matrix(q, as_vector(theta, self.p, "theta"))
        return 0.5 * (D + D.T)

    def ddot(self, q: object, dq: object, x: object) -> tuple[np.ndarray, np.ndarray]:
        """(R, r0) with R Θ + r0 = Ḋ(q, q̇) x, the regressor of the inertia's time derivative."""
        q, dq, x = self._check(q, (dq, "dq"), (x, "x"))
        return self._ddot(q, dq, x)

    # ------------------------------------------------------------------ unchecked kernels
    def _columns(
        self, Y: np.ndarray, dq: np.ndarray | None, accel: np.ndarray | None, extra=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0) of a form from the whole robot's regressor ``Y`` of that form: the unknown
        columns (plus ``extra``, the unknown blocks' part of a term Y lacks), the friction
        columns at ``dq``, and w0 = Y π0 + A ``accel`` — the one place the drives' rotor inertia
        A (``model.armature``, which Pinocchio's regressors leave out) enters a torque form.
        ``Y`` is a fresh array from Pinocchio: a slice of it is safe to hand out."""
        W = Y[:, self._slice] if self._slice is not None else Y[:, self.cols]
        if extra is not None:
            W = W + extra
        w0 = Y.dot(self.pi0) if self._has_pi0 else np.zeros(self.nv)
        if self._armature is not None and accel is not None:
            w0 += self._armature * accel
        if self.friction:
            W = np.hstack([W, *self._friction_blocks(dq)])
        return W, w0

    def _friction_blocks(self, dq: np.ndarray | None) -> list[np.ndarray]:
        blocks = []
        for k in self.friction:
            if dq is None:
                blocks.append(np.zeros((self.nv, self.nv)))
            else:
                blocks.append(np.diag(dq if k == "viscous" else np.sign(dq)))
        return blocks

    def _passive(self, q, dq, v, dv):
        # W = Y(q, (q̇+v)/2, v̇) − Y₀(q, (q̇−v)/2, 0), Y₀ without gravity: the quadratic terms
        # give Q((q̇+v)/2) − Q((q̇−v)/2) = C(q, q̇) v, gravity and D v̇ come from the first call
        x0, x1 = self._x0, self._x1
        np.add(dq, v, out=x0)
        np.subtract(dq, v, out=x1)
        self._xbuf *= 0.5
        if self._passive_bodies:
            return self._passive_by_bodies(q, dq, x0, x1, dv)
        Y = pin.computeJointTorqueRegressor(self.model, self.data, q, x0, dv)
        Y -= pin.computeJointTorqueRegressor(self._model_ng, self._data_ng, q, x1, self._zero_nv)
        return self._columns(Y, dq, dv)

    def _passive_by_bodies(self, q, dq, x0, x1, dv):
        """The passive form when a model of the known part exists (whole bodies unknown), in
        O(n) per unknown body: w0 = rnea_known(q, x0, v̇) − rnea_known,no g(q, x1, 0) and, per
        unknown body j, W_j = J_jᵀ (Φ_j(x0, v̇) − Φ_j,no g(x1, 0)) with Φ_j its wrench regressor
        from the same RNEA passes and J_j its Jacobian in the joint frame — no regressor of the
        whole robot (whose size and cost grow with n²)."""
        mk, dk = self._model_known, self._data_known
        mn, dn = self._model_known_ng, self._data_known_ng
        w0 = pin.rnea(mk, dk, q, x0, dv)
        w0 -= pin.rnea(mn, dn, q, x1, self._zero_nv)
        phis = [
            pin.jointBodyRegressor(mk, dk, j) - pin.jointBodyRegressor(mn, dn, j)
            for j in self._body_ids
        ]
        pin.computeJointJacobians(mk, dk, q)
        blocks = [
            pin.getJointJacobian(mk, dk, j, pin.LOCAL).T.dot(phi)
            for j, phi in zip(self._body_ids, phis, strict=True)
        ]
        return self._known_and(_joined(blocks, self.nv), dq, w0)

    def _plain(self, q, dq, ddq):
        return self._columns(
            pin.computeJointTorqueRegressor(self.model, self.data, q, dq, ddq), dq, ddq
        )

    def _known_and(self, B: np.ndarray, dq, w0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0) of a form computed by bodies: the unknown columns of the blocks ``B``, the
        friction columns at ``dq``; w0 from the known part's model (which carries the armature)."""
        W = self._unknown_of(B)
        if self.friction:
            W = np.hstack([W, *self._friction_blocks(dq)])
        return W, w0

    def _blocks(self, m, d, x: np.ndarray, E: np.ndarray) -> np.ndarray:
        """c·Ḋ(q, q̇) x regressor restricted to the bodies with unknown columns (nv × 10·nb_u),
        from the Jacobians and their time variation already in ``d`` (c = 1 for ``_E_swap``,
        −½ for ``_E_nhalf``).

        Per body j: J̇_jᵀ Φ(J_j x) + J_jᵀ Φ(J̇_j x), Jacobians in the joint frame.
        """
        JJ = self._JJ
        blocks = []
        for j in self._body_ids:
            JJ[:6] = pin.getJointJacobian(m, d, j, pin.LOCAL)
            JJ[6:] = pin.getJointJacobianTimeVariation(m, d, j, pin.LOCAL)
            blocks.append(JJ.T.dot(E.dot(JJ.dot(x)).reshape(12, 10)))
        return _joined(blocks, self.nv)

    def _ddot_pass(self, q, dq, x, E) -> tuple[np.ndarray, np.ndarray | None]:
        """One forward pass: the blocks c·R(x) of the unknown bodies (c = 1 for ``_E_swap``,
        −½ for ``_E_nhalf``) and, when the known part needs it, the Coriolis matrix of the known
        part (Ḋ = C + Cᵀ), whose pass leaves the Jacobians and their time variation in its data.
        """
        m, d = self.model, self.data
        if not self._pi0_outside:
            pin.computeJointJacobiansTimeVariation(m, d, q, dq)
            return self._blocks(m, d, x, E), None
        if self._model_known is not None:
            m, d = self._model_known, self._data_known
        C = pin.computeCoriolisMatrix(m, d, q, dq)
        return self._blocks(m, d, x, E), C

    def _ddot_known(self, B, C, cx) -> np.ndarray:
        """c·Ḋ(π0) x, the known part of Ḋ x, from the outputs of :meth:`_ddot_pass` on x and
        ``cx`` = c·x."""
        if C is None:
            return B.dot(self._pi0_blocks)  # π0 only inside the blocks (or zero)
        known = C.dot(cx)
        known += cx.dot(C)  # (C + Cᵀ) c x
        if self._model_known is None:
            known -= B.dot(self._dpi_blocks)  # C is the full model's: remove the blocks' part
        return known

    def _unknown_of(self, blocks: np.ndarray) -> np.ndarray:
        return blocks if self._blocks_identity else blocks[:, self._cols_in_blocks]

    def _ddot(self, q, dq, x):
        B, C = self._ddot_pass(q, dq, x, self._E_swap)
        R = self._unknown_of(B)
        if self.friction:
            R = np.hstack([R, *self._friction_blocks(None)])
        r0 = self._ddot_known(B, C, x) if self._has_pi0 else np.zeros(self.nv)
        return R, r0

    def _nonpassive(self, q, dq, s, dv):
        # W = Y(q, q̇, v̇) − ½ R(s) with R the Ḋ s regressor; w0 = Y π0 − ½ Ḋ(π0) s
        if self._model_known is not None:
            return self._nonpassive_by_bodies(q, dq, s, dv)
        B, C = self._ddot_pass(q, dq, s, self._E_nhalf)  # B = −½ R
        Y = pin.computeJointTorqueRegressor(self.model, self.data, q, dq, dv)
        W, w0 = self._columns(Y, dq, dv, extra=self._unknown_of(B))
        if self._has_pi0:
            w0 += self._ddot_known(B, C, self._neg_half * s)
        return W, w0

    def _nonpassive_by_bodies(self, q, dq, s, dv):
        """The non-passive form when a model of the known part exists (whole bodies unknown).

        w0 = rnea_known(q, q̇, v̇) − ½ (C + Cᵀ) s from that model; per unknown body j, its
        columns of the torque regressor are J_jᵀ Φ_j with Φ_j = ``jointBodyRegressor`` (the body's
        wrench regressor, from the same RNEA pass: the kinematics do not depend on the inertias),
        so W_j = J_jᵀ (Φ_j − ½ Φ(J̇_j s)) − ½ J̇_jᵀ Φ(J_j s): one product per body, no
        regressor of the whole robot.
        """
        mk, dk, JJ, E = self._model_known, self._data_known, self._JJ, self._E_nhalf
        C = pin.computeCoriolisMatrix(mk, dk, q, dq)  # leaves J, J̇ of every joint in dk
        w0 = pin.rnea(mk, dk, q, dq, dv)  # the same q, q̇: the kinematics stay; Φ_j reads it
        blocks = []
        for j in self._body_ids:
            JJ[:6] = pin.getJointJacobian(mk, dk, j, pin.LOCAL)
            JJ[6:] = pin.getJointJacobianTimeVariation(mk, dk, j, pin.LOCAL)
            M = E.dot(JJ.dot(s)).reshape(12, 10)
            M[:6] += pin.jointBodyRegressor(mk, dk, j)
            blocks.append(JJ.T.dot(M))
        hs = self._neg_half * s
        w0 += C.dot(hs)  # −½ (C + Cᵀ) s
        w0 += hs.dot(C)
        return self._known_and(_joined(blocks, self.nv), dq, w0)

    def _momentum(self, q, dq):
        Yp, yp0 = self._inertia_times(q, dq)
        B, C = self._ddot_pass(q, dq, dq, self._E_swap)
        Yz = pin.computeJointTorqueRegressor(self.model, self.data, q, dq, self._zero_nv)
        Z, z0 = self._columns(Yz, dq, None)
        Z[:, : self.n_inertial] -= self._unknown_of(B)
        if self._has_pi0:
            z0 -= self._ddot_known(B, C, dq)
        return Yp, yp0, Z, z0

    def _inertia_times(self, q, x):
        Y = pin.computeJointTorqueRegressor(self._model_ng, self._data_ng, q, self._zero_nv, x)
        return self._columns(Y, None, x)

    def _inertia_matrix(self, q, theta):
        # D(q; Θ) is linear in the parameters: the nominal CRBA plus, per unknown body j,
        # J_jᵀ M(π̂_j − π_j) J_j with M the 6×6 spatial inertia (linear in the ten parameters,
        # so any Θ, physical or not, is exact). With base parameters π0 vanishes: no CRBA.
        m, d = self.model, self.data
        pi = self.pi0.copy()
        pi[self.cols] = theta[: self.n_inertial]
        dpi = pi[self._block_full]
        if self.kind == "base":
            D = np.zeros((self.nv, self.nv))
            if self._armature is not None:
                D += np.diag(self._armature)
        else:
            D = pin.crba(m, d, q)  # with the armature, as every form
            dpi -= self.pi_nominal[self._block_full]
        pin.computeJointJacobians(m, d, q)
        for k, j in enumerate(self._body_ids):
            J = pin.getJointJacobian(m, d, j, pin.LOCAL)
            M = self._E_M.dot(dpi[10 * k : 10 * k + 10]).reshape(6, 6)
            D += J.T.dot(M.dot(J))
        return D

    def _energy_row(self, q, dq, out: np.ndarray) -> None:
        """[w_H, w_H0] of :meth:`energy` written into ``out`` (size p + 1)."""
        row, w0 = self._energy_parts(q, dq)
        k = self.n_inertial
        out[:k] = row[self._slice] if self._slice is not None else row[self.cols]
        out[k:-1] = 0.0  # friction columns: their power is in power_loss
        out[-1] = w0

    def _energy(self, q, dq):
        row, w0 = self._energy_parts(q, dq)
        w = row[self._slice] if self._slice is not None else row[self.cols]
        if self.friction:  # friction columns: their power is in power_loss
            w = np.concatenate([w, np.zeros(self.p - self.n_inertial)])
        return w, w0

    def _energy_parts(self, q, dq) -> tuple[np.ndarray, float]:
        """(the full energy regressor row, the known part's energy): the one place the drives'
        rotor energy ½ q̇ᵀ A q̇ enters (the energy regressors leave it out)."""
        m, d = self.model, self.data
        row = pin.computeKineticEnergyRegressor(m, d, q, dq)
        row += pin.computePotentialEnergyRegressor(m, d, q)
        w0 = float(row.dot(self.pi0))
        if self._armature is not None:
            w0 += 0.5 * float(self._armature.dot(dq * dq))
        return row, w0

    def _power_loss(self, dq):
        r = np.zeros(self.p)
        k0 = self.n_inertial
        for i, k in enumerate(self.friction):
            r[k0 + i * self.nv : k0 + (i + 1) * self.nv] = dq * dq if k == "viscous" else np.abs(dq)
        return r

    def __repr__(self) -> str:
        return f"Parameters({self.robot.name!r}, p={self.p}, kind={self.kind!r})"


def _joined(blocks: list[np.ndarray], nv: int) -> np.ndarray:
    """The per-body blocks side by side (one body's block as it is; none: nv × 0)."""
    if len(blocks) == 1:
        return blocks[0]
    return np.concatenate(blocks, axis=1) if blocks else np.zeros((nv, 0))


def _spatial_inertia_map() -> np.ndarray:
    """E (36 × 10) with (E π).reshape(6, 6) the spatial inertia matrix of the parameters π =
    (m, mc, I at the frame origin) in Pinocchio's order, [[m I₃, −[mc]×], [[mc]×, I_o]]."""
    E = np.zeros((6, 6, 10))
    E[[0, 1, 2], [0, 1, 2], 0] = 1.0  # m I₃
    for k, (i, j) in enumerate(((2, 1), (0, 2), (1, 0))):  # [h]× for h = mc_x, mc_y, mc_z
        E[3 + i, j, 1 + k] = 1.0
        E[3 + j, i, 1 + k] = -1.0
        E[i, 3 + j, 1 + k] = -1.0  # −[h]× in the upper right block
        E[j, 3 + i, 1 + k] = 1.0
    for k, (i, j) in enumerate(((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))):
        E[3 + i, 3 + j, 4 + k] = 1.0
        E[3 + j, 3 + i, 4 + k] = 1.0
    return E.reshape(36, 10)


def _friction_kinds(friction: bool | Sequence[str]) -> tuple[str, ...]:
    if friction is True:
        return FRICTION_KINDS
    if friction is False or friction is None:
        return ()
    if isinstance(friction, str):
        friction = [friction]
    kinds = tuple(friction)
    for k in kinds:
        if k not in FRICTION_KINDS:
            raise UnknownNameError(known_names_message("friction kind", k, FRICTION_KINDS))
    return tuple(k for k in FRICTION_KINDS if k in kinds)
