"""The pybullet world behind robot problems: scene loading, kinematics, collision, rendering.

Nothing here knows any one robot: a robot is a URDF named in the problem file's ``[world]``.
"""

from pyoppt.world.spec import BodySpec, WorldSpec
from pyoppt.world.world import World, resolve_urdf

__all__ = ["BodySpec", "World", "WorldSpec", "resolve_urdf"]
