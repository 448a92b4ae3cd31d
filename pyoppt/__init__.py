"""pyoppt: online POMDP planning for robotics, in the manner of OPPT and its ABT solver."""

from pyoppt.contracts.hookspecs import hookimpl

__version__ = "0.2.0"
__all__ = ["hookimpl", "__version__"]
