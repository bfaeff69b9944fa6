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
use crate::vehicle::{step_each_part, CycleCommand, CyclePart, Disturbance, VehicleState};
use crate::wing::ImpedanceCommand;

use super::config::{Autoreset, EnvConfig};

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

fn normal3(rng: &mut StdRng, std: f64) -> Vector3<f64> {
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
        // Until the first reset: the task's maneuver, or a path drawn from seed 0.
        let maneuver = cfg.task.spec().reference(&mut StdRng::seed_from_u64(0));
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
        let (cfg, start) = (&self.cfg, &self.start);
        let slot = &mut self.slots[i];
        if let Some(seed) = seed {
            slot.rng = StdRng::seed_from_u64(seed);
        }
        reset_slot(cfg, start, slot);
        spaces::observe(cfg, self.k_op, &slot.state, &slot.maneuver, obs);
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
        let mut obs = [0f32; OBS_DIM];
        spaces::observe(&self.cfg, self.k_op, &slot.state, &slot.maneuver, &mut obs);
        let mut total = vec![0f32; a.len()];
        self.action_of(&baseline.command_from(&spaces::control_input(&obs)), &mut total)?;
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
            step_each_part(&self.params, &mut next, &cmds, &dists, &fractions)?;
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
                reset_slot(cfg, &self.start, slot);
                spaces::observe(cfg, self.k_op, &slot.state, &slot.maneuver, obs);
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
            spaces::observe(cfg, self.k_op, &slot.state, &slot.maneuver, obs);
            if *terminated || *truncated {
                info.episode_energy_J = slot.state.energy.total();
                info.episode_rms_error_m = (slot.sum_sq_error / slot.steps as f64).sqrt();
                match self.autoreset {
                    Autoreset::Disabled | Autoreset::NextStep => slot.done = true,
                    Autoreset::SameStep => {
                        final_obs.copy_from_slice(obs);
                        reset_slot(cfg, &self.start, slot);
                        spaces::observe(cfg, self.k_op, &slot.state, &slot.maneuver, obs);
                    }
                }
            }
        }
        Ok(())
    }
}

/// A fresh episode: the periodic hover start with random offsets, a new path for a task that
/// draws one per episode (RandomWaypoints), and new steady disturbances.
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
    if cfg.task.spec().is_random() {
        slot.maneuver = cfg.task.spec().reference(rng);
    }
    slot.steady =
        Disturbance { force: normal3(rng, cfg.disturbance_force_N), torque: normal3(rng, cfg.disturbance_torque_Nm) };
    slot.state = s;
    slot.steps = 0;
    slot.sum_sq_error = 0.0;
    slot.done = false;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `steps` steps of a batch of `n` on `cfg` from seeds 0.., each action chosen by
    /// `act(env, obs)`: the observations and rewards of every step.
    fn fly(
        cfg: EnvConfig,
        n: usize,
        steps: usize,
        act: impl Fn(&BatchEnv, &[f32]) -> Vec<f32>,
    ) -> (Vec<f32>, Vec<f64>) {
        let mut env = BatchEnv::new(Params::default(), FlightConfig::default(), cfg, n, Autoreset::SameStep).unwrap();
        let mut obs = vec![0f32; n * OBS_DIM];
        env.reset(&(0..n as u64).map(Some).collect::<Vec<_>>(), &mut obs).unwrap();
        let (mut reward, mut terminated, mut truncated) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let (mut info, mut final_obs) = (vec![StepInfo::default(); n], vec![0f32; n * OBS_DIM]);
        let (mut all_obs, mut all_rewards) = (Vec::new(), Vec::new());
        for _ in 0..steps {
            let actions = act(&env, &obs);
            let out = StepOut {
                obs: &mut obs,
                reward: &mut reward,
                terminated: &mut terminated,
                truncated: &mut truncated,
                info: &mut info,
                final_obs: &mut final_obs,
            };
            env.step(&actions, out, 0).unwrap();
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
