"""Import layering: the simulation core never imports its assembly, the CLI or GL.

core (``sim`` minus the layers below) <- ``components``, ``systems`` <- ``sim.assembly``
<- ``sim.viewer``, ``sim.commands``, ``sim.cli``, ``sim.bench``, ``sim.api`` (the Python
API: an entry point like the CLI). Checked on the source
(every import statement, lazy ones inside functions included).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOP = (
    "sim.assembly",
    "sim.viewer",
    "sim.commands",
    "sim.cli",
    "sim.bench",
    "sim.__main__",
    "sim.api",
    "sim.bake.behaviour",  # a bake's assembly: world + recorders
    "sim.bake.runner",  # and its Dask runner
)


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
    return out


def _under(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _sources():
    for pkg in ("sim", "systems", "components"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield _module(path), _imports(path)


def test_core_components_and_systems_never_import_upwards():
    bad = []
    for mod, imports in _sources():
        if _under(mod, TOP):
            continue
        forbidden = [*TOP, "moderngl", "glfw"]
        if mod.startswith("sim"):
            forbidden.append("systems")
        bad += [f"{mod} imports {i}" for i in sorted(imports) if _under(i, forbidden)]
    assert bad == []


def test_the_viewer_never_imports_the_commands():
    bad = [
        f"{mod} imports {i}"
        for mod, imports in _sources()
        if _under(mod, ["sim.viewer"])
        for i in imports
        if _under(i, ["sim.commands", "sim.cli"])
    ]
    assert bad == []
