"""Every example runs, in under a minute, from a clean folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _run(script: str, *args: str, cwd: Path) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("examples")


def test_paper_arm_example(workdir):
    out = _run("paper_arm.py", "out", cwd=workdir)
    assert "combined" in out and "direct" in out
    assert (workdir / "out" / "combined" / "arrays.npz").is_file()
    assert (workdir / "out" / "direct.png").stat().st_size > 10_000


def test_own_urdf_example(workdir):
    out = _run("own_urdf.py", "ur5_out", cwd=workdir)
    assert out.count(" ok: RMS error after the pickup") == 3


def test_read_result_example(workdir):
    if not (workdir / "out" / "combined").is_dir():
        _run("paper_arm.py", "out", cwd=workdir)
    out = _run("read_result.py", "out/combined", cwd=workdir)
    assert "law: combined | status: ok" in out
    assert "final estimate:" in out


def test_light_wrist_drives_example(workdir):
    out = _run("light_wrist_drives.py", cwd=workdir)
    bare, drives = (float(line.split("worst joint ")[1].split()[0]) for line in out.splitlines())
    assert bare > 0.02 > drives  # the bar of the defaults, missed bare, met with the drives


def test_realtime_loop_example(workdir):
    """The loop a user runs on the arm: it tracks, reads the payload off, measures each step,
    and a corrupted reading is held over (the step raised and advanced nothing) without ending
    the loop."""
    out = _run("realtime_loop.py", "--T", "3", "--fault", "2.0", cwd=workdir)
    lines = out.splitlines()
    assert lines[0].startswith("t = 2.000 s: NonFiniteError: q contains a non-finite value")
    assert "1500 samples" in lines[1] and "1 held" in lines[1]
    worst = float(lines[2].split("worst joint ")[1].split()[0])
    assert worst < 0.005  # direct with projection on UR5, 2 kg: ~7e-4 rad
    mass = float(lines[3].split(": ")[1].split()[0])
    assert abs(mass - 2.0) < 0.05
    assert lines[4].startswith("projections: ") and "out of time or work" in lines[4]
    out = _run("realtime_loop.py", "--T", "2", "--deadline", "1e-9", cwd=workdir)
    last = out.splitlines()[-1]
    assert last.startswith("deadline 0 us: ")
    misses = int(last.split(": ")[1].split()[0])
    assert misses > 0  # a 1 ns deadline: every binding projection is a miss
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "realtime_loop.py"), "--T", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "--T must be above 1.5 s" in proc.stderr
