"""The ABT solver: belief tree, search episodes, UCB action selection, backup, belief update."""

from pyoppt.solvers.abt.solver import ABT, ABTOptions
from pyoppt.solvers.abt.tree import TreeView

__all__ = ["ABT", "ABTOptions", "TreeView"]
