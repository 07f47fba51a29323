//! The sweep end to end on a tiny profile: resuming after an interruption
//! gives the same tables as an uninterrupted run, whatever the threads.

use std::path::{Path, PathBuf};

use experiments::{
    Job, Method, Profile, RunOptions, SweepPaths, TrainConfig, jobs, read_job_result,
    render_results, run_files, run_sweep, run_training, shard,
};
use ppo::Trainer;

const TINY: &str = include_str!("data/tiny.toml");

fn temp_root(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sweep-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tables(root: &Path, profile: &Profile) -> Vec<(&'static str, String)> {
    let paths = SweepPaths::new(root, profile);
    let results: Vec<_> = jobs(profile)
        .iter()
        .map(|job| {
            read_job_result(&paths, profile, job)
                .unwrap()
                .expect("every job is done")
        })
        .collect();
    render_results(profile, &results).unwrap()
}

#[test]
fn an_interrupted_sweep_resumes_to_the_same_tables() {
    let profile = Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap();
    profile.validate().unwrap();
    let all = jobs(&profile);

    // Uninterrupted, on two threads.
    let straight = temp_root("straight");
    let failures = run_sweep(
        &SweepPaths::new(&straight, &profile),
        &profile,
        &all,
        2,
        false,
        true,
    )
    .unwrap();
    assert!(failures.is_empty(), "{failures:?}");

    // Interrupted: one shard's jobs finished, and one PPO job killed after its
    // first checkpoint (iteration 1 of 2), with its log already holding a row
    // of the lost iteration 2.
    let resumed = temp_root("resumed");
    let paths = SweepPaths::new(&resumed, &profile);
    let first_shard = shard(&all, 1, 3);
    assert!(
        run_sweep(&paths, &profile, &first_shard, 1, false, true)
            .unwrap()
            .is_empty()
    );
    let killed = Job {
        method: Method::Ppo,
        disturbance: Some("constant".into()),
        seed: Some(0),
    };
    assert!(!first_shard.contains(&killed));
    let dir = paths.run_dir(&killed);
    // Train it fully once to get its config and log, then roll the
    // checkpoint back to iteration 1 and drop the summary.
    run_sweep(
        &paths,
        &profile,
        std::slice::from_ref(&killed),
        1,
        false,
        true,
    )
    .unwrap();
    let config = TrainConfig::from_file(&dir.join(run_files::CONFIG)).unwrap();
    std::fs::remove_file(paths.job_result(&killed)).unwrap();
    std::fs::remove_file(dir.join(run_files::SUMMARY_JSON)).unwrap();
    let mut partial = Trainer::new(config.env.clone(), config.ppo.clone()).unwrap();
    partial.iterate().unwrap();
    partial.save(&dir.join(run_files::CHECKPOINT)).unwrap();

    // Run the whole sweep again, on one thread: finished jobs are skipped,
    // the killed one resumes.
    assert!(
        run_sweep(&paths, &profile, &all, 1, false, true)
            .unwrap()
            .is_empty()
    );
    assert_eq!(tables(&resumed, &profile), tables(&straight, &profile));
    // The resumed log has one row per iteration, as the straight one.
    let log = std::fs::read_to_string(dir.join("log_vehicle.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 2, "{log}");
}

#[test]
fn a_finished_training_run_is_refused_as_a_new_run() {
    let root = temp_root("refuse");
    let config = TrainConfig::default();
    std::fs::write(root.join("something"), "x").unwrap();
    let err = run_training(
        &root,
        &config,
        RunOptions {
            resume: false,
            quiet: true,
        },
        None,
    )
    .unwrap_err();
    assert!(err.contains("is not empty"), "{err}");
    let err = run_training(
        &root.join("new"),
        &config,
        RunOptions {
            resume: true,
            quiet: true,
        },
        None,
    )
    .unwrap_err();
    assert!(err.contains("has no checkpoint"), "{err}");
}

#[test]
fn the_committed_profiles_are_valid_and_paper_is_the_authors_protocol() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let quick = Profile::from_file(&root.join("configs/quick.toml")).unwrap();
    assert_eq!(quick.seeds.len(), 5);
    let paper = Profile::from_file(&root.join("configs/paper.toml")).unwrap();
    let authors = ppo::PpoConfig {
        iterations: 2000,
        ..ppo::PpoConfig::spinning_up()
    };
    assert_eq!(paper.ppo, authors);
    assert_eq!(paper.robust, authors);
    assert_eq!(paper.seeds, (0..10).collect::<Vec<u64>>());
    // 4 × 10 PPO jobs, 2 × 10 robust jobs, 4 baseline and 4 oracle jobs,
    // and the baseline's and the oracle's suite jobs.
    assert_eq!(jobs(&paper).len(), 40 + 20 + 8 + 2);
    // Both measure robustness on the committed suite, which is drawn from a
    // seed other than the validation starts'.
    for profile in [&quick, &paper] {
        assert!(profile.suite().unwrap().is_some());
    }
}
