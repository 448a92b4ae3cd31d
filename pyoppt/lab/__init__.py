"""Layer 4, the lab: many runs and what is made of them. Sweeps on local workers or Ray,
experiment files of several parts, figures with intervals (``pyoppt[lab]``) and playback.

It may import every layer below it; only the command line imports it.
"""
