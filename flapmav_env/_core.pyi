"""Typed stubs of the Rust extension ``flapmav_env._core``."""

from os import PathLike
from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "EXP_PER_SUBSTEP",
    "FLOP_PER_SUBSTEP",
    "INFO_FIELDS",
    "MANEUVERS",
    "OBS_DIM",
    "SIN_COS_PER_SUBSTEP",
    "BatchEnv",
    "Params",
    "StrokeAverages",
    "Trim",
    "__version__",
    "default_env_config_json",
    "default_flight_config_json",
    "fly",
    "hover_state",
    "instruction_set",
    "load_flight_config_json",
    "maneuver_reference",
    "peak_gflops",
    "step_vehicles",
    "stroke_average",
    "stroke_average_batch",
    "trim",
]
__version__: str
MANEUVERS: list[str]
INFO_FIELDS: list[str]
OBS_DIM: int
FLOP_PER_SUBSTEP: int
SIN_COS_PER_SUBSTEP: int
EXP_PER_SUBSTEP: int

@final
class Params:
    """Every parameter of the model (MODEL.md §1). Defaults come from the Rust core."""

    def __new__(cls, **overrides: float | int | str) -> Params: ...
    @staticmethod
    def from_file(path: str | PathLike[str]) -> Params: ...
    def replace(self, **overrides: float | int | str) -> Params: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_json(self) -> str: ...
    @staticmethod
    def fields() -> list[dict[str, Any]]: ...
    @property
    def weight_N(self) -> float: ...
    # The fields, read through __getattr__ (see Params.fields() for units and docs).
    rho: float
    g: float
    wing_span: float
    s1: float
    s2: float
    r_cop_per_span: float
    z_cop_per_span: float
    j_psi: float
    b_psi: float
    j_phi: float
    b_phi: float
    c_rot: float
    m_body: float
    j_roll: float
    j_pitch: float
    j_yaw: float
    b_omega: float
    b_v: float
    h0: float
    u0: float
    w_body: float
    a2r6: float
    stroke_amplitude: float
    stroke_omega: float
    stroke_split: float
    stroke_bias: float
    krot_min: float
    krot_max: float
    psi0_max: float
    impedance_filter_hz: float
    airflow: str
    substeps_per_cycle: int
    warmup_cycles: int

@final
class StrokeAverages:
    """Stroke-averaged forces (N, right wing, body axes) and powers (W)."""

    @property
    def lift_N(self) -> float: ...
    @property
    def thrust_N(self) -> float: ...
    @property
    def lateral_N(self) -> float: ...
    @property
    def stroke_power_W(self) -> float: ...
    @property
    def impedance_power_W(self) -> float: ...
    @property
    def pitch_min(self) -> float: ...
    @property
    def pitch_max(self) -> float: ...

@final
class Trim:
    """The hover trim (MODEL.md §5)."""

    @property
    def k_op(self) -> float: ...
    @property
    def lift_N(self) -> float: ...
    @property
    def k_peak(self) -> float: ...
    @property
    def peak_lift_N(self) -> float: ...

def stroke_average(
    krot: float,
    psi0: float = 0.0,
    *,
    bias: float | None = None,
    amplitude: float | None = None,
    omega: float | None = None,
    split: float | None = None,
    params: Params | None = None,
) -> StrokeAverages: ...
def stroke_average_batch(
    krot: npt.NDArray[np.float64],
    psi0: npt.NDArray[np.float64],
    *,
    bias: float | None = None,
    amplitude: float | None = None,
    omega: float | None = None,
    split: float | None = None,
    params: Params | None = None,
    threads: int = 0,
) -> dict[str, npt.NDArray[np.float64]]: ...
def trim(params: Params | None = None) -> Trim: ...
def default_flight_config_json() -> str: ...
def load_flight_config_json(path: str | PathLike[str]) -> str: ...
def maneuver_reference(maneuver: str, t: npt.NDArray[np.float64]) -> tuple[dict[str, npt.NDArray[np.float64]], float]: ...
def fly(
    controller: str,
    maneuver: str,
    *,
    duration: float | None = None,
    params: Params | None = None,
    gains_json: str | None = None,
    record: bool = True,
) -> tuple[dict[str, Any], dict[str, npt.NDArray[np.float64]]]: ...
def default_env_config_json() -> str: ...
@final
class BatchEnv:
    """N vehicles as RL environments, stepped together in Rust."""

    def __new__(
        cls,
        num_envs: int,
        config_json: str,
        *,
        params: Params | None = None,
        gains_json: str | None = None,
        autoreset: str = "next_step",
    ) -> BatchEnv: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def k_op(self) -> float: ...
    def config_json(self) -> str: ...
    def duration(self, i: int) -> float: ...
    def state_json(self, i: int) -> str: ...
    def reset(self, seeds: list[int | None], obs: npt.NDArray[np.float32]) -> None: ...
    def reset_one(self, i: int, seed: int | None, obs: npt.NDArray[np.float32]) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.float32],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        info: npt.NDArray[np.float64],
        final_obs: npt.NDArray[np.float32],
        threads: int = 0,
    ) -> None: ...
    def baseline_actions(self, controller: str, obs: npt.NDArray[np.float32], actions: npt.NDArray[np.float32]) -> None: ...
def hover_state(params: Params | None = None) -> npt.NDArray[np.float64]: ...
def peak_gflops(threads: int = 0, seconds: float = 1.0) -> float: ...
def instruction_set() -> str: ...
def step_vehicles(
    states: npt.NDArray[np.float64],
    *,
    krot: float,
    psi0: float,
    omega: float,
    split: float,
    bias: float,
    cycles: int,
    threads: int = 0,
    params: Params | None = None,
    plain: bool = False,
) -> float: ...
