"""What the world raises, and the lazy imports of its optional libraries.

- :class:`WorldFileError`: a body of the ``[world]`` table cannot be loaded (a URDF that is not
  a URDF, a missing or unreadable mesh or URDF file). It names the body and the file, and is a
  :class:`~pyoppt.contracts.errors.ProblemFileError`, so the ``pyoppt`` command reports it as it
  reports any other mistake in a problem file.
- :class:`UnknownName`: a body, link or joint name that is not in the scene (a ``KeyError``
  naming the body and its file, with the closest name).
- :func:`need`: import pybullet, trimesh or fcl, or raise the one-line ``ModuleNotFoundError``
  that names the world extra (``pip install "pyoppt[world]"``).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

from pyoppt.contracts.errors import Problem, ProblemFileError, did_you_mean

#: The distribution pip knows each optional module by.
_DISTRIBUTIONS = {"pybullet": "pybullet", "trimesh": "trimesh", "fcl": "python-fcl"}


def need(module: str, what: str) -> ModuleType:
    """``import module``, or ``ModuleNotFoundError('<what> needs <dist>: pip install
    "pyoppt[world]"', name=module)``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        dist = _DISTRIBUTIONS.get(module, module)
        raise ModuleNotFoundError(
            f'{what} needs {dist}: pip install "pyoppt[world]"', name=module
        ) from exc


class WorldError(Exception):
    """Base of the world's own errors."""


class WorldFileError(WorldError, ProblemFileError):
    """A body of the scene could not be loaded from its file."""

    def __init__(self, body: str, file: str | os.PathLike | None, message: str) -> None:
        self.body, self.file, self.message = body, None if file is None else str(file), message
        where = self.file if self.file is not None else "[world]"
        ProblemFileError.__init__(self, [Problem(where, f"world.bodies.{body}", message)])

    def __str__(self) -> str:
        at = f" ({self.file})" if self.file is not None else ""
        return f"body {self.body!r}{at}: {self.message}"


class UnknownName(WorldError, KeyError):
    """A body, link or joint that the scene does not have."""

    def __init__(self, message: str) -> None:
        self.message = message
        KeyError.__init__(self, message)

    def __str__(self) -> str:  # KeyError would quote the message
        return self.message


def unknown(what: str, name: str, choices: Iterable[str], where: str = "") -> UnknownName:
    """``no joint 'x' in body 'arm' (arm.urdf); did you mean "y"?; joints: a, b``."""
    choices = list(choices)
    plural = what[:-1] + "ies" if what.endswith("y") else what + "s"
    more = f", ... ({len(choices)} in all)" if len(choices) > 15 else ""
    shown = ", ".join(choices[:15]) + more
    listing = f"; {plural}: {shown}" if choices else f"; it has no {plural}"
    return UnknownName(f"no {what} {name!r}{where}{did_you_mean(name, choices)}{listing}")


def describe(body: str, file: Path | str | None) -> str:
    """`` in body 'arm' (path/arm.urdf)``: where a name was looked for."""
    return f" in body {body!r}" + (f" ({file})" if file is not None else "")
