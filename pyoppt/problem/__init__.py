"""Layer 2, problem files: the schema, reading TOML with positions, ``extends`` and ``--set``,
resolving plugin names to components, and building the components a file names.

It may import the contracts, the solvers and the world's specification; never running or the lab.
"""
