"""flapmav: a flapping-wing micro air vehicle whose wings pitch passively on tunable springs.

The physics lives in the Rust core (``flapmav_env._core``); this package is its Python
front. Units are SI and angles radians. A reported quantity's name carries its unit
(``lift_N``, ``energy_J``), and so does any name in a unit that is not SI radians
(``psi0_deg``). The specification is MODEL.md; see the README.

The package is layered: the library (``config``, ``envs``, ``sb3``, ``rllib``, ``policies``,
``flight``, ``sweep``, ``sysid``, ``coupling``, ``evaluation``, ``stats``, ``aggregate``, ``tables``, and the
environment server ``server`` with its clients ``remote`` and their format ``wire``)
computes and returns data; the commands (``cli``) write it and draw it with the pictures
(``plots``); the benchmark (``benchmark``) measures throughput.
"""

from ._core import (
    Params,
    StrokeAverages,
    Trim,
    __version__,
    stroke_average,
    stroke_average_batch,
    trim,
)

from .config import EnvConfig, FlightConfig
from .envs import ENV_VERSION, FlapMavEnv, FlapMavVectorEnv, env_id_of, register_envs

register_envs()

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
