"""The study's tests import its package from its source, whether it is installed or not."""

from __future__ import annotations

import sys
from pathlib import Path

STUDY = Path(__file__).resolve().parents[1]
ROOT = STUDY.parents[1]
if str(STUDY) not in sys.path:
    sys.path.insert(0, str(STUDY))


def study_hook():
    """A plugin manager's hook relay with the study's plugin registered and no entry points,
    so a test sees its hooks alone (and the built-in solver)."""
    from pyoppt.contracts.registry import PluginManager
    from pyoppt_wall_study import plugin

    manager = PluginManager(load_entry_points=False)
    manager.register_module(plugin)
    return manager.hook
