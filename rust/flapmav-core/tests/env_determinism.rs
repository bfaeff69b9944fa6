//! The RL batch through its public API: the baselines fly through it, the numbers do not
//! depend on the thread count, and misuse is an error.

use flapmav_core::control::FlightConfig;
use flapmav_core::env::{Autoreset, BatchEnv, EnvConfig, StepInfo, StepOut, Task, OBS_DIM};
use flapmav_core::Params;

fn env(n: usize, autoreset: Autoreset, cfg: EnvConfig) -> BatchEnv {
    BatchEnv::new(Params::default(), FlightConfig::default(), cfg, n, autoreset).unwrap()
}

/// The caller's buffers of one step.
struct Buffers {
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    info: Vec<StepInfo>,
}

impl Buffers {
    fn new(n: usize) -> Self {
        Buffers {
            obs: vec![0.0; n * OBS_DIM],
            final_obs: vec![0.0; n * OBS_DIM],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            info: vec![StepInfo::default(); n],
        }
    }

    fn out(&mut self) -> StepOut<'_> {
        StepOut {
            obs: &mut self.obs,
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            info: &mut self.info,
            final_obs: &mut self.final_obs,
        }
    }
}

#[test]
fn the_mim_baseline_through_the_env_hovers() {
    let mut e = env(2, Autoreset::Disabled, EnvConfig::default());
    let mut b = Buffers::new(2);
    e.reset(&[Some(1), Some(2)], &mut b.obs).unwrap();
    let mim = e.baseline("mim").unwrap();
    let mut actions = vec![0.0f32; 10];
    let mut total = 0.0;
    for _ in 0..25 {
        e.baseline_actions(mim.as_ref(), &b.obs.clone(), &mut actions).unwrap();
        e.step(&actions, b.out(), 1).unwrap();
        assert!(!b.terminated[0] && !b.terminated[1]);
        total += b.reward[0];
    }
    assert!(b.info[0].tracking_error_m < 0.03, "{:?}", b.info[0]);
    // Alive 2, energy about -0.5, tracking a little: about 1.4 a step.
    assert!(total > 30.0, "{total}");
}

#[test]
fn thread_count_does_not_change_results() {
    let cfg = EnvConfig { task: Task::of("RandomWaypoints"), gust_force_N: 1e-3, ..EnvConfig::default() };
    // More environments than one thread takes (32), so that 2 and 3 threads split them.
    let n = 70;
    let run = |threads| {
        let mut e = env(n, Autoreset::SameStep, cfg.clone());
        let mut b = Buffers::new(n);
        e.reset(&(0..n as u64).map(|i| Some(40 + i)).collect::<Vec<_>>(), &mut b.obs).unwrap();
        let actions: Vec<f32> = (0..5 * n).map(|k| ((k as f32) * 0.37).sin() * 0.3).collect();
        for _ in 0..10 {
            e.step(&actions, b.out(), threads).unwrap();
        }
        (b.obs, b.reward, b.info)
    };
    let one = run(1);
    assert_eq!(run(2), one);
    assert_eq!(run(3), one);
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let run = |seed| {
        let mut e = env(1, Autoreset::Disabled, EnvConfig { disturbance_force_N: 1e-3, ..EnvConfig::default() });
        let mut b = Buffers::new(1);
        e.reset(&[Some(seed)], &mut b.obs).unwrap();
        e.step(&[0.1, -0.1, 0.0, 0.2, 0.0], b.out(), 0).unwrap();
        (b.obs, b.reward)
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn misuse_is_an_error() {
    let mut e = env(1, Autoreset::Disabled, EnvConfig::default());
    let mut b = Buffers::new(1);
    assert!(e.step(&[0.0; 5], b.out(), 1).unwrap_err().to_string().contains("reset"));
    e.reset(&[Some(0)], &mut b.obs).unwrap();
    let err = e.step(&[0.0, 1.5, 0.0, 0.0, 0.0], b.out(), 1).unwrap_err().to_string();
    assert!(err.starts_with("action[0].1 = 1.5"), "{err}");
    assert!(e.state(1).is_err() && e.duration(1).is_err());
    assert!(e.baseline("pid").err().expect("no such controller").to_string().contains("\"mim\", \"scfm\""));
}
