"""A plain RK4 sampled-data plant for the law tests (the full simulator has its own tests)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def multisine(robot, amplitude=0.3, freqs=(0.5, 0.9, 1.3), seed=0):
    """q_d(t) = q_ref ⊕ Σ a sin(ω t + φ): smooth and persistently exciting."""
    rng = np.random.default_rng(seed)
    n = robot.nv
    a = amplitude * rng.uniform(0.5, 1.0, (len(freqs), n))
    w = np.array(freqs)[:, None] * rng.uniform(0.8, 1.2, (len(freqs), n)) * 2 * np.pi / 2
    ph = rng.uniform(0, 2 * np.pi, (len(freqs), n))
    q0 = robot.q_reference

    def ref(t):
        x = (a * np.sin(w * t + ph)).sum(0)
        dx = (a * w * np.cos(w * t + ph)).sum(0)
        ddx = (-a * w**2 * np.sin(w * t + ph)).sum(0)
        return pin.integrate(robot.model, q0, x), dx, ddx

    return ref


def step_response(r=(1.0, 1.5), xi=0.707, omega=4.0):
    """The §6 reference model from rest at 0, for a constant r (closed form)."""
    r = np.asarray(r, dtype=float)
    wd = omega * np.sqrt(1 - xi**2)

    def ref(t):
        e = np.exp(-xi * omega * t)
        x = 1 - e * (np.cos(wd * t) + xi / np.sqrt(1 - xi**2) * np.sin(wd * t))
        dx = e * omega / np.sqrt(1 - xi**2) * np.sin(wd * t)
        ddx = omega**2 * (1 - x) - 2 * xi * omega * dx
        return r * x, r * dx, r * ddx

    return ref


def simulate(
    controller,
    plant,
    ref,
    q0,
    T,
    *,
    dt=None,
    substeps=4,
    switch_at=None,
    plant_after=None,
    receives=None,
    tell=False,
):
    """Run ``controller`` on ``plant`` (a Robot) from (q0, 0); returns a dict of arrays.

    The torque is held over each sample and the plant integrated by RK4 with ``substeps``.
    ``plant_after`` replaces the plant from ``switch_at`` on (a payload pickup).
    ``receives(t, tau)``: the torque the plant gets instead of the step's (a ramp, a clip);
    with ``tell`` the controller is told it (``Controller.applied``).
    """
    dt = controller.dt if dt is None else dt
    model = plant.model
    q, dq = np.array(q0, dtype=float), np.zeros(plant.nv)
    n = round(T / dt)
    out = {k: [] for k in ("t", "q", "dq", "q_d", "e", "tau", "theta_hat", "V")}
    for k in range(n):
        t = k * dt
        P = plant_after if (switch_at is not None and t >= switch_at) else plant
        q_d, dq_d, ddq_d = ref(t)
        tau = controller.step(t, q, dq, q_d, dq_d, ddq_d)
        if receives is not None:
            tau = receives(t, tau)
            if tell:
                controller.applied(tau)
        e = P.difference(q_d, q)
        s = controller.s
        V = 0.5 * s @ P.D(q) @ s + 0.5 * e @ controller.gains.P_cc @ e  # (5)
        for key, val in (
            ("t", t),
            ("q", q),
            ("dq", dq),
            ("q_d", q_d),
            ("e", e),
            ("tau", tau),
            ("V", V),
        ):
            out[key].append(np.copy(val))
        out["theta_hat"].append(np.copy(getattr(controller, "theta_hat", np.zeros(0))))
        h = dt / substeps
        m, d = P.model, P.data

        def f(q, dq, m=m, d=d, tau=tau):
            return dq, pin.aba(m, d, q, dq, tau)

        for _ in range(substeps):
            k1 = f(q, dq)
            k2 = f(pin.integrate(model, q, 0.5 * h * k1[0]), dq + 0.5 * h * k1[1])
            k3 = f(pin.integrate(model, q, 0.5 * h * k2[0]), dq + 0.5 * h * k2[1])
            k4 = f(pin.integrate(model, q, h * k3[0]), dq + h * k3[1])
            q = pin.integrate(model, q, h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]))
            dq = dq + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if not np.all(np.isfinite(dq)):
            raise FloatingPointError(f"plant diverged at t = {t}")
    return {k: np.array(v) for k, v in out.items()}
