"""flapmav: a flapping-wing micro air vehicle whose wings pitch passively on tunable springs.

The physics lives in the Rust core (``flapmav_env._core``); this package is its Python
front. Units are SI and angles radians. A reported quantity's name carries its unit
(``lift_N``, ``energy_J``), and so does any name in a unit that is not SI radians
(``psi0_deg``). The model is docs/MODEL.md in the repository; see the README.

The package is layered, and its folders are the layers; each may import those below it:

- ``_core``: the Rust core (the model, the controllers, the batch of environments);
- ``envs``: the Gymnasium environments, their configs, the SB3 and RLlib adapters, the
  baseline policies and the frames;
- ``serving``: the dm_env_rpc server, its remote environments and their wire format;
- ``study``: the thesis's studies (force sweeps, sysid, coupling, flights, the thesis
  table, the evaluation of policies against the baselines, its statistics and tables);
- ``benchmark``: throughput, scaling, the server under load and the soak;
- ``plots`` draws what the studies and benchmarks return, and ``cli`` (the ``flapmav``
  command) writes it.

``import flapmav_env`` registers the environments with Gymnasium (string entry points: no
environment module is imported until one is made) and gives the names below lazily, so
that importing a study or the core alone loads no environment module.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType
from typing import Any

from ._core import (
    Params,
    StrokeAverages,
    Trim,
    __version__,
    stroke_average,
    stroke_average_batch,
    trim,
)
from .envs.registry import ENV_VERSION, env_id_of, register_envs

register_envs()

#: The names this package gives from ``flapmav_env.envs``, loaded on first use there.
_LAZY = ("EnvConfig", "FlightConfig", "FlapMavEnv", "FlapMavVectorEnv")

#: The modules that moved into the layers' folders: their old names still import, with a
#: DeprecationWarning that names the new place.
MOVED_MODULES = {
    **{f"flapmav_env.{m}": f"flapmav_env.envs.{m}" for m in ("sb3", "rllib", "policies", "render", "config")},
    **{f"flapmav_env.{m}": f"flapmav_env.serving.{m}" for m in ("server", "remote", "wire")},
    **{
        f"flapmav_env.{m}": f"flapmav_env.study.{m}"
        for m in (
            "sweep",
            "sysid",
            "coupling",
            "thesis",
            "flight",
            "evaluation",
            "aggregate",
            "stats",
            "tables",
            "checkpoints",
        )
    },
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.envs"), name)
        globals()[name] = value
        return value
    if f"{__name__}.{name}" in MOVED_MODULES:  # an old module, as an attribute
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'flapmav_env' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


class _MovedModule(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports a moved module's old name as its new module, with a DeprecationWarning."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        return importlib.machinery.ModuleSpec(fullname, self) if fullname in MOVED_MODULES else None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        new = MOVED_MODULES[spec.name]
        warnings.warn(f"{spec.name} is now {new}; import it from there", DeprecationWarning, stacklevel=2)
        return importlib.import_module(new)

    def exec_module(self, module: ModuleType) -> None:
        pass


if not any(isinstance(finder, _MovedModule) for finder in sys.meta_path):
    sys.meta_path.append(_MovedModule())

__all__ = [
    "ENV_VERSION",
    "EnvConfig",
    "FlapMavEnv",
    "FlapMavVectorEnv",
    "FlightConfig",
    "Params",
    "StrokeAverages",
    "Trim",
    "__version__",
    "env_id_of",
    "stroke_average",
    "stroke_average_batch",
    "trim",
]
