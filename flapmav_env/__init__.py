"""flapmav: a flapping-wing micro air vehicle whose wings pitch passively on tunable springs.

The physics lives in the Rust core (``flapmav_env._core``); this package is its Python
front. Units are SI and angles radians, except where a name says otherwise
(``psi0_deg``). The specification is MODEL.md; see the README.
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

from .envs import FlapMavEnv, FlapMavVectorEnv, register_envs

register_envs()

__all__ = [
    "FlapMavEnv",
    "FlapMavVectorEnv",
    "Params",
    "StrokeAverages",
    "Trim",
    "__version__",
    "stroke_average",
    "stroke_average_batch",
    "trim",
]
