//! The core loop alone, without Python: vehicle stroke cycles per second of the lane path
//! and the plain path on one thread, for a few batch sizes, as CSV on stdout.
//!
//! `cargo bench -p flapmav-bench --bench core_loop [-- SECONDS]` (default 1 s per case).
//! Each case is the best of three rounds. The user-facing benchmark, with threads, the
//! Python layer, NumPy and the accuracy, is `flapmav bench-throughput`; this one is for
//! working on the kernel (and a target for `perf record`).

use std::time::Instant;

use flapmav_bench::time_step_batch;
use flapmav_core::simd::Build;
use flapmav_core::vehicle::{step_batch, Stepper};
use flapmav_core::{trim, CycleCommand, Params, VehicleState};

fn main() -> Result<(), flapmav_core::Error> {
    // `cargo bench` passes "--bench"; the only other argument is the time per case.
    let seconds: f64 = std::env::args().skip(1).find_map(|a| a.parse().ok()).unwrap_or(1.0);
    let p = Params::default();
    let k_op = trim(&p)?.k_op;
    let start = VehicleState::hovering(&p, k_op)?;
    let cmd = CycleCommand::symmetric(k_op, 0.0, p.stroke_omega, p.stroke_split, 0.0);
    println!("stepper,batch,substeps,build,cycles_per_s");
    for (stepper, name) in [(Stepper::Lanes, "lanes"), (Stepper::Plain, "plain")] {
        for batch in [1, 8, 64, 1024] {
            let mut states = vec![start.clone(); batch];
            let t0 = Instant::now();
            step_batch(&p, &mut states, &cmd, 1, 1, stepper)?;
            let cycles = ((seconds / 3.0 / t0.elapsed().as_secs_f64()) as u32).clamp(1, 100_000);
            let best = (0..3)
                .map(|_| time_step_batch(&p, &mut states, &cmd, cycles, 1, stepper))
                .collect::<Result<Vec<_>, _>>()?
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            let build = Build::detect().name();
            println!(
                "{name},{batch},{},{build},{:.0}",
                p.substeps_per_cycle,
                (batch as f64 * f64::from(cycles)) / best
            );
        }
    }
    Ok(())
}
