"""Gymnasium environments of the flapping-wing vehicle, backed by the Rust batch.

Each task is registered as ``FlapMAV-<Task>-v4`` (Hover, Square, Line, Circle,
TakeoffDescent, Forward, Turn, RandomWaypoints, RandomRegimes; the version is ``ENV_VERSION``), both as a single :class:`FlapMavEnv` and as a
native :class:`FlapMavVectorEnv` (``gymnasium.make_vec(id, num_envs=N)``), which steps all
N vehicles in Rust in one call with the GIL released. Both run the same Rust code, so N
single environments and one vector of N step alike, observation for observation. Both
take ``render_mode`` (None, ``"rgb_array"`` or ``"human"``; the frames are
:mod:`flapmav_env.envs.render`'s). A process that has not imported this package makes them by
their module id, ``"flapmav_env:FlapMAV-Hover-v4"``. ``FlapMAV-Remote-v0`` flies any of
them on a server (``flapmav serve``; :mod:`flapmav_env.serving.remote`), returning the same bits.

RandomWaypoints, the task of the generalist policies, draws a new reference every episode
(``random_path`` in the core's ``task``): three episodes in four a 3-D path through 3
to 5 waypoints up to 1.5 m away along X and Y (so that it needs turns) and up to 1.5 m
high, one in four a dash into forward flight at 2 to 10 m/s. RandomRegimes (``random_regimes``
in the core's ``task``) draws every regime of the maneuvers: half its episodes are
RandomWaypoints', a quarter long dashes held for 20 to 25 s, a quarter climbs to 2 to 10 m
and descents of half to all of that.

Observation (float32; world axes unless said), from the core's layout
(``flapmav_env._core.OBS_FIELDS``):

=====  =====================  ===========================================================================  =====
index  name                   meaning                                                                      unit
=====  =====================  ===========================================================================  =====
0-2    position_error_m       position error p - p_ref                                                     m
3-5    velocity_error_mps     mean velocity over the last stroke cycle minus v_ref                         m/s
6-8    ref_velocity_mps       the reference's velocity v_ref                                               m/s
9-11   ref_acceleration_mps2  the reference's acceleration a_ref                                           m/s^2
12-17  attitude               first two columns of the body-to-world rotation matrix                       1
18-20  rates                  mean body rates over the last cycle                                          rad/s
21-22  log10_krot_ratio       filtered log10(k_rot / k_op), right and left wing                            1
23-24  psi0                   filtered psi0, right and left wing                                           rad
25     bias                   filtered stroke bias beta_phi                                                rad
26-34  preview_m              reference preview p_ref(t + tau) - p_ref(t), for the three tau of preview_s  m
=====  =====================  ===========================================================================  =====

Action (float32 in [-1, 1], mapped onto the control ranges of MODEL.md §2.4 and §6 with 0
on hover, linearly on each side of it; the ranges shown are those of the default vehicle
and flight config), from the core's
layout (``BatchEnv.action_fields()``). With ``actuation="impedance"`` (the default) the
stroke stays nominal:

=====  ============  ==============================  ==============  ===================  =========  =================
index  name          meaning                         unit            at -1                at 0       at +1
=====  ============  ==============================  ==============  ===================  =========  =================
0      log10_krot_r  log10(k_rot) of the right wing  log10(N*m/rad)  -2.69897             -2.38328   -1.69897
1      log10_krot_l  log10(k_rot) of the left wing   log10(N*m/rad)  -2.69897             -2.38328   -1.69897
2      psi0_r        psi0 of the right wing          rad             -0.349066 (-20 deg)  0 (0 deg)  0.349066 (20 deg)
3      psi0_l        psi0 of the left wing           rad             -0.349066 (-20 deg)  0 (0 deg)  0.349066 (20 deg)
4      bias          stroke bias beta_phi            rad             -0.261799 (-15 deg)  0 (0 deg)  0.261799 (15 deg)
=====  ============  ==============================  ==============  ===================  =========  =================

With ``actuation="scfm"``, k_rot = k_op and psi0 = 0; omega is shared by both wings so that
they stay in phase:

=====  =======  ============================================  =====  ===================  =========  =================
index  name     meaning                                       unit   at -1                at 0       at +1
=====  =======  ============================================  =====  ===================  =========  =================
0      omega    stroke angular frequency, both wings          rad/s  89.8495              157.08     179.071
1      split_r  split-cycle fraction delta of the right wing  1      0.4                  0.5        0.6
2      split_l  split-cycle fraction delta of the left wing   1      0.4                  0.5        0.6
3      bias     stroke bias beta_phi                          rad    -0.261799 (-15 deg)  0 (0 deg)  0.261799 (15 deg)
=====  =======  ============================================  =====  ===================  =========  =================

The commands reach the wings through the 10 Hz filters inside the cycle. An action
outside [-1, 1], or not finite, is an error (no silent clipping).

Reward per step, every term reported in ``info`` under its name (from the core's
``REWARD_TERMS``)::

    reward = reward_alive + reward_position + reward_velocity + reward_energy

    reward_alive    = w_alive, or 0 on the step that loses control
    reward_position = -w_position (1 - exp(-e / position_scale_m)) - w_precision (1 - exp(-e /
                      precision_scale_m)), e = min(|p - p_ref|, max_error_m)
    reward_velocity = -w_velocity (1 - exp(-|v - v_ref| / velocity_scale_mps))
    reward_energy   = -w_energy (E_step / (P_hover dt) - 1)

The weights and scales are arguments (below). The position term has two kernels: the coarse
one (25 cm) pulls the vehicle back from afar, the fine one (2 cm) makes centimetres count: a
1 cm error costs 0.24 a step, as much as 12 % more power at the default ``w_energy``. The
tracking penalties are bounded (by 1.7 with the defaults), and the energy term counts only
the energy above hover's, so a step under control is worth more than none unless it spends
far more than hover power, and an agent does not gain by ending an episode early.

E_step (``energy_J``) is the energy of the step from the energy model of MODEL.md §4, the
same as the benchmark tables'; P_hover is the hover power of both wings at k_op, so the
energy term is 0 while hovering. The step that ends an episode also
reports ``episode_energy_J``, ``episode_rms_error_m`` and ``episode_steps``.

An episode **terminates** when control is lost: the vehicle tilts past the flight config's
``limits.max_tilt``, leaves its flight box (``limits.error_box_m`` around the reference),
produces a non-finite state, or strays more than ``max_error_m`` from the reference. It
**truncates** at the end of the maneuver (or ``duration_s``), exactly: the stroke cycle
that straddles the end is cut short there. ``info`` holds the fields of ``flapmav_env._core.INFO_FIELDS``.

Keyword arguments (all optional), from the core's field table (``EnvConfig.fields()``),
plus ``params`` (a :class:`flapmav_env.Params`, or a dict of its fields, as a training
config's ``[env.params]`` table gives it) and ``gains`` (a flight config file, dict
or :class:`flapmav_env.config.FlightConfig`). The arguments ``duration``,
``disturbance_force``, ``gust_force`` and ``disturbance_torque`` were renamed when their
names took their units; the old names still work, with a ``DeprecationWarning``:

=====================  =================  ============  ============================================================
argument               default            unit          meaning
=====================  =================  ============  ============================================================
task                   'Hover'            1             The task: which reference the episodes fly. Allowed: one of
                                                        "Hover", "Square", "Line", "Circle", "TakeoffDescent",
                                                        "Forward", "Turn", "RandomWaypoints", "RandomRegimes".
actuation              'impedance'        1             What the action commands: "impedance" (k_rot, psi0,
                                                        beta_phi) or "scfm" (omega, delta, beta_phi). Allowed: one
                                                        of "impedance", "scfm".
cycles_per_step        1                  1             Stroke cycles per step: one action is held this long.
                                                        Allowed: whole numbers in [1, 1000].
duration_s             None               s             Episode length; none: the maneuver's own. Allowed: (0, inf).
w_alive                2.0                1             Reward for each step under control. Allowed: [0, inf).
w_position             1.0                1             Largest penalty of the position error. Allowed: [0, inf).
position_scale_m       0.25               m             Position error at which its penalty reaches 63 % of
                                                        w_position. Allowed: (0, inf).
w_precision            0.5                1             Largest penalty of the fine position kernel, which makes
                                                        centimetres count. Allowed: [0, inf).
precision_scale_m      0.02               m             Position error at which the fine kernel's penalty reaches 63
                                                        % of w_precision. Allowed: (0, inf).
w_velocity             0.2                1             Largest penalty of the velocity error. Allowed: [0, inf).
velocity_scale_mps     1.0                m/s           Velocity error at which its penalty reaches 63 % of
                                                        w_velocity. Allowed: (0, inf).
w_energy               2.0                1             Reward weight of the energy above hover's, per unit of hover
                                                        energy of the step. Allowed: [0, inf).
init_position_m        0.02               m             Initial position offset, uniform in +-this along X and Z.
                                                        Allowed: [0, 1000000000].
init_velocity_mps      0.05               m/s           Initial velocity offset, uniform in +-this along X and Z.
                                                        Allowed: [0, 1000000000].
init_pitch             0.0349066 (2 deg)  rad           Initial pitch offset, uniform in +-this. Allowed: [0,
                                                        0.7853981633974483].
init_lateral           False              1             Whether the initial offsets also act along Y. The baselines
                                                        do not control the lateral axis, so a lateral offset would
                                                        drift uncorrected; off by default so that they are scored on
                                                        what they control. Allowed: one of true, false.
disturbance_force_N    0.0                N             Standard deviation of a steady force on the body, drawn per
                                                        episode and axis. Allowed: [0, inf).
gust_force_N           0.0                N             Standard deviation of a gust force, drawn per step and axis.
                                                        Allowed: [0, inf).
disturbance_torque_Nm  0.0                N*m           Standard deviation of a steady torque, drawn per episode and
                                                        axis. Allowed: [0, inf).
randomize              {}                 1 (relative)  The vehicle's parameters drawn anew at each reset, per sub-
                                                        environment (domain randomisation, [`super::randomize`]):
                                                        {name: spread}, each parameter uniform in (1 - spread, 1 +
                                                        spread) times its value (a spread in [0, 1)), or {name: [lo,
                                                        hi]}, uniform in (lo, hi) times its value (equal ends: a
                                                        fixed model error). None by default. Allowed: one of "rho",
                                                        "wing_span", "s1", "s2", "r_cop_per_span", "z_cop_per_span",
                                                        "j_psi", "b_psi", "k_rot_gain", "j_phi", "b_phi", "c_rot",
                                                        "m_body", "j_roll", "j_pitch", "j_yaw", "b_omega", "b_v",
                                                        "h0", "u0", "a2r6", "stroke_amplitude",
                                                        "impedance_filter_hz".
noise_position_m       0.0                m             Standard deviation of the white noise on the sensed
                                                        position, per step and axis ([`super::sensing`]). Allowed:
                                                        [0, inf).
noise_velocity_mps     0.0                m/s           Standard deviation of the white noise on the sensed mean
                                                        velocity, per step and axis. Allowed: [0, inf).
noise_attitude         0 (0 deg)          rad           Standard deviation of the white noise on the sensed
                                                        attitude: a rotation in body axes, per step and axis.
                                                        Allowed: [0, 0.7853981633974483].
noise_rates            0.0                rad/s         Standard deviation of the white noise on the sensed mean
                                                        body rates, per step and axis. Allowed: [0, inf).
bias_position_m        0.0                m             Standard deviation of the sensed position's bias, drawn per
                                                        episode and axis. Allowed: [0, inf).
bias_velocity_mps      0.0                m/s           Standard deviation of the sensed mean velocity's bias, drawn
                                                        per episode and axis. Allowed: [0, inf).
bias_attitude          0 (0 deg)          rad           Standard deviation of the sensed attitude's bias (a rotation
                                                        in body axes), drawn per episode and axis. Allowed: [0,
                                                        0.7853981633974483].
bias_rates             0.0                rad/s         Standard deviation of the sensed mean body rates' bias,
                                                        drawn per episode and axis. Allowed: [0, inf).
obs_delay_steps        0                  steps         Steps by which the observation lags: each step returns the
                                                        reading of this many steps before (a step is cycles_per_step
                                                        stroke cycles, 40 ms by default). Allowed: whole numbers in
                                                        [0, 1000].
action_delay_steps     0                  steps         Steps by which the actuation lags: each step applies the
                                                        command of this many steps before (hover's until the first
                                                        arrives). Allowed: whole numbers in [0, 1000].
preview_s              [0.2, 0.5, 1.0]    s             Look-ahead times of the reference preview. Allowed: [0,
                                                        inf).
max_error_m            2.0                m             A tracking error beyond this loses control. Allowed: (0,
                                                        inf).
residual               None               1             The baseline controller that the action corrects, or none
                                                        (the action is the command). With a baseline (whose
                                                        actuation must be this environment's), each normalised
                                                        command is the baseline's own action on the step's
                                                        observation, as `baseline_actions` gives it, plus
                                                        `residual_fraction` times the agent's action, held to [-1,
                                                        1]: the zero action flies the baseline. Allowed: one of
                                                        "mim", "scfm".
residual_fraction      0.25               1             How far a residual action moves each normalised command
                                                        (whose range is [-1, 1]) at its +-1: the correction's bound,
                                                        as a fraction of the half-range on either side of hover.
                                                        Allowed: [0, 1].
=====================  =================  ============  ============================================================
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

#: Where each name of this package lives; a name is loaded on first use, so that importing
#: one module of the package (``flapmav_env.envs.registry`` on ``import flapmav_env``)
#: loads no other.
_NAMES = {
    "checks": ("MAX_NUM_ENVS", "MAX_SEED", "autoreset_mode", "autoreset_name", "spaces"),
    "config": ("EnvConfig", "FlightConfig", "Params", "default_env_config", "env_config", "flight_config"),
    "docs": ("action_table", "arguments_table", "docstring_tables", "observation_table"),
    "flapmav": ("RENDER_MODES", "ArrayVectorEnv", "FlapMavEnv", "FlapMavVectorEnv"),
    "registry": (
        "ENV_VERSION",
        "REMOTE_ID",
        "REMOTE_VERSION",
        "TASKS",
        "env_id_of",
        "flown_env_id",
        "register_envs",
        "task_of",
    ),
    "steps": ("EPISODE_FIELDS", "INFO_FIELDS", "INFO_KIND", "STEP_FIELDS", "StepBuffers", "StepInfo", "step_infos"),
}
_MODULE_OF = {name: module for module, names in _NAMES.items() for name in names}

if TYPE_CHECKING:
    from .checks import MAX_NUM_ENVS, MAX_SEED, autoreset_mode, autoreset_name, spaces
    from .config import EnvConfig, FlightConfig, Params, default_env_config, env_config, flight_config
    from .docs import action_table, arguments_table, docstring_tables, observation_table
    from .flapmav import RENDER_MODES, ArrayVectorEnv, FlapMavEnv, FlapMavVectorEnv
    from .registry import ENV_VERSION, REMOTE_ID, REMOTE_VERSION, TASKS, env_id_of, flown_env_id, register_envs, task_of
    from .steps import EPISODE_FIELDS, INFO_FIELDS, INFO_KIND, STEP_FIELDS, StepBuffers, StepInfo, step_infos


def __getattr__(name: str) -> Any:
    if name not in _MODULE_OF:
        raise AttributeError(f"module 'flapmav_env.envs' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_MODULE_OF])


__all__ = sorted(_MODULE_OF)
