"""The CLI stays thin: command modules do not import each other, functions stay short."""

from __future__ import annotations

import ast
from pathlib import Path

import viscompass.cli

CLI = Path(viscompass.cli.__file__).parent
MAX_LINES = 60


def _modules() -> dict[str, ast.Module]:
    return {p.stem: ast.parse(p.read_text(encoding="utf-8")) for p in sorted(CLI.glob("*.py"))}


def _imported_cli_modules(tree: ast.Module) -> set[str]:
    """Names of sibling modules imported (``from . import x``, ``from .x import y``, absolute forms)."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level == 1:
                out.update([module.split(".")[0]] if module else [a.name for a in node.names])
            elif node.level == 0 and module.startswith("viscompass.cli"):
                rest = module[len("viscompass.cli") :].lstrip(".")
                out.update([rest.split(".")[0]] if rest else [a.name for a in node.names])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[2] for a in node.names if a.name.startswith("viscompass.cli."))
    return out


def test_there_are_command_modules() -> None:
    assert len([name for name in _modules() if name.endswith("_cmd")]) >= 10


def test_no_command_module_imports_another_command_module() -> None:
    offenders = {
        name: sorted(m for m in _imported_cli_modules(tree) if m.endswith("_cmd"))
        for name, tree in _modules().items()
        if name.endswith("_cmd")
    }
    assert {k: v for k, v in offenders.items() if v} == {}


def test_the_shared_cli_modules_import_no_command_module() -> None:
    for name, tree in _modules().items():
        if not name.endswith("_cmd") and name not in ("__init__", "__main__"):
            assert not any(m.endswith("_cmd") for m in _imported_cli_modules(tree)), name


def test_no_function_in_the_cli_is_longer_than_60_lines() -> None:
    long = [
        f"{name}.{node.name}: {node.end_lineno - node.lineno + 1} lines"
        for name, tree in _modules().items()
        for node in ast.walk(tree)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > MAX_LINES
    ]
    assert long == []


def test_the_import_walk_sees_sibling_imports() -> None:
    tree = ast.parse(
        "from . import a_cmd\nfrom .b_cmd import f\nfrom viscompass.cli.c_cmd import g\nimport viscompass.cli.d_cmd\n"
    )
    assert _imported_cli_modules(tree) == {"a_cmd", "b_cmd", "c_cmd", "d_cmd"}
