"""The MOVO plugin's entry point: its six components, the distance heuristic for ablations, and
its ``pyoppt movo`` subcommands."""

from pyoppt.contracts.hookspecs import hookimpl

from .commands import pyoppt_register_commands  # noqa: F401 - a hook implementation
from .playback import pyoppt_playback_view  # noqa: F401 - a hook implementation
from .plots import pyoppt_sweep_figures  # noqa: F401 - a hook implementation


@hookimpl
def pyoppt_register_components():
    from .components import (MovoDistance, MovoInitialBelief, MovoMarkovChain, MovoReward,
                             MovoSensors, MovoTerminal)
    from .transition import MovoWall

    return [MovoWall, MovoSensors, MovoReward, MovoTerminal, MovoInitialBelief, MovoMarkovChain,
            MovoDistance]
