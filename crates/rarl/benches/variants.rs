//! What memory variants, domain randomisation, the controller priors and
//! nature's own settings cost:
//! whole training iterations (10000 environment steps per player, the fast
//! preset, single thread), each against its plain counterpart.
//!
//! Run with `cargo bench -p rarl --bench variants`. The two trainers of a
//! pair iterate in turn, and the figure is the median over the turns of the
//! ratio of their times, so that a machine whose speed drifts (a shared
//! host) slows both alike. `VARIANTS_BENCH_REPEATS` sets the number of turns
//! (default 9); `VARIANTS_BENCH_ONLY=text` runs only the lines whose label
//! contains `text`.

use std::time::Instant;

use disturbances::Field;
use dynamics::{EnvConfig, FieldFamilies, Memory, Prior};
use ppo::{PpoConfig, TrainError, Trainer};
use rarl::{NatureConfig, Parametrisation, RarlTrainer};

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Times one call in seconds.
fn seconds(iterate: &mut dyn FnMut() -> Result<(), TrainError>) -> f64 {
    let start = Instant::now();
    iterate().expect("training iterates");
    start.elapsed().as_secs_f64()
}

/// The median time of `plain`'s iterations and the median ratio of
/// `variant`'s to `plain`'s, over `turns` alternating turns after two
/// warm-up iterations each.
fn compare(
    turns: usize,
    plain: &mut dyn FnMut() -> Result<(), TrainError>,
    variant: &mut dyn FnMut() -> Result<(), TrainError>,
) -> (f64, f64) {
    for _ in 0..2 {
        seconds(plain);
        seconds(variant);
    }
    let (mut plain_times, mut ratios) = (Vec::new(), Vec::new());
    for _ in 0..turns {
        let a = seconds(plain);
        let b = seconds(variant);
        plain_times.push(a);
        ratios.push(b / a);
    }
    (median(plain_times), median(ratios))
}

/// Whether the line `label` is to run (`VARIANTS_BENCH_ONLY`).
fn wanted(label: &str) -> bool {
    std::env::var("VARIANTS_BENCH_ONLY").map_or(true, |only| label.contains(only.as_str()))
}

fn main() {
    let turns: usize = std::env::var("VARIANTS_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(9);
    let config = PpoConfig {
        iterations: 1000,
        ..PpoConfig::fast()
    };
    println!(
        "cost of a training iteration against its plain counterpart (median of {turns} alternating turns), single thread:"
    );

    let swirl = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
    let ppo = |env: EnvConfig| Trainer::new(env, config.clone()).unwrap();
    for (label, env) in [
        (
            "PPO, memory s_{n-1}       ",
            EnvConfig {
                memory: Memory::State,
                ..swirl.clone()
            },
        ),
        (
            "PPO, memory state_action  ",
            EnvConfig {
                memory: Memory::History(1),
                ..swirl.clone()
            },
        ),
        (
            "PPO, memory history4      ",
            EnvConfig {
                memory: Memory::History(4),
                ..swirl.clone()
            },
        ),
        (
            "PPO, memory estimate      ",
            EnvConfig {
                memory: Memory::Estimate,
                ..swirl.clone()
            },
        ),
        (
            "PPO, domain randomisation ",
            EnvConfig {
                randomized_disturbance: Some(FieldFamilies::default()),
                ..swirl.clone()
            },
        ),
    ] {
        if !wanted(label) {
            continue;
        }
        let mut plain = ppo(swirl.clone());
        let mut variant = ppo(env);
        let (base, ratio) = compare(turns, &mut || plain.iterate().map(drop), &mut || {
            variant.iterate().map(drop)
        });
        println!(
            "{label}{:+5.1} %   (plain PPO on the swirl: {base:.4} s)",
            100.0 * (ratio - 1.0)
        );
    }

    // The environment alone: 200 steps of 10000 environments, observations
    // written each step, as a rollout does.
    let env_steps = |env: EnvConfig| {
        let mut batch = dynamics::BatchEnv::new(env, 10_000, 0).unwrap();
        let actions: Vec<f32> = (0..20_000).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut observations = vec![0.0f32; 10_000 * batch.obs_dim()];
        move || {
            for _ in 0..200 {
                batch.observations_into(&mut observations);
                batch.step(&actions);
            }
            Ok(())
        }
    };
    // Each controller as a prior, against the memory it steers by (the
    // estimate, or three steps of history): what residual learning adds to a
    // step and to an iteration.
    // The swirl priors also with a plan followed for 16 steps
    // (`replan_every`), and the turning one made again where its swirl
    // stops fitting too (`replan_on_misfit`).
    for (name, prior, memory, (replan_every, replan_on_misfit)) in [
        (
            "compensator",
            Prior::Compensator,
            Memory::Estimate,
            (1, false),
        ),
        (
            "intercept  ",
            Prior::Intercept,
            Memory::Estimate,
            (1, false),
        ),
        (
            "path       ",
            Prior::InterceptPath,
            Memory::History(3),
            (1, false),
        ),
        (
            "swirl      ",
            Prior::InterceptSwirl,
            Memory::History(3),
            (1, false),
        ),
        (
            "swirl turn ",
            Prior::InterceptSwirlTurning,
            Memory::History(3),
            (1, false),
        ),
        (
            "swirl, replan 16",
            Prior::InterceptSwirl,
            Memory::History(3),
            (16, false),
        ),
        (
            "swirl turn, replan 16",
            Prior::InterceptSwirlTurning,
            Memory::History(3),
            (16, false),
        ),
        (
            "swirl turn, replan 16 or misfit",
            Prior::InterceptSwirlTurning,
            Memory::History(3),
            (16, true),
        ),
        (
            "swirl turn, replan 32 or misfit",
            Prior::InterceptSwirlTurning,
            Memory::History(3),
            (32, true),
        ),
        (
            "swirl turn, replan 101 or misfit",
            Prior::InterceptSwirlTurning,
            Memory::History(3),
            (dynamics::MAX_REPLAN_EVERY, true),
        ),
    ] {
        if !wanted(name) {
            continue;
        }
        let remembering = EnvConfig {
            memory,
            ..swirl.clone()
        };
        let residual = EnvConfig {
            prior,
            replan_every,
            replan_on_misfit,
            ..remembering.clone()
        };
        let mut plain = ppo(remembering.clone());
        let mut variant = ppo(residual.clone());
        let (base, ratio) = compare(turns, &mut || plain.iterate().map(drop), &mut || {
            variant.iterate().map(drop)
        });
        println!(
            "PPO, {name} prior    {:+5.1} %   (PPO with memory {memory}: {base:.4} s)",
            100.0 * (ratio - 1.0)
        );
        let (base, ratio) = compare(
            turns,
            &mut env_steps(remembering.clone()),
            &mut env_steps(residual),
        );
        println!(
            "env. alone, {name} prior {:+5.1} %   (2 M steps with memory {memory}: {base:.4} s)",
            100.0 * (ratio - 1.0)
        );
    }
    for (label, memory) in [
        ("env. alone, state_action    ", Memory::History(1)),
        ("env. alone, history4        ", Memory::History(4)),
        ("env. alone, estimate        ", Memory::Estimate),
    ] {
        if !wanted(label) {
            continue;
        }
        let mut plain = env_steps(swirl.clone());
        let mut variant = env_steps(EnvConfig {
            memory,
            ..swirl.clone()
        });
        let (base, ratio) = compare(turns, &mut plain, &mut variant);
        println!(
            "{label}{:+5.1} %   (2 M steps without memory: {base:.4} s)",
            100.0 * (ratio - 1.0)
        );
    }

    let own = NatureConfig {
        parametrisation: Parametrisation::Angle,
        persistence: 0.9,
        budget_warmup: 150,
        ..NatureConfig::default()
    };
    let memory = |memory| EnvConfig {
        memory,
        ..EnvConfig::default()
    };
    for (label, env, nature) in [
        (
            "robust, angle persistent nature  ",
            memory(Memory::State),
            own.clone(),
        ),
        (
            "robust, the same, state_action   ",
            memory(Memory::History(1)),
            own.clone(),
        ),
    ] {
        if !wanted(label) {
            continue;
        }
        let mut plain = RarlTrainer::new(memory(Memory::State), config.clone()).unwrap();
        let mut variant = RarlTrainer::with_nature(env, config.clone(), Some(nature)).unwrap();
        let (base, ratio) = compare(turns, &mut || plain.iterate().map(drop), &mut || {
            variant.iterate().map(drop)
        });
        println!(
            "{label}{:+5.1} %   (the paper's robust training, memory s: {base:.4} s)",
            100.0 * (ratio - 1.0)
        );
    }
}
