"""The errors users see, and the "did you mean" helper.

``ProblemFileError`` is a mistake in the user's input (exit status 2); it carries every problem
found, each with where it is. ``PluginError`` is a failure inside a component: while it is being
constructed from the problem file's options it counts as bad input (exit status 2); during a run
the runner wraps it in a ``RunError`` with the run, episode and step (exit status 1).
``HookError`` is a ``PluginError`` of a lifecycle hook, naming the hook and the plugin that
implements it. ``RecordsError`` is a run folder that cannot be used (exit status 2, before the
run) or a write of the records that failed during the run (exit status 1).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass, field


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``'; did you mean "x"?'`` for the closest of ``choices``, or an empty string."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f'; did you mean "{close[0]}"?' if close else ""


@dataclass
class Problem:
    """One problem found in a problem file or command line."""

    where: str  # "file:line", or "--set", or a file name alone
    key: str  # dotted key path, "" for the whole file
    message: str

    def __str__(self) -> str:
        key = f" {self.key}:" if self.key else ""
        return f"{self.where}:{key} {self.message}"


class ProblemFileError(Exception):
    """Every problem found in a problem file, reported at once."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__(self.render())

    def render(self) -> str:
        n = len(self.problems)
        head = f"{n} problem{'s' if n != 1 else ''} in the problem file:"
        return "\n".join([head] + [f"  {p}" for p in self.problems])


class PluginError(Exception):
    """A component failed or produced invalid values while running."""

    def __init__(self, kind: str, name: str, message: str, where: str = "") -> None:
        self.kind, self.name, self.message, self.where = kind, name, message, where
        super().__init__(str(self))

    def __str__(self) -> str:
        at = f" ({self.where})" if self.where else ""
        return f"{self.who()}{at}: {self.message}"

    def who(self) -> str:
        """The component that failed, as messages name it: ``reward plugin 'x'``."""
        return f"{self.kind} plugin {self.name!r}"


class HookError(PluginError):
    """A lifecycle hook raised: names the hook, the plugin that implements it and the package
    (or entry point) that registered that plugin."""

    def __init__(self, hook: str, plugin: str, origin: str, message: str) -> None:
        self.hook, self.origin = hook, origin
        super().__init__("hook", plugin, message)

    def who(self) -> str:
        origin = f" ({self.origin})" if self.origin else ""
        return f"hook {self.hook} of plugin {self.name!r}{origin}"


class RecordsError(Exception):
    """The run's records cannot be written. ``during_run`` is False when the run folder is
    unusable before anything ran (a bad ``--out``: exit status 2), True when a write failed
    during the run (a full disk: exit status 1, the records written so far kept)."""

    def __init__(
        self, message: str, during_run: bool = False, reason: str = "", kept: str = ""
    ) -> None:
        self.message, self.during_run, self.reason, self.kept = message, during_run, reason, kept
        #: Where in the run the write failed (``run X, episode E, step S``), set by the runner.
        self.where = ""
        super().__init__(message)

    def __str__(self) -> str:
        where = f" (in {self.where})" if self.where else ""
        reason = f": {self.reason}" if self.reason else ""
        kept = f"; {self.kept}" if self.kept else ""
        return f"{self.message}{where}{reason}{kept}"


def non_finite(value: object) -> str:
    """``NaN``, ``inf`` or ``-inf`` for a non-finite number, as messages write it; the value's
    repr otherwise."""
    if isinstance(value, (int, float)) or hasattr(value, "__float__"):
        try:
            v = float(value)
        except (TypeError, ValueError):
            return repr(value)
        if v != v:
            return "NaN"
        if v in (float("inf"), float("-inf")):
            return "inf" if v > 0 else "-inf"
    return repr(value)


@dataclass
class LoadFailure:
    """A plugin module that failed to import or register; the other plugins still load."""

    entry_point: str
    package: str
    error: str
    names: list[str] = field(default_factory=list)
