//! The paper's experiments: the evaluation protocol, the baseline, and (as
//! later issues fill it) sweeps, tables and figures.
//!
//! - [`evaluate`] runs any [`Policy`] from each of a list of starts (the
//!   paper's are [`paper_test_starts`]) and records every [`Episode`]: its
//!   undiscounted and discounted returns, length, arrival and trajectory.
//! - [`EvalSummary`] is what a table row says: mean ± population std of the
//!   returns, success rate.
//! - [`Baseline`] is the paper's baseline policy θ = atan2(−y, −x), and
//!   [`baseline_rows`] its row of Table 1 under any list of fields.
//! - [`resolve_disturbance`] turns a command-line name or TOML file into a
//!   field; [`write_atomic`] writes every result file.
//!
//! ```
//! use disturbances::Field;
//! use dynamics::EnvConfig;
//! use experiments::{Baseline, EvalSummary, PAPER_GAMMA, evaluate, paper_test_starts};
//!
//! let config = EnvConfig::with_disturbance(Field::named("constant").unwrap());
//! let episodes = evaluate(&mut Baseline, &paper_test_starts(), &config, PAPER_GAMMA)?;
//! let summary = EvalSummary::of(&episodes);
//! // The first row of the paper's Table 1 for the constant field.
//! assert_eq!(format!("{:.3} ± {:.2}", summary.discounted.mean, summary.discounted.std), "-59.072 ± 17.58");
//! # Ok::<(), experiments::RolloutError>(())
//! ```

mod agent_policy;
mod attack;
mod authors;
mod baseline;
mod eval;
mod figures;
mod files;
mod pickle;
mod robustness;
mod robustness_tables;
mod starts;
mod suite;
mod sweep;
mod tables;
#[cfg(test)]
#[path = "../../test_support/temp_dir.rs"]
mod temp_dir;
mod torch_file;
mod training;

pub use agent_policy::{ActionMode, AgentPolicy, EVAL_NOISE_SEED, evaluate_agent_episodes};
pub use attack::{
    ATTACKERS, Attack, AttackConfig, AttackReport, AwayFromGoal, RandomPush, Target,
    TrainedAttacker, attack, attack_seed_purpose,
};
pub use authors::{
    AUTHORS_SEEDS, AuthorsMethod, IMPORTED_FORMAT, ImportedAgent, StoredComparison, StoredEpisode,
    agent_from_state_dict, authors_res, compare_with_stored, read_stored_test,
};
pub use baseline::{
    BaselineRow, PAPER_BASELINE, baseline_csv, baseline_episodes_file, baseline_markdown,
    baseline_rows, format_discounted,
};
pub use eval::{
    Baseline, Compensator, Disturber, EVAL_CHUNK, Episode, EvalSummary, FieldModel, Intercept,
    MeanStd, Outcomes, PAPER_GAMMA, Policy, RolloutError, evaluate, evaluate_disturbed,
    evaluate_streaming,
};
pub use figures::{
    Curve, CurvePanel, Figure1Panel, MethodTrajectories, StripColumn, StripPanel, band,
    figure1_svg, learning_curves_svg, strip_plot_svg,
};
pub use files::{
    EpisodeWriter, FolderLock, LOCK_FILE, NamedField, check_not_an_input, check_writable,
    episodes_csv, file_name_for, is_housekeeping, path_component, remove_results_temporaries,
    resolve_disturbance,
};
pub use pickle::{PickleError, Value as PickleValue};
pub use ppo::write_atomic;
pub use robustness::{
    Robustness, SuiteGaps, SuiteOutcomes, disjoint_suite_starts, oracle_suite, score_suite,
    suite_outcomes,
};
pub use robustness_tables::{AttackRow, RobustnessResults, SuiteRow};
pub use starts::{
    STARTS_HEADER, Starts, StartsError, load_starts, paper_test_starts, parse_starts,
};
pub use suite::{Suite, SuiteField, SuiteGenerator, SuiteStarts};
pub use sweep::{
    Evaluated, EvaluatedField, ImportedFrom, Job, JobEvaluation, JobResult, JobRobustness,
    JobStatus, Method, Profile, SweepPaths, ValidationStarts, job_status, jobs, read_job_result,
    run_job, run_sweep, shard,
};
pub use tables::{
    Actions, HonestCell, PAPER_TABLE_1, PaperCell, ROBUSTNESS_FILES, SeedOutcome, SweepResults,
    TableRow, honest_cell, is_paper_set, paper_cell, render_results, rows_csv,
};
pub use torch_file::{TorchFileError, TorchTensor, parse_state_dict, read_state_dict};
pub use training::{
    Algo, DisturbanceEval, LoadedAgent, RunOptions, RunSummary, TrainConfig, Training,
    evaluate_agent, load_agent, load_checkpoint, load_training, log_path, logs_csv, paper_fields,
    progress_bar, run_files, run_training, stopped_before_its_config, summary_markdown,
};
