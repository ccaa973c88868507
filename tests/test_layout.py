"""The tests mirror the package: ``tests/<package>/test_<module>.py`` tests ``viscompass.<package>.<module>``,
``tests/cli/test_<module>.py`` a module of ``viscompass.cli`` (``test_main.py``: the parser
and error handling of ``cli/__init__.py``), shared helpers live in ``tests/support``, and no test module
imports another test module nor names a fixture ``test_*``.

``python tests/test_layout.py`` prints the modules of ``src/viscompass`` without a mirrored test file
(tested indirectly, through other modules' tests, or not at all).
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
PACKAGE = TESTS.parent / "src" / "viscompass"

# Whole-project tests that mirror no single module.
ALLOWED = {
    "test_layout.py",
    "test_examples.py",
    "test_doctests.py",
    "test_layers.py",
    "test_readme.py",
    "cli/test_structure.py",
}


def _rel(path: Path) -> str:
    return path.relative_to(TESTS).as_posix()


def all_test_files() -> list[Path]:
    return sorted(p for p in TESTS.rglob("test_*.py") if "__pycache__" not in p.parts)


def all_python_files() -> list[Path]:
    return sorted(p for p in TESTS.rglob("*.py") if "__pycache__" not in p.parts)


def src_modules() -> list[str]:
    """Modules of the package as paths below ``src/viscompass`` without ``.py`` (``ros/bags``); a
    package's ``__init__`` counts (as ``cli``, ``data``) when it defines functions or classes, not
    when it only re-exports; ``__main__`` is left out."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        if rel.name == "__main__":
            continue
        if rel.name == "__init__":
            tree = ast.parse(path.read_text(encoding="utf-8"))
            if rel.parent == Path(".") or not any(isinstance(n, ast.FunctionDef | ast.ClassDef) for n in tree.body):
                continue
            rel = rel.parent
        out.append(rel.as_posix())
    return out


def mirrored_module(test_file: Path) -> str | None:
    """The module ``test_file`` mirrors (a path as :func:`src_modules` gives it), or None."""
    rel = Path(_rel(test_file))
    name = rel.stem.removeprefix("test_")
    if rel.parts[0] == "cli":
        if len(rel.parts) != 2:
            return None
        target = "cli" if name == "main" else f"cli/{name}"
    else:
        target = (rel.parent / name).as_posix()
        if target == "cli":  # the CLI's own tests are in tests/cli
            return None
    return target if target in src_modules() else None


def unmirrored_modules() -> list[str]:
    covered = {mirrored_module(p) for p in all_test_files()}
    return [m for m in src_modules() if m not in covered]


def test_every_test_file_mirrors_a_module() -> None:
    problems = []
    for path in all_test_files():
        rel = _rel(path)
        if rel in ALLOWED or mirrored_module(path):
            continue
        if rel.startswith("support/"):
            problems.append(f"tests/{rel}: tests/support holds helpers, not tests")
        elif rel.startswith("cli/"):
            problems.append(
                f"tests/{rel} mirrors no CLI module: name it after a src/viscompass/cli/*.py module "
                "(tests/cli/test_main.py for cli/__init__.py)"
            )
        else:
            expected = (Path(rel).parent / Path(rel).stem.removeprefix("test_")).as_posix()
            problems.append(f"tests/{rel} mirrors no module: there is no src/viscompass/{expected}.py (nor such a package)")
    assert not problems, "move these tests to the file of the module they exercise:\n" + "\n".join(problems)


def _imported_modules(tree: ast.AST, package: str) -> list[str]:
    """Every module an import statement (lazy ones too) names, dotted and absolute."""
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            names.append(base)
            names += [f"{base}.{a.name}" for a in node.names]  # `from tests.x import test_y` names a module
    return names


def test_no_test_module_imports_another_test_module() -> None:
    problems = []
    for path in all_python_files():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        package = ".".join(("tests", *Path(_rel(path)).parent.parts))
        for name in sorted(set(_imported_modules(tree, package))):
            parts = name.split(".")
            if any(part.startswith("test_") for part in parts) or parts[-1] == "conftest":
                problems.append(f"tests/{_rel(path)} imports {name}")
    assert not problems, "helpers go to tests/support, fixtures to conftest.py files:\n" + "\n".join(problems)


def _is_fixture(decorator: ast.expr) -> bool:
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    return (isinstance(target, ast.Attribute) and target.attr == "fixture") or (
        isinstance(target, ast.Name) and target.id == "fixture"
    )


def test_no_fixture_is_named_like_a_test() -> None:
    problems = []
    for path in all_python_files():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
                and node.name.startswith("test")
                and any(_is_fixture(d) for d in node.decorator_list)
            ):
                problems.append(f"tests/{_rel(path)}: fixture {node.name}")
    assert not problems, "fixtures named like tests (pytest collects test* names):\n" + "\n".join(problems)


def test_the_layout_checks_can_fail() -> None:
    """The rules of the checks above, on names that keep and break them."""
    assert mirrored_module(TESTS / "ros" / "test_bags.py") == "ros/bags"
    assert mirrored_module(TESTS / "synthetic" / "hall" / "test_scene.py") == "synthetic/hall/scene"
    assert mirrored_module(TESTS / "cli" / "test_main.py") == "cli"
    assert mirrored_module(TESTS / "io" / "test_bags.py") is None  # bags moved to ros
    assert mirrored_module(TESTS / "test_cli.py") is None
    assert mirrored_module(TESTS / "cli" / "test_map_cmd.py") == "cli/map_cmd"
    assert mirrored_module(TESTS / "cli" / "test_bad_input.py") is None
    assert mirrored_module(TESTS / "cli" / "test_options.py") == "cli/options"
    assert mirrored_module(TESTS / "cli" / "test_parsing.py") is None  # there is no cli/parsing.py
    source = "from tests.ros.test_node import image_message_of\nfrom .test_x import y\nimport tests.support.bags\n"
    assert [n for n in _imported_modules(ast.parse(source), "tests.absolute") if "test_" in n] == [
        "tests.ros.test_node",
        "tests.ros.test_node.image_message_of",
        "tests.absolute.test_x",
        "tests.absolute.test_x.y",
    ]
    fixture = ast.parse("@pytest.fixture(scope='module')\ndef test_set(): ...\n").body[0]
    assert any(_is_fixture(d) for d in fixture.decorator_list)  # type: ignore[attr-defined]


if __name__ == "__main__":
    print("modules of src/viscompass without a mirrored test file:")
    for module in unmirrored_modules():
        print(f"  {module}")
