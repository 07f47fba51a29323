//! Environment steps per second of the batched environment, single thread.
//!
//! `cargo bench -p experiments --bench env [-- FIELD...]` prints, for each
//! paper disturbance (and the zero field, or only those named), the steps per
//! second of `BatchEnv` at N = 10000: stepping alone under fixed actions; the
//! whole loop of the paper's baseline policy as the authors compute it (write
//! observations, θ = atan2(−y, −x), (cos θ, sin θ), step), through
//! `experiments::Baseline`; and the same policy written as the unit vector
//! (−x, −y)/r with the C library's `hypot`, which skips the trigonometry
//! (a few ulps from the first, so evaluation keeps the authors' form).

use std::hint::black_box;
use std::time::Instant;

use disturbances::{Field, PAPER_DISTURBANCES};
use dynamics::{BatchEnv, EnvConfig};
use experiments::{Baseline, Policy};

const N_ENVS: usize = 10_000;
const STEPS_PER_SAMPLE: usize = 200;
const SAMPLES: usize = 7;

/// The median over `SAMPLES` runs of `STEPS_PER_SAMPLE` batch steps, in
/// environment steps per second.
fn steps_per_second(mut run_steps: impl FnMut(usize)) -> f64 {
    run_steps(STEPS_PER_SAMPLE / 4); // warm up
    let mut rates: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let start = Instant::now();
            run_steps(STEPS_PER_SAMPLE);
            (N_ENVS * STEPS_PER_SAMPLE) as f64 / start.elapsed().as_secs_f64()
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    rates[SAMPLES / 2]
}

fn main() {
    println!(
        "BatchEnv, N = {N_ENVS}, single thread, median of {SAMPLES} x {STEPS_PER_SAMPLE} steps"
    );
    println!("M environment steps per second:");
    println!(
        "{:<12} {:>12} {:>22} {:>24}",
        "disturbance", "step alone", "baseline, atan2 form", "baseline, vector form"
    );
    // `cargo bench -p experiments --bench env -- swirl` times the swirl alone.
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let names = PAPER_DISTURBANCES.iter().copied().chain(["zero"]);
    for name in names.filter(|name| only.is_empty() || only.iter().any(|o| o == name)) {
        let config = EnvConfig::with_disturbance(Field::named(name).unwrap());
        let obs_dim = config.obs_dim();

        let mut batch = BatchEnv::new(config.clone(), N_ENVS, 0).unwrap();
        let fixed_actions: Vec<f64> = (0..N_ENVS)
            .flat_map(|i| [(i as f64).cos(), (i as f64).sin()])
            .collect();
        let alone = steps_per_second(|steps| {
            for _ in 0..steps {
                batch.step(black_box(&fixed_actions));
            }
        });

        let mut batch = BatchEnv::new(config, N_ENVS, 0).unwrap();
        let mut observations = vec![0.0f64; N_ENVS * obs_dim];
        let mut actions = vec![0.0f64; N_ENVS * 2];
        let mut policy = Baseline;
        let with_policy = steps_per_second(|steps| {
            for _ in 0..steps {
                batch.observations_into(&mut observations);
                policy.act(&observations, obs_dim, &mut actions);
                batch.step(&actions);
            }
        });
        let vector_form = steps_per_second(|steps| {
            for _ in 0..steps {
                batch.observations_into(&mut observations);
                for (obs, action) in observations
                    .chunks_exact(obs_dim)
                    .zip(actions.chunks_exact_mut(2))
                {
                    let r = obs[0].hypot(obs[1]);
                    action.copy_from_slice(&[-obs[0] / r, -obs[1] / r]);
                }
                batch.step(&actions);
            }
        });
        println!(
            "{name:<12} {:>12.1} {:>22.1} {:>24.1}",
            alone / 1e6,
            with_policy / 1e6,
            vector_form / 1e6
        );
    }
}
