use flapmav_core::params::Params;
use flapmav_core::trim::trim;
use flapmav_core::vehicle::{step_cycle, CycleCommand, Disturbance, VehicleState};

fn main() {
    let p = Params::default();
    let k = trim(&p).unwrap().k_op;
    for bias in [0.0f64, -0.117] {
        for (name, dpsi, dsplit) in [("none", 0.0, 0.0), ("psi0", 0.2, 0.0), ("split", 0.0, 0.05)] {
            let mut s = VehicleState::hover_start(&p).unwrap();
            s.bias = bias;
            let mut cmd = CycleCommand::symmetric(k, 0.0, p.stroke_omega, 0.5, bias);
            cmd.impedance[0].psi0 = -dpsi;
            cmd.impedance[1].psi0 = dpsi;
            cmd.split = [0.5 - dsplit, 0.5 + dsplit];
            // let the filters settle with the body held: a few cycles, then measure over 4
            for _ in 0..6 { step_cycle(&p, &mut s, &cmd, &Disturbance::default()).unwrap(); }
            let r0 = s.mean_rates;
            let mut sum = nalgebra::Vector3::zeros();
            for _ in 0..4 { step_cycle(&p, &mut s, &cmd, &Disturbance::default()).unwrap(); sum += s.mean_rates; }
            println!("bias {bias:.3} {name}: mean rates over cycles 7-10 {:.4?} (cycle 6 {:.4?})", (sum / 4.0).as_slice(), r0.as_slice());
        }
    }
}
