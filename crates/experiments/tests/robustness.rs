//! Robustness, measured: the committed held-out suite, the oracle on it, and
//! the attacker.

use std::path::{Path, PathBuf};

use dynamics::EnvConfig;
use experiments::{
    AttackConfig, Profile, Suite, SuiteGenerator, Target, attack, disjoint_suite_starts,
    paper_test_starts,
};
use oracle::{Oracle, OracleOptions, PlanMethod};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn heldout() -> (Suite, String) {
    let path = root().join("configs/heldout.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    (Suite::from_file(&path).unwrap(), text)
}

#[test]
fn the_committed_suite_is_drawn_bit_identically_from_its_seed() {
    let (suite, text) = heldout();
    let generator: SuiteGenerator = suite.generator.clone().expect("the suite was drawn");
    let drawn = Suite::generate(&suite.name, generator, suite.starts);
    assert_eq!(drawn, suite);
    // The file is exactly what the generator writes, to the byte.
    assert_eq!(drawn.to_toml(), text);
    // At least 24 fields, from every family, and magnitudes up to the thrust.
    assert!(suite.fields.len() >= 24);
    for family in ["swirl", "current_h", "current_v", "constant", "sum"] {
        assert!(
            suite.fields.iter().any(|f| f.family() == family),
            "{family}"
        );
    }
    assert!(
        suite
            .fields
            .iter()
            .all(|f| f.disturbance.peak_magnitude() <= 1.0)
    );
}

#[test]
fn the_suite_starts_are_fresh() {
    let (suite, _) = heldout();
    let quick = Profile::from_file(&root().join("configs/quick.toml")).unwrap();
    let starts = disjoint_suite_starts(&suite, &quick.env, &quick.validation_starts()).unwrap();
    assert_eq!(starts.len(), suite.starts.count);
    // A suite drawn from the validation seed repeats the validation starts,
    // and is refused.
    let mut clash = suite.clone();
    clash.starts.seed = quick.validation.seed;
    let err = disjoint_suite_starts(&clash, &quick.env, &quick.validation_starts()).unwrap_err();
    assert!(err.contains("choose another `starts.seed`"), "{err}");
}

#[test]
fn held_out_uniform_fields_are_planned_exactly() {
    // Constant fields are uniform: the oracle's plan is the closed-form
    // minimum, which meets its own lower bound, from every start.
    let (suite, _) = heldout();
    let starts = suite.starts(&EnvConfig::default());
    let mut planned = 0;
    for field in suite.fields.iter().filter(|f| f.family() == "constant") {
        let config = EnvConfig::with_disturbance(field.disturbance.clone());
        let oracle = Oracle::new(config, OracleOptions::default()).unwrap();
        for &start in &starts[..25] {
            let plan = oracle.plan(start);
            assert!(plan.is_optimal(), "{} from {start:?}: {plan:?}", field.name);
            if plan.reached() {
                assert_eq!(plan.method, PlanMethod::Exact, "{}", field.name);
            } else {
                // Nothing arrives in time: the bound is the time limit.
                assert_eq!(plan.lower_bound_steps, 101, "{}", field.name);
            }
            planned += 1;
        }
    }
    assert!(planned >= 25);
}

/// An attack small enough for a test.
fn small_attack() -> AttackConfig {
    AttackConfig {
        iterations: 40,
        n_envs: 50,
        n_steps: 100,
        validation_starts: 50,
        ..AttackConfig::default()
    }
}

#[test]
fn the_trained_attacker_hurts_the_baseline_more_than_the_analytic_one() {
    let starts = &paper_test_starts()[..50];
    let result = attack(
        Target::Baseline,
        &EnvConfig::default(),
        starts,
        &small_attack(),
        None,
    )
    .unwrap();
    let report = &result.report;
    let (analytic, trained) = (
        report.mean_return("analytic"),
        report.mean_return("trained"),
    );
    assert!(
        report.trained_learnt(),
        "trained {trained}, analytic {analytic}"
    );
    // The baseline ignores its velocity: a trained attacker finds far more
    // than pushing straight away from the goal.
    assert!(
        trained < analytic - 2.0,
        "trained {trained}, analytic {analytic}"
    );
    assert!(report.selected_iteration > 0);
    assert_eq!(report.worst().0, "trained");
    // Pushing away from the goal hurts more than no push and random pushes.
    assert!(analytic < report.mean_return("random"));
    assert!(report.mean_return("random") <= report.mean_return("none") + 1.0);
    // One entry per training iteration.
    assert_eq!(report.curve.len(), 40);
    assert_eq!(result.log.len(), 40);
}

#[test]
fn an_attack_is_reproducible_and_depends_on_its_seed() {
    let starts = &paper_test_starts()[..10];
    let config = AttackConfig {
        iterations: 2,
        ..small_attack()
    };
    let run = |config: &AttackConfig| {
        attack(
            Target::Baseline,
            &EnvConfig::default(),
            starts,
            config,
            None,
        )
        .unwrap()
        .attacker
    };
    assert_eq!(run(&config), run(&config));
    let other = AttackConfig {
        seed: 1,
        ..config.clone()
    };
    assert_ne!(run(&config), run(&other));
}

#[test]
fn bad_attack_settings_name_the_key() {
    let starts = &paper_test_starts()[..2];
    for (config, key) in [
        (
            AttackConfig {
                budget: 0.0,
                ..small_attack()
            },
            "`budget`",
        ),
        (
            AttackConfig {
                iterations: 0,
                ..small_attack()
            },
            "`iterations`",
        ),
        (
            AttackConfig {
                n_envs: 3,
                n_steps: 3,
                ..small_attack()
            },
            "`update.minibatches`",
        ),
    ] {
        let err = attack(
            Target::Baseline,
            &EnvConfig::default(),
            starts,
            &config,
            None,
        )
        .err()
        .expect("refused");
        assert!(err.starts_with("attack: ") && err.contains(key), "{err}");
    }
    let profile = std::fs::read_to_string(root().join("configs/quick.toml"))
        .unwrap()
        .replace("budget = 0.5", "budget = -1");
    let err = Profile::parse(&profile, "quick", &root().join("configs")).unwrap_err();
    assert!(
        err.contains("`robustness.attack`: `budget` must be"),
        "{err}"
    );
    let profile = std::fs::read_to_string(root().join("configs/quick.toml"))
        .unwrap()
        .replace("suite = \"heldout.toml\"", "suite = \"missing.toml\"");
    let err = Profile::parse(&profile, "quick", Path::new("configs")).unwrap_err();
    assert!(
        err.contains("cannot read suite file configs/missing.toml"),
        "{err}"
    );
}
