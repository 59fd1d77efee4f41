"""Drive goal-conditioned environments (ours and panda-gym's) from end-effector targets.

Both families take the end-effector displacement as the action, ``ACTION_SCALE`` metres
per unit, which they clip per component. :func:`to_action` scales the wanted displacement
by its norm instead, so a long move keeps its direction. :func:`scene_of` reads the end
effector, cube and goal from an observation with panda-gym's layout (ours has the same).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from cvae_dmp.robot.envs import ACTION_SCALE, N_SUBSTEPS, TIMESTEP
from cvae_dmp.robot.planner import Scene

__all__ = ["PANDA_IDS", "make_panda", "scene_of", "to_action"]

CONTROL_DT = N_SUBSTEPS * TIMESTEP  # seconds per action, ours and panda-gym's
DAMPING = 0.5

PANDA_IDS = {"panda-reach": "PandaReach-v3", "panda-push": "PandaPush-v3"}


def make_panda(env_id: str) -> gymnasium.Env:
    """A panda-gym environment (``PandaReach-v3``, ``PandaPush-v3``, ...), headless.

    panda-gym's ``rgb_array`` mode (its only headless one) runs ``pybullet.DIRECT`` and
    renders with the TinyRenderer when ``render()`` is called.

    Raises
    ------
    ModuleNotFoundError
        If panda-gym is not installed.
    """
    import panda_gym  # noqa: F401  (registers the Panda* ids)

    return gymnasium.make(env_id, render_mode="rgb_array", renderer="Tiny")


def scene_of(obs: dict[str, Any], env: gymnasium.Env) -> Scene:
    """End effector, cube and desired goal of an observation.

    Parameters
    ----------
    obs : dict
        ``observation`` (end effector position and velocity, the finger width where the
        gripper is free, then the cube's position, if any), ``desired_goal``.
    env : gymnasium.Env
        The environment (its action size tells whether the finger width is there).

    Returns
    -------
    Scene
        ``obj`` is the goal when the observation has no cube.
    """
    observation = np.asarray(obs["observation"], dtype=np.float64)
    goal = np.asarray(obs["desired_goal"], dtype=np.float64)
    n_robot = 6 if env.action_space.shape[0] == 3 else 7
    cube = observation[n_robot : n_robot + 3] if observation.size >= n_robot + 3 else goal
    return Scene(observation[:3].copy(), cube.copy(), goal)


def to_action(
    target: np.ndarray,
    ee: np.ndarray,
    open_fingers: bool,
    size: int,
    velocity: np.ndarray | None = None,
) -> np.ndarray:
    """The action that moves the end effector towards ``target``.

    Parameters
    ----------
    target, ee : ndarray, shape (3,)
        Wanted and current end-effector positions (metres).
    open_fingers : bool
        Open (+1) or close (-1) the fingers, for a 4-D action.
    size : int
        Action size: 3 (gripper blocked) or 4.
    velocity : ndarray, shape (3,), optional
        End-effector velocity (m/s): the arm coasts ``velocity * CONTROL_DT`` in a tick,
        which the action leaves out (damping, against overshoot).

    Returns
    -------
    ndarray of float32, shape (size,)
        ``(target - ee - coast) / ACTION_SCALE``, divided by its norm where that exceeds 1.
    """
    coast = 0.0 if velocity is None else DAMPING * CONTROL_DT * np.asarray(velocity)
    move = (np.asarray(target, dtype=np.float64) - ee - coast) / ACTION_SCALE
    norm = float(np.linalg.norm(move))
    if norm > 1.0:
        move /= norm
    if size == 4:
        move = np.append(move, 1.0 if open_fingers else -1.0)
    return move.astype(np.float32)
