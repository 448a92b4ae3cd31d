"""``movo_wall``: the MOVO two-arm transition (spec "Transition").

Right-arm actions move all six joints by +-delta with uniform control error, checked for
collisions at ``substeps`` intermediate configurations: a hit on the table or the left arm stops
the motion at the last free substep; a sweep into the object pushes it along with the contacting
part of the arm. CLOSE attempts a grasp inside the grasp window (p, or p_support next to the
lowered wall); a failed attempt pushes the object one cell. WALL-DOWN / WALL-UP set the left arm.
Whenever the wall is down the object stays on the robot's side of it. Boxes that appear on the
table during an episode (``[[changes]]`` ``add_boxes``, :mod:`.box`) stop the arm as the table
does and stop the object where it touches them.

The single-state ``step`` is plain Python (forward kinematics and capsule checks on tuples), as
the tree search calls it; the batched ``step_batch`` runs arm actions vectorised in numpy (the
same computation) and the other actions through ``step``.
"""

from __future__ import annotations

import math
import random
from typing import NamedTuple

import numpy as np
from pydantic import Field

from pyoppt.contracts.components import ChangeFlag, Transition

from . import collision as col
from .box import (
    Box,
    BoxChange,
    PlacedBox,
    clamp_motion,
    clamp_motion_batch,
    off_table,
    overlapping_batch,
    sync_world,
)
from .markov_chain import PUSH_SPLIT, PushSplit
from .robot import geometry
from .robot.kinematics import ACTUATED, EE, arm
from .scene import (
    CLOSE,
    FINGER_RADIUS,
    FINGER_X,
    GRASP,
    GRIPPER,
    HOME,
    N_ARM_ACTIONS,
    OPEN,
    OX,
    OY,
    PALM_RADIUS,
    RIGHT_START,
    WALL,
    WALL_CONFIG,
    WALL_DOWN,
    WALL_UP,
    WindowOptions,
    action_space,
    arm_capsules,
    arm_capsules_batch,
    arm_deltas,
    left_arm_capsules,
    state_space,
)

#: Any configuration serves the sweep bounds (they use link lengths only).
RIGHT_ARM_REF = RIGHT_START


def _window_plane(ox: float, oy: float, ee, ax, cl, o) -> bool:
    """The table-plane part of the grasp window test: the object axis within the window's
    depth and width in the gripper frame (the approach and closing axes normalised in the
    table plane)."""
    dx, dy = ox - ee[0], oy - ee[1]
    na = math.hypot(ax[0], ax[1]) or 1.0
    nc = math.hypot(cl[0], cl[1]) or 1.0
    along = (dx * ax[0] + dy * ax[1]) / na
    side = (dx * cl[0] + dy * cl[1]) / nc
    return -o.window_behind <= along <= o.window_ahead and abs(side) <= o.window_side


def window_contains(
    ox: float, oy: float, ee, ax, cl, o, low: float, high: float, tilt: float
) -> bool:
    """:meth:`MovoWall.in_window` for window options ``o`` (``WindowOptions``), with the grasp
    point's height band ``low``..``high`` (absolute z) and ``tilt`` the sine of the tilt limit
    worked out once."""
    if not (low <= ee[2] <= high):
        return False
    if abs(ax[2]) > tilt or abs(cl[2]) > tilt:
        return False
    return _window_plane(ox, oy, ee, ax, cl, o)


class StepInfo(NamedTuple):
    """What one transition learned, read by the reward and the terminal."""

    table_hit: bool
    left_arm_hit: bool
    pushed: bool
    grasp_attempt: bool
    grasp_success: bool
    out_of_bounds: bool
    ee: tuple  # grasp point after the step
    approach: tuple  # ee x axis
    closing: tuple  # ee y axis
    ee_down: float  # ee z axis, z component (-1 when level)
    box_hit: bool = False  # the arm would have entered a box on the table (a collision)


INFO_FIELDS = StepInfo._fields
#: The flags of a step, each a (B,) bool array in step_batch's info.
BOOL_FIELDS = INFO_FIELDS[:6] + ("box_hit",)


class WallOptions(WindowOptions):
    grasp_probability: float = Field(
        0.8, ge=0, le=1, description="p: grasp success inside the window (0.8 the tube, 0.5 a ball)"
    )
    support_probability: float = Field(
        0.95,
        ge=0,
        le=1,
        description="p_support: success with the wall down and the object within one cell of it",
    )
    cell: float = Field(
        0.08,
        gt=0,
        description="grid cell size; a failed grasp pushes the "
        "object this far, and 'next to the wall' is "
        "within this distance of the wall limit",
    )
    delta: float = Field(0.05, gt=0, description="joint increment of an arm action (rad)")
    control_noise: float = Field(0.01, ge=0, description="uniform control error per joint, +-")
    substeps: int = Field(
        3,
        ge=3,
        description="intermediate configurations checked per move (the spec asks for at least 3)",
    )
    wall_actions: bool = Field(True, description="offer WALL-DOWN and WALL-UP")
    wait: bool = Field(
        True,
        description="keep OPEN legal with the hand already open: the spec's "
        "action set, where it is the one action that spends a step without "
        "moving an arm; false leaves it out, and a wall toggle then stands in "
        "for waiting",
    )
    push_split: PushSplit = Field(
        PUSH_SPLIT,
        description="how a failed grasp pushes the object one cell: probabilities of "
        "(robot-wards, straight, away) along x, with one cell towards the edge, or by the "
        "lowered wall (along it robot-wards, stay, away); three non-negative numbers summing to "
        "1, shared with the heuristic's chain through [model] (docs/movo.md)",
    )
    contact_tolerance: float = Field(
        0.001,
        ge=0,
        description="penetration below this is a "
        "touch, not a collision (the palm face touches an object at "
        "the window's rear limit)",
    )


class MovoWall(Transition):
    """MOVO two-arm wall task: arm motion with collisions and pushing, grasps, the wall."""

    reads_state = state_space().names

    name = "movo_wall"
    Options = WallOptions
    Change = BoxChange

    def __init__(self, options: WallOptions, context) -> None:
        super().__init__(options, context)
        o = options
        self.state_space = state_space()
        self.action_space = action_space(o.wall_actions)
        self.right = arm("right")
        self._fk = self.right.fk6
        self._lo, self._hi = self.right.lower6, self.right.upper6
        self._deltas = arm_deltas(o.delta)
        self._left = {0: left_arm_capsules(HOME), 1: left_arm_capsules(WALL_CONFIG)}
        self._left_boxes = {
            k: [col.segment_aabb(p0, p1, r) for p0, p1, r in caps] for k, caps in self._left.items()
        }
        self._left_whole = {
            k: tuple(
                f(b[i] for b in boxes)
                for f, i in ((min, 0), (min, 1), (min, 2), (max, 3), (max, 4), (max, 5))
            )
            for k, boxes in self._left_boxes.items()
        }
        self._left_arrays = {
            k: (
                np.array([c[0] for c in caps]),
                np.array([c[1] for c in caps]),
                np.array([c[2] for c in caps]),
            )
            for k, caps in self._left.items()
        }
        self._table_min = (o.table_x[0], o.table_y[0], -1.0)
        self._table_max = (o.table_x[1], o.table_y[1], o.table_top)
        self._obj_z = (o.table_top, o.table_top + o.object_height)
        self._tilt = math.sin(math.radians(o.window_tilt_deg))
        arm_actions = tuple(range(N_ARM_ACTIONS))
        self._legal = {
            (wall, grip): arm_actions
            + ((OPEN,) if grip or o.wait else ())
            + (() if grip else (CLOSE,))
            + (((WALL_UP,) if wall else (WALL_DOWN,)) if o.wall_actions else ())
            for wall in (0, 1)
            for grip in (0, 1)
        }
        #: boxes on the table (changes), with their frames
        self.boxes: list[Box] = []
        self._boxes: list[PlacedBox] = []
        self._reach = self._sweep_bounds()
        # numba's import and the kernels' load (cached after the first compile) come with the
        # first MOVO transition, not with the plugin's registration
        from . import compiled

        self._arm_move = compiled.arm_move
        self._compiled = self._compiled_scene(compiled)
        # Load the kernels now (from numba's cache, or compiled on a first run), not inside the
        # first planning step's timer
        prm, lo, hi, n, left, left_boxes, left_whole = self._compiled
        self._arm_move(
            RIGHT_START,
            0.9,
            -0.1,
            0,
            self._deltas[0],
            (0.5,) * 6,
            lo,
            hi,
            n,
            prm,
            left,
            left_boxes,
            left_whole,
        )
        self._object_reach = max(max(self._reach), 2.0 * o.cell)
        if context.role == "execution":  # an episode starts from the table as written
            sync_world(context.world, [])

    # Changes: boxes on the table ------------------------------------------------------------
    def _sweep_bounds(self) -> list[float]:
        """For each arm capsule, a bound on how far any point of its axis moves in one arm
        action: the sum over the joints before it of the largest joint step (delta plus the
        control error) times the point's distance from the joint along the chain (link lengths,
        which do not depend on the configuration). The capsule's gap to a box changes by no more
        than that in one step."""
        o = self.options
        frames, rot = self._fk(RIGHT_ARM_REF)
        caps = arm_capsules(frames, rot)
        links = [math.dist(frames[i], frames[i + 1]) for i in range(len(frames) - 1)]
        step = o.delta + o.control_noise
        origins = [j + 1 for j in ACTUATED]  # joint j of the 7-chain turns at frame j + 1
        # each capsule's end points: (frame they hang from, distance from that frame)
        ends = [[(k, 0.0), (k + 1, 0.0)] for k in range(1, 7)]
        ends += [[(7, math.dist(frames[7], p)) for p in (p0, p1)] for p0, p1, _ in caps[6:]]
        bounds = []
        for end in ends:
            total = 0.0
            for origin in origins:
                far = max((sum(links[origin:a]) + off) if a >= origin else 0.0 for a, off in end)
                total += step * far
            bounds.append(total)
        return bounds

    def apply_change(self, change: BoxChange) -> None:
        """The boxes appear: checked against this component's own table, then obstacles of
        every later step. The execution component puts them into the pybullet world too."""
        o = self.options
        for b in change.add_boxes:
            problem = off_table(b, o.table_top, o.table_x, o.table_y)
            if problem:
                raise ValueError(problem)
        self.boxes = self.boxes + list(change.add_boxes)
        self._boxes = [PlacedBox(b) for b in self.boxes]
        if self.context.role == "execution":
            sync_world(self.context.world, self.boxes)

    def change_flags(self, change: BoxChange, states: np.ndarray) -> np.ndarray:
        """DELETED where the right arm's capsules or the object overlap a new box (by more
        than ``contact_tolerance``, the touch the transition allows); REWARD | TRANSITION where
        one arm action could reach a new box (a capsule's gap is below its sweep bound) or could
        move the object onto one (the object's gap below the farthest an arm sweep or a failed
        grasp can carry it). Everything else is untouched: the box changes nothing else."""
        s = np.asarray(states, dtype=float).reshape(len(states), -1)
        flags = np.zeros(len(s), dtype=np.int64)
        if not len(s):
            return flags
        o = self.options
        tol = -o.contact_tolerance
        frames, rot = self.right.fk6_batch(s[:, 6:12])
        caps = arm_capsules_batch(frames, rot)
        deleted = np.zeros(len(s), bool)
        near = np.zeros(len(s), bool)
        for b in (PlacedBox(b) for b in change.add_boxes):
            for (p0, p1, r), reach in zip(caps, self._reach):
                gap = b.capsule_gap_batch(p0, p1, r)
                deleted |= gap < tol
                near |= gap < reach
            gap = b.circle_gap_batch(s[:, OX], s[:, OY], o.object_radius)
            deleted |= gap < tol
            near |= gap < self._object_reach
        flags[near] |= int(ChangeFlag.REWARD | ChangeFlag.TRANSITION)
        flags[deleted] = int(ChangeFlag.DELETED)
        return flags

    def impossible_batch(self, states: np.ndarray) -> np.ndarray:
        """(B,) bool: the arm or the object overlaps a box on the table."""
        o = self.options
        return overlapping_batch(self._boxes, states, o.object_radius, o.contact_tolerance)

    def legal_actions(self, state: tuple) -> tuple[int, ...]:
        """No actions that cannot change anything: CLOSE with the hand closed, WALL-DOWN with
        the wall down, WALL-UP with it up, and OPEN with the hand open unless it is the wait
        (the ``wait`` option). The flags are observed exactly, so every particle of a belief
        node shares them."""
        return self._legal[(int(state[WALL]), int(state[GRIPPER]))]

    # The arm ------------------------------------------------------------------------------
    def _hits(self, caps, wall: int) -> tuple[bool, bool]:
        """Whether the right arm's capsules hit the table (or a box on it) and/or the left
        arm."""
        tol = -self.options.contact_tolerance
        tmin, tmax = self._table_min, self._table_max
        left, boxes, whole = self._left[wall], self._left_boxes[wall], self._left_whole[wall]
        table = leftarm = False
        top = tmax[2]
        for p0, p1, r in caps:
            if (
                not table
                and (p0[2] < top + r or p1[2] < top + r)
                and col.capsule_box_gap(p0, p1, r, tmin, tmax) < tol
            ):
                table = True
            if not leftarm:
                box = col.segment_aabb(p0, p1, r)
                if col.aabb_overlap(box, whole):
                    for (q0, q1, rq), qbox in zip(left, boxes):
                        if (
                            col.aabb_overlap(box, qbox)
                            and col.capsule_capsule(p0, p1, r, q0, q1, rq) < tol
                        ):
                            leftarm = True
                            break
            if table and leftarm:
                break
        return table, leftarm

    def _box_hit(self, caps) -> bool:
        """Whether the right arm's capsules enter a box on the table."""
        tol = -self.options.contact_tolerance
        for b in self._boxes:
            for p0, p1, r in caps:
                if col.aabb_overlap(col.segment_aabb(p0, p1, r), b.aabb) and (
                    b.capsule_gap(p0, p1, r) < tol
                ):
                    return True
        return False

    def _push(self, caps_prev, q_prev, caps, ox: float, oy: float):
        """Object (x, y) after the arm moved from ``q_prev`` (capsules ``caps_prev``, built here
        on first need) to these capsules; and the previous capsules."""
        o = self.options
        z0, z1 = self._obj_z
        rad = o.object_radius
        tol = -o.contact_tolerance
        best = None
        for i, (p0, p1, r) in enumerate(caps):
            reach = r + rad
            # broad phase in the table plane: the capsule's box around the object's axis
            if (
                min(p0[0], p1[0]) - reach > ox
                or max(p0[0], p1[0]) + reach < ox
                or min(p0[1], p1[1]) - reach > oy
                or max(p0[1], p1[1]) + reach < oy
                or min(p0[2], p1[2]) - r > z1
                or max(p0[2], p1[2]) + r < z0
            ):
                continue
            gap, c = col.capsule_vertical_cylinder(p0, p1, r, ox, oy, z0, z1, rad)
            if gap < tol and (best is None or gap < best[0]):
                best = (gap, i, c)
        if best is None:
            return ox, oy, False, caps_prev
        if caps_prev is None:
            caps_prev = arm_capsules(*self._fk(q_prev))
        gap, i, c = best
        (p0, p1, _), (q0, q1, r0) = caps[i], caps_prev[i]
        # Only a sweep into the object pushes it: a part that touched it one substep ago and
        # went no deeper moves along it or away. (A failed grasp's push can leave the object
        # inside the arm; had every move from there pushed, the planner would wait there.)
        was = col.capsule_vertical_cylinder(q0, q1, r0, ox, oy, z0, z1, rad)[0]
        if was < tol and gap >= was:
            return ox, oy, False, caps_prev
        # The contacting point of the arm, now and one substep ago: the object moves with it in
        # the table plane.
        ux, uy, uz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
        n2 = ux * ux + uy * uy + uz * uz
        t = (
            ((c[0] - p0[0]) * ux + (c[1] - p0[1]) * uy + (c[2] - p0[2]) * uz) / n2
            if n2 > 0
            else 0.0
        )
        return (
            ox + c[0] - (q0[0] + t * (q1[0] - q0[0])),
            oy + c[1] - (q0[1] + t * (q1[1] - q0[1])),
            True,
            caps_prev,
        )

    def in_window(self, ox: float, oy: float, ee, ax, cl) -> bool:
        o = self.options
        h = ee[2] - o.table_top
        if not (o.window_height[0] <= h <= o.window_height[1]):
            return False
        if abs(ax[2]) > self._tilt or abs(cl[2]) > self._tilt:
            return False
        return _window_plane(ox, oy, ee, ax, cl, o)

    def _inside(self, x: float, y: float, wall: int) -> bool:
        o = self.options
        y_max = max(o.area_y[1], o.wall_y_limit) if wall else o.area_y[1]
        return o.area_x[0] <= x <= o.area_x[1] and o.area_y[0] <= y <= y_max + 1e-9

    # The step ------------------------------------------------------------------------------
    def _compiled_scene(self, compiled):
        """The numbers :func:`.compiled.arm_move` reads: the params array, the joint limits and
        increments, and the left arm's capsules and boxes for each wall state."""
        o = self.options
        prm = np.zeros(compiled.N_PARAMS)
        prm[compiled.P_TOL] = -o.contact_tolerance
        prm[compiled.P_Z0], prm[compiled.P_Z1] = self._obj_z
        prm[compiled.P_RAD] = o.object_radius
        prm[compiled.P_TMINX : compiled.P_TMINZ + 1] = self._table_min
        prm[compiled.P_TMAXX : compiled.P_TMAXZ + 1] = self._table_max
        prm[compiled.P_NOISE] = o.control_noise
        prm[compiled.P_PALM_REACH] = geometry.PALM_LENGTH - PALM_RADIUS
        prm[compiled.P_PALM_R] = PALM_RADIUS
        prm[compiled.P_FINGER_OFF] = geometry.FINGER_OFFSET_Y
        prm[compiled.P_FX0], prm[compiled.P_FX1] = FINGER_X
        prm[compiled.P_FINGER_R] = FINGER_RADIUS
        prm[compiled.P_WALL_Y] = o.wall_y_limit
        prm[compiled.P_AX0], prm[compiled.P_AX1] = o.area_x
        prm[compiled.P_AY0] = o.area_y[0]
        # as _inside computes them
        prm[compiled.P_YMAX_UP] = o.area_y[1] + 1e-9
        prm[compiled.P_YMAX_DOWN] = max(o.area_y[1], o.wall_y_limit) + 1e-9
        prm[compiled.P_R1 : compiled.P_R1 + 6] = [
            r for _, _, r in arm_capsules(*self._fk(HOME))[:6]
        ]
        left = np.array(
            [[(*p0, *p1, r) for p0, p1, r in self._left[w]] for w in (0, 1)], dtype=float
        )
        left_boxes = np.array([self._left_boxes[w] for w in (0, 1)], dtype=float)
        left_whole = np.array([self._left_whole[w] for w in (0, 1)], dtype=float)
        return prm, self._lo, self._hi, o.substeps, left, left_boxes, left_whole

    def arm_scene(self) -> tuple:
        """What :func:`.compiled.arm_move` reads of the scene besides the joint limits: the
        params array, the left arm's capsules, their boxes and the boxes' hull (for each wall
        flag), and the substeps. Boxes placed by changes are not in it."""
        prm, _, _, n, left, left_boxes, left_whole = self._compiled
        return prm, left, left_boxes, left_whole, n

    def step(self, state: tuple, action: int, rand: random.Random) -> tuple[tuple, StepInfo]:
        """:meth:`step_reference`, with arm actions compiled (:func:`.compiled.arm_move`, the
        same arithmetic; ``tests/test_compiled.py``). With boxes on the table, and for the
        other actions, the reference itself."""
        if action >= N_ARM_ACTIONS or self._boxes:
            return self.step_reference(state, action, rand)
        r = rand.random
        prm, lo, hi, n, left, left_boxes, left_whole = self._compiled
        wall = int(state[WALL])
        q, ox, oy, t_hit, l_hit, pushed, out, ee, ax, cl, ez = self._arm_move(
            state[6:12],
            state[OX],
            state[OY],
            wall,
            self._deltas[action],
            (r(), r(), r(), r(), r(), r()),
            lo,
            hi,
            n,
            prm,
            left,
            left_boxes,
            left_whole,
        )
        return (ox, oy) + state[2:6] + q + state[12:], StepInfo(
            t_hit, l_hit, pushed, False, False, out, ee, ax, cl, ez, False
        )

    def step_reference(
        self, state: tuple, action: int, rand: random.Random
    ) -> tuple[tuple, StepInfo]:
        """The step in plain Python: the reference of the compiled arm move (and the step with
        boxes on the table, and of the actions that do not move the right arm)."""
        o = self.options
        s = list(state)
        ox, oy = s[OX], s[OY]
        wall = int(s[WALL])
        q = s[6:12]
        table_hit = left_hit = pushed = attempt = success = box_hit = False
        boxes = self._boxes
        if action < N_ARM_ACTIONS:
            d = self._deltas[action]
            noise = o.control_noise
            lo, hi = self._lo, self._hi
            target = [
                min(max(q[j] + d[j] + (2.0 * rand.random() - 1.0) * noise, lo[j]), hi[j])
                for j in range(6)
            ]
            n = o.substeps
            # The start configuration's kinematics are needed only if the first substep pushes
            # or collides: computed then, not on every step.
            prev_frames = prev_rot = prev_caps = None
            prev_q = q
            for k in range(1, n + 1):
                f = k / n
                qk = [q[j] + f * (target[j] - q[j]) for j in range(6)]
                fk_frames, fk_rot = self._fk(qk)
                caps = arm_capsules(fk_frames, fk_rot)
                t_hit, l_hit = self._hits(caps, wall)
                b_hit = bool(boxes) and self._box_hit(caps)
                if t_hit or l_hit or b_hit:
                    table_hit |= t_hit
                    left_hit |= l_hit
                    box_hit |= b_hit
                    break  # stop at the last free substep
                nx, ny, p, _ = self._push(prev_caps, prev_q, caps, ox, oy)
                if p and boxes:  # the object slides until it touches a box
                    nx, ny = clamp_motion(boxes, ox, oy, nx, ny, o.object_radius)
                ox, oy = nx, ny
                pushed |= p
                prev_frames, prev_rot, prev_q, prev_caps = fk_frames, fk_rot, qk, caps
            if prev_frames is None:
                prev_frames, prev_rot = self._fk(q)
            frames, rot, q = prev_frames, prev_rot, prev_q
            s[6:12] = q
        else:
            frames, rot = self._fk(q)
        if action == CLOSE:
            ee = frames[EE]
            ax = (rot[0][0], rot[1][0], rot[2][0])
            cl = (rot[0][1], rot[1][1], rot[2][1])
            if s[GRIPPER] == 0 and not s[GRASP] and self.in_window(ox, oy, ee, ax, cl):
                attempt = True
                limit = o.wall_y_limit
                near_wall = wall and oy >= limit - o.cell
                p = o.support_probability if near_wall else o.grasp_probability
                if rand.random() < p:
                    success = True
                    s[GRASP] = 1.0
                else:
                    # push_split: robot-wards (-x), straight, away (+x); by the wall the
                    # push runs along it (or leaves the object), elsewhere also one cell
                    # towards the edge (+y)
                    u = rand.random()
                    towards, _, away = o.push_split
                    ox += -o.cell if u < towards else (o.cell if u >= 1.0 - away else 0.0)
                    if not near_wall:
                        oy += o.cell
            s[GRIPPER] = 1.0
        elif action == OPEN:
            s[GRIPPER] = 0.0
            s[GRASP] = 0.0
        elif action == WALL_DOWN and o.wall_actions:
            s[12:18] = WALL_CONFIG
            s[WALL] = 1.0
            wall = 1
        elif action == WALL_UP and o.wall_actions:
            s[12:18] = HOME
            s[WALL] = 0.0
            wall = 0
        if boxes and action >= N_ARM_ACTIONS:  # a failed grasp's push stops at a box
            ox, oy = clamp_motion(boxes, state[OX], state[OY], ox, oy, o.object_radius)
        if wall and oy > o.wall_y_limit:
            oy = o.wall_y_limit  # the wall blocks: the object stays on the robot's side
        s[OX], s[OY] = ox, oy
        out = not self._inside(ox, oy, wall)
        ax = (rot[0][0], rot[1][0], rot[2][0])
        cl = (rot[0][1], rot[1][1], rot[2][1])
        info = StepInfo(
            table_hit,
            left_hit,
            pushed,
            attempt,
            success,
            out,
            frames[EE],
            ax,
            cl,
            rot[2][2],
            box_hit,
        )
        return tuple(s), info

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Batched: arm actions run vectorised over the particles (the belief update moves every
        particle with the same action); the other actions run the single-state step."""
        states = np.asarray(states, dtype=float)
        actions = np.asarray(actions)
        out = states.copy()
        info = {f: np.zeros(len(states), bool) for f in BOOL_FIELDS}
        info.update(
            ee=np.zeros((len(states), 3)),
            approach=np.zeros((len(states), 3)),
            closing=np.zeros((len(states), 3)),
            ee_down=np.zeros(len(states)),
        )
        arm_rows = np.flatnonzero(actions < N_ARM_ACTIONS)
        if len(arm_rows):
            nxt, part = self._move_batch(states[arm_rows], actions[arm_rows], rng)
            out[arm_rows] = nxt
            for k, v in part.items():
                info[k][arm_rows] = v
        other = np.flatnonzero(actions >= N_ARM_ACTIONS)
        if len(other):
            rand = random.Random(int(rng.integers(2**63)))
            for i in other.tolist():
                nxt, one = self.step(tuple(states[i].tolist()), int(actions[i]), rand)
                out[i] = nxt
                for k, v in zip(INFO_FIELDS, one):
                    info[k][i] = v
        return out, info

    def _move_batch(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator):
        """The arm branch of :meth:`step` over a batch, the same computation in numpy."""
        o = self.options
        b = len(states)
        q = states[:, 6:12]
        deltas = np.asarray(self._deltas)[actions]
        noise = rng.uniform(-1.0, 1.0, (b, 6)) * o.control_noise
        target = np.clip(q + deltas + noise, self._lo, self._hi)
        wall = states[:, WALL].astype(int)
        ox, oy = states[:, OX].copy(), states[:, OY].copy()
        tol = -o.contact_tolerance
        z0, z1 = self._obj_z
        fk = self.right.fk6_batch
        frames, rot = fk(q)
        prev_q, prev_frames, prev_rot = q.copy(), frames, rot
        prev_caps = arm_capsules_batch(frames, rot)
        moving = np.ones(b, bool)  # rows not yet stopped by a collision
        table_hit = np.zeros(b, bool)
        left_hit = np.zeros(b, bool)
        box_hit = np.zeros(b, bool)
        pushed = np.zeros(b, bool)
        boxes = self._boxes
        for k in range(1, o.substeps + 1):
            qk = q + (k / o.substeps) * (target - q)
            fr, ro = fk(qk)
            caps = arm_capsules_batch(fr, ro)
            t_hit = np.zeros(b, bool)
            l_hit = np.zeros(b, bool)
            b_hit = np.zeros(b, bool)
            for p0, p1, r in caps:
                for bx in boxes:
                    lo, hi = np.minimum(p0, p1) - r, np.maximum(p0, p1) + r
                    rows = np.flatnonzero(
                        np.all(lo <= bx.aabb[3:], axis=1) & np.all(hi >= bx.aabb[:3], axis=1)
                    )
                    if len(rows):
                        b_hit[rows] |= bx.capsule_gap_batch(p0[rows], p1[rows], r) < tol
                low = np.minimum(p0[:, 2], p1[:, 2]) - r < self._table_max[2]
                if low.any():
                    t_hit[low] |= (
                        col.capsule_box_gap_batch(
                            p0[low], p1[low], r, self._table_min, self._table_max
                        )
                        < tol
                    )
                for w in (0, 1):
                    # broad phase: the capsule's box against the whole left arm's box
                    wb = self._left_whole[w]
                    lo, hi = np.minimum(p0, p1) - r, np.maximum(p0, p1) + r
                    rows = np.flatnonzero(
                        (wall == w) & np.all(lo <= wb[3:], axis=1) & np.all(hi >= wb[:3], axis=1)
                    )
                    if not len(rows):
                        continue
                    lq0, lq1, lr = self._left_arrays[w]
                    n_left = len(lr)
                    gap = col.capsule_capsule_batch(
                        np.repeat(p0[rows], n_left, axis=0),
                        np.repeat(p1[rows], n_left, axis=0),
                        r,
                        np.tile(lq0, (len(rows), 1)),
                        np.tile(lq1, (len(rows), 1)),
                        np.tile(lr, len(rows)),
                    )
                    l_hit[rows] |= (gap.reshape(len(rows), n_left) < tol).any(axis=1)
            hit = moving & (t_hit | l_hit | b_hit)
            table_hit |= hit & t_hit
            left_hit |= hit & l_hit
            box_hit |= hit & b_hit
            moving &= ~hit
            # Pushing, for rows still moving: the deepest contact moves the object with it.
            best_gap = np.full(b, np.inf)
            was_gap = np.full(b, np.inf)
            dx, dy = np.zeros(b), np.zeros(b)
            reach = o.object_radius
            for (p0, p1, r), (q0, q1, _) in zip(caps, prev_caps):
                near = (
                    moving
                    & (np.minimum(p0[:, 0], p1[:, 0]) - r - reach <= ox)
                    & (np.maximum(p0[:, 0], p1[:, 0]) + r + reach >= ox)
                    & (np.minimum(p0[:, 1], p1[:, 1]) - r - reach <= oy)
                    & (np.maximum(p0[:, 1], p1[:, 1]) + r + reach >= oy)
                    & (np.minimum(p0[:, 2], p1[:, 2]) - r <= z1)
                )
                if not near.any():
                    continue
                gap = np.full(b, np.inf)
                point = np.zeros((b, 3))
                g, pt = col.capsule_vertical_cylinder_batch(
                    p0[near], p1[near], r, ox[near], oy[near], z0, z1, o.object_radius
                )
                gap[near], point[near] = g, pt
                seg = p1 - p0
                n2 = np.einsum("ij,ij->i", seg, seg)
                s = np.where(
                    n2 > 0, np.einsum("ij,ij->i", point - p0, seg) / np.where(n2 > 0, n2, 1.0), 0.0
                )
                before = q0 + s[:, None] * (q1 - q0)
                better = moving & (gap < tol) & (gap < best_gap)
                if better.any():  # this part's gap one substep ago (MovoWall._push)
                    was_gap[better] = col.capsule_vertical_cylinder_batch(
                        q0[better], q1[better], r, ox[better], oy[better], z0, z1, o.object_radius
                    )[0]
                best_gap = np.where(better, gap, best_gap)
                dx = np.where(better, point[:, 0] - before[:, 0], dx)
                dy = np.where(better, point[:, 1] - before[:, 1], dy)
            contact = np.isfinite(best_gap) & ~((was_gap < tol) & (best_gap >= was_gap))
            dx, dy = np.where(contact, dx, 0.0), np.where(contact, dy, 0.0)
            if boxes and contact.any():  # the object slides until it touches a box
                nx, ny = clamp_motion_batch(boxes, ox, oy, ox + dx, oy + dy, o.object_radius)
                ox, oy = np.where(contact, nx, ox), np.where(contact, ny, oy)
            else:
                ox, oy = ox + dx, oy + dy
            pushed |= contact
            keep = moving[:, None]
            prev_q = np.where(keep, qk, prev_q)
            prev_frames = np.where(keep[:, :, None], fr, prev_frames)
            prev_rot = np.where(keep[:, :, None], ro, prev_rot)
            prev_caps = [
                (np.where(keep, c[0], pc[0]), np.where(keep, c[1], pc[1]), c[2])
                for c, pc in zip(caps, prev_caps)
            ]
        out = states.copy()
        out[:, 6:12] = prev_q
        down = wall == 1
        oy = np.where(down & (oy > o.wall_y_limit), o.wall_y_limit, oy)
        out[:, OX], out[:, OY] = ox, oy
        y_max = np.where(down, max(o.area_y[1], o.wall_y_limit), o.area_y[1]) + 1e-9
        inside = (ox >= o.area_x[0]) & (ox <= o.area_x[1]) & (oy >= o.area_y[0]) & (oy <= y_max)
        return out, {
            "table_hit": table_hit,
            "left_arm_hit": left_hit,
            "box_hit": box_hit,
            "pushed": pushed,
            "out_of_bounds": ~inside,
            "ee": prev_frames[:, EE],
            "approach": prev_rot[:, :, 0],
            "closing": prev_rot[:, :, 1],
            "ee_down": prev_rot[:, 2, 2],
        }


def single_info(info: dict[str, np.ndarray], i: int) -> StepInfo:
    return StepInfo(
        *(
            tuple(v[i]) if np.ndim(v[i]) else v[i].item()
            for v in (info[f] for f in INFO_FIELDS if f in info)
        )
    )
