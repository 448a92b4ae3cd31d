"""A separately installed plugin package is found through its entry point, with no change to
pyoppt, and a problem that uses its components runs."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "plugins" / "example"

# The command line in an interpreter that sees the pyoppt-example distribution only in the
# folders named by PYOPPT_EXAMPLE_SITES (none: nowhere), whatever this environment has installed
# (`pip install -e ./plugins/example` or not): a filtered view of the installed distributions,
# which is where entry points are found. Everything else is the environment as it is.
WITHOUT_INSTALLED_EXAMPLE = """
import importlib.metadata as md, os, runpy, sys
from pathlib import Path

sites = [Path(p).resolve() for p in os.environ.get("PYOPPT_EXAMPLE_SITES", "").split(os.pathsep)
         if p]
discover = md.Distribution.discover.__func__


def visible(dist):
    if (dist.metadata["Name"] or "").lower().replace("_", "-") != "pyoppt-example":
        return True
    return Path(dist.locate_file("")).resolve() in sites


md.Distribution.discover = classmethod(
    lambda cls, **kw: (d for d in discover(cls, **kw) if visible(d)))
runpy.run_module("pyoppt.cli", run_name="__main__", alter_sys=True)
"""


def pyoppt(args: list[str], cwd: Path, sites: list[Path] = ()) -> subprocess.CompletedProcess:
    """Run ``pyoppt ARGS`` seeing pyoppt-example only where it is installed in ``sites``."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYOPPT_EXAMPLE_SITES")}
    if sites:
        env["PYTHONPATH"] = env["PYOPPT_EXAMPLE_SITES"] = os.pathsep.join(map(str, sites))
    return subprocess.run(
        [sys.executable, "-c", WITHOUT_INSTALLED_EXAMPLE, *args],
        env=env,
        capture_output=True,
        text=True,
        cwd=cwd,
    )


def test_installed_example_plugin_runs_its_problem(tmp_path):
    target = tmp_path / "site"
    # Install a copy into a folder of its own, so that the test leaves the environment and the
    # checkout (where a build writes build/ and *.egg-info) as they were.
    source = tmp_path / "pyoppt-example"
    shutil.copytree(
        EXAMPLE,
        source,
        ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__", "tests"),
    )
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--target",
            str(target),
            str(source),
        ],
        check=True,
        capture_output=True,
    )
    listing = pyoppt(["plugins", "--json"], tmp_path, [target])
    assert listing.returncode == 0, listing.stderr
    comps = {c["name"]: c for c in json.loads(listing.stdout)["components"]}
    assert comps["tiger_transition"]["package"] == "pyoppt-example"
    assert comps["tiger_transition"]["version"] == "0.2.0"
    out = tmp_path / "tiger"
    r = pyoppt(
        [
            "run",
            str(EXAMPLE / "problems" / "tiger.toml"),
            "--runs",
            "6",
            "--out",
            str(out),
            "--quiet",
        ],
        tmp_path,
        [target],
    )
    assert r.returncode == 0, r.stderr
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    steps = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    assert len(episodes) == 6
    assert all(s["action"] == "listen" for s in steps if s["step"] == 0)
    assert sum(e["success"] for e in episodes) >= 5  # opens the safe door after listening


def test_without_the_package_its_plugins_are_unknown(tmp_path):
    r = pyoppt(["check", str(EXAMPLE / "problems" / "tiger.toml")], tmp_path)
    assert r.returncode == 2 and 'no transition plugin "tiger_transition"' in r.stderr
    listing = pyoppt(["plugins", "--json"], tmp_path)
    assert listing.returncode == 0, listing.stderr
    packages = {c["package"] for c in json.loads(listing.stdout)["components"]}
    assert "pyoppt-example" not in packages and "pyoppt-classic" in packages
