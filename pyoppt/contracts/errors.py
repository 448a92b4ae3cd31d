"""The errors users see, and the "did you mean" helper.

``ProblemFileError`` is a mistake in the user's input (exit status 2); it carries every problem
found, each with where it is. ``PluginError`` is a failure inside a component: while it is being
constructed from the problem file's options it counts as bad input (exit status 2); during a run
the runner wraps it in a ``RunError`` with the run, episode and step (exit status 1).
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
        return f"{self.kind} plugin {self.name!r}{at}: {self.message}"


@dataclass
class LoadFailure:
    """A plugin module that failed to import or register; the other plugins still load."""

    entry_point: str
    package: str
    error: str
    names: list[str] = field(default_factory=list)
