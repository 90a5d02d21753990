"""franka-sim, a MuJoCo server that speaks a Franka's protocol (the FCI's, through libfranka),
as a rehearsal arm for :class:`~pinadapt.arm.FrankaArm` and for the tests.

franka-sim (PyPI) pins its own NumPy, so it lives in a virtual environment of its own:
``python -m venv VENV && VENV/bin/pip install franka-sim==1.1.7``; :func:`franka_sim_python`
finds it (``$FRANKA_SIM_PYTHON``, else ``.ci/franka-sim/bin/python`` in the source tree).
:class:`FrankaSim` builds the FR3 MJCF from the FR3 URDF franka-sim ships, through
:func:`~pinadapt.sim.engines.mujoco_mjcf` (with drive armature, damping and friction, and an
optional payload on the flange), and serves it on loopback with the FCI's communication
constraints and motion limits enforced. franka-sim compensates the weight of every body of its
model, as the FCI compensates the arm's; a payload's weight is left uncompensated here, as a
real unknown load's would be.
"""

from __future__ import annotations

import os
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from pinadapt.errors import ArmError, ParameterError
from pinadapt.model.loading import load_robot
from pinadapt.sim.engines import mujoco_mjcf

__all__ = ["FR3_DRIVES", "FR3_HOME", "FrankaSim", "franka_sim_python"]

#: the FR3 drives as the rehearsal models them: armature [kg m²] (the rotors' reflected
#: inertia), viscous damping [N·m s/rad] and dry friction [N·m] per joint (franka-sim's own
#: FR3 model carries drive armature, damping and friction of this size; the values are ours)
FR3_DRIVES = {
    "armature": (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05),
    "damping": (1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5),
    "friction": (0.2, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1),
}

#: the FR3's home posture [rad] (franka-sim's, and Franka's examples')
FR3_HOME = (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398)

#: franka-sim's command port (libfranka's, fixed)
PORT = 1337

_SERVER = r"""
import os, sys, logging
import franka_sim.mujoco_franka_sim as mfs
from franka_sim import FrankaSimServer

_build = mfs.build_model

def build_model(*args, **kwargs):
    import mujoco
    model, prefix = _build(*args, **kwargs)
    for name in filter(None, os.environ.get("PINADAPT_UNCOMPENSATED", "").split(",")):
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if i < 0:
            sys.exit(f"no body {name!r} in the model")
        model.body_gravcomp[i] = 0.0
    return model, prefix

mfs.build_model = build_model
logging.basicConfig(level=logging.WARNING)
server = FrankaSimServer(host="127.0.0.1", enable_gripper=False,
                         enforce_comm_constraints=True, enforce_motion_limits=True)
try:
    server.start()
finally:
    server.stop()
"""


def franka_sim_python() -> Path | None:
    """The Python of franka-sim's virtual environment, or None when there is none."""
    env = os.environ.get("FRANKA_SIM_PYTHON")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[3] / ".ci" / "franka-sim" / "bin" / "python")
    for c in candidates:
        if c.is_file():
            return c
    return None


def _fr3_urdf(python: Path) -> Path:
    out = subprocess.run(
        [str(python), "-c", "import franka_sim, pathlib; "
         "print(pathlib.Path(franka_sim.__file__).parent / 'models' / 'fr3.urdf')"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    path = Path(out.stdout.strip())
    if out.returncode != 0 or not path.is_file():
        raise ParameterError(f"franka-sim at {python} has no FR3 URDF: {out.stderr.strip()}")
    return path


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


class FrankaSim:
    """franka-sim serving an FR3 on 127.0.0.1 while the ``with`` block runs.

    ``payload``: a :class:`~pinadapt.Payload` on the flange (its centre of mass in the flange's
    frame), whose weight the server does not compensate; ``drives``: armature, damping and
    friction per joint (default :data:`FR3_DRIVES`); ``python``: franka-sim's Python (default
    :func:`franka_sim_python`). ``robot`` (after entering) is the FR3 as the controllers should
    see it: franka-sim's URDF with the drives' armature, and no payload. ``log`` is the server's
    output file."""

    def __init__(self, payload=None, *, drives: dict | None = None, python=None) -> None:
        self.python = Path(python) if python else franka_sim_python()
        if self.python is None:
            raise ParameterError(
                "franka-sim is not installed: python -m venv .ci/franka-sim && "
                ".ci/franka-sim/bin/pip install franka-sim==1.1.7 (or set $FRANKA_SIM_PYTHON)"
            )
        self.payload = payload
        self.drives = {**FR3_DRIVES, **(drives or {})}
        self._proc = None
        self._dir = None
        self.robot = None
        self.log = None

    def __enter__(self) -> FrankaSim:
        if _listening(PORT):
            raise ArmError(
                f"something already listens on 127.0.0.1:{PORT}: stop it first",
                cause="port_busy",
            )
        self._dir = tempfile.TemporaryDirectory(prefix="pinadapt-franka-sim-")
        folder = Path(self._dir.name)
        urdf = _fr3_urdf(self.python)
        self.robot = load_robot(urdf, armature=list(self.drives["armature"]))
        xml = mujoco_mjcf(
            self.robot,
            damping=self.drives["damping"],
            friction=self.drives["friction"],
            payload=self.payload,
            body="link8" if self.payload is not None else None,
        )
        (folder / "fr3.xml").write_text(xml)
        (folder / "serve.py").write_text(_SERVER)
        env = {
            **os.environ,
            "FR3_MJCF": str(folder / "fr3.xml"),
            "PINADAPT_UNCOMPENSATED": "payload" if self.payload is not None else "",
        }
        env.pop("PYTHONPATH", None)
        self.log = folder / "server.log"
        with open(self.log, "w") as log:
            self._proc = subprocess.Popen(
                [str(self.python), str(folder / "serve.py")],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        deadline = time.monotonic() + 60.0
        while not _listening(PORT):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                text = self.log.read_text()[-2000:]
                self.__exit__(None, None, None)
                raise ArmError(f"franka-sim did not start: {text}", cause="server")
            time.sleep(0.1)
        return self

    def home(self) -> None:
        """The arm recovered from any reflex and moved back to :data:`FR3_HOME`: what each run
        of a benchmark or a test starts from."""
        from pinadapt.arm.franka import FrankaArm

        for attempt in range(3):  # a move a stalled machine broke is recovered and tried again
            arm = FrankaArm("127.0.0.1", self.robot)
            try:
                arm.connect()
                arm.recover()
                arm.move_to(FR3_HOME, speed=0.3 / (attempt + 1))
                return
            except ArmError:
                if attempt == 2:
                    raise
            finally:
                arm.stop()

    def kill(self) -> None:
        """Kill the server at once (a lost connection, for the tests)."""
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait(timeout=10)

    def __exit__(self, *exc) -> None:
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        deadline = time.monotonic() + 20.0
        while proc is not None and _listening(PORT) and time.monotonic() < deadline:
            time.sleep(0.1)
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None
