//! One wing's response to impedance commands that change in time (thesis §5.3): the body
//! held fixed, the stroke prescribed, the commands δK = log10(k_rot / k0) and ψ0 moved
//! about an operating point (k0, ψ0,0) by sums of sines, through the impedance filter of
//! MODEL.md §2.4 or around it. The result is one record per stroke cycle: the forces and
//! powers averaged over the cycle (as [`crate::average`] takes them, §2.5) and the commands
//! averaged over the same cycle, the sequences that system identification and the
//! decoupling study read.
//!
//! - With the filter, the joint's log10(k_rot) and ψ0 follow the command through the
//!   first-order low-pass of cut-off `impedance_filter_hz` (§2.4), as in flight.
//! - Without it, they are the command itself: their rates are the command's own
//!   derivatives, integrated from the command's value at t = 0, so the joint tracks the
//!   command to the integrator's accuracy. (An idealisation for comparison: the impedance
//!   power then follows the command's rates.)
//!
//! The wing starts settled on the operating point and flies `settle_cycles` cycles with
//! the excitation on before the first recorded one, so that the pitch transient from rest
//! (time constant 2 J_ψ / b_ψ, §2.5) has died out.

use crate::aero;
use crate::error::{check_field, Error, Range};
use crate::fields::{Column, Record, Table};
use crate::integrate::rk4_step_abs;
use crate::params::Params;
use crate::stroke::{CycleGrid, Stroke};
use crate::wing::{wing_rates, FilterTarget, ImpedanceCommand, WingState};

use std::f64::consts::{LN_10, PI};

/// One sine of an excitation: amplitude · sin(2π f t + phase).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sine {
    /// Amplitude, in the channel's unit (1 for δK, rad for ψ0).
    pub amplitude: f64,
    /// Frequency f (Hz).
    pub frequency_hz: f64,
    /// Phase at t = 0 (rad).
    pub phase: f64,
}

/// What moves the two impedance commands about the operating point: a sum of sines each.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Excitation {
    /// δK(t) = log10(k_rot / k0), a sum of sines (1).
    pub delta_k: Vec<Sine>,
    /// ψ0(t) − ψ0,0, a sum of sines (rad).
    pub psi0: Vec<Sine>,
}

fn value(sines: &[Sine], t: f64) -> f64 {
    sines.iter().map(|s| s.amplitude * (2.0 * PI * s.frequency_hz * t + s.phase).sin()).sum()
}

fn rate(sines: &[Sine], t: f64) -> f64 {
    sines
        .iter()
        .map(|s| s.amplitude * 2.0 * PI * s.frequency_hz * (2.0 * PI * s.frequency_hz * t + s.phase).cos())
        .sum()
}

/// The experiment: the operating point, the stroke, how many cycles, and the filter.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResponseSetup {
    /// The operating point's command (k0 and ψ0,0), about which the excitation moves.
    pub operating: ImpedanceCommand,
    /// The stroke, held over every cycle.
    pub stroke: Stroke,
    /// Recorded cycles.
    pub cycles: u32,
    /// Cycles flown with the excitation on before the first recorded one.
    pub settle_cycles: u32,
    /// Whether the commands reach the joint through the impedance filter (§2.4).
    pub filter: bool,
}

/// The most cycles one response records (about 70 minutes of flapping at 25 Hz).
pub const MAX_CYCLES: u32 = 100_000;

/// The cycles flown before the first recorded one when a caller names none: ten time
/// constants of the pitch transient (2 J_ψ / b_ψ ≈ 6 ms, §2.5) and more than four of the
/// 10 Hz filter's (16 ms) at 25 Hz.
pub const SETTLE_CYCLES: u32 = 10;

/// One stroke cycle of a response: its forces and powers, and its commands, each averaged
/// over the cycle.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CycleResponse {
    /// The time at the start of the cycle (s), from the start of the excitation.
    pub time_s: f64,
    /// Mean commanded δK over the cycle (1).
    pub delta_k: f64,
    /// Mean commanded ψ0 − ψ0,0 over the cycle (rad).
    pub psi0: f64,
    /// Mean lift F_Z (N).
    pub lift_N: f64,
    /// Mean forward thrust F_X (N).
    pub thrust_N: f64,
    /// Mean outward force F_Y (N).
    pub lateral_N: f64,
    /// Mean stroke power P_φ (W), §4.
    pub stroke_power_W: f64,
    /// Mean impedance-actuator power |P_IM| (W), §4.
    pub impedance_power_W: f64,
}

impl Record for CycleResponse {
    const COLUMNS: &'static [Column<Self>] = &[
        Column::new("time_s", "s", "time at the start of the cycle", |c| c.time_s),
        Column::new("delta_k", "1", "mean commanded log10(k_rot / k0) over the cycle", |c| c.delta_k),
        Column::new("psi0", "rad", "mean commanded psi0 - psi0_0 over the cycle", |c| c.psi0),
        Column::new("lift_N", "N", "mean lift, along body z", |c| c.lift_N),
        Column::new("thrust_N", "N", "mean forward thrust, along body x", |c| c.thrust_N),
        Column::new("lateral_N", "N", "mean outward force", |c| c.lateral_N),
        Column::new("stroke_power_W", "W", "mean stroke power", |c| c.stroke_power_W),
        Column::new("impedance_power_W", "W", "mean impedance-actuator power", |c| c.impedance_power_W),
    ];
}

impl ResponseSetup {
    /// Checks the setup and the excitation; names the offending field.
    pub fn validate(&self, excitation: &Excitation) -> Result<(), Error> {
        check_field("krot", self.operating.krot, Range::Positive, "N*m/rad")?;
        check_field("psi0", self.operating.psi0, Range::Open(-PI / 2.0, PI / 2.0), "rad")?;
        self.stroke.validate()?;
        if !(1..=MAX_CYCLES).contains(&self.cycles) {
            return Err(Error::Invalid(format!(
                "cycles = {} is outside the allowed range [1, {MAX_CYCLES}]",
                self.cycles
            )));
        }
        if self.settle_cycles > MAX_CYCLES {
            return Err(Error::Invalid(format!(
                "settle_cycles = {} is outside the allowed range [0, {MAX_CYCLES}]",
                self.settle_cycles
            )));
        }
        for (channel, sines) in [("delta_k", &excitation.delta_k), ("psi0", &excitation.psi0)] {
            for s in sines.iter() {
                let unit = if channel == "psi0" { "rad" } else { "1" };
                check_field(&format!("{channel} amplitude"), s.amplitude, Range::Open(-f64::MAX, f64::MAX), unit)?;
                check_field(&format!("{channel} frequency_hz"), s.frequency_hz, Range::NonNegative, "Hz")?;
                check_field(&format!("{channel} phase"), s.phase, Range::Open(-f64::MAX, f64::MAX), "rad")?;
            }
            let peak: f64 = sines.iter().map(|s| s.amplitude.abs()).sum();
            let limit = if channel == "psi0" { PI / 2.0 - self.operating.psi0.abs() } else { 3.0 };
            if peak >= limit {
                return Err(Error::Invalid(format!(
                    "{channel}: the sines' amplitudes add up to {peak}, which reaches the allowed bound {limit}"
                )));
            }
        }
        Ok(())
    }
}

// Layout of the RK4 state: the stroke average's (the wing joint, the forces and powers),
// then the two commands' integrals.
use crate::average::{DPSI, LATERAL, LIFT, LOGK, PSI, PSI0, P_IMP, P_STROKE, THRUST};
const CMD_K: usize = P_IMP + 1;
const CMD_PSI0: usize = P_IMP + 2;
const N: usize = P_IMP + 3;

/// The wing's response to `excitation` (see the module docs): one record per recorded
/// cycle. Validates `p`, `setup` and `excitation`; a diverged integration is an error.
pub fn cycle_response(p: &Params, setup: &ResponseSetup, excitation: &Excitation) -> Result<Vec<CycleResponse>, Error> {
    integrate(p, setup, excitation, |_, _, _, _| {})
}

/// Lift and thrust averaged over a sliding window of one stroke cycle, at the end of every
/// substep of the recorded cycles: the other reading of "stroke-averaged" (the thesis does
/// not say which it took), which a sinusoidal command faster than half the stroke frequency
/// does not alias into, where the once-a-cycle averages of [`cycle_response`] would.
#[allow(non_snake_case)]
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MovingResponse {
    /// The end of each window (s).
    pub time_s: Vec<f64>,
    /// Mean lift over the window ending there (N).
    pub lift_N: Vec<f64>,
    /// Mean forward thrust over the window (N).
    pub thrust_N: Vec<f64>,
}

/// The sliding one-cycle averages of lift and thrust over the recorded cycles (see
/// [`MovingResponse`]); validates as [`cycle_response`] does.
pub fn moving_response(p: &Params, setup: &ResponseSetup, excitation: &Excitation) -> Result<MovingResponse, Error> {
    if setup.settle_cycles == 0 {
        return Err(Error::Invalid(
            "settle_cycles = 0: a sliding average needs at least one cycle before its first window".into(),
        ));
    }
    let window = p.substeps_per_cycle as usize;
    let period = setup.stroke.period();
    let mut ring = vec![(0.0, 0.0); window];
    let (mut sum_lift, mut sum_thrust, mut at) = (0.0, 0.0, 0usize);
    let mut out = MovingResponse::default();
    integrate(p, setup, excitation, |recording, t_end, d_lift, d_thrust| {
        // One substep in, the one a cycle ago out: the window always spans one period.
        let (old_lift, old_thrust) = ring[at];
        ring[at] = (d_lift, d_thrust);
        at = (at + 1) % window;
        sum_lift += d_lift - old_lift;
        sum_thrust += d_thrust - old_thrust;
        if recording {
            out.time_s.push(t_end);
            out.lift_N.push(sum_lift / period);
            out.thrust_N.push(sum_thrust / period);
        }
    })?;
    Ok(out)
}

/// Integrates the experiment; `substep(recording, t_end, lift, thrust)` sees each
/// substep's lift and thrust impulses (N*s), `recording` once the settling cycles are over.
fn integrate(
    p: &Params,
    setup: &ResponseSetup,
    excitation: &Excitation,
    mut substep: impl FnMut(bool, f64, f64, f64),
) -> Result<Vec<CycleResponse>, Error> {
    p.validate()?;
    setup.validate(excitation)?;
    let grid = CycleGrid::new(&setup.stroke, p.substeps_per_cycle);
    let k0 = setup.operating.krot.log10();
    let psi00 = setup.operating.psi0;
    let w0 = WingState::settled(&setup.operating);
    let mut y = [0.0; N];
    (y[PSI], y[DPSI], y[LOGK], y[PSI0]) = (w0.psi, w0.dpsi, w0.log10_krot, w0.psi0);
    if !setup.filter {
        // Bypassed: the joint is the command, from the start.
        y[LOGK] = k0 + value(&excitation.delta_k, 0.0);
        y[PSI0] = psi00 + value(&excitation.psi0, 0.0);
    }
    let period = setup.stroke.period();
    let mut out = Vec::with_capacity(setup.cycles as usize);
    let mut t_cycle = 0.0;
    for cycle in 0..setup.settle_cycles + setup.cycles {
        y[LIFT..].fill(0.0);
        let mut t_half = t_cycle;
        for (half, steps, h) in grid.halves() {
            let s = half.sign();
            for j in 0..steps {
                let before = (y[LIFT], y[THRUST]);
                rk4_step_abs(&mut y, f64::from(j) * h, h, &[P_STROKE], |tau, y| {
                    let t = t_half + tau;
                    let kin = setup.stroke.kinematics(half, tau);
                    let w = WingState { psi: y[PSI], dpsi: y[DPSI], log10_krot: y[LOGK], psi0: y[PSI0] };
                    let target = FilterTarget {
                        log10_krot: k0 + value(&excitation.delta_k, t),
                        psi0: psi00 + value(&excitation.psi0, t),
                    };
                    let force = aero::hover_force(p, w.psi, w.dpsi, kin.dphi, s);
                    let mut r = wing_rates(p, &kin, &w, &target, &force);
                    if !setup.filter {
                        // §2.4 without the filter: the joint follows the command's own rates.
                        r.d.log10_krot = rate(&excitation.delta_k, t);
                        r.d.psi0 = rate(&excitation.psi0, t);
                        let krot = w.stiffness(p);
                        r.impedance_power = crate::energy::impedance_power(
                            p,
                            krot,
                            krot * LN_10 * r.d.log10_krot,
                            w.psi - w.psi0,
                            r.d.psi0,
                        );
                    }
                    let mut dy = [0.0; N];
                    (dy[PSI], dy[DPSI], dy[LOGK], dy[PSI0]) = (r.d.psi, r.d.dpsi, r.d.log10_krot, r.d.psi0);
                    dy[LIFT] = force.along_z;
                    dy[THRUST] = force.forward(kin.phi);
                    dy[LATERAL] = force.outward(kin.phi);
                    dy[P_STROKE] = r.stroke_power_signed;
                    dy[P_IMP] = r.impedance_power;
                    dy[CMD_K] = target.log10_krot - k0;
                    dy[CMD_PSI0] = target.psi0 - psi00;
                    dy
                });
                let t_end = t_half + f64::from(j + 1) * h;
                substep(cycle >= setup.settle_cycles, t_end, y[LIFT] - before.0, y[THRUST] - before.1);
            }
            t_half += f64::from(steps) * h;
        }
        if cycle >= setup.settle_cycles {
            let c = CycleResponse {
                time_s: t_cycle,
                delta_k: y[CMD_K] / period,
                psi0: y[CMD_PSI0] / period,
                lift_N: y[LIFT] / period,
                thrust_N: y[THRUST] / period,
                lateral_N: y[LATERAL] / period,
                stroke_power_W: y[P_STROKE] / period,
                impedance_power_W: y[P_IMP] / period,
            };
            if !CycleResponse::COLUMNS.iter().all(|col| (col.get)(&c).is_finite()) {
                return Err(Error::NoSolution(format!(
                    "the response diverged at t = {t_cycle} s; try more substeps_per_cycle"
                )));
            }
            out.push(c);
        }
        t_cycle += period;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::average::{stroke_average, WingCommand};

    fn setup(filter: bool, cycles: u32) -> ResponseSetup {
        let p = Params::default();
        let k_op = crate::trim::trim(&p).unwrap().k_op;
        ResponseSetup {
            operating: ImpedanceCommand { krot: k_op, psi0: 0.0 },
            stroke: Stroke::nominal(&p),
            cycles,
            settle_cycles: 5,
            filter,
        }
    }

    #[test]
    fn without_excitation_every_cycle_is_the_stroke_average() {
        let p = Params::default();
        let s = setup(true, 3);
        let held = stroke_average(&p, &WingCommand { impedance: s.operating, stroke: s.stroke }).unwrap();
        for filter in [true, false] {
            let r = cycle_response(&p, &ResponseSetup { filter, ..s }, &Excitation::default()).unwrap();
            assert_eq!(r.len(), 3);
            for c in &r {
                assert!((c.lift_N / held.lift_N - 1.0).abs() < 1e-9, "{c:?}");
                assert!((c.stroke_power_W / held.stroke_power_W - 1.0).abs() < 1e-9);
                assert_eq!((c.delta_k, c.psi0, c.impedance_power_W), (0.0, 0.0, 0.0));
            }
        }
    }

    #[test]
    fn the_cycle_means_of_the_commands_are_those_of_the_sines() {
        let p = Params::default();
        let s = setup(false, 4);
        let f = 3.0;
        let x = Excitation { delta_k: vec![Sine { amplitude: 0.04, frequency_hz: f, phase: 0.3 }], psi0: vec![] };
        let r = cycle_response(&p, &s, &x).unwrap();
        let period = s.stroke.period();
        for c in &r {
            // The mean of a sine over [t, t + T]: exact.
            let w = 2.0 * PI * f;
            let exact = 0.04 * ((w * c.time_s + 0.3).cos() - (w * (c.time_s + period) + 0.3).cos()) / (w * period);
            assert!((c.delta_k - exact).abs() < 1e-9, "{} vs {exact}", c.delta_k);
        }
        assert!((r[1].time_s - 6.0 * period).abs() < 1e-12);
    }

    #[test]
    fn a_slow_step_in_stiffness_moves_the_lift_as_the_static_map_says() {
        // A command so slow that each cycle is nearly static: lift follows the stroke average at the command.
        let p = Params::default();
        let s = setup(true, 2);
        let x =
            Excitation { delta_k: vec![Sine { amplitude: 0.03, frequency_hz: 0.01, phase: PI / 2.0 }], psi0: vec![] };
        let r = cycle_response(&p, &ResponseSetup { settle_cycles: 50, ..s }, &x).unwrap();
        let at = stroke_average(
            &p,
            &WingCommand {
                impedance: ImpedanceCommand { krot: s.operating.krot * 10f64.powf(0.03), psi0: 0.0 },
                stroke: s.stroke,
            },
        )
        .unwrap();
        assert!((r[0].lift_N / at.lift_N - 1.0).abs() < 2e-3, "{} vs {}", r[0].lift_N, at.lift_N);
    }

    #[test]
    fn the_moving_average_at_each_cycle_end_is_the_cycle_average() {
        let p = Params::default();
        let s = setup(true, 3);
        let x = Excitation { delta_k: vec![Sine { amplitude: 0.04, frequency_hz: 7.0, phase: 0.0 }], psi0: vec![] };
        let cycles = cycle_response(&p, &s, &x).unwrap();
        let moving = moving_response(&p, &s, &x).unwrap();
        let n = p.substeps_per_cycle as usize;
        assert_eq!(moving.time_s.len(), 3 * n);
        for (k, c) in cycles.iter().enumerate() {
            let end = (k + 1) * n - 1; // the window that ends with cycle k is cycle k itself
            assert!((moving.lift_N[end] / c.lift_N - 1.0).abs() < 1e-9, "{k}");
            assert!((moving.thrust_N[end] - c.thrust_N).abs() < 1e-12);
            assert!((moving.time_s[end] - (c.time_s + s.stroke.period())).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_setups_are_refused_by_name() {
        let p = Params::default();
        let s = setup(true, 1);
        let big = Excitation { delta_k: vec![], psi0: vec![Sine { amplitude: 2.0, frequency_hz: 1.0, phase: 0.0 }] };
        assert!(cycle_response(&p, &s, &big)
            .unwrap_err()
            .to_string()
            .starts_with("psi0: the sines' amplitudes add up to 2"));
        let neg = Excitation { delta_k: vec![Sine { amplitude: 0.01, frequency_hz: -1.0, phase: 0.0 }], psi0: vec![] };
        assert!(cycle_response(&p, &s, &neg).unwrap_err().to_string().starts_with("delta_k frequency_hz = -1"));
        let none = ResponseSetup { cycles: 0, ..s };
        assert!(cycle_response(&p, &none, &Excitation::default()).unwrap_err().to_string().starts_with("cycles = 0"));
    }
}
