//! Single-thread timings of whole PPO iterations (10000 environment steps
//! each) on the swirl disturbance, in both update modes, next to the ratios to
//! the references it is measured against.
//!
//! Run with `cargo bench -p ppo`. Each figure is the median of repeated
//! iterations, taken after a few warm-up iterations of real training (a fresh
//! network's KL behaves differently). Rollout and update are timed apart around
//! [`Learner::collect`] and [`Learner::learn`].
//!
//! The spinning-up update stops its policy steps early on the KL, so its time
//! depends on how far training has gone; the bench also times the same update
//! with the early stop disabled, all 80 policy and 80 value steps, the worst
//! case, and with the policy steps stopped before the first (0 + 80), the
//! other end; `bench/authors_equal_work.py` times the authors' code at the
//! same two ends, so the two can be compared at equal work. Compat mode (the
//! authors' bookkeeping) is timed as it trains. GFLOP/s counts the matrix products only: a forward pass is
//! `2 n (in·h + h·h + h·out)` per network, a backward pass about twice that.
//!
//! `PPO_BENCH_REPEATS` sets the number of timed iterations (default 7). On a
//! shared machine run it while nothing else does: the figures are wall times.
//! Ratios to the authors' code and to SB3 are printed only against figures
//! timed in the same run, passed in as `REF_AUTHORS_ALL_S`,
//! `REF_AUTHORS_NONE_S` and `REF_SB3_STEPS_PER_S`: `bench/compare.sh` times
//! the references and runs this bench right after. `PPO_BENCH_ONLY=minibatch`
//! times the fast minibatch mode alone, for that script's rounds
//! alternating with SB3, and `PPO_BENCH_ONLY=authors` the authors' protocol
//! at both pinned ends alone, for its rounds alternating with their code.

use std::time::Instant;

use disturbances::Field;
use dynamics::{BatchEnv, EnvConfig};
use nn::{Graph, MseBuffers};
use ppo::{
    Batch, Compat, EpisodeTracker, Learner, PpoConfig, Rollout, Update, derive_seed, policy_loss,
    seed_purpose, value_backward,
};

/// Warm-up iterations of real training before anything is timed.
const WARM_UP: usize = 3;

/// The FLOP rate the update's floor is computed at: about one core's peak on
/// the AVX-512 machine this bench was first run on (an AVX2-only core peaks
/// at about half of it, so its floor is about twice as long).
const FLOOR_GFLOP_PER_SECOND: f64 = 150.0;

/// The authors' protocol's average work at full length: policy steps per
/// epoch before the KL stop, averaged over the 3 compat-mode seeds of the
/// full-length swirl column (0.2, 11.7 and 0.3; `results/paper-swirl-authors/`,
/// 2000 epochs each, and the README's table of that column).
const AUTHORS_MEAN_POLICY_STEPS: f64 = 4.1;

/// A same-run reference figure from the environment (`bench/compare.sh`
/// times the references and passes them in), if given.
fn reference(name: &str) -> Option<f64> {
    let value = std::env::var(name).ok()?;
    match value.parse::<f64>() {
        Ok(v) if v > 0.0 => Some(v),
        _ => panic!("{name} = {value:?} is not a positive number"),
    }
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// The median wall time of `f` in seconds over `repeats` runs, after one
/// warm-up run.
fn median_seconds(repeats: usize, mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..repeats)
            .map(|_| {
                let start = Instant::now();
                f();
                start.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Matrix-product FLOPs of one forward pass of `n` rows through `sizes`.
fn forward_flops(n: usize, sizes: &[usize]) -> f64 {
    sizes
        .windows(2)
        .map(|w| 2.0 * (n * w[0] * w[1]) as f64)
        .sum()
}

/// A learner with its environment, as [`ppo::Trainer`] builds them, driven
/// through [`Learner::collect`] and [`Learner::learn`] so each can be timed.
struct Run {
    config: PpoConfig,
    env: BatchEnv,
    tracker: EpisodeTracker,
    learner: Learner,
    iteration: u32,
}

/// One iteration's figures.
struct Iteration {
    rollout: f64,
    update: f64,
    policy_steps: u32,
    approx_kl: f64,
}

impl Run {
    fn new(env_config: &EnvConfig, config: PpoConfig) -> Run {
        config.validate().unwrap();
        let env = BatchEnv::new(
            env_config.clone(),
            config.n_envs,
            derive_seed(config.seed, seed_purpose::ENV),
        )
        .unwrap();
        Run {
            learner: Learner::new(env_config.obs_dim(), ppo::ACT_DIM, &config, config.seed),
            tracker: EpisodeTracker::new(config.n_envs),
            env,
            config,
            iteration: 0,
        }
    }

    fn collect(&mut self) -> (Rollout, f64) {
        let start = Instant::now();
        let rollout = self
            .learner
            .collect(&mut self.env, &mut self.tracker, &self.config);
        (rollout, start.elapsed().as_secs_f64())
    }

    fn iterate(&mut self) -> Iteration {
        let (rollout, rollout_seconds) = self.collect();
        let start = Instant::now();
        let info = self
            .learner
            .learn(&rollout, &self.config, self.iteration)
            .unwrap();
        let update = start.elapsed().as_secs_f64();
        self.iteration += 1;
        Iteration {
            rollout: rollout_seconds,
            update,
            policy_steps: info.update.policy_steps,
            approx_kl: info.update.policy.approx_kl,
        }
    }

    /// Warms up, then times `repeats` iterations of real training.
    fn time_iterations(&mut self, repeats: usize) -> Vec<Iteration> {
        for _ in 0..WARM_UP {
            self.iterate();
        }
        (0..repeats).map(|_| self.iterate()).collect()
    }

    /// The full-batch training batch of a rollout, as [`Learner::learn`]
    /// builds it (for timing single steps on real data).
    fn batch(&self, rollout: &Rollout) -> Batch {
        Learner::batch(rollout, &self.config).0
    }
}

/// Median seconds of one policy step and one value step (loss, backward,
/// Adam; no gradient clipping) on `batch`, on a copy of `learner`.
fn step_seconds(learner: &Learner, batch: &Batch, clip_coef: f64, repeats: usize) -> (f64, f64) {
    let mut learner = learner.clone();
    let mut g = Graph::new();
    let policy = median_seconds(repeats, || {
        g.reset();
        let (loss, _) = policy_loss(&g, &learner.agent, batch, clip_coef, 0.0);
        learner.agent.pi_params.zero_grad();
        g.backward(loss, &mut learner.agent.pi_params);
        learner.optimizers.pi.step(&mut learner.agent.pi_params);
    });
    let mut buffers = MseBuffers::new();
    let value = median_seconds(repeats, || {
        learner.agent.v_params.zero_grad();
        value_backward(&mut learner.agent, batch, &mut buffers);
        learner.optimizers.v.step(&mut learner.agent.v_params);
    });
    (policy, value)
}

/// The authors' protocol (the spinning-up preset, one environment) timed as it
/// trains, then with the KL stop pinned at either end of the work an epoch
/// can take, on one trained learner's rollout.
struct AuthorsProtocol {
    /// The run, after its timed iterations.
    run: Run,
    /// A rollout of the trained learner.
    rollout: Rollout,
    /// The trained learner.
    trained: Learner,
    /// Median seconds of a rollout and of an update, as it trains.
    su_rollout: f64,
    su_update: f64,
    /// Policy steps run in each timed iteration, and the median approx-KL.
    su_steps: Vec<u32>,
    su_kl: f64,
    /// Median seconds of an update with every policy step (never stopped),
    /// and with none (stopped before the first).
    worst_update: f64,
    value_only_update: f64,
}

/// The policy and value steps per iteration of a spinning-up config.
fn spinning_up_steps(config: &PpoConfig) -> (u32, u32) {
    let Update::SpinningUp {
        pi_iters, v_iters, ..
    } = config.update
    else {
        unreachable!("the spinning-up preset updates in spinning-up mode")
    };
    (pi_iters, v_iters)
}

fn time_authors_protocol(env_config: &EnvConfig, repeats: usize) -> AuthorsProtocol {
    let spinning_up = PpoConfig::spinning_up();
    let (pi_iters, v_iters) = spinning_up_steps(&spinning_up);
    let mut run = Run::new(env_config, spinning_up.clone());
    let timed = run.time_iterations(repeats);
    let su_rollout = median(timed.iter().map(|i| i.rollout).collect());
    let su_update = median(timed.iter().map(|i| i.update).collect());
    let su_steps: Vec<u32> = timed.iter().map(|i| i.policy_steps).collect();
    let su_kl = median(timed.iter().map(|i| i.approx_kl).collect());

    // The same update on one trained learner's rollout with the KL stop
    // pinned at either end of the work an epoch can take: never (all
    // pi_iters + v_iters steps), and before the first policy step (as in most
    // of the authors' epochs; only the value steps run).
    let (rollout, _) = run.collect();
    let trained = run.learner.clone();
    let worst_repeats = repeats.clamp(1, 3);
    let pinned_update = |target_kl: f64, policy_steps: u32| {
        let pinned = PpoConfig {
            update: Update::SpinningUp {
                pi_iters,
                v_iters,
                target_kl,
            },
            ..spinning_up.clone()
        };
        median_seconds(worst_repeats, || {
            let mut learner = trained.clone();
            let info = learner.learn(&rollout, &pinned, run.iteration).unwrap();
            assert_eq!(info.update.policy_steps, policy_steps);
        })
    };
    let worst_update = pinned_update(1e30, pi_iters);
    let value_only_update = pinned_update(-1.0, 0);
    AuthorsProtocol {
        run,
        rollout,
        trained,
        su_rollout,
        su_update,
        su_steps,
        su_kl,
        worst_update,
        value_only_update,
    }
}

/// The fast minibatch mode trained for `repeats` timed iterations after the
/// warm-up: the run, its iterations, and its median environment steps per
/// second including learning.
fn time_fast(env_config: &EnvConfig, repeats: usize) -> (Run, Vec<Iteration>, f64) {
    let fast = PpoConfig::fast();
    let mut run = Run::new(env_config, fast.clone());
    let timed = run.time_iterations(repeats);
    let total = median(timed.iter().map(|i| i.rollout + i.update).collect());
    (run, timed, fast.batch_size() as f64 / total)
}

fn main() {
    let repeats = std::env::var("PPO_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let env_config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
    if std::env::var("PPO_BENCH_ONLY").as_deref() == Ok("minibatch") {
        // One round of bench/compare.sh's alternation with SB3.
        let (_, _, rate) = time_fast(&env_config, repeats);
        println!("minibatch mode including learning: {rate:.0} env steps/s");
        return;
    }
    if std::env::var("PPO_BENCH_ONLY").as_deref() == Ok("authors") {
        // One round of bench/compare.sh's alternation with the authors' code.
        let timed = time_authors_protocol(&env_config, repeats);
        let (pi_iters, v_iters) = spinning_up_steps(&PpoConfig::spinning_up());
        println!(
            "authors' protocol per epoch, ours: all {pi_iters}+{v_iters} steps {:.3} s, 0+{v_iters} steps {:.3} s, their average work {AUTHORS_MEAN_POLICY_STEPS} of {pi_iters} policy steps",
            timed.su_rollout + timed.worst_update,
            timed.su_rollout + timed.value_only_update
        );
        return;
    }
    let obs_dim = env_config.obs_dim();
    println!(
        "ppo benchmark: one thread, f32, swirl, {obs_dim} observations, median of {repeats} iterations after {WARM_UP} of warm-up"
    );

    // The authors' protocol.
    let spinning_up = PpoConfig::spinning_up();
    let (pi_iters, v_iters) = spinning_up_steps(&spinning_up);
    let authors = time_authors_protocol(&env_config, repeats);

    // The authors' protocol as their code runs it (compat mode): the same
    // preset with the clipped action stored beside the unclipped
    // log-probability, which makes the KL stop fire early, as in their runs.
    let authors_mode = PpoConfig {
        compat: Compat::Authors,
        ..spinning_up.clone()
    };
    let timed = Run::new(&env_config, authors_mode).time_iterations(repeats);
    let compat_rollout = median(timed.iter().map(|i| i.rollout).collect());
    let compat_update = median(timed.iter().map(|i| i.update).collect());
    let compat_steps: Vec<u32> = timed.iter().map(|i| i.policy_steps).collect();

    let batch = authors.run.batch(&authors.rollout);
    let (policy_step, value_step) = step_seconds(
        &authors.trained,
        &batch,
        spinning_up.clip_coef,
        repeats.max(5),
    );

    // The CleanRL/SB3-style minibatch mode.
    let fast = PpoConfig::fast();
    let Update::Minibatch {
        epochs,
        minibatches,
        ..
    } = fast.update
    else {
        unreachable!("the fast preset updates in minibatch mode")
    };
    let (mut run, timed, mb_rate) = time_fast(&env_config, repeats);
    let mb_rollout = median(timed.iter().map(|i| i.rollout).collect());
    let mb_update = median(timed.iter().map(|i| i.update).collect());
    let (rollout, _) = run.collect();
    let minibatch = run
        .batch(&rollout)
        .gather(&(0..fast.batch_size() / minibatches).collect::<Vec<_>>());
    let (mb_policy_step, mb_value_step) =
        step_seconds(&run.learner, &minibatch, fast.clip_coef, repeats.max(5) * 4);

    // FLOPs of the full spinning-up update, all steps run.
    let n = spinning_up.batch_size();
    let hidden = &spinning_up.hidden_sizes;
    let sizes = |out: usize| {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(out);
        sizes
    };
    let policy_flops = 3.0 * forward_flops(n, &sizes(2));
    let value_flops = 3.0 * forward_flops(n, &sizes(1));
    let update_flops = f64::from(pi_iters) * policy_flops + f64::from(v_iters) * value_flops;
    let gflops = |flops: f64, seconds: f64| flops / seconds / 1e9;

    let floor = update_flops / (FLOOR_GFLOP_PER_SECOND * 1e9);
    println!("\nseconds per 10000-step iteration     rollout    update     total   env steps/s");
    let row = |name: &str, rollout: f64, update: f64| {
        println!(
            "{name:<34} {rollout:>9.3} {update:>9.3} {:>9.3} {:>13.0}",
            rollout + update,
            10_000.0 / (rollout + update)
        );
    };
    row(
        &format!("spinning-up, KL stop (1 x {})", spinning_up.n_steps),
        authors.su_rollout,
        authors.su_update,
    );
    row(
        &format!("compat authors (1 x {})", spinning_up.n_steps),
        compat_rollout,
        compat_update,
    );
    row(
        &format!("spinning-up, all {pi_iters}+{v_iters} steps"),
        authors.su_rollout,
        authors.worst_update,
    );
    row(
        &format!("spinning-up, 0+{v_iters} steps"),
        authors.su_rollout,
        authors.value_only_update,
    );
    row(
        &format!(
            "minibatch ({} x {}, {epochs} x {minibatches})",
            fast.n_envs, fast.n_steps
        ),
        mb_rollout,
        mb_update,
    );
    println!(
        "  {:<32} {:>9} {:>9.3} {:>9} {:>13}",
        format!("floor, {FLOOR_GFLOP_PER_SECOND:.0} GFLOP/s"),
        "",
        floor,
        "",
        ""
    );

    println!(
        "\nspinning-up policy steps run per iteration (of {pi_iters}, KL stop at 1.5 x target): {:?}, median approx-KL at the stop {:.4}",
        authors.su_steps, authors.su_kl
    );
    println!("compat authors policy steps run per iteration: {compat_steps:?}");
    println!(
        "spinning-up update, all steps: {:.1} GFLOP in {:.3} s = {:.1} GFLOP/s (floor {FLOOR_GFLOP_PER_SECOND:.0})",
        update_flops / 1e9,
        authors.worst_update,
        gflops(update_flops, authors.worst_update),
    );

    // Ratios against references timed in the same run, when given.
    println!("\nagainst references timed in the same run (bench/compare.sh passes them in):");
    let ours_all = authors.su_rollout + authors.worst_update;
    let ours_none = authors.su_rollout + authors.value_only_update;
    match (
        reference("REF_AUTHORS_ALL_S"),
        reference("REF_AUTHORS_NONE_S"),
    ) {
        (Some(all), Some(none)) => {
            // An epoch's time is linear in its policy steps, on both sides.
            let at = |ours: bool, steps: f64| {
                let (a, b) = if ours {
                    (ours_none, ours_all)
                } else {
                    (none, all)
                };
                a + (b - a) * steps / f64::from(pi_iters)
            };
            let steps = AUTHORS_MEAN_POLICY_STEPS;
            println!(
                "  authors' protocol per epoch: {:.2}x their code with every policy step ({ours_all:.3} s vs {all:.3} s), {:.2}x with none ({ours_none:.3} s vs {none:.3} s), {:.2}x at their protocol's average of {steps} policy steps ({:.3} s vs {:.3} s)",
                all / ours_all,
                none / ours_none,
                at(false, steps) / at(true, steps),
                at(true, steps),
                at(false, steps),
            );
        }
        _ => println!(
            "  authors' code: not given (REF_AUTHORS_ALL_S and REF_AUTHORS_NONE_S, seconds per epoch from bench/authors_equal_work.py)"
        ),
    }
    match reference("REF_SB3_STEPS_PER_S") {
        Some(sb3) => println!(
            "  minibatch mode including learning: {mb_rate:.0} env steps/s, {:.2}x SB3's {sb3:.0} (10 envs x 1000 steps, 10 epochs of minibatch 1000)",
            mb_rate / sb3
        ),
        None => println!(
            "  SB3: not given (REF_SB3_STEPS_PER_S, steady steps/s from ../shared/bench/bench_ppo.py --configs 10x1000_bs1000); ours {mb_rate:.0} env steps/s"
        ),
    }

    println!("\none step (loss, backward, Adam)        ms   GFLOP/s");
    let step_row = |name: &str, seconds: f64, flops: f64| {
        println!(
            "{name:<34} {:>8.2} {:>9.1}",
            seconds * 1e3,
            gflops(flops, seconds)
        );
    };
    step_row(&format!("policy, batch {n}"), policy_step, policy_flops);
    step_row(&format!("value, batch {n}"), value_step, value_flops);
    let mb = fast.batch_size() / minibatches;
    step_row(
        &format!("policy, minibatch {mb}"),
        mb_policy_step,
        policy_flops * mb as f64 / n as f64,
    );
    step_row(
        &format!("value, minibatch {mb}"),
        mb_value_step,
        value_flops * mb as f64 / n as f64,
    );
    println!(
        "rollout: {:.1} us per env step (spinning-up, 1 env), {:.2} us per env step (minibatch, {} envs)",
        authors.su_rollout / spinning_up.batch_size() as f64 * 1e6,
        mb_rollout / fast.batch_size() as f64 * 1e6,
        fast.n_envs
    );
}
