//! The sweep end to end on a tiny profile: resuming after an interruption
//! gives the same tables as an uninterrupted run, whatever the threads.

#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
use temp_dir::TempDir;

use std::path::{Path, PathBuf};

use experiments::{
    Evaluated, Job, JobStatus, Method, Profile, RunOptions, SweepPaths, TrainConfig, job_status,
    jobs, read_job_result, render_results, run_files, run_sweep, run_training, shard,
};
use ppo::Trainer;

const TINY: &str = include_str!("data/tiny.toml");

/// A fresh, empty folder of this test process, named `name`: removed when
/// the test passes.
fn temp_root(name: &str) -> TempDir {
    TempDir::new(&format!("sweep-test-{name}"))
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
    let err = run_training(&root, &config, options(false), None).unwrap_err();
    assert!(err.contains("is not empty"), "{err}");
    let err = run_training(&root.join("new"), &config, options(true), None).unwrap_err();
    assert!(
        err.contains("holds no run (start it without --resume)"),
        "{err}"
    );
    // A checkpoint without its config: no circular advice.
    let orphan = root.join("orphan");
    std::fs::create_dir_all(&orphan).unwrap();
    std::fs::write(orphan.join(run_files::CHECKPOINT), "{}").unwrap();
    let err = run_training(&orphan, &config, options(true), None).unwrap_err();
    assert!(
        err.contains("holds a checkpoint but no config.toml: restore it"),
        "{err}"
    );
    // A file where the run would be, resumed or not.
    for resume in [false, true] {
        let err =
            run_training(&root.join("something"), &config, options(resume), None).unwrap_err();
        assert!(err.contains("something is a file, not a folder"), "{err}");
    }
}

/// A PPO run small enough for a test, checkpointed every iteration.
fn tiny_run(iterations: u32, anneal_lr: bool) -> TrainConfig {
    TrainConfig {
        checkpoint_every: 1,
        ppo: ppo::PpoConfig {
            iterations,
            anneal_lr,
            n_envs: 4,
            n_steps: 30,
            hidden_sizes: vec![8],
            update: ppo::Update::Minibatch {
                epochs: 1,
                minibatches: 2,
                max_grad_norm: 0.5,
                target_kl: 0.0,
            },
            ..ppo::PpoConfig::fast()
        },
        ..TrainConfig::default()
    }
}

/// Run options: resume or not, quietly.
fn options(resume: bool) -> RunOptions {
    RunOptions {
        resume,
        quiet: true,
    }
}

#[test]
fn a_run_killed_before_its_first_checkpoint_resumes_by_starting_over() {
    let root = temp_root("killed-early");
    let config = TrainConfig {
        checkpoint_every: 2,
        ..tiny_run(2, true)
    };
    let straight = run_training(&root.join("straight"), &config, options(false), None).unwrap();
    // Killed during iteration 2, before the checkpoint at 2: its config and a
    // log row of iteration 1 are on disk, and a temporary of the checkpoint.
    let dir = root.join("killed");
    run_training(&dir, &config, options(false), None).unwrap();
    for file in [
        run_files::CHECKPOINT,
        run_files::SUMMARY_JSON,
        run_files::SUMMARY_MD,
    ] {
        std::fs::remove_file(dir.join(file)).unwrap();
    }
    std::fs::write(dir.join(".checkpoint.json.99999.tmp"), "half").unwrap();
    // Starting it anew is refused (it is not empty), resuming starts it over.
    let err = run_training(&dir, &config, options(false), None).unwrap_err();
    assert!(err.contains("resume it with --resume"), "{err}");
    let resumed = run_training(&dir, &config, options(true), None).unwrap();
    assert_eq!(resumed, straight);
    let log = std::fs::read_to_string(dir.join("log_vehicle.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 2, "{log}");
    // Resuming under settings that train something else names the keys; a
    // new `checkpoint_every` alone is fine.
    let other = TrainConfig {
        ppo: ppo::PpoConfig {
            iterations: 3,
            seed: 7,
            ..config.ppo.clone()
        },
        ..config.clone()
    };
    let err = run_training(&dir, &other, options(true), None).unwrap_err();
    assert!(
        err.contains("ppo.iterations (2 against 3)") && err.contains("ppo.seed (0 against 7)"),
        "{err}"
    );
    let every = TrainConfig {
        checkpoint_every: 1,
        ..config.clone()
    };
    assert_eq!(
        run_training(&dir, &every, options(true), None).unwrap(),
        straight
    );
}

#[test]
fn a_run_missing_its_checkpoint_beside_a_summary_is_refused_unchanged() {
    // Refused as "not empty" only after its config and logs were removed,
    // so the next resume found a different run again.
    let root = temp_root("damaged");
    let config = tiny_run(2, true);
    let dir = root.join("damaged");
    run_training(&dir, &config, options(false), None).unwrap();
    std::fs::remove_file(dir.join(run_files::CHECKPOINT)).unwrap();
    std::fs::remove_file(dir.join(run_files::SUMMARY_JSON)).unwrap();
    let before = snapshot(&dir);
    for _ in 0..2 {
        let err = run_training(&dir, &config, options(true), None).unwrap_err();
        assert!(
            err.contains("holds summary.md but no checkpoint.json"),
            "{err}"
        );
        assert_eq!(snapshot(&dir), before);
    }
}

/// The tiny profile, its paths under `root`, and its first PPO job.
fn tiny_ppo_job(root: &Path) -> (Profile, SweepPaths, Job) {
    let profile = Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap();
    let paths = SweepPaths::new(root, &profile);
    let job = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::Ppo)
        .unwrap();
    (profile, paths, job)
}

#[test]
fn fresh_leaves_a_run_that_another_process_trains() {
    let root = temp_root("fresh-locked");
    let (profile, paths, job) = tiny_ppo_job(&root);
    let one = std::slice::from_ref(&job);
    assert!(
        run_sweep(&paths, &profile, one, 1, false, true)
            .unwrap()
            .is_empty()
    );
    let dir = paths.run_dir(&job);
    let before = snapshot(&dir);
    let result = std::fs::read(paths.job_result(&job)).unwrap();
    // Another process (here: a lock held by the test) trains in the run.
    let lock = experiments::FolderLock::acquire(&dir, "a test's run").unwrap();
    let err = run_sweep(&paths, &profile, one, 1, true, true).unwrap_err();
    assert!(err.contains("in use by another process"), "{err}");
    assert_eq!(snapshot(&dir), before);
    assert_eq!(std::fs::read(paths.job_result(&job)).unwrap(), result);
    // Once it is free, --fresh starts the job over, to the same result.
    drop(lock);
    assert!(
        run_sweep(&paths, &profile, one, 1, true, true)
            .unwrap()
            .is_empty()
    );
    assert_eq!(
        read_job_result(&paths, &profile, &job).unwrap().unwrap(),
        serde_json::from_slice(&result).unwrap()
    );
}

/// Every file of a run directory with its bytes (the lock aside).
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name != ".lock")
        .map(|name| (name.clone(), std::fs::read(dir.join(&name)).unwrap()))
        .collect();
    files.sort();
    files
}

#[test]
fn a_refused_resume_leaves_the_run_as_it_was() {
    let root = temp_root("refused-resume");
    let config = tiny_run(2, false);
    let dir = root.join("run");
    run_training(&dir, &config, options(false), None).unwrap();
    let other = TrainConfig {
        ppo: ppo::PpoConfig {
            seed: 9,
            ..config.ppo.clone()
        },
        ..config.clone()
    };
    run_training(&root.join("other"), &other, options(false), None).unwrap();
    let longer = tiny_run(4, false);

    // Another run's checkpoint, under a config that extends the run.
    let own = std::fs::read(dir.join(run_files::CHECKPOINT)).unwrap();
    std::fs::copy(
        root.join("other").join(run_files::CHECKPOINT),
        dir.join(run_files::CHECKPOINT),
    )
    .unwrap();
    let before = snapshot(&dir);
    let err = run_training(&dir, &longer, options(true), None).unwrap_err();
    assert!(err.contains("trained under another config"), "{err}");
    assert_eq!(snapshot(&dir), before, "the refused resume changed the run");

    // Its own checkpoint, but a log that lacks a row before it, or is
    // empty, or gone: refused, naming the log, and nothing changes.
    std::fs::write(dir.join(run_files::CHECKPOINT), own).unwrap();
    let log = dir.join("log_vehicle.csv");
    let full_log = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = full_log.lines().collect();
    assert_eq!(lines.len(), 3, "{full_log}");
    for (damaged, expected) in [
        (
            format!("{}\n{}\n", lines[0], lines[2]),
            "row 1 is iteration 2",
        ),
        (format!("{}\n", lines[0]), "ends before iteration 1"),
        (String::new(), "header line is missing"),
        (format!("{}\n", lines[1]), "corrupt log"),
    ] {
        std::fs::write(&log, &damaged).unwrap();
        let before = snapshot(&dir);
        let err = run_training(&dir, &longer, options(true), None).unwrap_err();
        assert!(
            err.contains(expected) && err.contains("log_vehicle.csv"),
            "{damaged:?}: {err}"
        );
        assert_eq!(snapshot(&dir), before, "{damaged:?}: the run changed");
    }
    std::fs::remove_file(&log).unwrap();
    let err = run_training(&dir, &longer, options(true), None).unwrap_err();
    assert!(err.contains("the log is missing"), "{err}");

    // A row torn by a kill after the checkpoint is dropped with the other
    // rows past it, and the run trains on to the same log as a straight run.
    std::fs::write(&log, format!("{full_log}3,120,0,Na")).unwrap();
    let resumed = run_training(&dir, &longer, options(true), None).unwrap();
    let straight = run_training(&root.join("straight"), &longer, options(false), None).unwrap();
    assert_eq!(resumed, straight);
    // The same rows but for the timings (the last two columns).
    let untimed = |path: &Path| -> Vec<String> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(|line| line.rsplitn(3, ',').nth(2).unwrap().to_owned())
            .collect()
    };
    let straight_log = untimed(&root.join("straight").join("log_vehicle.csv"));
    assert_eq!(straight_log.len(), 1 + 4);
    assert_eq!(untimed(&log), straight_log);
}

#[test]
fn only_settings_that_change_results_make_a_sweep_redo_a_job() {
    let root = temp_root("settings");
    let (profile, paths, job) = tiny_ppo_job(&root);
    assert!(
        run_sweep(&paths, &profile, std::slice::from_ref(&job), 1, false, true)
            .unwrap()
            .is_empty()
    );
    let first = read_job_result(&paths, &profile, &job).unwrap().unwrap();
    // Another `checkpoint_every`: the result is still current, the run kept.
    let every = Profile::parse(
        &TINY.replace("checkpoint_every = 1", "checkpoint_every = 5"),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap();
    assert_eq!(
        read_job_result(&paths, &every, &job).unwrap(),
        Some(first.clone())
    );
    // Another `figure_starts`: the result is stale and re-made from the
    // finished run, whose trajectories it now has one more of.
    let figure = Profile::parse(
        &TINY.replace("figure_starts = 2", "figure_starts = 3"),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap();
    assert_eq!(read_job_result(&paths, &figure, &job).unwrap(), None);
    assert!(
        run_sweep(&paths, &figure, std::slice::from_ref(&job), 1, false, true)
            .unwrap()
            .is_empty()
    );
    let redone = read_job_result(&paths, &figure, &job).unwrap().unwrap();
    assert_eq!(redone.evaluations[0].figure_trajectories.len(), 3);
    assert_eq!(redone.curve, first.curve);
    // Settings that change training: the job fails, naming the keys, and
    // the run is kept.
    let seeds = Profile::parse(
        &TINY.replacen("iterations = 2", "iterations = 3", 1),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap();
    let failures = run_sweep(&paths, &seeds, std::slice::from_ref(&job), 1, false, true).unwrap();
    assert_eq!(failures.len(), 1);
    assert!(
        failures[0].1.contains("ppo.iterations (2 against 3)"),
        "{failures:?}"
    );
    // Why a longer run cannot train on, and the remedy for this job alone.
    assert!(
        failures[0]
            .1
            .contains("its learning rates anneal to 0 over its own length")
            && failures[0]
                .1
                .contains("remove that run folder to train this job over"),
        "{failures:?}"
    );
    assert!(paths.run_dir(&job).join(run_files::SUMMARY_JSON).exists());
    // A hand-edited result is refused by name.
    let path = paths.job_result(&job);
    let text = std::fs::read_to_string(&path).unwrap();
    let edited = text.replacen("\"lengths\":[", "\"lengths\":[100000,", 1);
    std::fs::write(&path, edited).unwrap();
    let err = read_job_result(&paths, &figure, &job).unwrap_err();
    assert!(err.contains("lengths") || err.contains("steps"), "{err}");
}

/// The stale reason of `job`'s result under `profile` (panics if current).
fn stale_reason(paths: &SweepPaths, profile: &Profile, job: &Job) -> String {
    match job_status(paths, profile, job).unwrap() {
        JobStatus::Stale(reason) => reason,
        other => panic!("{job}: {other:?}, not stale"),
    }
}

#[test]
fn evaluation_settings_make_a_result_stale_by_name() {
    let root = temp_root("evaluated");
    let (profile, paths, ppo) = tiny_ppo_job(&root);
    let baseline = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::Baseline && j.disturbance.is_some())
        .unwrap();
    let both = [ppo.clone(), baseline.clone()];
    assert!(
        run_sweep(&paths, &profile, &both, 1, false, true)
            .unwrap()
            .is_empty()
    );
    for job in &both {
        let result = read_job_result(&paths, &profile, job).unwrap().unwrap();
        assert_eq!(
            result.evaluated,
            Some(Evaluated::of(&profile, job).unwrap()),
            "{job}"
        );
    }
    let variant = |from: &str, to: &str| {
        assert!(TINY.contains(from), "{from}");
        Profile::parse(&TINY.replacen(from, to, 1), "tiny", Path::new("tests/data")).unwrap()
    };
    // Another friction: the baseline, which records no training config,
    // is stale by the key.
    let friction = Profile::parse(
        &format!("{TINY}\n[env]\nfriction = 0.75\n"),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap();
    let reason = stale_reason(&paths, &friction, &baseline);
    assert!(
        reason.contains("env.friction (0.5 against 0.75)"),
        "{reason}"
    );
    // Other validation starts: both are stale, naming the key.
    let seed = variant("seed = 3", "seed = 4");
    for job in &both {
        let reason = stale_reason(&paths, &seed, job);
        assert!(
            reason.contains("validation.seed (3 against 4)"),
            "{job}: {reason}"
        );
    }
    // Other oracle options touch neither.
    let oracle = variant("max_iterations = 20", "max_iterations = 21");
    for job in &both {
        assert!(
            read_job_result(&paths, &oracle, job).unwrap().is_some(),
            "{job}"
        );
    }
    // Re-running under the new seed re-evaluates the finished run without
    // retraining it: the same curve and test outcomes, other validation ones.
    let first = read_job_result(&paths, &profile, &ppo).unwrap().unwrap();
    assert!(
        run_sweep(&paths, &seed, &both, 1, false, true)
            .unwrap()
            .is_empty()
    );
    let redone = read_job_result(&paths, &seed, &ppo).unwrap().unwrap();
    assert_eq!(redone.curve, first.curve);
    assert_eq!(
        redone.evaluations[0].test_deterministic,
        first.evaluations[0].test_deterministic
    );
    assert_ne!(
        redone.evaluations[0].validation_deterministic,
        first.evaluations[0].validation_deterministic
    );
    // A result written before the settings were recorded is taken as it
    // is, but other validation counts still make it stale, not corrupt.
    let path = paths.job_result(&baseline);
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("evaluated").unwrap();
    std::fs::write(&path, json.to_string()).unwrap();
    assert!(read_job_result(&paths, &seed, &baseline).unwrap().is_some());
    let count = variant("count = 5", "count = 6");
    let reason = stale_reason(&paths, &count, &baseline);
    assert!(
        reason.contains("evaluated on 5 validation starts") && reason.contains("has 6"),
        "{reason}"
    );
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
    // The cluster script's array has one task per job, and each task takes
    // its shard of as many.
    let sbatch = std::fs::read_to_string(root.join("docs/paper.sbatch")).unwrap();
    let n = jobs(&paper).len();
    assert!(
        sbatch.contains(&format!("--array=1-{n}\n"))
            && sbatch.contains(&format!("--shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\"")),
        "docs/paper.sbatch does not run {n} tasks of 1/{n}:\n{sbatch}"
    );
    // Both measure robustness on the committed suite, which is drawn from a
    // seed other than the validation starts'.
    for profile in [&quick, &paper] {
        assert!(profile.suite().unwrap().is_some());
    }
    // A profile measuring robustness needs the oracle to measure against:
    // refused before any job runs, not after the sweep.
    let text = std::fs::read_to_string(root.join("configs/quick.toml"))
        .unwrap()
        .replace(", \"oracle\"]", "]");
    assert!(!text.contains("\"oracle\"]"));
    let err = Profile::parse(&text, "no-oracle.toml", &root.join("configs")).unwrap_err();
    assert!(
        err.contains("add \"oracle\" to `methods`, or remove the section"),
        "{err}"
    );
}

#[test]
fn the_generalisation_profile_trains_the_quick_profiles_agents_and_scores_them_beyond() {
    // Its claim: the same jobs, trained exactly as in the quick profile (so
    // the same agents bit for bit), scored on a suite of its own.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let quick = Profile::from_file(&root.join("configs/quick.toml")).unwrap();
    let beyond = Profile::from_file(&root.join("configs/generalisation.toml")).unwrap();
    beyond.validate().unwrap();
    let (ours, theirs) = (jobs(&beyond), jobs(&quick));
    assert_eq!(ours.len(), theirs.len());
    for (job, same) in ours.iter().zip(&theirs) {
        assert_eq!(job.id(), same.id());
        assert_eq!(
            beyond.job_train_config(job).unwrap(),
            quick.job_train_config(same).unwrap(),
            "{job}"
        );
    }
    // 20 PPO runs, 10 of the paper's robust training, 5 of the promoted method.
    let trained = ours
        .iter()
        .filter(|job| beyond.job_train_config(job).unwrap().is_some())
        .count();
    assert_eq!(trained, 35);
    let suite = beyond.suite().unwrap().unwrap();
    let heldout = quick.suite().unwrap().unwrap();
    assert_eq!((suite.name.as_str(), suite.fields.len()), ("beyond", 12));
    assert_ne!(suite.starts, heldout.starts);
    // Every field but the swirl on the goal (the families' edge case) lies
    // outside the families' ranges (crates/dynamics/src/families.rs): no
    // family's shape, or a magnitude beyond [0.1, 1], or a centre or axis
    // beyond the arena, or a breadth beyond [1, 6].
    let families = dynamics::FieldFamilies::default();
    let outside = |field: &disturbances::Field| {
        use disturbances::Field;
        let beyond_arena = |v: f64| v.abs() > families.arena;
        let odd_breadth = |w: f64| !(families.breadth[0]..=families.breadth[1]).contains(&w);
        let peak = field.peak_magnitude();
        dynamics::FieldFamily::of(field).is_none()
            || !(families.magnitude[0]..=families.magnitude[1]).contains(&peak)
            || match *field {
                Field::Swirl { x0, y0, .. } => beyond_arena(x0) || beyond_arena(y0),
                Field::CurrentH { y0: axis, w, .. } | Field::CurrentV { x0: axis, w, .. } => {
                    beyond_arena(axis) || odd_breadth(w)
                }
                _ => false,
            }
    };
    for field in &suite.fields {
        assert_eq!(
            outside(&field.disturbance),
            field.name != "swirl-on-goal",
            "{}",
            field.name
        );
    }
}

#[test]
fn a_finished_run_trains_on_to_more_iterations_when_that_is_sound() {
    let root = temp_root("extend");
    let config = tiny_run;
    let straight = run_training(
        &root.join("straight"),
        &config(4, false),
        options(false),
        None,
    )
    .unwrap();
    let dir = root.join("extended");
    run_training(&dir, &config(2, false), options(false), None).unwrap();
    // More iterations and another seed: the seed is what is refused, named
    // alone (more iterations would be allowed).
    let mut reseeded = config(4, false);
    reseeded.ppo.seed += 1;
    let err = run_training(&dir, &reseeded, options(true), None).unwrap_err();
    assert!(
        err.contains("ppo.seed (") && !err.contains("ppo.iterations"),
        "{err}"
    );
    let extended = run_training(&dir, &config(4, false), options(true), None).unwrap();
    assert_eq!(extended, straight);
    let log = std::fs::read_to_string(dir.join("log_vehicle.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 4, "{log}");
    // With annealed learning rates a longer run is another run: refused.
    let annealed = root.join("annealed");
    run_training(&annealed, &config(2, true), options(false), None).unwrap();
    let err = run_training(&annealed, &config(4, true), options(true), None).unwrap_err();
    assert!(
        err.contains("ppo.iterations (2 against 4)") && err.contains("anneal over its length"),
        "{err}"
    );
    // Fewer iterations are refused as such, annealed or not.
    let err = run_training(&annealed, &config(1, true), options(true), None).unwrap_err();
    assert!(
        err.contains("ppo.iterations (2 against 1)")
            && err.contains("never cut to fewer iterations")
            && !err.contains("more iterations"),
        "{err}"
    );
}

#[test]
fn results_name_the_profile_file_they_came_from() {
    // Inside the current directory (a crate's, under `cargo test`): relative
    // to it, however it was spelled.
    let cwd = std::env::current_dir().unwrap();
    for spelling in [
        PathBuf::from("tests/data/tiny.toml"),
        PathBuf::from("./tests/data/tiny.toml"),
        cwd.join("tests/data/tiny.toml"),
    ] {
        let profile = Profile::from_file(&spelling).unwrap();
        assert_eq!(profile.file_label(), "tests/data/tiny.toml", "{spelling:?}");
    }
    // Elsewhere, named `mine.toml` though the profile is `tiny`: that path,
    // not configs/tiny.toml.
    let root = temp_root("provenance");
    let elsewhere = root.join("mine.toml");
    std::fs::write(&elsewhere, TINY).unwrap();
    std::fs::copy("tests/data/tiny_suite.toml", root.join("tiny_suite.toml")).unwrap();
    let profile = Profile::from_file(&elsewhere).unwrap();
    assert_eq!(profile.name, "tiny");
    assert_eq!(profile.file_label(), elsewhere.display().to_string());
    // Not read from a file: the committed profiles' place.
    let parsed = Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap();
    assert_eq!(parsed.file_label(), "configs/tiny.toml");
}

#[test]
fn a_result_that_does_not_hold_what_its_job_makes_is_refused() {
    let root = temp_root("structure");
    let profile = Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap();
    let paths = SweepPaths::new(&root, &profile);
    // PPO on the swirl, seed 1: evaluated on the swirl, scored on the
    // suite and attacked (`attack_seeds = [1]`).
    let job = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::Ppo && j.seed == Some(1))
        .unwrap();
    assert!(
        run_sweep(&paths, &profile, std::slice::from_ref(&job), 1, false, true)
            .unwrap()
            .is_empty()
    );
    let path = paths.job_result(&job);
    let made: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let refused = |edit: &dyn Fn(&mut serde_json::Value), expected: &str| {
        let mut edited = made.clone();
        edit(&mut edited);
        std::fs::write(&path, serde_json::to_string(&edited).unwrap()).unwrap();
        let err = read_job_result(&paths, &profile, &job).unwrap_err();
        assert!(
            err.contains(expected) && err.contains("hand-edited"),
            "{expected}: {err}"
        );
    };
    // Each of these made the tables count a seed wrongly, or drew them
    // from what no job makes.
    refused(
        &|r| r["evaluations"] = serde_json::json!([]),
        "evaluations under []",
    );
    refused(
        &|r| {
            let first = r["evaluations"][0].clone();
            r["evaluations"].as_array_mut().unwrap().push(first);
        },
        "evaluations under [\"swirl\", \"swirl\"]",
    );
    refused(
        &|r| r["evaluations"][0]["disturbance"] = "constant".into(),
        "the job evaluates under [\"swirl\"]",
    );
    refused(
        &|r| r["robustness"]["attack"] = serde_json::Value::Null,
        "holds no attack",
    );
    refused(
        &|r| r["robustness"]["attack"]["budget"] = 0.25.into(),
        "budget 0.25",
    );
    refused(
        &|r| r["robustness"]["suite"][0]["field"] = "elsewhere".into(),
        "held-out scores are for the fields",
    );
    refused(&|r| r["curve"][0] = (-9e307).into(), "outside [-");
    refused(
        &|r| r["curve"] = serde_json::json!([]),
        "curve has 0 iterations",
    );
    refused(
        &|r| {
            let test = &mut r["evaluations"][0]["test_deterministic"];
            test["lengths"][0] = 5.into();
            test["reached"][0] = false.into();
        },
        "ended after 5 steps without reaching the goal",
    );
    // A key no job writes, at the top or within: refused, naming it (it
    // was read past, and a misspelt key went unnoticed).
    for pointer in [
        "",
        "/evaluations/0",
        "/evaluations/0/test_deterministic",
        "/robustness",
        "/robustness/attack",
        "/job",
    ] {
        let mut edited = made.clone();
        edited
            .pointer_mut(pointer)
            .unwrap()
            .as_object_mut()
            .unwrap()
            .insert("colour".into(), 1.into());
        std::fs::write(&path, serde_json::to_string(&edited).unwrap()).unwrap();
        let err = read_job_result(&paths, &profile, &job).unwrap_err();
        assert!(
            err.contains("corrupt job result") && err.contains("unknown field `colour`"),
            "{pointer}: {err}"
        );
    }
    // Put back, it is current again.
    std::fs::write(&path, serde_json::to_string(&made).unwrap()).unwrap();
    assert!(read_job_result(&paths, &profile, &job).unwrap().is_some());
}

#[test]
fn a_run_folder_without_its_config_is_not_deleted_by_a_sweep() {
    let root = temp_root("unconfigured");
    let (profile, paths, job) = tiny_ppo_job(&root);
    let dir = paths.run_dir(&job);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let failures = run_sweep(&paths, &profile, std::slice::from_ref(&job), 1, false, true).unwrap();
    assert_eq!(failures.len(), 1);
    assert!(
        failures[0].1.contains("holds notes.txt but no config.toml"),
        "{failures:?}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    // A folder holding only a lock (killed before its first write) trains.
    std::fs::remove_file(dir.join("notes.txt")).unwrap();
    std::fs::write(dir.join(experiments::LOCK_FILE), "").unwrap();
    assert!(
        run_sweep(&paths, &profile, std::slice::from_ref(&job), 1, false, true)
            .unwrap()
            .is_empty()
    );
}

#[test]
fn job_files_stay_in_their_folders_and_never_share_a_name() {
    let root = temp_root("job-ids");
    std::fs::copy("tests/data/tiny_suite.toml", root.join("tiny_suite.toml")).unwrap();
    let field = "kind = \"constant\"\na = 0.2\nalpha = 1.0\n";
    std::fs::create_dir_all(root.join("x")).unwrap();
    for file in ["sub/swirl.toml", "f/suite.toml", "a b.toml", "a_b.toml"] {
        let path = root.join(file);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, field).unwrap();
    }
    let with = |disturbances: &str| {
        let text = TINY.replace(
            "disturbances = [\"swirl\", \"constant\"]",
            &format!("disturbances = {disturbances}"),
        );
        Profile::parse(&text, "tiny", &root)
    };
    // A field called by its path (its file is named like a paper field)
    // names no folder: its jobs' files are in the profile's folders.
    let profile = with("[\"swirl\", \"x/../sub/swirl.toml\"]").unwrap();
    let paths = SweepPaths::new(&root, &profile);
    for job in jobs(&profile) {
        let (result, run) = (paths.job_result(&job), paths.run_dir(&job));
        assert_eq!(
            result.parent().unwrap(),
            paths.results.join("jobs"),
            "{job}"
        );
        assert_eq!(run.parent().unwrap(), paths.runs, "{job}");
    }
    // Two jobs of one id are refused, naming both.
    let err = with("[\"swirl\", \"f/suite.toml\"]").unwrap_err();
    assert!(
        err.contains("`baseline` on the held-out suite and of `baseline` on disturbance `suite`"),
        "{err}"
    );
    // Plain labels keep their names: two that differ only beyond ASCII,
    // or by a space, are two jobs.
    for (a, b) in [("黄海", "東海"), ("Gênes", "Génes"), ("a b", "a_b")] {
        for (name, strength) in [(a, 0.3), (b, 0.4)] {
            let field = format!("kind = \"constant\"\na = {strength}\nalpha = 1.0\n");
            std::fs::write(root.join(format!("{name}.toml")), field).unwrap();
        }
        let profile = with(&format!("[\"{a}.toml\", \"{b}.toml\"]")).unwrap();
        assert!(
            jobs(&profile)
                .iter()
                .any(|job| job.id() == format!("ppo-{a}-seed0")),
            "{a}"
        );
    }
    // A file beside a profile whose folder's name is not UTF-8 is refused,
    // not looked for from the current folder (such names are Unix's).
    #[cfg(unix)]
    {
        let odd =
            root.join(<std::ffi::OsStr as std::os::unix::ffi::OsStrExt>::from_bytes(b"n\xffu"));
        std::fs::create_dir_all(&odd).unwrap();
        std::fs::write(odd.join("f.toml"), field).unwrap();
        let text = TINY.replace(
            "disturbances = [\"swirl\", \"constant\"]",
            "disturbances = [\"f.toml\"]",
        );
        let err = Profile::parse(&text, "tiny", &odd).unwrap_err();
        assert!(
            err.contains("disturbance `f.toml`: its path beside the profile")
                && err.contains("is not UTF-8"),
            "{err}"
        );
    }
    // The authors' names are theirs; a title is one line.
    let err = Profile::parse(
        &TINY.replace("dr_state_action", "authors_dr"),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap_err();
    assert!(err.contains("names beginning with `authors_`"), "{err}");
    let err = Profile::parse(
        &TINY.replace("title = \"DR, memory s, u\"", "title = \"DR\\n| x |\""),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap_err();
    assert!(
        err.contains("variants.dr_state_action.title` must be one line"),
        "{err}"
    );
    // A tab is no line break.
    Profile::parse(
        &TINY.replace("title = \"DR, memory s, u\"", "title = \"DR\\tmemory\""),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap();
}

#[test]
fn a_finished_run_whose_log_was_damaged_makes_no_result() {
    let root = temp_root("damaged-log");
    let (profile, paths, ppo_job) = tiny_ppo_job(&root);
    let robust_job = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::RobustMemory)
        .unwrap();
    let both = [ppo_job.clone(), robust_job.clone()];
    assert!(
        run_sweep(&paths, &profile, &both, 1, false, true)
            .unwrap()
            .is_empty()
    );
    let results: Vec<Vec<u8>> = both
        .iter()
        .map(|job| std::fs::read(paths.job_result(job)).unwrap())
        .collect();
    let dir = paths.run_dir(&ppo_job);
    let log = dir.join("log_vehicle.csv");
    let full = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = full.lines().collect();
    assert_eq!(lines.len(), 3, "{full}");
    // Emptied, cut, a row lost and another doubled (as many rows as
    // before), a row too many: the job is refused naming the log, and no
    // result is written from it.
    for (damaged, expected) in [
        (String::new(), "header line is missing"),
        (
            format!("{}\n{}\n", lines[0], lines[1]),
            "ends before iteration 2",
        ),
        (
            format!("{}\n{}\n{}\n", lines[0], lines[2], lines[2]),
            "row 1 is iteration 2",
        ),
        (
            format!("{full}{}\n", lines[2]),
            "holds rows after iteration 2",
        ),
    ] {
        std::fs::write(&log, &damaged).unwrap();
        std::fs::remove_file(paths.job_result(&ppo_job)).unwrap_or(());
        let failures = run_sweep(
            &paths,
            &profile,
            std::slice::from_ref(&ppo_job),
            1,
            false,
            true,
        )
        .unwrap();
        assert_eq!(failures.len(), 1, "{damaged:?}");
        let message = &failures[0].1;
        assert!(
            message.contains(expected) && message.contains("log_vehicle.csv"),
            "{damaged:?}: {message}"
        );
        assert!(!paths.job_result(&ppo_job).exists(), "{damaged:?}");
        assert_eq!(std::fs::read_to_string(&log).unwrap(), damaged);
    }
    // Nature's log too.
    std::fs::write(&log, &full).unwrap();
    let nature = paths.run_dir(&robust_job).join("log_nature.csv");
    let nature_log = std::fs::read(&nature).unwrap();
    std::fs::write(&nature, "").unwrap();
    std::fs::remove_file(paths.job_result(&robust_job)).unwrap();
    let failures = run_sweep(
        &paths,
        &profile,
        std::slice::from_ref(&robust_job),
        1,
        false,
        true,
    )
    .unwrap();
    assert!(
        failures.len() == 1 && failures[0].1.contains("log_nature.csv"),
        "{failures:?}"
    );
    std::fs::write(&nature, nature_log).unwrap();
    // A summary emptied marks no finished run: the job resumes the finished
    // checkpoint, which writes it again, to the same result.
    let summary = std::fs::read(dir.join(run_files::SUMMARY_JSON)).unwrap();
    std::fs::write(dir.join(run_files::SUMMARY_JSON), "").unwrap();
    std::fs::remove_file(paths.job_result(&ppo_job)).unwrap_or(());
    assert!(
        run_sweep(&paths, &profile, &both, 1, false, true)
            .unwrap()
            .is_empty()
    );
    assert_eq!(
        std::fs::read(dir.join(run_files::SUMMARY_JSON)).unwrap(),
        summary
    );
    for (job, result) in both.iter().zip(&results) {
        assert_eq!(&std::fs::read(paths.job_result(job)).unwrap(), result);
    }
}

#[test]
fn a_refused_fresh_deletes_nothing_and_results_are_checked_writable_first() {
    let root = temp_root("fresh-all-or-nothing");
    let (profile, paths, ppo_job) = tiny_ppo_job(&root);
    let baseline_job = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::Baseline)
        .unwrap();
    let robust_job = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::RobustMemory)
        .unwrap();
    let three = [ppo_job.clone(), baseline_job.clone(), robust_job.clone()];
    assert!(
        run_sweep(&paths, &profile, &three, 1, false, true)
            .unwrap()
            .is_empty()
    );
    let before: Vec<_> = three
        .iter()
        .map(|job| std::fs::read(paths.job_result(job)).unwrap())
        .collect();
    let run = snapshot(&paths.run_dir(&ppo_job));
    // The last job's run is another process's: nothing of the first two
    // is deleted either.
    let lock =
        experiments::FolderLock::acquire(&paths.run_dir(&robust_job), "a test's run").unwrap();
    let err = run_sweep(&paths, &profile, &three, 1, true, true).unwrap_err();
    assert!(err.contains("in use by another process"), "{err}");
    for (job, bytes) in three.iter().zip(&before) {
        assert_eq!(
            &std::fs::read(paths.job_result(job)).unwrap(),
            bytes,
            "{job}"
        );
    }
    assert_eq!(snapshot(&paths.run_dir(&ppo_job)), run);
    drop(lock);

    // A results folder that cannot take the results is refused before any
    // job trains.
    let other = temp_root("jobs-is-a-file");
    let paths = SweepPaths::new(&other, &profile);
    let jobs_folder = paths.job_result(&ppo_job).parent().unwrap().to_owned();
    std::fs::create_dir_all(jobs_folder.parent().unwrap()).unwrap();
    std::fs::write(&jobs_folder, "").unwrap();
    let err = run_sweep(&paths, &profile, &three, 1, false, true).unwrap_err();
    assert!(
        err.contains(&format!(
            "{} is a file, not a folder",
            jobs_folder.display()
        )),
        "{err}"
    );
    assert!(!paths.run_dir(&ppo_job).exists());
}

#[test]
fn a_run_resumed_under_its_lock_keeps_no_temporary_of_a_killed_writer() {
    // A kill mid-write leaves `.checkpoint.json.<pid>.<token>.<n>.tmp`; a finished
    // run never writes its checkpoint again, so the resume that takes the
    // run's lock removes it, however young, and leaves other files alone.
    let root = temp_root("run-temporaries");
    let config = tiny_run(2, false);
    let dir = root.join("run");
    run_training(&dir, &config, options(false), None).unwrap();
    let before = snapshot(&dir);
    let killed = [
        ".checkpoint.json.4242.7.tmp",
        ".log_vehicle.csv.4242.8.tmp",
        ".summary.json.4242.9.tmp",
    ];
    for name in killed {
        std::fs::write(dir.join(name), "half").unwrap();
    }
    std::fs::write(dir.join(".notes.tmp"), "mine").unwrap();
    run_training(&dir, &config, options(true), None).unwrap();
    for name in killed {
        assert!(!dir.join(name).exists(), "{name} is left");
    }
    assert!(dir.join(".notes.tmp").exists());
    std::fs::remove_file(dir.join(".notes.tmp")).unwrap();
    let after = snapshot(&dir);
    let names =
        |files: &[(String, Vec<u8>)]| files.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&after), names(&before));
}

#[test]
fn methods_that_no_listed_seed_attacks_are_named_beside_the_attack_table() {
    // `attack_seeds = []`: the baseline is attacked, no learned agent is.
    // PPO's row was left out of the attack table without a word.
    let text = TINY
        .replace("seeds = [0, 1]", "seeds = [0]")
        .replace(
            "disturbances = [\"swirl\", \"constant\"]",
            "disturbances = [\"swirl\"]",
        )
        .replace(
            "\"ppo\", \"robust_memory\", \"dr_state_action\", \"rarl_angle\", ",
            "\"ppo\", ",
        )
        .replace("attack_seeds = [1]", "attack_seeds = []");
    let profile = Profile::parse(&text, "tiny", Path::new("tests/data")).unwrap();
    assert_eq!(
        profile.methods,
        [Method::Ppo, Method::Baseline, Method::Oracle]
    );
    let root = temp_root("unattacked");
    let all = jobs(&profile);
    assert!(
        run_sweep(
            &SweepPaths::new(&root, &profile),
            &profile,
            &all,
            1,
            false,
            true
        )
        .unwrap()
        .is_empty()
    );
    let files = tables(&root, &profile);
    let readme = &files
        .iter()
        .find(|(name, _)| *name == "README.md")
        .unwrap()
        .1;
    let attack = &readme[readme
        .find("### Under attack")
        .expect("the baseline is attacked")..];
    assert!(attack.contains("| Baseline |"), "{attack}");
    assert!(
        attack
            .contains("Not attacked, as `robustness.attack_seeds` lists none of their seeds: PPO"),
        "{attack}"
    );
    // Without the baseline nothing is attacked: the line has its section
    // still (it hung under the suite's tables).
    let alone = Profile::parse(
        &text.replace("\"ppo\", \"baseline\", ", "\"ppo\", "),
        "tiny",
        Path::new("tests/data"),
    )
    .unwrap();
    assert_eq!(alone.methods, [Method::Ppo, Method::Oracle]);
    let files = tables(&root, &alone);
    let readme = &files
        .iter()
        .find(|(name, _)| *name == "README.md")
        .unwrap()
        .1;
    assert!(
        readme.contains("### Under attack\n\nNo method is attacked.\n\nNot attacked, as `robustness.attack_seeds` lists none of their seeds: PPO"),
        "{readme}"
    );
}

#[test]
fn a_changed_attack_or_suite_makes_a_result_stale_by_name() {
    // Each said only "another held-out suite or attack than the profile's".
    let root = temp_root("robustness-stale");
    let profile = Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap();
    let paths = SweepPaths::new(&root, &profile);
    let baseline = jobs(&profile)
        .into_iter()
        .find(|j| j.method == Method::Baseline && j.disturbance.is_none())
        .unwrap();
    assert!(
        run_sweep(
            &paths,
            &profile,
            std::slice::from_ref(&baseline),
            1,
            false,
            true
        )
        .unwrap()
        .is_empty()
    );
    let edited = |from: &str, to: &str| {
        assert!(TINY.contains(from), "{from}");
        Profile::parse(&TINY.replacen(from, to, 1), "tiny", Path::new("tests/data")).unwrap()
    };
    let reason = stale_reason(
        &paths,
        &edited(
            "iterations = 2\nselect_every",
            "iterations = 3\nselect_every",
        ),
        &baseline,
    );
    assert!(
        reason.contains("attacked under other settings than the profile's: robustness.attack.iterations (2 against 3)"),
        "{reason}"
    );
    assert!(!reason.contains("held-out suite"), "{reason}");
    // Another suite: the copy of the tiny one with one start moved.
    let suite = std::fs::read_to_string("tests/data/tiny_suite.toml").unwrap();
    let other = root.join("other_suite.toml");
    std::fs::write(&other, suite.replacen("seed = ", "seed = 1", 1)).unwrap();
    assert_ne!(std::fs::read_to_string(&other).unwrap(), suite);
    let moved = edited(
        "suite = \"tiny_suite.toml\"",
        &format!("suite = {:?}", other.to_str().unwrap()),
    );
    let reason = stale_reason(&paths, &moved, &baseline);
    assert!(
        reason.contains("scored on another held-out suite than the profile's `robustness.suite`"),
        "{reason}"
    );
}
