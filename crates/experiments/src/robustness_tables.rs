//! The Robustness section of a sweep's results: every method over the
//! held-out suite against the oracle, and under attack, from the job results.

use std::fmt::Write as _;

use dynamics::FieldFamily;
use serde::Serialize;

use crate::attack::{ATTACKERS, AttackConfig};
use crate::authors::AuthorsMethod;
use crate::eval::Outcomes;
use crate::eval::{FieldModel, MeanStd, mean_of};
use crate::figures::{StripColumn, StripPanel, strip_plot_svg};
use crate::robustness::{SuiteGaps, SuiteOutcomes};
use crate::suite::Suite;
use crate::sweep::{JobResult, JobRobustness, Method, Profile};
use crate::tables::{Actions, markdown_cell};

/// One row of the robustness tables: a method, or PPO trained on one field.
struct MethodRow<'a> {
    /// How tables call it.
    title: String,
    /// How the figure calls it (short).
    short: String,
    method: Method,
    /// The field PPO was trained on.
    trained_on: Option<String>,
    /// Each seed's (or the one job's) robustness, with its seed.
    seeds: Vec<(Option<u64>, &'a JobRobustness)>,
}

/// A row's scores over the suite with one kind of actions.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteRow {
    /// How tables call the method.
    pub title: String,
    /// The method.
    pub method: Method,
    /// The field PPO was trained on.
    pub trained_on: Option<String>,
    /// Which actions.
    pub actions: Actions,
    /// The number of seeds (1 for the baseline and the oracle).
    pub seeds: usize,
    /// Steps behind the oracle averaged over the fields: mean over seeds ±
    /// std across seeds.
    pub behind_oracle: MeanStd,
    /// The field with the largest gap (mean over seeds), and that gap.
    pub worst_field: (String, f64),
    /// The share of all episodes that reached the goal (mean over seeds).
    pub success_rate: f64,
    /// The mean discounted return over the suite (mean over seeds).
    pub suite_return: f64,
    /// Steps behind the oracle per family, mean over seeds and fields.
    pub per_family: Vec<(String, f64)>,
    /// Steps behind the oracle per field, mean over seeds, in suite order.
    pub per_field: Vec<f64>,
}

/// A row's scores under attack (the attacked seeds only).
#[derive(Debug, Clone, Serialize)]
pub struct AttackRow {
    /// How tables call the method.
    pub title: String,
    /// The method.
    pub method: Method,
    /// The field PPO was trained on.
    pub trained_on: Option<String>,
    /// The seeds attacked.
    pub seeds: Vec<Option<u64>>,
    /// Mean over seeds of the vehicle's mean discounted return under each
    /// attacker of [`ATTACKERS`], in that order.
    pub by_attacker: Vec<(String, f64)>,
    /// Each seed's worst case (its lowest mean return over the attackers):
    /// mean ± std across seeds.
    pub worst_case: MeanStd,
    /// The seeds whose trained attacker hurt at least as much as the analytic one.
    pub trained_learnt: usize,
    /// The seeds whose trained attacker is the analytic one it starts as
    /// ([`crate::AttackReport::kept_analytic`]).
    pub kept_analytic: usize,
}

/// Every job result that scored the suite, arranged by method.
pub struct RobustnessResults<'a> {
    suite: Suite,
    config: AttackConfig,
    rows: Vec<MethodRow<'a>>,
    oracle: &'a JobRobustness,
}

impl<'a> RobustnessResults<'a> {
    /// Arranges `results` for `profile`'s robustness tables; `None` if the
    /// profile has no `[robustness]` section.
    pub fn new(
        profile: &Profile,
        results: &'a [JobResult],
    ) -> Result<Option<RobustnessResults<'a>>, String> {
        let Some(robustness) = &profile.robustness else {
            return Ok(None);
        };
        let suite = profile
            .suite()?
            .expect("a profile with robustness has a suite");
        let fingerprint = suite.fingerprint();
        let scored: Vec<&JobResult> = results.iter().filter(|r| r.robustness.is_some()).collect();
        for result in &scored {
            let robustness = result.robustness.as_ref().expect("filtered");
            if robustness.suite_fingerprint != fingerprint
                || robustness.suite.len() != suite.fields.len()
                || robustness
                    .suite
                    .iter()
                    .zip(&suite.fields)
                    .any(|(o, f)| o.field != f.name)
            {
                return Err(format!(
                    "job {}: scored on another suite than {}: run the sweep again",
                    result.job,
                    robustness_path(profile)
                ));
            }
        }
        let find = |method: &Method,
                    trained_on: Option<&str>|
         -> Vec<(Option<u64>, &'a JobRobustness)> {
            scored
                .iter()
                .filter(|r| r.job.method == *method && r.job.disturbance.as_deref() == trained_on)
                .map(|r| (r.job.seed, r.robustness.as_ref().expect("filtered")))
                .collect()
        };
        let oracle = find(&Method::Oracle, None)
            .first()
            .map(|(_, r)| *r)
            .ok_or("no oracle result over the suite: run the sweep first")?;
        let mut rows = Vec::new();
        for method in &profile.methods {
            let mut push = |title: String, short: String, trained_on: Option<String>| {
                let seeds = find(method, trained_on.as_deref());
                rows.push(MethodRow {
                    title,
                    short,
                    method: method.clone(),
                    trained_on,
                    seeds,
                });
            };
            match method {
                Method::Ppo => {
                    for (label, _) in profile.fields()? {
                        push(
                            format!("PPO trained on {label}"),
                            format!("PPO: {label}"),
                            Some(label),
                        );
                    }
                }
                Method::RobustMemory => push(method.title().into(), "Robust, memory".into(), None),
                Method::Robust => push(method.title().into(), "Robust".into(), None),
                Method::Variant(name) => push(
                    profile.title(method),
                    profile.variants[name]
                        .short
                        .clone()
                        .unwrap_or_else(|| name.clone()),
                    None,
                ),
                Method::Authors(AuthorsMethod::Ppo) => {
                    for (label, _) in profile.fields()? {
                        push(
                            format!("Authors' PPO trained on {label} (released)"),
                            format!("Authors' PPO: {label}"),
                            Some(label),
                        );
                    }
                }
                Method::Authors(AuthorsMethod::RobustMemory) => push(
                    method.title().into(),
                    "Authors' robust, memory".into(),
                    None,
                ),
                Method::Authors(AuthorsMethod::Robust) => {
                    push(method.title().into(), "Authors' robust".into(), None)
                }
                Method::Baseline => push(method.title().into(), "Baseline".into(), None),
                Method::Compensator => push(method.title().into(), "Compensator".into(), None),
                Method::Intercept(model) => {
                    let short = match model {
                        FieldModel::Uniform => "Intercept",
                        FieldModel::AlongPath => "Intercept, path",
                        FieldModel::IdentifiedSwirl => "Intercept, swirl",
                        FieldModel::IdentifiedSwirlTurning => "Intercept, swirl, turning",
                    };
                    push(method.title().into(), short.into(), None)
                }
                Method::Oracle => {}
            }
        }
        if let Some(row) = rows.iter().find(|r| r.seeds.is_empty()) {
            return Err(format!(
                "no results over the suite for {}: run the sweep first",
                row.title
            ));
        }
        Ok(Some(RobustnessResults {
            suite,
            config: robustness.attack.clone(),
            rows,
            oracle,
        }))
    }

    fn oracle_outcomes(&self) -> Vec<Outcomes> {
        self.oracle
            .suite
            .iter()
            .map(|o| o.deterministic.clone())
            .collect()
    }

    /// The suite rows with `actions`, the oracle last.
    pub fn suite_rows(&self, actions: Actions) -> Vec<SuiteRow> {
        let oracle = self.oracle_outcomes();
        let pick = |o: &'a SuiteOutcomes| match actions {
            Actions::Deterministic => &o.deterministic,
            Actions::Stochastic => &o.stochastic,
        };
        let mut rows: Vec<SuiteRow> =
            self.rows
                .iter()
                .map(|row| {
                    let per_seed: Vec<SuiteGaps> = row
                        .seeds
                        .iter()
                        .map(|(_, r)| SuiteGaps::of(r.suite.iter().map(pick), &oracle))
                        .collect();
                    let suite_return =
                        mean_of(row.seeds.iter().map(|(_, r)| {
                            mean_of(r.suite.iter().map(|o| pick(o).mean_discounted()))
                        }));
                    self.summarise(row, actions, &per_seed, suite_return)
                })
                .collect();
        let oracle_gaps = [SuiteGaps::of(&oracle, &oracle)];
        let oracle_row = MethodRow {
            title: Method::Oracle.title().into(),
            short: "Oracle".into(),
            method: Method::Oracle,
            trained_on: None,
            seeds: Vec::new(),
        };
        let oracle_return = mean_of(oracle.iter().map(Outcomes::mean_discounted));
        rows.push(self.summarise(&oracle_row, actions, &oracle_gaps, oracle_return));
        rows
    }

    fn summarise(
        &self,
        row: &MethodRow<'_>,
        actions: Actions,
        per_seed: &[SuiteGaps],
        suite_return: f64,
    ) -> SuiteRow {
        let fields = &self.suite.fields;
        let per_field: Vec<f64> = (0..fields.len())
            .map(|i| mean_of(per_seed.iter().map(|g| g.per_field[i])))
            .collect();
        let mut worst = 0;
        for (i, &gap) in per_field.iter().enumerate() {
            if gap > per_field[worst] {
                worst = i;
            }
        }
        let per_family = families_of(&self.suite)
            .into_iter()
            .map(|family| {
                let gaps = fields
                    .iter()
                    .zip(&per_field)
                    .filter(|(f, _)| f.family() == family)
                    .map(|(_, &g)| g);
                (family.to_owned(), mean_of(gaps))
            })
            .collect();
        SuiteRow {
            title: row.title.clone(),
            method: row.method.clone(),
            trained_on: row.trained_on.clone(),
            actions,
            seeds: per_seed.len(),
            behind_oracle: MeanStd::of(per_seed.iter().map(|g| g.mean)),
            worst_field: (fields[worst].name.clone(), per_field[worst]),
            success_rate: mean_of(per_seed.iter().map(|g| g.success_rate)),
            suite_return,
            per_family,
            per_field,
        }
    }

    /// The attack rows of the methods with attacked seeds.
    pub fn attack_rows(&self) -> Vec<AttackRow> {
        self.rows
            .iter()
            .filter_map(|row| {
                let attacked: Vec<(Option<u64>, &crate::attack::AttackReport)> = row
                    .seeds
                    .iter()
                    .filter_map(|(seed, r)| r.attack.as_ref().map(|a| (*seed, a)))
                    .collect();
                (!attacked.is_empty()).then(|| AttackRow {
                    title: row.title.clone(),
                    method: row.method.clone(),
                    trained_on: row.trained_on.clone(),
                    seeds: attacked.iter().map(|(s, _)| *s).collect(),
                    by_attacker: ATTACKERS
                        .iter()
                        .map(|&name| {
                            (
                                name.to_owned(),
                                mean_of(attacked.iter().map(|(_, a)| a.mean_return(name))),
                            )
                        })
                        .collect(),
                    worst_case: MeanStd::of(attacked.iter().map(|(_, a)| a.worst().1)),
                    trained_learnt: attacked.iter().filter(|(_, a)| a.trained_learnt()).count(),
                    kept_analytic: attacked.iter().filter(|(_, a)| a.kept_analytic()).count(),
                })
            })
            .collect()
    }

    /// The Robustness section of the results README.
    pub fn markdown(&self, profile: &Profile) -> String {
        let oracle = self.oracle_outcomes();
        let oracle_reach = SuiteGaps::of(&oracle, &oracle).success_rate;
        let families = families_of(&self.suite);
        let count = |family: &str| {
            self.suite
                .fields
                .iter()
                .filter(|f| f.family() == family)
                .count()
        };
        let composition: Vec<String> = families
            .iter()
            .map(|f| format!("{} {f}", count(f)))
            .collect();
        let mut text = format!(
            "## Robustness\n\nThe held-out suite `{name}` ({path}): {n} fields ({composition}), {trained}, each scored on {starts} fresh starts (seed {seed}) drawn from the start distribution, disjoint from the test and validation starts. The oracle, which knows each field, reaches the goal in {reach:.1} % of these episodes. \"Behind oracle\": a field's mean episode length minus the oracle's, averaged over the fields; mean over seeds ± std across seeds. \"Worst field\": the field with the largest gap (mean over seeds). \"Reached\": the share of all episodes that reach the goal. \"Suite return\": the mean discounted return over the fields.\n",
            name = self.suite.name,
            path = robustness_path(profile),
            n = self.suite.fields.len(),
            composition = composition.join(", "),
            trained = trained_on_text(&self.suite, profile),
            starts = self.suite.starts.count,
            seed = self.suite.starts.seed,
            reach = 100.0 * oracle_reach,
        );
        for actions in [Actions::Deterministic, Actions::Stochastic] {
            let rows = self.suite_rows(actions);
            let _ = write!(
                text,
                "\n### Held-out suite, {}\n\n| method | seeds | behind oracle | worst field | reached | suite return |\n|---|---|---|---|---|---|\n",
                match actions {
                    Actions::Deterministic => "mean actions",
                    Actions::Stochastic => "sampled actions",
                }
            );
            for row in &rows {
                let behind = if row.seeds > 1 {
                    format!(
                        "{:+.2} ± {:.2}",
                        row.behind_oracle.mean, row.behind_oracle.std
                    )
                } else {
                    format!("{:+.2}", row.behind_oracle.mean)
                };
                let worst = if row.method == Method::Oracle {
                    String::new()
                } else {
                    format!(
                        "{} ({:+.1})",
                        markdown_cell(&row.worst_field.0),
                        row.worst_field.1
                    )
                };
                let _ = writeln!(
                    text,
                    "| {} | {} | {behind} | {worst} | {:.1} % | {:.2} |",
                    markdown_cell(&row.title),
                    row.seeds,
                    100.0 * row.success_rate,
                    row.suite_return
                );
            }
            if actions == Actions::Deterministic {
                text.push_str(&ranking(&rows));
            }
        }
        let rows = self.suite_rows(Actions::Deterministic);
        let _ = write!(
            text,
            "\n### Behind the oracle per family, mean actions\n\n| method | {} |\n|---|{}\n",
            families.join(" | "),
            "---|".repeat(families.len())
        );
        for row in rows.iter().filter(|r| r.method != Method::Oracle) {
            let cells: Vec<String> = row
                .per_family
                .iter()
                .map(|(_, g)| format!("{g:+.2}"))
                .collect();
            let _ = writeln!(
                text,
                "| {} | {} |",
                markdown_cell(&row.title),
                cells.join(" | ")
            );
        }
        let attacks = self.attack_rows();
        if !attacks.is_empty() {
            let _ = write!(
                text,
                "\n### Under attack\n\nDiscounted return on the paper's 100 test starts when every step adds a push of length {budget} ({whose}; the thrust is 1), {vehicle} actions: no push; a push in a uniformly random direction every step; the analytic attacker (straight away from the goal); and an attacker trained against the frozen vehicle by PPO ({iterations} iterations, no entropy bonus, an angle from the away-from-goal direction, starting as the analytic attacker; the iterate most harmful on {validation} validation starts of its own is kept if it beats the analytic attack there by more than two standard errors). \"Worst case\": each seed's lowest return over the four, mean ± population std across the attacked seeds (none with one). \"Trained ≥ analytic\": seeds whose trained attacker cost the vehicle at least as many steps as the analytic one; \"kept the analytic\": seeds whose trained attacker is the analytic attack it started as (no iterate beat it on the validation starts), for which that holds trivially.\n\n| method | attacked seeds | none | random | analytic | trained | worst case | trained ≥ analytic | kept the analytic |\n|---|---|---|---|---|---|---|---|---|\n",
                budget = self.config.budget,
                whose = if self.config.budget == dynamics::NATURE_LIMIT {
                    "the paper's nature's".to_owned()
                } else {
                    format!("the paper's nature pushes {}", dynamics::NATURE_LIMIT)
                },
                vehicle = if self.config.vehicle_stochastic {
                    "sampled"
                } else {
                    "mean"
                },
                iterations = self.config.iterations,
                validation = self.config.validation_starts,
            );
            for row in &attacks {
                let seeds: Vec<String> = row
                    .seeds
                    .iter()
                    .map(|s| s.map_or("-".into(), |s| s.to_string()))
                    .collect();
                let cells: Vec<String> = row
                    .by_attacker
                    .iter()
                    .map(|(_, r)| format!("{r:.2}"))
                    .collect();
                let worst = if row.seeds.len() > 1 {
                    format!("{:.2} ± {:.2}", row.worst_case.mean, row.worst_case.std)
                } else {
                    format!("{:.2}", row.worst_case.mean)
                };
                let _ = writeln!(
                    text,
                    "| {} | {} | {} | {worst} | {}/{} | {}/{} |",
                    markdown_cell(&row.title),
                    seeds.join(", "),
                    cells.join(" | "),
                    row.trained_learnt,
                    row.seeds.len(),
                    row.kept_analytic,
                    row.seeds.len()
                );
            }
        }
        // A method none of whose seeds is attacked has no row above: say so,
        // rather than leave it out unnoticed.
        let unattacked: Vec<String> = self
            .rows
            .iter()
            .filter(|row| {
                !attacks
                    .iter()
                    .any(|a| a.method == row.method && a.trained_on == row.trained_on)
            })
            .map(|row| markdown_cell(&row.title))
            .collect();
        if !unattacked.is_empty() {
            if attacks.is_empty() {
                text.push_str("\n### Under attack\n\nNo method is attacked.\n");
            }
            let _ = write!(
                text,
                "\nNot attacked, as `robustness.attack_seeds` lists none of their seeds: {}.\n",
                unattacked.join("; ")
            );
        }
        text
    }

    /// Every row of both suite tables and the attack table, as CSV.
    pub fn csv(&self) -> String {
        let attacks = self.attack_rows();
        let mut writer = csv::Writer::from_writer(Vec::new());
        let families: Vec<String> = self
            .suite_rows(Actions::Deterministic)
            .first()
            .map(|r| {
                r.per_family
                    .iter()
                    .map(|(f, _)| format!("behind_{f}"))
                    .collect()
            })
            .unwrap_or_default();
        let mut header: Vec<String> = [
            "method",
            "trained_on",
            "actions",
            "seeds",
            "behind_oracle_mean",
            "behind_oracle_std",
            "worst_field",
            "worst_field_gap",
            "success_rate",
            "suite_return",
        ]
        .map(String::from)
        .to_vec();
        header.extend(families);
        header.extend(ATTACKERS.iter().map(|a| format!("attack_{a}")));
        header.extend(
            [
                "worst_case_mean",
                "worst_case_std",
                "attacked_seeds",
                "trained_learnt",
                "kept_analytic",
            ]
            .map(String::from),
        );
        writer.write_record(&header).expect("writing to memory");
        for actions in [Actions::Deterministic, Actions::Stochastic] {
            for row in self.suite_rows(actions) {
                let mut record = vec![
                    row.method.name().to_owned(),
                    row.trained_on.clone().unwrap_or_default(),
                    format!("{actions:?}").to_lowercase(),
                    row.seeds.to_string(),
                    format!("{:?}", row.behind_oracle.mean),
                    format!("{:?}", row.behind_oracle.std),
                    row.worst_field.0.clone(),
                    format!("{:?}", row.worst_field.1),
                    format!("{:?}", row.success_rate),
                    format!("{:?}", row.suite_return),
                ];
                record.extend(row.per_family.iter().map(|(_, g)| format!("{g:?}")));
                let attack = attacks.iter().find(|a| {
                    actions == Actions::Deterministic
                        && a.method == row.method
                        && a.trained_on == row.trained_on
                });
                match attack {
                    Some(a) => {
                        record.extend(a.by_attacker.iter().map(|(_, r)| format!("{r:?}")));
                        record.push(format!("{:?}", a.worst_case.mean));
                        record.push(format!("{:?}", a.worst_case.std));
                        record.push(a.seeds.len().to_string());
                        record.push(a.trained_learnt.to_string());
                        record.push(a.kept_analytic.to_string());
                    }
                    None => record.extend(std::iter::repeat_n(String::new(), ATTACKERS.len() + 5)),
                }
                writer.write_record(&record).expect("writing to memory");
            }
        }
        String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
    }

    /// Per method, actions and field: steps behind the oracle and the share
    /// that reached the goal, mean over seeds, as CSV.
    pub fn fields_csv(&self) -> String {
        let oracle = self.oracle_outcomes();
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer
            .write_record([
                "method",
                "trained_on",
                "actions",
                "field",
                "family",
                "behind_oracle",
                "success_rate",
                "oracle_success_rate",
                "oracle_mean_length",
            ])
            .expect("writing to memory");
        for actions in [Actions::Deterministic, Actions::Stochastic] {
            for (row, summary) in self.rows.iter().zip(self.suite_rows(actions)) {
                for (i, field) in self.suite.fields.iter().enumerate() {
                    let reached = mean_of(row.seeds.iter().map(|(_, r)| {
                        let o = &r.suite[i];
                        match actions {
                            Actions::Deterministic => o.deterministic.success_rate(),
                            Actions::Stochastic => o.stochastic.success_rate(),
                        }
                    }));
                    writer
                        .write_record([
                            row.method.name().to_owned(),
                            row.trained_on.clone().unwrap_or_default(),
                            format!("{actions:?}").to_lowercase(),
                            field.name.clone(),
                            field.family().to_owned(),
                            format!("{:?}", summary.per_field[i]),
                            format!("{reached:?}"),
                            format!("{:?}", oracle[i].success_rate()),
                            format!("{:?}", oracle[i].mean_length()),
                        ])
                        .expect("writing to memory");
                }
            }
        }
        String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
    }

    /// The suite and attack rows as JSON.
    pub fn json(&self) -> String {
        #[derive(Serialize)]
        struct Document<'r> {
            suite: &'r str,
            fields: Vec<(&'r str, &'r str)>,
            mean_actions: Vec<SuiteRow>,
            sampled_actions: Vec<SuiteRow>,
            attack: Vec<AttackRow>,
        }
        let document = Document {
            suite: &self.suite.name,
            fields: self
                .suite
                .fields
                .iter()
                .map(|f| (f.name.as_str(), f.family()))
                .collect(),
            mean_actions: self.suite_rows(Actions::Deterministic),
            sampled_actions: self.suite_rows(Actions::Stochastic),
            attack: self.attack_rows(),
        };
        serde_json::to_string_pretty(&document).expect("rows serialise") + "\n"
    }

    /// The figure: per method, steps behind the oracle on every held-out
    /// field (mean over seeds), one panel per kind of actions.
    pub fn figure(&self) -> String {
        let shorts: Vec<String> = self
            .rows
            .iter()
            .map(|r| r.short.clone())
            .chain(std::iter::once("Oracle".to_owned()))
            .collect();
        let panels: Vec<StripPanel> = [Actions::Deterministic, Actions::Stochastic]
            .into_iter()
            .map(|actions| StripPanel {
                title: format!(
                    "Held-out suite `{}`: {} actions",
                    self.suite.name,
                    match actions {
                        Actions::Deterministic => "mean",
                        Actions::Stochastic => "sampled",
                    }
                ),
                y_label: "steps behind the oracle".into(),
                columns: self
                    .suite_rows(actions)
                    .iter()
                    .zip(&shorts)
                    .map(|(row, short)| StripColumn {
                        label: short.clone(),
                        points: self
                            .suite
                            .fields
                            .iter()
                            .zip(&row.per_field)
                            .map(|(f, &g)| (f.family().to_owned(), g))
                            .collect(),
                    })
                    .collect(),
            })
            .collect();
        strip_plot_svg(&panels)
    }
}

/// The methods ranked by steps behind the oracle, as a sentence.
fn ranking(rows: &[SuiteRow]) -> String {
    let mut ranked: Vec<&SuiteRow> = rows.iter().filter(|r| r.method != Method::Oracle).collect();
    ranked.sort_by(|a, b| a.behind_oracle.mean.total_cmp(&b.behind_oracle.mean));
    let order: Vec<String> = ranked
        .iter()
        .map(|r| format!("{} ({:+.2})", r.title, r.behind_oracle.mean))
        .collect();
    format!("\nClosest to the oracle first: {}.\n", order.join(", "))
}

/// The families of a suite's fields, in [`FieldFamily::ALL`]'s order, then
/// `"other"` if a field is of none (a zero field, say).
fn families_of(suite: &Suite) -> Vec<&'static str> {
    FieldFamily::ALL
        .iter()
        .map(|f| f.name())
        .chain(["other"])
        .filter(|name| suite.fields.iter().any(|f| f.family() == *name))
        .collect()
}

/// Whether the profile trains on fields of the suite, as words: "none of
/// them trained on", or which are (a learned method trains on each of the
/// profile's `disturbances`; on those its rows are not held out).
fn trained_on_text(suite: &Suite, profile: &Profile) -> String {
    let trained: Vec<&str> = if profile.methods.iter().any(Method::learns) {
        let fields = profile.fields().unwrap_or_default();
        suite
            .fields
            .iter()
            .filter(|s| fields.iter().any(|(_, f)| *f == s.disturbance))
            .map(|s| s.name.as_str())
            .collect()
    } else {
        Vec::new()
    };
    match trained.as_slice() {
        [] => "none of them trained on".to_owned(),
        names => format!(
            "{} of them also trained on by this profile's learned methods ({}: there they are not held out)",
            names.len(),
            names
                .iter()
                .map(|n| format!("`{}`", markdown_cell(n)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The suite's path as the profile names it.
fn robustness_path(profile: &Profile) -> String {
    profile
        .robustness
        .as_ref()
        .map_or(String::new(), |r| r.suite.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::suite::{SuiteField, SuiteStarts};
    use disturbances::Field;

    fn suite(fields: Vec<(&str, Field)>) -> Suite {
        Suite {
            name: "s".into(),
            generator: None,
            starts: SuiteStarts { count: 2, seed: 1 },
            fields: fields
                .into_iter()
                .map(|(name, disturbance)| SuiteField {
                    name: name.into(),
                    disturbance,
                })
                .collect(),
        }
    }

    fn profile(dir: &std::path::Path, disturbances: &str, methods: &str) -> Profile {
        let text = format!(
            "name = \"p\"\nseeds = [0]\ndisturbances = {disturbances}\nmethods = {methods}\n\
             checkpoint_every = 1\nfigure_starts = 1\n[validation]\ncount = 2\nseed = 3\n\
             [ppo]\niterations = 1\n"
        );
        Profile::parse(&text, "p", dir).unwrap()
    }

    #[test]
    fn fields_trained_on_are_named_and_fields_of_no_family_counted() {
        let dir = crate::temp_dir::TempDir::new("experiments-trained-on");
        std::fs::write(
            dir.join("mine.toml"),
            "kind = \"swirl\"\nb = 0.7\nx0 = 1.0\ny0 = -2.0\n",
        )
        .unwrap();
        let held_out = suite(vec![
            ("calm", Field::Zero),
            (
                "twin",
                Field::Swirl {
                    b: 0.7,
                    x0: 1.0,
                    y0: -2.0,
                },
            ),
            (
                "other-swirl",
                Field::Swirl {
                    b: 0.7,
                    x0: 1.0,
                    y0: 2.0,
                },
            ),
        ]);
        // The profile trains on two of the suite's fields, by name and by
        // file: "none of them trained on" was printed whatever they were.
        let training = profile(&dir, "[\"zero\", \"mine.toml\", \"swirl\"]", "[\"ppo\"]");
        assert_eq!(
            trained_on_text(&held_out, &training),
            "2 of them also trained on by this profile's learned methods (`calm`, `twin`: there they are not held out)"
        );
        // Nothing learned, nothing trained on.
        let fixed = profile(&dir, "[\"zero\", \"mine.toml\"]", "[\"baseline\"]");
        assert_eq!(
            trained_on_text(&held_out, &fixed),
            "none of them trained on"
        );
        let elsewhere = profile(&dir, "[\"swirl\"]", "[\"ppo\"]");
        assert_eq!(
            trained_on_text(&held_out, &elsewhere),
            "none of them trained on"
        );
        // The zero field is of no family: counted as "other", where it was
        // left out of the suite's composition and its per-family table.
        assert_eq!(families_of(&held_out), ["swirl", "other"]);
    }
}
