"""Meta-World's MT10 environments (``metaworld`` 3.x, MuJoCo), behind :class:`~.base.Adapter`.

The ten MT10 tasks (``reach-v3``, ``push-v3``, ...) are built from the classes and arguments
of ``metaworld.MT10``'s train set (``metaworld.env_dict.MT10_V3``, ``MT10_V3_ARGS_KWARGS``),
with MT10's task data (``set_task``: the goal is observed), without building the benchmark
itself (it draws 500 variations, seconds, that no episode here uses). A task variation
(object and goal placement, Meta-World's ``rand_vec``) is then **sampled from the episode
seed**: ``reset(seed=s)`` seeds the environment's generator with ``s`` and lets it draw the
variation as ``metaworld.MT10`` draws its own (uniform over ``_random_reset_space``, redrawn
where the task rejects a placement), then keeps it for resets without a seed.
Distinct seeds give distinct variations, so the evaluated seeds (below
:data:`~cvae_dmp.robot.runner.DEMO_SEED`) never replay a demonstration's (from it on). A
reset without a seed keeps the variation set last (seed 0's in a new environment).
An episode ends (``terminated``) at its first success, as Meta-World's evaluation counts it,
or after ``max_path_length`` (500) steps.

Observation (39,): hand xyz (0:3), gripper opening (3, normalised), the first object's
position (4:7) and quaternion (7:11), the second object's (11:18), the previous frame of
those (18:36) and the goal (36:39). Action (4,): hand displacement (the mocap moves 1 cm per
unit, each component clipped to [-1, 1]) and gripper effort (+1 closes the fingers, -1
opens them).

Importing this module does not import ``metaworld``: the first environment or expert does,
and raises a one-line error naming the extra when it is missing.
"""

from __future__ import annotations

import os
import pickle
import warnings
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium.utils import seeding

from cvae_dmp.robot.adapters.base import Adapter
from cvae_dmp.robot.teacher import Policy

__all__ = ["EXTRA", "GAIN", "POLICIES", "MetaWorldAdapter"]

#: What to install for this family.
EXTRA = "pip install 'cvae_dmp[metaworld]'"
#: Action units per metre of the hand's distance to its target (``metaworld.policies.policy.
#: move``'s ``p``: the experts use 4 to 50, 25 most often). 50, the highest (drawer-open's
#: pull), keeps the hand within about 1.5 cm of a target moving at the experts' pace (1 cm
#: per step at most); at 25 the executor's hand lagged, so its fingers closed above the
#: puck (push-v3 and pick-place-v3 4/10 each on tuning seeds 50000-50009, 10/10 at 50).
#: The experts' own actions do not depend on it (:meth:`MetaWorldAdapter.expert`).
GAIN = 50.0
#: MT10 task -> its expert in ``metaworld.policies``.
POLICIES: dict[str, str] = {
    "reach-v3": "SawyerReachV3Policy",
    "push-v3": "SawyerPushV3Policy",
    "pick-place-v3": "SawyerPickPlaceV3Policy",
    "door-open-v3": "SawyerDoorOpenV3Policy",
    "drawer-open-v3": "SawyerDrawerOpenV3Policy",
    "drawer-close-v3": "SawyerDrawerCloseV3Policy",
    "button-press-topdown-v3": "SawyerButtonPressTopdownV3Policy",
    "peg-insert-side-v3": "SawyerPegInsertionSideV3Policy",
    "window-open-v3": "SawyerWindowOpenV3Policy",
    "window-close-v3": "SawyerWindowCloseV3Policy",
}


def _import(module: str = "metaworld") -> Any:
    """Import ``module`` of the metaworld package, or fail in one line naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as error:
        if error.name is not None and error.name.split(".")[0] in ("metaworld", "mujoco"):
            raise ModuleNotFoundError(
                f"the metaworld environments need Meta-World: {EXTRA}"
            ) from None
        raise


class _SeededVariation(gymnasium.Wrapper):
    """Sets a task variation sampled from the seed on ``reset(seed=...)``; ends an episode at
    its first success."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self._sampled = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset; with ``seed`` (or at the first reset, seed 0), to a variation that the
        environment samples from it."""
        base = self.env.unwrapped
        if seed is not None or not self._sampled:
            base._freeze_rand_vec, base.seeded_rand_vec = False, True
            base.np_random, _ = seeding.np_random(0 if seed is None else seed)
        try:
            obs, info = self.env.reset(options=options)
        finally:
            base._freeze_rand_vec, self._sampled = True, True  # the variation stays set
        # Meta-World reads the reset observation before MuJoCo updates the sites of the
        # moved bodies (a drawer's or window's handle reads where it was): read it afresh.
        _import("mujoco").mj_forward(base.model, base.data)
        frame = base._get_curr_obs_combined_no_goal()
        base._prev_obs = frame.copy()
        return np.hstack([frame, frame, obs[36:]]).astype(np.float64), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Step; ``terminated`` once ``info["success"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), bool(terminated or info["success"]), bool(truncated), info


class MetaWorldAdapter(Adapter):
    """The MT10 tasks of Meta-World: a Sawyer arm, hand-position control.

    :meth:`read` also returns ``"raw"``, the whole observation (39,), for the expert
    (:meth:`expert`). ``"object"`` is the first object of the observation (reach-v3's puck
    too, which its goal does not depend on).
    """

    family = "metaworld"
    TASKS: ClassVar[tuple[str, ...]] = tuple(POLICIES)

    def tasks(self) -> tuple[str, ...]:
        """The ten MT10 task names."""
        return self.TASKS

    def _check(self, task: str) -> None:
        if task not in self.TASKS:
            raise ValueError(f"task: {self.family} has {list(self.TASKS)}, not {task!r}")

    def make(self, task: str, render: bool = False) -> gymnasium.Env:
        """A new environment of ``task`` (see the module docstring for its variations).

        Parameters
        ----------
        task : str
            An MT10 name.
        render : bool
            ``rgb_array`` images (MuJoCo's EGL backend unless ``MUJOCO_GL`` says otherwise).

        Raises
        ------
        ValueError
            For a task not in MT10.
        ModuleNotFoundError
            If Meta-World is not installed (naming the extra).
        """
        self._check(task)
        if render:
            os.environ.setdefault("MUJOCO_GL", "egl")
        env_dict = _import("metaworld.env_dict")
        cls = env_dict.MT10_V3[task]
        kwargs = env_dict.MT10_V3_ARGS_KWARGS[task]["kwargs"]
        env = cls(render_mode="rgb_array" if render else None)
        data = {  # as metaworld.MT10 encodes its tasks; the rand_vec is replaced at reset
            **{key: value for key, value in kwargs.items() if key != "task_id"},
            "rand_vec": env._random_reset_space.low.copy(),
            "env_cls": cls,
            "partially_observable": False,
        }
        env.set_task(_import("metaworld.types").Task(env_name=task, data=pickle.dumps(data)))
        return _SeededVariation(env)

    def max_steps(self, task: str) -> int:
        """500, Meta-World's ``max_path_length``."""
        self._check(task)
        return 500

    def read(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Named entries of an observation (39,) (see :meth:`Adapter.read`).

        Returns
        -------
        dict of str to ndarray (float64)
            ``ee`` (3,), ``gripper`` (1,) in [0, 1], ``object`` (3,), ``goal`` (3,) and
            ``raw`` (39,), the observation itself.
        """
        raw = np.asarray(obs, dtype=np.float64).copy()
        if raw.shape != (39,):
            raise ValueError(f"obs: expected Meta-World's (39,) observation, got {raw.shape}")
        return {
            "ee": raw[0:3].copy(),
            "gripper": np.clip(raw[3:4], 0.0, 1.0),
            "object": raw[4:7].copy(),
            "goal": raw[36:39].copy(),
            "raw": raw,
        }

    def action(self, entries: dict[str, np.ndarray], target: np.ndarray, grip: float) -> np.ndarray:
        """``GAIN * (target - ee)`` clipped to [-1, 1] per component, and ``2 grip - 1``.

        Returns
        -------
        ndarray of float32, shape (4,)
        """
        move = np.clip(GAIN * (np.asarray(target, dtype=np.float64) - entries["ee"]), -1.0, 1.0)
        return np.append(move, 2.0 * float(np.clip(grip, 0.0, 1.0)) - 1.0).astype(np.float32)

    def demonstrated(
        self, before: dict[str, np.ndarray], target: np.ndarray, after: dict[str, np.ndarray]
    ) -> np.ndarray:
        """The hand's setpoint of the tick, ``before["ee"]`` plus the commanded displacement
        (:meth:`action`), rather than the hand observed after it.

        The hand follows a mocap body through a weld constraint: where it presses (a finger
        on a peg, a handle against its stop) it stays about 1.3 cm short of its setpoint.
        An executor that tracked the observed path would press that much less: the
        peg-insert-side expert grips its peg 1 cm lower than its observed hand says.

        Returns
        -------
        ndarray, shape (3,)
        """
        return before["ee"] + self.action(before, target, 0.0)[:3].astype(np.float64) / GAIN

    def success(self, info: dict) -> bool:
        """``info["success"]`` (absent, as after a reset: False)."""
        return bool(info.get("success", False))

    def goal_distance(self, obs: np.ndarray, info: dict) -> float:
        """``info["obj_to_target"]``, Meta-World's distance of the task's object to its goal
        (m; for reach-v3 the hand's)."""
        return float(info.get("obj_to_target", np.nan))

    def expert(self, task: str) -> Policy:
        """The Meta-World expert of ``task`` as a :data:`~cvae_dmp.robot.teacher.Policy`.

        It reads ``entries["raw"]``; its action ``a`` becomes the target
        ``ee + clip(a[:3], -1, 1) / GAIN``, which :meth:`action` turns back into the hand
        displacement the environment would have clipped ``a`` to, and the grip
        ``(clip(a[3], -1, 1) + 1) / 2``, which :meth:`action` turns back into its effort:
        the experts run exactly as Meta-World's own, and the recorded grip keeps their
        efforts (-1 open, 0 none, 0.6 or 1 closing). (Binary grips, closed where the effort
        was positive, closed the peg-insert-side fingers at full effort, too fast for the
        descent: the expert itself 18/25, the learned model 5/20 on tuning seeds; with its
        0.6 the expert 23/25, the model 20/20.)
        """
        self._check(task)
        expert = getattr(_import("metaworld.policies"), POLICIES[task])()

        def policy(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
            with warnings.catch_warnings():  # move(): "Constant(s) may be too high", by design
                warnings.filterwarnings("ignore", message="Constant", category=UserWarning)
                act = np.asarray(expert.get_action(entries["raw"]), dtype=np.float64)
            act = np.clip(act, -1.0, 1.0)
            return entries["ee"] + act[:3] / GAIN, float((act[3] + 1.0) / 2.0)

        return policy
