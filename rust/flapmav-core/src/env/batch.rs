//! The batch: one slot per sub-environment, reset and stepped together. Each slot has its
//! own random generator, seeded per reset, so that results do not depend on the number of
//! threads or on the other slots.

use std::f64::consts::PI;

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::average::{stroke_average, WingCommand};
use crate::control::{baseline_trimmed, Controller, FlightConfig};
use crate::error::Error;
use crate::fields::Table;
use crate::maneuver::Maneuver;
use crate::parallel::{map_parts, Split};
use crate::params::Params;
use crate::stroke::Stroke;
use crate::trim::trim;
use crate::vehicle::{step_each_model, CycleCommand, CyclePart, Disturbance, VehicleState};
use crate::wing::ImpedanceCommand;

use super::config::{Autoreset, EnvConfig};
use super::sensing::Sensing;

/// A thread steps whole multiples of this many environments: one lane group, so that groups
/// stay whole and a batch of 16 already uses two threads (the pool's threads wait for work,
/// so a part costs a wake-up, not a thread start). The numbers do not depend on how the
/// batch is split (tested).
const ENVS_PER_THREAD: usize = 8;
use super::reward::{self, StepInfo};
use super::spaces::{self, OBS_DIM};

/// The most sub-environments one batch holds (refused beyond, before any allocation). A
/// slot is about 2 kB with its caller's buffers, so this is some 2 GB; RL batches are
/// thousands.
pub const MAX_ENVS: usize = 1 << 20;

/// One sub-environment.
#[derive(Clone, Debug)]
struct Slot {
    state: VehicleState,
    maneuver: Maneuver,
    rng: StdRng,
    /// This episode's draw of the vehicle, or none: the batch's own model.
    model: Option<Params>,
    /// Its sensors' bias and its delayed observations and commands.
    sensing: Sensing,
    /// The observation last returned (which a residual's baseline reads).
    seen: [f32; OBS_DIM],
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
    /// The zero action's command (hover), which a delayed actuation holds at first.
    hover: CycleCommand,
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

impl Split for StepOut<'_> {
    fn rows(&self) -> usize {
        self.reward.len()
    }

    fn split_at(self, row: usize) -> (Self, Self) {
        let (obs, obs1) = self.obs.split_at_mut(row * OBS_DIM);
        let (final_obs, final_obs1) = self.final_obs.split_at_mut(row * OBS_DIM);
        let (reward, reward1) = self.reward.split_at_mut(row);
        let (terminated, terminated1) = self.terminated.split_at_mut(row);
        let (truncated, truncated1) = self.truncated.split_at_mut(row);
        let (info, info1) = self.info.split_at_mut(row);
        (
            StepOut { obs, reward, terminated, truncated, info, final_obs },
            StepOut {
                obs: obs1,
                reward: reward1,
                terminated: terminated1,
                truncated: truncated1,
                info: info1,
                final_obs: final_obs1,
            },
        )
    }
}

/// A standard normal draw (Box-Muller), from `rand`'s uniform generator.
fn normal(rng: &mut StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

pub(super) fn normal3(rng: &mut StdRng, std: f64) -> Vector3<f64> {
    if std == 0.0 {
        return Vector3::zeros();
    }
    Vector3::new(normal(rng), normal(rng), normal(rng)) * std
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
        cfg.randomize.check_ends(&params)?;
        // Checked before anything is allocated: a huge n would abort the process on the
        // allocation of its slots (and of the caller's buffers), not fail.
        if !(1..=MAX_ENVS).contains(&n) {
            return Err(Error::Invalid(format!("num_envs = {n} is outside the allowed range [1, {MAX_ENVS}]")));
        }
        let k_op = trim(&params)?.k_op;
        // Every action's zero (hover) must lie inside its range.
        for field in cfg.actuation.fields() {
            field.range(&params, &flight, k_op)?;
        }
        let hover =
            WingCommand { impedance: ImpedanceCommand { krot: k_op, psi0: 0.0 }, stroke: Stroke::nominal(&params) };
        let p_hover = 2.0 * stroke_average(&params, &hover)?.stroke_power_W;
        let start = VehicleState::hovering(&params, k_op)?;
        let hover = spaces::command_of(&params, &flight, cfg.actuation, k_op, &vec![0.0; cfg.actuation.dim()])?;
        // Until the first reset: the task's maneuver, or a path drawn from seed 0.
        let maneuver = cfg.task.spec().reference(&mut StdRng::seed_from_u64(0));
        let slot = Slot {
            state: start.clone(),
            maneuver,
            rng: StdRng::seed_from_u64(0),
            model: None,
            sensing: Sensing::default(),
            seen: [0.0; OBS_DIM],
            steady: Disturbance::default(),
            steps: 0,
            sum_sq_error: 0.0,
            done: true,
        };
        let slots = (0..n).map(|_| Slot { rng: StdRng::from_entropy(), ..slot.clone() }).collect();
        Ok(BatchEnv { params, flight, cfg, autoreset, k_op, p_hover, start, hover, slots })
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

    /// Checks that `i` names a sub-environment.
    pub fn check_index(&self, i: usize) -> Result<(), Error> {
        if i < self.len() {
            Ok(())
        } else {
            Err(Error::Invalid(format!("i = {i} is outside the allowed range [0, {})", self.len())))
        }
    }

    /// Episode length of sub-environment `i` (s).
    pub fn duration(&self, i: usize) -> Result<f64, Error> {
        self.check_index(i)?;
        Ok(self.cfg.duration_s.unwrap_or(self.slots[i].maneuver.duration))
    }

    /// The model that sub-environment `i` flies in its current episode: a draw of `randomize`,
    /// or the batch's own.
    pub fn model(&self, i: usize) -> Result<&Params, Error> {
        self.check_index(i)?;
        Ok(self.slots[i].model.as_ref().unwrap_or(&self.params))
    }

    /// The vehicle state of sub-environment `i`.
    pub fn state(&self, i: usize) -> Result<&VehicleState, Error> {
        self.check_index(i)?;
        Ok(&self.slots[i].state)
    }

    /// Resets sub-environment `i` (with `seed`, if given, reseeding its generator) and
    /// writes its observation into `obs` (OBS_DIM values).
    pub fn reset_one(&mut self, i: usize, seed: Option<u64>, obs: &mut [f32]) -> Result<(), Error> {
        self.check_index(i)?;
        if obs.len() != OBS_DIM {
            return Err(Error::Invalid(format!("obs must hold {OBS_DIM} values, got {}", obs.len())));
        }
        let slot = &mut self.slots[i];
        if let Some(seed) = seed {
            slot.rng = StdRng::seed_from_u64(seed);
        }
        let (cfg, k_op) = (&self.cfg, self.k_op);
        reset_slot(cfg, &self.params, &self.start, &self.hover, slot);
        observe_slot(cfg, k_op, slot, obs);
        Ok(())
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
            self.reset_one(i, *seed, row)?;
        }
        Ok(())
    }

    /// The cycle command an action means (checked: finite, within [-1, 1]).
    pub fn command_of(&self, action: &[f32]) -> Result<CycleCommand, Error> {
        spaces::command_of(&self.params, &self.flight, self.cfg.actuation, self.k_op, action)
    }

    /// The normalised action that gives `cmd` (the inverse of [`BatchEnv::command_of`]).
    pub fn action_of(&self, cmd: &CycleCommand, action: &mut [f32]) -> Result<(), Error> {
        spaces::action_of(&self.params, &self.flight, self.cfg.actuation, self.k_op, cmd, action)
    }

    /// The baseline controller `name` ("mim" or "scfm") trimmed for this batch's vehicle.
    pub fn baseline(&self, name: &str) -> Result<Box<dyn Controller>, Error> {
        baseline_trimmed(name, &self.params, &self.flight, self.k_op)
    }

    /// The actions that `controller` (a baseline) would take on `obs` (rows of OBS_DIM),
    /// written into `actions` (as many rows of action_dim).
    pub fn baseline_actions(&self, controller: &dyn Controller, obs: &[f32], actions: &mut [f32]) -> Result<(), Error> {
        let dim = self.action_dim();
        if obs.len() % OBS_DIM != 0 || actions.len() != obs.len() / OBS_DIM * dim {
            return Err(Error::Invalid(format!(
                "obs and actions must have matching rows of {OBS_DIM} and {dim} values, got {} and {} values",
                obs.len(),
                actions.len()
            )));
        }
        for (o, a) in obs.chunks(OBS_DIM).zip(actions.chunks_mut(dim)) {
            let cmd = controller.command_from(&spaces::control_input(o));
            self.action_of(&cmd, a)?;
        }
        Ok(())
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
        let residual = self.cfg.residual.as_deref().map(|name| self.baseline(name)).transpose()?;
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
                let command = match &residual {
                    None => self.command_of(a),
                    Some(baseline) => self.residual_command(baseline.as_ref(), slot, a),
                };
                Some(command.map_err(|e| e.within(&format!("action[{i}].")))?)
            });
        }
        let mut slots = std::mem::take(&mut self.slots);
        // A delayed actuation applies the command of action_delay_steps steps before.
        for (slot, command) in slots.iter_mut().zip(&mut commands) {
            if let Some(c) = command {
                *c = slot.sensing.actuate(*c);
            }
        }
        let env = &*self;
        let results =
            map_parts(((&mut slots[..], &commands[..]), out), threads, ENVS_PER_THREAD, |((slots, commands), out)| {
                env.step_part(slots, commands, out)
            });
        self.slots = slots;
        results.into_iter().collect()
    }

    /// The command of a residual action `a` (checked: finite, within [-1, 1]) on `slot`:
    /// the `baseline`'s normalised action on the slot's observation (the one the last step
    /// or reset returned, as [`BatchEnv::baseline_actions`] reads it) plus
    /// `residual_fraction` times `a`, each value held to [-1, 1].
    fn residual_command(&self, baseline: &dyn Controller, slot: &Slot, a: &[f32]) -> Result<CycleCommand, Error> {
        spaces::check_action(a)?;
        let mut total = vec![0f32; a.len()];
        self.action_of(&baseline.command_from(&spaces::control_input(&slot.seen)), &mut total)?;
        let fraction = self.cfg.residual_fraction as f32;
        for (t, &x) in total.iter_mut().zip(a) {
            *t = (*t + fraction * x).clamp(-1.0, 1.0);
        }
        self.command_of(&total)
    }

    /// Steps one thread's part of the batch (`commands[j]` is None for a slot that only
    /// resets, under NEXT_STEP). The vehicles move together, cycle by cycle, through
    /// [`step_each_part`], which takes neighbours in lane groups of eight (a vehicle's numbers
    /// do not depend on its neighbours), the last cycle of an episode cut short on its
    /// duration; then each slot scores its step.
    fn step_part(&self, slots: &mut [Slot], commands: &[Option<CycleCommand>], out: StepOut<'_>) -> Result<(), Error> {
        let cfg = &self.cfg;
        let n = slots.len();
        let before: Vec<(f64, f64)> = slots.iter().map(|s| (s.state.time, s.state.energy.total())).collect();
        let mut lost = vec![false; n];
        let (mut active, mut next, mut cmds, mut dists) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut fractions = Vec::new();
        for _ in 0..cfg.cycles_per_step {
            active.clear();
            cmds.clear();
            dists.clear();
            fractions.clear();
            for (j, slot) in slots.iter_mut().enumerate() {
                let Some(command) = commands[j].filter(|_| !lost[j]) else { continue };
                // An episode ends on its duration: the cycle that straddles it is cut short
                // there, and no cycle starts after it.
                let part =
                    CyclePart::until(&self.params, &command, slot.state.time, reward::end_time(cfg, &slot.maneuver));
                let fraction = match part {
                    CyclePart::Done => continue,
                    CyclePart::Whole => 1.0,
                    CyclePart::Part(fraction) => fraction,
                };
                let gust = normal3(&mut slot.rng, cfg.gust_force_N);
                dists.push(Disturbance { force: slot.steady.force + gust, torque: slot.steady.torque });
                cmds.push(command);
                fractions.push(fraction);
                next.push(slot.state.clone());
                active.push(j);
            }
            if active.is_empty() {
                break;
            }
            let models: Vec<&Params> =
                active.iter().map(|&j| slots[j].model.as_ref().unwrap_or(&self.params)).collect();
            step_each_model(&models, &mut next, &cmds, &dists, &fractions)?;
            // Each vehicle moved takes its new state, and whether it lost control there.
            for (&j, next) in active.iter().zip(next.drain(..)) {
                let slot = &mut slots[j];
                lost[j] = reward::lost_control(cfg, &self.flight.limits, &next, &slot.maneuver);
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
                reset_slot(cfg, &self.params, &self.start, &self.hover, slot);
                observe_slot(cfg, self.k_op, slot, obs);
                (*reward, *terminated, *truncated) = (0.0, false, false);
                *info = StepInfo { time_s: slot.state.time, ..StepInfo::default() };
                continue;
            }
            let lost = lost[j];
            *info = reward::score(cfg, self.p_hover, before[j], &slot.state, &slot.maneuver, lost);
            slot.steps += 1;
            slot.sum_sq_error += info.tracking_error_m * info.tracking_error_m;
            info.episode_steps = slot.steps;
            *reward = info.reward();
            *terminated = lost;
            *truncated = !lost && reward::truncated(cfg, &self.params, &slot.state, &slot.maneuver);
            observe_slot(cfg, self.k_op, slot, obs);
            if *terminated || *truncated {
                info.episode_energy_J = slot.state.energy.total();
                info.episode_rms_error_m = (slot.sum_sq_error / slot.steps as f64).sqrt();
                match self.autoreset {
                    Autoreset::Disabled | Autoreset::NextStep => slot.done = true,
                    Autoreset::SameStep => {
                        final_obs.copy_from_slice(obs);
                        reset_slot(cfg, &self.params, &self.start, &self.hover, slot);
                        observe_slot(cfg, self.k_op, slot, obs);
                    }
                }
            }
        }
        Ok(())
    }
}

/// What sub-environment `slot` returns of its state: the observation of its sensors
/// ([`super::sensing`]), which it also keeps as the one its agent last saw.
fn observe_slot(cfg: &EnvConfig, k_op: f64, slot: &mut Slot, obs: &mut [f32]) {
    let error = slot.sensing.error(cfg, &mut slot.rng);
    spaces::observe(cfg, k_op, &slot.state, &slot.maneuver, error.as_ref(), obs);
    slot.sensing.delay(cfg, obs);
    slot.seen.copy_from_slice(obs);
}

/// A fresh episode: the periodic hover start with random offsets, a new path for a task that
/// draws one per episode (RandomWaypoints), new steady disturbances, then (drawn last, so that
/// the draws before do not depend on them) a new model of the vehicle ([`super::randomize`]) and new
/// sensor biases. `hover` is the command that a delayed actuation holds at first.
fn reset_slot(cfg: &EnvConfig, nominal: &Params, start: &VehicleState, hover: &CycleCommand, slot: &mut Slot) {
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
    if cfg.task.spec().is_random() {
        slot.maneuver = cfg.task.spec().reference(rng);
    }
    slot.steady =
        Disturbance { force: normal3(rng, cfg.disturbance_force_N), torque: normal3(rng, cfg.disturbance_torque_Nm) };
    slot.model = cfg.randomize.draw(nominal, rng);
    slot.sensing.reset(cfg, rng, hover);
    slot.state = s;
    slot.steps = 0;
    slot.sum_sq_error = 0.0;
    slot.done = false;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::randomize::{Spread, Spreads};

    /// `steps` steps of a batch of `n` on `cfg` from seeds 0.., each action chosen by
    /// `act(env, obs)`: the observations and rewards of every step.
    fn fly(
        cfg: EnvConfig,
        n: usize,
        steps: usize,
        act: impl Fn(&BatchEnv, &[f32]) -> Vec<f32>,
    ) -> (Vec<f32>, Vec<f64>) {
        let seeds: Vec<u64> = (0..n as u64).collect();
        fly_on(Params::default(), cfg, &seeds, steps, 0, |env, obs, _| act(env, obs))
    }

    /// [`fly`] on the model `params`, from `seeds`, over `threads` threads; `act(env, obs, step)`.
    fn fly_on(
        params: Params,
        cfg: EnvConfig,
        seeds: &[u64],
        steps: usize,
        threads: usize,
        act: impl Fn(&BatchEnv, &[f32], usize) -> Vec<f32>,
    ) -> (Vec<f32>, Vec<f64>) {
        let n = seeds.len();
        let mut env = BatchEnv::new(params, FlightConfig::default(), cfg, n, Autoreset::SameStep).unwrap();
        let mut obs = vec![0f32; n * OBS_DIM];
        env.reset(&seeds.iter().map(|&s| Some(s)).collect::<Vec<_>>(), &mut obs).unwrap();
        let (mut reward, mut terminated, mut truncated) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let (mut info, mut final_obs) = (vec![StepInfo::default(); n], vec![0f32; n * OBS_DIM]);
        let (mut all_obs, mut all_rewards) = (obs.clone(), Vec::new());
        for step in 0..steps {
            let actions = act(&env, &obs, step);
            let out = StepOut {
                obs: &mut obs,
                reward: &mut reward,
                terminated: &mut terminated,
                truncated: &mut truncated,
                info: &mut info,
                final_obs: &mut final_obs,
            };
            env.step(&actions, out, threads).unwrap();
            all_obs.extend_from_slice(&obs);
            all_rewards.extend_from_slice(&reward);
        }
        (all_obs, all_rewards)
    }

    #[test]
    fn a_residual_environment_flies_its_baseline_at_the_zero_action_and_bounds_the_correction() {
        for (name, actuation) in
            [("mim", crate::control::Actuation::Impedance), ("scfm", crate::control::Actuation::Scfm)]
        {
            let plain = EnvConfig {
                task: crate::task::Task::of("Square"),
                actuation,
                init_lateral: true,
                gust_force_N: 1e-4,
                ..EnvConfig::default()
            };
            let residual = EnvConfig { residual: Some(name.into()), ..plain.clone() };
            let by_baseline = fly(plain.clone(), 9, 40, |env, obs| {
                let mut a = vec![0f32; obs.len() / OBS_DIM * env.action_dim()];
                env.baseline_actions(env.baseline(name).unwrap().as_ref(), obs, &mut a).unwrap();
                a
            });
            let dim = actuation.dim();
            let at_zero = fly(residual.clone(), 9, 40, |_, obs| vec![0f32; obs.len() / OBS_DIM * dim]);
            assert_eq!(at_zero, by_baseline, "{name}: the zero residual is the baseline, bit for bit");
            // A full correction moves each command by residual_fraction at most (held to [-1, 1]).
            let fraction = residual.residual_fraction as f32;
            let (mut env, mut obs) = (
                BatchEnv::new(Params::default(), FlightConfig::default(), residual.clone(), 1, Autoreset::SameStep)
                    .unwrap(),
                vec![0f32; OBS_DIM],
            );
            env.reset(&[Some(4)], &mut obs).unwrap();
            let mut base = vec![0f32; dim];
            env.baseline_actions(env.baseline(name).unwrap().as_ref(), &obs, &mut base).unwrap();
            for sign in [-1.0f32, 1.0] {
                let cmd = env.residual_command(env.baseline(name).unwrap().as_ref(), &env.slots[0], &vec![sign; dim]);
                let mut applied = vec![0f32; dim];
                env.action_of(&cmd.unwrap(), &mut applied).unwrap();
                for (b, x) in base.iter().zip(&applied) {
                    let want = (b + sign * fraction).clamp(-1.0, 1.0);
                    assert!((x - want).abs() < 1e-5, "{name}: {b} + {sign} x {fraction} gave {x}");
                }
            }
            let e = env.residual_command(env.baseline(name).unwrap().as_ref(), &env.slots[0], &vec![1.5; dim]);
            assert!(e.unwrap_err().to_string().starts_with("0 = 1.5"), "{name}");
        }
    }

    /// MIM's actions on the observations.
    fn mim(env: &BatchEnv, obs: &[f32], _: usize) -> Vec<f32> {
        let mut a = vec![0f32; obs.len() / OBS_DIM * env.action_dim()];
        env.baseline_actions(env.baseline("mim").unwrap().as_ref(), obs, &mut a).unwrap();
        a
    }

    /// A fixed open-loop sequence of impedance actions, the same for every vehicle.
    fn wobble(env: &BatchEnv, obs: &[f32], step: usize) -> Vec<f32> {
        let x = (0.3 * step as f32).sin() * 0.5;
        let one: Vec<f32> = (0..env.action_dim()).map(|k| x * (1.0 - 0.3 * k as f32)).collect();
        one.repeat(obs.len() / OBS_DIM)
    }

    fn randomized() -> EnvConfig {
        let spreads = [("m_body", 0.2), ("k_rot_gain", 0.2), ("b_psi", 0.5), ("stroke_amplitude", 0.05)];
        EnvConfig {
            task: crate::task::Task::of("Square"),
            randomize: Spreads(spreads.iter().map(|&(k, v)| (k.to_owned(), Spread::Relative(v))).collect()),
            ..EnvConfig::default()
        }
    }

    #[test]
    fn randomised_vehicles_are_drawn_per_vehicle_seeded_and_thread_invariant() {
        let seeds: Vec<u64> = (0..19).map(|i| 100 + 7 * i).collect();
        let one = fly_on(Params::default(), randomized(), &seeds, 30, 1, mim);
        assert_eq!(fly_on(Params::default(), randomized(), &seeds, 30, 2, mim), one, "any thread count");
        // A vehicle alone flies as it does among others (its model is its own seed's draw).
        let alone = fly_on(Params::default(), randomized(), &seeds[5..6], 30, 1, mim);
        let row = |(o, r): &(Vec<f32>, Vec<f64>), i: usize, n: usize| {
            (
                o.chunks(OBS_DIM).skip(i).step_by(n).flatten().copied().collect::<Vec<_>>(),
                r.iter().skip(i).step_by(n).copied().collect::<Vec<_>>(),
            )
        };
        assert_eq!(row(&one, 5, seeds.len()), row(&alone, 0, 1));
        // The draws differ from vehicle to vehicle and stay within their spreads.
        let mut env =
            BatchEnv::new(Params::default(), FlightConfig::default(), randomized(), 19, Autoreset::SameStep).unwrap();
        env.reset(&seeds.iter().map(|&s| Some(s)).collect::<Vec<_>>(), &mut vec![0f32; 19 * OBS_DIM]).unwrap();
        let nominal = Params::default();
        let masses: Vec<f64> = (0..19).map(|i| env.model(i).unwrap().m_body / nominal.m_body).collect();
        assert!(masses.iter().all(|m| (0.8..=1.2).contains(m)), "{masses:?}");
        assert!(masses.windows(2).all(|w| w[0] != w[1]), "{masses:?}");
    }

    #[test]
    fn with_every_spread_zero_and_the_sensors_exact_the_environment_is_nominal_bit_for_bit() {
        let zero = EnvConfig {
            randomize: Spreads(
                [("m_body", 0.0), ("k_rot_gain", 0.0)]
                    .iter()
                    .map(|&(k, v)| (k.to_owned(), Spread::Relative(v)))
                    .collect(),
            ),
            ..EnvConfig::default()
        };
        let cfg = EnvConfig { task: crate::task::Task::of("Square"), gust_force_N: 1e-4, ..EnvConfig::default() };
        let seeds: Vec<u64> = (0..9).collect();
        let nominal = fly_on(Params::default(), cfg.clone(), &seeds, 30, 0, mim);
        assert_eq!(
            fly_on(Params::default(), EnvConfig { task: cfg.task, gust_force_N: 1e-4, ..zero }, &seeds, 30, 0, mim),
            nominal
        );
    }

    #[test]
    fn a_delayed_observation_is_the_one_of_k_steps_before() {
        let cfg = EnvConfig { task: crate::task::Task::of("Square"), ..EnvConfig::default() };
        let seeds = [11u64, 12, 13];
        let (plain, _) = fly_on(Params::default(), cfg.clone(), &seeds, 20, 0, wobble);
        let (late, _) = fly_on(Params::default(), EnvConfig { obs_delay_steps: 2, ..cfg }, &seeds, 20, 0, wobble);
        let row = 3 * OBS_DIM; // the batch's observations of one step
        for t in 0..=20 {
            let seen = &late[t * row..(t + 1) * row];
            let then = t.saturating_sub(2);
            assert_eq!(seen, &plain[then * row..(then + 1) * row], "step {t}");
        }
    }

    #[test]
    fn a_delayed_actuation_applies_the_command_of_k_steps_before() {
        let cfg = EnvConfig { task: crate::task::Task::of("Square"), ..EnvConfig::default() };
        let seeds = [21u64, 22, 23];
        let late = fly_on(Params::default(), EnvConfig { action_delay_steps: 1, ..cfg.clone() }, &seeds, 20, 0, wobble);
        // The same flight: hover's (the zero action) first, then each action a step late.
        let shifted = fly_on(Params::default(), cfg, &seeds, 20, 0, |env, obs, step| {
            if step == 0 {
                vec![0.0; obs.len() / OBS_DIM * env.action_dim()]
            } else {
                wobble(env, obs, step - 1)
            }
        });
        assert_eq!(late, shifted);
    }

    #[test]
    fn sensor_noise_changes_what_the_agent_sees_and_not_what_the_vehicle_does() {
        let cfg = EnvConfig { task: crate::task::Task::of("Square"), ..EnvConfig::default() };
        let seeds: Vec<u64> = (0..8).collect();
        let (clean, r_clean) = fly_on(Params::default(), cfg.clone(), &seeds, 40, 0, wobble);
        let noisy = EnvConfig { noise_position_m: 0.01, bias_attitude: 0.02, noise_rates: 0.1, ..cfg };
        let (seen, r_seen) = fly_on(Params::default(), noisy, &seeds, 40, 0, wobble);
        assert_eq!(r_seen, r_clean, "the rewards read the true state");
        let p = spaces::obs::POSITION_ERROR.indices();
        let diffs: Vec<f64> = seen
            .chunks(OBS_DIM)
            .zip(clean.chunks(OBS_DIM))
            .flat_map(|(a, b)| (p.clone()).map(move |k| f64::from(a[k] - b[k])))
            .collect();
        let std = (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt();
        assert!((std / 0.01 - 1.0).abs() < 0.1, "position noise std {std}");
        let (b, v) = (spaces::obs::BIAS.start, spaces::obs::REF_VELOCITY.indices());
        for (a, c) in seen.chunks(OBS_DIM).zip(clean.chunks(OBS_DIM)) {
            assert_eq!((a[b], &a[v.clone()]), (c[b], &c[v.clone()]), "the controller's own numbers are read exactly");
        }
    }

    #[test]
    fn bad_randomisation_is_named() {
        let cfg = |pairs: &[(&str, f64)]| EnvConfig {
            randomize: Spreads(pairs.iter().map(|&(k, v)| (k.to_owned(), Spread::Relative(v))).collect()),
            ..EnvConfig::default()
        };
        let new = |c: EnvConfig| {
            BatchEnv::new(Params::default(), FlightConfig::default(), c, 1, Autoreset::Disabled)
                .unwrap_err()
                .to_string()
        };
        assert!(
            new(cfg(&[("m_body", -0.1)])).starts_with("randomize.m_body = -0.1 is outside the allowed range [0, 1)")
        );
        assert!(new(cfg(&[("krot_min", 0.1)])).starts_with("randomize names \"krot_min\", which is not one of"));
        assert!(new(cfg(&[("stroke_amplitude", 0.8)]))
            .starts_with("randomize.stroke_amplitude = 0.8 reaches stroke_amplitude = "));
        let e = EnvConfig::default()
            .with_overrides([("randomize".to_owned(), crate::Setting::Json(serde_json::json!({"m_body": "x"})))]);
        assert!(e.unwrap_err().to_string().starts_with("randomize"), "a bad value names the setting");
        let e = EnvConfig { obs_delay_steps: 5000, ..EnvConfig::default() }.validate().unwrap_err().to_string();
        assert!(e.starts_with("obs_delay_steps = 5000"), "{e}");
    }

    #[test]
    fn a_huge_batch_is_refused_before_it_is_allocated() {
        // It aborted the process (from Python: num_envs = 10**12) allocating its slots.
        for n in [0, MAX_ENVS + 1, 1_000_000_000_000, usize::MAX] {
            let r =
                BatchEnv::new(Params::default(), FlightConfig::default(), EnvConfig::default(), n, Autoreset::Disabled);
            let e = r.unwrap_err().to_string();
            assert_eq!(e, format!("num_envs = {n} is outside the allowed range [1, {MAX_ENVS}]"));
        }
    }
}
