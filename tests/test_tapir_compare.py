"""tools/bench/tapir_compare.py: reading the standard output of TAPIR's ``simulate -v``."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "tapir_compare", ROOT / "tools" / "bench" / "tapir_compare.py"
)
assert _spec is not None and _spec.loader is not None
tapir_compare = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tapir_compare)

# Made up for this test in the shape of the lines the script reads; the numbers mean nothing.
FIXTURE = """\
Global seed: 5

Run #1
PRNG engine state: 12345
Starting from empty policy.
Running...


t-0
State: (1, 2)
Belief #0
40 histories in 1000.5ms.
Action: EAST
Reward: -1


t-1
Model changing.
Changes complete
Total of 2.5 ms used for changes.
41 histories in 999.25ms.
Reached a terminal state!
Action: TAG
Reward: 10
Total discounted reward: 8.5
# of steps: 2
Time spent on changes: 2.5ms
Time spent on policy updates: 2001ms
Time spent replenishing particles: 3.5ms
Time spent pruning: 0ms
Total time taken: 2010ms
Run complete!

Run #2
PRNG engine state: 6789
Running...


t-0
1000 histories in 12ms.
ERROR: Current simulation state has been invalidated!
Total discounted reward: -1e+01
# of steps: 1
Time spent on changes: 0ms
Time spent on policy updates: 12.5ms
Time spent replenishing particles: 0ms
Time spent pruning: 0ms
Total time taken: 13ms
Run complete!

Run #3
PRNG engine state: 1
Running...
7 histories in 1ms.
"""


def test_parse_tapir_reads_each_finished_run() -> None:
    runs = tapir_compare.parse_tapir(FIXTURE)
    assert len(runs) == 2  # the third run has no result: it was cut short
    first, second = runs
    assert first["histories"] == [40, 41]
    assert first["histories_ms"] == [1000.5, 999.25]
    assert first["discounted_return"] == 8.5
    assert first["steps"] == 2
    assert first["terminal"] and first["changes"] == 1 and first["errors"] == []
    assert first["change_ms"] == 2.5 and first["improvement_ms"] == 2001.0
    assert first["replenish_ms"] == 3.5 and first["total_ms"] == 2010.0
    assert second["discounted_return"] == -10.0
    assert not second["terminal"]
    assert second["errors"] == ["ERROR: Current simulation state has been invalidated!"]


def test_tapir_figures_per_step_and_per_cpu_second() -> None:
    runs = tapir_compare.parse_tapir(FIXTURE)
    f = tapir_compare.tapir_figures(runs, process_cpu_s=3.0)
    assert f["runs"] == 2 and f["terminal"] == 1
    assert f["return"] == -0.75
    assert math.isclose(f["stderr"], 9.25)
    assert f["work per step"] == (40 + 41 + 1000) / 3
    assert math.isclose(f["work per planning CPU s"], 1081 / 2.01175)
    assert math.isclose(f["planning CPU s per step (solver)"], 2.01175 / 3)
    assert f["largest step CPU s (solver)"] == 1.0005
    assert math.isclose(f["planning CPU s per step (caller)"], 2.0135 / 3)
    assert f["process CPU s per step"] == 1.0
    assert f["change CPU s per run"] == 0.00125
    assert f["runs ended by an error"] == 1


def test_budget_args() -> None:
    assert tapir_compare.budget_args(1.0, None) == (
        ["--set", "solver.options.planning_time=1.0"],
        ["-i", "0", "-t", "1000"],
    )
    assert tapir_compare.budget_args(None, 1000) == (
        ["--set", "solver.options.episodes=1000"],
        ["-i", "1000", "-t", "0"],
    )
