"""The layers of the core, lowest first, and what each may import.

A module may import from its own layer and from lower ones, never from a higher one, and no core
module imports a plugin package: the core knows nothing about any one problem.
``tests/test_layers.py`` holds every module of ``pyoppt`` to this table.

=========  ====================================================================================
layer      what it is
=========  ====================================================================================
contracts  what plugins implement and solvers see: spaces, component base classes, hooks,
           errors, the assembled model, the registry of installed plugins
solvers    planners (ABT), each a plugin against the contracts
world      the optional physical world (``pyoppt[world]``) that robot plugins use
problem    problem files: the schema, reading with positions, merging, resolving plugins,
           building the components a file names
running    runs and their records, and the component checker
lab        many runs and what is made of them: sweeps, backends, experiment files, figures,
           playback (``pyoppt[lab]`` for figures)
interface  the ``pyoppt`` command
=========  ====================================================================================
"""

from __future__ import annotations

#: Layer of each part of ``pyoppt``, by its first dotted name below ``pyoppt``; lower numbers
#: are lower layers. Solvers and the world share a rank: neither imports the other.
LAYERS: dict[str, int] = {
    "contracts": 0,
    "layers": 0,
    "solvers": 1,
    "world": 1,
    "problem": 2,
    "running": 3,
    "lab": 4,
    "cli": 5,
    "console": 5,
}

#: The package's own ``__init__`` re-exports the contracts for plugin authors.
PACKAGE_INIT_LAYER = 0
