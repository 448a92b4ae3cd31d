"""Layer 3, running: one run of a problem and its records, and the component checker.

It may import the contracts, the solvers, the world and problem files; never the lab.
"""
