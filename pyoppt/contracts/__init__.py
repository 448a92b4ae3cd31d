"""Layer 0, the contracts: what a plugin implements and what a solver sees.

Spaces (:mod:`.spaces`), the component base classes and their call shapes (:mod:`.components`),
the hooks (:mod:`.hookspecs`), the errors every layer raises (:mod:`.errors`), the model a solver
plans with (:mod:`.model`) and the registry of installed plugins (:mod:`.registry`). It imports
nothing else of pyoppt; every other layer may import it.
"""
