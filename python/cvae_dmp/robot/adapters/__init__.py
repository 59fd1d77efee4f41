"""Environment adapters: one module per family behind :class:`~.base.Adapter`.

========================  ==================  ====================
env name                  adapter             gymnasium id
========================  ==================  ====================
``reach``                 TableAdapter        cvae_dmp/Reach-v0
``push``                  TableAdapter        cvae_dmp/Push-v0
``pick_place``            TableAdapter        cvae_dmp/PickPlace-v0
``pick_place_wall``       TableAdapter        cvae_dmp/PickPlaceWall-v0
``reach_obstacle``        TableAdapter        cvae_dmp/ReachObstacle-v0
``pick_place_obstacle``   TableAdapter        cvae_dmp/PickPlaceObstacle-v0
``pick_place_rotate``     TableAdapter        cvae_dmp/PickPlaceRotate-v0
``panda-reach``           PandaGymAdapter     PandaReach-v3
``panda-push``            PandaGymAdapter     PandaPush-v3
``panda-pick-place``      PandaGymAdapter     PandaPickAndPlace-v3
``panda-pick-place-obstacle``  PandaGymAdapter  cvae_dmp/PandaPickAndPlaceObstacle-v0
``assembly-v3``, ... (50)  MetaWorldAdapter    (Meta-World classes)
========================  ==================  ====================

:data:`GROUPS` names sets of env names recorded together: ``mt10`` and ``mt50``, the ten and
the fifty Meta-World tasks (``cvae-dmp demos --env mt50``); :data:`DIFFICULTY` splits MT50
into its ``easy``, ``medium``, ``hard`` and ``very-hard`` groups; :data:`FEW_SHOT` holds the
train and held-out tasks of ML45 and ML10 (:mod:`cvae_dmp.robot.few_shot`); :func:`expand`
turns a name into its env names; :func:`skill_env` names the env whose demonstrations teach
an env's skill (an obstacle scene's is its plain task's).

>>> adapter, task = resolve("panda-push")
>>> env = adapter.make(task)
"""

from __future__ import annotations

from cvae_dmp.robot.adapters.base import ENTRIES, HEADINGS, Adapter, displacement, environments
from cvae_dmp.robot.adapters.metaworld import (
    DIFFICULTY,
    FEW_SHOT,
    MT10_TASKS,
    MT50_TASKS,
    MetaWorldAdapter,
)
from cvae_dmp.robot.adapters.panda import PandaGymAdapter
from cvae_dmp.robot.adapters.table import TableAdapter

__all__ = [
    "ADAPTERS",
    "DIFFICULTY",
    "ENTRIES",
    "ENV_NAMES",
    "FEW_SHOT",
    "GROUPS",
    "HEADINGS",
    "MT10_TASKS",
    "MT50_TASKS",
    "Adapter",
    "MetaWorldAdapter",
    "PandaGymAdapter",
    "TableAdapter",
    "displacement",
    "environments",
    "expand",
    "resolve",
    "skill_env",
]

_TABLE, _PANDA, _METAWORLD = TableAdapter(), PandaGymAdapter(), MetaWorldAdapter()

#: env name -> (adapter, task).
ADAPTERS: dict[str, tuple[Adapter, str]] = {
    **{task: (_TABLE, task) for task in _TABLE.tasks()},
    **{f"panda-{task.replace('_', '-')}": (_PANDA, task) for task in _PANDA.tasks()},
    **{task: (_METAWORLD, task) for task in MT50_TASKS},
}

#: group name -> the env names it stands for.
GROUPS: dict[str, tuple[str, ...]] = {"mt10": MT10_TASKS, "mt50": MT50_TASKS}

#: The valid env names, in table order.
ENV_NAMES: tuple[str, ...] = tuple(ADAPTERS)


def resolve(env_name: str) -> tuple[Adapter, str]:
    """The adapter and task of an env name.

    Parameters
    ----------
    env_name : str
        One of :data:`ENV_NAMES`.

    Returns
    -------
    adapter : Adapter
    task : str

    Raises
    ------
    ValueError
        For an unknown name; the message lists the valid ones.
    """
    if env_name not in ADAPTERS:
        raise ValueError(f"env: expected one of {list(ENV_NAMES)}, got {env_name!r}")
    return ADAPTERS[env_name]


def expand(env_name: str) -> tuple[str, ...]:
    """The env names of a group (:data:`GROUPS`), or the env name alone.

    Raises
    ------
    ValueError
        For a name that is neither a group nor an env name; the message lists both.
    """
    if env_name in GROUPS:
        return GROUPS[env_name]
    if env_name not in ADAPTERS:
        raise ValueError(
            f"env: expected one of {list(ENV_NAMES)} or a group {list(GROUPS)}, got {env_name!r}"
        )
    return (env_name,)


def skill_env(env_name: str) -> str:
    """The env name whose demonstrations teach ``env_name``'s skill: itself, or the plain
    task of a variant the demonstrations never show
    (:meth:`~cvae_dmp.robot.adapters.Adapter.skill_task`).

    Raises
    ------
    ValueError
        For an unknown name; the message lists the valid ones.
    """
    adapter, task = resolve(env_name)
    skill = adapter.skill_task(task)
    return next(name for name, (a, t) in ADAPTERS.items() if a is adapter and t == skill)
