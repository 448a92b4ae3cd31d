"""The MOVO plugin's entry point: its six components, the distance heuristic for ablations, its
``pyoppt movo`` subcommands and its playback view. (The wall study's figures of a sweep are the
study's own plugin package, ``studies/wall_behaviour``.)"""

from pyoppt.contracts.hookspecs import hookimpl

from .commands import pyoppt_register_commands  # noqa: F401 - a hook implementation
from .playback import pyoppt_playback_view  # noqa: F401 - a hook implementation


@hookimpl
def pyoppt_register_components():
    from .components import (
        MovoDistance,
        MovoInitialBelief,
        MovoMarkovChain,
        MovoReward,
        MovoSensors,
        MovoTerminal,
    )
    from .transition import MovoWall

    return [
        MovoWall,
        MovoSensors,
        MovoReward,
        MovoTerminal,
        MovoInitialBelief,
        MovoMarkovChain,
        MovoDistance,
    ]
