//! What a job leaves behind: its [`JobResult`] (evaluations, learning
//! curve, robustness, what it was made under), checked as it is read, and
//! whether it is current for a profile or stale ([`job_status`]).

use disturbances::Field;
use dynamics::EnvConfig;
use oracle::OracleOptions;
use serde::{Deserialize, Serialize};

use super::{Job, Method, Profile, SweepPaths, ValidationStarts, job_field};
use crate::attack::{AttackConfig, AttackReport};
use crate::eval::{Compensator, Intercept, Outcomes};
use crate::robustness::SuiteOutcomes;
use crate::starts::paper_test_starts;
use crate::training::TrainConfig;

/// A job's evaluation under one disturbance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobEvaluation {
    /// The disturbance's label.
    pub disturbance: String,
    /// On the test starts, acting with the policy's mean.
    pub test_deterministic: Outcomes,
    /// On the test starts, sampling actions (the authors' protocol).
    pub test_stochastic: Outcomes,
    /// On the validation starts, mean actions.
    pub validation_deterministic: Outcomes,
    /// On the validation starts, sampled actions.
    pub validation_stochastic: Outcomes,
    /// Positions `[x, y]` (rounded to mm) of the first test starts' episodes
    /// with mean actions, for Figure 1.
    pub figure_trajectories: Vec<Vec<[f64; 2]>>,
}

/// What a job leaves behind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobResult {
    /// The job.
    pub job: Job,
    /// The training config of a learned job (a changed profile makes the
    /// result stale).
    pub config: Option<TrainConfig>,
    /// The mean training return of the vehicle per iteration (`None` where
    /// no episode ended).
    pub curve: Vec<Option<f64>>,
    /// One evaluation per disturbance it was tested under.
    pub evaluations: Vec<JobEvaluation>,
    /// Its robustness: the held-out suite (and the attack), for the jobs
    /// that score it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<JobRobustness>,
    /// Where an imported agent came from, and the environment it was
    /// evaluated in (another makes the result stale).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imported: Option<ImportedFrom>,
    /// What its scores were made under beyond its training config and its
    /// robustness settings (another makes the result stale). Results
    /// written before this was recorded lack it, and are checked without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluated: Option<Evaluated>,
}

/// What a job's scores were made under, beyond its training config and its
/// robustness settings: the environment of a job that does not train, the
/// fields' parameters and the validation starts, the oracle's options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluated {
    /// The environment the vehicle acted in (or the oracle planned in),
    /// each evaluation's field in place of its disturbance.
    pub env: EnvConfig,
    /// Each evaluation's field, in their order (none for a job that scores
    /// only the held-out suite, whose fingerprint covers its fields).
    pub fields: Vec<EvaluatedField>,
    /// The validation starts (for a job with evaluations).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<ValidationStarts>,
    /// The oracle's options (the oracle's jobs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<OracleOptions>,
}

/// One evaluated field, as [`Evaluated`] records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluatedField {
    /// The disturbance's label in the profile.
    pub label: String,
    /// Its parameters.
    pub field: Field,
}

impl Evaluated {
    /// What `job` is scored under in `profile`: what [`crate::run_job`] records,
    /// and what a stored result must match.
    pub fn of(profile: &Profile, job: &Job) -> Result<Evaluated, String> {
        let field = job_field(profile, job)?;
        let env = match &job.method {
            Method::Baseline | Method::Oracle => profile.env.clone(),
            Method::Compensator => Compensator::env(&profile.env),
            Method::Intercept(model) => {
                Intercept::with_model(&profile.env, *model).env(&profile.env)
            }
            Method::Authors(method) => profile.authors_env(*method),
            Method::Ppo | Method::RobustMemory | Method::Robust | Method::Variant(_) => {
                profile.train_config(job, field.as_ref()).env
            }
        };
        let fields: Vec<EvaluatedField> = match (&job.disturbance, field) {
            (Some(label), Some(field)) => vec![EvaluatedField {
                label: label.clone(),
                field,
            }],
            // A learned agent without a field of its own is evaluated on
            // every field of the profile.
            _ if job.method.learns() => profile
                .fields()?
                .into_iter()
                .map(|(label, field)| EvaluatedField { label, field })
                .collect(),
            _ => Vec::new(),
        };
        Ok(Evaluated {
            env,
            validation: (!fields.is_empty()).then(|| profile.validation.clone()),
            fields,
            oracle: (job.method == Method::Oracle).then(|| profile.oracle.clone()),
        })
    }

    /// Where `self` (a stored result's) differs from `expected` (the
    /// profile's), as dotted paths with both values.
    pub fn differences(&self, expected: &Evaluated) -> Vec<String> {
        let as_json = |e: &Evaluated| serde_json::to_value(e).expect("settings serialise");
        let mut out = Vec::new();
        crate::training::json_differences("", &as_json(self), &as_json(expected), &mut out);
        out
    }
}

/// The provenance of an imported job's agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportedFrom {
    /// The file's name in the authors' `res/`.
    pub source: String,
    /// FNV-1a of its bytes.
    pub source_checksum: String,
    /// The environment the agent acted in (the profile's, with the
    /// method's memory).
    pub env: EnvConfig,
}

impl JobResult {
    /// Checks that the stored outcomes are ones the profile's protocol can
    /// make: one per start of each set, every length in `1..=max_episode_steps`.
    pub fn check(&self, profile: &Profile) -> Result<(), String> {
        let max_steps = profile.env.max_episode_steps;
        let check = |what: &str, outcomes: &Outcomes, starts: usize| -> Result<(), String> {
            if outcomes.lengths.len() != starts || outcomes.reached.len() != starts {
                return Err(format!(
                    "{what} holds {} lengths and {} arrivals for {starts} starts",
                    outcomes.lengths.len(),
                    outcomes.reached.len()
                ));
            }
            if let Some(length) = outcomes.lengths.iter().find(|&&l| l == 0 || l > max_steps) {
                return Err(format!(
                    "{what} holds an episode of {length} steps (possible: 1 to {max_steps})"
                ));
            }
            // An episode ends at the goal or at the time limit.
            if let Some(length) = outcomes
                .lengths
                .iter()
                .zip(&outcomes.reached)
                .find_map(|(&l, &reached)| (!reached && l != max_steps).then_some(l))
            {
                return Err(format!(
                    "{what} holds an episode that ended after {length} steps without reaching the goal (one that does not reach it runs {max_steps})"
                ));
            }
            Ok(())
        };
        let test = paper_test_starts().len();
        for e in &self.evaluations {
            let label = &e.disturbance;
            check(
                &format!("{label}, test, mean actions"),
                &e.test_deterministic,
                test,
            )?;
            check(&format!("{label}, test, sampled"), &e.test_stochastic, test)?;
            let validation = profile.validation.count;
            check(
                &format!("{label}, validation, mean actions"),
                &e.validation_deterministic,
                validation,
            )?;
            check(
                &format!("{label}, validation, sampled"),
                &e.validation_stochastic,
                validation,
            )?;
        }
        // What the job is scored on: its evaluations' fields, its suite's
        // fields, its attack, and its training curve, as the job makes them
        // (a result cut or doubled by hand would count its seed wrongly).
        let expected: Vec<String> = Evaluated::of(profile, &self.job)?
            .fields
            .into_iter()
            .map(|f| f.label)
            .collect();
        let stored: Vec<&String> = self.evaluations.iter().map(|e| &e.disturbance).collect();
        if stored.iter().copied().ne(expected.iter()) {
            return Err(format!(
                "it holds evaluations under {stored:?}; the job evaluates under {expected:?}"
            ));
        }
        if let Some(config) = &self.config {
            if self.curve.len() != config.ppo.iterations as usize {
                return Err(format!(
                    "its training curve has {} iterations, its config {}",
                    self.curve.len(),
                    config.ppo.iterations
                ));
            }
            // A return is STEP_REWARD per step, at most max_episode_steps.
            let worst = f64::from(config.env.max_episode_steps) * dynamics::STEP_REWARD;
            if let Some(value) = self
                .curve
                .iter()
                .flatten()
                .find(|v| !(worst..=0.0).contains(*v))
            {
                return Err(format!(
                    "its training curve holds the return {}, outside [{worst}, 0]",
                    disturbances::short_number(*value)
                ));
            }
        } else if !self.curve.is_empty() {
            return Err("it holds a training curve, but it trained nothing".into());
        }
        if let Some(robustness) = &self.robustness {
            let suite = profile.suite()?;
            let count = suite.as_ref().map_or(0, |s| s.starts.count);
            let names: Vec<&String> = suite
                .iter()
                .flat_map(|s| &s.fields)
                .map(|f| &f.name)
                .collect();
            if robustness
                .suite
                .iter()
                .map(|o| &o.field)
                .ne(names.iter().copied())
            {
                return Err(format!(
                    "its held-out scores are for the fields {:?}, not the suite's",
                    robustness
                        .suite
                        .iter()
                        .map(|o| &o.field)
                        .collect::<Vec<_>>()
                ));
            }
            match (&robustness.attack_config, &robustness.attack) {
                (Some(config), Some(attack)) if attack.budget != config.budget => {
                    return Err(format!(
                        "its attack pushed with budget {}, its attack config says {}",
                        attack.budget, config.budget
                    ));
                }
                (Some(_), None) => {
                    return Err("it was to be attacked, and holds no attack".into());
                }
                (None, Some(_)) => return Err("it holds an attack it was not to have".into()),
                _ => {}
            }
            for o in &robustness.suite {
                check(
                    &format!("suite field {}, mean actions", o.field),
                    &o.deterministic,
                    count,
                )?;
                check(
                    &format!("suite field {}, sampled", o.field),
                    &o.stochastic,
                    count,
                )?;
            }
            if let Some(attack) = &robustness.attack {
                for name in crate::attack::ATTACKERS {
                    check(&format!("attack `{name}`"), attack.outcomes(name), test)?;
                }
            }
        }
        Ok(())
    }
}

/// A job's scores over the held-out suite and under attack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobRobustness {
    /// The [`crate::Suite::fingerprint`] of the suite it was scored on (another
    /// suite makes the result stale).
    pub suite_fingerprint: String,
    /// One entry per field of the suite, in its order.
    pub suite: Vec<SuiteOutcomes>,
    /// How it was attacked (`None`: it was not).
    pub attack_config: Option<AttackConfig>,
    /// The attack's report.
    pub attack: Option<AttackReport>,
}

/// Reads a job's result, if it exists and is current for `profile`.
pub fn read_job_result(
    paths: &SweepPaths,
    profile: &Profile,
    job: &Job,
) -> Result<Option<JobResult>, String> {
    Ok(match job_status(paths, profile, job)? {
        JobStatus::Current(result) => Some(*result),
        JobStatus::Missing | JobStatus::Stale(_) => None,
    })
}

/// Where a job's result stands.
#[derive(Debug)]
pub enum JobStatus {
    /// There is none.
    Missing,
    /// There is one, made under other settings than the profile's: the
    /// message says which.
    Stale(String),
    /// There is a current one.
    Current(Box<JobResult>),
}

/// Reads a job's result and says whether it is current for `profile`, and
/// if not, why. A result the protocol cannot have made (hand-edited) is an
/// error.
pub fn job_status(paths: &SweepPaths, profile: &Profile, job: &Job) -> Result<JobStatus, String> {
    let path = paths.job_result(job);
    if !path.exists() {
        return Ok(JobStatus::Missing);
    }
    let text =
        disturbances::read_input_text(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let result: JobResult = serde_json::from_str(&text)
        .map_err(|e| format!("{}: corrupt job result ({e})", path.display()))?;
    let expected_config = if job.method.learns() && !job.method.is_imported() {
        let field = job_field(profile, job)?;
        Some(profile.train_config(job, field.as_ref()))
    } else {
        None
    };
    let settings = |r: &JobRobustness| (r.suite_fingerprint.clone(), r.attack_config.clone());
    let expected_robustness = robustness_settings(profile, job)?;
    let figure_count = profile.figure_starts.min(paper_test_starts().len());
    let evaluation_differences = match &result.evaluated {
        Some(stored) => stored.differences(&Evaluated::of(profile, job)?),
        None => Vec::new(),
    };
    let validation_count = profile.validation.count;
    let stale = if result.job != *job {
        Some(format!("it is the result of job {}", result.job))
    } else if let (Some(stored), Some(expected)) = (&result.config, &expected_config)
        && !stored.same_results(expected)
    {
        Some(format!(
            "its training settings differ from the profile's in {} (the result's against the profile's)",
            stored.result_differences(expected).join(", ")
        ))
    } else if result.config.is_some() != expected_config.is_some()
        || result.imported.is_some() != job.method.is_imported()
    {
        Some("it is not the result of a job of this method".to_owned())
    } else if let (Some(imported), Method::Authors(method)) = (&result.imported, &job.method)
        && imported.env != profile.authors_env(*method)
    {
        Some("its agent acted in another environment than the profile's `[env]`".to_owned())
    } else if result.robustness.as_ref().map(settings) != expected_robustness {
        Some(robustness_difference(
            result.robustness.as_ref().map(settings),
            expected_robustness,
        ))
    } else if !evaluation_differences.is_empty() {
        Some(format!(
            "it was scored under other settings than the profile's: {} (the result's against the profile's)",
            evaluation_differences.join(", ")
        ))
    } else if let Some(e) = result
        .evaluations
        .iter()
        .find(|e| e.validation_deterministic.lengths.len() != validation_count)
    {
        // What a result that does not record its settings still shows.
        Some(format!(
            "it was evaluated on {} validation starts, the profile's `[validation]` has {validation_count}",
            e.validation_deterministic.lengths.len()
        ))
    } else {
        result
            .evaluations
            .iter()
            .find(|e| e.figure_trajectories.len() != figure_count)
            .map(|e| {
                format!(
                    "it holds {} figure trajectories, the profile's `figure_starts` asks for {figure_count}",
                    e.figure_trajectories.len()
                )
            })
    };
    if let Some(reason) = stale {
        return Ok(JobStatus::Stale(format!("{}: {reason}", path.display())));
    }
    result
        .check(profile)
        .map_err(|e| format!("{}: {e} (hand-edited? rerun the job)", path.display()))?;
    Ok(JobStatus::Current(Box::new(result)))
}

/// What a job's robustness result must have been made under: the suite's
/// fingerprint and the attack config, for the jobs that score the suite.
/// Why a result's robustness settings (`stored`: its suite's fingerprint
/// and its attack) are not the profile's (`expected`), key by key where
/// the attack's differ.
fn robustness_difference(
    stored: Option<(String, Option<AttackConfig>)>,
    expected: Option<(String, Option<AttackConfig>)>,
) -> String {
    let (stored, expected) = match (stored, expected) {
        (None, None) => unreachable!("only differing settings are described"),
        (Some(_), None) => {
            return "it holds held-out suite scores that the profile no longer asks for (no `[robustness]`, or none for this job)".to_owned();
        }
        (None, Some(_)) => {
            return "it holds no held-out suite scores, which the profile's `[robustness]` asks for".to_owned();
        }
        (Some(stored), Some(expected)) => (stored, expected),
    };
    let mut reasons = Vec::new();
    if stored.0 != expected.0 {
        reasons.push(
            "it was scored on another held-out suite than the profile's `robustness.suite` (its fields or starts differ)"
                .to_owned(),
        );
    }
    match (&stored.1, &expected.1) {
        (Some(_), None) => reasons.push(
            "it was attacked, which the profile no longer asks for (`robustness.attack_seeds`)"
                .to_owned(),
        ),
        (None, Some(_)) => reasons.push(
            "it was not attacked, which the profile's `robustness.attack_seeds` asks for"
                .to_owned(),
        ),
        (Some(stored), Some(expected)) if stored != expected => {
            let as_json = |a: &AttackConfig| serde_json::to_value(a).expect("settings serialise");
            let mut keys = Vec::new();
            crate::training::json_differences(
                "robustness.attack",
                &as_json(stored),
                &as_json(expected),
                &mut keys,
            );
            reasons.push(format!(
                "it was attacked under other settings than the profile's: {} (the result's against the profile's)",
                keys.join(", ")
            ));
        }
        _ => {}
    }
    reasons.join("; ")
}

fn robustness_settings(
    profile: &Profile,
    job: &Job,
) -> Result<Option<(String, Option<AttackConfig>)>, String> {
    if !profile.scores_suite(job) {
        return Ok(None);
    }
    let suite = profile
        .suite()?
        .expect("a profile that scores the suite has one");
    Ok(Some((suite.fingerprint(), profile.attack_config(job))))
}
