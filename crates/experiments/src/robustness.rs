//! Robustness, measured: a vehicle scored over a held-out suite against the
//! oracle, and under attack.
//!
//! - [`score_suite`] runs a vehicle from the suite's starts under every one
//!   of its fields; [`oracle_suite`] plans the oracle's episodes from the
//!   same starts, the reference on every field.
//! - [`SuiteGaps`] turns the two into what a robustness table says: steps
//!   behind the oracle per field and on average, the worst field, the share
//!   of episodes that reach the goal.
//! - [`Robustness`] is the `[robustness]` section of a sweep profile: the
//!   suite, and how (and which seeds) to attack.

use std::path::PathBuf;

use dynamics::{EnvConfig, State};
use oracle::{Oracle, OracleOptions};
use serde::{Deserialize, Serialize};

use crate::agent_policy::EVAL_NOISE_SEED;
use crate::attack::{AttackConfig, Target};
use crate::eval::Outcomes;
use crate::eval::{PAPER_GAMMA, evaluate_untraced};
use crate::suite::Suite;

/// The `[robustness]` section of a profile.
///
/// ```toml
/// [robustness]
/// suite = "heldout.toml"           # beside the profile
/// attack_seeds = [0, 1, 2, 3, 4]   # the seeds whose agents are attacked
///
/// [robustness.attack]
/// budget = 0.5
/// iterations = 60
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robustness {
    /// The held-out suite's file, relative to the profile's folder.
    pub suite: PathBuf,
    /// The seeds of the learned methods whose agents are attacked (the
    /// baseline always is); absent means every seed.
    #[serde(default)]
    pub attack_seeds: Option<Vec<u64>>,
    /// How to attack (its seed is replaced by each job's).
    #[serde(default)]
    pub attack: AttackConfig,
}

/// A vehicle's outcomes on one field of a suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteOutcomes {
    /// The field's name in the suite.
    pub field: String,
    /// Acting with the policy's mean.
    pub deterministic: Outcomes,
    /// Sampling actions (the authors' protocol).
    pub stochastic: Outcomes,
}

/// Runs `target` from the suite's starts under each of its fields, with mean
/// and with sampled actions (the baseline has no noise: both are its one
/// run). `env` gives everything but the field (its memory flag must fit the
/// vehicle).
///
/// # Errors
/// If a rollout meets a non-finite number, naming the field and episode.
pub fn score_suite(
    target: Target<'_>,
    suite: &Suite,
    env: &EnvConfig,
) -> Result<Vec<SuiteOutcomes>, String> {
    let deterministic = suite_outcomes(target, suite, env, None)?;
    let stochastic = match target {
        Target::Baseline | Target::Compensator(_) | Target::Intercept(_) => deterministic.clone(),
        Target::Agent(_) => suite_outcomes(target, suite, env, Some(EVAL_NOISE_SEED))?,
    };
    Ok(suite
        .fields
        .iter()
        .zip(deterministic.into_iter().zip(stochastic))
        .map(|(field, (deterministic, stochastic))| SuiteOutcomes {
            field: field.name.clone(),
            deterministic,
            stochastic,
        })
        .collect())
}

/// Runs `target` from the suite's starts under each of its fields, in order:
/// with its mean action, or sampling with noise from `noise_seed` (afresh
/// for every field).
///
/// # Errors
/// If a rollout meets a non-finite number, naming the field and episode.
pub fn suite_outcomes(
    target: Target<'_>,
    suite: &Suite,
    env: &EnvConfig,
    noise_seed: Option<u64>,
) -> Result<Vec<Outcomes>, String> {
    let starts = suite.starts(env);
    suite
        .fields
        .iter()
        .map(|field| {
            let config = env.under(field.disturbance.clone());
            let mut policy = target.policy(noise_seed);
            evaluate_untraced(policy.as_mut(), None, &starts, &config, PAPER_GAMMA)
                .map(|episodes| Outcomes::of(&episodes))
                .map_err(|e| format!("suite field {}: {e}", field.name))
        })
        .collect()
}

/// The oracle's episodes from the suite's starts under each field, planned on
/// up to `threads` threads (fields are independent, so the result does not
/// depend on the number). `progress` advances by one per field.
pub fn oracle_suite(
    suite: &Suite,
    env: &EnvConfig,
    options: &OracleOptions,
    threads: usize,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Vec<Outcomes>, String> {
    let starts = suite.starts(env);
    let plan = |index: usize| -> Result<Outcomes, String> {
        let config = env.under(suite.fields[index].disturbance.clone());
        let oracle = Oracle::new(config, options.clone())
            .map_err(|e| format!("field `{}`: {e}", suite.fields[index].name))?;
        let plans = oracle.plan_all(&starts);
        if let Some(bar) = progress {
            bar.inc(1);
        }
        Ok(Outcomes {
            lengths: plans.iter().map(|p| p.steps).collect(),
            reached: plans.iter().map(|p| p.reached()).collect(),
        })
    };
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(vec![None; suite.fields.len()]);
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, suite.fields.len()) {
            scope.spawn(|| {
                loop {
                    let index = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if index >= suite.fields.len() {
                        break;
                    }
                    let outcome = plan(index);
                    results.lock().expect("no thread panicked")[index] = Some(outcome);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("no thread panicked")
        .into_iter()
        .map(|r| r.expect("every field was planned"))
        .collect()
}

/// A vehicle's gaps to the oracle over a suite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SuiteGaps {
    /// Per field, the vehicle's mean episode length minus the oracle's.
    pub per_field: Vec<f64>,
    /// Their mean: steps behind the oracle over the suite.
    pub mean: f64,
    /// The field with the largest gap (the first of ties) and its gap.
    pub worst: (usize, f64),
    /// The share of all the suite's episodes that reached the goal.
    pub success_rate: f64,
}

impl SuiteGaps {
    /// The gaps of `vehicle` (one entry per field) to `oracle` (the same
    /// fields, in order).
    ///
    /// # Panics
    /// If the two lists differ in length or are empty.
    pub fn of<'a>(
        vehicle: impl IntoIterator<Item = &'a Outcomes>,
        oracle: &[Outcomes],
    ) -> SuiteGaps {
        let vehicle: Vec<&Outcomes> = vehicle.into_iter().collect();
        assert!(
            vehicle.len() == oracle.len() && !oracle.is_empty(),
            "SuiteGaps::of: {} fields against the oracle's {}",
            vehicle.len(),
            oracle.len()
        );
        let per_field: Vec<f64> = vehicle
            .iter()
            .zip(oracle)
            .map(|(v, o)| v.mean_length() - o.mean_length())
            .collect();
        let mut worst = (0, per_field[0]);
        for (i, &gap) in per_field.iter().enumerate() {
            if gap > worst.1 {
                worst = (i, gap);
            }
        }
        let reached: usize = vehicle
            .iter()
            .map(|v| v.reached.iter().filter(|&&r| r).count())
            .sum();
        let episodes: usize = vehicle.iter().map(|v| v.reached.len()).sum();
        SuiteGaps {
            mean: per_field.iter().sum::<f64>() / per_field.len() as f64,
            per_field,
            worst,
            success_rate: reached as f64 / episodes as f64,
        }
    }
}

/// The starts of `suite` under `env`, checked to share none with the
/// paper's test starts or with `other` (a profile's validation starts).
pub fn disjoint_suite_starts(
    suite: &Suite,
    env: &EnvConfig,
    other: &[State],
) -> Result<Vec<State>, String> {
    let starts = suite.starts(env);
    let test = crate::starts::paper_test_starts();
    if let Some(shared) = starts
        .iter()
        .find(|s| test.contains(s) || other.contains(s))
    {
        return Err(format!(
            "suite `{}`: start {shared:?} is also a test or validation start: choose another `starts.seed`",
            suite.name
        ));
    }
    Ok(starts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcomes(lengths: &[u32]) -> Outcomes {
        Outcomes {
            lengths: lengths.to_vec(),
            reached: lengths.iter().map(|&l| l < 101).collect(),
        }
    }

    #[test]
    fn gaps_by_hand() {
        let vehicle = [
            outcomes(&[10, 20]),
            outcomes(&[101, 101]),
            outcomes(&[30, 30]),
        ];
        let oracle = [
            outcomes(&[10, 10]),
            outcomes(&[50, 101]),
            outcomes(&[30, 30]),
        ];
        let gaps = SuiteGaps::of(&vehicle, &oracle);
        assert_eq!(gaps.per_field, vec![5.0, 25.5, 0.0]);
        assert_eq!(gaps.mean, 30.5 / 3.0);
        assert_eq!(gaps.worst, (1, 25.5));
        assert_eq!(gaps.success_rate, 4.0 / 6.0);
    }
}
