"""tools/bench/benchlib.py: the mean and standard error, and settings run two at a time."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("benchlib", ROOT / "tools" / "bench" / "benchlib.py")
assert _spec is not None and _spec.loader is not None
benchlib = importlib.util.module_from_spec(_spec)
sys.modules["benchlib"] = benchlib
_spec.loader.exec_module(benchlib)


def test_mean_and_standard_error() -> None:
    m, se = benchlib.mean_se([1.0, 2.0, 3.0, 6.0])
    assert m == 3.0 and math.isclose(se, math.sqrt((4 + 1 + 0 + 9) / 3 / 4))
    assert benchlib.mean_se([5.0])[0] == 5.0 and math.isnan(benchlib.mean_se([5.0])[1])
    assert all(math.isnan(x) for x in benchlib.mean_se([]))


def test_settings_run_into_their_folders_and_a_failure_is_named(tmp_path, capsys) -> None:
    settings = {
        "ucb 1": ("rocksample_7_8.toml", ["solver.options.ucb_c=1.0"]),
        "ucb 5": ("rocksample_7_8.toml", ["solver.options.ucb_c=5.0"]),
        "broken": ("rocksample_7_8.toml", ["solver.options.no_such_option=1"]),
    }
    common = ["--runs", "1", "--seed", "3", "--set", "solver.options.episodes=30"]
    assert benchlib.run_settings(settings, ["ucb 1", "ucb 5"], tmp_path, common) == 0
    for name in ("ucb_1", "ucb_5"):
        (episode,) = [json.loads(x) for x in (tmp_path / name / "episodes.jsonl").open()]
        assert episode["search_episodes"] == 30 * episode["steps"]
    assert benchlib.run_settings(settings, ["broken"], tmp_path, common) == 1
    assert "the run of 'broken' failed: see" in capsys.readouterr().err
    assert "no_such_option" in (tmp_path / "broken.stderr").read_text()
