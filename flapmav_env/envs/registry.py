"""The environments' ids, and their registration with Gymnasium.

Every task of the core's task table (``flapmav_env._core.TASKS``) is an environment,
``FlapMAV-<Task>-v<ENV_VERSION>``, registered both as a single env and as a native vector
env. ``FlapMAV-Remote-v<REMOTE_VERSION>`` flies a task on a server. The entry points are
strings: registering imports no environment module, and making one imports only its own.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym

from .. import _core

#: Every task, in the order of the core's task table.
TASKS: tuple[str, ...] = tuple(_core.TASKS)
#: The version of every environment (``FlapMAV-<Task>-v<ENV_VERSION>``); the core's
#: ``flapmav_core::env::ENV_VERSION`` says what changed with each.
ENV_VERSION: int = _core.ENV_VERSION
#: The version of ``FlapMAV-Remote-v<REMOTE_VERSION>`` (:mod:`flapmav_env.serving.remote`), a task's
#: environment on a server: it changes when what it returns for the same task, seeds and
#: actions changes apart from the task's own version.
REMOTE_VERSION: int = 0
REMOTE_ID = f"FlapMAV-Remote-v{REMOTE_VERSION}"
#: Where the environments are made: the single and the vector env, in process and remote.
ENTRY_POINT = "flapmav_env.envs:FlapMavEnv"
VECTOR_ENTRY_POINT = "flapmav_env.envs:FlapMavVectorEnv"
REMOTE_ENTRY_POINT = "flapmav_env.serving.remote:RemoteEnv"
REMOTE_VECTOR_ENTRY_POINT = "flapmav_env.serving.remote:RemoteVectorEnv"


def env_id_of(task: str) -> str:
    """The registered id of ``task``'s environment, e.g. ``"FlapMAV-Hover-v4"``."""
    return f"FlapMAV-{task}-v{ENV_VERSION}"


def flown_env_id(env_id: str, env_kwargs: Mapping[str, Any]) -> str:
    """The id of the environment a run flies: ``env_id``, or for ``FlapMAV-Remote-v0`` the
    ``task`` it flies on the server (an environment's id too)."""
    return str(env_kwargs.get("task", env_id_of("Hover"))) if env_id == REMOTE_ID else env_id


def task_of(env_id: str) -> str:
    """The task of a flapmav environment id of this version, e.g. ``"Hover"``."""
    ids = {env_id_of(task): task for task in TASKS}
    if env_id in ids:
        return ids[env_id]
    earlier = re.fullmatch(r"FlapMAV-(\w+)-v(\d+)", env_id) if isinstance(env_id, str) else None
    if earlier and earlier.group(1) in TASKS:
        raise ValueError(
            f"env_id = {env_id!r} is not a flapmav environment of this version: the environments are v{ENV_VERSION} "
            f"({env_id_of(earlier.group(1))}); flapmav_core::env::ENV_VERSION says what changed"
        )
    raise ValueError(f"env_id = {env_id!r} is not a flapmav environment: it is one of {', '.join(ids)}")


def vector_creator(env_id: str) -> Callable[..., Any]:
    """The vector env class of a registered id (``FlapMAV-<Task>-v4``'s in-process one, or
    ``FlapMAV-Remote-v0``'s), found through Gymnasium's registry, which imports its module."""
    from gymnasium.envs.registration import load_env_creator

    entry_point = gym.spec(env_id).vector_entry_point
    if not isinstance(entry_point, str):
        raise ValueError(f"env_id = {env_id!r} has no vector entry point")
    return load_env_creator(entry_point)


def register_envs() -> None:
    """Registers ``FlapMAV-<Task>-v<ENV_VERSION>`` for every task, and ``FlapMAV-Remote-v0``
    (a task on a server). ``import flapmav_env`` calls it; a process that has not imported
    the package makes them by their module id, ``"flapmav_env:FlapMAV-Hover-v4"``."""
    if REMOTE_ID not in gym.registry:
        gym.register(id=REMOTE_ID, entry_point=REMOTE_ENTRY_POINT, vector_entry_point=REMOTE_VECTOR_ENTRY_POINT)
    for task in TASKS:
        if env_id_of(task) in gym.registry:
            continue
        gym.register(
            id=env_id_of(task),
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs={"task": task},
            disable_env_checker=False,
        )
