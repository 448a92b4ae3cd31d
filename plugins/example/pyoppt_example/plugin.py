"""The entry point module: registers the Tiger components through pyoppt's registration hook."""

from pyoppt import hookimpl

from .tiger import (
    TigerBelief,
    TigerHeuristic,
    TigerObservation,
    TigerReward,
    TigerTerminal,
    TigerTransition,
)


@hookimpl
def pyoppt_register_components():
    return [
        TigerTransition,
        TigerObservation,
        TigerReward,
        TigerTerminal,
        TigerBelief,
        TigerHeuristic,
    ]
