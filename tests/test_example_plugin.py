"""A separately installed plugin package is found through its entry point, with no change to
pyoppt, and a problem that uses its components runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "plugins" / "example"


def test_installed_example_plugin_runs_its_problem(tmp_path):
    target = tmp_path / "site"
    # Install into a folder of its own so the test leaves the environment as it was.
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), str(EXAMPLE)],
                   check=True, capture_output=True)
    env = dict(os.environ, PYTHONPATH=str(target))
    listing = subprocess.run([sys.executable, "-m", "pyoppt.cli", "plugins", "--json"],
                             env=env, capture_output=True, text=True, check=True, cwd=tmp_path)
    comps = {c["name"]: c for c in json.loads(listing.stdout)["components"]}
    assert comps["tiger_transition"]["package"] == "pyoppt-example"
    assert comps["tiger_transition"]["version"] == "0.2.0"
    out = tmp_path / "tiger"
    r = subprocess.run([sys.executable, "-m", "pyoppt.cli", "run",
                        str(EXAMPLE / "problems" / "tiger.toml"), "--runs", "6", "--out",
                        str(out), "--quiet"], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    steps = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    assert len(episodes) == 6
    assert all(s["action"] == "listen" for s in steps if s["step"] == 0)
    assert sum(e["success"] for e in episodes) >= 5  # opens the safe door after listening


def test_without_the_package_its_plugins_are_unknown(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pyoppt.cli", "check",
                        str(EXAMPLE / "problems" / "tiger.toml")], capture_output=True,
                       text=True, cwd=tmp_path, env={k: v for k, v in os.environ.items()
                                                     if k != "PYTHONPATH"})
    assert r.returncode == 2 and 'no transition plugin "tiger_transition"' in r.stderr
