"""Where the files a scene names are: ``package:path`` inside an installed Python package, a
path relative to the problem file (or the URDF), and the URDF forms ``package://name/path``
and ``file:///path``."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import re
from pathlib import Path


def plugin_packages() -> set[str]:
    """The top-level packages of the installed pyoppt plugins, and pyoppt's own."""
    names = {"pyoppt"}
    for ep in importlib.metadata.entry_points(group="pyoppt"):
        names.add(ep.value.split(":")[0].split(".")[0])
    return names


def package_dir(package: str, what: str, ref: str) -> Path:
    """The folder of a plugin's top-level ``package``, found without importing it: a problem
    file names data, and naming a module must not run its code. Only packages that provide
    pyoppt plugins qualify."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", package):
        raise FileNotFoundError(f"{what} {ref!r}: {package!r} is not a package name")
    known = plugin_packages()
    if package not in known:
        raise FileNotFoundError(
            f"{what} {ref!r}: {package!r} is no package of an installed pyoppt plugin "
            f"(package:path names data inside one: {', '.join(sorted(known))})"
        )
    spec = importlib.util.find_spec(package)  # a top-level name is found, not imported
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(f"no package {package!r} for {what} {ref!r}")
    return Path(next(iter(spec.submodule_search_locations)))


def resolve_file(ref: str, base_dir: Path | None, what: str = "file") -> Path:
    """``package:path`` inside an installed plugin's package, or a path (relative to
    ``base_dir``). Raises ``FileNotFoundError`` naming ``what`` (``"URDF"``, ``"mesh"``) when it
    is not there."""
    if ":" in ref and not Path(ref).exists() and not ref[1:3] == ":\\":
        package, _, rel = ref.partition(":")
        path = package_dir(package, what, ref) / rel
    else:
        path = Path(ref)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
    if not path.is_file():
        raise FileNotFoundError(f"{what} {ref!r} not found at {path}")
    return path


def resolve_urdf(ref: str, base_dir: Path | None) -> Path:
    """The file of a body's ``urdf`` (see :func:`resolve_file`)."""
    return resolve_file(ref, base_dir, "URDF")


def resolve_urdf_mesh(filename: str, urdf_dir: Path) -> Path:
    """The file of a ``<mesh filename=...>`` inside a URDF.

    ``package://name/rest`` is ``rest`` inside the installed Python package ``name`` if there is
    one, else ``name/rest`` or ``rest`` next to the URDF or in a folder above it (how a ROS
    package tree lays them out); ``file:///abs`` is that path; anything else is ``package:path``
    or a path relative to the URDF.
    """
    if filename.startswith("file://"):
        return resolve_file(filename[len("file://") :], urdf_dir, "mesh")
    if filename.startswith("package://"):
        name, _, rest = filename[len("package://") :].partition("/")
        try:
            return resolve_file(f"{name}:{rest}", None, "mesh")
        except FileNotFoundError:
            pass
        for folder in (urdf_dir, *urdf_dir.parents):
            for candidate in (folder / name / rest, folder / rest):
                if candidate.is_file():
                    return candidate
        raise FileNotFoundError(
            f"mesh {filename!r} not found: no Python package {name!r} holds "
            f"{rest!r}, nor does a folder {name!r} next to or above "
            f"{urdf_dir}"
        )
    return resolve_file(filename, urdf_dir, "mesh")
