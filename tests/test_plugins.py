"""Discovery, the registry, broken and duplicate plugins, and every registration hook."""

from __future__ import annotations

import types

import pytest

from pyoppt import hookimpl
from pyoppt.contracts.components import Reward, Transition
from pyoppt.contracts.registry import PluginManager


def module(name: str, **hooks) -> types.ModuleType:
    mod = types.ModuleType(name)
    for hook_name, fn in hooks.items():
        setattr(mod, hook_name, hookimpl(fn))
    return mod


def test_builtin_solver_is_registered_like_a_plugin():
    pm = PluginManager(load_entry_points=False)
    cls = pm.registry.get("solver", "abt")
    assert cls.package == "pyoppt"
    impls = [i.plugin_name for i in pm.pm.hook.pyoppt_register_components.get_hookimpls()]
    assert any("abt" in name for name in impls)


def test_registered_components_are_found_by_kind_and_name():
    class MyReward(Reward):
        name = "my_reward"

    pm = PluginManager(load_entry_points=False)
    pm.register_module(
        module("my_plugin", pyoppt_register_components=lambda: [MyReward]), package="my-dist"
    )
    assert pm.registry.get("reward", "my_reward") is MyReward
    assert MyReward.package == "my-dist"


def test_unknown_name_suggests_a_close_match():
    class MyReward(Reward):
        name = "movo_reward"

    pm = PluginManager(load_entry_points=False)
    pm.register_module(module("m", pyoppt_register_components=lambda: [MyReward]))
    with pytest.raises(KeyError) as err:
        pm.registry.get("reward", "movo_rewad")
    assert 'did you mean "movo_reward"' in err.value.args[0]
    assert "installed: movo_reward" in err.value.args[0]


def test_duplicate_names_are_an_error_naming_both_packages():
    def make():
        class T(Transition):
            name = "twin"

        return T

    pm = PluginManager(load_entry_points=False)
    pm.register_module(module("a", pyoppt_register_components=lambda: [make()]), package="dist-a")
    pm.register_module(module("b", pyoppt_register_components=lambda: [make()]), package="dist-b")
    with pytest.raises(KeyError) as err:
        pm.registry.get("transition", "twin")
    assert "dist-a" in err.value.args[0] and "dist-b" in err.value.args[0]


def test_a_plugin_that_raises_is_reported_and_others_still_load():
    class Good(Reward):
        name = "good"

    def broken():
        raise ImportError("missing dependency foo")

    pm = PluginManager(load_entry_points=False)
    pm.register_module(module("bad", pyoppt_register_components=broken), package="bad-dist")
    pm.register_module(module("good", pyoppt_register_components=lambda: [Good]))
    assert pm.registry.get("reward", "good") is Good
    (failure,) = pm.registry.failures
    assert failure.package == "bad-dist" and "missing dependency foo" in failure.error


def test_a_non_component_is_rejected_with_a_reason():
    pm = PluginManager(load_entry_points=False)
    pm.register_module(module("odd", pyoppt_register_components=lambda: [dict]), package="odd")
    assert "is not a pyoppt component" in pm.registry.failures[0].error


def test_entry_point_that_fails_to_import_is_reported(monkeypatch):
    import importlib.metadata as md

    class FakeDist:
        name = "broken-dist"

    ep = md.EntryPoint(name="broken", value="no_such_module_xyz.plugin", group="pyoppt")
    monkeypatch.setattr(
        md,
        "entry_points",
        lambda group: [
            type(
                "EP", (), {"name": ep.name, "value": ep.value, "dist": FakeDist, "load": ep.load}
            )()
        ],
    )
    pm = PluginManager()
    (failure,) = pm.registry.failures
    assert failure.entry_point.startswith("broken = no_such_module_xyz.plugin")
    assert failure.package == "broken-dist" and "ModuleNotFoundError" in failure.error
    assert pm.registry.get("solver", "abt")  # the rest still loaded
