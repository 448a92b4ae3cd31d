"""Property test: a mutated shipped problem file loads, or is refused with located problems,
never with a traceback and never slowly (tools/fuzz_problems.py makes the mutations, and its
command line runs them through `pyoppt check` for docs/reliability.md)."""

from __future__ import annotations

import importlib.util
import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pyoppt.contracts.errors import PluginError, ProblemFileError
from pyoppt.problem.build import build_model
from pyoppt.problem.config import load_problem

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "problems").glob("*.toml"))
_spec = importlib.util.spec_from_file_location("fuzz_problems", ROOT / "tools" / "fuzz_problems.py")
assert _spec and _spec.loader
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)


@settings(
    max_examples=120,
    deadline=5000,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(source=st.sampled_from(SOURCES), seed=st.integers(0, 2**32 - 1))
def test_a_mutated_problem_file_loads_or_is_refused_cleanly(tmp_path, source, seed):
    path = tmp_path / f"case_{source.name}"
    path.write_text(
        fuzz.case_text(source, random.Random(seed)), encoding="utf-8", errors="surrogatepass"
    )
    try:
        loaded = load_problem(path)
        for role in ("planning", "execution"):
            build_model(loaded, role)
    except ProblemFileError as exc:
        assert exc.problems and all(p.message for p in exc.problems)
        assert str(path) in str(exc) or "--set" in str(exc) or str(ROOT) in str(exc)
    except PluginError as exc:  # a plugin refusing what it was given, by name
        assert exc.name and exc.message


def test_the_mutations_change_the_file():
    rand = random.Random(0)
    text = SOURCES[0].read_text()
    assert sum(fuzz.mutate(text, rand) != text for _ in range(50)) > 40


@pytest.mark.parametrize("seed", [3, 11])
def test_the_command_line_gives_exit_0_or_2_on_mutated_files(tmp_path, seed):
    rand = random.Random(seed)
    for n in range(4):
        path = tmp_path / f"case{n}.toml"
        path.write_text(
            fuzz.case_text(rand.choice(SOURCES), rand), encoding="utf-8", errors="surrogatepass"
        )
        assert fuzz.outcome(path, timeout=60) in (
            "accepted (exit 0)",
            "exit 2 with a clean message",
        )
