"""Every Python block of the documentation and the README runs: each page's blocks in order,
in one namespace, in a scratch folder, as a reader would paste them.

A block may lean on what its page says around it (a ``driver``, the state ``q`` of the step it
shows); the page's ``CONTEXT`` below defines exactly that, before the block, and nothing the
block itself names. Where a block runs a study of minutes or reaches for hardware, ``SHORTER``
shortens or redirects it by exact substitutions (each must still match the page: a page that
changes fails here until its entry does); what the block calls is what runs. A new page's
blocks run as they are."""

from __future__ import annotations

import os
import re
import textwrap
from pathlib import Path

import pytest
from _running import stalled

import pinadapt as pa

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def _pages() -> dict[str, list[str]]:
    out = {"README.md": FENCE.findall((ROOT / "README.md").read_text())}
    for path in sorted(DOCS.rglob("*.md")):
        rel = path.relative_to(DOCS).as_posix()
        if rel.startswith(("_build/", "jupyter_execute/")):
            continue
        blocks = FENCE.findall(path.read_text())
        if blocks:
            out[rel] = blocks
    return out


PAGES = _pages()

_STATE = """
import numpy as np
_r = {robot}
q = _r.q_reference.copy(); dq = np.full(_r.nv, 0.1); ddq = np.full(_r.nv, 0.05)
q_d = q.copy(); dq_d = np.zeros(_r.nv); ddq_d = np.zeros(_r.nv)
v = dq.copy(); dv = ddq.copy(); s = np.full(_r.nv, 0.01); t = 0.0
"""

_DRIVER = """
import numpy as np
import pinadapt as pa
from pinadapt.sim.realism import arm_reference
robot = pa.load_robot("ur5")
DT, n = 1e-3, 300
q0 = robot.q_reference.copy()
Q_d, dQ_d, ddQ_d = arm_reference(robot, base=q0).sample(robot, np.arange(n) * DT)

class _Driver:  # the arm's driver the page's loop talks to: the plant stepped one period
    def __init__(self):
        import pinocchio as pin
        self.pin, self.m = pin, robot.model
        self.d, self.q, self.dq = robot.model.createData(), q0.copy(), np.zeros(robot.nv)
    def read(self):
        return self.q.copy(), self.dq.copy()
    def write(self, tau):
        for _ in range(4):
            a = self.pin.aba(self.m, self.d, self.q, self.dq, tau)
            self.dq = self.dq + 0.25 * DT * a
            self.q = self.pin.integrate(self.m, self.q, 0.25 * DT * self.dq)

driver = _Driver()
"""

_MY_ARM = """
from pathlib import Path
_urdf = Path({two_link!r}).read_text().replace("</robot>", '''
  <joint name="gripper_joint" type="prismatic">
    <parent link="tool"/><child link="finger"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <link name="finger">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0"
      iyz="0"/></inertial>
  </link>
</robot>''')
Path("path/to").mkdir(parents=True, exist_ok=True)
Path("path/to/my_arm.urdf").write_text(_urdf)
"""

#: page -> {block index: code run before that block}
CONTEXT = {
    "README.md": {0: _MY_ARM.format(two_link=str(ROOT / "robots" / "two_link.urdf"))},
    "guide/controllers.md": {
        0: _STATE.format(robot='__import__("pinadapt").load_robot("panda_arm")'),
        1: _DRIVER,
    },
    "guide/robots.md": {
        0: _MY_ARM.format(two_link=str(ROOT / "robots" / "two_link.urdf"))
        + _STATE.format(robot='__import__("pinadapt").load_robot("two-link")'),
        1: _STATE.format(robot="panda"),
    },
    "guide/identification.md": {
        0: """
import pinadapt as pa
from pinadapt.identify.identification import simulated_log
from pinadapt.identify.logs import write_bag
from pinadapt.sim.realism import arm_reference
_ur5 = pa.load_robot("ur5")
_log, _ = simulated_log(_ur5, arm_reference(_ur5), T=12.0)  # the arm's log, as a bag
write_bag(_log, "run_bag")
""",
    },
    "guide/playback.md": {
        0: """
import pinadapt as pa
from pinadapt.sim import simulate
result = simulate(pa.make_controller("direct", "two-link"), T=0.6)
result.save("run1")
""",
    },
}

#: page -> [(text in the page, what runs instead)]
SHORTER = {
    "guide/arm.md": [
        ('pa.load_robot("fr3.urdf")', "pa.load_robot(_fr3.urdf_path)"),  # franka-sim's FR3
        ('FrankaArm("172.16.0.2", robot)', 'FrankaArm("127.0.0.1", robot)'),
        ("T=10.0", "T=1.0"),
    ],
    "guide/bench.md": [
        ('bench("ur5", seeds=3, T=10.0,', 'bench("ur5", seeds=1, T=1.5, laws=["pd"], jobs=1,'),
    ],
    "guide/study.md": [
        ('reproduce("results", figures=[5, 6])', 'reproduce("results", figures=[5], T=2.0)'),
        ('study.results["fig06_i"]', 'study.results["fig05_i"]'),
    ],
    "guide/sweeps.md": [
        ('"T": 8.0', '"T": 0.5'),
        ("[0.25, 0.5, 1, 2, 4]", "[0.5, 1]"),
        ("[5, 10, 20, 30, 40]", "[10]"),
        ('"n": 100', '"n": 2'),
        ('{"law": "direct", "T": 5.0}', '{"law": "direct", "T": 0.5}'),
        ('Client("tcp://scheduler:8786")', "Client(processes=False, n_workers=1)"),
    ],
    "guide/identification.md": [
        ('design_excitation("ur5")', 'design_excitation("ur5", starts=1, maxiter=5)'),
    ],
    "guide/simulation.md": [("T=20, q0", "T=3, q0"), ("scenario=sc, T=8)", "scenario=sc, T=2)")],
    "getting-started.md": [("T=8.0", "T=2.0")],
}


def _source(page: str, k: int, block: str) -> str:
    for old, new in SHORTER.get(page, []):
        if old in block:
            block = block.replace(old, new)
    return textwrap.dedent(CONTEXT.get(page, {}).get(k, "")) + "\n" + block


@pytest.mark.parametrize("page", sorted(PAGES))
def test_every_python_block_of_the_page_runs(page, tmp_path, monkeypatch):
    for old, _ in SHORTER.get(page, []):  # every substitution still matches its page
        assert any(old in b for b in PAGES[page]), f"{page} no longer has {old!r}"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "robots").symlink_to(ROOT / "robots")  # a path the page gives from the root
    namespace: dict = {"__name__": "__docs__"}
    cleanup = []
    if page == "guide/arm.md":
        from pinadapt.sim.franka_sim import FrankaSim, franka_sim_python

        if franka_sim_python() is None:
            pytest.skip("franka-sim is not installed (see tests/test_franka.py)")
        sim = FrankaSim().__enter__()
        cleanup.append(lambda: sim.__exit__(None, None, None))
        namespace["_fr3"] = sim.robot
    if page == "guide/sweeps.md":
        pytest.importorskip("distributed")
    try:
        for k, block in enumerate(PAGES[page]):
            code = _source(page, k, block)
            for attempt in range(3):  # a run on franka-sim a stall of the machine ended: again
                try:
                    exec(compile(code, f"{page} block {k + 1}", "exec"), namespace)
                except pa.ArmError as exc:
                    if attempt < 2 and stalled(exc):
                        continue
                    raise AssertionError(f"{page}, block {k + 1} raised {exc!r}") from exc
                except Exception as exc:
                    raise AssertionError(f"{page}, block {k + 1} raised {exc!r}") from exc
                break
    finally:
        vis = namespace.get("vis")
        if vis is not None:  # playback: the viewer's server this block started
            from pinadapt.viz import playback

            playback._close(vis)
        for c in cleanup:
            c()
        os.chdir(ROOT)
