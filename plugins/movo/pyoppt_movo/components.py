"""The MOVO observation, reward, terminal, initial belief and heuristics (spec sections of the
same names). The transition, which the others read through its ``StepInfo``, is in
:mod:`.transition`."""

from __future__ import annotations

import math
import random
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from pyoppt.contracts.components import (
    Heuristic,
    InitialBelief,
    Observation,
    Options,
    Reward,
    Terminal,
)
from pyoppt.contracts.spaces import Dimension, Space

from . import markov_chain
from .box import BoxChange, PlacedBox, overlapping_batch
from .robot.kinematics import EE, arm
from .scene import (
    CLOSE,
    GRASP,
    GRIPPER,
    HOME,
    OPEN,
    OX,
    OY,
    OZ,
    RIGHT_START,
    STATE_SIZE,
    WALL,
    WALL_CONFIG,
    WALL_DOWN,
    WALL_UP,
    SceneOptions,
    WindowOptions,
    state_space,
)
from .transition import StepInfo, single_info, window_contains

#: The MOVO state's dimensions (scene.state_space), which every MOVO component reads.
STATE_NAMES = state_space().names


# Observation ---------------------------------------------------------------------------------
class SensorOptions(WindowOptions):
    object_noise: float = Field(0.03, ge=0, description="object (x, y) error, uniform +-")
    encoder_noise: float = Field(0.05, ge=0, description="right-arm encoder error, uniform +-")
    # Redraws happen every step (rejuvenation, replenishment), so a margin m widens the belief
    # every step, and the next observation box (half-width a) trims it back by about w^2/(4a)
    # a side: the belief can not get narrower than w = 2 sqrt(a m). With 5 mm and 0.02 rad
    # that floor was +-2.4 cm for the object and more than the whole encoder box for the joints,
    # so waiting never sharpened the belief (docs/movo.md, 'Particle depletion'). Too small a
    # margin lets resampling lose the extremes until the truth falls outside. Measured over 30
    # waits (studies/wall_behaviour/tools/movo_belief_waits.py): 0.1 mm keeps the truth inside
    # in 240 of 240 with a spread 1.4 times the exact posterior's (0.5 mm: 3.1 times); for the
    # six joints 0.2 mrad keeps it inside in 238 of 240, 1.4 times (0.5 mrad: 239, 2.1 times;
    # none: 135).
    object_margin: float = Field(
        0.0001,
        ge=0,
        description="consistent states: how far beyond "
        "the particles' own extent a redrawn object may lie (m)",
    )
    joint_margin: float = Field(
        0.0002, ge=0, description="consistent states: the same for redrawn joints (rad)"
    )
    # A CLOSE that leaves the hand empty and the object where it was rules out every state with
    # the object in the grasp window, and the belief update drops them. The redraws above are
    # uniform in boxes and knew nothing of that: some of each step's redrawn states went back
    # into the window (13.7 % in test_step_limit's belief), and the planner, seeing 11-64 % of
    # its belief there again, closed and reopened the hand every other step beside a ball just
    # outside the window (docs/results/movo.md, "The step-limit effect").
    keep_window_side: bool = Field(
        True,
        description="consistent states: a state redrawn from one with the object outside the "
        "grasp window (or inside it) stays outside (inside); redrawn up to window_redraws times, "
        "then taken as drawn",
    )
    window_redraws: int = Field(8, ge=0, description="redraws for keep_window_side")


def _box_bounds(
    centre: np.ndarray, half: float, values: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """The box centre +- half, cut per axis to the extent of ``values`` widened by ``margin``;
    axes where the two do not overlap keep the whole box."""
    lo, hi = centre - half, centre + half
    if len(values):
        vlo, vhi = values.min(axis=0) - margin, values.max(axis=0) + margin
        clo, chi = np.maximum(lo, vlo), np.minimum(hi, vhi)
        overlap = clo <= chi
        lo, hi = np.where(overlap, clo, lo), np.where(overlap, chi, hi)
    return lo, hi


class MovoSensors(Observation):
    """Object (x, y) and right-arm encoders with uniform errors; wall, gripper and grasp flags
    exact. Encoders do not split the belief tree (``group=False``)."""

    reads_state = STATE_NAMES

    name = "movo_sensors"
    Options = SensorOptions
    Change = BoxChange

    def __init__(self, options: SensorOptions, context) -> None:
        super().__init__(options, context)
        dims = [Dimension("object_x"), Dimension("object_y")]
        dims += [Dimension(f"encoder_{i}", group=False) for i in range(6)]
        dims += [Dimension(n, 0, 1, discrete=True) for n in ("wall", "gripper", "grasp")]
        self.observation_space = Space(tuple(dims))
        self._boxes: list[PlacedBox] = []
        self._pose: Any = None  # compiled.pose, loaded with the first window test

    def apply_change(self, change: BoxChange) -> None:
        """Boxes on the table: the states it builds keep the arm and the object out of them
        (what it observes does not change)."""
        self._boxes = self._boxes + [PlacedBox(b) for b in change.add_boxes]

    def sample(self, next_state: tuple, action: int, rand: random.Random) -> tuple:
        a, e = self.options.object_noise, self.options.encoder_noise
        r = rand.random
        s = next_state
        # one tuple display, evaluated left to right: the numbers are drawn in the order of
        # the generator expression this replaced, and the sums are the same
        return (
            s[OX] + (2 * r() - 1) * a,
            s[OY] + (2 * r() - 1) * a,
            s[6] + (2 * r() - 1) * e,
            s[7] + (2 * r() - 1) * e,
            s[8] + (2 * r() - 1) * e,
            s[9] + (2 * r() - 1) * e,
            s[10] + (2 * r() - 1) * e,
            s[11] + (2 * r() - 1) * e,
            s[WALL],
            s[GRIPPER],
            s[GRASP],
        )

    def sample_batch(self, next_states, actions, rng):
        s = np.asarray(next_states, float)
        b = len(s)
        obj = s[:, [OX, OY]] + rng.uniform(-1, 1, (b, 2)) * self.options.object_noise
        enc = s[:, 6:12] + rng.uniform(-1, 1, (b, 6)) * self.options.encoder_noise
        return np.concatenate([obj, enc, s[:, [WALL, GRIPPER, GRASP]]], axis=1)

    def consistent_states_batch(self, observation, states, rng):
        """States like ``states`` that agree with ``observation``: for rejuvenation and for a
        depleted belief. The object (x, y) is redrawn uniformly inside the observation's noise
        box intersected with the given states' own extent widened by ``object_margin`` (the
        exact posterior of a resting object under uniform noise is uniform on an intersection of
        such boxes); when they do not overlap, inside the whole box. The right-arm joints are
        redrawn the same way in the encoder box. Flags come from the observation."""
        o = np.asarray(observation, float)
        given = np.asarray(states, float)
        s = np.array(given)
        opt = self.options
        n = len(s)
        obj_lo, obj_hi = _box_bounds(o[:2], opt.object_noise, given[:, [OX, OY]], opt.object_margin)
        # All joints, not just those the encoders rule out: a waiting arm has no control noise,
        # so keeping the agreeing joints let resampling copy them down to one value in about
        # 13 waits, a belief sure of a hand pose that the encoders had not pinned down.
        q_lo, q_hi = _box_bounds(o[2:8], opt.encoder_noise, given[:, 6:12], opt.joint_margin)
        s[:, [OX, OY]] = obj_lo + rng.random((n, 2)) * (obj_hi - obj_lo)
        s[:, 6:12] = q_lo + rng.random((n, 6)) * (q_hi - q_lo)
        if opt.keep_window_side and n:
            # each redrawn state on the side of the grasp window its given state was on
            side = self.in_window_batch(given)
            for _ in range(opt.window_redraws):
                flip = np.flatnonzero(self.in_window_batch(s) != side)
                if not len(flip):
                    break
                m = len(flip)
                s[flip[:, None], [OX, OY]] = obj_lo + rng.random((m, 2)) * (obj_hi - obj_lo)
                s[flip, 6:12] = q_lo + rng.random((m, 6)) * (q_hi - q_lo)
        s[:, [WALL, GRIPPER, GRASP]] = o[8:11]
        s[:, 12:18] = WALL_CONFIG if o[8] else HOME
        if o[8]:  # nothing lies beyond a lowered wall
            s[:, OY] = np.minimum(s[:, OY], opt.wall_y_limit)
        if self._boxes:  # nor inside a box on the table: keep such a row as it was given
            bad = overlapping_batch(self._boxes, s, opt.object_radius, 0.001)
            if bad.any():
                s[bad] = np.asarray(states, float)[bad]
        return s

    def in_window_batch(self, states: np.ndarray) -> np.ndarray:
        """Whether each state has the object in the grasp window of its right hand (the
        transition's ``in_window``, row by row, with the same window options)."""
        if self._pose is None:
            from . import compiled  # numba, only when a redraw needs it

            self._pose = compiled.pose
        pose, o = self._pose, self.options
        lo, hi = o.table_top + o.window_height[0], o.table_top + o.window_height[1]
        tilt = math.sin(math.radians(o.window_tilt_deg))
        out = np.zeros(len(states), bool)
        for i, s in enumerate(np.asarray(states, float).tolist()):
            ee, ax, cl, _ = pose(tuple(s[6:12]))
            out[i] = window_contains(s[OX], s[OY], ee, ax, cl, o, lo, hi, tilt)
        return out

    def likelihood_batch(self, observation, next_states, actions):
        """Product of the uniform densities: zero outside the noise box, or for other flags."""
        o, s = np.asarray(observation, float), np.asarray(next_states, float)
        a, e = self.options.object_noise, self.options.encoder_noise
        ok = np.all(np.abs(s[:, [OX, OY]] - o[:2]) <= a + 1e-12, axis=1)
        if e > 0:
            ok &= np.all(np.abs(s[:, 6:12] - o[2:8]) <= e + 1e-12, axis=1)
        ok &= np.all(s[:, [WALL, GRIPPER, GRASP]] == o[8:11], axis=1)
        dens = (1 / (2 * a)) ** 2 if a > 0 else 1.0
        dens *= (1 / (2 * e)) ** 6 if e > 0 else 1.0
        return ok * dens


# Reward ---------------------------------------------------------------------------------------
class RewardOptions(Options):
    step: float = Field(-50.0, description="every step")
    grasp: float = Field(2000.0, description="successful grasp")
    collision: float = Field(
        -250.0,
        description="each collision of the right arm: table, left arm, object outside the fingers",
    )
    closed_empty: float = Field(
        -700.0,
        description="in a state with the gripper closed without a grasp, an action other than "
        "OPEN (not the CLOSE that closed it)",
    )
    open_grasped: float = Field(-250.0, description="OPEN while an object is grasped")
    behind: float = Field(
        -200.0, description="object behind the grasp point along the approach axis"
    )
    edge: float = Field(-200.0, description="object in the edge region")
    edge_y: float = Field(0.02, description="the edge region starts here (the last grid column)")
    not_level: float = Field(
        -100.0, description="end effector off level by more than level_tolerance"
    )
    level_tolerance: float = Field(0.2, ge=0, description="radians")
    out_of_bounds: float = Field(-250.0, description="object out of the working area")
    wall_move: float = Field(
        0.0,
        le=0,
        description="WALL-DOWN or WALL-UP, on top of the step; "
        "not in the spec's table, where moving the left arm costs a step "
        "like any action and so ties with waiting (docs/movo.md, 'Waiting')",
    )
    wait_cost: float = Field(
        0.0,
        le=0,
        description="OPEN with the hand already open (the wait), on top of the step; "
        "not in the spec's table (the transition's option 'wait' says whether a wait is legal)",
    )


class MovoReward(Reward):
    """The spec's reward table: every line is one term, summed."""

    reads_state = STATE_NAMES

    name = "movo_reward"
    Options = RewardOptions

    def reward(self, state: tuple, action: int, next_state: tuple, info: StepInfo) -> float:
        o = self.options
        r = o.step
        if info.grasp_success:
            r += o.grasp
        r += o.collision * (info.table_hit + info.left_arm_hit + info.pushed + info.box_hit)
        # The seed: "the gripper is closed without a grasp, and the robot does not immediately
        # execute the openGripper action". So the state before the action, not the failing
        # CLOSE that made it (charged there until issue 16: every miss cost -800 even when OPEN
        # followed at once; docs/movo.md, "Differences from the seed").
        if state[GRIPPER] == 1 and not state[GRASP] and action != OPEN:
            r += o.closed_empty
        if action == OPEN and state[GRASP]:
            r += o.open_grasped
        ee, ax = info.ee, info.approach
        if (next_state[OX] - ee[0]) * ax[0] + (next_state[OY] - ee[1]) * ax[1] < 0.0:
            r += o.behind
        if next_state[OY] > o.edge_y:
            r += o.edge
        if math.acos(max(-1.0, min(1.0, -info.ee_down))) > o.level_tolerance:
            r += o.not_level
        if info.out_of_bounds:
            r += o.out_of_bounds
        if action == WALL_DOWN or action == WALL_UP:
            r += o.wall_move
        elif action == OPEN and not state[GRIPPER]:
            r += o.wait_cost
        return r

    def reward_batch(self, states, actions, next_states, info):
        return np.array(
            [
                self.reward(tuple(s), int(a), tuple(n), single_info(info, i))
                for i, (s, a, n) in enumerate(
                    zip(
                        np.asarray(states, float).tolist(),
                        np.asarray(actions).tolist(),
                        np.asarray(next_states, float).tolist(),
                    )
                )
            ]
        )


# Terminal -------------------------------------------------------------------------------------
class MovoTerminal(Terminal):
    """Ends on a successful grasp (a success) or the object leaving the working area."""

    success_means = "grasped"

    reads_state = STATE_NAMES

    name = "movo_terminal"

    def is_terminal(self, next_state: tuple, info: StepInfo) -> bool:
        return bool(next_state[GRASP]) or info.out_of_bounds

    def is_terminal_batch(self, next_states, info):
        return (np.asarray(next_states)[:, GRASP] == 1) | np.asarray(info["out_of_bounds"], bool)

    def is_success(self, next_state: tuple, info: StepInfo) -> bool:
        return bool(next_state[GRASP])

    def episode_metrics(self, trajectory: list[dict]) -> dict[str, Any]:
        """What any MOVO episode record says of the grasp, the collisions and the wall: the
        first WALL-DOWN and CLOSE steps (numbered from 0), the wall at the first CLOSE, the
        wall actions, grasped, out of bounds, collisions and the object's start. (The wall
        study adds its claim-3 fields with its own package, ``studies/wall_behaviour``.)"""
        wall_down = next((i for i, t in enumerate(trajectory) if t["action"] == WALL_DOWN), None)
        first_close = next((i for i, t in enumerate(trajectory) if t["action"] == CLOSE), None)
        last = trajectory[-1] if trajectory else None
        return {
            "wall_down_step": wall_down,
            "first_close_step": first_close,
            # the wall as it was when the hand first closed (None: never closed); unlike
            # wall_down_step, not fooled by WALL-DOWN/WALL-UP pairs used to wait and look
            "wall_at_first_close": None
            if first_close is None
            else bool(trajectory[first_close]["state"][WALL]),
            "wall_actions": sum(t["action"] in (WALL_DOWN, WALL_UP) for t in trajectory),
            "grasped": bool(last and last["next_state"][GRASP]),
            "out_of_bounds": bool(last and last["info"].out_of_bounds),
            "collisions": int(
                sum(
                    t["info"].table_hit
                    + t["info"].left_arm_hit
                    + t["info"].pushed
                    + t["info"].box_hit
                    for t in trajectory
                )
            ),
            "box_collisions": int(sum(t["info"].box_hit for t in trajectory)),
            "object_start_xy": [trajectory[0]["state"][OX], trajectory[0]["state"][OY]]
            if trajectory
            else None,
        }


# Initial belief -------------------------------------------------------------------------------
class BeliefOptions(SceneOptions):
    object_xy: tuple[float, float] = Field((0.90, -0.10), description="nominal object (x, y)")
    object_error: float = Field(0.03, ge=0, description="uniform error on the object, +-")
    joint_error: float = Field(0.05, ge=0, description="uniform error on the right-arm joints")
    right_start: tuple[float, float, float, float, float, float] = Field(
        RIGHT_START, description="nominal right-arm configuration"
    )

    @model_validator(mode="after")
    def _start_inside_the_area(self) -> BeliefOptions:
        (x0, x1), (y0, y1) = self.area_x, self.area_y
        x, y = self.object_xy
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise ValueError(
                f"object_xy {list(self.object_xy)} is outside the working area "
                f"(x {x0}..{x1}, y {y0}..{y1}): an episode there would end before it began"
            )
        return self

    def object_box(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Where the object starts: ``object_xy`` +- ``object_error``, cut to the working
        area."""
        (x, y), e = self.object_xy, self.object_error
        (x0, x1), (y0, y1) = self.area_x, self.area_y
        return (max(x - e, x0), max(y - e, y0)), (min(x + e, x1), min(y + e, y1))


class MovoInitialBelief(InitialBelief):
    """The nominal start with uniform error on the object position and the right-arm joints;
    wall up, gripper open, nothing grasped. The object's error box is cut to the working area:
    a start outside it would be out of bounds before the first step (a state no episode can
    start from), so near the area's border the start is uniform on what is left of the box."""

    reads_state = STATE_NAMES

    name = "movo_initial_belief"
    Options = BeliefOptions

    def draw_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        o = self.options
        s = np.zeros((n, STATE_SIZE))
        u = rng.uniform(-1, 1, (n, 2))
        lo, hi = o.object_box()
        for k, (col, mid) in enumerate(zip((OX, OY), o.object_xy)):
            if (lo[k], hi[k]) == (mid - o.object_error, mid + o.object_error):
                s[:, col] = mid + u[:, k] * o.object_error  # uncut: the draws as ever
            else:
                s[:, col] = lo[k] + 0.5 * (u[:, k] + 1.0) * (hi[k] - lo[k])
        s[:, OZ] = o.table_top + o.object_height / 2
        s[:, 6:12] = np.asarray(o.right_start) + rng.uniform(-1, 1, (n, 6)) * o.joint_error
        s[:, 12:18] = HOME
        return s


# Heuristics -----------------------------------------------------------------------------------
class ChainOptions(WindowOptions):
    grasp_probability: float = Field(0.8, ge=0, le=1, description="p of the object")
    support_probability: float = Field(0.95, ge=0, le=1, description="p_support by the wall")
    success_reward: float = Field(2000.0, description="R_S")
    failure_penalty: float = Field(250.0, description="R_F")
    step_cost: float = Field(50.0, description="c")
    step_length: float = Field(
        0.037,
        gt=0,
        description="median grasp-point travel of one arm action: turns distance into steps",
    )
    failed_attempt_cost: float = Field(
        0.0,
        ge=0,
        description="k: also charge each failed attempt of the chain, "
        "- k (t - P_S), and (unless reopen_cost is set) k off a state whose hand is closed on "
        "nothing (its reopening is still to come); 0 is the spec's chain, 50 what the model "
        "charges (the step that reopens the hand; the reward's -700 falls only on a step that "
        "does not reopen it), 350 with reach (that step and the way back to the window)",
    )
    reopen_cost: float | None = Field(
        None,
        ge=0,
        description="taken off a state whose hand is closed on nothing, for the step that "
        "reopens it; unset: failed_attempt_cost (the two were one number until the reach "
        "option, whose failed attempt also costs the way back to the window)",
    )
    push_split: markov_chain.PushSplit = Field(
        markov_chain.PUSH_SPLIT,
        description="how a failed attempt of the chain pushes the object: probabilities of "
        "(diagonally towards the robot, straight, diagonally away), and along a lowered wall "
        "(towards the robot, stay, away); three non-negative numbers summing to 1. Share it "
        "with the transition through [model]. (1/4, 1/2, 1/4) reproduces the seed's tables, "
        "its text says 1/3 each (docs/movo.md)",
    )
    distance: Literal["window", "grasp_point"] = Field(
        "grasp_point",
        description="d of the approach term: 'grasp_point' is the spec's object-"
        "grasp point distance in the table plane; 'window' measures to the grasp window's centre "
        "in the gripper frame and adds how far the hand is outside the window's height band and "
        "tilt limit (see docs/movo.md, 'The heuristic's distance')",
    )
    tilt_length: float = Field(
        0.3,
        ge=0,
        description="with distance = 'window': metres of "
        "approach that one unit of excess tilt (sine) counts as",
    )
    cone: float = Field(
        0.0,
        ge=0,
        description="with distance = 'window': the object must be at "
        "least cone x its sideways offset ahead of the window before the hand "
        "closes in; a hand short of that counts the way back and forth again "
        "(0: off; see docs/movo.md, 'The heuristic's distance')",
    )
    reach: bool = Field(
        False,
        description="count the approach in arm actions near the object: 1 or 2 when that many "
        "actions put it in the grasp window (tried without control noise or collisions), at "
        "least 3 when two do not, and d / step_length beyond (docs/movo.md, 'Reach')",
    )
    reach_paths: int = Field(
        0,
        ge=0,
        description="with reach: a move counts only if the transition's arm, moved without "
        "control error, gets there touching nothing (beside the object most moves that land "
        "sweep a finger into it); at most this many landing moves are simulated for each "
        "count, 0: the window test alone. Needs the movo_wall transition",
    )
    reach_offset: float = Field(
        0.0,
        description="with reach: where two actions do not reach the window, the count is "
        "max(3, d / step_length + reach_offset); 2 matches exact counts near the object "
        "(docs/movo.md, 'Reach'), 0 is flat at 3 steps up to 3 step lengths",
    )
    reach_margin: float = Field(
        0.004,
        ge=0,
        description="with reach: metres a move must land inside the window's depth and width",
    )
    reach_screen: float = Field(
        0.03,
        gt=0,
        description="with reach: the first-order screen's slack; a move it puts farther than "
        "this outside the window is not tried exactly",
    )
    delta: float = Field(
        0.05,
        gt=0,
        description="with reach: the arm action's joint step (rad); the transition's option of "
        "the same name, so set it in [model] to change both",
    )


def reference_pose(q: tuple) -> tuple:
    """:func:`.compiled.pose` in plain Python (the generated forward kinematics): the grasp
    point, the approach and closing axes and ee z's z component of the right-arm joints ``q``."""
    frames, rot = arm("right").fk6(q)
    return (
        frames[EE],
        (rot[0][0], rot[1][0], rot[2][0]),
        (rot[0][1], rot[1][1], rot[2][1]),
        rot[2][2],
    )


class MovoMarkovChain(Heuristic):
    """V(s) = gamma^t (P_S R_S - P_F R_F) - t c - c d / step_length, from the absorbing chain of
    grasp attempts on the 5 x 5 grid (wall up or down); d the distance still to travel to a
    grasp (the ``distance`` option: to the grasp window, or the spec's grasp-point distance)."""

    reads_state = STATE_NAMES

    name = "movo_markov_chain"
    Options = ChainOptions

    def __init__(self, options: ChainOptions, context) -> None:
        super().__init__(options, context)
        o = options
        area = (o.area_x[0], o.area_x[1], o.area_y[0], o.area_y[1])
        self._look = markov_chain.value_lookup(
            o.grasp_probability,
            gamma=context.discount,
            r_success=o.success_reward,
            r_fail=o.failure_penalty,
            step_cost=o.step_cost,
            p_support=o.support_probability,
            area=area,
            failed_attempt_cost=o.failed_attempt_cost,
            split=o.push_split,
        )
        self._fk = arm("right").fk6
        #: grasp point, approach and closing axes of the right arm's joints: compiled (the same
        #: numbers as reference_pose, bit for bit; tests/test_compiled.py)
        from . import compiled  # numba, with the first heuristic (not the plugin's import)

        self._pose = compiled.pose
        self._pose(RIGHT_START)  # loaded now, not in the first planning step
        self._per_m = o.step_cost / o.step_length
        self._window = o.distance == "window"
        self._centre = 0.5 * (o.window_ahead - o.window_behind)
        self._h = (o.table_top + o.window_height[0], o.table_top + o.window_height[1])
        self._tilt = math.sin(math.radians(o.window_tilt_deg))
        self._cone, self._side = o.cone, o.window_side
        self._half = 0.5 * (o.window_ahead + o.window_behind)
        self._reopen = o.failed_attempt_cost if o.reopen_cost is None else o.reopen_cost
        self._reach = o.reach
        self._gamma = context.discount
        if o.reach:
            right = arm("right")
            self._reach_fn = compiled.reach_window
            from numba.core.errors import TypingError

            self._typing_error = TypingError
            self._lo6, self._hi6 = np.array(right.lower6), np.array(right.upper6)
            win = np.empty(compiled.N_WIN)
            win[compiled.W_BEHIND], win[compiled.W_AHEAD] = o.window_behind, o.window_ahead
            win[compiled.W_SIDE] = o.window_side
            win[compiled.W_Z0], win[compiled.W_Z1] = self._h
            win[compiled.W_TILT], win[compiled.W_MARGIN] = self._tilt, o.reach_margin
            win[compiled.W_DELTA], win[compiled.W_SCREEN] = o.delta, o.reach_screen
            self._win = win
            self._tries = o.reach_paths
            self._paths = self._arm_paths(context, o.reach_paths > 0)
            # loaded now, not in the first planning step
            self._reach_fn(
                tuple(RIGHT_START), 0.9, -0.1, win, self._lo6, self._hi6, False,
                self._paths[0], self._tries,
            )  # fmt: skip

    @staticmethod
    def _arm_paths(context, needed: bool) -> tuple:
        """For each wall flag, the scene in which :func:`.compiled.reach_window` moves the arm:
        the transition's, when moves are simulated, else placeholders of the same types (the
        kernel does not read them, and one compiled version serves both)."""
        transition = context.components.get("transition")
        scene = getattr(transition, "arm_scene", None)
        if scene is not None:
            prm, left, left_boxes, left_whole, n = scene()
        elif needed:
            raise ValueError(
                "reach_paths needs the movo_wall transition, whose arm it moves; the "
                f"transition is {getattr(transition, 'name', None)!r}"
            )
        else:
            from . import compiled

            prm, left = np.zeros(compiled.N_PARAMS), np.zeros((2, 1, 7))
            left_boxes, left_whole, n = np.zeros((2, 1, 6)), np.zeros((2, 6)), 1
        return tuple((prm, left, left_boxes, left_whole, int(n), wall) for wall in (0, 1))

    def window_offset(self, state: tuple) -> tuple[float, float]:
        """The object's offset from the grasp window's centre in the gripper frame, in metres:
        (along the approach direction, sideways along the closing direction)."""
        return self._window_frame(state)[:2]

    def _window_frame(self, state: tuple):
        ee, ax, cl, _ = self._pose(state[6:12])
        dx, dy = state[OX] - ee[0], state[OY] - ee[1]
        na = math.hypot(ax[0], ax[1]) or 1.0
        nc = math.hypot(cl[0], cl[1]) or 1.0
        return (
            (dx * ax[0] + dy * ax[1]) / na - self._centre,
            (dx * cl[0] + dy * cl[1]) / nc,
            ee,
            ax,
            cl,
        )

    def approach_distance(self, state: tuple) -> float:
        """d of the approach term, in metres (``distance`` option)."""
        if not self._window:
            ee = self._pose(state[6:12])[0]
            return math.hypot(state[OX] - ee[0], state[OY] - ee[1])
        # The spec's d pulls the grasp point onto the object from any side, but a grasp needs
        # the object ahead of the fingers, centred between them, with the hand level at grasp
        # height: measure to the window's centre in the gripper frame, plus what is left to fix.
        along, side, ee, ax, cl = self._window_frame(state)
        lo, hi = self._h
        height = max(0.0, lo - ee[2]) + max(0.0, ee[2] - hi)
        tilt = max(0.0, abs(ax[2]) - self._tilt) + max(0.0, abs(cl[2]) - self._tilt)
        d = math.hypot(along, side) + height + self.options.tilt_length * tilt
        if self._cone:
            # Beside the object, the straight way in sweeps a finger into it: the hand must back
            # off to the approach cone and come in again, so count the shortfall twice. Without
            # this the hand parks alongside the object, where every move pushes or strays.
            short = self._cone * max(0.0, abs(side) - self._side) - (along + self._half)
            if short > 0.0:
                d += 2.0 * short
        return d

    def reach_steps(self, state: tuple) -> int:
        """Arm actions that put the object in the grasp window: 0, 1, 2, or 3 for more
        (:func:`.compiled.reach_window`, screened)."""
        fn, q = self._reach_fn, state[6:12]
        if type(q) is not tuple:
            q = np.array(q, float)
        path, tries = self._paths[1 if state[WALL] else 0], self._tries
        win, lo, hi = self._win, self._lo6, self._hi6
        try:  # a tuple as it comes: the tree's states are tuples of floats
            return int(fn(q, state[OX], state[OY], win, lo, hi, False, path, tries))
        except self._typing_error:  # a tuple that mixes ints and floats
            q = np.array(q, float)
            return int(fn(q, state[OX], state[OY], win, lo, hi, False, path, tries))

    def approach_steps(self, state: tuple) -> float:
        """The approach term's number of steps: d / step_length, or with ``reach`` the arm
        actions to the window where two or fewer do, and at least 3 where they do not."""
        if self._reach:
            n = self.reach_steps(state)
            if n < 3:  # the distance is not needed (nor worked out)
                return float(n)
        steps = self.approach_distance(state) * self._per_m / self.options.step_cost
        return max(3.0, steps + self.options.reach_offset) if self._reach else steps

    def value(self, state: tuple) -> float:
        if state[GRASP]:
            return 0.0
        chain = self._look(state[OX], state[OY], state[WALL])
        if self._reach:
            # n steps to the first attempt valued as the tree values them, gamma^n V - c (1 +
            # gamma + .. + gamma^(n-1)), for the first three; the spec's c a step beyond
            n = self.approach_steps(state)
            near = min(n, 3.0)
            g = self._gamma**near
            c = self.options.step_cost
            v = g * chain - c * (1.0 - g) / (1.0 - self._gamma) - c * (n - near)
        else:
            v = chain - self._per_m * self.approach_distance(state)
        if state[GRIPPER]:  # closed on nothing: the failed attempt's reopening is still to pay
            v -= self._reopen
        return v

    def value_batch(self, states) -> np.ndarray:
        return np.array([self.value(tuple(s)) for s in np.asarray(states, float).tolist()])


class DistanceOptions(Options):
    scale: float = Field(2000.0, description="value at zero distance")
    rate: float = Field(10.0, gt=0, description="decay per metre of gripper-object distance")


class MovoDistance(Heuristic):
    """scale * exp(-rate * d), d the gripper-object distance in the table plane: the plain
    distance heuristic of OPPT's single-arm MOVO demo, for ablations."""

    reads_state = STATE_NAMES

    name = "movo_distance"
    Options = DistanceOptions

    def __init__(self, options: DistanceOptions, context) -> None:
        super().__init__(options, context)
        self._fk = arm("right").fk6

    def value(self, state: tuple) -> float:
        if state[GRASP]:
            return 0.0
        ee = self._fk(state[6:12])[0][EE]
        d = math.hypot(state[OX] - ee[0], state[OY] - ee[1])
        return self.options.scale * math.exp(-self.options.rate * d)

    def value_batch(self, states) -> np.ndarray:
        return np.array([self.value(tuple(s)) for s in np.asarray(states, float).tolist()])
