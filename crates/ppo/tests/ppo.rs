//! PPO end to end: determinism, exact resume, refusal of bad checkpoints, the
//! divergence guard, and a short run that learns.

#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
use temp_dir::TempDir;

use disturbances::Field;
use dynamics::{EnvConfig, NavEnv};
use ppo::{IterationLog, PpoConfig, TrainError, Trainer, Update};

/// A small, fast configuration (the test profile is barely optimised).
fn small(seed: u64) -> PpoConfig {
    PpoConfig {
        seed,
        iterations: 6,
        n_envs: 8,
        n_steps: 64,
        hidden_sizes: vec![16, 16],
        update: Update::Minibatch {
            epochs: 2,
            minibatches: 4,
            max_grad_norm: 0.5,
            target_kl: 0.0,
        },
        normalize_observations: true,
        ..PpoConfig::fast()
    }
}

fn env() -> EnvConfig {
    EnvConfig::with_disturbance(Field::named("swirl").unwrap())
}

/// A fresh, empty folder of this test process, named `name`: removed when
/// the test passes.
fn temp_dir(name: &str) -> TempDir {
    TempDir::new(&format!("ppo-test-{name}"))
}

/// The log without its timings, which are the only part allowed to differ.
fn untimed(log: &IterationLog) -> IterationLog {
    IterationLog {
        rollout_seconds: 0.0,
        update_seconds: 0.0,
        ..*log
    }
}

fn run(trainer: &mut Trainer, iterations: u32) -> Vec<IterationLog> {
    (0..iterations)
        .map(|_| untimed(&trainer.iterate().unwrap()))
        .collect()
}

fn same_bits(a: &[IterationLog], b: &[IterationLog]) -> bool {
    // NaN != NaN, so compare the text of the rows.
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn same_seed_and_config_give_bit_identical_runs() {
    for update in [
        small(0).update,
        Update::SpinningUp {
            pi_iters: 5,
            v_iters: 5,
            target_kl: 0.01,
        },
    ] {
        let config = PpoConfig {
            update,
            ..small(11)
        };
        let mut a = Trainer::new(env(), config.clone()).unwrap();
        let mut b = Trainer::new(env(), config.clone()).unwrap();
        let (logs_a, logs_b) = (run(&mut a, 3), run(&mut b, 3));
        assert!(same_bits(&logs_a, &logs_b));
        assert!(a == b, "same seed, different states");
        // Another seed gives another run.
        let mut c = Trainer::new(env(), PpoConfig { seed: 12, ..config }).unwrap();
        assert_ne!(run(&mut c, 1)[0], logs_a[0]);
    }
}

#[test]
fn a_run_resumed_from_a_checkpoint_ends_bit_identical() {
    let dir = temp_dir("resume");
    let config = small(5);
    let mut straight = Trainer::new(env(), config.clone()).unwrap();
    let straight_logs = run(&mut straight, 6);

    let mut first = Trainer::new(env(), config).unwrap();
    let mut logs = run(&mut first, 2);
    let path = dir.join("checkpoint.json");
    first.save(&path).unwrap();
    drop(first);
    let mut resumed = Trainer::load(&path).unwrap();
    assert_eq!(resumed.iteration(), 2);
    logs.extend(run(&mut resumed, 4));

    assert!(same_bits(&logs, &straight_logs));
    assert!(
        resumed == straight,
        "the resumed run ended in another state"
    );
    assert!(resumed.is_done());
}

/// A checkpoint's text as a file written before checksums existed: the
/// `"checksum"` entry removed, so that an edit reaches the consistency checks.
fn without_checksum(text: &str) -> String {
    let from = text.find("\"checksum\":\"").expect("a checksum");
    let to = from + text[from..].find("\",").expect("its end") + 2;
    format!("{}{}", &text[..from], &text[to..])
}

#[test]
fn bad_checkpoints_are_refused_with_a_reason() {
    let dir = temp_dir("bad");
    let trainer = Trainer::new(env(), small(0)).unwrap();
    let good = dir.join("good.json");
    trainer.save(&good).unwrap();
    let text = std::fs::read_to_string(&good).unwrap();

    let refuse = |name: &str, contents: &str| -> String {
        let path = dir.join(name);
        std::fs::write(&path, contents).unwrap();
        let err = Trainer::load(&path).unwrap_err();
        assert!(
            matches!(err, TrainError::BadCheckpoint { .. }),
            "{name}: {err}"
        );
        err.to_string()
    };
    assert!(refuse("garbage.json", "not json at all").contains("not a checkpoint"));
    assert!(refuse("truncated.json", &text[..text.len() / 2]).contains("not a checkpoint"));
    let other_format = text.replacen("underwater-nav-ppo-checkpoint", "someone-else", 1);
    assert!(refuse("format.json", &other_format).contains("format `someone-else`"));
    let other_version = text.replacen("\"version\":1", "\"version\":99", 1);
    assert!(refuse("version.json", &other_version).contains("version 99"));
    // Any edit of the trainer breaks its checksum: a weight, a setting.
    let weight = text.replacen("\"data\":[", "\"data\":[1e30,", 1);
    assert_ne!(weight, text);
    let err = refuse("weight.json", &weight);
    assert!(err.contains("does not match its checksum"), "{err}");
    let gamma = text.replacen("\"gamma\":0.9999", "\"gamma\":0.99", 1);
    assert!(refuse("edited.json", &gamma).contains("edited or damaged"));
    // A file from before checksums loads, to the same state...
    let old = dir.join("old.json");
    std::fs::write(&old, without_checksum(&text)).unwrap();
    assert!(Trainer::load(&old).unwrap() == trainer);
    // ...and is checked for consistency. An agent for 4 observations in an
    // environment with memory (8):
    let memory = without_checksum(&text).replacen("\"memory\":false", "\"memory\":true", 1);
    assert!(
        refuse("memory.json", &memory).contains("observes 4 values but the environment gives 8")
    );
    // A config that is no longer valid.
    let gamma = without_checksum(&text).replacen("\"gamma\":0.9999", "\"gamma\":2.0", 1);
    assert!(refuse("gamma.json", &gamma).contains("`gamma` must be in [0, 1]"));

    let err = Trainer::load(&dir.join("missing.json")).unwrap_err();
    assert!(matches!(err, TrainError::Io { .. }), "{err}");
    // The good file still loads, to the same state.
    assert!(
        Trainer::load(&good).unwrap() == trainer,
        "a checkpoint does not round-trip"
    );
}

#[test]
fn inconsistent_checkpoints_are_refused_naming_the_part_never_a_panic() {
    let dir = temp_dir("inconsistent");
    let mut trainer = Trainer::new(env(), small(0)).unwrap();
    run(&mut trainer, 1);
    let good = dir.join("good.json");
    trainer.save(&good).unwrap();
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&good).unwrap()).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 11] = [
        (
            "adam",
            |t| {
                drop(
                    t["learner"]["optimizers"]["pi"]["exp_avg"]
                        .as_array_mut()
                        .unwrap()
                        .pop(),
                )
            },
            "the policy's optimizer: Adam holds averages of",
        ),
        (
            "lr",
            |t| t["learner"]["optimizers"]["v"]["config"]["lr"] = (-1.0).into(),
            "learning rate must be finite and ≥ 0",
        ),
        (
            "tracker",
            |t| drop(t["tracker"]["lengths"].as_array_mut().unwrap().pop()),
            "the episode tracker holds",
        ),
        (
            "rngs",
            |t| drop(t["env"]["rngs"].as_array_mut().unwrap().pop()),
            "values of `rngs`",
        ),
        (
            "final observations",
            |t| drop(t["env"]["final_observations"].as_array_mut().unwrap().pop()),
            "values of `final_observations`",
        ),
        (
            "layer",
            |t| t["learner"]["agent"]["policy"]["layers"][0]["out_features"] = 9.into(),
            "the policy network: layer 0 is",
        ),
        (
            "value layers",
            |t| {
                drop(
                    t["learner"]["agent"]["value"]["layers"]
                        .as_array_mut()
                        .unwrap()
                        .pop(),
                )
            },
            "the value network: a network of widths",
        ),
        (
            "vehicle",
            |t| t["env"]["vehicle"]["dt"] = 1e300.into(),
            "the batch's vehicle differs from its config's",
        ),
        (
            "iteration",
            |t| t["iteration"] = 1000.into(),
            "past its config's",
        ),
        // A state beyond f32 made infinite observations, NaN actions and a
        // panic in the step on resume.
        (
            "position",
            |t| t["env"]["x"][0] = 1e39.into(),
            "the batch's `x` holds 1e39, beyond the range of an observation",
        ),
        (
            "history",
            |t| t["env"]["previous"][2][0] = (-1e308).into(),
            "the batch's `previous vx` holds -1e308",
        ),
    ];
    for (name, edit, expected) in cases {
        let mut edited = file.clone();
        edit(&mut edited["trainer"]);
        edited.as_object_mut().unwrap().remove("checksum");
        let path = dir.join(format!("{name}.json"));
        std::fs::write(&path, serde_json::to_string(&edited).unwrap()).unwrap();
        let err = Trainer::load(&path).unwrap_err();
        assert!(
            matches!(err, TrainError::BadCheckpoint { .. }) && err.to_string().contains(expected),
            "{name}: {err}"
        );
    }
}

#[test]
fn a_non_finite_parameter_stops_training_naming_the_iteration() {
    let mut trainer = Trainer::new(env(), small(0)).unwrap();
    run(&mut trainer, 1);
    // A NaN weight in the value network makes the advantages NaN, so the
    // policy loss is the first quantity to fail.
    let id = trainer.learner.agent.v_params.ids().next().unwrap();
    trainer.learner.agent.v_params.value_mut(id).as_mut_slice()[0] = f32::NAN;
    let err = trainer.iterate().unwrap_err();
    assert!(
        matches!(
            err,
            TrainError::NonFinite {
                iteration: 2,
                quantity: "policy loss",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "training diverged at iteration 2: policy loss is NaN"
    );
    assert_eq!(trainer.iteration(), 1);
}

/// The mean return of the agent's mean action from 40 starts drawn from a
/// fixed seed.
fn deterministic_return(trainer: &Trainer, env: &EnvConfig) -> f64 {
    let mut total = 0.0;
    for seed in 0..40 {
        let mut nav = NavEnv::new(env.clone(), 1000 + seed).unwrap();
        let mut observation = nav.reset();
        loop {
            let raw: Vec<f32> = observation.iter().map(|&v| v as f32).collect();
            let action = trainer.agent().mean_action(&trainer.agent().input(&raw));
            let transition = nav.step([f64::from(action[(0, 0)]), f64::from(action[(0, 1)])]);
            total += transition.reward;
            observation = transition.observation;
            if transition.done() {
                break;
            }
        }
    }
    total / 40.0
}

#[test]
fn a_short_run_on_the_constant_field_learns() {
    // From seed 3, 30 iterations of 4000 steps (about a second in release):
    // the mean action's return from 40 fixed starts rises from −92.5 (few
    // arrive) to −78.4. The test asks for 10 steps of that.
    let config = PpoConfig {
        iterations: 30,
        n_envs: 20,
        n_steps: 200,
        pi_lr: 3e-3,
        vf_lr: 3e-3,
        update: Update::Minibatch {
            epochs: 10,
            minibatches: 8,
            max_grad_norm: 0.5,
            target_kl: 0.0,
        },
        ..PpoConfig::fast()
    };
    let env = EnvConfig::with_disturbance(Field::named("constant").unwrap());
    let mut trainer = Trainer::new(env.clone(), PpoConfig { seed: 3, ..config }).unwrap();
    let before = deterministic_return(&trainer, &env);
    run(&mut trainer, 30);
    let after = deterministic_return(&trainer, &env);
    assert!(
        after > before + 10.0,
        "before {before:.1}, after {after:.1}"
    );
}

#[test]
fn a_log_std_floor_holds_after_every_update() {
    // A floor above where the policy starts lifts it at the first update
    // and holds it there; without the floor it stays where it was.
    let config = PpoConfig {
        log_std_init: -0.5,
        log_std_min: Some(-0.3),
        ..small(3)
    };
    let mut trainer = Trainer::new(env(), config.clone()).unwrap();
    let mut free = Trainer::new(
        env(),
        PpoConfig {
            log_std_min: None,
            ..config
        },
    )
    .unwrap();
    run(&mut trainer, 6);
    run(&mut free, 6);
    let log_std = |t: &Trainer| {
        let agent = &t.learner.agent;
        agent.pi_params.value(agent.log_std).as_slice().to_vec()
    };
    assert!(
        log_std(&trainer).iter().all(|&v| v >= -0.45),
        "{:?}",
        log_std(&trainer)
    );
    assert!(
        log_std(&free).iter().any(|&v| v < -0.45),
        "{:?}",
        log_std(&free)
    );
    // The floor is checked when the config is.
    let bad = PpoConfig {
        log_std_min: Some(f64::NAN),
        ..small(3)
    };
    assert_eq!(
        bad.validate().unwrap_err().to_string(),
        "ppo config: `log_std_min` must be in [-20, 5], got NaN"
    );
}

#[test]
fn a_log_std_that_runs_away_stops_training_with_an_error_not_a_panic() {
    // Past 20 the policy's samples are meaningless, and past 88 (f32) they
    // overflow and the environment would refuse them: training stops first,
    // naming it, and a checkpoint holding such a policy is refused.
    let mut trainer = Trainer::new(EnvConfig::default(), small(3)).unwrap();
    let log_std = trainer.learner.agent.log_std;
    trainer
        .learner
        .agent
        .pi_params
        .value_mut(log_std)
        .as_mut_slice()
        .fill(30.0);
    let err = trainer.iterate().unwrap_err().to_string();
    assert!(
        err.contains("training diverged at iteration 1") && err.contains("log-std"),
        "{err}"
    );
    let dir = temp_dir("logstd");
    let path = dir.join("checkpoint.json");
    trainer.save(&path).unwrap();
    let err = Trainer::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("log-std 30") && err.contains("is past 20"),
        "{err}"
    );
}
