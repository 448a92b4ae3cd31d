"""tools/bench/changes.py: what it reads off a run's records, in particular the CPU that
rebuild's dropped histories cost to grow again."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("changes", ROOT / "tools" / "bench" / "changes.py")
assert _spec is not None and _spec.loader is not None
changes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(changes)


def _run(folder: Path, episodes: list[dict], steps: list[dict]) -> Path:
    folder.mkdir()
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    (folder / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    return folder


def test_summary_of_a_rebuild_run(tmp_path):
    folder = _run(
        tmp_path / "rebuild",
        [
            {"discounted_return": 10.0, "planning_cpu_s": 2.0, "search_episodes": 2000},
            {
                "discounted_return": 4.0,
                "planning_cpu_s": 2.0,
                "search_episodes": 2000,
                "invalidated_by_change": True,
            },
        ],
        [
            {"step": 0},
            {"step": 3, "changes": {"solver": {"change_cpu_s": 0.004, "histories_dropped": 300}}},
            {"step": 5, "changes": {"solver": {"change_cpu_s": 0.002, "histories_dropped": 100}}},
        ],
    )
    s = changes.summarise(folder)
    assert s["all"] == (7.0, pytest.approx(3.0))
    assert s["valid"][0] == 10.0 and math.isnan(s["valid"][1])
    assert s["invalidated"] == 1 and s["n_changes"] == 2
    assert s["rate"] == 1000.0  # search episodes per planning CPU second
    assert s["dropped"] == 400 and s["change_cpu_total"] == pytest.approx(0.006)
    assert s["change_cpu_s"] == pytest.approx(0.003)  # per episode
    # 400 dropped histories at 1,000 per CPU second: 0.4 s to grow them again, 0.2 s a change
    assert 1000 * s["dropped"] / s["n_changes"] / s["rate"] == pytest.approx(200.0)


def test_the_configurations_cover_each_mode_and_the_static_problem():
    names = changes.configs("tag")
    assert list(names) == ["adapt", "rebuild", "ignore", "without changes"]
    assert names["without changes"] == ("tag.toml", [])
    assert names["rebuild"][1] == ["solver.options.on_change=rebuild"]
