"""Layer 1, solvers: the planners shipped with pyoppt (ABT), each registered as a plugin like
any third-party solver. A solver sees only the contracts: the model it is given and its options.
"""
