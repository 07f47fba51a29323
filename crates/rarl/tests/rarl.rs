//! Robust training end to end: the two-player environment, determinism,
//! exact resume, and refusal of other checkpoints.

use std::path::PathBuf;

use dynamics::{BatchEnv, EnvConfig, NATURE_LIMIT, State, Vehicle, unit_heading};
use ppo::{ActorCritic, IterationLog, PpoConfig, TrainError, Trainer, Update, VecEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rarl::{AdversarialEnv, RarlTrainer, Role, nature_disturbances};

fn small(seed: u64) -> PpoConfig {
    PpoConfig {
        seed,
        iterations: 4,
        n_envs: 4,
        n_steps: 40,
        hidden_sizes: vec![8, 8],
        update: Update::Minibatch {
            epochs: 2,
            minibatches: 4,
            max_grad_norm: 0.5,
            target_kl: 0.0,
        },
        ..PpoConfig::fast()
    }
}

fn memory() -> EnvConfig {
    EnvConfig {
        memory: true,
        ..EnvConfig::default()
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rarl-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn untimed(logs: [IterationLog; 2]) -> String {
    let strip = |log: IterationLog| IterationLog {
        rollout_seconds: 0.0,
        update_seconds: 0.0,
        ..log
    };
    format!("{:?}", logs.map(strip))
}

#[test]
fn the_game_is_zero_sum() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let opponent = ActorCritic::new(4, ppo::ACT_DIM, &[8], -0.5, false, &mut rng);
    let mut batch = BatchEnv::new(EnvConfig::default(), 3, 0).unwrap();
    let mut opponent_rng = ChaCha8Rng::seed_from_u64(1);
    let vehicle_reward = {
        let mut env = AdversarialEnv::new(&mut batch, &opponent, &mut opponent_rng, Role::Vehicle);
        env.step(&[1.0; 6]);
        (0..3).map(|i| env.reward(i)).collect::<Vec<_>>()
    };
    let nature_reward = {
        let mut env = AdversarialEnv::new(&mut batch, &opponent, &mut opponent_rng, Role::Nature);
        env.step(&[1.0; 6]);
        (0..3).map(|i| env.reward(i)).collect::<Vec<_>>()
    };
    assert_eq!(vehicle_reward, vec![-1.0; 3]);
    assert_eq!(nature_reward, vec![1.0; 3]);
}

#[test]
fn nature_acts_as_a_disturbance_of_length_half_and_memory_observes_the_past() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let vehicle = ActorCritic::new(8, ppo::ACT_DIM, &[8], -0.5, false, &mut rng);
    let mut batch = BatchEnv::new(memory(), 2, 9).unwrap();
    let starts = [batch.state(0), batch.state(1)];
    let mut observation = vec![0.0f32; 16];
    batch.observations_into(&mut observation);
    // At reset, [s_0, s_0].
    for (i, start) in starts.iter().enumerate() {
        let s0 = start.to_array().map(|v| v as f32);
        assert_eq!(&observation[8 * i..8 * i + 4], &s0);
        assert_eq!(&observation[8 * i + 4..8 * i + 8], &s0);
    }
    // Nature learns; the vehicle acts from its policy with this RNG.
    let mut vehicle_rng = ChaCha8Rng::seed_from_u64(3);
    let mut replay_rng = vehicle_rng.clone();
    let nature_actions = [3.0f32, 4.0, -0.1, 0.0];
    let mut env = AdversarialEnv::new(&mut batch, &vehicle, &mut vehicle_rng, Role::Nature);
    env.step(&nature_actions);
    // Replay the vehicle's draw and eq. (1) by hand.
    let vehicle_actions = vehicle
        .sample_action(&vehicle.input(&observation), &mut replay_rng)
        .to_row_major();
    let disturbances = nature_disturbances(&nature_actions);
    assert_eq!(&disturbances[..2], &unit_heading([3.0, 4.0], NATURE_LIMIT));
    assert!((disturbances[0].hypot(disturbances[1]) - 0.5).abs() < 1e-15);
    assert!((disturbances[2].hypot(disturbances[3]) - 0.5).abs() < 1e-15);
    for (i, start) in starts.iter().enumerate() {
        let thrust = unit_heading(
            [
                f64::from(vehicle_actions[2 * i]),
                f64::from(vehicle_actions[2 * i + 1]),
            ],
            1.0,
        );
        let expected: State = Vehicle::default().step(
            start,
            thrust,
            [disturbances[2 * i], disturbances[2 * i + 1]],
        );
        assert_eq!(batch.state(i), expected, "env {i}");
    }
    // After a step, [s_1, s_0].
    batch.observations_into(&mut observation);
    for (i, start) in starts.iter().enumerate() {
        assert_eq!(
            &observation[8 * i..8 * i + 4],
            &batch.state(i).to_array().map(|v| v as f32)
        );
        assert_eq!(
            &observation[8 * i + 4..8 * i + 8],
            &start.to_array().map(|v| v as f32)
        );
    }
}

#[test]
fn same_seed_gives_bit_identical_robust_runs() {
    for env in [EnvConfig::default(), memory()] {
        let mut a = RarlTrainer::new(env.clone(), small(8)).unwrap();
        let mut b = RarlTrainer::new(env.clone(), small(8)).unwrap();
        for _ in 0..2 {
            assert_eq!(untimed(a.iterate().unwrap()), untimed(b.iterate().unwrap()));
        }
        assert!(a == b, "same seed, different states");
    }
}

#[test]
fn a_robust_run_resumed_from_a_checkpoint_ends_bit_identical() {
    let dir = temp_dir("resume");
    let mut straight = RarlTrainer::new(memory(), small(1)).unwrap();
    let straight_logs: Vec<String> = (0..4)
        .map(|_| untimed(straight.iterate().unwrap()))
        .collect();

    let mut first = RarlTrainer::new(memory(), small(1)).unwrap();
    let mut logs: Vec<String> = (0..1).map(|_| untimed(first.iterate().unwrap())).collect();
    let path = dir.join("checkpoint.json");
    first.save(&path).unwrap();
    drop(first);
    let mut resumed = RarlTrainer::load(&path).unwrap();
    logs.extend((0..3).map(|_| untimed(resumed.iterate().unwrap())));
    assert_eq!(logs, straight_logs);
    assert!(
        resumed == straight,
        "the resumed run ended in another state"
    );
}

#[test]
fn other_checkpoints_are_refused() {
    let dir = temp_dir("refuse");
    let ppo_path = dir.join("ppo.json");
    Trainer::new(EnvConfig::default(), small(0))
        .unwrap()
        .save(&ppo_path)
        .unwrap();
    let err = RarlTrainer::load(&ppo_path).unwrap_err();
    assert!(
        err.to_string()
            .contains("format `underwater-nav-ppo-checkpoint`"),
        "{err}"
    );

    let rarl_path = dir.join("rarl.json");
    RarlTrainer::new(EnvConfig::default(), small(0))
        .unwrap()
        .save(&rarl_path)
        .unwrap();
    let err = Trainer::load(&rarl_path).unwrap_err();
    assert!(matches!(err, TrainError::BadCheckpoint { .. }), "{err}");
    // Memory switched on under agents built for 4 observations.
    let text = std::fs::read_to_string(&rarl_path).unwrap();
    let edited = dir.join("edited.json");
    std::fs::write(
        &edited,
        text.replacen("\"memory\":false", "\"memory\":true", 1),
    )
    .unwrap();
    let err = RarlTrainer::load(&edited).unwrap_err();
    assert!(
        err.to_string()
            .contains("observes 4 values but the environment gives 8"),
        "{err}"
    );
}

#[test]
fn divergence_names_the_player() {
    let mut trainer = RarlTrainer::new(EnvConfig::default(), small(0)).unwrap();
    // A NaN in nature's value network: the vehicle's phase runs, nature's
    // advantages are NaN, and its policy loss is caught before any step.
    let id = trainer.nature.agent.v_params.ids().next().unwrap();
    trainer.nature.agent.v_params.value_mut(id).as_mut_slice()[0] = f32::NAN;
    let err = trainer.iterate().unwrap_err();
    assert_eq!(
        err.to_string(),
        "training diverged at iteration 1: nature policy loss is NaN; the last checkpoint is kept"
    );
}
