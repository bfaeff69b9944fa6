//! The hover trim (MODEL.md §5): k_op, the stiffness at which the two wings together lift
//! exactly one body weight (lift = 0.5 bw per wing) with psi0 = 0 and the nominal stroke,
//! found by root-finding on the stiff side of the lift peak. It is a result of the model.

use serde::{Deserialize, Serialize};

use crate::average::{stroke_average_batch_unchecked, WingCommand};
use crate::error::Error;
use crate::fields::{Column, Record, Table};
use crate::params::Params;
use crate::stroke::Stroke;
use crate::wing::ImpedanceCommand;

/// The hover trim of one vehicle.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trim {
    /// k_op (N*m/rad): two wings lift one body weight, on the stiff side of the peak.
    pub k_op: f64,
    /// Lift of one wing at k_op (N); half the body weight, to the solver's tolerance.
    pub lift_N: f64,
    /// The stiffness of largest lift (N*m/rad).
    pub k_peak: f64,
    /// The largest lift of one wing (N).
    pub peak_lift_N: f64,
}

impl Record for Trim {
    const COLUMNS: &'static [Column<Self>] = &[
        Column::new("k_op", "N*m/rad", "two wings lift one body weight, on the stiff side of the peak", |t| t.k_op),
        Column::new("lift_N", "N", "lift of one wing at k_op", |t| t.lift_N),
        Column::new("k_peak", "N*m/rad", "the stiffness of largest lift", |t| t.k_peak),
        Column::new("peak_lift_N", "N", "the largest lift of one wing", |t| t.peak_lift_N),
    ];
}

/// Where the lift peak is searched for: log10(k_rot) from here ...
const LOG10_K_LO: f64 = -4.0;
/// ... to here (k_rot = 0.1 N*m/rad, five times the control range's top). A stiffer spring
/// would only make the wing's pitch oscillation (sqrt(k_rot / J_psi), 2,500 rad/s here)
/// too fast for RK4 at a coarse step: at 1 N*m/rad the scan diverged below about 110
/// substeps per cycle.
const LOG10_K_HI: f64 = -1.0;
/// Grid of the coarse scan (a tenth of a decade apart).
const SCAN_POINTS: usize = 31;

fn lifts(p: &Params, log10_k: &[f64]) -> Result<Vec<f64>, Error> {
    let stroke = Stroke::nominal(p);
    let cmds: Vec<_> = log10_k
        .iter()
        .map(|&x| WingCommand { impedance: ImpedanceCommand { krot: 10f64.powf(x), psi0: 0.0 }, stroke })
        .collect();
    Ok(stroke_average_batch_unchecked(p, &cmds, 1)?.iter().map(|a| a.lift_N).collect())
}

fn lift(p: &Params, log10_k: f64) -> Result<f64, Error> {
    Ok(lifts(p, &[log10_k])?[0])
}

/// Solves for k_op under `p` (§5).
pub fn trim(p: &Params) -> Result<Trim, Error> {
    p.validate()?;
    let target = 0.5 * p.weight_N();
    // Coarse scan for the peak, then golden-section refinement around it.
    let grid: Vec<f64> = (0..SCAN_POINTS)
        .map(|i| LOG10_K_LO + (LOG10_K_HI - LOG10_K_LO) * i as f64 / (SCAN_POINTS - 1) as f64)
        .collect();
    let scan = lifts(p, &grid)?;
    let i_max = (0..SCAN_POINTS).max_by(|&a, &b| scan[a].total_cmp(&scan[b])).expect("grid is not empty");
    let (mut a, mut b) = (grid[i_max.saturating_sub(1)], grid[(i_max + 1).min(SCAN_POINTS - 1)]);
    let inv_phi = (5f64.sqrt() - 1.0) / 2.0;
    while b - a > 1e-6 {
        let c = b - inv_phi * (b - a);
        let d = a + inv_phi * (b - a);
        if lift(p, c)? > lift(p, d)? {
            b = d;
        } else {
            a = c;
        }
    }
    let x_peak = 0.5 * (a + b);
    let peak_lift = lift(p, x_peak)?;
    if peak_lift < target {
        return Err(Error::NoSolution(format!(
            "no hover trim: the largest lift of a wing is {:.4} bw at k_rot = {:.4e} N*m/rad, below the 0.5 bw needed",
            peak_lift / p.weight_N(),
            10f64.powf(x_peak)
        )));
    }
    // Bracket the root on the stiff side, then bisect in log10(k_rot).
    let Some(&x_hi) = grid.iter().zip(&scan).find(|&(&x, &l)| x > x_peak && l < target).map(|(x, _)| x) else {
        return Err(Error::NoSolution(format!(
            "no hover trim: the lift stays above 0.5 bw up to k_rot = {:.1e} N*m/rad",
            10f64.powf(LOG10_K_HI)
        )));
    };
    let (mut lo, mut hi) = (x_peak, x_hi);
    while hi - lo > 1e-13 {
        let mid = 0.5 * (lo + hi);
        if lift(p, mid)? > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let x_op = 0.5 * (lo + hi);
    Ok(Trim { k_op: 10f64.powf(x_op), lift_N: lift(p, x_op)?, k_peak: 10f64.powf(x_peak), peak_lift_N: peak_lift })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k_op_lifts_half_a_body_weight_on_the_stiff_side() {
        let p = Params::default();
        let t = trim(&p).unwrap();
        assert!((t.lift_N / p.weight_N() - 0.5).abs() < 1e-9, "{t:?}");
        assert!(t.k_op > t.k_peak);
        assert!((1.4e-3..2.0e-3).contains(&t.k_peak), "peak near 1.5e-3 to 1.8e-3 (§5): {t:?}");
    }

    #[test]
    fn the_trim_holds_at_coarse_steps() {
        let fine = trim(&Params::default()).unwrap();
        for n in [60, 80, 100] {
            let t = trim(&Params { substeps_per_cycle: n, ..Params::default() }).unwrap();
            assert!((t.k_op / fine.k_op - 1.0).abs() < 1e-4, "{n}: {t:?}");
        }
    }

    #[test]
    fn too_heavy_a_body_has_no_trim() {
        let p = Params { m_body: 0.1, ..Params::default() };
        assert!(matches!(trim(&p), Err(Error::NoSolution(_))));
    }
}
