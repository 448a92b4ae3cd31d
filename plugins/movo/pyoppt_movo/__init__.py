"""pyoppt_movo: the Kinova MOVO two-arm "wall" grasping POMDP plugin."""
