//! Training runs on disk: a run directory with its config, CSV logs,
//! checkpoints and final evaluation, resumable at any checkpoint.
//!
//! A run directory holds:
//! - `config.toml`: the whole config of the run;
//! - `log_<player>.csv`: one row per iteration for each learning player
//!   (`vehicle`, and `nature` for robust training);
//! - `checkpoint.json`: the whole training state, every `checkpoint_every`
//!   iterations and at the end;
//! - `summary.json` and `summary.md`: the final evaluation on the paper's test
//!   starts under the four paper disturbances. They are written last: a run is
//!   finished exactly when `summary.json` exists.

use std::fmt::Write as _;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};

use disturbances::{Field, PAPER_DISTURBANCES};
use dynamics::{EnvConfig, Memory, State};
use ppo::{ActorCritic, IterationLog, PpoConfig, TrainError, Trainer};
use rarl::{NatureConfig, RarlTrainer};
use serde::{Deserialize, Serialize};

use crate::agent_policy::evaluate_agent_outcomes;
use crate::eval::{EvalSummary, PAPER_GAMMA};
use crate::starts::paper_test_starts;

/// The learning algorithm of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// PPO on a known disturbance (the paper's "optimal" agent).
    Ppo,
    /// Robust adversarial training against nature (the field is not used).
    Rarl,
}

impl Algo {
    /// The algorithm's name in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Ppo => "ppo",
            Algo::Rarl => "rarl",
        }
    }
}

/// Everything that defines a training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The algorithm.
    pub algo: Algo,
    /// Save a checkpoint every this many iterations (and always at the end).
    pub checkpoint_every: u32,
    /// The environment: its `disturbance` (or `randomized_disturbance`) is
    /// the field trained on; in robust training nature's push replaces a
    /// zero field, as in the paper, and adds to any other. `memory` chooses
    /// the variant.
    pub env: EnvConfig,
    /// PPO's hyperparameters (for robust training, both players', unless
    /// nature has its own).
    pub ppo: PpoConfig,
    /// Nature's own settings, for robust training (absent: the paper's
    /// nature, with the vehicle's PPO settings).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nature: Option<NatureConfig>,
}

impl Default for TrainConfig {
    fn default() -> TrainConfig {
        TrainConfig {
            algo: Algo::Ppo,
            checkpoint_every: 25,
            env: EnvConfig::default(),
            ppo: PpoConfig::default(),
            nature: None,
        }
    }
}

impl TrainConfig {
    /// Reads a config file; unknown keys and malformed values are errors that
    /// name the file and the key.
    pub fn from_file(path: &Path) -> Result<TrainConfig, String> {
        let text = disturbances::read_input_text(path)
            .map_err(|e| format!("cannot read config file {}: {e}", path.display()))?;
        toml::from_str(&text).map_err(|e| {
            crate::files::toml_error(&format!("config file {}", path.display()), &text, &e)
        })
    }

    /// The keys (dotted, `ppo.iterations`) whose values differ between the
    /// two configs and change what training makes: every key but
    /// `checkpoint_every`, which only says how often to save.
    pub fn result_differences(&self, other: &TrainConfig) -> Vec<String> {
        let mut differences = Vec::new();
        let as_json = |config: &TrainConfig| {
            serde_json::to_value(TrainConfig {
                checkpoint_every: 1,
                ..config.clone()
            })
            .expect("a config serialises")
        };
        json_differences("", &as_json(self), &as_json(other), &mut differences);
        differences
    }

    /// Whether training under either config makes the same result.
    pub fn same_results(&self, other: &TrainConfig) -> bool {
        self.result_differences(other).is_empty()
    }

    /// Whether a run made under `self` continues into the run `longer`
    /// makes: the two differ only in `ppo.iterations` (and
    /// `checkpoint_every`), `longer` has more, and the learning rates do not
    /// anneal over the run's length (when they do, a longer run differs from
    /// its first iteration on).
    pub fn extends_to(&self, longer: &TrainConfig) -> bool {
        let stretched = TrainConfig {
            ppo: PpoConfig {
                iterations: longer.ppo.iterations,
                ..self.ppo.clone()
            },
            ..self.clone()
        };
        longer.ppo.iterations > self.ppo.iterations
            && !self.ppo.anneal_lr
            && stretched.same_results(longer)
    }

    /// Checks the whole config.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(nature) = &self.nature {
            if self.algo != Algo::Rarl {
                return Err(
                    "config: `nature` fits only algo `rarl`: PPO trains against no nature".into(),
                );
            }
            nature.validate().map_err(|e| e.to_string())?;
        }
        if self.checkpoint_every == 0 {
            return Err("config: `checkpoint_every` must be at least 1, got 0".into());
        }
        self.env.validate().map_err(|e| e.to_string())?;
        self.ppo.validate().map_err(|e| e.to_string())
    }
}

/// Appends to `out` the dotted paths at which `a` and `b` differ, with both
/// values: `ppo.iterations (300 against 200)`.
pub(crate) fn json_differences(
    prefix: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
    out: &mut Vec<String>,
) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(a), Value::Object(b)) => {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for key in keys {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                let missing = Value::Null;
                json_differences(
                    &path,
                    a.get(key).unwrap_or(&missing),
                    b.get(key).unwrap_or(&missing),
                    out,
                );
            }
        }
        (a, b) if a != b => out.push(format!("{prefix} ({a} against {b})")),
        _ => {}
    }
}

/// A training algorithm as the run driver sees it.
pub trait Training {
    /// The learning players, in the order [`Training::iterate`] reports them.
    fn players(&self) -> &'static [&'static str];
    /// Iterations completed.
    fn iteration(&self) -> u32;
    /// Iterations the run is configured for.
    fn total_iterations(&self) -> u32;
    /// One iteration; one log row per player.
    fn iterate(&mut self) -> Result<Vec<IterationLog>, TrainError>;
    /// Writes the whole state atomically.
    fn save(&self, path: &Path) -> Result<(), TrainError>;
    /// The vehicle's agent, which evaluation runs.
    fn vehicle(&self) -> &ActorCritic;
    /// Whether the state was trained under `config` (for resuming).
    fn matches(&self, config: &TrainConfig) -> bool;
    /// The environment config the vehicle was trained in (its observation
    /// layout, time limit...).
    fn env_config(&self) -> &EnvConfig;
    /// Trains on to `iterations` in all (see [`TrainConfig::extends_to`]).
    fn extend(&mut self, iterations: u32);
}

impl Training for Trainer {
    fn players(&self) -> &'static [&'static str] {
        &run_files::PLAYERS[..1]
    }

    fn iteration(&self) -> u32 {
        Trainer::iteration(self)
    }

    fn total_iterations(&self) -> u32 {
        self.config.iterations
    }

    fn iterate(&mut self) -> Result<Vec<IterationLog>, TrainError> {
        Trainer::iterate(self).map(|log| vec![log])
    }

    fn save(&self, path: &Path) -> Result<(), TrainError> {
        Trainer::save(self, path)
    }

    fn vehicle(&self) -> &ActorCritic {
        self.agent()
    }

    fn matches(&self, config: &TrainConfig) -> bool {
        config.algo == Algo::Ppo && self.config == config.ppo && self.env_config == config.env
    }

    fn env_config(&self) -> &EnvConfig {
        &self.env_config
    }

    fn extend(&mut self, iterations: u32) {
        self.config.iterations = iterations;
    }
}

impl Training for RarlTrainer {
    fn players(&self) -> &'static [&'static str] {
        &run_files::PLAYERS
    }

    fn iteration(&self) -> u32 {
        RarlTrainer::iteration(self)
    }

    fn total_iterations(&self) -> u32 {
        self.config.iterations
    }

    fn iterate(&mut self) -> Result<Vec<IterationLog>, TrainError> {
        RarlTrainer::iterate(self).map(Vec::from)
    }

    fn save(&self, path: &Path) -> Result<(), TrainError> {
        RarlTrainer::save(self, path)
    }

    fn vehicle(&self) -> &ActorCritic {
        self.vehicle_agent()
    }

    fn matches(&self, config: &TrainConfig) -> bool {
        config.algo == Algo::Rarl
            && self.config == config.ppo
            && self.env_config == config.env
            && self.nature_config == config.nature
    }

    fn env_config(&self) -> &EnvConfig {
        &self.env_config
    }

    fn extend(&mut self, iterations: u32) {
        self.config.iterations = iterations;
    }
}

/// How to run: resume or start over, and whether to show progress.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Hide the progress bar (it is also hidden when stderr is not a terminal).
    pub quiet: bool,
}

/// The final evaluation of a run: the vehicle on the paper's test starts
/// under each paper disturbance, with mean and with sampled actions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The algorithm.
    pub algo: Algo,
    /// What the vehicle's observation remembered.
    pub memory: Memory,
    /// The run's seed.
    pub seed: u64,
    /// Iterations trained.
    pub iterations: u32,
    /// One entry per disturbance.
    pub evaluations: Vec<DisturbanceEval>,
}

/// The vehicle under one disturbance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisturbanceEval {
    /// The disturbance's name.
    pub disturbance: String,
    /// Acting with the mean of the policy.
    pub deterministic: EvalSummary,
    /// Acting with samples from the policy (the authors' protocol).
    pub stochastic: EvalSummary,
}

/// Evaluates `agent` on `starts` under each `(name, field)`, deterministically
/// and stochastically ([`evaluate_agent_episodes`]).
/// `env` gives everything but the field (memory, time limit...).
///
/// # Errors
/// If a rollout meets a non-finite number, naming the field and episode.
pub fn evaluate_agent(
    agent: &ActorCritic,
    env: &EnvConfig,
    starts: &[State],
    fields: &[(String, Field)],
) -> Result<Vec<DisturbanceEval>, String> {
    fields
        .iter()
        .map(|(name, field)| {
            let config = env.under(field.clone());
            let run = |stochastic| {
                evaluate_agent_outcomes(agent, starts, &config, stochastic)
                    .map(|episodes| EvalSummary::of(&episodes))
                    .map_err(|e| format!("evaluation on {name}: {e}"))
            };
            Ok(DisturbanceEval {
                disturbance: name.clone(),
                deterministic: run(false)?,
                stochastic: run(true)?,
            })
        })
        .collect()
}

/// The paper's four disturbances by name.
pub fn paper_fields() -> Vec<(String, Field)> {
    PAPER_DISTURBANCES
        .iter()
        .map(|name| {
            (
                name.to_string(),
                Field::named(name).expect("paper disturbances exist"),
            )
        })
        .collect()
}

/// The file names of a run directory.
pub mod run_files {
    /// The config of the run.
    pub const CONFIG: &str = "config.toml";
    /// The training state.
    pub const CHECKPOINT: &str = "checkpoint.json";
    /// The final evaluation (its presence marks a finished run).
    pub const SUMMARY_JSON: &str = "summary.json";
    /// The final evaluation as a table.
    pub const SUMMARY_MD: &str = "summary.md";
    /// The players a run may log (`log_{player}.csv`, [`super::log_path`]):
    /// PPO's vehicle, and robust training's nature beside it.
    pub const PLAYERS: [&str; 2] = ["vehicle", "nature"];
}

/// The log file of `player`.
pub fn log_path(dir: &Path, player: &str) -> PathBuf {
    dir.join(log_name(player))
}

/// The name of `player`'s log file in a run (`log_vehicle.csv`).
pub fn log_name(player: &str) -> String {
    format!("log_{player}.csv")
}

/// Whether `dir` holds a run stopped before it wrote its `config.toml`
/// (a kill, a full disk): its lock, and nothing but housekeeping.
pub fn stopped_before_its_config(dir: &Path) -> bool {
    dir.join(crate::files::LOCK_FILE).is_file()
        && crate::files::own_file_in(dir).is_ok_and(|own| own.is_none())
}

/// The refusal of a new run into `dir`, which holds files.
fn not_empty(dir: &Path) -> String {
    format!(
        "{} is not empty: resume it with --resume, or choose another --out",
        dir.display()
    )
}

/// Trains under `config` in `dir` and evaluates the result.
///
/// - A new run needs a directory that is absent or empty: an existing run is
///   never overwritten (resume it, or remove it).
/// - With `options.resume`, the run continues from `checkpoint.json`; its
///   config must train what `config` trains (only `checkpoint_every` may
///   differ; the keys that do are named), the logs are cut back to the
///   checkpoint's iteration, and the result is bit-identical to an
///   uninterrupted run. A run killed before its first checkpoint kept
///   nothing: resuming it starts it over.
/// - One process at a time works in a run directory (`FolderLock`).
/// - Errors (including divergence) leave the last checkpoint as it was, and
///   no `summary.json`.
/// - Progress shows on `progress` (advanced by one per iteration) if given,
///   else on a bar of its own unless `options.quiet`.
pub fn run_training(
    dir: &Path,
    config: &TrainConfig,
    options: RunOptions,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<RunSummary, String> {
    config.validate()?;
    if dir.is_file() {
        return Err(format!(
            "{} is a file, not a folder: choose another",
            dir.display()
        ));
    }
    if options.resume && !dir.join(run_files::CONFIG).exists() {
        if dir.join(run_files::CHECKPOINT).exists() {
            return Err(format!(
                "cannot resume: {} holds a checkpoint but no {}: restore it, or remove the folder to start the run over",
                dir.display(),
                run_files::CONFIG
            ));
        }
        return Err(format!(
            "cannot resume: {} holds no run (start it without --resume)",
            dir.display()
        ));
    }
    // A new run into a folder that holds anything is refused before the
    // lock is taken, so that the refusal leaves no lock file behind (and
    // again under the lock, below, against a run started meanwhile).
    if !options.resume && dir.is_dir() && crate::files::own_file_in(dir)?.is_some() {
        return Err(not_empty(dir));
    }
    // One process at a time in a run directory.
    let lock = crate::files::FolderLock::acquire(dir, &format!("run {}", dir.display()))?;
    crate::files::remove_run_temporaries(dir);
    let checkpoint = dir.join(run_files::CHECKPOINT);
    let config_path = dir.join(run_files::CONFIG);
    // A run killed before its first checkpoint trained nothing that was
    // kept: resuming it starts it over (under the same config).
    let resumable = options.resume && checkpoint.exists();
    if options.resume && !resumable && config_path.exists() {
        check_continuable(dir, config)?;
        // Only what such a run holds (its config and logs) is removed, and
        // only if that is all it holds: a run missing its checkpoint beside
        // other files (a summary) is damaged, and refusing it changes
        // nothing in it.
        let logs = run_files::PLAYERS.map(log_name);
        let started = [run_files::CONFIG]
            .into_iter()
            .chain(logs.iter().map(String::as_str));
        if let Some(other) = crate::files::own_files_in(dir)?
            .into_iter()
            .find(|name| !started.clone().any(|n| n == name))
        {
            return Err(format!(
                "cannot resume: {} holds {other} but no {}: restore the checkpoint, or remove the folder to start the run over",
                dir.display(),
                run_files::CHECKPOINT
            ));
        }
        for player in run_files::PLAYERS {
            remove_if_present(&log_path(dir, player))?;
        }
        remove_if_present(&config_path)?;
    }
    let mut training: Box<dyn Training> = if resumable {
        // Everything is checked before anything in the run changes: a
        // refused resume leaves the run as it was.
        check_continuable(dir, config)?;
        let mut training = load_training(config.algo, &checkpoint).map_err(|e| e.to_string())?;
        // The checkpoint's own length decides whether the run trains on (its
        // files change below), not config.toml's: a lengthening stopped
        // after config.toml said the longer length but before a checkpoint
        // did (a full disk, a kill) leaves config.toml ahead of the
        // checkpoint, and is taken up again. `matches` checks the rest.
        let extends = config.ppo.iterations > training.total_iterations() && !config.ppo.anneal_lr;
        if extends {
            training.extend(config.ppo.iterations);
        }
        if !training.matches(config) {
            return Err(format!(
                "cannot resume: {} was trained under another config",
                checkpoint.display()
            ));
        }
        let stored_iterations = TrainConfig::from_file(&config_path)?.ppo.iterations;
        if training.iteration() > stored_iterations {
            return Err(format!(
                "cannot resume: {} is at iteration {}, past the {stored_iterations} iterations of the run's config.toml",
                checkpoint.display(),
                training.iteration()
            ));
        }
        let logs = training
            .players()
            .iter()
            .map(|player| {
                let path = log_path(dir, player);
                trimmed_log(&path, training.iteration()).map(|bytes| (path, bytes))
            })
            .collect::<Result<Vec<_>, String>>()?;
        if extends {
            // It is not finished any more.
            remove_if_present(&dir.join(run_files::SUMMARY_JSON))?;
            remove_if_present(&dir.join(run_files::SUMMARY_MD))?;
        }
        // Only `checkpoint_every` (and a longer run) may differ: the run's
        // config now says the given one.
        let text = toml::to_string(config).map_err(|e| e.to_string())?;
        crate::write_atomic(&config_path, text.as_bytes())
            .map_err(|e| format!("{}: {e}", config_path.display()))?;
        for (path, bytes) in logs {
            crate::write_atomic(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        }
        training
    } else {
        if crate::files::own_file_in(dir)?.is_some() {
            return Err(not_empty(dir));
        }
        let training = new_training(config).map_err(|e| e.to_string())?;
        let text = toml::to_string(config).map_err(|e| e.to_string())?;
        crate::write_atomic(&config_path, text.as_bytes())
            .map_err(|e| format!("{}: {e}", config_path.display()))?;
        training
    };

    let own_bar = progress.is_none().then(|| {
        let bar = progress_bar(u64::from(training.total_iterations()), options.quiet);
        bar.set_position(u64::from(training.iteration()));
        bar
    });
    let progress = match progress {
        Some(bar) => {
            // Iterations done before a resume count as done.
            bar.inc(u64::from(training.iteration()));
            bar
        }
        None => own_bar.as_ref().expect("made when none was given"),
    };
    while training.iteration() < training.total_iterations() {
        let logs = training.iterate().map_err(|e| {
            let kept = if checkpoint.exists() {
                format!("the last checkpoint ({}) is kept", checkpoint.display())
            } else {
                "no checkpoint had been written yet: --resume starts the run over".to_owned()
            };
            format!("{e}; {kept}")
        })?;
        // The run's folder still ours, and its config and logs still there
        // (none made again), before this iteration writes its rows and its
        // checkpoint: a folder removed mid-run is an error, not a run that
        // starts over from a later iteration.
        lock.check_held()?;
        if !config_path.is_file() {
            return Err(format!(
                "{} was removed while the run trained: stopped",
                config_path.display()
            ));
        }
        for (player, log) in training.players().iter().zip(&logs) {
            append_log(&log_path(dir, player), log, training.iteration() == 1)?;
        }
        let vehicle = &logs[0];
        progress.inc(1);
        progress.set_message(format!(
            "return {:.1}, reached {:.0} %",
            vehicle.return_mean,
            100.0 * vehicle.success_rate
        ));
        let iteration = training.iteration();
        if iteration.is_multiple_of(config.checkpoint_every)
            || iteration == training.total_iterations()
        {
            // The logs on disk before the checkpoint that counts their rows:
            // after a power cut the checkpoint is never ahead of them.
            for player in training.players() {
                sync_log(&log_path(dir, player))?;
            }
            training.save(&checkpoint).map_err(|e| e.to_string())?;
        }
    }
    if let Some(bar) = own_bar {
        bar.finish_and_clear();
    }

    let summary = RunSummary {
        algo: config.algo,
        memory: config.env.memory,
        seed: config.ppo.seed,
        iterations: training.iteration(),
        evaluations: evaluate_agent(
            training.vehicle(),
            &config.env,
            &paper_test_starts(),
            &paper_fields(),
        )?,
    };
    let json = serde_json::to_string_pretty(&summary).expect("a summary serialises");
    for (name, text) in [
        (run_files::SUMMARY_MD, summary_markdown(&summary)),
        (run_files::SUMMARY_JSON, json),
    ] {
        let path = dir.join(name);
        crate::write_atomic(&path, text.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(summary)
}

/// Refuses to continue the run in `dir` under `config` if its own config
/// would train something else, naming the keys; more iterations are allowed
/// where the run can train on ([`TrainConfig::extends_to`]).
fn check_continuable(dir: &Path, config: &TrainConfig) -> Result<(), String> {
    let stored = TrainConfig::from_file(&dir.join(run_files::CONFIG))?;
    let differences = stored.result_differences(config);
    if differences.is_empty() || stored.extends_to(config) {
        return Ok(());
    }
    let only_iterations = stored
        .result_differences(config)
        .iter()
        .all(|d| d.starts_with("ppo.iterations "));
    let annealing =
        stored.ppo.anneal_lr && only_iterations && config.ppo.iterations > stored.ppo.iterations;
    let shorter = only_iterations && config.ppo.iterations < stored.ppo.iterations;
    // More iterations alone would be allowed: not named among the refused.
    let extendable = config.ppo.iterations > stored.ppo.iterations && !stored.ppo.anneal_lr;
    let refused: Vec<&str> = differences
        .iter()
        .map(String::as_str)
        .filter(|d| !(extendable && d.starts_with("ppo.iterations ")))
        .collect();
    Err(format!(
        "cannot resume {}: its config.toml differs from the config given in {} (the run's against the given){}",
        dir.display(),
        refused.join(", "),
        if annealing {
            "; it cannot train on to more iterations, as its learning rates anneal over its length"
        } else if shorter {
            "; a run is never cut to fewer iterations than it was made for: train a new one"
        } else {
            ""
        }
    ))
}

/// Removes a file if it exists.
fn remove_if_present(path: &Path) -> Result<(), String> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(format!("{}: {e}", path.display()))
        }
        _ => Ok(()),
    }
}

fn new_training(config: &TrainConfig) -> Result<Box<dyn Training>, TrainError> {
    match config.algo {
        Algo::Ppo => Ok(Box::new(Trainer::new(
            config.env.clone(),
            config.ppo.clone(),
        )?)),
        Algo::Rarl => Ok(Box::new(RarlTrainer::with_nature(
            config.env.clone(),
            config.ppo.clone(),
            config.nature.clone(),
        )?)),
    }
}

/// Loads the checkpoint of a run of `algo`.
pub fn load_training(algo: Algo, path: &Path) -> Result<Box<dyn Training>, TrainError> {
    match algo {
        Algo::Ppo => Ok(Box::new(Trainer::load(path)?)),
        Algo::Rarl => Ok(Box::new(RarlTrainer::load(path)?)),
    }
}

/// Loads a saved agent from a run directory or a checkpoint file, whichever
/// algorithm wrote it (the file names its format).
pub fn load_checkpoint(path: &Path) -> Result<Box<dyn Training>, String> {
    let file = if path.is_dir() {
        path.join(run_files::CHECKPOINT)
    } else {
        path.to_owned()
    };
    #[derive(Deserialize)]
    struct Header {
        format: String,
    }
    let bytes = disturbances::read_input(&file)
        .map_err(|e| format!("cannot read checkpoint {}: {e}", file.display()))?;
    let header: Header = serde_json::from_slice(&bytes).map_err(|e| {
        // A network alone (the attacker `attack --out` writes) has no
        // format: say what it is rather than which key it lacks.
        let network = serde_json::from_slice::<serde_json::Value>(&bytes)
            .ok()
            .is_some_and(|v| v.get("policy").is_some() && v.get("pi_params").is_some());
        if network {
            format!(
                "checkpoint {} refused: it is a network alone, not a training checkpoint (an attacker, `attacker.json`, as `cargo xtask attack --out` writes it?): give a run directory or its `{}`",
                file.display(),
                run_files::CHECKPOINT
            )
        } else {
            format!(
                "checkpoint {} refused: not a checkpoint ({e})",
                file.display()
            )
        }
    })?;
    let algo = match header.format.as_str() {
        ppo::CHECKPOINT_FORMAT => Algo::Ppo,
        rarl::RARL_CHECKPOINT_FORMAT => Algo::Rarl,
        crate::IMPORTED_FORMAT => {
            return Err(format!(
                "checkpoint {} refused: it is an imported agent, which evaluates and can be attacked but does not train",
                file.display()
            ));
        }
        other => {
            return Err(format!(
                "checkpoint {} refused: unknown format `{other}`",
                file.display()
            ));
        }
    };
    load_training(algo, &file).map_err(|e| e.to_string())
}

/// A saved agent, whichever command wrote it: the vehicle and the
/// environment it acts in.
#[derive(Debug, Clone)]
pub struct LoadedAgent {
    /// The vehicle's agent.
    pub agent: ActorCritic,
    /// The environment it was trained in (or, imported, acts in).
    pub env: EnvConfig,
}

/// Loads the agent of a run directory, of a training checkpoint (PPO or
/// robust), or of an imported agent's file (`cargo xtask import-authors`).
///
/// # Errors
/// The file cannot be read, or is none of these, with the reason.
pub fn load_agent(path: &Path) -> Result<LoadedAgent, String> {
    if path.is_file() {
        #[derive(Deserialize)]
        struct Header {
            format: String,
        }
        if let Ok(bytes) = disturbances::read_input(path)
            && let Ok(header) = serde_json::from_slice::<Header>(&bytes)
            && header.format == crate::IMPORTED_FORMAT
        {
            let imported = crate::ImportedAgent::load(path).map_err(|e| e.to_string())?;
            return Ok(LoadedAgent {
                agent: imported.agent,
                env: imported.env,
            });
        }
    }
    let training = load_checkpoint(path)?;
    Ok(LoadedAgent {
        agent: training.vehicle().clone(),
        env: training.env_config().clone(),
    })
}

/// A bar over `total` iterations on stderr, hidden when `quiet` or when
/// stderr is not a terminal.
pub fn progress_bar(total: u64, quiet: bool) -> indicatif::ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} iterations  {msg}  [{elapsed_precise} < {eta}]",
        )
        .expect("a valid template"),
    );
    bar
}

/// A whole log as CSV, in the layout of a run's `log_<player>.csv`.
pub fn logs_csv(logs: &[IterationLog]) -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for log in logs {
        writer.serialize(log).expect("writing to memory");
    }
    String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
}

/// Flushes the log at `path` to disk ([`append_log`] leaves its rows to
/// the OS).
fn sync_log(path: &Path) -> Result<(), String> {
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .and_then(|file| file.sync_data())
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Appends one row to a CSV log, writing the header if the file is new.
fn append_log(path: &Path, log: &IterationLog, first: bool) -> Result<(), String> {
    // A new or empty log starts with its header. Only the run's first row
    // makes the file: a log gone later was removed, and a new one would
    // lack the rows before.
    let is_new = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
    let file = std::fs::OpenOptions::new()
        .create(first)
        .append(true)
        .open(path)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound if !first => format!(
                "{}: the run's log was removed while it trained: stopped",
                path.display()
            ),
            _ => format!("{}: {e}", path.display()),
        })?;
    let mut writer = csv::WriterBuilder::new()
        .has_headers(is_new)
        .from_writer(file);
    writer
        .serialize(log)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    writer
        .flush()
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The rows of a CSV log up to `iteration`, the checkpoint's, as the log
/// should hold them to resume: rows logged after the checkpoint belong to
/// iterations that will be run again, so they are dropped unread (a row torn
/// by a kill mid-write among them). The rows kept must be iterations 1 to
/// `iteration` in order, under the log's header: a log that lacks some, or
/// is missing while the checkpoint has iterations, is refused, naming what
/// is missing, rather than continued with gaps.
fn trimmed_log(path: &Path, iteration: u32) -> Result<Vec<u8>, String> {
    let refuse = |what: String| {
        format!(
            "cannot resume: {}: {what}; the checkpoint is at iteration {iteration} (restore the log, or start the run over)",
            path.display()
        )
    };
    let (rows, _) = log_rows(path, iteration, &refuse)?;
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row).map_err(|e| e.to_string())?;
    }
    writer.into_inner().map_err(|e| e.to_string())
}

/// Whether the run in `dir` holds a whole `summary.json` (what marks it
/// finished): one that reads as a summary's JSON object, not one emptied or
/// cut by a disk error.
pub(crate) fn summary_is_whole(dir: &Path) -> bool {
    disturbances::read_input(&dir.join(run_files::SUMMARY_JSON))
        .ok()
        .and_then(|bytes| serde_json::from_slice::<serde_json::Value>(&bytes).ok())
        .is_some_and(|summary| summary.get("evaluations").is_some())
}

/// The log of `player` in the finished run in `dir`, trained for
/// `iterations`: exactly iterations 1 to `iterations`, in order, as a run
/// that finished wrote it ([`log_rows`]; nothing after them, which only a
/// killed run leaves). A log emptied, cut, doubled or reordered since is
/// refused, naming the file, before anything is made from it.
pub(crate) fn finished_log(
    dir: &Path,
    player: &str,
    iterations: u32,
) -> Result<Vec<IterationLog>, String> {
    let path = log_path(dir, player);
    let refuse = |what: String| {
        format!(
            "{}: {what}; the run finished at iteration {iterations} (restore the log, or remove the run folder to train it over)",
            path.display()
        )
    };
    let (rows, more) = log_rows(&path, iterations, &refuse)?;
    if more {
        return Err(refuse(format!(
            "it holds rows after iteration {iterations}"
        )));
    }
    Ok(rows)
}

/// The rows for iterations 1 to `iteration` of the CSV log at `path`,
/// checked (its header, each row readable, the iterations in order), and
/// whether anything follows them (unread); `refuse` words what is wrong.
fn log_rows(
    path: &Path,
    iteration: u32,
    refuse: &dyn Fn(String) -> String,
) -> Result<(Vec<IterationLog>, bool), String> {
    if iteration == 0 {
        return Ok((Vec::new(), false));
    }
    if !path.exists() {
        return Err(refuse("the log is missing".into()));
    }
    let mut reader =
        csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let header = reader
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    if header.get(0) != Some("iteration") {
        return Err(refuse(
            "its header line is missing or damaged (corrupt log)".into(),
        ));
    }
    let mut rows = reader.deserialize::<IterationLog>();
    let mut kept = Vec::with_capacity(iteration as usize);
    for expected in 1..=iteration {
        let row = match rows.next() {
            None => {
                return Err(refuse(format!(
                    "it ends before iteration {expected} (rows {expected} to {iteration} are missing)"
                )));
            }
            Some(row) => row.map_err(|e| {
                refuse(format!(
                    "corrupt log, at or before iteration {iteration} ({e})"
                ))
            })?,
        };
        if row.iteration != expected {
            return Err(refuse(format!(
                "row {expected} is iteration {} (expected {expected}): rows are missing or out of order",
                row.iteration
            )));
        }
        kept.push(row);
    }
    Ok((kept, rows.next().is_some()))
}

/// The summary as a Markdown table.
pub fn summary_markdown(summary: &RunSummary) -> String {
    let mut text = format!(
        "{}{} (seed {}, {} iterations) on the paper's 100 test starts; discounted return γ = {PAPER_GAMMA}.\n\n",
        summary.algo.name(),
        match summary.memory {
            Memory::None => String::new(),
            memory => format!(" with memory ({memory})"),
        },
        summary.seed,
        summary.iterations
    );
    text.push_str("| disturbance | mean action | reached | sampled actions | reached |\n|---|---|---|---|---|\n");
    for eval in &summary.evaluations {
        writeln!(
            text,
            "| {} | {:.3} ± {:.2} | {:.0} % | {:.3} ± {:.2} | {:.0} % |",
            eval.disturbance,
            eval.deterministic.discounted.mean,
            eval.deterministic.discounted.std,
            100.0 * eval.deterministic.success_rate,
            eval.stochastic.discounted.mean,
            eval.stochastic.discounted.std,
            100.0 * eval.stochastic.success_rate
        )
        .unwrap();
    }
    text
}
