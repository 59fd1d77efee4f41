"""Meta-World's fifty tasks (``metaworld`` 3.x, MuJoCo), behind :class:`~.base.Adapter`, on
the benchmark's own protocol.

Variations are the benchmark's: episode ``i`` of a run with seed ``S`` of a task is set to the
``i``-th train task of ``metaworld.MT1(task, seed=S)`` (the benchmark's per-task form: its
50 variations of the task, drawn as the benchmark draws them; built once per task and seed
in a process, about a second), through the public ``env.set_task`` and ``env.reset``. So a
run has at most 50 episodes per task, and the demonstrations (seed
:data:`~cvae_dmp.robot.runner.DEMO_SEED`) come from other variations than any evaluated
seed's. An episode succeeds where ``info["success"]`` is true at any of its at most 500
steps (Meta-World's ``max_path_length``), as published numbers count it; it ends there.

The reset observation of some tasks is stale (MuJoCo has not yet moved the sites of the
bodies the reset placed: window-open's and window-close's handle reads 0.2 m from where it
is), and in others the objects are still falling or swinging into place (hammer's hammer
and hand-insert's block drop 2 cm, box-close's lid and door-close's door move 8 cm), so
:meth:`MetaWorldAdapter.reset` holds the hand still (zero displacement, the fingers open)
until no object coordinate has moved by 0.5 mm in any of 3 ticks in a row, at most 25
ticks, and returns the last tick's observation. The ticks are among the episode's 500.

Observation (39,): hand xyz (0:3), gripper opening (3, normalised), the first object's
position (4:7) and quaternion (7:11), the second object's (11:18: hammer's nail, the
sticks' thermos; zeros where a task has none), the previous frame of those (18:36) and the
goal (36:39). Action (4,): hand displacement (the mocap moves 1 cm per unit, each component
clipped to [-1, 1]) and gripper effort (+1 closes the fingers, -1 opens them).

Importing this module does not import ``metaworld``: the first environment or expert does,
and raises a one-line error naming the extra when it is missing.
"""

from __future__ import annotations

import functools
import os
import warnings
from typing import Any, ClassVar

import gymnasium
import numpy as np

from cvae_dmp.robot.adapters.base import Adapter, refuse_heading
from cvae_dmp.robot.teacher import Policy

__all__ = [
    "DIFFICULTY",
    "EXTRA",
    "FEW_SHOT",
    "MOCAP_STEP",
    "MT10_TASKS",
    "MT50_TASKS",
    "MetaWorldAdapter",
]

#: What to install for this family.
EXTRA = "pip install 'cvae_dmp[metaworld]'"
#: Metres the hand's mocap body moves per unit of action (Meta-World's ``action_scale``).
MOCAP_STEP = 0.01


def _v3(names: str) -> tuple[str, ...]:
    """The Meta-World task names of space-separated base names (``"push"`` -> ``push-v3``)."""
    return tuple(f"{name}-v3" for name in names.split())


def _among(tasks: tuple[str, ...], left_out: str) -> tuple[str, ...]:
    """``tasks`` without the space-separated base names ``left_out``."""
    return tuple(task for task in tasks if task not in _v3(left_out))


#: The fifty tasks, in ``metaworld.env_dict.MT50_V3``'s order.
MT50_TASKS: tuple[str, ...] = _v3(
    "assembly basketball bin-picking box-close button-press-topdown "
    "button-press-topdown-wall button-press button-press-wall coffee-button coffee-pull "
    "coffee-push dial-turn disassemble door-close door-lock door-open door-unlock "
    "hand-insert drawer-close drawer-open faucet-open faucet-close hammer "
    "handle-press-side handle-press handle-pull-side handle-pull lever-pull "
    "pick-place-wall pick-out-of-hole pick-place plate-slide plate-slide-side "
    "plate-slide-back plate-slide-back-side peg-insert-side peg-unplug-side soccer "
    "stick-push stick-pull push push-wall push-back reach reach-wall shelf-place "
    "sweep-into sweep window-open window-close"
)
#: The ten tasks of MT10, in ``metaworld.env_dict.MT10_V3``'s order.
MT10_TASKS: tuple[str, ...] = _v3(
    "reach push pick-place door-open drawer-open drawer-close button-press-topdown "
    "peg-insert-side window-open window-close"
)
#: Meta-World's meta-learning benchmarks (``metaworld.env_dict.ML45_V3``, ``ML10_V3``): the
#: tasks a model is trained on, and the held-out ones it is to learn from a few
#: demonstrations, in MT50's order.
FEW_SHOT: dict[str, dict[str, tuple[str, ...]]] = {
    "ml45": {
        "train": _among(MT50_TASKS, "bin-picking box-close door-lock door-unlock hand-insert"),
        "test": _v3("bin-picking box-close door-lock door-unlock hand-insert"),
    },
    "ml10": {
        "train": _v3(
            "basketball button-press-topdown door-open drawer-close pick-place "
            "peg-insert-side push reach sweep window-open"
        ),
        "test": _v3("door-close drawer-open lever-pull shelf-place sweep-into"),
    },
}
#: MT50's tasks by difficulty, as DP3 and Masked World Models group them.
DIFFICULTY: dict[str, tuple[str, ...]] = {
    "easy": _v3(
        "button-press button-press-topdown button-press-topdown-wall button-press-wall "
        "coffee-button dial-turn door-close door-lock door-open door-unlock drawer-close "
        "drawer-open faucet-close faucet-open handle-press handle-press-side handle-pull "
        "handle-pull-side lever-pull plate-slide plate-slide-back plate-slide-back-side "
        "plate-slide-side reach reach-wall window-close window-open peg-unplug-side"
    ),
    "medium": _v3(
        "basketball bin-picking box-close coffee-pull coffee-push hammer peg-insert-side "
        "push-wall soccer sweep sweep-into"
    ),
    "hard": _v3("assembly hand-insert pick-out-of-hole pick-place push push-back"),
    "very-hard": _v3("shelf-place disassemble stick-pull stick-push pick-place-wall"),
}
#: The most ticks a reset holds the hand still while the scene settles; the largest move (m,
#: of any object coordinate) in a tick of a settled scene, and the ticks in a row it takes
#: (a bouncing hammer stands still for a tick at the top of each bounce).
SETTLE_TICKS, SETTLED, CALM_TICKS = 25, 5e-4, 3
#: The objects' coordinates in an observation.
OBJECTS = np.r_[4:7, 11:14]
#: The number of variations ``metaworld.MT1`` draws per task: the episodes a run can have.
VARIATIONS = 50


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


@functools.lru_cache(maxsize=64)
def _benchmark(task: str, seed: int) -> Any:
    """``metaworld.MT1(task, seed=seed)``, built once per process."""
    return _import().MT1(task, seed=seed)


class _EndOnSuccess(gymnasium.Wrapper):
    """Ends an episode (``terminated``) at its first success."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Step; ``terminated`` once ``info["success"]``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(reward), bool(terminated or info["success"]), bool(truncated), info


class _Setpoint(gymnasium.Wrapper):
    """Appends the hand's setpoint (3,) to each observation (39,): where the mocap body that
    the hand follows through a weld is, in the coordinates of the observed hand.

    The mocap starts at the task's ``hand_init_pos`` (the reset puts it there) and moves by
    ``action_scale`` times each clipped action, within ``mocap_low`` and ``mocap_high``, as
    Meta-World moves it; the setpoint is the mocap less its offset from the observed hand at
    the reset (the fingers' centre lies 5 mm off the mocap). Moving, the hand trails its
    setpoint by 3 cm (the experts' median); pressing, more.
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        low, high = env.observation_space.low, env.observation_space.high
        self.observation_space = gymnasium.spaces.Box(
            np.append(low, [-np.inf] * 3), np.append(high, [np.inf] * 3), dtype=np.float64
        )
        self._mocap = np.zeros(3)
        self._offset = np.zeros(3)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        return np.append(np.asarray(obs, dtype=np.float64), self._mocap - self._offset)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._mocap = np.array(self.env.unwrapped.hand_init_pos, dtype=np.float64)
        self._offset = self._mocap - np.asarray(obs[0:3], dtype=np.float64)
        return self._observe(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        arm = self.env.unwrapped
        move = np.clip(np.asarray(action[:3], dtype=np.float64), -1.0, 1.0) * arm.action_scale
        self._mocap = np.clip(self._mocap + move, arm.mocap_low, arm.mocap_high)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._observe(obs), reward, terminated, truncated, info


class MetaWorldAdapter(Adapter):
    """The fifty tasks of Meta-World: a Sawyer arm, hand-position control through a
    setpoint (``"setpoint"`` in :meth:`read`: the mocap body the hand follows).

    :meth:`read` also returns ``"object2"``, the second object (zeros where there is none),
    and ``"raw"``, the whole observation (39,), for the expert (:meth:`expert`).
    ``"object"`` is the first object of the observation (reach-v3's puck too, which its goal
    does not depend on). An episode depends on its variation alone, so one environment
    serves every episode of a task (:attr:`~.base.Adapter.reuses_environments`; measured:
    the same expert episode, bitwise, in a fresh environment and after other episodes).
    """

    family = "metaworld"
    anchors = ("goal", "object", "object2")
    movers = ("object", "object2")
    max_episodes = VARIATIONS
    reuses_environments = True
    #: World axes: a setpoint stroke can rise or fall exactly straight (disassemble's lift),
    #: where the ``"upright"`` frame is singular.
    scaling = "none"
    TASKS: ClassVar[tuple[str, ...]] = MT50_TASKS

    def tasks(self) -> tuple[str, ...]:
        """The fifty MT50 task names."""
        return self.TASKS

    def _check(self, task: str) -> None:
        if task not in self.TASKS:
            raise ValueError(f"task: {self.family} has {list(self.TASKS)}, not {task!r}")

    def make(self, task: str, render: bool = False) -> gymnasium.Env:
        """A new environment of ``task``, its variation set by :meth:`reset`.

        Parameters
        ----------
        task : str
            An MT50 name.
        render : bool
            ``rgb_array`` images of 240 x 240 (MuJoCo's EGL backend unless ``MUJOCO_GL`` says
            otherwise), from the front of the table.

        Raises
        ------
        ValueError
            For a task not in MT50.
        ModuleNotFoundError
            If Meta-World is not installed (naming the extra).
        """
        self._check(task)
        if render:
            os.environ.setdefault("MUJOCO_GL", "egl")
        cls = _import("metaworld.env_dict").ALL_V3_ENVIRONMENTS[task]
        if render:
            return _EndOnSuccess(_Setpoint(cls(render_mode="rgb_array", width=240, height=240)))
        return _EndOnSuccess(_Setpoint(cls()))

    def reset(
        self, env: gymnasium.Env, task: str, seed: int, index: int
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Set variation ``index`` of ``metaworld.MT1(task, seed=seed)``, reset, and hold the
        hand while the scene settles (see the module docstring); the last tick's
        observation and info.

        Raises
        ------
        ValueError
            For an ``index`` outside the benchmark's 50 variations.
        """
        self._check(task)
        if not 0 <= index < VARIATIONS:
            raise ValueError(
                f"episode {index}: Meta-World has {VARIATIONS} variations per task and seed "
                f"(episodes 0..{VARIATIONS - 1})"
            )
        env.unwrapped.set_task(_benchmark(task, int(seed)).train_tasks[index])
        obs, _ = env.reset()
        hold = np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32)
        calm = 0  # ticks in a row in which no object moved
        for _ in range(SETTLE_TICKS):
            before = obs
            obs, _, _, _, info = env.step(hold)
            calm = calm + 1 if np.abs(obs[OBJECTS] - before[OBJECTS]).max() < SETTLED else 0
            if calm == CALM_TICKS:
                break
        return obs, info

    def max_steps(self, task: str) -> int:
        """500, Meta-World's ``max_path_length``."""
        self._check(task)
        return 500

    def read(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Named entries of an observation of :meth:`make`'s environments (42,): Meta-World's
        (39,) and the hand's setpoint (see :meth:`Adapter.read`).

        Returns
        -------
        dict of str to ndarray (float64)
            ``ee`` (3,), ``setpoint`` (3,), ``gripper`` (1,) in [0, 1], ``object`` (3,),
            ``object2`` (3,), ``goal`` (3,) and ``raw`` (39,), Meta-World's observation.
        """
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape != (42,):
            raise ValueError(
                f"obs: expected Meta-World's (39,) observation and the setpoint (3,), got "
                f"{obs.shape}"
            )
        raw = obs[:39].copy()
        return {
            "setpoint": obs[39:42].copy(),
            "ee": raw[0:3].copy(),
            "gripper": np.clip(raw[3:4], 0.0, 1.0),
            "object": raw[4:7].copy(),
            "object2": raw[11:14].copy(),
            "goal": raw[36:39].copy(),
            "raw": raw,
        }

    def action(
        self,
        entries: dict[str, np.ndarray],
        target: np.ndarray,
        grip: float,
        heading: float | None = None,
    ) -> np.ndarray:
        """The displacement that moves the setpoint to ``target`` (at most
        :data:`MOCAP_STEP` per tick and axis), and the effort ``2 grip - 1``; Meta-World's
        hand does not turn (a ``heading`` is a ValueError).

        The hand then follows its setpoint as it followed the expert's: a replayed setpoint
        path presses where the demonstration pressed (a handle pulled against its spring).

        Returns
        -------
        ndarray of float32, shape (4,)
        """
        refuse_heading(self.family, heading)
        offset = np.asarray(target, dtype=np.float64) - entries["setpoint"]
        move = np.clip(offset / MOCAP_STEP, -1.0, 1.0)
        return np.append(move, 2.0 * float(np.clip(grip, 0.0, 1.0)) - 1.0).astype(np.float32)

    def success(self, info: dict) -> bool:
        """``info["success"]`` (absent: False)."""
        return bool(info.get("success", False))

    def goal_distance(self, obs: np.ndarray, info: dict) -> float:
        """``info["obj_to_target"]``, Meta-World's distance of the task's object to its goal
        (m; for reach-v3 the hand's)."""
        return float(info.get("obj_to_target", np.nan))

    def expert(self, task: str) -> Policy:
        """The Meta-World expert of ``task`` (``metaworld.policies.ENV_POLICY_MAP``) as a
        :data:`~cvae_dmp.robot.teacher.Policy`.

        It reads ``entries["raw"]``; its action ``a`` becomes the target
        ``setpoint + clip(a[:3], -1, 1) * MOCAP_STEP``, which :meth:`action` turns back
        into the displacement the environment would have clipped ``a`` to, and the grip
        ``(clip(a[3], -1, 1) + 1) / 2``, which :meth:`action` turns back into its effort:
        the experts run exactly as Meta-World's own, and the recorded grip keeps their
        efforts (-1 open, 0 none, 0.6 or 1 closing). (Binary grips, closed where the effort
        was positive, closed the peg-insert-side fingers at full effort, too fast for the
        descent: the expert itself 18/25, the learned model 5/20 on tuning seeds; with its
        0.6 the expert 23/25, the model 20/20.)
        """
        self._check(task)
        expert = _import("metaworld.policies").ENV_POLICY_MAP[task]()

        def policy(entries: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
            with warnings.catch_warnings():  # move(): "Constant(s) may be too high", by design
                warnings.filterwarnings("ignore", message="Constant", category=UserWarning)
                act = np.asarray(expert.get_action(entries["raw"]), dtype=np.float64)
            act = np.clip(act, -1.0, 1.0)
            return entries["setpoint"] + act[:3] * MOCAP_STEP, float((act[3] + 1.0) / 2.0)

        return policy
