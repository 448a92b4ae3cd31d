"""Test helpers: build MOVO components directly, and a small IK to place the gripper."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import numpy as np

from pyoppt.contracts.components import ModelContext
from pyoppt_movo.components import (
    MovoDistance,
    MovoInitialBelief,
    MovoMarkovChain,
    MovoReward,
    MovoSensors,
    MovoTerminal,
)
from pyoppt_movo.robot.kinematics import EE, arm
from pyoppt_movo.scene import HOME, RIGHT_START, STATE_SIZE, WALL_CONFIG
from pyoppt_movo.transition import MovoWall


def context() -> ModelContext:
    return ModelContext(problem="movo", role="planning", discount=0.95)


def components(**transition_options):
    ctx = context()
    tr = MovoWall(MovoWall.Options(**transition_options), ctx)
    ctx.state_space, ctx.action_space = tr.state_space, tr.action_space
    ob = MovoSensors(MovoSensors.Options(), ctx)
    ctx.observation_space = ob.observation_space
    return dict(
        transition=tr,
        observation=ob,
        reward=MovoReward(MovoReward.Options(), ctx),
        terminal=MovoTerminal(MovoTerminal.Options(), ctx),
        initial_belief=MovoInitialBelief(MovoInitialBelief.Options(), ctx),
        heuristic=MovoMarkovChain(MovoMarkovChain.Options(), ctx),
        distance=MovoDistance(MovoDistance.Options(), ctx),
        context=ctx,
    )


def state(object_xy=(0.9, -0.1), q=RIGHT_START, wall=0, gripper=0, grasp=0) -> tuple:
    s = [0.0] * STATE_SIZE
    s[0], s[1], s[2] = object_xy[0], object_xy[1], 0.855
    s[6:12] = q
    s[12:18] = WALL_CONFIG if wall else HOME
    s[18], s[19], s[20] = float(wall), float(gripper), float(grasp)
    return tuple(s)


def ee_pose(q):
    frames, rot = arm("right").fk6(q)
    return frames[EE], (rot[0][0], rot[1][0], rot[2][0]), (rot[0][1], rot[1][1], rot[2][1])


def reach(target_xyz, q0=RIGHT_START, iters=200) -> tuple:
    """Joint angles near ``q0`` that put the grasp point at ``target_xyz`` with the hand level
    (ee z straight down): damped least squares on a numerical Jacobian."""
    kin = arm("right")
    q = np.array(q0, float)

    def err(qv):
        frames, rot = kin.fk6(tuple(qv))
        e = np.array(frames[EE]) - target_xyz
        # level: ee z axis = -world z; and keep the elbow well above the table
        low = [max(0.0, 0.84 - frames[k][2]) for k in (3, 4)]
        return np.concatenate(
            [e, 0.3 * (np.array([rot[0][2], rot[1][2], rot[2][2]]) - [0, 0, -1]), low]
        )

    for _ in range(iters):
        e = err(q)
        if np.linalg.norm(e) < 1e-6:
            break
        jac = np.empty((len(e), 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = 1e-6
            jac[:, j] = (err(q + dq) - e) / 1e-6
        q = q - np.linalg.solve(jac.T @ jac + 1e-4 * np.eye(6), jac.T @ e)
        q = np.clip(q, np.array(kin.lower6) + 0.06, np.array(kin.upper6) - 0.06)
    return tuple(float(v) for v in q)


def in_front(q, along=0.01, side=0.0):
    """Object (x, y) ``along`` beyond the grasp point of ``q`` and ``side`` sideways."""
    ee, ax, cl = ee_pose(q)
    na, nc = math.hypot(ax[0], ax[1]), math.hypot(cl[0], cl[1])
    return (
        ee[0] + along * ax[0] / na + side * cl[0] / nc,
        ee[1] + along * ax[1] / na + side * cl[1] / nc,
    )


def load_tool(name: str) -> ModuleType:
    """The MOVO plugin's tool ``plugins/movo/tools/<name>.py`` as a module (tools are scripts,
    not part of the package)."""
    path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
