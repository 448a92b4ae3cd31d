"""The plugin manager: entry-point discovery, the registry of components by kind and name.

Discovery loads every entry point of the group ``pyoppt``; a module that fails to import is
recorded as a :class:`~pyoppt.contracts.errors.LoadFailure` naming its entry point and package,
and the other plugins still load. That holds for any exception, ``SystemExit`` (a module that
calls ``sys.exit`` on import) included; only a ``KeyboardInterrupt`` stops discovery. pyoppt's
built-in plugins are registered through the same hooks.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache

import pluggy

from pyoppt.contracts import hookspecs
from pyoppt.contracts.components import BASES, KINDS, Component
from pyoppt.contracts.errors import LoadFailure, did_you_mean

#: Built-in plugin modules, registered like any entry point (package "pyoppt").
BUILTINS: tuple[str, ...] = ("pyoppt.solvers.abt.plugin",)


@dataclass
class Registry:
    """Components by kind and name, and what went wrong while collecting them."""

    components: dict[str, dict[str, type[Component]]] = field(
        default_factory=lambda: {k: {} for k in KINDS}
    )
    failures: list[LoadFailure] = field(default_factory=list)
    versions: dict[str, str] = field(default_factory=dict)
    #: (kind, name) registered by more than one package -> the message naming both.
    conflicts: dict[tuple[str, str], str] = field(default_factory=dict)

    def get(self, kind: str, name: str) -> type[Component]:
        if (kind, name) in self.conflicts:
            raise KeyError(self.conflicts[(kind, name)])
        try:
            return self.components[kind][name]
        except KeyError:
            raise KeyError(self.unknown_message(kind, name)) from None

    def unknown_message(self, kind: str, name: str) -> str:
        names = sorted(self.components.get(kind, {}))
        shown = name if len(name) <= 60 else name[:57] + "..."
        hint = did_you_mean(name, names)
        msg = f'no {kind} plugin "{shown}"{hint}{" " if hint else "; "}'
        msg += f"installed: {', '.join(names) if names else '(none)'}"
        broken = [f for f in self.failures if not f.names or name in f.names]
        if broken:
            msg += "; plugins that failed to load: " + ", ".join(
                f"{f.entry_point} ({f.package}): {f.error}" for f in broken
            )
        return msg

    def all(self) -> Iterable[tuple[str, str, type[Component]]]:
        for kind in KINDS:
            for name, cls in sorted(self.components[kind].items()):
                yield kind, name, cls


#: Where each registered plugin object came from, by ``id``: (the object, its entry point or
#: module, its package). Every manager adds to it, so that a hook's failure can name the
#: package behind the hookimpl whichever manager's hooks were called.
_ORIGINS: dict[int, tuple[object, str, str]] = {}


def plugin_origin(plugin: object) -> tuple[str, str] | None:
    """(entry point or module, package) of a registered plugin object, or ``None``."""
    found = _ORIGINS.get(id(plugin))
    if found is None or found[0] is not plugin:
        return None
    return found[1], found[2]


def _load_error(exc: BaseException) -> str:
    if isinstance(exc, SystemExit):
        return f"SystemExit: the module called sys.exit({exc.code!r})"
    return f"{type(exc).__name__}: {exc}"


def _dist_version(package: str) -> str:
    try:
        return md.version(package)
    except md.PackageNotFoundError:
        return "unknown"


class PluginManager:
    """pluggy's manager plus the component registry built from ``pyoppt_register_components``."""

    def __init__(self, load_entry_points: bool = True) -> None:
        self.pm = pluggy.PluginManager(hookspecs.PROJECT)
        self.pm.add_hookspecs(hookspecs)
        self.registry = Registry()
        self._origin: dict[object, tuple[str, str]] = {}  # module -> (entry point, package)
        for modname in BUILTINS:
            self._register(modname, f"builtin:{modname}", "pyoppt")
        if load_entry_points:
            for ep in md.entry_points(group=hookspecs.PROJECT):
                package = ep.dist.name if ep.dist is not None else "unknown"
                self._register(ep.value, f"{ep.name} = {ep.value}", package, ep)
        self._collect()

    @property
    def hook(self):
        return self.pm.hook

    def register_module(self, module: object, package: str = "local") -> None:
        """Register an already imported plugin module (tests, notebooks) and collect its parts."""
        self.pm.register(module)
        self._remember(module, getattr(module, "__name__", repr(module)), package)
        self._collect_from(module)

    def _remember(self, module: object, label: str, package: str) -> None:
        self._origin[module] = (label, package)
        _ORIGINS[id(module)] = (module, label, package)

    def _register(self, modname: str, label: str, package: str, ep=None) -> None:
        try:
            module = ep.load() if ep is not None else importlib.import_module(modname)
            if self.pm.is_registered(module):
                return
            self.pm.register(module)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a broken plugin, even one that exits, spares the others
            self.registry.failures.append(LoadFailure(label, package, _load_error(exc)))
            return
        self._remember(module, label, package)
        self.registry.versions[package] = _dist_version(package)

    def _collect(self) -> None:
        for module in list(self._origin):
            self._collect_from(module)

    def _collect_from(self, module: object) -> None:
        label, package = self._origin[module]
        fn = getattr(module, "pyoppt_register_components", None)
        if fn is None:
            return
        try:
            classes = list(fn() or [])
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            self.registry.failures.append(
                LoadFailure(label, package, f"pyoppt_register_components raised {_load_error(exc)}")
            )
            return
        for cls in classes:
            self._add(cls, label, package)

    def _add(self, cls: type, label: str, package: str) -> None:
        kind = getattr(cls, "kind", None)
        name = getattr(cls, "name", None)
        if kind not in BASES or not isinstance(cls, type) or not issubclass(cls, BASES[kind]):
            self.registry.failures.append(
                LoadFailure(
                    label,
                    package,
                    f"{cls!r} is not a pyoppt component: subclass one of "
                    f"{', '.join(b.__name__ for b in BASES.values())}",
                )
            )
            return
        if not name:
            self.registry.failures.append(
                LoadFailure(label, package, f"{cls.__name__} has no name")
            )
            return
        existing = self.registry.components[kind].get(name)
        if existing is not None and existing is not cls:
            msg = (
                f'{kind} plugin "{name}" is registered twice: by '
                f"{existing.package or 'unknown'} and by {package}"
            )
            self.registry.failures.append(LoadFailure(label, package, msg, [name]))
            self.registry.conflicts[(kind, name)] = msg
            return
        if not cls.package:
            cls.package = package
        self.registry.components[kind][name] = cls


@lru_cache(maxsize=1)
def default_manager() -> PluginManager:
    """The process-wide plugin manager, discovered once."""
    return PluginManager()
