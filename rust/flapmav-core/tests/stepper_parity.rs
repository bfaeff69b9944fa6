//! The lane kernel against the plain stepper, through the public API: the same numbers
//! within 1e-12 (shared or per-vehicle stroke timing, hover or relative airflow), and the
//! same bits whatever the grouping, the batch slice or the thread count.

use flapmav_core::vehicle::{
    step_batch, step_cycle_plain, step_each, step_each_model, step_each_part, step_part_of_cycle, Stepper,
};
use flapmav_core::{trim, Airflow, CycleCommand, Disturbance, Params, VehicleState};
use nalgebra::Vector3;

fn batch(n: usize) -> (Params, f64, Vec<VehicleState>) {
    let p = Params::default();
    let k = trim(&p).unwrap().k_op;
    let start = VehicleState::hovering(&p, k).unwrap();
    let states = (0..n)
        .map(|i| {
            let mut s = start.clone();
            let f = i as f64;
            s.position.x += 1e-3 * f;
            s.velocity.z += 0.01 * f;
            s.rates.y += 0.05 * f;
            s.rates.x += 0.01 * f; // an asymmetric start: roll and yaw are excited
            s.wings[0].psi += 0.01 * f;
            s
        })
        .collect();
    (p, k, states)
}

fn assert_close(a: &VehicleState, b: &VehicleState, tol: f64) {
    for (x, y) in a.to_array().iter().zip(b.to_array()) {
        assert!((x - y).abs() <= tol * x.abs().max(1e-3), "{x} {y}");
    }
    assert_eq!(a.time, b.time);
    assert!((a.mean_velocity - b.mean_velocity).norm() <= tol * a.mean_velocity.norm().max(1e-3));
    assert!((a.mean_rates - b.mean_rates).norm() <= tol * a.mean_rates.norm().max(1e-3));
}

/// A command and a disturbance of its own for each vehicle, all with one stroke timing.
fn mixed(p: &Params, k: f64, n: usize, omega: f64, split: f64) -> (Vec<CycleCommand>, Vec<Disturbance>) {
    (0..n)
        .map(|i| {
            let f = i as f64;
            let mut cmd = CycleCommand::symmetric(k * (0.8 + 0.03 * f), 0.1 - 0.02 * f, omega, split, 0.05 - 0.01 * f);
            cmd.impedance[1].psi0 += 0.01 * f;
            let dist = Disturbance {
                force: Vector3::new(1e-4 * f, -2e-4 * f, 3e-4) * p.weight_N(),
                torque: Vector3::new(1e-7, 2e-7 * f, -1e-7 * f),
            };
            (cmd, dist)
        })
        .unzip()
}

/// [`mixed`], with every vehicle its own stroke frequency and each wing its own split,
/// as under the SCFM actuation (some vehicles keep equal splits).
fn scfm_like(p: &Params, k: f64, n: usize) -> (Vec<CycleCommand>, Vec<Disturbance>) {
    let (mut cmds, dists) = mixed(p, k, n, p.stroke_omega, 0.5);
    for (i, cmd) in cmds.iter_mut().enumerate() {
        let f = i as f64;
        cmd.omega = p.stroke_omega * (0.9 + 0.021 * f);
        if i % 3 != 2 {
            cmd.split = [0.5 - 0.013 * f, 0.44 + 0.011 * f];
        }
    }
    (cmds, dists)
}

fn plain_and_fast(p: &Params, states: &[VehicleState], cmds: &[CycleCommand], dists: &[Disturbance], cycles: usize) {
    let (mut plain, mut fast) = (states.to_vec(), states.to_vec());
    for _ in 0..cycles {
        for ((s, c), d) in plain.iter_mut().zip(cmds).zip(dists) {
            step_cycle_plain(p, s, c, d).unwrap();
        }
        step_each(p, &mut fast, cmds, dists).unwrap();
    }
    for (a, b) in plain.iter().zip(&fast) {
        assert_close(a, b, 1e-12);
    }
}

#[test]
fn the_lane_path_equals_the_plain_path_to_1e_12() {
    let (p, k, states) = batch(11); // a full group and a partial one
    for (omega, split) in [(p.stroke_omega * 1.03, 0.45), (p.stroke_omega, 0.5)] {
        let (cmds, dists) = mixed(&p, k, states.len(), omega, split);
        plain_and_fast(&p, &states, &cmds, &dists, 5);
    }
}

#[test]
fn the_lane_path_equals_the_plain_path_under_per_vehicle_stroke_timing() {
    let (p, k, states) = batch(11);
    let (cmds, dists) = scfm_like(&p, k, states.len());
    plain_and_fast(&p, &states, &cmds, &dists, 5);
}

#[test]
fn the_lane_path_equals_the_plain_path_in_relative_airflow() {
    let (p, k, states) = batch(11);
    let p = Params { airflow: Airflow::Relative, ..p };
    let (shared, dists) = mixed(&p, k, states.len(), p.stroke_omega, 0.5);
    plain_and_fast(&p, &states, &shared, &dists, 5);
    let (own, dists) = scfm_like(&p, k, states.len());
    plain_and_fast(&p, &states, &own, &dists, 5);
}

#[test]
fn a_vehicle_gets_the_same_bits_alone_as_in_a_group() {
    let (p, k, states) = batch(8);
    for (cmds, dists) in [mixed(&p, k, 8, p.stroke_omega, 0.5), scfm_like(&p, k, 8)] {
        let mut group = states.clone();
        step_each(&p, &mut group, &cmds, &dists).unwrap();
        for i in 0..8 {
            let mut alone = states[i].clone();
            step_each(&p, std::slice::from_mut(&mut alone), &cmds[i..=i], &dists[i..=i]).unwrap();
            assert_eq!(alone, group[i], "vehicle {i}");
        }
        // A partial group too: its unused lanes do not leak into the used ones.
        let mut part = states[..5].to_vec();
        step_each(&p, &mut part, &cmds[..5], &dists[..5]).unwrap();
        assert_eq!(part, group[..5].to_vec());
    }
}

#[test]
fn a_vehicle_gets_the_same_bits_in_a_group_that_shares_its_stroke_timing_or_not() {
    let (p, k, states) = batch(16);
    let (mut cmds, dists) = mixed(&p, k, 16, p.stroke_omega, 0.5);
    cmds[4].omega *= 1.05; // the first group no longer shares its timing; the second does
    cmds[6].split = [0.45, 0.5];
    let mut each = states.clone();
    step_each(&p, &mut each, &cmds, &dists).unwrap();
    for i in 0..16 {
        let mut alone = states[i].clone();
        step_each(&p, std::slice::from_mut(&mut alone), &cmds[i..=i], &dists[i..=i]).unwrap();
        assert_eq!(alone, each[i], "vehicle {i}");
    }
}

#[test]
fn step_batch_does_not_depend_on_the_batch_size_or_threads() {
    let (p, k, states) = batch(19);
    let cmd = CycleCommand::symmetric(k, 0.0, p.stroke_omega, 0.5, 0.0);
    let run = |states: &[VehicleState], threads| {
        let mut s = states.to_vec();
        step_batch(&p, &mut s, &cmd, 2, threads, Stepper::Lanes).unwrap();
        s
    };
    let one = run(&states, 1);
    assert_eq!(run(&states, 2), one);
    assert_eq!(run(&states, 3), one);
    for start in [1, 5, 13, 17, 18] {
        assert_eq!(run(&states[start..], 2), one[start..].to_vec(), "from {start}");
    }
    let mut plain = states.clone();
    step_batch(&p, &mut plain, &cmd, 2, 2, Stepper::Plain).unwrap();
    for (a, b) in plain.iter().zip(&one) {
        assert_close(a, b, 1e-12);
    }
}

#[test]
fn parts_of_cycles_on_the_lane_path_equal_the_plain_stepper_and_do_not_depend_on_the_group() {
    let (p, k, states) = batch(11);
    let (cmds, dists) = scfm_like(&p, k, states.len());
    // Whole cycles, parts that end inside a substep, and one on a reversal's neighbourhood.
    let fractions: Vec<f64> = (0..states.len()).map(|i| [1.0, 0.37, 0.999, 0.5, 0.01][i % 5]).collect();
    let mut fast = states.clone();
    step_each_part(&p, &mut fast, &cmds, &dists, &fractions).unwrap();
    for i in 0..states.len() {
        let mut plain = states[i].clone();
        step_part_of_cycle(&p, &mut plain, &cmds[i], &dists[i], fractions[i]).unwrap();
        assert_close(&plain, &fast[i], 1e-12);
        let mut alone = states[i].clone();
        step_each_part(&p, std::slice::from_mut(&mut alone), &cmds[i..=i], &dists[i..=i], &fractions[i..=i]).unwrap();
        assert_eq!(alone, fast[i], "vehicle {i}");
    }
    let err = step_each_part(&p, &mut fast, &cmds, &dists, &vec![1.5; states.len()]).unwrap_err().to_string();
    assert!(err.contains("fraction = 1.5"), "{err}");
}

#[test]
fn vehicles_of_different_models_step_together_as_each_would_alone() {
    // An environment's randomised vehicles: every lane its own mass, spring gain, damping,
    // inertia and (for some) stroke amplitude, which takes the kernel off the shared timing.
    let (p, k, states) = batch(11);
    let (cmds, dists) = mixed(&p, k, states.len(), p.stroke_omega, 0.5);
    let fractions: Vec<f64> = (0..states.len()).map(|i| [1.0, 0.37, 1.0, 0.8][i % 4]).collect();
    for airflow in [Airflow::Hover, Airflow::Relative] {
        let models: Vec<Params> = (0..states.len())
            .map(|i| {
                let f = i as f64;
                Params {
                    m_body: p.m_body * (0.85 + 0.03 * f),
                    k_rot_gain: 0.9 + 0.02 * f,
                    b_psi: p.b_psi * (0.6 + 0.1 * f),
                    j_pitch: p.j_pitch * (1.1 - 0.02 * f),
                    b_omega: p.b_omega * (0.9 + 0.02 * f),
                    stroke_amplitude: p.stroke_amplitude * if i % 3 == 0 { 1.02 } else { 1.0 },
                    airflow,
                    ..p.clone()
                }
            })
            .collect();
        let refs: Vec<&Params> = models.iter().collect();
        let mut fast = states.clone();
        step_each_model(&refs, &mut fast, &cmds, &dists, &fractions).unwrap();
        for i in 0..states.len() {
            let mut plain = states[i].clone();
            step_part_of_cycle(&models[i], &mut plain, &cmds[i], &dists[i], fractions[i]).unwrap();
            assert_close(&plain, &fast[i], 1e-12);
            let mut alone = states[i].clone();
            let one = i..=i;
            step_each_part(
                &models[i],
                std::slice::from_mut(&mut alone),
                &cmds[one.clone()],
                &dists[one.clone()],
                &fractions[one],
            )
            .unwrap();
            assert_eq!(alone, fast[i], "vehicle {i}, {airflow:?}");
        }
    }
    let mixed_air = [&p, &Params { airflow: Airflow::Relative, ..p.clone() }];
    let err = step_each_model(&mixed_air, &mut states[..2].to_vec(), &cmds[..2], &dists[..2], &[1.0; 2]).unwrap_err();
    assert!(err.to_string().contains("must share their airflow"), "{err}");
}
