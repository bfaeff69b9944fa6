"""Typed stubs of the Rust extension ``flapmav_env._core``.

The attributes listed under each config and result class are read through ``__getattr__``
from the core's tables; tests/test_stubs.py holds these lists to the tables."""

from os import PathLike
from typing import Any, Self, final

import numpy as np
import numpy.typing as npt
from typing_extensions import disjoint_base

__all__ = [
    "AUTORESET_MODES",
    "BASELINE_ACTUATION",
    "CONTROLLERS",
    "CONTROLLER_TABLE",
    "CYCLE_RESPONSE_FIELDS",
    "DEPRECATED_ENV_NAMES",
    "ENV_VERSION",
    "EXP_PER_SUBSTEP",
    "FLOP_PER_SUBSTEP",
    "INFO_FIELDS",
    "LOG_COLUMNS",
    "MANEUVERS",
    "MAX_DURATION_S",
    "OBS_DIM",
    "OBS_FIELDS",
    "RANDOMIZABLE",
    "REFERENCE_COLUMNS",
    "REWARD_TERMS",
    "SIN_COS_PER_SUBSTEP",
    "STATE_FIELDS",
    "TASKS",
    "TASK_TABLE",
    "WING_CYCLE_FIELDS",
    "BatchEnv",
    "CouplingSetup",
    "EnvConfig",
    "FlightConfig",
    "Params",
    "StrokeAverages",
    "SysidSetup",
    "Trim",
    "cycle_response",
    "fly",
    "hover_start",
    "instruction_set",
    "maneuver_reference",
    "peak_gflops",
    "stroke_average",
    "stroke_average_batch",
    "time_step_batch",
    "trim",
    "wing_cycle",
    "__version__",
]
__version__: str
MANEUVERS: list[str]
CONTROLLERS: list[str]
CONTROLLER_TABLE: list[dict[str, Any]]
MAX_DURATION_S: float
TASKS: list[str]
TASK_TABLE: list[dict[str, Any]]
ENV_VERSION: int
AUTORESET_MODES: list[str]
BASELINE_ACTUATION: list[tuple[str, str]]
DEPRECATED_ENV_NAMES: list[tuple[str, str]]
INFO_FIELDS: list[dict[str, Any]]
REWARD_TERMS: list[dict[str, Any]]
OBS_DIM: int
OBS_FIELDS: list[dict[str, Any]]
RANDOMIZABLE: list[str]
STATE_FIELDS: list[dict[str, Any]]
LOG_COLUMNS: list[dict[str, str]]
REFERENCE_COLUMNS: list[dict[str, str]]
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
    k_rot_gain: float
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
    substeps_per_cycle: int
    airflow: str
    warmup_cycles: int

@final
class StrokeAverages:
    """Stroke-averaged forces (N, right wing, body axes) and powers (W)."""

    COLUMNS: list[dict[str, str]]
    lift_N: float
    thrust_N: float
    lateral_N: float
    stroke_power_W: float
    impedance_power_W: float
    pitch_min: float
    pitch_max: float
    alpha_min: float
    alpha_max: float

@final
class Trim:
    """The hover trim (MODEL.md §5)."""

    COLUMNS: list[dict[str, str]]
    k_op: float
    lift_N: float
    k_peak: float
    peak_lift_N: float

def stroke_average(
    krot: float,
    psi0: float | None = None,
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
def wing_cycle(
    krot: float,
    psi0: float | None = None,
    *,
    bias: float | None = None,
    amplitude: float | None = None,
    omega: float | None = None,
    split: float | None = None,
    params: Params | None = None,
) -> dict[str, npt.NDArray[np.float64]]: ...

WING_CYCLE_FIELDS: list[dict[str, str]]

def cycle_response(
    krot: float,
    psi0: float | None = None,
    *,
    cycles: int,
    filter: bool,
    moving: bool,
    delta_k: npt.NDArray[np.float64] | None = None,
    psi0_sines: npt.NDArray[np.float64] | None = None,
    settle_cycles: int | None = None,
    bias: float | None = None,
    amplitude: float | None = None,
    omega: float | None = None,
    split: float | None = None,
    params: Params | None = None,
) -> dict[str, npt.NDArray[np.float64]]: ...

CYCLE_RESPONSE_FIELDS: list[dict[str, str]]

# The studies' setups (flapmav_core::study), subclassed by flapmav_env.study.sysid.SysidSetup
# and flapmav_env.study.coupling.CouplingSetup.
@disjoint_base
class SysidSetup:
    """The setup of the system identification around hover (thesis §5.3.1). Defaults come from the Rust core."""

    def __new__(
        cls,
        *,
        delta_k_amplitude: float = ...,
        psi0_amplitude: float = ...,
        f_min_hz: float = ...,
        f_max_hz: float = ...,
        period_cycles: int = ...,
        periods: int = ...,
        lines: int = ...,
        settle_cycles: int = ...,
        seed: int = ...,
    ) -> Self: ...
    def replace(self, **overrides: Any) -> Self: ...
    def to_dict(self) -> dict[str, Any]: ...
    @staticmethod
    def fields() -> list[dict[str, Any]]: ...
    # The fields, read through __getattr__ (see SysidSetup.fields() for units, docs and ranges).
    delta_k_amplitude: float
    psi0_amplitude: float
    f_min_hz: float
    f_max_hz: float
    period_cycles: int
    periods: int
    lines: int
    settle_cycles: int
    seed: int

@disjoint_base
class CouplingSetup:
    """The setup of the decoupling study around hover (thesis §5.3.2). Defaults come from the Rust core."""

    def __new__(
        cls,
        *,
        delta_k_amplitude: float = ...,
        psi0_amplitude: float = ...,
        f_min_hz: float = ...,
        f_max_hz: float = ...,
        n: int = ...,
        duration_s: float = ...,
        ideal_min: float = ...,
        disturbance_max: float = ...,
    ) -> Self: ...
    def replace(self, **overrides: Any) -> Self: ...
    def to_dict(self) -> dict[str, Any]: ...
    @staticmethod
    def fields() -> list[dict[str, Any]]: ...
    # The fields, read through __getattr__ (see CouplingSetup.fields() for units, docs and ranges).
    delta_k_amplitude: float
    psi0_amplitude: float
    f_min_hz: float
    f_max_hz: float
    n: int
    duration_s: float
    ideal_min: float
    disturbance_max: float

def trim(params: Params | None = None) -> Trim: ...
def hover_start(params: Params | None = None) -> npt.NDArray[np.float64]: ...

@final
class FlightConfig:
    """The baselines' gains and the lost-control limits."""

    def __new__(cls, **sections: dict[str, Any]) -> FlightConfig: ...
    @staticmethod
    def from_file(path: str | PathLike[str]) -> FlightConfig: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_json(self) -> str: ...

def maneuver_reference(
    maneuver: str, t: npt.NDArray[np.float64]
) -> tuple[dict[str, npt.NDArray[np.float64]], float]: ...
def fly(
    controller: str,
    maneuver: str,
    *,
    duration_s: float | None,
    params: Params | None,
    flight: FlightConfig | None,
    record: bool,
) -> tuple[str, dict[str, Any], dict[str, npt.NDArray[np.float64]]]: ...

@final
class EnvConfig:
    """The settings of an environment. Defaults come from the Rust core."""

    def __new__(cls, **overrides: Any) -> EnvConfig: ...
    def replace(self, **overrides: Any) -> EnvConfig: ...
    def to_dict(self) -> dict[str, Any]: ...
    @staticmethod
    def fields() -> list[dict[str, Any]]: ...
    # The fields, read through __getattr__ (see EnvConfig.fields() for units and docs).
    task: str
    actuation: str
    cycles_per_step: int
    duration_s: float | None
    w_alive: float
    w_position: float
    position_scale_m: float
    w_precision: float
    precision_scale_m: float
    w_velocity: float
    velocity_scale_mps: float
    w_energy: float
    init_position_m: float
    init_velocity_mps: float
    init_pitch: float
    init_lateral: bool
    disturbance_force_N: float
    gust_force_N: float
    disturbance_torque_Nm: float
    randomize: dict[str, float]
    noise_position_m: float
    noise_velocity_mps: float
    noise_attitude: float
    noise_rates: float
    bias_position_m: float
    bias_velocity_mps: float
    bias_attitude: float
    bias_rates: float
    obs_delay_steps: int
    action_delay_steps: int
    preview_s: list[float]
    max_error_m: float
    residual: str | None
    residual_fraction: float

@final
class BatchEnv:
    """N vehicles as RL environments, stepped together in Rust."""

    def __new__(
        cls,
        num_envs: int,
        config: EnvConfig,
        *,
        params: Params | None,
        flight: FlightConfig | None,
        autoreset: str,
    ) -> BatchEnv: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def k_op(self) -> float: ...
    @property
    def config(self) -> EnvConfig: ...
    def action_fields(self) -> list[dict[str, Any]]: ...
    def duration(self, i: int) -> float: ...
    def state_json(self, i: int) -> str: ...
    def model_json(self, i: int) -> str: ...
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
    def baseline_actions(
        self, controller: str, obs: npt.NDArray[np.float32], actions: npt.NDArray[np.float32]
    ) -> None: ...

def peak_gflops(threads: int, seconds: float) -> float: ...
def instruction_set() -> str: ...
def time_step_batch(
    states: npt.NDArray[np.float64],
    *,
    krot: float,
    psi0: float,
    omega: float,
    split: float,
    bias: float,
    cycles: int,
    threads: int,
    params: Params | None,
    plain: bool,
) -> float: ...
