"""``pyoppt playback`` for the MOVO wall task: the robot posed in each recorded state, and a top
view of the belief over the object's position.

The hook answers for problems whose planning transition is ``movo_wall`` only. The view reads
the geometry (working area, cell, object radius) from the problem's transition options and the
edge threshold from the ``movo_reward`` options when the problem uses it.

The top view is drawn as seen from above and behind the robot, looking forward: x (forward)
points up the page, y (left) points to the left, so the horizontal axis is y, increasing to the
left. The scene camera looks the same way, from above and behind the robot's torso.

Boxes that appeared on the table (``[[changes]]`` ``add_boxes``, read from the records' step
``changes``) are in the scene from the step they appear (blue), and their footprints in the
top view.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pyoppt.contracts.hookspecs import hookimpl

from .box import Box, sync_world
from .robot.kinematics import ACTUATED_JOINT_NAMES, EE, approach, arm
from .scene import GRASP, OROLL, OX, OY, OZ, QL, QR, WALL, SceneOptions

#: The lowered left arm (forearm, wrist and hand) lies along this y (spec "Frames and scene").
WALL_Y = 0.18
#: ... from this x to this x.
WALL_X = (0.66, 1.24)

RIGHT_JOINTS = tuple("right_" + j for j in ACTUATED_JOINT_NAMES)
LEFT_JOINTS = tuple("left_" + j for j in ACTUATED_JOINT_NAMES)


class MovoView:
    """The MOVO playback view (:class:`pyoppt.lab.playback.PlaybackView`).

    ``scene`` sets the URDF's right- and left-arm joints and the object's pose from the state
    (so the wall is up or down as the state says). ``draw_belief`` draws the top view: the
    table, the working area and its grid, the edge column shaded, the wall line (solid when
    down, dashed and faint when up), the saved particles' object (x, y), the true object with
    its radius, and the right hand's grasp point with its approach direction.
    """

    #: From above and behind the robot, looking forward (x up the picture, y to the left), so
    #: that the table, both arms and the object are in view.
    camera = dict(target=(0.78, -0.15, 0.80), distance=1.75, yaw=-90.0, pitch=-58.0)

    def __init__(
        self,
        options: SceneOptions | None = None,
        edge_y: float = 0.02,
        cell: float = 0.08,
        robot: str = "robot",
        obj: str = "object",
    ) -> None:
        self.options = options if options is not None else SceneOptions()
        self.edge_y = edge_y
        self.cell = cell
        self.robot, self.obj = robot, obj
        self._fk = arm("right").fk6

    # The scene ----------------------------------------------------------------------------
    def scene(self, world: Any, state: Sequence[float], changes: Sequence[dict] = ()) -> None:
        sync_world(world, boxes_of(changes))
        s = [float(v) for v in state]
        world.set_joints(self.robot, RIGHT_JOINTS, s[QR])
        world.set_joints(self.robot, LEFT_JOINTS, s[QL])
        if self.obj in world.bodies:
            world.set_pose(self.obj, s[OX : OZ + 1], s[OROLL : OROLL + 3])

    # The belief ---------------------------------------------------------------------------
    def grasp_point(self, state: Sequence[float]) -> tuple[tuple, tuple]:
        """The right hand's grasp point (ee_link) and approach direction in the world frame."""
        frames, rot = self._fk(tuple(float(v) for v in state[QR]))
        return frames[EE], approach(rot)

    def draw_belief(
        self,
        ax: Any,
        particles: np.ndarray,
        state: Sequence[float],
        record: dict,
        changes: Sequence[dict] = (),
    ) -> None:
        from matplotlib.patches import Circle, Polygon, Rectangle

        o = self.options
        s = [float(v) for v in state]
        # Plot coordinates are (y, x): horizontal y (inverted: +y to the left), vertical x.
        tx, ty = o.table_x, o.table_y
        ax.add_patch(
            Rectangle(
                (ty[0], tx[0]),
                ty[1] - ty[0],
                tx[1] - tx[0],
                facecolor="#efe4d6",
                edgecolor="#b59c7c",
                lw=0.8,
                zorder=0,
                label="table",
            )
        )
        (ax0, ax1), (ay0, ay1) = o.area_x, o.area_y
        edge_lo = max(self.edge_y, ay0)
        if edge_lo < ay1:
            ax.add_patch(
                Rectangle(
                    (edge_lo, ax0),
                    ay1 - edge_lo,
                    ax1 - ax0,
                    facecolor="orange",
                    alpha=0.25,
                    lw=0,
                    zorder=1,
                    gid="edge",
                    label=f"edge (y > {self.edge_y:g})",
                )
            )
        for x in _grid(ax0, ax1, self.cell):
            ax.plot([ay0, ay1], [x, x], color="0.6", lw=0.5, zorder=1)
        for y in _grid(ay0, ay1, self.cell):
            ax.plot([y, y], [ax0, ax1], color="0.6", lw=0.5, zorder=1)
        ax.add_patch(
            Rectangle(
                (ay0, ax0),
                ay1 - ay0,
                ax1 - ax0,
                fill=False,
                edgecolor="0.3",
                lw=1.0,
                zorder=2,
                gid="working_area",
                label="working area",
            )
        )
        down = bool(round(s[WALL]))
        ax.plot(
            [WALL_Y, WALL_Y],
            list(WALL_X),
            color="0.25" if down else "0.6",
            ls="-" if down else "--",
            lw=3.0 if down else 1.2,
            alpha=1.0 if down else 0.7,
            zorder=3,
            gid="wall",
            label="wall (down)" if down else "wall (up)",
        )
        for i, b in enumerate(boxes_of(changes)):
            ax.add_patch(
                Polygon(
                    [(y, x) for x, y in b.corners_xy()],
                    closed=True,
                    facecolor="#3573d9",
                    edgecolor="#1d4a91",
                    alpha=0.8,
                    lw=1.0,
                    zorder=3,
                    gid=f"box_{i}",
                    label="box" if i == 0 else None,
                )
            )
        p = np.asarray(particles, float).reshape(len(particles), -1)
        if len(p):
            ax.scatter(
                p[:, OY],
                p[:, OX],
                s=9,
                color="tab:blue",
                alpha=0.45,
                lw=0,
                zorder=4,
                gid="particles",
                label="particles",
            )
        ax.add_patch(
            Circle(
                (s[OY], s[OX]),
                o.object_radius,
                facecolor="none",
                edgecolor="red",
                lw=1.2,
                zorder=5,
                gid="object_radius",
            )
        )
        ax.scatter(
            [s[OY]],
            [s[OX]],
            marker="+",
            s=50,
            color="red",
            zorder=6,
            gid="object",
            label="object" + (" (grasped)" if s[GRASP] else ""),
        )
        ee, app = self.grasp_point(s)
        ax.scatter(
            [ee[1]],
            [ee[0]],
            marker="o",
            s=22,
            facecolor="black",
            edgecolor="white",
            zorder=7,
            gid="grasp_point",
            label="grasp point",
        )
        ax.annotate(
            "",
            xy=(ee[1] + 0.06 * app[1], ee[0] + 0.06 * app[0]),
            xytext=(ee[1], ee[0]),
            arrowprops=dict(arrowstyle="->", color="black", lw=1.0),
            zorder=7,
        )
        ax.set_xlim(ty[1] + 0.07, ty[0] + 0.05)  # +y on the left
        ax.set_ylim(tx[0] - 0.10, tx[1] - 0.13)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("y (m), left")
        ax.set_ylabel("x (m), forward")
        fs = ax.xaxis.label.get_size()  # playback sizes the labels to the frame
        ax.text(
            0.5,
            0.015,
            "top view: x forward (up), y left (to the left)",
            transform=ax.transAxes,
            ha="center",
            va="bottom",
            fontsize=0.8 * fs,
            color="0.25",
            gid="caption",
        )
        ax.legend(loc="upper right", fontsize=0.65 * fs, framealpha=0.8)


def boxes_of(changes: Sequence[dict]) -> list[Box]:
    """The boxes that the recorded change payloads added, in order."""
    return [Box.model_validate(b) for c in changes for b in (c.get("add_boxes") or [])]


def _grid(lo: float, hi: float, cell: float) -> list[float]:
    n = max(1, int(round((hi - lo) / cell)))
    return [lo + k * (hi - lo) / n for k in range(1, n)]


@hookimpl
def pyoppt_playback_view(problem):
    cls = problem.classes.get("planning", {}).get("transition")
    if cls is None or getattr(cls, "name", None) != "movo_wall":
        return None
    options = problem.options["planning"]["transition"]
    reward = problem.options["planning"].get("reward")
    edge_y = getattr(reward, "edge_y", 0.02) if reward is not None else 0.02
    return MovoView(options, edge_y=edge_y, cell=getattr(options, "cell", 0.08))
