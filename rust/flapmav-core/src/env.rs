//! Reinforcement-learning environments: N vehicles in one batch, stepped together.
//!
//! The batch is the one implementation behind both the single Gymnasium environment (N = 1)
//! and the vectorised one, so the two step alike by construction. It is split as an env
//! spec is:
//!
//! - [`config`]: the settings, one field table ([`ENV_FIELDS`]: meaning, unit, default and
//!   range of each, written once), and the task, actuation and autoreset choices (the tasks
//!   are the rows of the task registry, [`crate::task::TASKS`]: a new task is a row there
//!   and nothing here; the baselines that `baseline_actions` flies are the rows of
//!   [`crate::control::CONTROLLERS`], each with its actuation);
//! - [`spaces`]: the observation and action layouts ([`OBS_FIELDS`], [`ActionField`]),
//!   named spans that the observation writer, the baselines' reader and the action scaling
//!   share;
//! - [`reward`]: the reward terms ([`REWARD_TERMS`]: each term's formula and settings, the
//!   one text of the info's docs; [`StepInfo`], [`INFO_FIELDS`]), termination and truncation;
//! - [`randomize`]: the vehicle's parameters drawn per episode and sub-environment;
//! - [`sensing`]: sensor noise and bias, observation delay and actuation latency;
//! - [`batch`]: the slots, their resets and the stepping, over the crate's one parallel
//!   helper ([`crate::parallel`]).
//!
//! One step holds an action for `cycles_per_step` stroke cycles. Actions are normalised to
//! [-1, 1] and mapped onto the control ranges (MODEL.md §2.4, §6); the impedance commands and
//! the bias reach the wings through the vehicle's 10 Hz filters, inside the cycle.
//!
//! Reward per step: the sum of the terms of [`REWARD_TERMS`], each reported in the info under
//! its name. Each row holds its term's formula and the settings it reads, the one text of the
//! info's docs and of Python's tables (`flapmav_env.envs`). E_step is the energy of the step
//! from the energy model of §4 (the benchmark tables' cost) and P_hover the hover power of
//! both wings at k_op, so the energy term is 0 while hovering. The coarse position kernel (25 cm) pulls the vehicle back from afar, the fine one
//! (2 cm) makes a centimetre cost 0.24 a step. The tracking penalties are bounded (by 1.7 with
//! the defaults) and the energy term counts only the energy above hover's, so with the
//! defaults a step under control is worth more than nothing unless it spends 15 % more than
//! hover power ((2 - 1.7) / 2): an agent does not gain by ending an episode early.
//!
//! Episodes terminate when control is lost (tilt, flight box, a non-finite state, or a
//! tracking error over `max_error_m`) and truncate at the end of the maneuver.

pub mod batch;
pub mod config;
pub mod randomize;
pub mod reward;
pub mod sensing;
pub mod spaces;

pub use batch::{BatchEnv, StepOut};
pub use config::{Actuation, Autoreset, EnvConfig, Task, DEPRECATED_NAMES, ENV_FIELDS, ENV_VERSION};
pub use reward::{InfoField, Kind, RewardTerm, StepInfo, INFO_FIELDS, REWARD_TERMS};
pub use spaces::{ActionField, OBS_DIM, OBS_FIELDS};
