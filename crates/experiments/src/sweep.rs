//! The sweep behind Table 1: every method under every disturbance for every
//! seed, run as independent, resumable jobs.
//!
//! A [`Profile`] (a TOML file such as `configs/quick.toml`) names the methods,
//! disturbances and seeds and the training budgets. [`jobs`] expands it into
//! a fixed list of [`Job`]s; each job trains (if its method learns) in its own
//! run directory and writes one [`JobResult`] file atomically. A job whose
//! result exists is skipped; one interrupted mid-training resumes from its
//! checkpoint. Jobs are independent and own their seeds, so their results do
//! not depend on the number of threads or on how the list is sharded.
//!
//! This file holds the jobs and how they run ([`run_job`], [`run_sweep`]);
//! `sweep/profile.rs` what a profile says and its checks, `sweep/result.rs`
//! what a job leaves ([`JobResult`]) and when it is current
//! ([`job_status`]).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use disturbances::Field;
use dynamics::{EnvConfig, State};
use oracle::Oracle;
use ppo::PpoConfig;
use serde::{Deserialize, Serialize};

use crate::agent_policy::evaluate_agent_episodes;
use crate::attack::{Target, attack};
use crate::authors::{AUTHORS_SEEDS, AuthorsMethod, ImportedAgent};
use crate::eval::{Baseline, Compensator, Intercept, Outcomes, PAPER_GAMMA, evaluate};
use crate::robustness::{SuiteOutcomes, oracle_suite, score_suite};
use crate::starts::paper_test_starts;
use crate::training::{
    Algo, RunOptions, TrainConfig, finished_log, load_checkpoint, run_files, run_training,
};

mod profile;
mod result;

pub use profile::*;
pub use result::*;

/// One unit of a sweep.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// The method.
    pub method: Method,
    /// The disturbance, for methods tied to one (PPO, baseline, oracle).
    /// The baseline's and the oracle's jobs without one score the held-out
    /// suite (their id ends in `-suite`).
    pub disturbance: Option<String>,
    /// The seed, for learned methods.
    pub seed: Option<u64>,
}

impl Job {
    /// The job's file-name id, e.g. `ppo-swirl-seed3`, `robust_memory-seed0`,
    /// `oracle-suite`. A disturbance's label enters it as one path
    /// component ([`crate::path_component`]): a field called by its path
    /// (`fields/swirl.toml`) names no folder.
    pub fn id(&self) -> String {
        let mut id = self.method.name().to_owned();
        if let Some(disturbance) = &self.disturbance {
            id.push('-');
            id.push_str(&crate::files::path_component(disturbance));
        } else if !self.method.learns() {
            id.push_str("-suite");
        }
        if let Some(seed) = self.seed {
            id.push_str(&format!("-seed{seed}"));
        }
        id
    }
}

impl fmt::Display for Job {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.id())
    }
}

/// The profile's jobs, in a fixed order: methods in profile order; PPO per
/// disturbance per seed, robust methods per seed, baseline and oracle per
/// disturbance and, with a `[robustness]` section, one more each for the
/// held-out suite (first, as the oracle's is the longest).
pub fn jobs(profile: &Profile) -> Vec<Job> {
    let labels: Vec<String> = profile
        .fields()
        .map(|f| f.into_iter().map(|(l, _)| l).collect())
        .unwrap_or_default();
    let mut jobs = Vec::new();
    for method in &profile.methods {
        let mut push = |disturbance: Option<&String>, seed: Option<u64>| {
            jobs.push(Job {
                method: method.clone(),
                disturbance: disturbance.cloned(),
                seed,
            })
        };
        match method {
            Method::Ppo => {
                for label in &labels {
                    for &seed in &profile.seeds {
                        push(Some(label), Some(seed));
                    }
                }
            }
            Method::Authors(AuthorsMethod::Ppo) => {
                for label in &labels {
                    for seed in AUTHORS_SEEDS {
                        push(Some(label), Some(seed));
                    }
                }
            }
            Method::Authors(_) => {
                for seed in AUTHORS_SEEDS {
                    push(None, Some(seed));
                }
            }
            Method::RobustMemory | Method::Robust | Method::Variant(_) => {
                for &seed in &profile.seeds {
                    push(None, Some(seed));
                }
            }
            Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle => {
                if profile.robustness.is_some() {
                    push(None, None);
                }
                for label in &labels {
                    push(Some(label), None);
                }
            }
        }
    }
    jobs
}

/// The most validation starts a profile may ask for (each is an episode
/// per agent and field).
pub const MAX_VALIDATION_STARTS: usize = 1_000_000;

/// A slice `k` of `n` (1-based, `k ≤ n`) of a job list: of the jobs the
/// profile runs itself, those whose index among them is `k − 1` modulo `n`,
/// then of the authors' imported ones alike. The `n` shards cover every job
/// exactly once, and which of the profile's own jobs a shard takes does not
/// depend on whether the authors' are in the list (which they are once
/// their results exist): shards started before and after those results
/// agree.
pub fn shard(jobs: &[Job], k: usize, n: usize) -> Vec<Job> {
    assert!(
        n >= 1 && (1..=n).contains(&k),
        "shard {k}/{n}: need 1 ≤ k ≤ n"
    );
    let (imported, own): (Vec<&Job>, Vec<&Job>) =
        jobs.iter().partition(|job| job.method.is_imported());
    let slice = |list: Vec<&Job>| -> Vec<Job> {
        list.into_iter().skip(k - 1).step_by(n).cloned().collect()
    };
    [slice(own), slice(imported)].concat()
}

/// Where a profile's results and runs go.
#[derive(Debug, Clone)]
pub struct SweepPaths {
    /// `results/<name>`: tables, figures and `jobs/`.
    pub results: PathBuf,
    /// `runs/<name>`: run directories with checkpoints (not committed).
    pub runs: PathBuf,
    /// The authors' released files (their `res/` folder), which the jobs of
    /// [`Method::Authors`] import their agents from.
    pub authors: Option<PathBuf>,
}

impl SweepPaths {
    /// The usual layout under `root`.
    pub fn new(root: &Path, profile: &Profile) -> SweepPaths {
        SweepPaths {
            results: root.join("results").join(&profile.name),
            runs: root.join("runs").join(&profile.name),
            authors: None,
        }
    }

    /// The result file of a job.
    pub fn job_result(&self, job: &Job) -> PathBuf {
        self.results.join("jobs").join(format!("{}.json", job.id()))
    }

    /// The run directory of a learned job.
    pub fn run_dir(&self, job: &Job) -> PathBuf {
        self.runs.join(job.id())
    }
}

/// Scores `target` over the profile's suite and attacks it if the profile
/// says so. `env` is the vehicle's environment (its memory flag matters).
fn job_robustness(
    profile: &Profile,
    job: &Job,
    target: Target<'_>,
    env: &EnvConfig,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Option<JobRobustness>, String> {
    if !profile.scores_suite(job) {
        return Ok(None);
    }
    let suite = profile
        .suite()?
        .expect("a profile that scores the suite has one");
    let attack_config = profile.attack_config(job);
    let report = match &attack_config {
        Some(config) => Some(attack(target, env, &paper_test_starts(), config, progress)?.report),
        None => None,
    };
    Ok(Some(JobRobustness {
        suite_fingerprint: suite.fingerprint(),
        suite: score_suite(target, &suite, env)?,
        attack_config,
        attack: report,
    }))
}

fn job_field(profile: &Profile, job: &Job) -> Result<Option<Field>, String> {
    match &job.disturbance {
        None => Ok(None),
        Some(label) => profile
            .fields()?
            .into_iter()
            .find(|(l, _)| l == label)
            .map(|(_, field)| Some(field))
            .ok_or_else(|| format!("job {job}: disturbance `{label}` is not in the profile")),
    }
}

/// Runs one job (training or resuming it if it learns) and writes its result.
pub fn run_job(
    paths: &SweepPaths,
    profile: &Profile,
    job: &Job,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<JobResult, String> {
    let test = paper_test_starts();
    let validation = profile.validation_starts();
    let figure_count = profile.figure_starts.min(test.len());
    let field = job_field(profile, job)?;
    let evaluated = Evaluated::of(profile, job)?;
    let result = match job.method {
        Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle
            if field.is_none() =>
        {
            JobResult {
                job: job.clone(),
                config: None,
                curve: Vec::new(),
                evaluations: Vec::new(),
                robustness: match job.method {
                    Method::Baseline => {
                        job_robustness(profile, job, Target::Baseline, &profile.env, progress)?
                    }
                    Method::Compensator => {
                        let env = Compensator::env(&profile.env);
                        let target = Target::Compensator(Compensator::new(&env));
                        job_robustness(profile, job, target, &env, progress)?
                    }
                    Method::Intercept(model) => {
                        let controller = Intercept::with_model(&profile.env, model);
                        let env = controller.env(&profile.env);
                        job_robustness(profile, job, Target::Intercept(controller), &env, progress)?
                    }
                    _ => Some(oracle_robustness(profile)?),
                },
                imported: None,
                evaluated: Some(evaluated),
            }
        }
        Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle => {
            let field = field.expect("baseline, compensator and oracle jobs have a disturbance");
            let config = match job.method {
                Method::Compensator => Compensator::env(&profile.env).under(field),
                Method::Intercept(model) => Intercept::with_model(&profile.env, model)
                    .env(&profile.env)
                    .under(field),
                _ => profile.env.under(field),
            };
            let outcomes = |starts: &[State]| -> Result<(Outcomes, Vec<Path2>), String> {
                if job.method != Method::Oracle {
                    let episodes = match job.method {
                        Method::Baseline => evaluate(&mut Baseline, starts, &config, PAPER_GAMMA),
                        Method::Intercept(model) => evaluate(
                            &mut Intercept::with_model(&config, model),
                            starts,
                            &config,
                            PAPER_GAMMA,
                        ),
                        _ => evaluate(&mut Compensator::new(&config), starts, &config, PAPER_GAMMA),
                    }
                    .map_err(|e| format!("{}: {e}", job.method.name()))?;
                    Ok((
                        Outcomes::of(&episodes),
                        episodes.iter().map(|e| positions(&e.trajectory)).collect(),
                    ))
                } else {
                    let planner = Oracle::new(config.clone(), profile.oracle.clone())
                        .map_err(|e| e.to_string())?;
                    let plans = planner.plan_all(starts);
                    let outcomes = Outcomes {
                        lengths: plans.iter().map(|p| p.steps).collect(),
                        reached: plans.iter().map(|p| p.reached()).collect(),
                    };
                    Ok((
                        outcomes,
                        plans.iter().map(|p| positions(&p.trajectory)).collect(),
                    ))
                }
            };
            let (test_outcomes, trajectories) = outcomes(&test)?;
            let (validation_outcomes, _) = outcomes(&validation)?;
            JobResult {
                job: job.clone(),
                config: None,
                curve: Vec::new(),
                evaluations: vec![JobEvaluation {
                    disturbance: job.disturbance.clone().expect("has a disturbance"),
                    test_stochastic: test_outcomes.clone(),
                    test_deterministic: test_outcomes,
                    validation_stochastic: validation_outcomes.clone(),
                    validation_deterministic: validation_outcomes,
                    figure_trajectories: trajectories.into_iter().take(figure_count).collect(),
                }],
                robustness: None,
                imported: None,
                evaluated: Some(evaluated),
            }
        }
        Method::Ppo | Method::RobustMemory | Method::Robust | Method::Variant(_) => {
            let config = profile.train_config(job, field.as_ref());
            let dir = paths.run_dir(job);
            let has_config = dir.join(run_files::CONFIG).exists();
            let mut extends = false;
            if has_config {
                // A run made under other settings is another experiment's:
                // never deleted without --fresh. One the profile only makes
                // longer trains on.
                let stored = TrainConfig::from_file(&dir.join(run_files::CONFIG))?;
                let differences = stored.result_differences(&config);
                extends = stored.extends_to(&config);
                if !differences.is_empty() && !extends {
                    // Longer, but its learning rates anneal over the
                    // length it was made for: it cannot train on.
                    let annealed = stored.ppo.anneal_lr
                        && config.ppo.iterations > stored.ppo.iterations
                        && TrainConfig {
                            ppo: PpoConfig {
                                iterations: config.ppo.iterations,
                                ..stored.ppo.clone()
                            },
                            ..stored.clone()
                        }
                        .same_results(&config);
                    let why = if annealed {
                        " (its learning rates anneal to 0 over its own length, `anneal_lr`, so it cannot train on to more iterations)"
                    } else {
                        ""
                    };
                    return Err(format!(
                        "{} was trained under other settings than the profile's: {} (the run's against the profile's){why}; restore them, or remove that run folder to train this job over (--fresh would start every job of the profile over)",
                        dir.display(),
                        differences.join(", ")
                    ));
                }
            }
            // A summary emptied or cut (a disk error) marks no finished
            // run: resuming the finished checkpoint writes it again.
            let finished = crate::training::summary_is_whole(&dir) && !extends;
            if !finished {
                if !has_config && dir.exists() {
                    // Made but never configured (killed before its first
                    // write), it holds at most a lock or a temporary, and
                    // trains afresh. Anything else is not ours to delete.
                    if let Some(name) = crate::files::own_file_in(&dir)? {
                        return Err(format!(
                            "{} holds {name} but no {}: restore the run's {}, or remove that run folder to train this job over (--fresh would start every job of the profile over)",
                            dir.display(),
                            run_files::CONFIG,
                            run_files::CONFIG
                        ));
                    }
                }
                // Resuming continues from the checkpoint, or starts over a
                // run killed before its first one.
                let options = RunOptions {
                    resume: has_config,
                    quiet: true,
                };
                run_training(&dir, &config, options, progress)?;
            } else if let Some(bar) = progress {
                bar.inc(u64::from(config.ppo.iterations));
            }
            let training = load_checkpoint(&dir)?;
            if !training.matches(&config) {
                return Err(format!(
                    "{}: trained under another config than its config.toml: remove that run folder to train this job over (--fresh would start every job of the profile over)",
                    dir.display()
                ));
            }
            // Every player's log whole before anything is made of it.
            let logs = training
                .players()
                .iter()
                .map(|player| finished_log(&dir, player, training.iteration()))
                .collect::<Result<Vec<_>, String>>()?;
            let curve = logs[0]
                .iter()
                .map(|row| row.return_mean.is_finite().then_some(row.return_mean))
                .collect();
            let agent = training.vehicle();
            let evaluations = evaluate_learned(profile, job, agent, &evaluated)?;
            JobResult {
                job: job.clone(),
                curve,
                robustness: job_robustness(
                    profile,
                    job,
                    Target::Agent(agent),
                    &config.env,
                    progress,
                )?,
                config: Some(config),
                evaluations,
                imported: None,
                evaluated: Some(evaluated),
            }
        }
        Method::Authors(method) => {
            let res = paths.authors.as_deref().ok_or_else(|| {
                format!(
                    "job {job} imports one of the authors' released agents: give their files with --authors DIR"
                )
            })?;
            let env = profile.authors_env(method);
            let seed = job.seed.expect("learned jobs have a seed");
            let imported =
                ImportedAgent::read(res, method, seed, job.disturbance.as_deref(), &env)?;
            let agent = &imported.agent;
            JobResult {
                job: job.clone(),
                config: None,
                curve: Vec::new(),
                evaluations: evaluate_learned(profile, job, agent, &evaluated)?,
                robustness: job_robustness(profile, job, Target::Agent(agent), &env, progress)?,
                imported: Some(ImportedFrom {
                    source: imported.source.clone(),
                    source_checksum: imported.source_checksum.clone(),
                    env,
                }),
                evaluated: Some(evaluated),
            }
        }
    };
    // What the tables would refuse is never written.
    let path = paths.job_result(job);
    result
        .check(profile)
        .map_err(|e| format!("{}: {e} (not written)", path.display()))?;
    let json = serde_json::to_string(&result).expect("a job result serialises");
    crate::write_atomic(&path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(result)
}

/// Evaluates a learned job's `agent` on the test and validation starts,
/// with mean and sampled actions, in the environment and under each of the
/// fields that `evaluated` ([`Evaluated::of`]) records: its own field, or
/// every field of the profile.
fn evaluate_learned(
    profile: &Profile,
    job: &Job,
    agent: &ppo::ActorCritic,
    evaluated: &Evaluated,
) -> Result<Vec<JobEvaluation>, String> {
    let test = paper_test_starts();
    let validation = profile.validation_starts();
    let figure_count = profile.figure_starts.min(test.len());
    evaluated
        .fields
        .iter()
        .map(|EvaluatedField { label, field }| {
            let label = label.clone();
            let env = evaluated.env.under(field.clone());
            let context = format!("{}, evaluated on {label}", job.id());
            let run = |starts: &[State], stochastic: bool| {
                evaluate_agent_episodes(agent, starts, &env, stochastic)
                    .map_err(|e| format!("{context}: {e}"))
            };
            let test_deterministic = run(&test, false)?;
            Ok(JobEvaluation {
                disturbance: label,
                figure_trajectories: test_deterministic
                    .iter()
                    .take(figure_count)
                    .map(|e| positions(&e.trajectory))
                    .collect(),
                test_deterministic: Outcomes::of(&test_deterministic),
                test_stochastic: Outcomes::of(&run(&test, true)?),
                validation_deterministic: Outcomes::of(&run(&validation, false)?),
                validation_stochastic: Outcomes::of(&run(&validation, true)?),
            })
        })
        .collect::<Result<Vec<_>, String>>()
}

/// The oracle over the profile's suite (one thread: the sweep runs jobs in
/// parallel already).
fn oracle_robustness(profile: &Profile) -> Result<JobRobustness, String> {
    let suite = profile
        .suite()?
        .expect("the oracle's suite job has a suite");
    let planned = oracle_suite(&suite, &profile.env, &profile.oracle, 1, None)?;
    Ok(JobRobustness {
        suite_fingerprint: suite.fingerprint(),
        suite: suite
            .fields
            .iter()
            .zip(planned)
            .map(|(field, outcomes)| SuiteOutcomes {
                field: field.name.clone(),
                deterministic: outcomes.clone(),
                stochastic: outcomes,
            })
            .collect(),
        attack_config: None,
        attack: None,
    })
}

/// A trajectory's positions `[x, y]`.
type Path2 = Vec<[f64; 2]>;

/// Positions rounded to the millimetre (figures need no more, and the files
/// stay small).
fn positions(trajectory: &[State]) -> Vec<[f64; 2]> {
    let round = |v: f64| (v * 1000.0).round() / 1000.0;
    trajectory
        .iter()
        .map(|s| [round(s.x), round(s.y)])
        .collect()
}

/// The lock of `job`'s run, for `--fresh` to empty it, if it has a run
/// folder: a run that another process is training is refused, naming it.
fn fresh_lock(paths: &SweepPaths, job: &Job) -> Result<Option<crate::files::FolderLock>, String> {
    let dir = paths.run_dir(job);
    if !dir.exists() {
        return Ok(None);
    }
    crate::files::FolderLock::acquire(
        &dir,
        &format!("run {} (to start it over with --fresh)", dir.display()),
    )
    .map(Some)
}

/// Deletes a job's result and, under its `lock` ([`fresh_lock`]), its run,
/// for `--fresh`. Errors name the path.
fn clear_job(
    paths: &SweepPaths,
    job: &Job,
    lock: Option<&crate::files::FolderLock>,
) -> Result<(), String> {
    let result = paths.job_result(job);
    let dir = paths.run_dir(job);
    match std::fs::remove_file(&result) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(format!("{}: {e}", result.display()));
        }
        _ => {}
    }
    if lock.is_some() {
        for path in in_removal_order(&dir)? {
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.map_err(|e| {
                format!(
                    "cannot start {} over: {}: {e}",
                    dir.display(),
                    path.display()
                )
            })?;
        }
    }
    Ok(())
}

/// The files of the run in `dir` but its lock, in the order `--fresh`
/// removes them, which leaves a run at every step should the removal be
/// stopped (a kill): its summaries first (a finished run not evaluated
/// yet), then its checkpoint (a run killed before its first checkpoint,
/// which starts over), its other files, and its config last (no run).
/// Removed in the folder's order, a kill could leave a config and
/// summaries without their checkpoint, which no run resumes from.
pub(crate) fn in_removal_order(dir: &Path) -> Result<Vec<PathBuf>, String> {
    use crate::run_files;
    let rank = |name: &str| match name {
        run_files::SUMMARY_JSON | run_files::SUMMARY_MD => 0,
        run_files::CHECKPOINT => 1,
        run_files::CONFIG => 3,
        _ => 2,
    };
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let entry = entry.map_err(|e| format!("{}: {e}", dir.display()))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name != crate::files::LOCK_FILE {
            names.push(name);
        }
    }
    // The name second, so that the order is the same on every file system.
    names.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    Ok(names.into_iter().map(|name| dir.join(name)).collect())
}

/// The training iterations of `job` (per player) and those of its attack:
/// what its progress bar counts.
fn job_iterations(profile: &Profile, job: &Job) -> (u32, u32) {
    let training = if job.method.learns() && !job.method.is_imported() {
        profile.train_config(job, None).ppo.iterations
    } else {
        0
    };
    (
        training,
        profile.attack_config(job).map_or(0, |a| a.iterations),
    )
}

/// What the oracle's planning of the held-out suite costs, in training
/// iterations of one player: on the 2-core machine about 17 s, an attack's
/// worth. A rough figure, used only to order the jobs.
const ORACLE_SUITE_COST: u64 = 100;

/// Puts the jobs likely to take longest first (a stable sort on a rough
/// cost: training iterations times players, plus the attack's, plus the
/// oracle's suite), so that the threads run out of work together rather
/// than one finishing a long job alone. Each job's result depends on its
/// own config and seed only, never on when it runs.
fn start_longest_first(profile: &Profile, pending: &mut [Job]) {
    pending.sort_by_cached_key(|job| {
        let (training, attack) = job_iterations(profile, job);
        let players = if training > 0 && profile.train_config(job, None).algo == Algo::Rarl {
            2
        } else {
            1
        };
        let oracle_suite = if job.method == Method::Oracle && job.disturbance.is_none() {
            ORACLE_SUITE_COST
        } else {
            0
        };
        std::cmp::Reverse(players * u64::from(training) + u64::from(attack) + oracle_suite)
    });
}

/// Runs `jobs` on `threads` threads (skipping those with a current result,
/// unless `fresh`), the longest first (`start_longest_first`), with one
/// progress bar over all their training iterations.
/// Returns the ids of the jobs that failed, with their errors.
pub fn run_sweep(
    paths: &SweepPaths,
    profile: &Profile,
    jobs: &[Job],
    threads: usize,
    fresh: bool,
    quiet: bool,
) -> Result<Vec<(String, String)>, String> {
    profile.validate()?;
    if fresh {
        // Every run's lock first: a run another process trains refuses the
        // whole --fresh before anything is deleted.
        let locks = jobs
            .iter()
            .map(|job| fresh_lock(paths, job))
            .collect::<Result<Vec<_>, String>>()?;
        for (job, lock) in jobs.iter().zip(&locks) {
            clear_job(paths, job, lock.as_ref())?;
        }
    }
    let mut pending = Vec::new();
    for job in jobs {
        if read_job_result(paths, profile, job)?.is_none() {
            pending.push(job.clone());
        }
    }
    // Where every result goes, before any job trains for it.
    if let Some(job) = pending.first() {
        crate::files::check_writable(&paths.job_result(job))?;
    }
    start_longest_first(profile, &mut pending);
    let total_iterations: u64 = pending
        .iter()
        .map(|job| {
            let (training, attack) = job_iterations(profile, job);
            u64::from(training) + u64::from(attack)
        })
        .sum();
    let bar = crate::training::progress_bar(total_iterations, quiet);
    bar.set_message(format!(
        "{} jobs to run, {} already done",
        pending.len(),
        jobs.len() - pending.len()
    ));
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        // No more workers than jobs.
        for _ in 0..threads.clamp(1, pending.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = pending.get(index) else { break };
                    if let Err(err) = run_job(paths, profile, job, Some(&bar)) {
                        failures
                            .lock()
                            .expect("no thread panicked")
                            .push((job.id(), err));
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    Ok(failures.into_inner().expect("no thread panicked"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::Memory;

    fn tiny_profile() -> Profile {
        Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap()
    }

    /// A profile small enough for tests (shared with tests/sweep.rs).
    const TINY: &str = include_str!("../tests/data/tiny.toml");

    #[test]
    fn a_fresh_start_stopped_at_any_file_leaves_a_run_that_a_plain_sweep_takes_up() {
        // Removed in the folder's order, a killed `--fresh` could leave a
        // config and summaries without a checkpoint, which every later
        // sweep refused (and one refusal removed the config).
        let root = crate::temp_dir::TempDir::new("experiments-fresh-stopped");
        let profile = tiny_profile();
        let job = jobs(&profile)
            .into_iter()
            .find(|j| j.method == Method::Ppo)
            .unwrap();
        let one = std::slice::from_ref(&job);
        let straight = SweepPaths::new(&root.join("straight"), &profile);
        assert!(
            run_sweep(&straight, &profile, one, 1, false, true)
                .unwrap()
                .is_empty()
        );
        let result = std::fs::read(straight.job_result(&job)).unwrap();
        let order = in_removal_order(&straight.run_dir(&job)).unwrap();
        let names: Vec<String> = order
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names[..3],
            [
                run_files::SUMMARY_JSON,
                run_files::SUMMARY_MD,
                run_files::CHECKPOINT
            ]
        );
        assert_eq!(names.last().unwrap(), run_files::CONFIG);
        assert!(!names.iter().any(|n| n == crate::files::LOCK_FILE));
        for stopped_after in 0..=names.len() {
            // The job's result goes first; the run's files then one by one.
            let paths = SweepPaths::new(&root.join(format!("stopped-{stopped_after}")), &profile);
            let dir = paths.run_dir(&job);
            std::fs::create_dir_all(&dir).unwrap();
            for entry in std::fs::read_dir(straight.run_dir(&job)).unwrap().flatten() {
                std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
            }
            for name in &names[..stopped_after] {
                std::fs::remove_file(dir.join(name)).unwrap();
            }
            let failures = run_sweep(&paths, &profile, one, 1, false, true).unwrap();
            assert!(
                failures.is_empty(),
                "stopped after {stopped_after}: {failures:?}"
            );
            assert_eq!(
                std::fs::read(paths.job_result(&job)).unwrap(),
                result,
                "stopped after {stopped_after}"
            );
        }
    }

    #[test]
    fn jobs_cover_the_profile_in_order() {
        let ids: Vec<String> = jobs(&tiny_profile()).iter().map(Job::id).collect();
        assert_eq!(
            ids,
            [
                "ppo-swirl-seed0",
                "ppo-swirl-seed1",
                "ppo-constant-seed0",
                "ppo-constant-seed1",
                "robust_memory-seed0",
                "robust_memory-seed1",
                "dr_state_action-seed0",
                "dr_state_action-seed1",
                "rarl_angle-seed0",
                "rarl_angle-seed1",
                "baseline-suite",
                "baseline-swirl",
                "baseline-constant",
                "oracle-suite",
                "oracle-swirl",
                "oracle-constant",
            ]
        );
    }

    #[test]
    fn the_longest_jobs_start_first() {
        // In the quick profile: robust training (two players of 300
        // iterations, and an attack) first, then PPO (200 and an attack),
        // then the jobs that score the held-out suite, then the paper's
        // fields; the profile's order within each.
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let profile = Profile::from_file(&root.join("configs/quick.toml")).unwrap();
        let all = jobs(&profile);
        let mut pending = all.clone();
        start_longest_first(&profile, &mut pending);
        let position = |id: &str| pending.iter().position(|job| job.id() == id).unwrap();
        let robust: Vec<&Job> = all
            .iter()
            .filter(|job| {
                matches!(
                    job.method,
                    Method::RobustMemory | Method::Robust | Method::Variant(_)
                )
            })
            .collect();
        assert_eq!(robust.len(), 15);
        assert!(robust.iter().zip(&pending).all(|(a, b)| *a == b));
        let ppo: Vec<&Job> = all.iter().filter(|job| job.method == Method::Ppo).collect();
        assert!(ppo.iter().zip(&pending[15..]).all(|(a, b)| *a == b));
        let suite = [
            "baseline-suite",
            "intercept-suite",
            "intercept_swirl_turning-suite",
            "oracle-suite",
        ];
        assert_eq!(suite.map(position), [35, 36, 37, 38]);
        assert_eq!(position("baseline-swirl"), 39);
        assert_eq!(position("oracle-constant"), all.len() - 1);
        let mut sorted: Vec<String> = pending.iter().map(Job::id).collect();
        let mut expected: Vec<String> = all.iter().map(Job::id).collect();
        sorted.sort();
        expected.sort();
        assert_eq!(sorted, expected);
    }

    #[test]
    fn shards_cover_every_job_exactly_once() {
        let all = jobs(&tiny_profile());
        for n in 1..=12 {
            let mut seen: Vec<String> = (1..=n)
                .flat_map(|k| shard(&all, k, n))
                .map(|j| j.id())
                .collect();
            seen.sort();
            let mut expected: Vec<String> = all.iter().map(Job::id).collect();
            expected.sort();
            assert_eq!(seen, expected, "n = {n}");
        }
        // With the authors' jobs added (their results exist), every shard
        // takes the same of the profile's own jobs as without them.
        let mut with_authors = tiny_profile();
        with_authors.add_authors();
        let more = jobs(&with_authors);
        assert!(more.len() > all.len());
        for n in 1..=12 {
            for k in 1..=n {
                let own: Vec<Job> = shard(&more, k, n)
                    .into_iter()
                    .filter(|job| !job.method.is_imported())
                    .collect();
                assert_eq!(own, shard(&all, k, n), "shard {k}/{n}");
            }
        }
    }

    #[test]
    fn bad_profiles_fail_before_any_job() {
        let with = |from: &str, to: &str| TINY.replacen(from, to, 1);
        let err = Profile::parse(
            &with("\"baseline\"", "\"dqn\""),
            "tiny",
            Path::new("tests/data"),
        )
        .unwrap_err();
        assert!(
            err.contains("method `dqn` is neither built in") && err.contains("`[variants.dqn]`"),
            "{err}"
        );
        let profile: Profile = toml::from_str(&with("\"constant\"]", "\"tornado\"]")).unwrap();
        assert!(
            profile
                .validate()
                .unwrap_err()
                .contains("unknown disturbance `tornado`")
        );
        let err = toml::from_str::<Profile>(&with(
            "figure_starts = 2",
            "figure_starts = 2\nfigure_start = 3",
        ))
        .unwrap_err();
        assert!(
            err.to_string().contains("unknown field `figure_start`"),
            "{err}"
        );
        let profile: Profile = toml::from_str(&with("iterations = 2", "iterations = 0")).unwrap();
        assert!(
            profile
                .validate()
                .unwrap_err()
                .contains("`iterations` must be from 1 to 1000000, got 0")
        );
        let profile: Profile = toml::from_str(&with("seeds = [0, 1]", "seeds = []")).unwrap();
        assert!(
            profile
                .validate()
                .unwrap_err()
                .contains("`seeds` must not be empty")
        );
        // A seed or field twice would be one run counted twice (and two
        // threads writing one job's files).
        for (from, to, expected) in [
            (
                "seeds = [0, 1]",
                "seeds = [0, 1, 0]",
                "seed 0 is listed twice",
            ),
            (
                "\"swirl\", \"constant\"]",
                "\"swirl\", \"constant\", \"swirl\"]",
                "disturbance `swirl` is listed twice",
            ),
            (
                "count = 5",
                "count = 1000000000000",
                "`validation.count` must be in [1, 1000000]",
            ),
            (
                "figure_starts = 2",
                "figure_starts = 1000",
                "`figure_starts` must be in [1, 100]",
            ),
            // No trajectory: Figure 1 was drawn empty, and the README said
            // it shows "the first 0 test starts".
            (
                "figure_starts = 2",
                "figure_starts = 0",
                "`figure_starts` must be in [1, 100]",
            ),
            // A variant may not take a built-in method's name, nor go
            // unchecked because no method uses it.
            (
                "[validation]",
                "[variants.robust]\ntitle = \"x\"\nalgo = \"ppo\"\nbase = \"ppo\"\n[validation]",
                "`robust` is a built-in method",
            ),
            (
                "[validation]",
                "[variants.unused]\ntitle = \"x\"\nalgo = \"ppo\"\nbase = \"ppo\"\n[validation]",
                "`variants.unused`: algo `ppo` needs `randomized_disturbance`",
            ),
        ] {
            let text = with(from, to);
            assert_ne!(text, TINY, "{from} is not in the tiny profile");
            let err = toml::from_str::<Profile>(&text)
                .map_err(|e| e.to_string())
                .and_then(|p| p.validate())
                .unwrap_err();
            assert!(err.contains(expected), "{to}: {err}");
        }
    }

    #[test]
    fn a_profile_lacks_a_ppo_section_only_when_none_of_its_methods_trains_with_it() {
        let dir = Path::new("tests/data");
        // The tiny profile's sections, cut out one at a time.
        let section = |name: &str| {
            let start = TINY.find(&format!("[{name}]\n")).unwrap();
            let end = start + TINY[start..].find("target_kl = 0.0\n").unwrap() + 16;
            TINY[start..end].to_owned()
        };
        let without = |name: &str| TINY.replace(&section(name), "");
        for (name, user) in [
            ("ppo", "method `ppo`"),
            ("robust", "method `robust_memory`"),
        ] {
            let err = Profile::parse(&without(name), "tiny", dir).unwrap_err();
            assert!(
                err.contains(&format!("{user} needs `[{name}]`, which the profile lacks")),
                "{err}"
            );
        }
        // A variant based on it needs it too.
        let err = Profile::parse(
            &without("robust").replace(
                "\"ppo\", \"robust_memory\", \"dr_state_action\", \"rarl_angle\"",
                "\"ppo\"",
            ),
            "tiny",
            dir,
        )
        .unwrap_err();
        assert!(
            err.contains("`[variants.rarl_angle]` (base = \"robust\") needs `[robust]`"),
            "{err}"
        );
        // A profile of controllers needs neither (it was refused for want of
        // `[ppo]`); an empty section takes the defaults on purpose.
        let controllers = without("ppo").replace(&section("robust"), "").replace(
            "\"ppo\", \"robust_memory\", \"dr_state_action\", \"rarl_angle\", ",
            "",
        );
        let variants = controllers.find("[variants.").unwrap();
        let controllers = &controllers[..variants];
        let profile = Profile::parse(controllers, "tiny", dir).unwrap();
        assert_eq!(profile.methods, [Method::Baseline, Method::Oracle]);
        let empty = without("ppo").replace("[validation]", "[ppo]\n[validation]");
        assert_eq!(
            Profile::parse(&empty, "tiny", dir).unwrap().ppo,
            ppo::PpoConfig::default()
        );
    }

    #[test]
    fn two_field_files_of_one_name_are_refused_naming_both() {
        let dir = crate::temp_dir::TempDir::new("experiments-sweep-one-name");
        for (folder, a) in [("atlantic", 0.3), ("pacific", 0.4)] {
            let field = format!("kind = \"constant\"\na = {a}\nalpha = 2.0\n");
            std::fs::create_dir_all(dir.join(folder)).unwrap();
            std::fs::write(dir.join(folder).join("field.toml"), field).unwrap();
        }
        std::fs::copy("tests/data/tiny_suite.toml", dir.join("tiny_suite.toml")).unwrap();
        let text = TINY.replace(
            "disturbances = [\"swirl\", \"constant\"]",
            "disturbances = [\"atlantic/field.toml\", \"pacific/field.toml\"]",
        );
        assert_ne!(text, TINY);
        let err = Profile::parse(&text, "tiny", &dir)
            .and_then(|p| p.validate())
            .unwrap_err();
        assert!(
            err.contains(
                "`atlantic/field.toml` and `pacific/field.toml` are both labelled `field`"
            ),
            "{err}"
        );
        // Renamed, they are two fields.
        std::fs::rename(
            dir.join("pacific/field.toml"),
            dir.join("pacific/pacific_field.toml"),
        )
        .unwrap();
        let text = text.replace("pacific/field.toml", "pacific/pacific_field.toml");
        let profile = Profile::parse(&text, "tiny", &dir).unwrap();
        profile.validate().unwrap();
        let labels: Vec<String> = profile
            .fields()
            .unwrap()
            .into_iter()
            .map(|(l, _)| l)
            .collect();
        assert_eq!(labels, ["field", "pacific_field"]);
    }

    #[test]
    fn variants_train_as_their_sections_say() {
        let profile = tiny_profile();
        let job = |name: &str| Job {
            method: Method::from_name(name),
            disturbance: None,
            seed: Some(1),
        };
        let dr = profile.train_config(&job("dr_state_action"), None);
        assert_eq!(dr.algo, Algo::Ppo);
        assert_eq!(dr.env.memory, Memory::History(1));
        assert!(dr.env.randomized_disturbance.is_some() && dr.nature.is_none());
        assert_eq!(
            (dr.ppo.seed, dr.ppo.iterations),
            (1, profile.ppo.iterations)
        );
        let robust = profile.train_config(&job("rarl_angle"), None);
        assert_eq!(robust.algo, Algo::Rarl);
        assert_eq!(robust.ppo.iterations, 3);
        let nature = robust.nature.expect("its own nature");
        assert_eq!(nature.parametrisation, rarl::Parametrisation::Angle);
        assert_eq!(
            profile.title(&job("rarl_angle").method),
            "Robust, angle nature"
        );
        // The network and the normaliser may be the variant's own, and a
        // robust variant may train on domain randomisation's fields (nature
        // pushing on top of them).
        let own = Profile::parse(
            &TINY
                .replacen(
                    "randomized_disturbance = {}\n",
                    "randomized_disturbance = {}\nhidden_sizes = [16, 8]\nnormalize_observations = true\n",
                    1,
                )
                .replacen("iterations = 3\n", "iterations = 3\nrandomized_disturbance = {}\n", 1),
            "tiny",
            Path::new("tests/data"),
        )
        .unwrap();
        let dr = own.train_config(&job("dr_state_action"), None);
        assert_eq!(dr.ppo.hidden_sizes, vec![16, 8]);
        assert!(dr.ppo.normalize_observations);
        assert_ne!(profile.ppo.hidden_sizes, vec![16, 8]);
        assert!(!profile.ppo.normalize_observations);
        let robust_dr = own.train_config(&job("rarl_angle"), None);
        assert!(robust_dr.env.randomized_disturbance.is_some());
        assert_eq!(robust_dr.ppo.hidden_sizes, profile.robust.hidden_sizes);
        robust_dr.validate().unwrap();
        // A variant's name travels through job files as its name.
        let json = serde_json::to_string(&job("rarl_angle")).unwrap();
        assert!(json.contains("\"method\":\"rarl_angle\""), "{json}");
        assert_eq!(
            serde_json::from_str::<Job>(&json).unwrap(),
            job("rarl_angle")
        );
    }

    #[test]
    fn bad_variants_are_refused_by_name() {
        let base = Path::new("tests/data");
        let err = Profile::parse(
            &TINY.replace("randomized_disturbance = {}\n", ""),
            "tiny",
            base,
        )
        .unwrap_err();
        assert!(
            err.contains("`variants.dr_state_action`: algo `ppo` needs `randomized_disturbance`"),
            "{err}"
        );
        let err = Profile::parse(
            &TINY.replace("persistence = 0.5", "persistence = 1.5"),
            "tiny",
            base,
        )
        .unwrap_err();
        assert!(
            err.contains("`variants.rarl_angle`: nature config: `persistence` must be in [0, 1)"),
            "{err}"
        );
        let err = Profile::parse(
            &TINY.replace("[variants.rarl_angle]", "[variants.rarl_angle]\ncolour = 1"),
            "tiny",
            base,
        )
        .unwrap_err();
        assert!(err.contains("unknown field `colour`"), "{err}");
    }

    #[test]
    fn validation_starts_are_fixed_and_not_the_test_starts() {
        let profile = tiny_profile();
        let a = profile.validation_starts();
        assert_eq!(a, profile.validation_starts());
        let test = paper_test_starts();
        assert!(a.iter().all(|s| !test.contains(s)));
    }
}
