"""The ``[world]`` table of a problem file: the bodies of the scene.

```toml
[world.bodies.robot]
urdf = "pyoppt_movo:robot/movo_2arm.urdf"   # "package:path" inside an installed package,
fixed = true                                # or a path relative to the problem file
[world.bodies.table]
box = [0.4, 0.4, 0.37]                      # half extents, metres
position = [0.95, -0.2, 0.37]
[world.bodies.object]
cylinder = { radius = 0.0375, height = 0.23 }
position = [0.9, -0.1, 0.855]
[world.bodies.mug]
mesh = "my_plugin:meshes/mug.stl"           # any file trimesh reads: "package:path" or a path
scale = 0.001                               # relative to the problem file; millimetres to metres
position = [1.0, 0.1, 0.74]
```
Nothing here is specific to a robot: another robot is another URDF, another object another
mesh. This module imports only pydantic: problem-file validation reads it without the world's
optional libraries (pybullet, trimesh, python-fcl).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

#: A length in metres: positive, and at most a kilometre (a scene is a room, not a planet).
Length = Annotated[float, Field(gt=0, le=1000)]
#: A coordinate in metres or an angle in radians, within a kilometre.
Coordinate = Annotated[float, Field(ge=-1000, le=1000)]
#: A colour channel.
Channel = Annotated[float, Field(ge=0, le=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class CylinderShape(_Strict):
    radius: Length = Field(description="metres")
    height: Length = Field(description="metres, along the body's z axis")


class BodySpec(_Strict):
    """One body: a URDF, a mesh file, or a primitive shape."""

    urdf: str | None = Field(
        None,
        description='"package:path/in/package.urdf" or a file path relative to the problem file',
    )
    box: list[Length] | None = Field(
        None, min_length=3, max_length=3, description="half extents of a box, metres"
    )
    cylinder: CylinderShape | None = Field(None, description="an upright cylinder")
    sphere: Length | None = Field(None, description="radius of a sphere, metres")
    mesh: str | None = Field(
        None,
        description="a mesh file trimesh reads (STL, OBJ, PLY, ...): "
        '"package:path/in/package.stl" or a file path '
        "relative to the problem file",
    )
    scale: float | list[float] = Field(
        1.0, description="a mesh's scale: one factor, or one per axis [sx, sy, sz]"
    )
    position: list[Coordinate] = Field(
        [0.0, 0.0, 0.0], min_length=3, max_length=3, description="base position in the world frame"
    )
    rpy: list[Coordinate] = Field(
        [0.0, 0.0, 0.0],
        min_length=3,
        max_length=3,
        description="base orientation as roll, pitch, yaw (radians)",
    )
    fixed: bool = Field(True, description="a fixed base; movable bodies are placed by plugins")
    color: list[Channel] = Field(
        [0.7, 0.7, 0.7, 1.0],
        min_length=4,
        max_length=4,
        description="RGBA for rendering primitives and meshes",
    )

    @model_validator(mode="after")
    def _one_shape(self) -> BodySpec:
        given = [k for k in SHAPES if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "a body needs exactly one of urdf, box, cylinder, sphere or mesh"
                + (f"; got {', '.join(given)}" if given else "")
            )
        scale = [self.scale] if isinstance(self.scale, (int, float)) else self.scale
        if len(scale) not in (1, 3) or any(v <= 0 for v in scale):
            raise ValueError(f"scale is one positive factor or three, not {self.scale!r}")
        if self.mesh is None and self.scale != 1.0:
            raise ValueError("scale applies to a mesh body only")
        return self

    def scale3(self) -> tuple[float, float, float]:
        """The mesh scale per axis."""
        s = self.scale
        if isinstance(s, (int, float)):
            return (float(s),) * 3
        return (float(s[0]), float(s[1]), float(s[2])) if len(s) == 3 else (float(s[0]),) * 3


#: The keys of a body that give its shape; exactly one per body.
SHAPES = ("urdf", "box", "cylinder", "sphere", "mesh")


class WorldSpec(_Strict):
    """The scene: named bodies (:class:`pyoppt.world.Scene` builds it)."""

    bodies: dict[str, BodySpec] = Field(default_factory=dict, description="bodies by name")
