"""The controller in your own real-time loop: the same object ``simulate`` drives, called once
per sample by a loop you write, against your arm's driver.

Here a stand-in for the driver (``SimulatedArm``: a UR5 that picks up 2 kg at t = 1 s) takes
the place of the hardware. The loop is what you would run on the arm:

- the controller's ``dt`` is the loop's period (``make_controller(..., dt=DT)``);
- the reference is computed before the loop (or by a cheap function of t), so that a sample's
  work is the controller's step and nothing else;
- ``warm_up()`` before the loop (the solvers set up, a few steps, then reset), so that the first
  real sample pays no first-call cost;
- the torque is clipped at the URDF's effort limits, as the drives would, and the controller told
  what the arm got (``applied``);
- a step that raises (a NaN from the driver, a non-finite torque) advances nothing, so the loop
  holds the last torque for that sample and goes on (``--fault T`` makes the stand-in driver
  return a NaN position at t = T to show it);
- each step's compute time is recorded and compared with the period, since a hard real-time
  loop budgets for the slowest step and not the mean;
- the loop runs inside ``pa.one_blas_thread()``: NumPy's BLAS would hand the step's small
  solves to threads that a busy machine does not schedule, which costs milliseconds.

- the step gets a deadline (``--deadline``, ``make_controller(..., deadline=...)``): a
  projection not found in the time it leaves keeps the last estimate for that sample, and the
  controller counts it (``deadline_misses`` in ``ctrl.diagnostics()``).

    python examples/realtime_loop.py [--law direct] [--adaptation projection] [--dt 0.002]
                                     [--T 4] [--realtime sleep|spin] [--fault T]
                                     [--deadline S]

``--realtime`` waits for each sample's deadline, as a soft real-time loop in Python would (a
hard real-time loop belongs in the driver's thread): ``sleep`` gives the core back between
samples, ``spin`` busy-waits on it. Without it the loop runs as fast as it can and only
measures. A step after a sleep starts with cold caches and a core that may have idled, so it
is slower than back to back: time the step in the loop you run, not only in a benchmark.
"""

import argparse
import time

import numpy as np
import pinocchio as pin

import pinadapt as pa
from pinadapt.sim.realism import arm_reference


class SimulatedArm:
    """Stands in for a driver: ``read()`` gives (q, q̇), ``write(τ)`` applies τ over one period.
    The plant is the URDF's arm, with 2 kg 5 cm off the flange from ``pickup`` on (four
    semi-implicit Euler substeps with Pinocchio's ABA per period)."""

    def __init__(self, robot: pa.Robot, dt: float, pickup: float = 1.0, fault=None) -> None:
        payload = pa.Payload(2.0, com=[0.0, 0.0, 0.05], inertia=np.diag([2e-3] * 3))
        self._models = [robot.model, robot.with_payload(payload).model]
        self._data = [m.createData() for m in self._models]
        self.dt, self.pickup, self.t, self.fault = dt, pickup, 0.0, fault
        self.q, self.dq = robot.q_reference.copy(), np.zeros(robot.nv)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        q = self.q.copy()
        if self.fault is not None and abs(self.t - self.fault) < 0.5 * self.dt:
            q[0] = np.nan  # a corrupted reading
        return q, self.dq.copy()

    def write(self, tau: np.ndarray) -> None:
        i = int(self.t >= self.pickup)
        m, d, h = self._models[i], self._data[i], 0.25 * self.dt
        for _ in range(4):
            self.dq = self.dq + h * pin.aba(m, d, self.q, self.dq, tau)
            self.q = pin.integrate(m, self.q, h * self.dq)
        self.t += self.dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--law", default="direct")
    ap.add_argument("--adaptation", default="projection")
    ap.add_argument("--dt", type=float, default=0.002)
    ap.add_argument("--T", type=float, default=4.0)
    ap.add_argument("--realtime", choices=("sleep", "spin"), default=None)
    ap.add_argument("--fault", type=float, default=None, help="a NaN reading at this time [s]")
    ap.add_argument(
        "--deadline",
        type=float,
        default=None,
        help="the wall-clock time a step may take [s] (default none: the work budget)",
    )
    args = ap.parse_args()
    if not args.T > 1.5:
        ap.error(f"--T must be above 1.5 s (the pickup at 1 s and its transient), got {args.T}")
    if args.law not in pa.LAWS:
        ap.error(f"unknown law {args.law!r}; the laws: {', '.join(pa.LAWS)}")
    if not 0.0 < args.dt <= 0.01:
        ap.error(f"--dt must be a period in (0, 0.01] s, got {args.dt}")
    if args.deadline is not None and not 0.0 < args.deadline < args.dt:
        ap.error(f"--deadline must be in (0, dt), got {args.deadline}")

    robot = pa.load_robot("ur5")  # or pa.load_robot("path/to/your_arm.urdf")
    options = {"dt": args.dt, "deadline": args.deadline}
    if "adaptation" in pa.LAWS[args.law].options:
        options["adaptation"] = args.adaptation
    ctrl = pa.make_controller(args.law, robot, **options)

    n = round(args.T / args.dt)
    times = np.arange(n) * args.dt
    Q_d, dQ_d, ddQ_d = arm_reference(robot).sample(robot, times)  # before the loop
    limit = robot.effort_limit
    arm = SimulatedArm(robot, args.dt, fault=args.fault)

    q, dq = arm.read()
    ctrl.warm_up(q)  # first-call costs, outside the loop

    compute = np.empty(n)
    errors = np.empty((n, robot.nv))
    held = 0
    last = robot.G(robot.q_reference)  # what a failed first step would hold
    clock = time.perf_counter
    deadline = clock()
    with pa.one_blas_thread():  # for the loop; the process has its own count after it
        for k in range(n):
            q, dq = arm.read()
            t0 = clock()
            try:
                tau = ctrl.step(times[k], q, dq, Q_d[k], dQ_d[k], ddQ_d[k])
                np.clip(tau, -limit, limit, out=tau)
                ctrl.applied(
                    tau
                )  # what the arm gets: a law that predicts the torque reads this one
            except pa.PinadaptError as err:  # nothing advanced: hold the last torque
                tau = last.copy()
                held += 1
                print(f"t = {times[k]:.3f} s: {type(err).__name__}: {err}; last torque held")
            compute[k] = clock() - t0
            arm.write(tau)
            last = tau
            errors[k] = np.nan if held and not np.isfinite(q).all() else robot.difference(Q_d[k], q)
            if args.realtime:
                deadline += args.dt
                if args.realtime == "sleep":
                    pause = deadline - clock()
                    if pause > 0:
                        time.sleep(pause)
                else:
                    while clock() < deadline:
                        pass

    us = 1e6 * compute
    med, p99 = np.percentile(us, [50, 99])
    over = int((compute > args.dt).sum())
    after = times >= 1.5  # after the pickup's transient
    rms = np.sqrt(np.nanmean(errors[after] ** 2, axis=0))
    print(
        f"{args.law} [{options.get('adaptation', '-')}] on UR5 at {1 / args.dt:.0f} Hz, "
        f"{n} samples: step median {med:.1f} us, p99 {p99:.1f} us, max {us.max():.1f} us "
        f"({100 * us.max() * 1e-6 / args.dt:.1f} % of the period); "
        f"{over} steps over the period, {held} held"
    )
    print(f"RMS error after the pickup: worst joint {rms.max():.2g} rad")
    for body, est in ctrl.estimate().items():
        p = est["payload"]
        com = ", ".join(f"{100 * c:.1f}" for c in p.com)
        print(f"payload estimate on {body}: {p.mass:.3f} kg at ({com}) cm (true 2 kg at 0, 0, 5)")
    d = ctrl.diagnostics()
    if "projections" in d:
        print(
            f"projections: {d['projections']} bound ({d['kept_face']} on the kept face, "
            f"{d['face']} by the face search, {d['conic']} by the conic solve), "
            f"{d['budget_misses']} out of time or work"
        )
    if args.deadline is not None:
        print(
            f"deadline {1e6 * args.deadline:.0f} us: {d['deadline_misses']} steps kept the last "
            f"estimate, {d['deadline_overruns']} ended after it"
        )


if __name__ == "__main__":
    main()
