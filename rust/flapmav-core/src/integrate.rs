//! Fixed-step classical Runge-Kutta (RK4), the integrator of MODEL.md §2.5.
//!
//! The state is a flat array. Quantities that are only integrated over time (impulses,
//! energies) ride along as extra components, so that they get the same fourth-order
//! quadrature as the dynamics.

/// Advances `y` by one RK4 step of size `h` from time `t`, for y' = f(t, y), except that
/// the components in `magnitudes` integrate the magnitude of what `f` gives for them (a
/// power that counts by magnitude, §4), through [`crate::energy::abs_simpson`] on the stage
/// values. Such a component must not feed back into `f`.
#[inline]
pub fn rk4_step_abs<const N: usize>(
    y: &mut [f64; N],
    t: f64,
    h: f64,
    magnitudes: &[usize],
    mut f: impl FnMut(f64, &[f64; N]) -> [f64; N],
) {
    let k1 = f(t, y);
    let k2 = f(t + 0.5 * h, &axpy(y, 0.5 * h, &k1));
    let k3 = f(t + 0.5 * h, &axpy(y, 0.5 * h, &k2));
    let k4 = f(t + h, &axpy(y, h, &k3));
    for i in 0..N {
        y[i] += if magnitudes.contains(&i) {
            h * crate::energy::abs_simpson(k1[i], 0.5 * (k2[i] + k3[i]), k4[i])
        } else {
            h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        };
    }
}

/// y + a x, componentwise.
#[inline]
fn axpy<const N: usize>(y: &[f64; N], a: f64, x: &[f64; N]) -> [f64; N] {
    let mut out = *y;
    for i in 0..N {
        out[i] += a * x[i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_a_harmonic_oscillator() {
        let err = |n: u32| {
            let h = 1.0 / f64::from(n);
            let mut y = [1.0, 0.0];
            for i in 0..n {
                rk4_step_abs(&mut y, f64::from(i) * h, h, &[], |_, y| [y[1], -y[0]]);
            }
            (y[0] - 1f64.cos()).abs()
        };
        let ratio = err(20) / err(40);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
