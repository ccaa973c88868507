"""The package's layers import one way (docs/development.md, "Layers"): an ast walk over every module of src/viscompass.

Every ``import`` counts, also the ones inside functions. A module may import from its own layer or
below; packages that share a layer (the two compasses and the filter; ros and synthetic) never import
each other.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Bottom to top. A layer is a set of "units": a root module or a subpackage of ``viscompass``.
LAYERS: tuple[frozenset[str], ...] = (
    frozenset({"__init__", "errors", "inputs", "geometry", "camera", "images", "atomic", "progress", "parallel", "data"}),
    frozenset({"features", "orb_levels", "matching"}),
    frozenset({"absolute", "relative", "fusion"}),
    frozenset({"io"}),
    frozenset({"ros", "synthetic"}),
    frozenset({"evaluation"}),
    frozenset({"cli", "__main__"}),  # __main__: python -m viscompass
)
#: Modules that import optional middleware (cyclonedds, rclpy): imported where they are used.
MIDDLEWARE = {"viscompass.ros.dds", "viscompass.ros.dds_camera", "viscompass.ros.messages", "viscompass.ros.rclpy_node"}
#: Layers whose units import only themselves and the layers below (not each other).
INDEPENDENT = {2, 4}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _rank(unit: str) -> int:
    for rank, units in enumerate(LAYERS):
        if unit in units:
            return rank
    raise AssertionError(f"viscompass.{unit} is in no layer: add it to LAYERS (and to the layer list of docs/development.md)")


def _is_module(name: str) -> bool:
    path = SRC.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imports_of(path: Path) -> list[tuple[int, str]]:
    """``(line, absolute module)`` of every viscompass import in ``path``, relative ones resolved."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # from X import a: a may be a module of X (then it is what is imported) or a name in X
            found += [(node.lineno, f"{target}.{a.name}" if _is_module(f"{target}.{a.name}") else target) for a in node.names]
    return [(line, t) for line, t in found if t == "viscompass" or t.startswith("viscompass.")]


def violations() -> list[str]:
    out = []
    for path in sorted((SRC / "viscompass").rglob("*.py")):
        here = _unit(_module_name(path))
        rank = _rank(here)
        for line, target in imports_of(path):
            there = _unit(target) if target != "viscompass" else "__init__"
            if there == here:
                continue
            other = _rank(there)
            if other > rank or (other == rank and rank in INDEPENDENT):
                out.append(f"{path.relative_to(SRC)}:{line} imports {target} (layer {other} from layer {rank})")
    return out


def test_layers_import_one_way() -> None:
    assert violations() == []


def test_the_library_imports_its_own_modules_at_the_top() -> None:
    """Only the CLI defers imports (to start fast), and the library defers only the modules that need
    optional middleware; the library's other dependencies are visible at the top."""
    hidden = []
    for path in sorted((SRC / "viscompass").rglob("*.py")):
        if _unit(_module_name(path)) == "cli":
            continue
        found = set(imports_of(path))
        tree = ast.parse(path.read_text(encoding="utf-8"))
        deferred = {
            sub.lineno
            for node in ast.walk(tree)
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            for sub in ast.walk(node)
            if isinstance(sub, ast.Import | ast.ImportFrom)
        }
        hidden += [
            f"{path.relative_to(SRC)}:{line} imports {target} inside a function"
            for line, target in sorted(found)
            if line in deferred and target not in MIDDLEWARE
        ]
    assert hidden == []


def test_every_unit_has_a_layer() -> None:
    units = {_unit(_module_name(p)) for p in (SRC / "viscompass").rglob("*.py")}
    for unit in units:
        _rank(unit)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from ..cli import main\n", "imports viscompass.cli"),
        ("def f():\n    from viscompass.relative import tracker\n", "imports viscompass.relative"),
    ],
)
def test_the_walk_finds_upward_and_sideways_imports(
    tmp_path: Path, source: str, expected: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = tmp_path / "viscompass" / "absolute"
    fake.mkdir(parents=True)
    (tmp_path / "viscompass" / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "bad.py").write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "SRC", tmp_path)
    assert any(expected in v for v in violations())
