"""Entry point of the classic benchmarks: registers the RockSample and Tag components."""

from __future__ import annotations

from pyoppt.contracts.hookspecs import hookimpl

from . import rocksample, tag


@hookimpl
def pyoppt_register_components() -> list[type]:
    return [*rocksample.COMPONENTS, *tag.COMPONENTS]
