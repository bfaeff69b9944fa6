//! `flapmav-client`: flies a world of a flapmav server from Rust and prints what it sees.
//!
//! ```text
//! flapmav-client [--address 127.0.0.1:50051] [--task FlapMAV-Hover-v4] [--num-envs 4] [--seed 0] [--steps 20] [--quiet]
//! ```
//!
//! It creates a world (`task`, `num_envs`, `seed`), joins it, takes the step that starts the
//! sequence, then `steps` steps with the actions of `flapmav_client::pattern`, and leaves
//! and destroys the world. Each step prints lines `<name> <step> <values...>` for the
//! observation, the reward and the two flags, in Rust's shortest round-trip form, so that
//! a reader can compare them bit for bit (`--quiet`: not those), and a last line gives the
//! median and 99th percentile of the Steps' round trips. `$FLAPMAV_SERVER_TOKEN`, if set,
//! is sent as the token.

use std::collections::HashMap;
use std::process::ExitCode;
use std::time::Duration;

use flapmav_client::{int64, pattern, string, Client, Error};

const SHOWN: [&str; 4] = ["observation", "reward", "terminated", "truncated"];

struct Args {
    address: String,
    task: String,
    num_envs: i64,
    seed: i64,
    steps: usize,
    quiet: bool,
}

fn parse() -> Result<Args, String> {
    let mut args = Args {
        address: "127.0.0.1:50051".into(),
        task: "FlapMAV-Hover-v4".into(),
        num_envs: 4,
        seed: 0,
        steps: 20,
        quiet: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "--quiet" {
            args.quiet = true;
            continue;
        }
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let number = |v: &str| v.parse::<i64>().map_err(|_| format!("{flag} = {v:?} is not a whole number"));
        match flag.as_str() {
            "--address" => args.address = value,
            "--task" => args.task = value,
            "--num-envs" => args.num_envs = number(&value)?,
            "--seed" => args.seed = number(&value)?,
            "--steps" => {
                args.steps = usize::try_from(number(&value)?).map_err(|_| format!("--steps = {value} is below 0"))?
            }
            other => return Err(format!("unknown flag {other}")),
        }
    }
    Ok(args)
}

fn show(step: usize, seen: &HashMap<String, flapmav_client::Observation>) {
    for name in SHOWN {
        if let Some(o) = seen.get(name) {
            let values: Vec<String> = match o.dtype {
                "float32" => o.values.iter().map(|v| format!("{:?}", *v as f32)).collect(),
                _ => o.values.iter().map(|v| format!("{v:?}")).collect(),
            };
            println!("{name} {step} {}", values.join(" "));
        }
    }
}

async fn fly(args: Args) -> Result<(), Error> {
    let token = std::env::var("FLAPMAV_SERVER_TOKEN").ok();
    let mut client =
        Client::connect(&format!("http://{}", args.address), Duration::from_secs(30), token.as_deref()).await?;
    let settings = HashMap::from([
        ("task".to_string(), string(&args.task)),
        ("num_envs".to_string(), int64(args.num_envs)),
        ("seed".to_string(), int64(args.seed)),
    ]);
    let world = client.create_world(settings).await?;
    client.join_world(&world).await?;
    println!("world {world} action {:?}", client.action_shape);
    show(0, &client.step(None, &SHOWN).await?);
    let mut latencies = Vec::with_capacity(args.steps);
    for k in 1..=args.steps {
        let action = pattern(k, &client.action_shape);
        let started = std::time::Instant::now();
        let seen = client.step(Some(action), &SHOWN).await?;
        latencies.push(started.elapsed().as_secs_f64() * 1e3);
        if !args.quiet {
            show(k, &seen);
        }
    }
    if !latencies.is_empty() {
        latencies.sort_by(f64::total_cmp);
        let at = |q: f64| latencies[((latencies.len() - 1) as f64 * q).round() as usize];
        let total: f64 = latencies.iter().sum();
        println!("latency_ms p50 {:.4} p99 {:.4} total {:.3} steps {}", at(0.5), at(0.99), total, latencies.len());
    }
    client.leave_and_destroy(&world).await?;
    println!("destroyed {world}");
    Ok(())
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("flapmav-client: error: {e}");
            return ExitCode::from(2);
        }
    };
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("a tokio runtime");
    match runtime.block_on(fly(args)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("flapmav-client: error: {e}");
            ExitCode::from(1)
        }
    }
}
