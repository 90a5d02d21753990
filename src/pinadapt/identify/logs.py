"""Joint logs of a real arm, read and made ready for identification.

:func:`read_log` takes what an arm gives and returns a :class:`JointLog` (time, and per joint
the position, velocity and effort, by joint name):

- a ROS 2 bag (a folder with ``metadata.yaml``, or an ``.mcap`` or ``.db3`` file) with
  ``sensor_msgs/msg/JointState`` messages (position, velocity and effort), read by the
  ``rosbags`` package; the time is the messages' header stamp;
- a CSV file with a header ``t, q_<joint>..., dq_<joint>..., tau_<joint>...``;
- an NPZ file with arrays ``t`` (N), ``q``, ``dq``, ``tau`` (N × n) and ``joint_names`` (n);
- a :class:`~pinadapt.results.Result` (or the folder it was saved to): the joint torque that
  reached the plant is the effort.

:func:`prepare` matches the log's joints to a robot's by name (extra joints are ignored),
resamples it on a uniform grid, and filters it with a zero-phase Butterworth filter
(``scipy.signal.filtfilt``, order 4, cut-off ``cutoff`` Hz, default :data:`DEFAULT_CUTOFF`):
q̇ is the logged velocity filtered, q̈ the derivative of the filtered velocity filtered again,
and the torque goes through the same filter so that the regressor and the torque keep the same
phase and attenuation. The first and last ``1/cutoff`` seconds, where a zero-phase filter has
no data on one side, are dropped.

A step longer than :data:`GAP_FACTOR` median sample periods is a gap (a real arm's logger
drops a few samples when it flushes). A gap no longer than :data:`BRIDGE` periods of the
filter's cut-off (25 ms at 2 Hz) is bridged: the grid interpolates linearly across it, which
errs by at most (π f L)² / 2 of a component at frequency f over a gap of L seconds, and only
inside the gap: for the longest gap bridged, 1.2 % at the cut-off (where the filter itself takes
29 % off) and 0.08 % at a quarter of it (the default excitation's band). A longer gap splits
the log into segments, each resampled and filtered on its own (its ends dropped as above) and
identified together; a segment too short for the filter is left out. :attr:`Samples.bridged`,
:attr:`Samples.segments` and :attr:`Samples.dropped` say what was done, and the
identification's report repeats it. A log that lacks a joint, has non-monotonic time, or no
segment long enough is refused with a :class:`~pinadapt.errors.LogError` naming the joint or the time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pinadapt.errors import LogError
from pinadapt.model.robot import Robot

__all__ = [
    "BRIDGE",
    "DEFAULT_CUTOFF",
    "GAP_FACTOR",
    "JointLog",
    "Samples",
    "joint_angles",
    "prepare",
    "read_log",
    "write_bag",
    "write_csv",
]

#: The filter's cut-off [Hz]: 4 × the highest harmonic of the default excitation (0.5 Hz)
#: keeps its motion unattenuated (0.01 % at 0.5 Hz) and removes the sensors' white noise above.
DEFAULT_CUTOFF = 2.0
#: A step longer than this many median sample periods is a gap in the log.
GAP_FACTOR = 5.0
#: The longest gap bridged by interpolation, in periods of the filter's cut-off (1 / cutoff
#: seconds); a longer one splits the log into segments.
BRIDGE = 0.05


@dataclass(frozen=True)
class JointLog:
    """A log as read: ``t`` (N,) [s]; ``q``, ``dq``, ``tau`` (N, n) — joint angles [rad] (or
    positions [m]), velocities and efforts [N·m or N] — with one column per name in
    ``joint_names``; ``source`` says where it came from."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    joint_names: tuple[str, ...]
    source: str = ""

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        N = np.asarray(self.t).shape[0] if np.ndim(self.t) == 1 else -1
        for key in ("q", "dq", "tau"):
            a = np.asarray(getattr(self, key))
            if a.shape != (N, n):
                raise LogError(
                    f"log {self.source!r}: {key} must have shape (len(t), joints) = ({N}, {n}), "
                    f"got {a.shape}"
                )

    def __len__(self) -> int:
        return int(np.asarray(self.t).size)


@dataclass(frozen=True)
class Samples:
    """A log ready for a regressor: ``t`` (N,), configurations ``q`` (N, nq) of the robot,
    ``dq``, ``ddq``, ``tau`` (N, nv) in the robot's joint order, filtered; ``t`` is uniform at
    ``rate`` within each of ``segments``.

    ``bridged``: the length [s] of each gap interpolated across; ``segments``: the (start, end)
    [s] of each piece of the log kept, in order (one unless a gap was too long to bridge);
    ``dropped``: the (start, end) [s] of each piece too short for the filter, left out."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    rate: float
    cutoff: float
    bridged: tuple[float, ...] = ()
    segments: tuple[tuple[float, float], ...] = ()
    dropped: tuple[tuple[float, float], ...] = ()

    def split(self, holdout: float) -> tuple[Samples, Samples]:
        """The first ``1 − holdout`` of the samples and the rest (for validation)."""
        k = round((1.0 - holdout) * self.t.size)
        if not 0 < k < self.t.size:
            raise LogError(f"holdout {holdout!r} leaves no samples on one side of {self.t.size}")
        part = lambda s: Samples(  # noqa: E731
            self.t[s], self.q[s], self.dq[s], self.ddq[s], self.tau[s], self.rate, self.cutoff,
            self.bridged, self.segments, self.dropped,
        )  # fmt: skip
        return part(slice(0, k)), part(slice(k, None))


# ---------------------------------------------------------------------------- reading
def read_log(source: object, *, topic: str | None = None) -> JointLog:
    """Read a joint log (see the module doc for the formats). ``topic``: the JointState topic
    of a bag that has several (default its only one)."""
    from pinadapt.results import Result

    if isinstance(source, JointLog):
        return source
    if isinstance(source, Result):
        return _from_result(source, "a Result")
    if not isinstance(source, (str, Path)):
        raise LogError(f"a log is a path or a Result, got {type(source).__name__}")
    path = Path(source).expanduser()
    if not path.exists():
        raise LogError(f"log not found: {str(path)!r}")
    if path.is_dir() and (path / "result.json").is_file():
        return _from_result(Result.load(path), str(path))
    if (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix in (".mcap", ".db3"):
        return _from_bag(path, topic)
    if path.suffix == ".csv":
        return _from_csv(path)
    if path.suffix == ".npz":
        return _from_npz(path)
    raise LogError(
        f"cannot read {str(path)!r}: expected a ROS 2 bag (a folder with metadata.yaml, or "
        ".mcap/.db3), a .csv, a .npz, or a saved Result folder"
    )


def _from_result(res, source: str) -> JointLog:
    names = tuple(res.names.get("joints", ()))
    robot_q = np.asarray(res.q)
    nv = np.asarray(res.dq).shape[1]
    if not names or len(names) != nv:
        raise LogError(f"Result {source!r} does not name its {nv} joints")
    if robot_q.shape[1] != nv:  # continuous joints as (cos, sin): back to angles
        nqs = res.names.get("joint_nq")
        if not nqs or sum(nqs) != robot_q.shape[1]:
            raise LogError(
                f"Result {source!r} has {robot_q.shape[1]} position coordinates for {nv} joints "
                "and does not say which joints are continuous (a Result saved by an older "
                "pinadapt): rerun it, or write its log as a CSV of joint angles"
            )
        robot_q = joint_angles(robot_q, nqs)
    return JointLog(
        np.asarray(res.t, float), robot_q, np.asarray(res.dq, float),
        np.asarray(res.tau_joint, float), names, source,
    )  # fmt: skip


def joint_angles(Q: np.ndarray, nqs) -> np.ndarray:
    """Configurations (N, nq) as one angle (or position) per joint (N, nv), ``nqs`` each
    joint's nq: a continuous joint's (cos, sin) becomes its angle."""
    cols, k = [], 0
    for n in nqs:
        cols.append(np.arctan2(Q[:, k + 1], Q[:, k]) if n == 2 else Q[:, k])
        k += n
    return np.stack(cols, axis=1)


def _from_csv(path: Path) -> JointLog:
    try:
        with path.open() as f:
            header = f.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise LogError(f"cannot read CSV log {str(path)!r}: {exc}") from None
    header = [h.strip() for h in header]
    if not header or header[0] != "t":
        raise LogError(
            f"CSV log {str(path)!r}: the first column must be 't', got {header[:1]}; expected "
            "t, q_<joint>..., dq_<joint>..., tau_<joint>..."
        )
    if data.shape[1] != len(header):
        raise LogError(
            f"CSV log {str(path)!r}: {data.shape[1]} values per row, {len(header)} names"
        )
    names = [h[2:] for h in header if h.startswith("q_")]
    cols = {}
    for prefix in ("q_", "dq_", "tau_"):
        missing = [n for n in names if prefix + n not in header]
        if missing:
            raise LogError(f"CSV log {str(path)!r} has no column {prefix}{missing[0]}")
        cols[prefix] = data[:, [header.index(prefix + n) for n in names]]
    return JointLog(data[:, 0], cols["q_"], cols["dq_"], cols["tau_"], tuple(names), str(path))


def _from_npz(path: Path) -> JointLog:
    try:
        z = np.load(path, allow_pickle=False)
        missing = [k for k in ("t", "q", "dq", "tau", "joint_names") if k not in z.files]
        if missing:
            raise LogError(f"NPZ log {str(path)!r} has no array {missing[0]!r}")
        names = tuple(str(n) for n in z["joint_names"])
        return JointLog(z["t"], z["q"], z["dq"], z["tau"], names, str(path))
    except (OSError, ValueError) as exc:
        raise LogError(f"cannot read NPZ log {str(path)!r}: {exc}") from None


def _from_bag(path: Path, topic: str | None) -> JointLog:
    if path.is_file():  # a bag's storage file: its folder holds the metadata
        if not (path.parent / "metadata.yaml").is_file():
            raise LogError(
                f"{str(path)!r} is a bag's storage file without the bag's metadata.yaml beside "
                "it: give the bag's folder"
            )
        path = path.parent
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:  # pragma: no cover - a dependency
        raise LogError(
            "reading a ROS 2 bag needs the rosbags package (pip install rosbags)"
        ) from None
    kind = "sensor_msgs/msg/JointState"
    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as exc:  # rosbags raises its own types for a damaged bag
        raise LogError(f"cannot open ROS 2 bag {str(path)!r}: {exc}") from None
    try:
        states = [c for c in reader.connections if c.msgtype == kind]
        topics = sorted({c.topic for c in states})
        if topic is not None:
            states = [c for c in states if c.topic == topic]
            if not states:
                raise LogError(f"bag {str(path)!r} has no {kind} topic {topic!r}; it has {topics}")
        elif len(topics) != 1:
            raise LogError(
                f"bag {str(path)!r} has {len(topics)} {kind} topics {topics}: name one (topic=)"
                if topics
                else f"bag {str(path)!r} has no {kind} messages"
            )
        names: tuple[str, ...] | None = None
        rows = []
        for conn, _, raw in reader.messages(connections=states):
            msg = reader.deserialize(raw, conn.msgtype)
            these = tuple(msg.name)
            if names is None:
                names = these
            elif these != names:
                raise LogError(
                    f"bag {str(path)!r}: a message names the joints {list(these)}, the first "
                    f"named {list(names)}; every message must carry every joint"
                )
            n = len(these)
            for key in ("position", "velocity", "effort"):
                if len(getattr(msg, key)) != n:
                    raise LogError(
                        f"bag {str(path)!r}: a message has {len(getattr(msg, key))} {key} "
                        f"values for {n} joints (the log needs position, velocity and effort)"
                    )
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            rows.append((stamp, msg.position, msg.velocity, msg.effort))
    finally:
        reader.close()
    t = np.array([r[0] for r in rows])
    q, dq, tau = (np.array([r[k] for r in rows], dtype=float) for k in (1, 2, 3))
    return JointLog(t, q, dq, tau, names or (), str(path))


def write_bag(
    log: JointLog, path: str | Path, *, storage: str = "mcap", topic: str = "/joint_states"
) -> Path:
    """Write ``log`` as a ROS 2 bag (a new folder ``path``) of ``sensor_msgs/msg/JointState``
    messages on ``topic``, stored as ``"mcap"`` or ``"sqlite3"``, with the rosbags package."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
    if storage not in plugins:
        raise LogError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")
    path = Path(path)
    if path.exists():
        raise LogError(f"{str(path)!r} exists; a bag is written into a new folder")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    names = list(log.joint_names)
    with Writer(path, version=9, storage_plugin=plugins[storage]) as writer:
        conn = writer.add_connection(topic, JointState.__msgtype__, typestore=ts)
        for k in range(len(log)):
            ns_total = round(float(log.t[k]) * 1e9)
            sec, ns = divmod(ns_total, 10**9)
            msg = JointState(
                header=Header(stamp=Time(sec=sec, nanosec=ns), frame_id=""),
                name=names,
                position=np.asarray(log.q[k], float),
                velocity=np.asarray(log.dq[k], float),
                effort=np.asarray(log.tau[k], float),
            )
            writer.write(conn, ns_total, ts.serialize_cdr(msg, JointState.__msgtype__))
    return path


def write_csv(log: JointLog, path: str | Path) -> Path:
    """Write ``log`` as the CSV :func:`read_log` reads."""
    path = Path(path)
    header = ["t"] + [f"{p}_{n}" for p in ("q", "dq", "tau") for n in log.joint_names]
    data = np.column_stack([log.t, log.q, log.dq, log.tau])
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    return path


# ---------------------------------------------------------------------------- preparing
def prepare(
    log: JointLog,
    robot: Robot,
    *,
    rate: float | None = None,
    cutoff: float = DEFAULT_CUTOFF,
) -> Samples:
    """The log on a uniform grid at ``rate`` [Hz] (default its median rate), in ``robot``'s
    joint order, filtered at ``cutoff`` [Hz] (see the module doc)."""
    import scipy.signal

    t = np.asarray(log.t, dtype=float)
    where = log.source or "the log"
    if t.size < 10:
        raise LogError(f"{where} has {t.size} samples; identification needs many more")
    if not np.all(np.isfinite(t)):
        raise LogError(f"{where}: its time has non-finite values")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise LogError(
            f"{where}: time is not increasing at sample {k + 1} (t = {t[k]:.6g} s, then "
            f"{t[k + 1]:.6g} s)"
        )
    h = float(np.median(steps))
    missing = [n for n in robot.joint_names if n not in log.joint_names]
    if missing:
        raise LogError(
            f"{where} has no joint {missing[0]!r} of robot {robot.name!r} (it logs "
            f"{list(log.joint_names)})"
        )
    cols = [log.joint_names.index(n) for n in robot.joint_names]
    X = {k: np.asarray(getattr(log, k), dtype=float)[:, cols] for k in ("q", "dq", "tau")}
    for k, a in X.items():
        if not np.all(np.isfinite(a)):
            raise LogError(f"{where}: {k} has non-finite values")
    rate = 1.0 / h if rate is None else float(rate)
    if not (np.isfinite(rate) and rate > 0):
        raise LogError(f"rate must be a frequency > 0 [Hz], got {rate!r}")
    if not (np.isfinite(cutoff) and 0 < cutoff < 0.5 * rate):
        raise LogError(f"cutoff must lie in (0, {0.5 * rate:g}) Hz (half the rate), got {cutoff!r}")
    gaps = np.flatnonzero(steps > GAP_FACTOR * h)
    longest = BRIDGE / cutoff
    bridged = tuple(float(steps[k]) for k in gaps if steps[k] <= longest)
    cuts = [int(k) + 1 for k in gaps if steps[k] > longest]  # the first sample after each cut
    b, a = scipy.signal.butter(4, cutoff / (0.5 * rate))
    filt = lambda x: scipy.signal.filtfilt(b, a, x, axis=0)  # noqa: E731
    trim = int(np.ceil(rate / cutoff))
    pieces, kept, dropped = [], [], []
    for lo, hi in zip([0, *cuts], [*cuts, t.size], strict=True):
        ts = t[lo:hi]
        grid = np.arange(ts[0], ts[-1], 1.0 / rate)
        if grid.size <= 4 * trim:
            dropped.append((float(ts[0]), float(ts[-1])))
            continue
        U = {k: np.column_stack([np.interp(grid, ts, a[lo:hi, i]) for i in range(a.shape[1])])
             for k, a in X.items()}  # fmt: skip
        q, dq, tau = filt(U["q"]), filt(U["dq"]), filt(U["tau"])
        ddq = filt(np.gradient(dq, 1.0 / rate, axis=0))
        keep = slice(trim, grid.size - trim)
        pieces.append((grid[keep], q[keep], dq[keep], ddq[keep], tau[keep]))
        kept.append((float(ts[0]), float(ts[-1])))
    if not pieces:
        need = 4 * trim / rate
        if not cuts:
            raise LogError(
                f"{where} lasts {t[-1] - t[0]:.3g} s: too short for a {cutoff:g} Hz filter "
                f"(it drops {trim / rate:.3g} s at each end)"
            )
        k = int(gaps[np.argmax(steps[gaps])])
        raise LogError(
            f"{where} has no piece long enough to identify from: {len(cuts)} gap(s) longer than "
            f"the {longest:.3g} s a {cutoff:g} Hz filter bridges (the longest {steps[k]:.4g} s "
            f"after t = {t[k]:.6g} s; the median sample period is {h:.4g} s) cut it into "
            f"{len(cuts) + 1} pieces, the longest {max(e - s for s, e in dropped):.3g} s, and the "
            f"filter needs more than {need:.3g} s of a piece (it drops {trim / rate:.3g} s at "
            "each end)"
        )
    stack = lambda i: np.concatenate([p[i] for p in pieces])  # noqa: E731
    return Samples(
        stack(0), _configurations(robot, stack(1)), stack(2), stack(3), stack(4), rate, cutoff,
        bridged, tuple(kept), tuple(dropped),
    )  # fmt: skip


def _configurations(robot: Robot, angles: np.ndarray) -> np.ndarray:
    """Joint angles (N, nv) as the robot's configurations (N, nq): (cos, sin) for a
    continuous joint."""
    if robot.nq == robot.nv:
        return angles
    m = robot.model
    cols = []
    for j in range(1, m.njoints):
        x = angles[:, m.idx_vs[j]]
        cols.extend([np.cos(x), np.sin(x)] if m.nqs[j] == 2 else [x])
    return np.column_stack(cols)
