//! What a sub-environment's agent senses and when its commands act: sensor noise and bias,
//! observation delay and actuation latency, all off by default (the settings `noise_*`,
//! `bias_*`, `obs_delay_steps` and `action_delay_steps`).
//!
//! The sensed quantities are the vehicle's own: its position, its mean velocity, its attitude
//! and its mean body rates. The reference, its preview and the actuators' filtered states are
//! the controller's own numbers and are read exactly. Noise is white, drawn per step and
//! axis; a bias is drawn per episode and axis and held. The attitude's error is a small
//! rotation in body axes (a rotation vector with those standard deviations). The info's
//! tracking error and every reward term read the true state.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;

use super::batch::normal3;
use super::config::EnvConfig;
use super::spaces::OBS_DIM;
use crate::vehicle::CycleCommand;

/// An error of the sensed state: added to the position (m), the mean velocity (m/s) and the
/// mean rates (rad/s); the attitude is turned by the rotation vector `attitude` (rad, body axes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorError {
    /// Of the position (m, world axes).
    pub position: Vector3<f64>,
    /// Of the mean velocity (m/s, world axes).
    pub velocity: Vector3<f64>,
    /// Of the attitude: a rotation vector (rad, body axes).
    pub attitude: Vector3<f64>,
    /// Of the mean body rates (rad/s, body axes).
    pub rates: Vector3<f64>,
}

impl SensorError {
    /// Draws each part with the standard deviations `[position, velocity, attitude, rates]`
    /// (a part of deviation 0 draws nothing).
    fn draw(rng: &mut StdRng, std: [f64; 4]) -> Self {
        SensorError {
            position: normal3(rng, std[0]),
            velocity: normal3(rng, std[1]),
            attitude: normal3(rng, std[2]),
            rates: normal3(rng, std[3]),
        }
    }

    /// The sum of two errors.
    fn plus(&self, o: &SensorError) -> Self {
        SensorError {
            position: self.position + o.position,
            velocity: self.velocity + o.velocity,
            attitude: self.attitude + o.attitude,
            rates: self.rates + o.rates,
        }
    }

    /// `attitude` as the sensor reads it.
    pub fn turn(&self, attitude: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        attitude * UnitQuaternion::from_scaled_axis(self.attitude)
    }
}

fn noise_std(cfg: &EnvConfig) -> [f64; 4] {
    [cfg.noise_position_m, cfg.noise_velocity_mps, cfg.noise_attitude, cfg.noise_rates]
}

fn bias_std(cfg: &EnvConfig) -> [f64; 4] {
    [cfg.bias_position_m, cfg.bias_velocity_mps, cfg.bias_attitude, cfg.bias_rates]
}

/// One sub-environment's sensors and actuators, between episodes and steps: its bias, its
/// delayed observations and its commands in flight.
#[derive(Clone, Debug, Default)]
pub struct Sensing {
    bias: SensorError,
    /// The observations of the last `obs_delay_steps` + 1 steps, oldest first.
    seen: VecDeque<[f32; OBS_DIM]>,
    /// The commands of the last `action_delay_steps` steps, oldest first, not yet applied.
    pending: VecDeque<CycleCommand>,
}

impl Sensing {
    /// A new episode: a new bias (drawn after everything else that a reset draws), no
    /// readings yet (the episode's first fills the queue, [`Sensing::delay`]), and the
    /// commands in flight all `hover` (the vehicle holds the hover command until its agent's
    /// first command arrives).
    pub fn reset(&mut self, cfg: &EnvConfig, rng: &mut StdRng, hover: &CycleCommand) {
        self.bias = SensorError::draw(rng, bias_std(cfg));
        self.seen.clear();
        self.pending.clear();
        self.pending.extend(std::iter::repeat(*hover).take(cfg.action_delay_steps as usize));
    }

    /// The error of this step's reading: the bias and a fresh draw of the noise; none when
    /// the sensors are exact.
    pub fn error(&self, cfg: &EnvConfig, rng: &mut StdRng) -> Option<SensorError> {
        let noise = noise_std(cfg);
        if noise.iter().chain(&bias_std(cfg)).all(|&s| s == 0.0) {
            return None;
        }
        Some(self.bias.plus(&SensorError::draw(rng, noise)))
    }

    /// Takes this step's reading `obs` and replaces it with what the agent sees: the reading
    /// of `obs_delay_steps` steps before (the first reading of the episode until there is one).
    pub fn delay(&mut self, cfg: &EnvConfig, obs: &mut [f32]) {
        let k = cfg.obs_delay_steps as usize;
        if k == 0 {
            return;
        }
        let reading: [f32; OBS_DIM] = obs.try_into().expect("one observation");
        if self.seen.is_empty() {
            self.seen.extend(std::iter::repeat(reading).take(k));
        }
        self.seen.push_back(reading);
        obs.copy_from_slice(&self.seen.pop_front().expect("k + 1 readings"));
    }

    /// The command that acts on this step when the agent commands `cmd`: the one of
    /// `action_delay_steps` steps before.
    pub fn actuate(&mut self, cmd: CycleCommand) -> CycleCommand {
        if self.pending.is_empty() {
            return cmd;
        }
        self.pending.push_back(cmd);
        self.pending.pop_front().expect("k + 1 commands")
    }
}
