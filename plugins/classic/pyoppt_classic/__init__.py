"""pyoppt's classic POMDP benchmarks, RockSample(7,8), RockSample(11,11) and Tag, as a plugin.

The components live in :mod:`pyoppt_classic.rocksample` and :mod:`pyoppt_classic.tag`, and are
registered through the ``pyoppt`` entry point :mod:`pyoppt_classic.plugin`, exactly as a
third-party plugin would be. Definitions follow TAPIR/DESPOT (see the project's classic spec).
"""
