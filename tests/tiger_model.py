"""The example plugin's Tiger model, imported from its source folder, so that the core's unit
tests need no installed plugin; the installation itself is tested on its own."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "plugins" / "example"
if str(EXAMPLE) not in sys.path:
    sys.path.insert(0, str(EXAMPLE))


def build_tiger(discount: float = 0.95, accuracy: float = 0.85):
    from pyoppt.contracts.components import ModelContext
    from pyoppt.contracts.model import Model
    from pyoppt_example import tiger as t

    ctx = ModelContext(problem="tiger", role="planning", discount=discount)
    tr = t.TigerTransition(t.TigerTransition.Options(), ctx)
    ctx.state_space, ctx.action_space = tr.state_space, tr.action_space
    ob = t.TigerObservation(t.TigerObservation.Options(accuracy=accuracy), ctx)
    ctx.observation_space = ob.observation_space
    return Model(
        ctx,
        tr,
        ob,
        t.TigerReward(t.TigerReward.Options(), ctx),
        t.TigerTerminal(t.TigerTerminal.Options(), ctx),
        t.TigerBelief(t.TigerBelief.Options(), ctx),
        t.TigerHeuristic(t.TigerHeuristic.Options(), ctx),
    )
