"""Playback: frames and placements from a Result, errors, and a real browser render."""

from __future__ import annotations

import math
import shutil
import socket
import subprocess

import numpy as np
import pinocchio as pin
import pytest

import pinadapt as pa
from pinadapt.sim import paper_scenario, simulate
from pinadapt.viz.playback import Playback, PlaybackError, _visualizer, export_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def result():
    c = pa.make_controller("combined", "two-link")
    return simulate(c, scenario=paper_scenario("ideal"), T=3.0, q0=(-math.pi / 2, 0.57))


class Recorder:
    """Stands in for a meshcat Visualizer: records what the playback sends to each node."""

    def __init__(self, log=None, path=""):
        self.log = {} if log is None else log
        self.path = path

    def __getitem__(self, key):
        return Recorder(self.log, f"{self.path}/{key}".strip("/"))

    def set_transform(self, T):
        self.log[self.path] = np.array(T)

    def set_property(self, *args):
        self.log[f"{self.path}:{args[0]}"] = args[-1]


def test_frames_are_at_the_playback_rate(result):
    pb = Playback(result, fps=30)
    frames = pb.frames()
    assert len(frames) == 90  # 3 s at 30 frames per second
    times = np.array([f.t for f in frames])
    np.testing.assert_allclose(times, np.arange(90) / 30, atol=result.options["dt"])
    assert [f.payload_visible for f in frames] == [t >= 1.0 for t in times]


def test_ghost_follows_q_d_and_arm_follows_q(result):
    pb = Playback(result)
    rec = Recorder()
    robot = pb.robot
    model, data = robot.model, robot.model.createData()
    for k in (0, 40, 89):
        pb.show(rec, k)
        fr = pb.frames()[k]
        for root, q in (("arm", fr.q), ("ghost", fr.q_d)):
            pin.framesForwardKinematics(model, data, q)
            link2 = data.oMf[model.getFrameId("link2")]
            T = rec.log[f"{root}/visuals/link2_0"]
            # the link's visual is its cylinder, 0.216 m along the link's x axis
            np.testing.assert_allclose(T[:3, 3], link2.act(np.array([0.216, 0.0, 0.0])), atol=1e-9)
        assert rec.log["payload:visible"] == fr.payload_visible
    assert not np.allclose(pb.frames()[0].q, pb.frames()[0].q_d)  # arm and ghost differ at t = 0


def test_end_effector_paths_are_at_the_tool(result):
    pb = Playback(result)
    desired, actual = pb.end_effector_paths()
    assert desired.shape == actual.shape == (90, 3)
    # the tool is 0.864 m from the shoulder when the arm is straight; never further
    assert np.linalg.norm(actual, axis=1).max() <= 0.864 + 1e-9
    np.testing.assert_allclose(actual[:, 1], 0.0, atol=1e-12)  # a planar arm in the x-z plane


def test_folder_without_a_result(tmp_path):
    with pytest.raises(PlaybackError, match="no pinadapt Result in"):
        export_html(tmp_path, tmp_path / "x.html")


def test_result_from_another_robot(result):
    with pytest.raises(PlaybackError, match="this Result comes from another robot"):
        Playback(result, robot=pa.load_robot("ur5"))


def test_port_in_use_is_a_clear_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(PlaybackError, match=f"port {port} on localhost is in use"):
            _visualizer(port=port)


def test_saved_result_plays_from_its_folder(tmp_path, result):
    result.save(tmp_path / "run")
    pb = Playback(pa.results.Result.load(tmp_path / "run"))
    assert pb.robot.name == "two-link" and len(pb.frames()) == 90


def _screenshot(html, shot, tmp_path, attempts: int = 2, wait: float = 90.0) -> None:
    """A headless Chromium's screenshot of ``html``. On a loaded machine Chromium once ran past
    a 120 s timeout: the file is waited for (not the process), the browser then stopped, and a
    browser that wrote nothing is tried once more."""
    import time

    for attempt in range(attempts):
        cmd = [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / f'profile{attempt}'}",
            "--window-size=900,700",
            "--virtual-time-budget=4000",
            f"--screenshot={shot}",
            html.as_uri(),
        ]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        end = time.monotonic() + wait
        size = -1
        while time.monotonic() < end:
            if proc.poll() is not None and not shot.exists():
                break  # it exited without a screenshot
            if shot.exists() and shot.stat().st_size == size and size > 0:
                break  # written, and no longer growing
            size = shot.stat().st_size if shot.exists() else -1
            time.sleep(0.5)
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate()
        if shot.exists() and shot.stat().st_size > 0:
            return
    raise AssertionError(f"headless Chromium wrote no screenshot: {err.decode()[-2000:]}")


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium: .ci/run installs Debian's package")
def test_exported_html_shows_the_arm_in_a_real_browser(tmp_path, result):
    html = export_html(result, tmp_path / "play.html")
    assert html.stat().st_size > 100_000  # the viewer's JavaScript is inlined: works offline
    shot = tmp_path / "shot.png"
    _screenshot(html, shot, tmp_path)
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)[..., :3]
    assert img.shape[:2] == (700, 900)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    # the background is a blue gradient; link 2 is orange and the payload red
    warm = (r > 0.55) & (b < 0.35) & (r > g)
    centre = warm[150:550, 200:700]
    assert centre.sum() > 150, f"only {centre.sum()} arm-coloured pixels where the arm is drawn"
    assert warm.sum() - centre.sum() < 0.2 * warm.sum()  # and they are where the arm is


def test_live_playback_starts_a_local_server_and_plays(result, capsys):
    from pinadapt.viz.playback import _close, play

    vis = play(result, speed=100.0, wait=False)
    try:
        url = capsys.readouterr().out
        assert "meshcat viewer: http://127.0.0.1:" in url
    finally:
        _close(vis)


def test_example_robot_data_arm_plays_with_its_real_meshes(tmp_path):
    robot = pa.load_robot("panda_arm")
    res = simulate(pa.make_controller("direct", robot), T=0.3)
    pb = Playback(res)
    meshes = [g.meshPath for g in pb._visual.geometryObjects if g.meshPath.endswith(".dae")]
    assert len(meshes) >= 8  # Panda's COLLADA visual meshes, resolved from package://
    rec = Recorder()
    pb.show(rec, len(pb.frames()) - 1)
    assert len([k for k in rec.log if k.startswith("arm/visuals/")]) == pb._visual.ngeoms
    html = export_html(res, tmp_path / "panda.html")
    assert html.stat().st_size > 5_000_000  # the meshes are inlined: the page works offline


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGINT"])
def test_a_signal_on_play_leaves_no_server_running(tmp_path, result, signame):
    """`pinadapt play` stopped by SIGTERM or Ctrl-C while it waits for a browser stops the
    meshcat server it started (a signal that pyzmq's wait swallowed once left it waiting)."""
    import os
    import signal
    import sys
    import time

    psutil = pytest.importorskip("psutil")
    result.save(tmp_path / "run")
    proc = subprocess.Popen(
        [sys.executable, "-m", "pinadapt.cli", "play", str(tmp_path / "run"), "--speed", "0.05"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for _ in range(10):  # meshcat's own lines, then ours with the viewer's URL
            line = proc.stdout.readline()
            if "meshcat viewer:" in line or not line:
                break
        assert "meshcat viewer:" in line, (line, proc.stderr.read() if proc.poll() else "")
        time.sleep(1.0)  # playing
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children, "play started its meshcat server as a child process"
        os.kill(proc.pid, getattr(signal, signame))
        assert proc.wait(timeout=60) in (130, 143), proc.stderr.read()
        _, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, [p.cmdline() for p in alive]
    finally:
        if proc.poll() is None:
            proc.kill()
