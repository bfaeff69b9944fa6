//! Reinforcement-learning environments: N vehicles in one batch, stepped together.
//!
//! The batch is the one implementation behind both the single Gymnasium environment (N = 1)
//! and the vectorised one, so the two step alike by construction. Each sub-environment has
//! its own random generator, seeded per reset, so results do not depend on the number of
//! threads or on the other sub-environments.
//!
//! One step holds an action for `cycles_per_step` stroke cycles. Actions are normalised to
//! [-1, 1] and mapped onto the control ranges (MODEL.md §2.4, §6); the impedance commands and
//! the bias reach the wings through the vehicle's 10 Hz filters, inside the cycle.
//!
//! Observation (all f32; world axes unless said; see [`OBS_DIM`]):
//!
//! | index | meaning | unit |
//! |---|---|---|
//! | 0-2 | position error p - p_ref | m |
//! | 3-5 | mean velocity over the last cycle minus v_ref | m/s |
//! | 6-11 | attitude: first two columns of the body-to-world rotation matrix | 1 |
//! | 12-14 | mean body rates over the last cycle | rad/s |
//! | 15-16 | filtered log10(k_rot / k_op), right and left wing | 1 |
//! | 17-18 | filtered psi0, right and left wing | rad |
//! | 19 | filtered stroke bias beta_phi | rad |
//! | 20-28 | reference preview: p_ref(t + tau_j) - p_ref(t) for the three `preview_s` | m |
//!
//! Reward per step, each term reported:
//!
//! `w_alive - w_position (1 - exp(-|p - p_ref| / position_scale_m))
//! - w_velocity (1 - exp(-|v - v_ref| / velocity_scale_mps)) - w_energy E_step / (P_hover dt)`
//!
//! with E_step the energy of the step from the energy model of §4 (the benchmark tables'
//! cost) and P_hover the hover power of both wings at k_op, so the energy term is about
//! w_energy while hovering. The tracking penalties are bounded, and the defaults keep a step
//! under control worth more than nothing (2 - 1 - 0.2 - 0.5 x 1.2 > 0): an agent never gains
//! by ending an episode early.
//!
//! Episodes terminate when control is lost (tilt, flight box, a non-finite state, or a
//! tracking error over `max_error_m`) and truncate at the end of the maneuver.

use std::f64::consts::PI;

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::average::{stroke_average, WingCommand};
use crate::control::{ControlInput, Controller, FlightConfig};
use crate::error::{check_field, Error};
use crate::maneuver::{Maneuver, Reference, Waypoint};
use crate::params::{Params, Range};
use crate::trim::trim;
use crate::vehicle::{step_each, CycleCommand, Disturbance, VehicleState};
use crate::wing::ImpedanceCommand;

/// Length of an observation.
pub const OBS_DIM: usize = 29;

/// What the agent commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Actuation {
    /// [log10 k_rot right, left, psi0 right, left, beta_phi]: the stroke stays nominal.
    Impedance,
    /// [omega, delta right, delta left, beta_phi], k_rot = k_op and psi0 = 0. omega is shared
    /// by both wings so that they stay in phase (the vehicle steps whole common cycles).
    Scfm,
}

impl Actuation {
    /// Length of an action.
    pub fn dim(self) -> usize {
        match self {
            Actuation::Impedance => 5,
            Actuation::Scfm => 4,
        }
    }
}

/// Which reference the episodes fly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Task {
    /// Hover at the origin.
    Hover,
    /// The 1 m square.
    Square,
    /// The line of slope 1.
    Line,
    /// The partial circle.
    Circle,
    /// Takeoff to 10 m and the zigzag descent.
    TakeoffDescent,
    /// Forward flight to 10 m/s.
    Forward,
    /// A new random smooth path every episode.
    RandomWaypoints,
}

impl Task {
    /// Every task, in the order of the environment ids.
    pub const ALL: [Task; 7] = [
        Task::Hover,
        Task::Square,
        Task::Line,
        Task::Circle,
        Task::TakeoffDescent,
        Task::Forward,
        Task::RandomWaypoints,
    ];

    /// The built-in maneuver of a task, if it has one.
    pub fn maneuver_name(self) -> Option<&'static str> {
        Some(match self {
            Task::Hover => "hover",
            Task::Square => "square",
            Task::Line => "line",
            Task::Circle => "circle",
            Task::TakeoffDescent => "takeoff-descent",
            Task::Forward => "forward",
            Task::RandomWaypoints => return None,
        })
    }
}

/// How a vector of environments resets finished episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// Never (a single environment; stepping a finished episode is an error).
    Disabled,
    /// On the step after the one that ended the episode, which then returns the reset
    /// observation with reward 0 and ignores the action (Gymnasium's default).
    NextStep,
    /// On the step that ends the episode: it returns the reset observation, and the final
    /// one separately.
    SameStep,
}

/// The settings of an environment. Every field has a default; see the field docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// The task.
    pub task: Task,
    /// What the action commands.
    pub actuation: Actuation,
    /// Stroke cycles per step (default 1).
    pub cycles_per_step: u32,
    /// Episode length (s); `None`: the maneuver's own.
    pub duration: Option<f64>,
    /// Reward for each step under control (default 2).
    pub w_alive: f64,
    /// Largest penalty of the position error (default 1).
    pub w_position: f64,
    /// Position error at which its penalty reaches 63 % of w_position (m; default 0.25).
    pub position_scale_m: f64,
    /// Largest penalty of the velocity error (default 0.2).
    pub w_velocity: f64,
    /// Velocity error at which its penalty reaches 63 % of w_velocity (m/s; default 1).
    pub velocity_scale_mps: f64,
    /// Reward weight of the energy, per unit of hover energy of the step (default 0.5).
    pub w_energy: f64,
    /// Initial position offset, uniform in +-this along X and Z (m; default 0.02).
    pub init_position_m: f64,
    /// Initial velocity offset, uniform in +-this along X and Z (m/s; default 0.05).
    pub init_velocity_mps: f64,
    /// Initial pitch offset, uniform in +-this (rad; default 2 deg).
    pub init_pitch: f64,
    /// Whether the initial offsets also act along Y (default false). The baselines do not
    /// control the lateral axis, so a lateral offset would drift uncorrected; off by
    /// default so that they are scored on what they control.
    pub init_lateral: bool,
    /// Standard deviation of a steady force on the body, drawn per episode and axis (N; default 0).
    pub disturbance_force: f64,
    /// Standard deviation of a gust force, drawn per step and axis (N; default 0).
    pub gust_force: f64,
    /// Standard deviation of a steady torque, drawn per episode and axis (N*m; default 0).
    pub disturbance_torque: f64,
    /// Look-ahead times of the reference preview (s; default 0.2, 0.5, 1.0).
    pub preview_s: [f64; 3],
    /// A tracking error beyond this loses control (m; default 2).
    pub max_error_m: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            task: Task::Hover,
            actuation: Actuation::Impedance,
            cycles_per_step: 1,
            duration: None,
            w_alive: 2.0,
            w_position: 1.0,
            position_scale_m: 0.25,
            w_velocity: 0.2,
            velocity_scale_mps: 1.0,
            w_energy: 0.5,
            init_position_m: 0.02,
            init_velocity_mps: 0.05,
            init_pitch: 2f64.to_radians(),
            init_lateral: false,
            disturbance_force: 0.0,
            gust_force: 0.0,
            disturbance_torque: 0.0,
            preview_s: [0.2, 0.5, 1.0],
            max_error_m: 2.0,
        }
    }
}

impl EnvConfig {
    /// Checks every setting, naming the one at fault.
    pub fn validate(&self) -> Result<(), Error> {
        check_field("cycles_per_step", f64::from(self.cycles_per_step), Range::AtLeast(1), "1")?;
        if let Some(d) = self.duration {
            check_field("duration", d, Range::Positive, "s")?;
        }
        for (name, v, unit) in [
            ("w_alive", self.w_alive, "1"),
            ("w_position", self.w_position, "1"),
            ("w_velocity", self.w_velocity, "1"),
            ("w_energy", self.w_energy, "1"),
            ("init_position_m", self.init_position_m, "m"),
            ("init_velocity_mps", self.init_velocity_mps, "m/s"),
            ("init_pitch", self.init_pitch, "rad"),
            ("disturbance_force", self.disturbance_force, "N"),
            ("gust_force", self.gust_force, "N"),
            ("disturbance_torque", self.disturbance_torque, "N*m"),
        ] {
            check_field(name, v, Range::NonNegative, unit)?;
        }
        check_field("init_pitch", self.init_pitch, Range::Closed(0.0, PI / 4.0), "rad")?;
        for t in self.preview_s {
            check_field("preview_s", t, Range::NonNegative, "s")?;
        }
        check_field("position_scale_m", self.position_scale_m, Range::Positive, "m")?;
        check_field("velocity_scale_mps", self.velocity_scale_mps, Range::Positive, "m/s")?;
        check_field("max_error_m", self.max_error_m, Range::Positive, "m")
    }
}

/// What one step reports besides observation and reward, per sub-environment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// w_alive, or 0 on the step that loses control.
    pub reward_alive: f64,
    /// -w_position (1 - exp(-|p - p_ref| / position_scale_m)).
    pub reward_position: f64,
    /// -w_velocity (1 - exp(-|v - v_ref| / velocity_scale_mps)).
    pub reward_velocity: f64,
    /// -w_energy E_step / (P_hover dt).
    pub reward_energy: f64,
    /// Energy of the step (J), §4.
    pub energy: f64,
    /// |p - p_ref| at the end of the step (m).
    pub tracking_error: f64,
    /// Flight time at the end of the step (s).
    pub time: f64,
    /// Whether the step lost control.
    pub lost_control: bool,
    /// Energy of the whole episode (J); set on the step that ends it, else 0.
    pub episode_energy: f64,
    /// Steps of the episode so far.
    pub episode_steps: u64,
    /// RMS tracking error of the episode (m); set on the step that ends it, else 0.
    pub episode_rms_error: f64,
}

/// One sub-environment.
#[derive(Clone, Debug)]
struct Slot {
    state: VehicleState,
    maneuver: Maneuver,
    rng: StdRng,
    steady: Disturbance,
    steps: u64,
    sum_sq_error: f64,
    /// The episode ended on the last step (for NEXT_STEP autoreset).
    done: bool,
}

/// N environments stepped together.
#[derive(Clone, Debug)]
pub struct BatchEnv {
    params: Params,
    flight: FlightConfig,
    cfg: EnvConfig,
    autoreset: Autoreset,
    k_op: f64,
    /// Hover power of both wings at k_op, body fixed (W).
    p_hover: f64,
    /// The periodic hover start of every episode, before its random offsets.
    start: VehicleState,
    slots: Vec<Slot>,
}

/// Where one step writes its results: the caller's buffers, one row per sub-environment.
pub struct StepOut<'a> {
    /// Observations, n x OBS_DIM.
    pub obs: &'a mut [f32],
    /// Rewards, n.
    pub reward: &'a mut [f64],
    /// Terminated flags, n.
    pub terminated: &'a mut [bool],
    /// Truncated flags, n.
    pub truncated: &'a mut [bool],
    /// Infos, n.
    pub info: &'a mut [StepInfo],
    /// SAME_STEP only: the final observation of an episode that ended, n x OBS_DIM.
    pub final_obs: &'a mut [f32],
}

/// A standard normal draw (Box-Muller), from `rand`'s uniform generator.
fn normal(rng: &mut StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

fn normal3(rng: &mut StdRng, std: f64) -> Vector3<f64> {
    if std == 0.0 {
        return Vector3::zeros();
    }
    Vector3::new(normal(rng), normal(rng), normal(rng)) * std
}

/// A random smooth path for RandomWaypoints: 3 to 5 waypoints 1 to 2 s apart, within
/// X in [-1, 1] m, Y = 0 and Z in [0, 1.5] m, and home at the end.
fn random_path(rng: &mut StdRng) -> Maneuver {
    let n = rng.gen_range(3..=5);
    let mut t = 0.5;
    let mut points = Vec::with_capacity(n + 1);
    for _ in 0..n {
        t += rng.gen_range(1.0..2.0);
        points.push(Waypoint { t, x: rng.gen_range(-1.0..1.0), y: 0.0, z: rng.gen_range(0.0..1.5) });
    }
    t += rng.gen_range(1.0..2.0);
    points.push(Waypoint { t, x: 0.0, y: 0.0, z: 0.0 });
    Maneuver::from_waypoints("random-waypoints", &points).expect("the random path is well formed")
}

impl BatchEnv {
    /// `n` environments of `cfg` on the vehicle `params`, with the limits and baseline
    /// gains of `flight`. Each sub-environment starts unseeded (from OS entropy) until a
    /// reset gives it a seed.
    pub fn new(
        params: Params,
        flight: FlightConfig,
        cfg: EnvConfig,
        n: usize,
        autoreset: Autoreset,
    ) -> Result<Self, Error> {
        params.validate()?;
        flight.validate()?;
        cfg.validate()?;
        if n == 0 {
            return Err(Error::Invalid("num_envs = 0 must be at least 1".into()));
        }
        let k_op = trim(&params)?.k_op;
        let hover =
            WingCommand { impedance: ImpedanceCommand { krot: k_op, psi0: 0.0 }, stroke: params.nominal_stroke() };
        let p_hover = 2.0 * stroke_average(&params, &hover)?.stroke_power;
        let start = VehicleState::hovering(&params, k_op)?;
        let maneuver = match cfg.task.maneuver_name() {
            Some(name) => Maneuver::builtin(name)?,
            None => random_path(&mut StdRng::seed_from_u64(0)),
        };
        let slot = Slot {
            state: start.clone(),
            maneuver,
            rng: StdRng::seed_from_u64(0),
            steady: Disturbance::default(),
            steps: 0,
            sum_sq_error: 0.0,
            done: true,
        };
        let slots = (0..n).map(|_| Slot { rng: StdRng::from_entropy(), ..slot.clone() }).collect();
        Ok(BatchEnv { params, flight, cfg, autoreset, k_op, p_hover, start, slots })
    }

    /// Number of sub-environments.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the batch is empty (never: `new` refuses n = 0).
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Length of an action.
    pub fn action_dim(&self) -> usize {
        self.cfg.actuation.dim()
    }

    /// The settings.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The vehicle.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The gains and limits.
    pub fn flight(&self) -> &FlightConfig {
        &self.flight
    }

    /// The hover stiffness the actions are scaled around (N*m/rad).
    pub fn k_op(&self) -> f64 {
        self.k_op
    }

    /// Episode length of sub-environment `i` (s).
    pub fn duration(&self, i: usize) -> f64 {
        self.cfg.duration.unwrap_or(self.slots[i].maneuver.duration)
    }

    /// The vehicle state of sub-environment `i`.
    pub fn state(&self, i: usize) -> &VehicleState {
        &self.slots[i].state
    }

    /// Resets sub-environment `i` (with `seed`, if given, reseeding its generator) and
    /// writes its observation into `obs` (OBS_DIM values).
    pub fn reset_one(&mut self, i: usize, seed: Option<u64>, obs: &mut [f32]) {
        let (cfg, start) = (&self.cfg, &self.start);
        let slot = &mut self.slots[i];
        if let Some(seed) = seed {
            slot.rng = StdRng::seed_from_u64(seed);
        }
        reset_slot(cfg, start, slot);
        observe(cfg, self.k_op, slot, obs);
    }

    /// Resets every sub-environment; `seeds[i]` as in [`BatchEnv::reset_one`].
    pub fn reset(&mut self, seeds: &[Option<u64>], obs: &mut [f32]) -> Result<(), Error> {
        if seeds.len() != self.len() || obs.len() != self.len() * OBS_DIM {
            return Err(Error::Invalid(format!(
                "reset needs {} seeds and {} observation values, got {} and {}",
                self.len(),
                self.len() * OBS_DIM,
                seeds.len(),
                obs.len()
            )));
        }
        for (i, (seed, row)) in seeds.iter().zip(obs.chunks_mut(OBS_DIM)).enumerate() {
            self.reset_one(i, *seed, row);
        }
        Ok(())
    }

    /// The cycle command an action means (checked: finite, within [-1, 1]).
    pub fn command_of(&self, action: &[f32]) -> Result<CycleCommand, Error> {
        command_of(&self.params, &self.flight, &self.cfg, self.k_op, action)
    }

    /// The normalised action that gives `cmd` (the inverse of [`BatchEnv::command_of`]).
    pub fn action_of(&self, cmd: &CycleCommand, action: &mut [f32]) {
        action_of(&self.params, &self.flight, &self.cfg, cmd, action)
    }

    /// The actions that `controller` (a baseline) would take on `obs` (n x OBS_DIM).
    pub fn baseline_actions(&self, controller: &dyn Controller, obs: &[f32], actions: &mut [f32]) {
        let dim = self.action_dim();
        for (o, a) in obs.chunks(OBS_DIM).zip(actions.chunks_mut(dim)) {
            let cmd = controller.command_from(&control_input(o));
            self.action_of(&cmd, a);
        }
    }

    /// Steps every sub-environment with its row of `actions` (n x action_dim), over
    /// `threads` threads (0: all cores), writing into `out`.
    pub fn step(&mut self, actions: &[f32], out: StepOut<'_>, threads: usize) -> Result<(), Error> {
        let (n, dim) = (self.len(), self.action_dim());
        if actions.len() != n * dim {
            return Err(Error::Invalid(format!("actions hold {} values, expected {n} x {dim}", actions.len())));
        }
        let sizes = [out.obs.len(), out.final_obs.len()];
        if sizes != [n * OBS_DIM; 2]
            || out.reward.len() != n
            || out.terminated.len() != n
            || out.truncated.len() != n
            || out.info.len() != n
        {
            return Err(Error::Invalid(format!("step output buffers must hold {n} rows")));
        }
        let mut commands = Vec::with_capacity(n);
        for (i, a) in actions.chunks(dim).enumerate() {
            let slot = &self.slots[i];
            if slot.done && self.autoreset == Autoreset::Disabled {
                return Err(Error::Invalid(
                    "step() called on an episode that has ended (or was never reset); call reset() first".into(),
                ));
            }
            commands.push(if slot.done {
                None
            } else {
                Some(self.command_of(a).map_err(|e| match e {
                    Error::OutOfRange { name, value, range, unit } => {
                        Error::OutOfRange { name: format!("action[{i}].{name}"), value, range, unit }
                    }
                    e => e,
                })?)
            });
        }
        let threads = crate::thread_count(threads).clamp(1, n);
        let chunk = n.div_ceil(threads);
        let mut results: Vec<Option<Result<(), Error>>> = vec![None; n.div_ceil(chunk)];
        let mut slots = std::mem::take(&mut self.slots);
        let ctx = StepContext { env: &*self };
        {
            let ctx = &ctx;
            let jobs = slots
                .chunks_mut(chunk)
                .zip(commands.chunks(chunk))
                .zip(out.obs.chunks_mut(chunk * OBS_DIM))
                .zip(out.final_obs.chunks_mut(chunk * OBS_DIM))
                .zip(out.reward.chunks_mut(chunk))
                .zip(out.terminated.chunks_mut(chunk))
                .zip(out.truncated.chunks_mut(chunk))
                .zip(out.info.chunks_mut(chunk))
                .zip(results.iter_mut());
            std::thread::scope(|scope| {
                for ((((((((sl, cm), ob), fo), rw), te), tr), inf), res) in jobs {
                    let mut work = move || {
                        *res = Some(ctx.step_chunk(
                            sl,
                            cm,
                            StepOut { obs: ob, final_obs: fo, reward: rw, terminated: te, truncated: tr, info: inf },
                        ));
                    };
                    if threads == 1 {
                        work();
                    } else {
                        scope.spawn(work);
                    }
                }
            });
        }
        self.slots = slots;
        results.into_iter().flatten().collect::<Result<Vec<()>, Error>>().map(|_| ())
    }
}

/// The read-only part of the batch that every thread shares.
struct StepContext<'a> {
    env: &'a BatchEnv,
}

impl StepContext<'_> {
    /// Steps one thread's share of the batch (`commands[j]` is None for a slot that only
    /// resets, under NEXT_STEP). The vehicles move together, cycle by cycle, through
    /// [`step_each`], which takes neighbours with the same stroke timing in lane groups (a
    /// vehicle's numbers do not depend on its neighbours); then each slot scores its step.
    fn step_chunk(&self, slots: &mut [Slot], commands: &[Option<CycleCommand>], out: StepOut<'_>) -> Result<(), Error> {
        let env = self.env;
        let cfg = &env.cfg;
        let n = slots.len();
        let before: Vec<(f64, f64)> = slots.iter().map(|s| (s.state.time, s.state.energy.total())).collect();
        let mut lost = vec![false; n];
        let (mut active, mut next, mut cmds, mut dists) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..cfg.cycles_per_step {
            active.clear();
            cmds.clear();
            dists.clear();
            for (j, slot) in slots.iter_mut().enumerate() {
                let Some(command) = commands[j].filter(|_| !lost[j]) else { continue };
                let gust = normal3(&mut slot.rng, cfg.gust_force);
                dists.push(Disturbance { force: slot.steady.force + gust, torque: slot.steady.torque });
                cmds.push(command);
                next.push(slot.state.clone());
                active.push(j);
            }
            if active.is_empty() {
                break;
            }
            step_each(&env.params, &mut next, &cmds, &dists)?;
            for (&j, next) in active.iter().zip(next.drain(..)) {
                let slot = &mut slots[j];
                let r = slot.maneuver.reference(next.time);
                let error = (next.position - r.position).norm();
                let limits = &env.flight.limits;
                let out_of_box =
                    (0..3).any(|k| next.position[k] < limits.box_min[k] || next.position[k] > limits.box_max[k]);
                lost[j] = !next.is_finite()
                    || next.tilt() > limits.max_tilt
                    || out_of_box
                    || error.is_nan()
                    || error > cfg.max_error_m;
                // A non-finite state is not kept: the episode ends on the last finite one.
                if next.is_finite() {
                    slot.state = next;
                }
            }
        }
        for (j, slot) in slots.iter_mut().enumerate() {
            let row = j * OBS_DIM..(j + 1) * OBS_DIM;
            let (obs, final_obs) = (&mut out.obs[row.clone()], &mut out.final_obs[row]);
            let (reward, terminated, truncated, info) =
                (&mut out.reward[j], &mut out.terminated[j], &mut out.truncated[j], &mut out.info[j]);
            final_obs.fill(0.0);
            if commands[j].is_none() {
                // NEXT_STEP: this step only resets the episode that ended on the last one.
                reset_slot(cfg, &env.start, slot);
                observe(cfg, env.k_op, slot, obs);
                (*reward, *terminated, *truncated) = (0.0, false, false);
                *info = StepInfo { time: slot.state.time, ..StepInfo::default() };
                continue;
            }
            let lost = lost[j];
            let dt = slot.state.time - before[j].0;
            let r = slot.maneuver.reference(slot.state.time);
            let error = (slot.state.position - r.position).norm().min(cfg.max_error_m);
            let error_rate = (slot.state.mean_velocity - r.velocity).norm().min(100.0);
            let energy = slot.state.energy.total() - before[j].1;
            slot.steps += 1;
            slot.sum_sq_error += error * error;
            *info = StepInfo {
                reward_alive: if lost { 0.0 } else { cfg.w_alive },
                reward_position: -cfg.w_position * -(-error / cfg.position_scale_m).exp_m1(),
                reward_velocity: -cfg.w_velocity * -(-error_rate / cfg.velocity_scale_mps).exp_m1(),
                reward_energy: if dt > 0.0 { -cfg.w_energy * energy / (env.p_hover * dt) } else { 0.0 },
                energy,
                tracking_error: error,
                time: slot.state.time,
                lost_control: lost,
                episode_energy: 0.0,
                episode_steps: slot.steps,
                episode_rms_error: 0.0,
            };
            *reward = info.reward_alive + info.reward_position + info.reward_velocity + info.reward_energy;
            *terminated = lost;
            let duration = cfg.duration.unwrap_or(slot.maneuver.duration);
            let slack = 1e-6 * 2.0 * PI / env.params.stroke_omega;
            *truncated = !lost && slot.state.time >= duration - slack;
            observe(cfg, env.k_op, slot, obs);
            if *terminated || *truncated {
                info.episode_energy = slot.state.energy.total();
                info.episode_rms_error = (slot.sum_sq_error / slot.steps as f64).sqrt();
                match env.autoreset {
                    Autoreset::Disabled | Autoreset::NextStep => slot.done = true,
                    Autoreset::SameStep => {
                        final_obs.copy_from_slice(obs);
                        reset_slot(cfg, &env.start, slot);
                        observe(cfg, env.k_op, slot, obs);
                    }
                }
            }
        }
        Ok(())
    }
}

/// A fresh episode: the periodic hover start with random offsets, a new path for
/// RandomWaypoints, and new steady disturbances.
fn reset_slot(cfg: &EnvConfig, start: &VehicleState, slot: &mut Slot) {
    let rng = &mut slot.rng;
    let mut s = start.clone();
    let axes = if cfg.init_lateral { [1.0, 1.0, 1.0] } else { [1.0, 0.0, 1.0] };
    let mut uniform3 =
        |half: f64| Vector3::from_fn(|k, _| if half > 0.0 { axes[k] * rng.gen_range(-half..=half) } else { 0.0 });
    s.position += uniform3(cfg.init_position_m);
    let dv = uniform3(cfg.init_velocity_mps);
    s.velocity += dv;
    s.mean_velocity += dv;
    let pitch = if cfg.init_pitch > 0.0 { rng.gen_range(-cfg.init_pitch..=cfg.init_pitch) } else { 0.0 };
    s.attitude = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch) * s.attitude;
    if cfg.task == Task::RandomWaypoints {
        slot.maneuver = random_path(rng);
    }
    slot.steady =
        Disturbance { force: normal3(rng, cfg.disturbance_force), torque: normal3(rng, cfg.disturbance_torque) };
    slot.state = s;
    slot.steps = 0;
    slot.sum_sq_error = 0.0;
    slot.done = false;
}

/// Writes the observation of `slot` (see the module docs for the layout).
fn observe(cfg: &EnvConfig, k_op: f64, slot: &Slot, obs: &mut [f32]) {
    let s = &slot.state;
    let r: Reference = slot.maneuver.reference(s.time);
    let rot = s.attitude.to_rotation_matrix();
    let m = rot.matrix();
    let e = s.position - r.position;
    let de = s.mean_velocity - r.velocity;
    let mut v = [0.0f64; OBS_DIM];
    v[0..3].copy_from_slice(e.as_slice());
    v[3..6].copy_from_slice(de.as_slice());
    v[6..9].copy_from_slice(&[m[(0, 0)], m[(1, 0)], m[(2, 0)]]);
    v[9..12].copy_from_slice(&[m[(0, 1)], m[(1, 1)], m[(2, 1)]]);
    v[12..15].copy_from_slice(s.mean_rates.as_slice());
    v[15] = s.wings[0].log10_krot - k_op.log10();
    v[16] = s.wings[1].log10_krot - k_op.log10();
    v[17] = s.wings[0].psi0;
    v[18] = s.wings[1].psi0;
    v[19] = s.bias;
    for (j, tau) in cfg.preview_s.iter().enumerate() {
        let ahead = slot.maneuver.reference(s.time + tau).position - r.position;
        v[20 + 3 * j..23 + 3 * j].copy_from_slice(ahead.as_slice());
    }
    for (o, x) in obs.iter_mut().zip(v) {
        *o = x as f32;
    }
}

/// What a baseline sees, read back from an observation.
fn control_input(o: &[f32]) -> ControlInput {
    let f = |i: usize| f64::from(o[i]);
    let col0 = Vector3::new(f(6), f(7), f(8));
    let col1 = Vector3::new(f(9), f(10), f(11));
    // The third column of the rotation; its x component is sin(pitch) (X-Y'-Z'').
    let col2 = col0.cross(&col1);
    ControlInput {
        error: Vector3::new(f(0), f(1), f(2)),
        error_rate: Vector3::new(f(3), f(4), f(5)),
        pitch: col2.x.clamp(-1.0, 1.0).asin(),
        pitch_rate: f(13),
        dk_filtered: 0.5 * (f(15) + f(16)),
        psi0_filtered: 0.5 * (f(17) + f(18)),
    }
}

/// Maps x in [-1, 1] onto [lo, hi].
fn scale(x: f64, lo: f64, hi: f64) -> f64 {
    lo + 0.5 * (x + 1.0) * (hi - lo)
}

/// Maps y in [lo, hi] onto [-1, 1].
fn unscale(y: f64, lo: f64, hi: f64) -> f64 {
    2.0 * (y - lo) / (hi - lo) - 1.0
}

fn command_of(p: &Params, flight: &FlightConfig, cfg: &EnvConfig, k_op: f64, a: &[f32]) -> Result<CycleCommand, Error> {
    for (j, &x) in a.iter().enumerate() {
        check_field(&format!("{j}"), f64::from(x), Range::Closed(-1.0, 1.0), "1")?;
    }
    let x = |j: usize| f64::from(a[j]);
    let bias_max = flight.pitch.bias_max;
    Ok(match cfg.actuation {
        Actuation::Impedance => {
            let (lo, hi) = (p.krot_min.log10(), p.krot_max.log10());
            let imp = |j: usize| ImpedanceCommand {
                krot: 10f64.powf(scale(x(j), lo, hi)),
                psi0: scale(x(j + 2), -p.psi0_max, p.psi0_max),
            };
            CycleCommand {
                omega: p.stroke_omega,
                split: [0.5; 2],
                impedance: [imp(0), imp(1)],
                bias: scale(x(4), -bias_max, bias_max),
            }
        }
        Actuation::Scfm => {
            let s = &flight.scfm;
            let imp = ImpedanceCommand { krot: k_op, psi0: 0.0 };
            CycleCommand {
                omega: scale(x(0), s.omega_min, s.omega_max),
                split: [scale(x(1), s.split_min, s.split_max), scale(x(2), s.split_min, s.split_max)],
                impedance: [imp; 2],
                bias: scale(x(3), -bias_max, bias_max),
            }
        }
    })
}

fn action_of(p: &Params, flight: &FlightConfig, cfg: &EnvConfig, c: &CycleCommand, a: &mut [f32]) {
    let bias_max = flight.pitch.bias_max;
    let clip = |v: f64| v.clamp(-1.0, 1.0) as f32;
    match cfg.actuation {
        Actuation::Impedance => {
            let (lo, hi) = (p.krot_min.log10(), p.krot_max.log10());
            for w in 0..2 {
                a[w] = clip(unscale(c.impedance[w].krot.log10(), lo, hi));
                a[w + 2] = clip(unscale(c.impedance[w].psi0, -p.psi0_max, p.psi0_max));
            }
            a[4] = clip(unscale(c.bias, -bias_max, bias_max));
        }
        Actuation::Scfm => {
            let s = &flight.scfm;
            a[0] = clip(unscale(c.omega, s.omega_min, s.omega_max));
            a[1] = clip(unscale(c.split[0], s.split_min, s.split_max));
            a[2] = clip(unscale(c.split[1], s.split_min, s.split_max));
            a[3] = clip(unscale(c.bias, -bias_max, bias_max));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::baseline;

    fn env(n: usize, autoreset: Autoreset, cfg: EnvConfig) -> BatchEnv {
        BatchEnv::new(Params::default(), FlightConfig::default(), cfg, n, autoreset).unwrap()
    }

    struct Buffers {
        obs: Vec<f32>,
        final_obs: Vec<f32>,
        reward: Vec<f64>,
        terminated: Vec<bool>,
        truncated: Vec<bool>,
        info: Vec<StepInfo>,
    }

    impl Buffers {
        fn new(n: usize) -> Self {
            Buffers {
                obs: vec![0.0; n * OBS_DIM],
                final_obs: vec![0.0; n * OBS_DIM],
                reward: vec![0.0; n],
                terminated: vec![false; n],
                truncated: vec![false; n],
                info: vec![StepInfo::default(); n],
            }
        }
        fn out(&mut self) -> StepOut<'_> {
            StepOut {
                obs: &mut self.obs,
                reward: &mut self.reward,
                terminated: &mut self.terminated,
                truncated: &mut self.truncated,
                info: &mut self.info,
                final_obs: &mut self.final_obs,
            }
        }
    }

    #[test]
    fn actions_map_onto_the_control_ranges_and_back() {
        let e = env(1, Autoreset::Disabled, EnvConfig::default());
        let c = e.command_of(&[-1.0, 1.0, -1.0, 1.0, 0.0]).unwrap();
        let p = Params::default();
        assert!((c.impedance[0].krot - p.krot_min).abs() < 1e-12 && (c.impedance[1].krot - p.krot_max).abs() < 1e-12);
        assert!((c.impedance[0].psi0 + p.psi0_max).abs() < 1e-12 && c.bias == 0.0);
        let mut a = [0.0f32; 5];
        e.action_of(&c, &mut a);
        assert!(a.iter().zip([-1.0, 1.0, -1.0, 1.0, 0.0]).all(|(x, y)| (x - y).abs() < 1e-6));
        let err = e.command_of(&[0.0, 1.5, 0.0, 0.0, 0.0]).unwrap_err().to_string();
        assert!(err.contains("1 = 1.5") && err.contains("[-1, 1]"), "{err}");
        assert!(e.command_of(&[f32::NAN, 0.0, 0.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn the_mim_baseline_through_the_env_hovers() {
        let mut e = env(2, Autoreset::Disabled, EnvConfig::default());
        let mut b = Buffers::new(2);
        e.reset(&[Some(1), Some(2)], &mut b.obs).unwrap();
        let mim = baseline("mim", &Params::default(), &FlightConfig::default()).unwrap();
        let mut actions = vec![0.0f32; 10];
        let mut total = 0.0;
        for _ in 0..25 {
            e.baseline_actions(mim.as_ref(), &b.obs.clone(), &mut actions);
            e.step(&actions, b.out(), 1).unwrap();
            assert!(!b.terminated[0] && !b.terminated[1]);
            total += b.reward[0];
        }
        assert!(b.info[0].tracking_error < 0.03, "{:?}", b.info[0]);
        // Alive 2, energy about -0.5, tracking a little: about 1.4 a step.
        assert!(total > 30.0, "{total}");
    }

    #[test]
    fn thread_count_does_not_change_results() {
        let cfg = EnvConfig { task: Task::RandomWaypoints, gust_force: 1e-3, ..EnvConfig::default() };
        let run = |threads| {
            let mut e = env(5, Autoreset::SameStep, cfg.clone());
            let mut b = Buffers::new(5);
            e.reset(&(0..5).map(|i| Some(40 + i)).collect::<Vec<_>>(), &mut b.obs).unwrap();
            let actions: Vec<f32> = (0..25).map(|k| ((k as f32) * 0.37).sin() * 0.3).collect();
            for _ in 0..10 {
                e.step(&actions, b.out(), threads).unwrap();
            }
            (b.obs, b.reward)
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn stepping_a_finished_single_env_is_an_error() {
        let mut e = env(1, Autoreset::Disabled, EnvConfig::default());
        let mut b = Buffers::new(1);
        assert!(e.step(&[0.0; 5], b.out(), 1).unwrap_err().to_string().contains("reset"));
    }
}
