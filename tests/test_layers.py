"""The packages are layered, and imports run one way: core -> strategy -> robot -> sim -> app.

Every module's imports (module level and inside functions) are read from its
source. A module may import its own layer and the layers below it, never one
above. Each outside library with a hardware or simulator flavour sits behind
one module (or, for MuJoCo, one package).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robot_tt", "strategy", "sim")

LAYERS = ("core", "strategy", "robot", "sim", "app")
"""Lowest first: a layer may import itself and those before it."""

LIBRARY_HOMES = {
    "mujoco": ("sim.",),
    "pinocchio": ("robot_tt.robot.kinematics",),
    "osqp": ("robot_tt.robot.ik",),
    "ruckig": ("robot_tt.robot.planner",),
    "filterpy": ("robot_tt.robot.tracking",),
    "numba": ("robot_tt.core.compiled",),
    "matplotlib": ("robot_tt.app.plots",),
    "gymnasium": ("sim.gym_env",),
    "tqdm": ("robot_tt.app.progress",),
    "ray": ("sim.cluster",),
    "example_robot_data": (),
}
"""Where each outside library may be imported (a prefix ending in '.' is a package)."""


def layer_of(module: str) -> str | None:
    """The layer of a project module, None for an outside one."""
    parts = module.split(".")
    if parts[0] == "strategy":
        return "strategy"
    if parts[0] == "sim":
        return "sim"
    if parts[0] != "robot_tt":
        return None
    if len(parts) == 1:
        return "core"  # the root: the version and the root exception
    if parts[1] in ("core", "robot", "app"):
        return parts[1]
    if parts[1] == "__main__":
        return "app"
    raise AssertionError(f"{module}: robot_tt's modules live in core, robot or app")


def modules() -> list[tuple[str, Path]]:
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found.append((".".join(parts), path))
    return found


def imports_of(path: Path, module: str) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the module's package
                base = module.split(".")
                if path.name != "__init__.py":
                    base = base[:-1]
                base = base[: len(base) - node.level + 1]
                names.append(".".join([*base, node.module] if node.module else base))
            elif node.module:
                names.append(node.module)
    return names


MODULES = modules()


def test_every_package_module_is_found() -> None:
    assert len(MODULES) > 40
    assert {layer_of(m) for m, _ in MODULES} == set(LAYERS)


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_imports_run_down_the_layers(module: str, path: Path) -> None:
    own = LAYERS.index(layer_of(module) or "")
    upward = [
        name
        for name in imports_of(path, module)
        if (layer := layer_of(name)) is not None and LAYERS.index(layer) > own
    ]
    assert not upward, f"{module} ({LAYERS[own]}) imports from a layer above: {upward}"


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_outside_libraries_stay_behind_their_module(module: str, path: Path) -> None:
    for name in imports_of(path, module):
        top = name.split(".")[0]
        if top not in LIBRARY_HOMES:
            continue
        homes = LIBRARY_HOMES[top]
        allowed = any(module.startswith(h) if h.endswith(".") else module == h for h in homes)
        assert allowed, f"{module} imports {top}, which only {homes or 'make_urdf'} may"


def test_the_checker_catches_an_upward_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from sim.world import TableWorld\n")
    names = imports_of(bad, "robot_tt.core.bad")
    assert names == ["sim.world"]
    assert LAYERS.index(layer_of(names[0]) or "") > LAYERS.index("core")
