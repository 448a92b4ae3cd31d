"""docs/world.md's worked example runs as written, and says what it gets.

The fenced blocks named by a file (```xml picker.urdf, ```toml pick.toml) are written to a
folder, the Python blocks run there in order in one namespace, and each line ``expression  #
value`` whose comment starts with a Python literal is checked against it.
"""

from __future__ import annotations

import ast
import os
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "world.md"
FENCE = re.compile(r"^```(\w+)(?: (\S+))?\n(.*?)^```$", re.S | re.M)


def blocks():
    return [(lang, name, body) for lang, name, body in FENCE.findall(DOC.read_text())]


def claimed(line: str):
    """``(expression, value)`` of a line ``expression  # value ...``, or None."""
    code, sep, comment = line.partition("  # ")
    code = code.strip()
    if (
        not sep
        or code.startswith("print(")
        or ("=" in code.replace("==", "") and not code.startswith("world."))
    ):
        return None
    try:
        ast.parse(code.strip(), mode="eval")
    except SyntaxError:
        return None
    comment = comment.strip()
    for text in (comment, comment.split(" ")[0].rstrip(":,")):
        try:
            return code.strip(), ast.literal_eval(text)
        except (ValueError, SyntaxError):
            continue
    return None


def test_the_worked_example_runs_and_says_what_it_gets(tmp_path, monkeypatch):
    pytest.importorskip("fcl")
    pytest.importorskip("trimesh")
    pytest.importorskip("pybullet")
    monkeypatch.chdir(tmp_path)
    found = blocks()
    assert {name for _, name, _ in found if name} == {"picker.urdf", "pick.toml"}
    for _, name, body in found:
        if name:
            (tmp_path / name).write_text(body)
    namespace: dict = {}
    checked = 0
    try:
        for lang, _, body in found:
            if lang != "python":
                continue
            exec(compile(body, f"{DOC.name} block", "exec"), namespace)
            for line in body.splitlines():
                claim = claimed(line)
                if claim is None:
                    continue
                expr, value = claim
                got = eval(expr, namespace)
                if isinstance(value, float):
                    assert got == pytest.approx(value, abs=6e-4), line
                else:
                    assert got == value, line
                checked += 1
    finally:
        if "world" in namespace:
            namespace["world"].close()
    assert checked >= 6
    assert os.path.isfile(tmp_path / "mug.stl")
    assert namespace["rgb"].shape == (240, 320, 3)
    assert namespace["position"] == pytest.approx([0.75, 0.0, 0.552], abs=6e-4)
    c = namespace["c"]
    assert (round(c.distance, 4), c.link_a) == (0.0382, "hand")
