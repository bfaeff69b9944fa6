//! Steps a batch of hovering vehicles for a while: a target for profilers.
//!
//! `cargo run --release --example step_many -- [vehicles] [cycles]` (set PLAIN=1 for the
//! plain stepper)

use flapmav_core::vehicle::Stepper;

fn main() -> Result<(), flapmav_core::Error> {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<usize>().expect("whole numbers"));
    let (n, cycles) = (args.next().unwrap_or(64), args.next().unwrap_or(50));
    let p = flapmav_core::Params::default();
    let k_op = flapmav_core::trim(&p)?.k_op;
    let mut states = vec![flapmav_core::VehicleState::hovering(&p, k_op)?; n];
    let cmd = flapmav_core::CycleCommand::symmetric(k_op, 0.0, p.stroke_omega, 0.5, 0.0);
    let t0 = std::time::Instant::now();
    let stepper = if std::env::var_os("PLAIN").is_some() { Stepper::Plain } else { Stepper::Lanes };
    flapmav_core::vehicle::step_batch(&p, &mut states, &cmd, cycles as u32, 1, stepper)?;
    let dt = t0.elapsed().as_secs_f64();
    println!("{n} vehicles x {cycles} cycles: {:.0} cycles/s on 1 thread", (n * cycles) as f64 / dt);
    Ok(())
}
