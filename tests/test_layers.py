"""The layers of src/pinadapt, read from every import (a deferred one inside a function counts):
each folder imports only from the folders below it, so that the code that runs on an arm
(``control/``, ``arm/``) imports nothing of simulation, studies, identification or the faces;
no module imports another's private name; no import cycle; and ``import pinadapt``, making a
controller and stepping it load none of the heavy optional packages."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "pinadapt"

#: the layers from the bottom up; a module may import its own layer and the ones before it
LAYERS = (
    ("base", ("errors", "validation", "results", "interrupts")),
    ("model", ("model",)),
    ("control", ("control",)),
    ("arm", ("arm",)),
    ("sim", ("sim",)),
    ("viz", ("viz",)),
    ("identify", ("identify",)),
    ("study", ("study",)),
    ("top", ()),  # the package's own namespace: the public API, re-exported
    ("cli", ("cli",)),
)
#: what a layer may import besides the layers below it (the arm layer sits beside simulation,
#: not on it: it may import neither simulation nor anything above the control core)
FORBIDDEN = {"arm": {"sim", "viz", "identify", "study", "cli"}}
HEAVY = ("matplotlib", "mujoco", "meshcat", "dask", "distributed")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "top"
    for name, heads in LAYERS:
        if parts[1] in heads:
            return name
    raise AssertionError(f"{module} is in no layer: add its folder to LAYERS")


def imports_of(module: str) -> list[tuple[str, str, int]]:
    """(imported pinadapt module, imported name or '', line) of every import in ``module``."""
    path = MODULES[module]
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] != "pinadapt":
                continue
            for alias in node.names:
                full = f"{source}.{alias.name}"
                if full in MODULES:  # from package import module
                    out.append((full, "", node.lineno))
                else:
                    out.append((source, alias.name, node.lineno))
        elif isinstance(node, ast.Import):
            out += [
                (a.name, "", node.lineno) for a in node.names if a.name.split(".")[0] == "pinadapt"
            ]
    return out


def test_every_module_is_in_a_layer_and_every_folder_is_a_layer():
    for module in MODULES:
        layer_of(module)
    folders = {
        p.name for p in SRC.iterdir() if p.is_dir() and p.name not in ("__pycache__", "robots")
    }
    assert folders <= {h for _, heads in LAYERS for h in heads}, folders


def layer_violations() -> list[str]:
    rank = {name: k for k, (name, _) in enumerate(LAYERS)}
    wrong = []
    for module in MODULES:
        here = layer_of(module)
        for target, _, line in imports_of(module):
            there = layer_of(target)
            if rank[there] > rank[here] or there in FORBIDDEN.get(here, ()):
                wrong.append(f"{module}:{line} ({here}) imports {target} ({there})")
    return wrong


def test_each_layer_imports_only_the_layers_below_it():
    wrong = layer_violations()
    assert not wrong, "\n".join(wrong)


def test_the_control_core_and_the_arm_layer_import_no_simulation_study_or_face():
    above = {"sim", "viz", "identify", "study", "cli", "top"}
    wrong = [
        f"{module}:{line} imports {target}"
        for module in MODULES
        if layer_of(module) in ("control", "arm")
        for target, _, line in imports_of(module)
        if layer_of(target) in above
    ]
    assert not wrong, "\n".join(wrong)


def test_no_module_imports_another_modules_private_name():
    wrong = [
        f"{module}:{line} imports {name} from {target}"
        for module in MODULES
        for target, name, line in imports_of(module)
        if target != module
        and (
            (name.startswith("_") and not name.startswith("__"))
            or any(p.startswith("_") for p in target.split("."))
        )
    ]
    assert not wrong, "\n".join(wrong)


def test_no_module_reads_a_private_attribute_of_another_module():
    wrong = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text())
        bound = {}  # local name -> pinadapt module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                for a in node.names:
                    if f"{node.module}.{a.name}" in MODULES:
                        bound[a.asname or a.name] = f"{node.module}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in MODULES and a.asname:
                        bound[a.asname] = a.name
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in bound
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                wrong.append(f"{module}:{node.lineno} reads {bound[node.value.id]}.{node.attr}")
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    graph = {m: {t for t, _, _ in imports_of(m) if t in MODULES and t != m} for m in MODULES}
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, "import cycles: " + "; ".join(", ".join(c) for c in cycles)


def test_the_checks_see_a_deferred_import_that_breaks_a_rule(tmp_path, monkeypatch):
    """A control module that reached into simulation inside a function body, or an arm module
    that imported the simulation, is caught."""
    for name, body in (
        ("control._probe", "def f():\n    from pinadapt.sim.reference import MultiSine\n"),
        ("arm._probe", "import pinadapt.sim.engines\n"),
    ):
        path = tmp_path / f"{name}.py"
        path.write_text(body)
        monkeypatch.setitem(MODULES, f"pinadapt.{name}", path)
    found = layer_violations()
    assert any(w.startswith("pinadapt.control._probe:2 (control)") for w in found), found
    assert any(w.startswith("pinadapt.arm._probe:1 (arm)") for w in found), found


@pytest.mark.parametrize("law", ["direct", "combined-robust"])
def test_making_and_stepping_a_controller_loads_no_heavy_package(law):
    code = (
        "import sys, numpy as np, pinadapt as pa\n"
        f"c = pa.make_controller({law!r}, urdf='ur5', adaptation='projection')\n"
        "q = c.params.robot.q_reference\n"
        "z = np.zeros(q.size)\n"
        "for k in range(3):\n"
        "    c.step(k * c.dt, q, z, q, z, z)\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
