//! Stroke averages of one wing in hover (MODEL.md §2.5, §5): the body held fixed, the
//! stroke prescribed, the impedance command held, the averages taken over one cycle after
//! `warmup_cycles` cycles from rest, once the motion is periodic.
//!
//! The averaged quantities are integrated as extra RK4 components, so they get the
//! integrator's own fourth-order accuracy.

use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

use crate::aero;
use crate::error::{check_field, Error, Range};
use crate::fields::{Column, Record, Table};
use crate::integrate::rk4_step_abs;
use crate::parallel::map_parts;
use crate::params::Params;
use crate::stroke::{CycleGrid, Half, Stroke};
use crate::wing::{wing_rates, FilterTarget, ImpedanceCommand, WingState};

/// What one wing does over a stroke cycle: its impedance command and its stroke.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WingCommand {
    /// The impedance command (held over the cycle).
    pub impedance: ImpedanceCommand,
    /// The stroke of the cycle.
    pub stroke: Stroke,
}

impl WingCommand {
    /// One command per pair (`krot[i]`, `psi0[i]`), all with `stroke`; the two slices must
    /// have the same length.
    pub fn grid(krot: &[f64], psi0: &[f64], stroke: Stroke) -> Result<Vec<Self>, Error> {
        if krot.len() != psi0.len() {
            return Err(Error::Invalid(format!("krot and psi0 differ in length: {} and {}", krot.len(), psi0.len())));
        }
        Ok(krot
            .iter()
            .zip(psi0)
            .map(|(&krot, &psi0)| WingCommand { impedance: ImpedanceCommand { krot, psi0 }, stroke })
            .collect())
    }

    /// Checks the command. k_rot and psi0 are checked against their physical ranges
    /// (k_rot > 0, |psi0| < 90 deg), not against the controllers' range of §2.4.
    pub fn validate(&self) -> Result<(), Error> {
        check_field("krot", self.impedance.krot, Range::Positive, "N*m/rad")?;
        check_field("psi0", self.impedance.psi0, Range::Open(-FRAC_PI_2, FRAC_PI_2), "rad")?;
        self.stroke.validate()
    }
}

/// Stroke-averaged forces and powers of the right wing, in body axes (§2.3, §4). Reported
/// quantities carry their unit in their names (see the crate docs).
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrokeAverages {
    /// Mean lift F_Z (N), along body z.
    pub lift_N: f64,
    /// Mean forward thrust F_X (N), along body x.
    pub thrust_N: f64,
    /// Mean outward force F_Y (N), away from the body's mid-plane.
    pub lateral_N: f64,
    /// Mean stroke power P_phi (W).
    pub stroke_power_W: f64,
    /// Mean impedance-actuator power |P_IM| (W); zero for a held command.
    pub impedance_power_W: f64,
    /// Smallest pitch angle over the cycle, sampled at the substeps (rad).
    pub pitch_min: f64,
    /// Largest pitch angle over the cycle, sampled at the substeps (rad).
    pub pitch_max: f64,
    /// Smallest angle of attack alpha = pi/2 + s psi over the cycle (§2.2, hover airflow),
    /// sampled at the substeps (rad).
    pub alpha_min: f64,
    /// Largest angle of attack over the cycle, sampled at the substeps (rad).
    pub alpha_max: f64,
}

impl Record for StrokeAverages {
    const COLUMNS: &'static [Column<Self>] = &[
        Column::new("lift_N", "N", "mean lift, along body z", |a| a.lift_N),
        Column::new("thrust_N", "N", "mean forward thrust, along body x", |a| a.thrust_N),
        Column::new("lateral_N", "N", "mean outward force, away from the body's mid-plane", |a| a.lateral_N),
        Column::new("stroke_power_W", "W", "mean stroke power", |a| a.stroke_power_W),
        Column::new("impedance_power_W", "W", "mean impedance-actuator power", |a| a.impedance_power_W),
        Column::new("pitch_min", "rad", "smallest pitch angle over the cycle", |a| a.pitch_min),
        Column::new("pitch_max", "rad", "largest pitch angle over the cycle", |a| a.pitch_max),
        Column::new("alpha_min", "rad", "smallest angle of attack over the cycle (hover airflow)", |a| a.alpha_min),
        Column::new("alpha_max", "rad", "largest angle of attack over the cycle (hover airflow)", |a| a.alpha_max),
    ];
}

/// One wing at one instant of its periodic cycle (§2): what the thesis's Fig. 5.2 and 5.3
/// draw over a cycle, and what [`stroke_average`] averages.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WingSample {
    /// Time into the cycle (s), from the front of the stroke.
    pub time_s: f64,
    /// Stroke angle phi (rad), §2.1.
    pub phi: f64,
    /// Pitch angle psi (rad), §2.2.
    pub psi: f64,
    /// Angle of attack alpha = pi/2 + s psi (rad), §2.2 (hover airflow).
    pub alpha: f64,
    /// Lift F_Z (N), along body z, §2.3.
    pub lift_N: f64,
    /// Forward thrust F_X (N), along body x, §2.3.
    pub thrust_N: f64,
    /// The in-plane force along the stroke's tangent e_t, -s F_D (N), before its projection on x.
    pub tangential_N: f64,
}

impl Record for WingSample {
    const COLUMNS: &'static [Column<Self>] = &[
        Column::new("time_s", "s", "time into the cycle, from the front of the stroke", |w| w.time_s),
        Column::new("phi", "rad", "stroke angle", |w| w.phi),
        Column::new("psi", "rad", "pitch angle, from the vertical", |w| w.psi),
        Column::new("alpha", "rad", "angle of attack (hover airflow)", |w| w.alpha),
        Column::new("lift_N", "N", "lift, along body z", |w| w.lift_N),
        Column::new("thrust_N", "N", "forward thrust, along body x", |w| w.thrust_N),
        Column::new("tangential_N", "N", "in-plane force along the stroke's tangent, before its projection", |w| {
            w.tangential_N
        }),
    ];
}

/// The cycle that [`stroke_average`] averages, sampled at the start of each of its
/// substeps and at its end (`p.substeps_per_cycle + 1` samples: more substeps, finer
/// curves). Validates `p` and `cmd`, and refuses a diverged integration as the average does.
pub fn wing_cycle(p: &Params, cmd: &WingCommand) -> Result<Vec<WingSample>, Error> {
    p.validate()?;
    cmd.validate()?;
    let mut samples = Vec::with_capacity(p.substeps_per_cycle as usize + 1);
    let (a, _) = integrate(p, cmd, Some(&mut samples));
    finite(a, cmd)?;
    if samples.iter().all(|s| [s.psi, s.lift_N, s.thrust_N, s.tangential_N].iter().all(|x| x.is_finite())) {
        Ok(samples)
    } else {
        Err(Error::NoSolution(format!("the wing's cycle diverged for {cmd:?}; try more substeps_per_cycle")))
    }
}

// Layout of the RK4 state: the wing joint, then the integrated quantities. The response
// module builds on it (its commands come after these).
pub(crate) const PSI: usize = 0;
pub(crate) const DPSI: usize = 1;
pub(crate) const LOGK: usize = 2;
pub(crate) const PSI0: usize = 3;
pub(crate) const LIFT: usize = 4;
pub(crate) const THRUST: usize = 5;
pub(crate) const LATERAL: usize = 6;
pub(crate) const P_STROKE: usize = 7;
pub(crate) const P_IMP: usize = 8;
const N: usize = 9;

fn unpack(y: &[f64; N]) -> WingState {
    WingState { psi: y[PSI], dpsi: y[DPSI], log10_krot: y[LOGK], psi0: y[PSI0] }
}

/// The stroke averages of one wing under `cmd` (§5). Validates `p` and `cmd`.
pub fn stroke_average(p: &Params, cmd: &WingCommand) -> Result<StrokeAverages, Error> {
    p.validate()?;
    cmd.validate()?;
    finite(stroke_average_unchecked(p, cmd).0, cmd)
}

/// Refuses a result that is not finite (a diverged integration), so that no NaN reaches a table.
fn finite(a: StrokeAverages, cmd: &WingCommand) -> Result<StrokeAverages, Error> {
    if StrokeAverages::COLUMNS.iter().all(|c| (c.get)(&a).is_finite()) {
        Ok(a)
    } else {
        Err(Error::NoSolution(format!("the stroke average diverged for {cmd:?}; try more substeps_per_cycle")))
    }
}

/// [`stroke_average`] for many commands at once, over `threads` threads (0: all cores).
/// Each command is independent, so the result does not depend on the thread count. Like
/// [`stroke_average`], it refuses a result that is not finite (a diverged integration).
pub fn stroke_average_batch(p: &Params, cmds: &[WingCommand], threads: usize) -> Result<Vec<StrokeAverages>, Error> {
    let out = stroke_average_batch_unchecked(p, cmds, threads)?;
    out.into_iter().zip(cmds).map(|(a, c)| finite(a, c)).collect()
}

/// [`stroke_average_batch`] without the check that the results are finite: the trim's scan
/// (which has always read diverged averages as such, and must keep its numbers).
pub(crate) fn stroke_average_batch_unchecked(
    p: &Params,
    cmds: &[WingCommand],
    threads: usize,
) -> Result<Vec<StrokeAverages>, Error> {
    p.validate()?;
    for c in cmds {
        c.validate()?;
    }
    let mut out = vec![None; cmds.len()];
    map_parts((&mut out[..], cmds), threads, 1, |(outs, ins): (&mut [Option<StrokeAverages>], &[WingCommand])| {
        for (o, c) in outs.iter_mut().zip(ins) {
            *o = Some(stroke_average_unchecked(p, c).0);
        }
    });
    Ok(out.into_iter().map(|o| o.expect("every part was computed")).collect())
}

/// The wing's state at the start of a cycle once the motion is periodic: where a vehicle
/// that has hovered for a while finds its wings. Validates `p` and `cmd`.
pub fn periodic_wing_state(p: &Params, cmd: &WingCommand) -> Result<WingState, Error> {
    p.validate()?;
    cmd.validate()?;
    Ok(stroke_average_unchecked(p, cmd).1)
}

fn stroke_average_unchecked(p: &Params, cmd: &WingCommand) -> (StrokeAverages, WingState) {
    integrate(p, cmd, None)
}

/// The periodic cycle's averages and its end state, and, if `samples` is given, the wing at
/// the start of each substep of the measured cycle and at its end ([`wing_cycle`]).
fn integrate(p: &Params, cmd: &WingCommand, mut samples: Option<&mut Vec<WingSample>>) -> (StrokeAverages, WingState) {
    let sample = |t: f64, tau: f64, half: Half, y: &[f64; N]| {
        let kin = cmd.stroke.kinematics(half, tau);
        let s = half.sign();
        let force = aero::hover_force(p, y[PSI], y[DPSI], kin.dphi, s);
        WingSample {
            time_s: t,
            phi: kin.phi,
            psi: y[PSI],
            alpha: FRAC_PI_2 + s * y[PSI],
            lift_N: force.along_z,
            thrust_N: force.forward(kin.phi),
            tangential_N: force.along_t,
        }
    };
    let grid = CycleGrid::new(&cmd.stroke, p.substeps_per_cycle);
    let w0 = WingState::settled(&cmd.impedance);
    let mut y = [0.0; N];
    (y[PSI], y[DPSI], y[LOGK], y[PSI0]) = (w0.psi, w0.dpsi, w0.log10_krot, w0.psi0);
    let mut pitch = (f64::INFINITY, f64::NEG_INFINITY);
    let mut alpha = (f64::INFINITY, f64::NEG_INFINITY);
    let target = FilterTarget::from(&cmd.impedance);
    for cycle in 0..=p.warmup_cycles {
        let measuring = cycle == p.warmup_cycles;
        y[LIFT..].fill(0.0);
        let mut t_half = 0.0;
        let mut last = None;
        for (half, steps, h) in grid.halves() {
            let s = half.sign();
            for j in 0..steps {
                if measuring {
                    if let Some(out) = samples.as_deref_mut() {
                        out.push(sample(t_half + f64::from(j) * h, f64::from(j) * h, half, &y));
                    }
                }
                rk4_step_abs(&mut y, f64::from(j) * h, h, &[P_STROKE], |tau, y| {
                    let kin = cmd.stroke.kinematics(half, tau);
                    let w = unpack(y);
                    let force = aero::hover_force(p, w.psi, w.dpsi, kin.dphi, s);
                    let r = wing_rates(p, &kin, &w, &target, &force);
                    let mut dy = [0.0; N];
                    (dy[PSI], dy[DPSI], dy[LOGK], dy[PSI0]) = (r.d.psi, r.d.dpsi, r.d.log10_krot, r.d.psi0);
                    dy[LIFT] = force.along_z;
                    dy[THRUST] = force.forward(kin.phi);
                    dy[LATERAL] = force.outward(kin.phi);
                    dy[P_STROKE] = r.stroke_power_signed;
                    dy[P_IMP] = r.impedance_power;
                    dy
                });
                if measuring {
                    pitch = (pitch.0.min(y[PSI]), pitch.1.max(y[PSI]));
                    // §2.2: alpha = pi/2 + s psi, with s the sign of this half-stroke.
                    let a = FRAC_PI_2 + s * y[PSI];
                    alpha = (alpha.0.min(a), alpha.1.max(a));
                }
            }
            last = Some((t_half, half, f64::from(steps) * h));
            t_half += f64::from(steps) * h;
        }
        // The end of the measured cycle: the last half-stroke's end.
        if let (true, Some(out), Some((start, half, duration))) = (measuring, samples.as_deref_mut(), last) {
            out.push(sample(start + duration, duration, half, &y));
        }
    }
    let period = cmd.stroke.period();
    let averages = StrokeAverages {
        lift_N: y[LIFT] / period,
        thrust_N: y[THRUST] / period,
        lateral_N: y[LATERAL] / period,
        stroke_power_W: y[P_STROKE] / period,
        impedance_power_W: y[P_IMP] / period,
        pitch_min: pitch.0,
        pitch_max: pitch.1,
        alpha_min: alpha.0,
        alpha_max: alpha.1,
    };
    (averages, unpack(&y))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(krot: f64, psi0: f64) -> WingCommand {
        WingCommand { impedance: ImpedanceCommand { krot, psi0 }, stroke: Stroke::nominal(&Params::default()) }
    }

    #[test]
    fn thrust_is_odd_in_psi0_and_lift_even() {
        let p = Params::default();
        let plus = stroke_average(&p, &cmd(5e-3, 0.1)).unwrap();
        let minus = stroke_average(&p, &cmd(5e-3, -0.1)).unwrap();
        assert!(minus.thrust_N > 0.0, "psi0 < 0 gives forward thrust (§5)");
        assert!((plus.thrust_N + minus.thrust_N).abs() < 1e-9 * minus.thrust_N);
        assert!((plus.lift_N - minus.lift_N).abs() < 1e-9 * plus.lift_N);
    }

    #[test]
    fn the_wing_cycle_is_the_averaged_cycle_sample_by_sample() {
        let p = Params { substeps_per_cycle: 1200, ..Params::default() };
        for psi0 in [0.0, 0.35, -0.35] {
            let c = cmd(1.5e-3, psi0);
            let (a, w) = (stroke_average(&p, &c).unwrap(), wing_cycle(&p, &c).unwrap());
            let period = c.stroke.period();
            assert_eq!(w.len(), 1201);
            assert!(w[0].time_s == 0.0 && (w[1200].time_s - period).abs() < 1e-15 * period);
            assert!(w.windows(2).all(|x| x[1].time_s > x[0].time_s));
            // The trapezoid of the samples against RK4's own integral of the same forces.
            let mean = |f: fn(&WingSample) -> f64| {
                w.windows(2).map(|x| 0.5 * (f(&x[0]) + f(&x[1])) * (x[1].time_s - x[0].time_s)).sum::<f64>() / period
            };
            assert!((mean(|s| s.lift_N) / a.lift_N - 1.0).abs() < 1e-5, "{psi0}");
            assert!((mean(|s| s.thrust_N) - a.thrust_N).abs() < 1e-5 * a.lift_N, "{psi0}");
            let (lo, hi) = w.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |m, s| (m.0.min(s.psi), m.1.max(s.psi)));
            assert!((lo - a.pitch_min).abs() < 1e-6 && (hi - a.pitch_max).abs() < 1e-6, "{psi0}");
            // The stroke starts at the front (phi = A0), and the thrust is the in-plane force's projection.
            assert!((w[0].phi - p.stroke_amplitude).abs() < 1e-12);
            assert!(w.iter().all(|s| (s.thrust_N - s.tangential_N * s.phi.cos()).abs() < 1e-15));
        }
        assert!(wing_cycle(&p, &cmd(-1e-3, 0.0)).is_err());
    }

    #[test]
    fn batch_equals_one_by_one_on_any_thread_count() {
        let p = Params::default();
        let cmds: Vec<_> = (0..7).map(|i| cmd(1e-3 * f64::from(i + 1), 0.02 * f64::from(i) - 0.05)).collect();
        let single: Vec<_> = cmds.iter().map(|c| stroke_average(&p, c).unwrap()).collect();
        for threads in [1, 2, 3, 0] {
            assert_eq!(stroke_average_batch(&p, &cmds, threads).unwrap(), single);
        }
    }

    #[test]
    fn a_diverging_integration_is_an_error_not_a_nan() {
        let p = Params::default();
        let mut c = cmd(5e-3, 0.0);
        c.stroke.split = 1e-300;
        assert!(matches!(stroke_average(&p, &c), Err(Error::NoSolution(_))));
        assert!(stroke_average_batch(&p, &[], 0).unwrap().is_empty());
        // Found from Python: the batch returned NaN lifts and infinite pitch extremes here.
        let e = stroke_average_batch(&p, &[cmd(5e-3, 0.0), c], 1).unwrap_err();
        assert!(matches!(e, Error::NoSolution(_)) && e.to_string().contains("diverged"), "{e}");
    }

    #[test]
    fn bad_commands_are_refused_by_name() {
        let p = Params::default();
        let e = stroke_average(&p, &cmd(-1e-3, 0.0)).unwrap_err().to_string();
        assert!(e.starts_with("krot = -0.001"), "{e}");
        let e = stroke_average(&p, &cmd(1e-3, 1.6)).unwrap_err().to_string();
        assert!(e.starts_with("psi0 = 1.6 rad") && e.contains("(-90, 90) deg"), "{e}");
    }

    #[test]
    fn the_stroke_power_converges_with_lift_and_thrust() {
        // Its quadrature handles the sign changes of tau_phi phi_dot (energy::abs_simpson), so
        // at the substeps where lift and thrust are within 1e-5, so is the stroke power; the
        // default is such a setting.
        let fine = Params { substeps_per_cycle: 4000, ..Params::default() };
        let c = cmd(crate::trim::trim(&fine).unwrap().k_op, -0.17);
        let reference = stroke_average(&fine, &c).unwrap();
        for n in [Params::default().substeps_per_cycle, 80, 160] {
            let got = stroke_average(&Params { substeps_per_cycle: n, ..Params::default() }, &c).unwrap();
            let rel = |a: f64, b: f64| (a / b - 1.0).abs();
            assert!(rel(got.lift_N, reference.lift_N) < 1e-5, "{n}");
            assert!(rel(got.thrust_N, reference.thrust_N) < 1e-5, "{n}");
            assert!(rel(got.stroke_power_W, reference.stroke_power_W) < 1e-6, "{n}: {got:?}");
        }
    }
}
