"""URDF files: where the shipped and example-robot-data files are, building a Pinocchio model
from one with a diagnosis of what it got wrong, the checks Pinocchio's import leaves out
(mimic joints, impossible inertials), and chains written as URDF for tests and benchmarks.
"""

from __future__ import annotations

import importlib.metadata
import math
import os
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinadapt.errors import ParameterError, RobotLoadError


def robots_dir() -> Path:
    """The folder holding the shipped reference robots (installed copy, else the source tree)."""
    package = Path(__file__).resolve().parents[1]  # the installed pinadapt/
    candidates = (package / "robots", package.parents[1] / "robots")  # installed, source tree
    for candidate in candidates:
        if (candidate / "two_link.urdf").is_file():
            return candidate
    raise RobotLoadError(
        "the reference robots are missing: looked for two_link.urdf in "
        f"{candidates[0]} and {candidates[1]}"
    )


def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data package."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
        if path.is_dir():
            return path
    for env in ("EXAMPLE_ROBOT_DATA_DIR",):
        if os.environ.get(env) and Path(os.environ[env]).is_dir():
            return Path(os.environ[env])
    raise RobotLoadError(
        "example-robot-data is not installed (pip install example-robot-data), "
        "or set EXAMPLE_ROBOT_DATA_DIR to its robots/ folder"
    )


def chain_urdf(
    n: int,
    *,
    length: float = 0.3,
    mass: float = 1.0,
    axes: object = None,
    joint_type: str = "revolute",
    links: dict[int, str] | None = None,
    name: str = "chain",
) -> str:
    """URDF text of a serial chain of ``n`` links (``link1`` … ``link<n>``, joints ``joint1`` …),
    each a rod of ``length`` [m] and ``mass`` [kg] with its centre of mass half-way, joint axes
    cycling through ``axes`` (default z, y, y, x, …), for tests and benchmarks at any size.
    ``links`` replaces the ``<inertial>`` element of link k with the given XML (or '' for none).
    """
    if int(n) < 1:
        raise ParameterError(f"a chain has at least one link, got n = {n}")
    axes = ["0 0 1", "0 1 0", "0 1 0", "1 0 0"] if axes is None else list(axes)  # type: ignore[arg-type]
    links = links or {}
    I_rod = mass * length**2 / 12.0
    I_thin = max(1e-6 * mass, mass * 0.02**2 / 2.0)
    parts = [f'<robot name="{name}">', '<link name="base"/>']
    for k in range(1, int(n) + 1):
        inertial = links.get(
            k,
            f'<inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
            f'<inertia ixx="{I_rod}" iyy="{I_rod}" izz="{I_thin}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial>",
        )
        parts.append(f'<link name="link{k}">{inertial}</link>')
        parent = "base" if k == 1 else f"link{k - 1}"
        z = 0.0 if k == 1 else length
        parts.append(
            f'<joint name="joint{k}" type="{joint_type}"><parent link="{parent}"/>'
            f'<child link="link{k}"/><origin xyz="0 0 {z}"/><axis xyz="{axes[(k - 1) % len(axes)]}"/>'
            '<limit lower="-3.14" upper="3.14" effort="100" velocity="3"/></joint>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


def check_urdf(path: Path, name: str, locked: tuple[str, ...], check_inertia: bool) -> None:
    """What Pinocchio's URDF import accepts silently but a controller cannot use: mimic joints
    (imported as independent joints) and physically impossible links."""
    from lxml import etree

    root = etree.parse(str(path)).getroot()
    mimics = [
        (joint.get("name"), joint.find("mimic").get("joint"))
        for joint in root.iter("joint")
        if joint.find("mimic") is not None
        and joint.get("name") not in locked
        and joint.get("type") != "fixed"
    ]
    if mimics:
        which = ", ".join(f"{j!r} mimics {k!r}" for j, k in mimics)
        names = [j for j, _ in mimics]
        raise RobotLoadError(
            f"robot {name!r} has {len(mimics)} mimic joint(s) ({which}): Pinocchio would import "
            "each as an independent joint, which the robot does not have. Lock them "
            f"(load_robot(..., lock_joints={names!r}), or --lock {' '.join(names)}) or remove "
            "the coupling from the URDF"
        )
    if not check_inertia:
        return
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        ln = link.get("name")
        try:
            mass_el = inertial.find("mass")
            m = float(mass_el.get("value")) if mass_el is not None else 0.0
            el = inertial.find("inertia")
            keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            v = {k: float(el.get(k, 0.0)) if el is not None else 0.0 for k in keys}
        except (TypeError, ValueError) as exc:
            raise RobotLoadError(
                f"robot {name!r}: link {ln!r} has an <inertial> value that is not a number ({exc})"
            ) from None
        Ic = np.array(
            [
                [v["ixx"], v["ixy"], v["ixz"]],
                [v["ixy"], v["iyy"], v["iyz"]],
                [v["ixz"], v["iyz"], v["izz"]],
            ]
        )
        why = _inertia_problem(m, Ic)
        if why:
            raise RobotLoadError(
                f"robot {name!r}: link {ln!r} is not physically consistent: {why} (URDF "
                f"{str(path)!r}; load_robot(..., check_inertia=False) skips this check)"
            )


def _inertia_problem(m: float, Ic: np.ndarray) -> str:
    """Why (mass, inertia about the centre of mass) is not a mass distribution, or ''."""
    if not math.isfinite(m) or not np.isfinite(Ic).all():
        return f"mass {m!r} or inertia {Ic.tolist()} is not finite"
    if m < 0:
        return f"mass {m:g} kg < 0"
    lam = np.linalg.eigvalsh(Ic)
    tol = 1e-9 * max(float(np.abs(lam).max()), 1e-12)
    if lam[0] < -tol:
        return f"a principal moment of inertia is negative: {lam.tolist()} kg m²"
    a, b, c = lam
    if c > a + b + tol:
        return (
            f"principal moments {lam.tolist()} kg m² break the triangle inequality "
            f"({c:.6g} > {a:.6g} + {b:.6g})"
        )
    if m == 0 and lam[2] > tol:
        return f"mass 0 with a non-zero inertia {lam.tolist()} kg m²"
    return ""


def _diagnose_urdf(path: Path) -> str:
    """Why a URDF does not load, as precisely as yourdfpy and its XML parser can say."""
    from lxml import etree

    try:
        etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        line, col = exc.position
        return f"XML syntax error at line {line}, column {col}: {exc.msg}"
    try:
        import yourdfpy

        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        if not urdf.validate():
            return "; ".join(str(e) for e in urdf.errors)
    except Exception as exc:  # yourdfpy's own parse errors
        return f"{type(exc).__name__}: {exc}"
    return ""


def build_model(path: Path, name: str) -> pin.Model:
    model, exc, said = quietly(lambda: pin.buildModelFromUrdf(str(path)))
    if exc is None:
        if said.strip():  # the parser's warnings on a file that loads: passed on as they are
            sys.stderr.write(said)
        return model
    # what yourdfpy and the XML parser say first (line numbers, the element), else
    # urdfdom's own lines ("Error:   Joint [j] is of type REVOLUTE but ...")
    parser = [
        ln.split("Error:", 1)[1].strip()
        for ln in said.splitlines()
        if ln.strip().startswith("Error:") and "not initialized correctly" not in ln
    ]
    why = _diagnose_urdf(path) or "; ".join(parser) or str(exc)
    raise RobotLoadError(f"could not load URDF {str(path)!r}: {why}") from None


def quietly(fn):
    """(fn(), None, what it wrote to the C-level stderr) or (None, the exception, that text):
    urdfdom prints its parse errors to file descriptor 2, ahead of any Python error."""
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            try:
                result, exc = fn(), None
            except (RuntimeError, ValueError, OSError) as e:
                result, exc = None, e
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    return result, exc, text
