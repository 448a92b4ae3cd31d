"""The layer rule of pyoppt/layers.py: no module imports from a higher layer or a plugin."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from pyoppt.layers import LAYERS, PACKAGE_INIT_LAYER

PACKAGE = Path(__file__).resolve().parents[1] / "pyoppt"
PLUGINS = ("pyoppt_classic", "pyoppt_movo", "pyoppt_example")


def _part(dotted: str) -> str | None:
    parts = dotted.split(".")
    return parts[1] if parts[0] == "pyoppt" and len(parts) > 1 else None


def _layer_of(path: Path) -> tuple[str, int]:
    rel = path.relative_to(PACKAGE).with_suffix("")
    if rel.parts == ("__init__",):
        return "pyoppt", PACKAGE_INIT_LAYER
    part = rel.parts[0]
    assert part in LAYERS, f"{path}: pyoppt/{part} is in no layer of pyoppt/layers.py"
    return part, LAYERS[part]


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module ``path`` imports, anywhere in it (functions included), as absolute names."""
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import; use pyoppt.<layer>"
            base = node.module or ""
            out.append((node.lineno, base))
            if base == "pyoppt":  # from pyoppt import <part>
                out += [(node.lineno, f"pyoppt.{a.name}") for a in node.names]
    return out


MODULES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_higher_layer_or_a_plugin(path):
    part, rank = _layer_of(path)
    for line, name in _imports(path):
        top = name.split(".")[0]
        assert top not in PLUGINS, f"pyoppt/{path.relative_to(PACKAGE)}:{line} imports {name}"
        target = _part(name)
        if target is None or target not in LAYERS:
            continue
        assert LAYERS[target] <= rank, (
            f"pyoppt/{path.relative_to(PACKAGE)}:{line}: {part} (layer {rank}) imports {name} "
            f"({target}, layer {LAYERS[target]})"
        )
        assert {part, target} != {"solvers", "world"}, (
            f"pyoppt/{path.relative_to(PACKAGE)}:{line}: {part} imports {name}: solvers and "
            "the world share a layer and must not depend on each other"
        )


def test_every_part_of_the_package_has_a_layer_and_a_docstring():
    for entry in sorted(PACKAGE.iterdir()):
        if entry.name.startswith("_") or entry.name == "__pycache__":
            continue
        name = entry.stem
        assert name in LAYERS, f"pyoppt/{entry.name} has no layer in pyoppt/layers.py"
        init = entry / "__init__.py" if entry.is_dir() else entry
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc) > 40, f"{init} needs a docstring saying what the layer is"


def test_the_rule_catches_an_upward_import(tmp_path):
    # the checker itself: a contracts module importing the runner is an error
    bad = PACKAGE / "contracts" / "_probe_upward.py"
    bad.write_text('"""probe"""\nfrom pyoppt.running.runner import run\n')
    try:
        with pytest.raises(AssertionError, match="contracts .layer 0. imports pyoppt.running"):
            test_no_module_imports_a_higher_layer_or_a_plugin(bad)
    finally:
        bad.unlink()
