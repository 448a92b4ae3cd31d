"""The example package's Tiger: its exact optimum, and ABT's beliefs and return against it."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

PACKAGE = Path(__file__).resolve().parents[1]
if str(PACKAGE) not in sys.path:  # the package's source, whether it is installed or not
    sys.path.insert(0, str(PACKAGE))

from pyoppt_example.beliefs import bayes, heard_side_beliefs  # noqa: E402
from pyoppt_example.exact import optimal_value  # noqa: E402


def _brute_force(
    steps: int, discount: float = 0.95, accuracy: float = 0.85, repeating: bool = False
) -> float:
    """The same optimum by expanding every observation sequence, with the belief carried as a
    probability (no use of the listen-count argument)."""

    def v(p: float, left: int) -> float:
        if left == 0:
            return 0.0
        after = discount * v(0.5, left - 1) if repeating else 0.0
        opening = max(p * 10 + (1 - p) * -100, (1 - p) * 10 + p * -100) + after
        h = p * accuracy + (1 - p) * (1 - accuracy)  # hear "right" (p = P(right))
        up = p * accuracy / h
        down = p * (1 - accuracy) / (1 - h)
        return max(opening, -1 + discount * (h * v(up, left - 1) + (1 - h) * v(down, left - 1)))

    return v(0.5, steps)


@pytest.mark.parametrize("steps,repeating", list(itertools.product([1, 2, 5, 9], [False, True])))
def test_exact_value_matches_brute_force(steps, repeating):
    assert optimal_value(steps, repeating=repeating) == pytest.approx(
        _brute_force(steps, repeating=repeating), abs=1e-9
    )


def test_exact_values_of_the_two_tigers():
    assert optimal_value(30) == pytest.approx(3.7702, abs=1e-4)  # this package's Tiger
    assert optimal_value(30, repeating=True) == pytest.approx(14.874, abs=1e-3)
    assert optimal_value(400, repeating=True) == pytest.approx(19.371, abs=1e-3)  # textbook


def test_bayes_posteriors():
    assert bayes(1) == pytest.approx(0.85)
    assert bayes(2) == pytest.approx(0.85**2 / (0.85**2 + 0.15**2))


def test_abt_at_the_shipped_settings_is_bayes_and_near_the_optimum(tmp_path):
    # plugins/example/problems/tiger.toml, 100 episodes, through the command line and
    # the records it writes, with this package installed into a folder of its own.
    target = tmp_path / "site"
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
            str(PACKAGE),
        ],
        check=True,
        capture_output=True,
    )
    out = tmp_path / "tiger"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pyoppt.cli",
            "run",
            str(PACKAGE / "problems" / "tiger.toml"),
            "--runs",
            "100",
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(target)),
    )
    assert r.returncode == 0, r.stderr
    steps = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    summary = json.loads((out / "summary.json").read_text())
    beliefs = heard_side_beliefs(steps)
    # before the belief update counted each observation once: 0.939 and 0.995
    assert np.mean(beliefs[1]) == pytest.approx(bayes(1), abs=0.01)
    assert np.mean(beliefs[2]) == pytest.approx(bayes(2), abs=0.01)
    # the optimum is 3.77 (before: -1.28 +- 2.04 over 200 episodes); three standard errors
    se = summary["stderr_discounted_return"]
    assert abs(summary["mean_discounted_return"] - optimal_value(30)) < 3 * se
    assert se < 1.6
