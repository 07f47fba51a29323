//! The oracle against independent checks: brute force on uniform fields, the
//! baseline and the environment on the paper's test starts.

use disturbances::Field;
use dynamics::{EnvConfig, NavEnv, State, THRUST_LIMIT, unit_heading};
use oracle::{Oracle, OracleOptions, Plan, PlanMethod, PlanReplay, reachable_set};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The paper's 100 test starts, as the `experiments` crate builds them in.
fn paper_test_starts() -> Vec<State> {
    include_str!("../../experiments/data/paper_test_starts.csv")
        .lines()
        .skip(1)
        .filter(|line| !line.trim().is_empty())
        .map(|line| {
            let values: Vec<f64> = line.split(',').map(|v| v.trim().parse().unwrap()).collect();
            State::from_array([values[0], values[1], values[2], values[3]])
        })
        .collect()
}

/// The episode length of a fixed action sequence (repeated as needed) under
/// the environment itself, and whether it arrived.
fn episode_length(config: &EnvConfig, start: State, policy: impl Fn(&State) -> [f64; 2]) -> u32 {
    let mut env = NavEnv::new(config.clone(), 0).unwrap();
    env.reset_to(start);
    loop {
        let transition = env.step(policy(&env.state()));
        if transition.done() {
            return env.steps();
        }
    }
}

/// The baseline θ = atan2(−y, −x), written out again.
fn baseline_length(config: &EnvConfig, start: State) -> u32 {
    episode_length(config, start, |s| {
        let theta = (-s.y).atan2(-s.x);
        [theta.cos(), theta.sin()]
    })
}

fn oracle(config: &EnvConfig) -> Oracle {
    Oracle::new(config.clone(), OracleOptions::default()).unwrap()
}

/// Checks that `plan` replays through a fresh environment to its reported
/// arrival step and trajectory, and that no earlier step was within the goal.
fn assert_replays(config: &EnvConfig, plan: &Plan) {
    let mut env = NavEnv::new(config.clone(), 0).unwrap();
    env.reset_to(plan.start);
    assert_eq!(plan.headings.len(), plan.steps as usize);
    for (n, &action) in plan.headings.iter().enumerate() {
        let transition = env.step(action);
        assert_eq!(env.state(), plan.trajectory[n + 1], "step {}", n + 1);
        let last = n + 1 == plan.headings.len();
        assert_eq!(transition.done(), last, "step {} of {}", n + 1, plan.steps);
        if last {
            assert_eq!(transition.terminated, plan.arrival_step.is_some());
        }
    }
    assert_eq!(env.steps(), plan.steps);
    match plan.arrival_step {
        Some(arrival) => {
            assert_eq!(arrival, plan.steps);
            assert!(env.state().distance_to_goal() <= config.goal_radius);
        }
        None => assert_eq!(plan.steps, config.max_episode_steps),
    }
    let discounted: f64 = (1..=plan.steps)
        .map(|t| -0.9999f64.powf(f64::from(t - 1)))
        .sum();
    assert!((plan.discounted_return - discounted).abs() < 1e-9);
    assert_eq!(plan.undiscounted_return, -f64::from(plan.steps));
}

/// Uniform-field configs: the paper's, and ones that exercise other branches
/// of the closed form (no friction, a longer step, a smaller goal).
fn uniform_configs() -> Vec<EnvConfig> {
    let constant = Field::named("constant").unwrap();
    vec![
        EnvConfig::default(),
        EnvConfig::with_disturbance(constant.clone()),
        EnvConfig {
            friction: 0.0,
            dt: 0.2,
            ..EnvConfig::with_disturbance(Field::Constant { a: 0.4, alpha: 2.0 })
        },
        EnvConfig {
            goal_radius: 0.3,
            friction: 1.5,
            ..EnvConfig::with_disturbance(Field::Sum(vec![constant, Field::Zero]))
        },
    ]
}

#[test]
fn uniform_minimum_matches_a_dense_search_over_constant_headings() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let headings = 2000;
    let (mut cases, mut matched) = (0, 0);
    for config in uniform_configs() {
        let oracle = oracle(&config);
        for _ in 0..6 {
            cases += 1;
            let start = config.sample_start(&mut rng);
            let plan = oracle.plan(start);
            // Exact, or the baseline where nothing at all arrives in time.
            let nothing_arrives = plan.lower_bound_steps == config.max_episode_steps
                && plan.method == PlanMethod::Baseline
                && !plan.reached();
            assert!(
                plan.method == PlanMethod::Exact || nothing_arrives,
                "{start:?}"
            );
            assert!(plan.is_optimal());
            assert_replays(&config, &plan);
            // The fewest steps of any constant heading on a fine grid.
            let brute = (0..headings)
                .map(|k| {
                    let theta = 2.0 * std::f64::consts::PI * k as f64 / headings as f64;
                    episode_length(&config, start, |_| [theta.cos(), theta.sin()])
                })
                .min()
                .unwrap();
            assert!(plan.steps <= brute, "{start:?}: {} vs {brute}", plan.steps);
            // The grid finds the minimum unless the goal is barely reachable
            // then (the constant heading towards it is optimal).
            let margin =
                config.goal_radius - reachable_set(&config, start, plan.steps).distance_to_goal();
            if margin > 1e-3 {
                assert_eq!(plan.steps, brute, "{start:?} under {config:?}");
                matched += 1;
            }
        }
    }
    // 22 of the 24 are compared exactly today.
    assert!(
        matched >= 18,
        "only {matched} of {cases} cases were compared exactly"
    );
}

/// The fewest steps, up to `depth`, of any sequence of headings from a grid of
/// `branches` directions (first arrival, as the environment checks it), or
/// `None` if none arrives by then.
fn tree_minimum(config: &EnvConfig, start: State, branches: usize, depth: u32) -> Option<u32> {
    let vehicle = config.vehicle();
    let actions: Vec<[f64; 2]> = (0..branches)
        .map(|k| {
            let theta = 2.0 * std::f64::consts::PI * k as f64 / branches as f64;
            unit_heading([theta.cos(), theta.sin()], THRUST_LIMIT)
        })
        .collect();
    let mut best: Option<u32> = None;
    let mut stack = vec![(start, 0u32)];
    while let Some((state, steps)) = stack.pop() {
        if steps == depth || best.is_some_and(|b| steps + 1 >= b) {
            continue;
        }
        let disturbance = config.disturbance.at(state.x, state.y);
        for &thrust in &actions {
            let next = vehicle.step(&state, thrust, disturbance);
            if next.distance_to_goal() <= config.goal_radius {
                best = Some(best.map_or(steps + 1, |b| b.min(steps + 1)));
            } else {
                stack.push((next, steps + 1));
            }
        }
    }
    best
}

#[test]
fn uniform_minimum_is_not_beaten_by_a_heading_tree() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let depth = 5;
    let mut equal = 0;
    for config in uniform_configs() {
        let oracle = oracle(&config);
        for _ in 0..10 {
            // Near the goal and moving roughly towards it, so that short
            // heading sequences can arrive.
            let distance = config.goal_radius + rng.random_range(0.05..0.4);
            let angle: f64 = rng.random_range(-3.2..3.2);
            let (towards, across) = (rng.random_range(0.0..2.5), rng.random_range(-1.0..1.0));
            let start = State {
                x: distance * angle.cos(),
                y: distance * angle.sin(),
                vx: -towards * angle.cos() - across * angle.sin(),
                vy: -towards * angle.sin() + across * angle.cos(),
            };
            let plan = oracle.plan(start);
            assert_replays(&config, &plan);
            let tree = tree_minimum(&config, start, 10, depth);
            // No tree plan arrives sooner than the exact minimum.
            if let Some(tree) = tree {
                assert!(
                    plan.steps <= tree,
                    "{start:?}: {} vs tree {tree}",
                    plan.steps
                );
            }
            // And where the minimum is short and not marginal, the tree finds it.
            let margin =
                config.goal_radius - reachable_set(&config, start, plan.steps).distance_to_goal();
            if plan.steps <= depth && margin > 0.02 {
                assert_eq!(Some(plan.steps), tree, "{start:?} under {config:?}");
                if plan.steps >= 2 {
                    equal += 1;
                }
            }
        }
    }
    assert!(
        equal >= 10,
        "only {equal} starts tested a tree minimum of 2 steps or more"
    );
}

#[test]
fn paper_figures_for_uniform_fields_are_exact() {
    let starts = paper_test_starts();
    for (name, reference) in [("zero", "-56.51"), ("constant", "-57.30")] {
        let config = EnvConfig::with_disturbance(Field::named(name).unwrap());
        let plans = oracle(&config).plan_all(&starts);
        assert!(plans.iter().all(|plan| plan.is_optimal()));
        let mean = plans.iter().map(|p| p.discounted_return).sum::<f64>() / plans.len() as f64;
        assert_eq!(format!("{mean:.2}"), reference, "{name}");
    }
}

fn non_uniform_fields() -> Vec<(&'static str, Field)> {
    vec![
        ("swirl", Field::named("swirl").unwrap()),
        ("current_v", Field::named("current_v").unwrap()),
        ("current_h", Field::named("current_h").unwrap()),
        (
            "swirl + current_h",
            Field::Sum(vec![
                Field::named("swirl").unwrap(),
                Field::named("current_h").unwrap(),
            ]),
        ),
    ]
}

#[test]
fn never_worse_than_the_baseline_and_every_plan_replays() {
    let starts: Vec<State> = paper_test_starts().into_iter().take(20).collect();
    let mut fields = non_uniform_fields();
    fields.push(("constant", Field::named("constant").unwrap()));
    fields.push(("zero", Field::Zero));
    for (name, field) in fields {
        let config = EnvConfig::with_disturbance(field);
        let plans = oracle(&config).plan_all(&starts);
        let mut improved = 0;
        for (i, plan) in plans.iter().enumerate() {
            let baseline = baseline_length(&config, starts[i]);
            assert_eq!(plan.baseline_steps, baseline, "{name}, start {i}");
            assert!(
                plan.steps <= baseline,
                "{name}, start {i}: {} steps, the baseline {baseline}",
                plan.steps
            );
            assert!(plan.lower_bound_steps <= plan.steps, "{name}, start {i}");
            if plan.steps < baseline {
                improved += 1;
            }
            assert_replays(&config, plan);
        }
        assert!(improved >= 5, "{name}: only {improved} of 20 improved");
    }
}

#[test]
fn plans_match_the_reference_planner_on_the_paper_starts() {
    // An independent planner reached these discounted means on the paper's
    // 100 test starts, and the oracle matches them to the two decimals the
    // README's Oracle column shows: a drift either way (a worse plan, or a
    // return counted wrongly) fails. Every plan replays in the environment.
    let starts = paper_test_starts();
    for (name, reference) in [
        ("swirl", "-63.06"),
        ("current_v", "-61.11"),
        ("current_h", "-60.09"),
    ] {
        let config = EnvConfig::with_disturbance(Field::named(name).unwrap());
        let plans = oracle(&config).plan_all(&starts);
        assert_eq!(plans.len(), 100);
        let mean = plans.iter().map(|p| p.discounted_return).sum::<f64>() / plans.len() as f64;
        assert_eq!(format!("{mean:.2}"), reference, "{name}: {mean}");
        for plan in &plans {
            assert_replays(&config, plan);
        }
    }
}

#[test]
fn deterministic_from_a_seed() {
    let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
    let starts: Vec<State> = paper_test_starts().into_iter().skip(20).take(6).collect();
    let first = oracle(&config).plan_all(&starts);
    let again = oracle(&config).plan_all(&starts);
    assert_eq!(first, again);
    // A plan does not depend on the other starts or their order.
    let alone = oracle(&config).plan(starts[3]);
    assert_eq!(alone, first[3]);
    // Another seed may find other plans, all valid.
    let other = Oracle::new(
        config.clone(),
        OracleOptions {
            seed: 99,
            ..OracleOptions::default()
        },
    )
    .unwrap()
    .plan_all(&starts);
    for plan in &other {
        assert_replays(&config, plan);
        assert!(plan.steps <= plan.baseline_steps);
    }
}

#[test]
fn replay_runs_in_the_protocols_lockstep() {
    let config = EnvConfig {
        memory: dynamics::Memory::State,
        ..EnvConfig::with_disturbance(Field::named("current_h").unwrap())
    };
    let starts: Vec<State> = paper_test_starts().into_iter().take(8).collect();
    let plans = oracle(&config).plan_all(&starts);
    // The evaluation protocol's loop: step every running episode together.
    let mut replay = PlanReplay::new(&plans);
    let mut envs: Vec<NavEnv> = starts
        .iter()
        .map(|&start| {
            let mut env = NavEnv::new(config.clone(), 0).unwrap();
            env.reset_to(start);
            env
        })
        .collect();
    let mut running: Vec<usize> = (0..starts.len()).collect();
    while !running.is_empty() {
        let observations: Vec<f64> = running
            .iter()
            .flat_map(|&i| envs[i].observation().to_vec())
            .collect();
        let mut actions = vec![0.0; 2 * running.len()];
        replay.act(&observations, config.obs_dim(), &mut actions);
        running.retain(|&i| {
            let row = running_row(&observations, &envs[i]);
            let transition = envs[i].step([actions[2 * row], actions[2 * row + 1]]);
            !transition.done()
        });
    }
    for (env, plan) in envs.iter().zip(&plans) {
        assert_eq!(env.steps(), plan.steps);
    }
}

/// The row of `env`'s observation in the batch (positions are distinct).
fn running_row(observations: &[f64], env: &NavEnv) -> usize {
    let dim = env.config().obs_dim();
    observations
        .chunks_exact(dim)
        .position(|row| row[..4] == env.state().to_array())
        .unwrap()
}

#[test]
#[should_panic(expected = "expects state")]
fn replay_refuses_another_start() {
    let config = EnvConfig::default();
    let plan = oracle(&config).plan(State::from_array([3.0, 4.0, 0.0, 0.0]));
    let mut replay = PlanReplay::new(&[plan]);
    let mut actions = [0.0; 2];
    replay.act(&[3.0, 4.0, 0.0, 0.5], 4, &mut actions);
}
