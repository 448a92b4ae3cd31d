"""Registers ABT, pyoppt's default solver, through the same hook as any third-party plugin."""

from pyoppt.contracts.hookspecs import hookimpl
from pyoppt.solvers.abt.solver import ABT


@hookimpl
def pyoppt_register_components():
    return [ABT]
