"""Fake components and a registry for the config tests (independent of the real plugins)."""

from __future__ import annotations

import pytest
from pydantic import Field

from pyoppt.contracts.components import (
    Heuristic,
    InitialBelief,
    NoOptions,
    Observation,
    Options,
    Reward,
    Solver,
    Terminal,
    Transition,
)
from pyoppt.contracts.registry import Registry


class GridTransition(Transition):
    name = "grid_transition"

    class Options(Options):
        map: str = Field("7_8", description="the map")
        noise: float = Field(0.0, ge=0, le=1, description="probability that a move slips")
        start: tuple[int, int] = Field((0, 0), description="start cell")


class GridObservation(Observation):
    name = "grid_observation"

    class Options(Options):
        map: str = Field("7_8", description="the map")
        half_efficiency_distance: float = Field(20.0, gt=0, description="sensor range")


class NoisyObservation(Observation):
    name = "noisy_observation"

    class Options(Options):  # no "map": shared [model] values must not reach it
        sigma: float = Field(1.0, gt=0, description="noise")


class GridReward(Reward):
    name = "grid_reward"

    class Options(Options):
        step_penalty: float = Field(-1.0, description="reward of every step")
        goal_reward: float = Field(10.0, description="reward at the goal")


class GridTerminal(Terminal):
    name = "grid_terminal"
    Options = NoOptions


class GridBelief(InitialBelief):
    name = "grid_belief"

    class Options(Options):
        map: str = Field("7_8", description="the map")
        particles: int = Field(100, ge=1, description="particles of the prior")


class GridDistance(Heuristic):
    name = "grid_distance"

    class Options(Options):
        scale: float = Field(1.0, description="value per cell")


class TagDistance(Heuristic):
    name = "tag_distance"
    Options = NoOptions


class Abt(Solver):
    name = "abt"

    class Options(Options):
        episodes: int | None = Field(None, description="episodes per step")
        ucb_c: float = Field(2.0, ge=0, description="exploration constant")


FAKES = [
    GridTransition,
    GridObservation,
    NoisyObservation,
    GridReward,
    GridTerminal,
    GridBelief,
    GridDistance,
    TagDistance,
    Abt,
]


def make_registry() -> Registry:
    reg = Registry()
    for cls in FAKES:
        reg.components[cls.kind][cls.name] = cls
    reg.conflicts[("reward", "shared_reward")] = (
        'reward plugin "shared_reward" is registered twice: by pkg_a and by pkg_b'
    )
    return reg


@pytest.fixture
def registry() -> Registry:
    return make_registry()


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished two-part experiment of five combinations: (its folder, the experiment file)."""
    from sweep_helpers import ARCHIVE_PARTS
    from test_sweep import _experiment

    from pyoppt.lab.experiments import run_experiment

    tmp = tmp_path_factory.mktemp("sweep")
    exp = _experiment(tmp, ARCHIVE_PARTS)
    out = tmp / "s"
    assert run_experiment(exp, out, workers=2)["done"] == 5
    return out, exp
