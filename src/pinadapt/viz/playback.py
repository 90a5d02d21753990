"""3-D playback of a Result in meshcat: the arm as the plant moved it, the desired motion as a
translucent ghost, the end-effector paths (desired and actual) as lines, and the payload
appearing at its pickup time.

- :func:`export_html` writes one self-contained HTML file with the animation (meshcat's
  ``static_html``), which opens offline in any browser;
- :func:`play` starts (or connects to) a meshcat server on localhost, prints its URL and plays
  the run at real time or a chosen speed.

The robot is remade from the Result's options (URDF path and locked joints): real meshes for
example-robot-data arms, the URDF's simple shapes for the reference two-link arm.
"""

from __future__ import annotations

import contextlib
import io
import socket
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinadapt.errors import PinadaptError
from pinadapt.interrupts import Interrupts
from pinadapt.model.loading import load_robot
from pinadapt.model.robot import Payload, Robot
from pinadapt.results import Result

__all__ = ["Frame", "Playback", "PlaybackError", "export_html", "play"]

ARM_COLOR = None  # the URDF's own colours
GHOST_COLOR = [0.2, 0.8, 0.3, 0.3]
DESIRED_PATH_COLOR = 0x22AA44
ACTUAL_PATH_COLOR = 0x2255DD
PAYLOAD_COLOR = 0xCC3333


class PlaybackError(PinadaptError, RuntimeError):
    """A Result cannot be played (no Result, another robot, no meshcat server)."""


def robot_of(result: Result) -> Robot:
    """Remake the plant's robot (without payloads) from a Result's options."""
    opts = result.options
    name, urdf = opts.get("robot"), opts.get("urdf")
    locked = tuple(opts.get("locked_joints", ()))
    source = "two-link" if name == "two-link" else (urdf or name)
    if source is None:
        raise PlaybackError("the Result does not say which robot made it (options.robot/urdf)")
    try:
        robot = load_robot(source) if name == "two-link" else load_robot(source, lock_joints=locked)
    except PinadaptError as exc:
        raise PlaybackError(f"cannot remake the robot of this Result ({source!r}): {exc}") from None
    return robot


def _end_frame(robot: Robot) -> int:
    """The frame whose path is drawn: the last frame on the end body (a tool frame if any)."""
    model = robot.model
    body = robot.end_body
    joint = model.frames[model.getFrameId(body, pin.FrameType.BODY)].parentJoint
    candidates = [i for i, f in enumerate(model.frames) if f.parentJoint == joint]
    return candidates[-1]


@dataclass
class Frame:
    """One frame of a playback: the time [s], the arm's configuration, the reference's, and
    whether the payload is on the flange."""

    t: float
    q: np.ndarray
    q_d: np.ndarray
    payload_visible: bool


class Playback:
    """The frames of a Result's playback and the meshcat scene that shows them.

    ``fps`` frames per second of simulated time (default 30); frames are the Result's samples
    closest to k / fps.
    """

    def __init__(self, result: Result, robot: Robot | None = None, fps: float = 30.0) -> None:
        if not isinstance(result, Result):
            raise PlaybackError(f"expected a pinadapt Result, got {type(result).__name__}")
        if result.t.size == 0:
            raise PlaybackError("the Result has no samples to play")
        self.result = result
        self.robot = robot_of(result) if robot is None else robot
        joints = list(result.names.get("joints", []))
        if joints and joints != list(self.robot.joint_names):
            raise PlaybackError(
                f"this Result comes from another robot: its joints are {joints}, "
                f"robot {self.robot.name!r} has {list(self.robot.joint_names)}"
            )
        if result.q.shape[1] != self.robot.nq:
            raise PlaybackError(
                f"this Result comes from another robot: q has {result.q.shape[1]} coordinates, "
                f"robot {self.robot.name!r} has nq = {self.robot.nq}"
            )
        self.fps = float(fps)
        t = result.t
        duration = float(t[-1] - t[0])
        n = max(1, int(np.floor(duration * self.fps)) + 1)
        wanted = t[0] + np.arange(n) / self.fps
        self.indices = np.unique(np.clip(np.searchsorted(t, wanted - 1e-9), 0, t.size - 1))
        self.payloads = []
        for p in result.options.get("scenario", {}).get("payloads", []):
            pay = p["payload"]
            self.payloads.append(
                (
                    float(p["time"]),
                    Payload(pay["mass"], np.array(pay["com"]), np.array(pay["inertia"])),
                    p.get("body"),
                )
            )
        self.end_frame = _end_frame(self.robot)
        self._visual = self.robot.geometry_model("visual")
        self._vdata = pin.GeometryData(self._visual)
        self._viz: list = []

    # ------------------------------------------------------------------ data
    def frames(self) -> list[Frame]:
        r = self.result
        pick = self.payloads[0][0] if self.payloads else np.inf
        return [
            Frame(float(r.t[k]), r.q[k], r.q_d[k], bool(r.t[k] >= pick - 1e-12))
            for k in self.indices
        ]

    def end_effector_paths(self) -> tuple[np.ndarray, np.ndarray]:
        """(desired, actual) end-effector positions at every frame, shape (n, 3)."""
        model, data = self.robot.model, self.robot.model.createData()
        out = []
        for qs in (self.result.q_d, self.result.q):
            pts = []
            for k in self.indices:
                pin.framesForwardKinematics(model, data, qs[k])
                pts.append(data.oMf[self.end_frame].translation.copy())
            out.append(np.array(pts))
        return out[0], out[1]

    def placements(self, q: np.ndarray, scaled: bool = True) -> list[np.ndarray]:
        """World placement (4×4) of every visual geometry at configuration q; with ``scaled``
        the mesh scale is folded in, as meshcat's node transform wants it."""
        geom, gdata = self._visual, self._vdata
        model, data = self.robot.model, self.robot.model.createData()
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geom, gdata)
        out = []
        for i, g in enumerate(geom.geometryObjects):
            T = gdata.oMg[i].homogeneous.copy()
            if scaled:
                T[:3, :3] = T[:3, :3] @ np.diag(np.asarray(g.meshScale, dtype=float))
            out.append(T)
        return out

    def payload_placement(self, q: np.ndarray) -> np.ndarray | None:
        if not self.payloads:
            return None
        _, payload, body = self.payloads[0]
        body = body or self.robot.end_body
        model, data = self.robot.model, self.robot.model.createData()
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[model.getFrameId(body, pin.FrameType.BODY)]
        T = np.eye(4)
        T[:3, 3] = M.act(payload.com)
        return T

    # ------------------------------------------------------------------ scene
    def build(self, vis) -> None:
        """Load the arm, its ghost, the paths and the payload into a meshcat Visualizer."""
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

        robot = self.robot
        visual = self._visual
        self._viz = []
        for root, color in (("arm", ARM_COLOR), ("ghost", GHOST_COLOR)):
            viz = MeshcatVisualizer(robot.model, visual.copy(), visual.copy())
            viz.initViewer(viewer=vis)
            viz.loadViewerModel(rootNodeName=root, visual_color=color, collision_color=color)
            viz.displayCollisions(False)
            viz.displayVisuals(True)
            self._viz.append(viz)
        desired, actual = self.end_effector_paths()
        vis["paths/desired"].set_object(
            mg.Line(
                mg.PointsGeometry(desired.T),
                mg.LineBasicMaterial(color=DESIRED_PATH_COLOR, linewidth=2),
            )
        )
        vis["paths/actual"].set_object(
            mg.Line(
                mg.PointsGeometry(actual.T),
                mg.LineBasicMaterial(color=ACTUAL_PATH_COLOR, linewidth=2),
            )
        )
        if self.payloads:
            mass = self.payloads[0][1].mass
            radius = 0.04 * max(1.0, mass / 5.0) ** (1 / 3)
            vis["payload"].set_object(
                mg.Sphere(radius), mg.MeshLambertMaterial(color=PAYLOAD_COLOR)
            )
        self._set_camera(vis, np.vstack([desired, actual, self._joint_points()]))
        self.show(vis, 0)

    def _joint_points(self) -> np.ndarray:
        """Joint origins over a few frames: the camera frames the whole arm, not only its tool."""
        model, data = self.robot.model, self.robot.model.createData()
        pts = [np.zeros(3)]
        for k in self.indices[:: max(1, len(self.indices) // 8)]:
            pin.forwardKinematics(model, data, self.result.q[k])
            pts.extend(data.oMi[j].translation.copy() for j in range(1, model.njoints))
        return np.array(pts)

    def _set_camera(self, vis, points: np.ndarray) -> None:
        centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
        reach = max(float(np.linalg.norm(points - centre, axis=1).max()), 0.3)
        # meshcat's camera lives in a y-up frame: (x, y, z)_camera = (x, z, −y)_world
        eye = centre + np.array([1.2 * reach, -2.6 * reach, 0.8 * reach])
        vis["/Cameras/default"].set_transform(np.eye(4))
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(eye[0]), float(eye[2]), float(-eye[1])]
        )
        vis["/Cameras/default/rotated/<object>"].set_property("zoom", 1.0)

    def node_paths(self) -> dict[str, list[str]]:
        """meshcat node of every visual geometry, for the arm and for the ghost."""
        names = [g.name for g in self._visual.geometryObjects]
        return {root: [f"{root}/visuals/{n}" for n in names] for root in ("arm", "ghost")}

    def _apply(self, target, frame: Frame, scaled: bool = True) -> None:
        paths = self.node_paths()
        for qs, root in ((frame.q, "arm"), (frame.q_d, "ghost")):
            for path, T in zip(paths[root], self.placements(qs, scaled), strict=True):
                target[path].set_transform(T)
        T = self.payload_placement(frame.q)
        if T is not None:
            target["payload"].set_transform(T)
            node = target["payload"]
            if hasattr(node, "current_frame"):  # an animation keyframe
                node.set_property("visible", "boolean", frame.payload_visible)
            else:
                node.set_property("visible", frame.payload_visible)

    def show(self, vis, k: int) -> None:
        self._apply(vis, self.frames()[k])

    def animation(self, vis):
        """A meshcat Animation with one keyframe per frame (rigid placements: an animation
        track carries position and orientation, the scale stays the node's own)."""
        import meshcat.animation as ma

        anim = ma.Animation(default_framerate=self.fps)
        for i, fr in enumerate(self.frames()):
            with anim.at_frame(vis, i) as frame:
                self._apply(frame, fr, scaled=False)
        return anim


def _free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _visualizer(zmq_url: str | None = None, port: int | None = None):
    import meshcat

    if zmq_url is None and port is not None:
        if not _free(port):
            raise PlaybackError(
                f"port {port} on localhost is in use: no meshcat server can listen there; "
                "give another --port, or none to pick a free one"
            )
        zmq_url = None
        server_args = ["--zmq-url", f"tcp://127.0.0.1:{port}"]
    else:
        server_args = []
    try:
        if zmq_url is not None:
            return meshcat.Visualizer(zmq_url=zmq_url)
        if server_args:
            from meshcat.visualizer import ViewerWindow

            window = ViewerWindow(zmq_url=server_args[1], start_server=True, server_args=[])
            return meshcat.Visualizer(window=window)
        return meshcat.Visualizer()
    except (RuntimeError, OSError) as exc:
        raise PlaybackError(
            f"could not start or reach a meshcat server on localhost: {exc}"
        ) from None


def _wait_for_browser(vis, stop: Interrupts) -> None:
    """meshcat's ``wait``, polled every 0.1 s so that a signal caught meanwhile ends it."""
    sock = vis.window.zmq_socket
    sock.send(b"wait")
    while not sock.poll(100):
        stop.check()
    sock.recv()


def _close(vis) -> None:
    proc = getattr(vis.window, "server_proc", None)
    if proc is not None:
        proc.kill()
        proc.wait()


def export_html(result: Result | str | Path, path: str | Path, *, fps: float = 30.0) -> Path:
    """Write the playback of ``result`` (a Result or a saved folder) as one HTML file."""
    if not isinstance(result, Result):
        result = _load(result)
    pb = Playback(result, fps=fps)
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL: not wanted here
        vis = _visualizer()
    try:
        pb.build(vis)
        vis.set_animation(pb.animation(vis), play=True, repetitions=1)
        html = vis.static_html()
    finally:
        _close(vis)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html)
    return path


def play(
    result: Result | str | Path,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    zmq_url: str | None = None,
    port: int | None = None,
    wait: bool = True,
):
    """Play ``result`` live in a meshcat viewer on localhost; prints the viewer's URL.

    ``zmq_url`` connects to a running server; otherwise one is started (on the ZMQ ``port``
    if given). With ``wait``, waits for a browser to connect before playing. Returns the
    Visualizer (the animation is also set on it, so the viewer's controls can replay it).
    """
    if not isinstance(result, Result):
        result = _load(result)
    if not speed > 0:
        raise PlaybackError(f"speed must be positive, got {speed}")
    pb = Playback(result, fps=fps)
    with Interrupts() as stop:  # Ctrl-C or SIGTERM: the server this call started is stopped
        vis = _visualizer(zmq_url, port)
        try:
            print(f"meshcat viewer: {vis.url()}", flush=True)
            pb.build(vis)
            stop.check()
            if wait:
                _wait_for_browser(vis, stop)
            frames = pb.frames()
            t0 = time.perf_counter()
            for k, fr in enumerate(frames):
                target = t0 + (fr.t - frames[0].t) / speed
                delay = target - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                stop.check()
                pb.show(vis, k)
            vis.set_animation(pb.animation(vis), play=False)
        except BaseException:
            _close(vis)
            raise
    return vis


def _load(folder: str | Path) -> Result:
    try:
        return Result.load(folder)
    except FileNotFoundError as exc:
        raise PlaybackError(str(exc)) from None
