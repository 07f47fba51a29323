//! Robust training end to end: the two-player environment, determinism,
//! exact resume, and refusal of other checkpoints.

#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
use temp_dir::TempDir;

use dynamics::{BatchEnv, EnvConfig, Memory, NATURE_LIMIT, State, Vehicle, unit_heading};
use ppo::{ActorCritic, IterationLog, PpoConfig, TrainError, Trainer, Update, VecEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rarl::{
    AdversarialEnv, NatureConfig, Parametrisation, Push, RarlTrainer, Role, angle_push,
    nature_disturbances,
};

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
        memory: dynamics::Memory::State,
        ..EnvConfig::default()
    }
}

/// A fresh, empty folder of this test process, named `name`: removed when
/// the test passes.
fn temp_dir(name: &str) -> TempDir {
    TempDir::new(&format!("rarl-test-{name}"))
}

fn untimed(logs: [IterationLog; 2]) -> String {
    let strip = |log: IterationLog| IterationLog {
        rollout_seconds: 0.0,
        update_seconds: 0.0,
        ..log
    };
    format!("{:?}", logs.map(strip))
}

/// One step of `batch` with nature learning (its actions `nature_actions`)
/// and `vehicle` acting from a fixed RNG on `observation`; the vehicle's
/// thrusts, replayed from the same draw.
fn step_as_nature(
    batch: &mut BatchEnv,
    vehicle: &ActorCritic,
    observation: &[f32],
    nature_actions: &[f32],
) -> Vec<[f64; 2]> {
    let mut vehicle_rng = ChaCha8Rng::seed_from_u64(3);
    let mut replay_rng = vehicle_rng.clone();
    AdversarialEnv::new(batch, vehicle, &mut vehicle_rng, Role::Nature).step(nature_actions);
    vehicle
        .sample_action(&vehicle.input(observation), &mut replay_rng)
        .to_row_major()
        .chunks_exact(2)
        .map(|a| unit_heading([f64::from(a[0]), f64::from(a[1])], 1.0))
        .collect()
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
    // Nature learns; the vehicle acts from its policy. Replay eq. (1) by hand.
    let nature_actions = [3.0f32, 4.0, -0.1, 0.0];
    let thrusts = step_as_nature(&mut batch, &vehicle, &observation, &nature_actions);
    let disturbances = nature_disturbances(&nature_actions);
    assert_eq!(&disturbances[..2], &unit_heading([3.0, 4.0], NATURE_LIMIT));
    assert!((disturbances[0].hypot(disturbances[1]) - 0.5).abs() < 1e-15);
    assert!((disturbances[2].hypot(disturbances[3]) - 0.5).abs() < 1e-15);
    for (i, start) in starts.iter().enumerate() {
        let thrust = thrusts[i];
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
fn nature_pushes_on_top_of_the_field_where_there_is_one() {
    // Robust domain randomisation: the sea's field plus nature's push.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let vehicle = ActorCritic::new(4, ppo::ACT_DIM, &[8], -0.5, false, &mut rng);
    let config = EnvConfig {
        randomized_disturbance: Some(dynamics::FieldFamilies::default()),
        ..EnvConfig::default()
    };
    let mut batch = BatchEnv::new(config, 2, 9).unwrap();
    let starts = [batch.state(0), batch.state(1)];
    let fields = [batch.field(0).clone(), batch.field(1).clone()];
    let mut observation = vec![0.0f32; 8];
    batch.observations_into(&mut observation);
    let nature_actions = [3.0f32, 4.0, -0.1, 0.0];
    let thrusts = step_as_nature(&mut batch, &vehicle, &observation, &nature_actions);
    let pushes = nature_disturbances(&nature_actions);
    for (i, start) in starts.iter().enumerate() {
        let thrust = thrusts[i];
        let [fx, fy] = fields[i].at(start.x, start.y);
        assert!(fx != 0.0 || fy != 0.0, "env {i} drew a field");
        let expected =
            Vehicle::default().step(start, thrust, [fx + pushes[2 * i], fy + pushes[2 * i + 1]]);
        assert_eq!(batch.state(i), expected, "env {i}");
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

/// A checkpoint's text as a file written before checksums existed: the
/// `"checksum"` entry removed, so that an edit reaches the consistency checks.
fn without_checksum(text: &str) -> String {
    let from = text.find("\"checksum\":\"").expect("a checksum");
    let to = from + text[from..].find("\",").expect("its end") + 2;
    format!("{}{}", &text[..from], &text[to..])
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
        without_checksum(&text).replacen("\"memory\":false", "\"memory\":true", 1),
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
        "training diverged at iteration 1 in the nature player's update: policy loss is NaN"
    );
}

/// FNV-1a over a string, for pinning a whole training state in a test.
fn fingerprint(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |hash, byte| {
        (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn the_papers_robust_training_is_unchanged_bit_for_bit() {
    // Both players after four iterations of the paper's robust training,
    // with and without memory, pinned when nature got settings of its own
    // and memory its variants: with none given, nothing of the paper's
    // method may change.
    for (env, expected) in [
        (EnvConfig::default(), 8405149666264959188u64),
        (memory(), 16628170220580600033),
    ] {
        let mut trainer = RarlTrainer::new(env, small(3)).unwrap();
        let mut logs = String::new();
        while !trainer.is_done() {
            logs.push_str(&untimed(trainer.iterate().unwrap()));
        }
        // Both learners (networks, Adam moments, RNGs) and every log row.
        let state = serde_json::to_string(&(&trainer.vehicle, &trainer.nature)).unwrap() + &logs;
        assert_eq!(fingerprint(&state), expected);
    }
}

/// A nature of its own: angle pushes that persist, two updates per vehicle
/// update, a log-std cap, a warmed-up budget, and state-and-thrust memory.
fn own_nature() -> NatureConfig {
    NatureConfig {
        parametrisation: Parametrisation::Angle,
        persistence: 0.8,
        updates: 2,
        log_std_max: -0.7,
        budget_warmup: 3,
        ..NatureConfig::default()
    }
}

fn state_action() -> EnvConfig {
    EnvConfig {
        memory: Memory::History(1),
        ..EnvConfig::default()
    }
}

#[test]
fn nature_with_default_settings_is_the_papers_but_for_its_entropy_bonus() {
    // The defaults of a [nature] section are the paper's nature, except
    // that its entropy bonus is its own (0): with a vehicle that has none
    // either, the two runs are the same run.
    let config = PpoConfig {
        ent_coef: 0.0,
        ..small(5)
    };
    let mut paper = RarlTrainer::new(memory(), config.clone()).unwrap();
    let mut own =
        RarlTrainer::with_nature(memory(), config, Some(NatureConfig::default())).unwrap();
    for _ in 0..2 {
        assert_eq!(
            untimed(paper.iterate().unwrap()),
            untimed(own.iterate().unwrap())
        );
    }
    assert!(paper.vehicle == own.vehicle && paper.nature == own.nature);
}

#[test]
fn nature_of_its_own_acts_learns_and_resumes_as_configured() {
    let mut trainer =
        RarlTrainer::with_nature(state_action(), small(2), Some(own_nature())).unwrap();
    // One angle per action, observations with the last thrust.
    assert_eq!(trainer.nature.agent.act_dim(), 1);
    assert_eq!(trainer.vehicle.agent.obs_dim, 10);
    let [vehicle_log, nature_log] = trainer.iterate().unwrap();
    // The vehicle's phase, then two of nature's.
    assert_eq!((vehicle_log.env_steps, nature_log.env_steps), (160, 480));
    let log_std = trainer
        .nature
        .agent
        .pi_params
        .value(trainer.nature.agent.log_std);
    assert!(log_std.as_slice().iter().all(|&v| v <= -0.7), "{log_std:?}");

    // A checkpoint holds nature's settings and its pushes in flight.
    let dir = temp_dir("own-nature");
    let path = dir.join("checkpoint.json");
    trainer.save(&path).unwrap();
    let mut resumed = RarlTrainer::load(&path).unwrap();
    assert_eq!(resumed.nature_config, Some(own_nature()));
    for _ in 0..3 {
        assert_eq!(
            untimed(trainer.iterate().unwrap()),
            untimed(resumed.iterate().unwrap())
        );
    }
    assert!(resumed == trainer);
    // A bad nature section is refused, naming the key.
    let err = RarlTrainer::with_nature(
        state_action(),
        small(2),
        Some(NatureConfig {
            budget: -1.0,
            ..own_nature()
        }),
    )
    .err()
    .unwrap();
    assert_eq!(
        err.to_string(),
        "nature config: `budget` must be in (0, 10] (the thrust is 1), got -1"
    );
}

#[test]
fn a_persistent_push_follows_natures_angles_slowly() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let vehicle = ActorCritic::new(4, ppo::ACT_DIM, &[8], -0.5, false, &mut rng);
    let mut batch = BatchEnv::new(EnvConfig::default(), 2, 3).unwrap();
    let mut vehicle_rng = ChaCha8Rng::seed_from_u64(5);
    let push = Push {
        parametrisation: Parametrisation::Angle,
        budget: 0.5,
        persistence: 0.75,
    };
    let mut last = Vec::new();
    let mut step = |batch: &mut BatchEnv, last: &mut Vec<f64>, angles: [f32; 2]| {
        let before = [batch.state(0), batch.state(1)];
        AdversarialEnv::new(batch, &vehicle, &mut vehicle_rng, Role::Nature)
            .with_push(push, last)
            .step(&angles);
        before
    };
    // The first step of an episode is its first push, whole.
    let before = step(&mut batch, &mut last, [0.0, 1.0]);
    let first: Vec<[f64; 2]> = (0..2)
        .map(|i| angle_push([0.0, 1.0][i], 0.5, before[i].x, before[i].y))
        .collect();
    assert_eq!(last, [first[0], first[1]].concat());
    // Then d = ρ d_prev + (1 − ρ) push.
    let before = step(&mut batch, &mut last, [2.0, -1.0]);
    for i in 0..2 {
        let fresh = angle_push([2.0, -1.0][i], 0.5, before[i].x, before[i].y);
        for axis in 0..2 {
            let expected = 0.75 * first[i][axis] + 0.25 * fresh[axis];
            assert_eq!(last[2 * i + axis], expected, "env {i}");
        }
    }
}
