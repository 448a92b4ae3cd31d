"""The MOVO wall-behaviour study as a pyoppt plugin package: its claims (:mod:`.claims`), its
figures (:mod:`.figures`) and the claim-3 episode fields (:mod:`.context`), registered by
:mod:`.plugin` for ``pyoppt plot`` and ``pyoppt run``/``sweep``. See the study's README.md."""

__version__ = "1.0.0"
