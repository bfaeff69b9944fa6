//! # flapmav-bench
//!
//! The throughput benchmark's Rust side, kept out of the physics crate: the CPU's measured
//! ceiling and the timing of the core's batch stepper. `flapmav bench-throughput` calls it
//! through the Python bindings.
//!
//! [`peak_gflops`] runs independent chains of fused multiply-adds (twelve accumulators of
//! eight doubles, more than the FMA latency times the FMA ports of current x86 cores) in
//! the widest build the CPU supports, the same dispatch as the lane stepper's, and counts
//! two floating-point operations per FMA. It measures rather than assumes, because a
//! virtual machine often hides its model and clock.

use std::hint::black_box;
use std::time::Instant;

use flapmav_core::parallel::map_parts;
use flapmav_core::simd::Build;
use flapmav_core::vehicle::{step_batch, Stepper};
use flapmav_core::{CycleCommand, Error, Params, VehicleState};

const CHAINS: usize = 12;
const WIDTH: usize = 8;

/// Floating-point operations per pass of [`chains`].
const FLOP_PER_PASS: f64 = (CHAINS * WIDTH * 2) as f64;

#[inline(always)]
fn chains_impl(passes: u64, fused: bool) -> f64 {
    let mut acc = [[1.0f64; WIDTH]; CHAINS];
    let (a, b) = (black_box(0.999_999_9), black_box(1e-9));
    for _ in 0..passes {
        for chain in &mut acc {
            for x in chain.iter_mut() {
                *x = if fused { x.mul_add(a, b) } else { *x * a + b };
            }
        }
    }
    acc.iter().flatten().sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
fn chains_avx512(passes: u64) -> f64 {
    chains_impl(passes, true)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn chains_avx2(passes: u64) -> f64 {
    chains_impl(passes, true)
}

/// The kernel in the build this CPU runs.
fn chains(passes: u64) -> f64 {
    match Build::detect() {
        // SAFETY: `detect` found the features that `chains_avx512` was compiled for.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Build::Avx512 => unsafe { chains_avx512(passes) },
        // SAFETY: `detect` found the features that `chains_avx2` was compiled for.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Build::Avx2 => unsafe { chains_avx2(passes) },
        _ => chains_impl(passes, false),
    }
}

/// Peak double-precision rate (GFLOP/s) of `threads` threads (0: all cores) running the FMA
/// kernel at once for about `seconds`; each thread's rate is the best of five rounds, so that
/// a neighbour's burst on a shared host does not lower it.
pub fn peak_gflops(threads: usize, seconds: f64) -> f64 {
    let threads = flapmav_core::parallel::thread_count(threads);
    // Size a round to about a fifth of the budget.
    let t0 = Instant::now();
    black_box(chains(black_box(10_000)));
    let per_pass = t0.elapsed().as_secs_f64() / 10_000.0;
    let passes = ((seconds / 5.0 / per_pass.max(1e-12)) as u64).clamp(1_000, 1 << 34);
    let one = move || {
        (0..5)
            .map(|_| {
                let t = Instant::now();
                black_box(chains(black_box(passes)));
                passes as f64 * FLOP_PER_PASS / t.elapsed().as_secs_f64()
            })
            .fold(0.0, f64::max)
    };
    let mut probes = vec![(); threads];
    map_parts(&mut probes[..], threads, 1, |_| one()).iter().sum::<f64>() / 1e9
}

/// Steps every state by `cycles` stroke cycles of `cmd` (see
/// [`flapmav_core::vehicle::step_batch`]) and returns the wall time of the stepping alone (s).
pub fn time_step_batch(
    p: &Params,
    states: &mut [VehicleState],
    cmd: &CycleCommand,
    cycles: u32,
    threads: usize,
    stepper: Stepper,
) -> Result<f64, Error> {
    let t0 = Instant::now();
    step_batch(p, states, cmd, cycles, threads, stepper)?;
    Ok(t0.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernel_builds_agree_and_the_probe_is_positive() {
        // The FMA and the unfused kernel compute the same chains to rounding.
        let (fused, plain) = (chains(1000), chains_impl(1000, false));
        assert!((fused - plain).abs() <= 1e-12 * plain.abs(), "{fused} {plain}");
        assert!(peak_gflops(1, 0.01) > 0.0 && peak_gflops(2, 0.01) > 0.0);
    }
}
