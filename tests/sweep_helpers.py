"""Test helpers shared by the sweep tests of both backends."""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

from pyoppt.running.recording import read_jsonl

EXAMPLE = Path(__file__).resolve().parents[1] / "plugins" / "example"
TIGER = str(EXAMPLE / "problems" / "tiger.toml")  # the example package's Tiger: small and fast


def example_env(tmp_path: Path) -> dict:
    """The environment of a command whose processes, a sweep's workers too, find the example
    package's Tiger through an entry point whether pyoppt-example is installed or not: a
    dist-info naming its plugin module, and the package's source, on PYTHONPATH. (An installed
    pyoppt-example names the same module, which is registered once.)"""
    site = tmp_path / "example-site"
    info = site / "pyoppt_example-0.2.0.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pyoppt-example\nVersion: 0.2.0\n")
    (info / "entry_points.txt").write_text("[pyoppt]\nexample = pyoppt_example.plugin\n")
    path = [str(site), str(EXAMPLE)] + [p for p in [os.environ.get("PYTHONPATH")] if p]
    return dict(os.environ, PYTHONPATH=os.pathsep.join(path))


def busy_worker(runs: Path) -> dict | None:
    """The status of the first combination under ``runs`` that is running and a few steps into
    its records (a worker worth killing), or None."""
    for st_file in runs.rglob("status.json") if runs.exists() else []:
        try:
            st = json.loads(st_file.read_text())
        except json.JSONDecodeError:  # being written
            continue
        steps = st_file.parent / "steps.jsonl"
        if st.get("state") == "running" and steps.exists() and len(read_jsonl(steps)) > 3:
            return st
    return None


def sigint_blocked(_: int) -> bool:
    """In a pool worker: whether SIGINT is in the signal mask it started with."""
    import signal

    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])


#: A two-part experiment of five combinations over the fast Tag problem, for the archive tests.
ARCHIVE_PARTS = (
    '[[part]]\nname = "ucb"\nfile = "../problems/fast_tag.toml"\nseeds = 2\n'
    '[part.grid]\n"solver.options.ucb_c" = [5, 10]\n'
    '[[part]]\nname = "depth"\nfile = "../problems/fast_tag.toml"\nseed = 3\n'
    'set = ["problem.runs=1"]\n[part.grid]\nsolver.options.max_depth = [4]\n'
)


def tool(name: str):
    """The module of ``tools/NAME.py``, imported from its file."""
    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(name, root / "tools" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
