"""Environment adapters: one module per family behind :class:`~.base.Adapter`.

========================  ==================  ====================
env name                  adapter             gymnasium id
========================  ==================  ====================
``reach``                 TableAdapter        cvae_dmp/Reach-v0
``push``                  TableAdapter        cvae_dmp/Push-v0
``pick_place``            TableAdapter        cvae_dmp/PickPlace-v0
``panda-reach``           PandaGymAdapter     PandaReach-v3
``panda-push``            PandaGymAdapter     PandaPush-v3
``panda-pick-place``      PandaGymAdapter     PandaPickAndPlace-v3
========================  ==================  ====================

>>> adapter, task = resolve("panda-push")
>>> env = adapter.make(task)
"""

from __future__ import annotations

from cvae_dmp.robot.adapters.base import ENTRIES, Adapter, displacement
from cvae_dmp.robot.adapters.panda import PandaGymAdapter
from cvae_dmp.robot.adapters.table import TableAdapter

__all__ = [
    "ADAPTERS",
    "ENTRIES",
    "ENV_NAMES",
    "Adapter",
    "PandaGymAdapter",
    "TableAdapter",
    "displacement",
    "resolve",
]

_TABLE, _PANDA = TableAdapter(), PandaGymAdapter()

#: env name -> (adapter, task).
ADAPTERS: dict[str, tuple[Adapter, str]] = {
    **{task: (_TABLE, task) for task in _TABLE.tasks()},
    **{f"panda-{task.replace('_', '-')}": (_PANDA, task) for task in _PANDA.tasks()},
}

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
