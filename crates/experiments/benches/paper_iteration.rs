//! Whole training iterations of the paper profile, as its sweep runs them.
//!
//! `cargo bench -p experiments --bench paper_iteration -- JOB TARGET_KL N`
//! reads the training config of `results/paper/jobs/JOB.json` (say
//! `ppo-swirl-seed7` or `robust-seed7`), sets the KL early stop's
//! `target_kl` (1e-30 stops after the first policy step, as most late
//! iterations of the sweep do; 1e30 never stops: all 80), trains `N`
//! iterations from the start and prints the median seconds of the
//! iterations after the first (rollout and update of every player).
//! `bench/ab.py` runs two builds of it in alternating rounds.

use std::path::Path;
use std::time::Instant;

use experiments::{Algo, TrainConfig};
use ppo::{Trainer, Update};
use rarl::RarlTrainer;

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let [job, kl, n] = args.as_slice() else {
        eprintln!("usage: paper_iteration JOB TARGET_KL N (see the file's notes)");
        std::process::exit(2);
    };
    let (kl, n): (f64, usize) = (
        kl.parse().expect("TARGET_KL is a number"),
        n.parse().expect("N is a whole number"),
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = root.join(format!("results/paper/jobs/{job}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let result: serde_json::Value = serde_json::from_str(&text).expect("a job result is JSON");
    let mut config: TrainConfig =
        serde_json::from_value(result["config"].clone()).expect("a job result holds its config");
    match &mut config.ppo.update {
        Update::SpinningUp { target_kl, .. } => *target_kl = kl,
        Update::Minibatch { .. } => panic!("{job}: not a Spinning Up job"),
    }
    let mut iterate: Box<dyn FnMut() -> u32> = match config.algo {
        Algo::Ppo => {
            let mut trainer = Trainer::new(config.env.clone(), config.ppo.clone()).unwrap();
            Box::new(move || trainer.iterate().unwrap().policy_steps)
        }
        Algo::Rarl => {
            let mut trainer =
                RarlTrainer::with_nature(config.env.clone(), config.ppo.clone(), config.nature)
                    .unwrap();
            Box::new(move || {
                let [vehicle, nature] = trainer.iterate().unwrap();
                vehicle.policy_steps + nature.policy_steps
            })
        }
    };
    let mut seconds = Vec::new();
    let mut steps = Vec::new();
    for _ in 0..n.max(2) {
        let start = Instant::now();
        steps.push(iterate());
        seconds.push(start.elapsed().as_secs_f64());
    }
    let mut timed = seconds[1..].to_vec();
    timed.sort_by(f64::total_cmp);
    println!(
        "{job}, target_kl {kl:e}: median {:.1} ms over {} iterations after the first (policy steps of all players: {steps:?})",
        timed[timed.len() / 2] * 1e3,
        timed.len()
    );
}
