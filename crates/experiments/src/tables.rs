//! Table 1 and its honest counterpart, from the job results of a sweep, with
//! Figure 1 and the learning curves.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use crate::eval::Outcomes;
use crate::eval::{MeanStd, mean_of};
use crate::figures::{
    CurvePanel, Figure1Panel, MethodTrajectories, band, figure1_svg, learning_curves_svg,
};
use crate::robustness_tables::RobustnessResults;
use crate::sweep::{JobEvaluation, JobResult, Method, Profile};
use crate::training::{Algo, paper_fields};
use dynamics::EnvConfig;

/// The paper's Table 1, best seed (best three seeds), discounted return on
/// the authors' test starts with sampled actions: rows swirl, vertical
/// current, horizontal current, constant; columns PPO, robust with memory,
/// robust without memory, baseline.
pub const PAPER_TABLE_1: [(&str, [&str; 4]); 4] = [
    (
        "swirl",
        [
            "-64.93 ± 23.4 (-71.04 ± 26.3)",
            "-69.19 ± 25.0 (-69.67 ± 25.2)",
            "-75.84 ± 25.5 (-82.36 ± 24.4)",
            "-79.11 ± 25.2",
        ],
    ),
    (
        "current_v",
        [
            "-62.30 ± 22.5 (-67.24 ± 25.4)",
            "-70.44 ± 24.9 (-71.24 ± 24.9)",
            "-66.08 ± 23.7 (-76.41 ± 26.0)",
            "-68.90 ± 23.6",
        ],
    ),
    (
        "current_h",
        [
            "-61.61 ± 23.2 (-64.37 ± 24.4)",
            "-66.41 ± 25.0 (-67.35 ± 25.1)",
            "-71.07 ± 25.1 (-78.30 ± 25.6)",
            "-69.04 ± 24.9",
        ],
    ),
    (
        "constant",
        [
            "-58.09 ± 18.6 (-73.79 ± 25.9)",
            "-62.37 ± 21.8 (-63.56 ± 22.3)",
            "-61.81 ± 20.3 (-74.12 ± 25.5)",
            "-59.07 ± 17.6",
        ],
    ),
];

/// Which actions an evaluation used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Actions {
    /// The policy's mean.
    Deterministic,
    /// Samples from the policy.
    Stochastic,
}

impl Actions {
    fn test(self, eval: &JobEvaluation) -> &Outcomes {
        match self {
            Actions::Deterministic => &eval.test_deterministic,
            Actions::Stochastic => &eval.test_stochastic,
        }
    }

    fn validation(self, eval: &JobEvaluation) -> &Outcomes {
        match self {
            Actions::Deterministic => &eval.validation_deterministic,
            Actions::Stochastic => &eval.validation_stochastic,
        }
    }
}

/// One seed's evaluation of a method under a disturbance.
#[derive(Debug, Clone)]
pub struct SeedOutcome<'a> {
    /// The seed (`None` for the baseline and the oracle).
    pub seed: Option<u64>,
    /// Its evaluation.
    pub evaluation: &'a JobEvaluation,
}

/// The paper's protocol for one method and disturbance: the best seed chosen
/// on the test starts by discounted mean, and the best three by undiscounted
/// mean with their episodes pooled (the authors' `main.py`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperCell {
    /// The best seed's discounted mean ± std over its episodes.
    pub best: MeanStd,
    /// The best seed.
    pub best_seed: Option<u64>,
    /// The three best seeds' pooled discounted mean ± std (absent with fewer
    /// than three seeds).
    pub best_three: Option<MeanStd>,
}

/// The honest protocol for one method and disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HonestCell {
    /// The number of seeds.
    pub seeds: usize,
    /// The mean over seeds of each seed's discounted test mean, ± the
    /// (population) std of those means across seeds.
    pub across_seeds: MeanStd,
    /// The mean over seeds of the undiscounted test mean.
    pub undiscounted: f64,
    /// The mean over seeds of the success rate.
    pub success_rate: f64,
    /// The seed with the best discounted mean on the validation starts.
    pub validation_best_seed: Option<u64>,
    /// That seed's discounted mean ± std on the test starts.
    pub validation_best: MeanStd,
    /// The number of seeds whose discounted test mean beats the baseline's.
    pub seeds_beating_baseline: Option<usize>,
    /// The mean episode length minus the oracle's, in steps (over all seeds).
    pub steps_behind_oracle: Option<f64>,
}

/// The paper's protocol on `seeds` (at least one).
pub fn paper_cell(seeds: &[SeedOutcome<'_>], actions: Actions) -> PaperCell {
    let discounted_means: Vec<f64> = seeds
        .iter()
        .map(|s| mean_of(actions.test(s.evaluation).discounted()))
        .collect();
    let best = argmax(&discounted_means);
    let best_three = (seeds.len() >= 3).then(|| {
        let undiscounted_means: Vec<f64> = seeds
            .iter()
            .map(|s| mean_of(actions.test(s.evaluation).undiscounted()))
            .collect();
        // The three highest undiscounted means (ties keep the earlier seed).
        let mut order: Vec<usize> = (0..seeds.len()).collect();
        order.sort_by(|&a, &b| {
            undiscounted_means[b]
                .total_cmp(&undiscounted_means[a])
                .then(a.cmp(&b))
        });
        MeanStd::of(
            order[..3]
                .iter()
                .flat_map(|&i| actions.test(seeds[i].evaluation).discounted()),
        )
    });
    PaperCell {
        best: MeanStd::of(actions.test(seeds[best].evaluation).discounted()),
        best_seed: seeds[best].seed,
        best_three,
    }
}

/// The index of the largest value (the first of ties).
fn argmax(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = i;
        }
    }
    best
}

/// The honest protocol on `seeds`, against the baseline's and the oracle's
/// outcomes under the same disturbance when known.
pub fn honest_cell(
    seeds: &[SeedOutcome<'_>],
    actions: Actions,
    baseline: Option<&Outcomes>,
    oracle: Option<&Outcomes>,
) -> HonestCell {
    let test_means: Vec<f64> = seeds
        .iter()
        .map(|s| mean_of(actions.test(s.evaluation).discounted()))
        .collect();
    let validation_means: Vec<f64> = seeds
        .iter()
        .map(|s| mean_of(actions.validation(s.evaluation).discounted()))
        .collect();
    let best = argmax(&validation_means);
    let lengths: Vec<f64> = seeds
        .iter()
        .flat_map(|s| {
            actions
                .test(s.evaluation)
                .lengths
                .iter()
                .map(|&l| f64::from(l))
        })
        .collect();
    HonestCell {
        seeds: seeds.len(),
        across_seeds: MeanStd::of(test_means.iter().copied()),
        undiscounted: mean_of(
            seeds
                .iter()
                .map(|s| mean_of(actions.test(s.evaluation).undiscounted()))
                .collect::<Vec<_>>(),
        ),
        success_rate: mean_of(
            seeds
                .iter()
                .map(|s| actions.test(s.evaluation).success_rate())
                .collect::<Vec<_>>(),
        ),
        validation_best_seed: seeds[best].seed,
        validation_best: MeanStd::of(actions.test(seeds[best].evaluation).discounted()),
        seeds_beating_baseline: baseline.map(|b| {
            let baseline_mean = mean_of(b.discounted());
            test_means.iter().filter(|&&m| m > baseline_mean).count()
        }),
        steps_behind_oracle: oracle.map(|o| {
            mean_of(&lengths) - mean_of(o.lengths.iter().map(|&l| f64::from(l)).collect::<Vec<_>>())
        }),
    }
}

/// The training curves of every seed, by method and (for PPO) disturbance.
type Curves<'a> = BTreeMap<(Method, Option<String>), Vec<&'a [Option<f64>]>>;

/// Every job result of a sweep, indexed by method and disturbance.
pub struct SweepResults<'a> {
    profile: &'a Profile,
    by_cell: BTreeMap<(Method, String), Vec<SeedOutcome<'a>>>,
    curves: Curves<'a>,
}

impl<'a> SweepResults<'a> {
    /// Indexes `results`; every cell the profile names must have at least one.
    pub fn new(profile: &'a Profile, results: &'a [JobResult]) -> Result<SweepResults<'a>, String> {
        let mut by_cell: BTreeMap<(Method, String), Vec<SeedOutcome<'a>>> = BTreeMap::new();
        let mut curves: Curves<'a> = BTreeMap::new();
        for result in results {
            for evaluation in &result.evaluations {
                by_cell
                    .entry((result.job.method.clone(), evaluation.disturbance.clone()))
                    .or_default()
                    .push(SeedOutcome {
                        seed: result.job.seed,
                        evaluation,
                    });
            }
            if result.job.method.learns() && !result.job.method.is_imported() {
                curves
                    .entry((result.job.method.clone(), result.job.disturbance.clone()))
                    .or_default()
                    .push(&result.curve);
            }
        }
        let labels: Vec<String> = profile.fields()?.into_iter().map(|(l, _)| l).collect();
        for method in &profile.methods {
            for label in &labels {
                if !by_cell.contains_key(&(method.clone(), label.clone())) {
                    return Err(format!(
                        "no results for {} under {label}: run the sweep first",
                        method.name()
                    ));
                }
            }
        }
        Ok(SweepResults {
            profile,
            by_cell,
            curves,
        })
    }

    fn labels(&self) -> Vec<String> {
        self.profile
            .fields()
            .expect("validated")
            .into_iter()
            .map(|(l, _)| l)
            .collect()
    }

    fn cell(&self, method: &Method, label: &str) -> &[SeedOutcome<'a>] {
        &self.by_cell[&(method.clone(), label.to_owned())]
    }

    fn single(&self, method: Method, label: &str) -> Option<&Outcomes> {
        self.by_cell
            .get(&(method, label.to_owned()))
            .map(|cells| &cells[0].evaluation.test_deterministic)
    }

    /// The paper's protocol as a Markdown table laid out like Table 1, with
    /// the paper's own numbers below.
    pub fn paper_markdown(&self) -> String {
        let mut text = String::from(
            "## Paper protocol\n\nDiscounted return (γ = 0.9999) on the authors' 100 test starts, sampled actions: the best seed chosen on the test starts by its mean, and in brackets (with three seeds or more) the three best seeds (by undiscounted mean) pooled, mean ± population std over episodes. Baseline and oracle have no seeds.\n\n",
        );
        let titles: Vec<String> = self
            .profile
            .methods
            .iter()
            .map(|m| self.profile.title(m))
            .collect();
        header(&mut text, titles.iter().map(String::as_str));
        for label in self.labels() {
            let cells: Vec<String> = self
                .profile
                .methods
                .iter()
                .map(|m| {
                    let cell = paper_cell(self.cell(m, &label), Actions::Stochastic);
                    match (m.learns(), cell.best_three) {
                        (true, Some(three)) => format!("{} ({})", fmt_ms(cell.best), fmt_ms(three)),
                        _ => fmt_ms(cell.best),
                    }
                })
                .collect();
            row(&mut text, &label, &cells);
        }
        if is_paper_set(self.profile) {
            text.push_str("\nThe paper's Table 1 (their simulator, their seeds):\n\n");
            header(
                &mut text,
                [
                    Method::Ppo,
                    Method::RobustMemory,
                    Method::Robust,
                    Method::Baseline,
                ]
                .iter()
                .map(|m| m.title()),
            );
            for (label, cells) in PAPER_TABLE_1 {
                row(&mut text, label, &cells.map(str::to_owned));
            }
        }
        text
    }

    /// The honest protocol as Markdown: every seed counts.
    pub fn honest_markdown(&self) -> String {
        let mut text = String::from(
            "## Honest protocol\n\nDiscounted return (γ = 0.9999) on the authors' 100 test starts. \"All seeds\": the mean over seeds of each seed's mean, ± the population std of those means across seeds (none with one seed). \"Validation-best\": the seed with the best mean on separate validation starts, scored on the test starts. \"Beat baseline\": seeds whose mean beats the baseline's. \"Behind oracle\": mean episode length minus the oracle's, in steps.\n",
        );
        for actions in [Actions::Deterministic, Actions::Stochastic] {
            let _ = write!(
                text,
                "\n### {}\n\n| disturbance | method | all seeds | reached | validation-best (seed) | beat baseline | behind oracle |\n|---|---|---|---|---|---|---|\n",
                match actions {
                    Actions::Deterministic => "Mean actions",
                    Actions::Stochastic => "Sampled actions",
                }
            );
            for label in self.labels() {
                for method in &self.profile.methods {
                    let cell = honest_cell(
                        self.cell(method, &label),
                        actions,
                        self.single(Method::Baseline, &label),
                        self.single(Method::Oracle, &label),
                    );
                    let seed = cell
                        .validation_best_seed
                        .map_or(String::new(), |s| format!(" (seed {s})"));
                    let beat = match (method.learns(), cell.seeds_beating_baseline) {
                        (true, Some(n)) => format!("{n}/{}", cell.seeds),
                        _ => String::new(),
                    };
                    let behind = cell
                        .steps_behind_oracle
                        .map_or(String::new(), |s| format!("{s:+.2}"));
                    let all = if method.learns() && cell.seeds > 1 {
                        format!(
                            "{:.3} ± {:.2}",
                            cell.across_seeds.mean, cell.across_seeds.std
                        )
                    } else {
                        format!("{:.3}", cell.across_seeds.mean)
                    };
                    let _ = writeln!(
                        text,
                        "| {} | {} | {all} | {:.0} % | {}{seed} | {beat} | {behind} |",
                        markdown_cell(&label),
                        markdown_cell(&self.profile.title(method)),
                        100.0 * cell.success_rate,
                        fmt_ms(cell.validation_best),
                    );
                }
            }
        }
        text
    }

    /// Every cell of both protocols, for the CSV and JSON files.
    pub fn rows(&self) -> Vec<TableRow> {
        let mut rows = Vec::new();
        for label in self.labels() {
            for method in &self.profile.methods {
                for actions in [Actions::Deterministic, Actions::Stochastic] {
                    let seeds = self.cell(method, &label);
                    rows.push(TableRow {
                        disturbance: label.clone(),
                        method: method.clone(),
                        actions,
                        paper: paper_cell(seeds, actions),
                        honest: honest_cell(
                            seeds,
                            actions,
                            self.single(Method::Baseline, &label),
                            self.single(Method::Oracle, &label),
                        ),
                    });
                }
            }
        }
        rows
    }

    /// Figure 1: per disturbance, the first test starts' trajectories of each
    /// method with mean actions (learned methods: the validation-best seed;
    /// the oracle dashed).
    pub fn figure1(&self) -> String {
        let fields = self.profile.fields().expect("validated");
        let panels: Vec<Figure1Panel> = fields
            .into_iter()
            .map(|(label, field)| Figure1Panel {
                title: label.clone(),
                field,
                methods: self
                    .profile
                    .methods
                    .iter()
                    .map(|method| {
                        let seeds = self.cell(method, &label);
                        let best = honest_cell(seeds, Actions::Deterministic, None, None)
                            .validation_best_seed;
                        let chosen = seeds.iter().find(|s| s.seed == best).unwrap_or(&seeds[0]);
                        MethodTrajectories {
                            method: self.profile.title(method),
                            trajectories: chosen
                                .evaluation
                                .figure_trajectories
                                .iter()
                                .map(|points| {
                                    points
                                        .iter()
                                        .map(|&[x, y]| dynamics::State {
                                            x,
                                            y,
                                            vx: 0.0,
                                            vy: 0.0,
                                        })
                                        .collect()
                                })
                                .collect(),
                            dashed: *method == Method::Oracle,
                        }
                    })
                    .collect(),
            })
            .collect();
        figure1_svg(&panels)
    }

    /// Learning curves: the vehicle's mean training return per iteration,
    /// mean over seeds with a min–max band; one panel per PPO disturbance,
    /// one for robust training (the paper's and the variants against
    /// nature) and one for domain randomisation.
    pub fn learning_curves(&self) -> String {
        let curve = |method: &Method, disturbance: Option<String>| {
            let series = self.curves.get(&(method.clone(), disturbance.clone()))?;
            let per_seed: Vec<Vec<f64>> = series
                .iter()
                .map(|s| s.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
                .collect();
            let length = per_seed.iter().map(Vec::len).max().unwrap_or(0);
            let iterations: Vec<u32> = (1..=length as u32).collect();
            let (mean, min, max) = band(&iterations, &per_seed);
            Some(crate::figures::Curve {
                label: self.profile.title(method),
                iterations,
                mean,
                min,
                max,
            })
        };
        let mut panels = Vec::new();
        for label in self.labels() {
            if let Some(c) = curve(&Method::Ppo, Some(label.clone())) {
                panels.push(CurvePanel {
                    title: format!("PPO on {label}"),
                    y_label: "training return".into(),
                    curves: vec![c],
                });
            }
        }
        let algo = |method: &Method| match method {
            Method::Variant(name) => self.profile.variants[name].algo,
            _ => Algo::Rarl,
        };
        let general: Vec<&Method> = self
            .profile
            .methods
            .iter()
            .filter(|m| m.is_general())
            .collect();
        for (wanted, title) in [
            (Algo::Rarl, "Robust PPO against nature"),
            (Algo::Ppo, "PPO, domain randomisation"),
        ] {
            let curves: Vec<_> = general
                .iter()
                .filter(|m| algo(m) == wanted)
                .filter_map(|m| curve(m, None))
                .collect();
            if !curves.is_empty() {
                panels.push(CurvePanel {
                    title: title.into(),
                    y_label: "training return".into(),
                    curves,
                });
            }
        }
        learning_curves_svg(&panels)
    }
}

/// One cell of the tables, both protocols.
#[derive(Debug, Clone, Serialize)]
pub struct TableRow {
    /// The disturbance.
    pub disturbance: String,
    /// The method.
    pub method: Method,
    /// Which actions.
    pub actions: Actions,
    /// The paper's protocol.
    pub paper: PaperCell,
    /// The honest protocol.
    pub honest: HonestCell,
}

/// The rows as CSV.
pub fn rows_csv(rows: &[TableRow]) -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:?}"));
    writer
        .write_record([
            "disturbance",
            "method",
            "actions",
            "paper_best_mean",
            "paper_best_std",
            "paper_best_seed",
            "paper_best3_mean",
            "paper_best3_std",
            "seeds",
            "all_seeds_mean",
            "all_seeds_std",
            "undiscounted_mean",
            "success_rate",
            "validation_best_seed",
            "validation_best_mean",
            "validation_best_std",
            "seeds_beating_baseline",
            "steps_behind_oracle",
        ])
        .expect("writing to memory");
    for r in rows {
        writer
            .write_record([
                r.disturbance.clone(),
                r.method.name().to_owned(),
                format!("{:?}", r.actions).to_lowercase(),
                format!("{:?}", r.paper.best.mean),
                format!("{:?}", r.paper.best.std),
                r.paper.best_seed.map_or(String::new(), |s| s.to_string()),
                opt(r.paper.best_three.map(|m| m.mean)),
                opt(r.paper.best_three.map(|m| m.std)),
                r.honest.seeds.to_string(),
                format!("{:?}", r.honest.across_seeds.mean),
                format!("{:?}", r.honest.across_seeds.std),
                format!("{:?}", r.honest.undiscounted),
                format!("{:?}", r.honest.success_rate),
                r.honest
                    .validation_best_seed
                    .map_or(String::new(), |s| s.to_string()),
                format!("{:?}", r.honest.validation_best.mean),
                format!("{:?}", r.honest.validation_best.std),
                r.honest
                    .seeds_beating_baseline
                    .map_or(String::new(), |s| s.to_string()),
                opt(r.honest.steps_behind_oracle),
            ])
            .expect("writing to memory");
    }
    String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
}

fn fmt_ms(m: MeanStd) -> String {
    format!("{:.2} ± {:.1}", m.mean, m.std)
}

/// `text` (a title, a label: whatever a user named) as one cell of a
/// Markdown table: a `|`, which would end the cell, escaped as `\|`, and a
/// line break, which would end the row, made a space. Text with neither is
/// unchanged.
pub(crate) fn markdown_cell(text: &str) -> String {
    text.replace('|', "\\|")
        .replace("\r\n", " ")
        .replace(['\r', '\n'], " ")
}

fn header<'s>(text: &mut String, titles: impl Iterator<Item = &'s str>) {
    let titles: Vec<String> = titles.map(markdown_cell).collect();
    let _ = writeln!(text, "| | {} |", titles.join(" | "));
    let _ = writeln!(text, "|---|{}", "---|".repeat(titles.len()));
}

fn row(text: &mut String, label: &str, cells: &[String]) {
    let _ = writeln!(text, "| {} | {} |", markdown_cell(label), cells.join(" | "));
}

/// Whether the profile's disturbances are the paper's four and its task the
/// paper's (the vehicle, the goal, the time limit and the starts of
/// [`EnvConfig::default`]): then the paper's numbers are comparable.
pub fn is_paper_set(profile: &Profile) -> bool {
    let (env, paper) = (&profile.env, EnvConfig::default());
    let same_task = env.dt == paper.dt
        && env.friction == paper.friction
        && env.goal_radius == paper.goal_radius
        && env.max_episode_steps == paper.max_episode_steps
        && env.start_position_bound == paper.start_position_bound
        && env.start_velocity_bound == paper.start_velocity_bound;
    if !same_task {
        return false;
    }
    let labels: Vec<String> = profile
        .fields()
        .map(|f| f.into_iter().map(|(l, _)| l).collect())
        .unwrap_or_default();
    labels
        == paper_fields()
            .into_iter()
            .map(|(l, _)| l)
            .collect::<Vec<_>>()
}

/// The files `cargo xtask table` writes under `results/<profile>/`, with
/// their contents: `README.md` (both tables), `table.csv`, `table.json`,
/// `figure1.svg` and `learning_curves.svg`; with a `[robustness]` section
/// also `robustness.csv`, `robustness_fields.csv`, `robustness.json` and
/// `robustness.svg` (and the README's Robustness section).
pub fn render_results(
    profile: &Profile,
    results: &[JobResult],
) -> Result<Vec<(&'static str, String)>, String> {
    let sweep = SweepResults::new(profile, results)?;
    let robustness = RobustnessResults::new(profile, results)?;
    let rows = sweep.rows();
    let robustness_section = robustness
        .as_ref()
        .map_or(String::new(), |r| format!("\n{}", r.markdown(profile)));
    let robustness_figure = if robustness.is_some() {
        "- [Robustness](robustness.svg): per method, steps behind the oracle on every field of the held-out suite (mean over seeds; one dot per field, coloured by family; the bar is the mean).\n"
    } else {
        ""
    };
    let authors = if profile.methods.iter().any(Method::is_imported) {
        " The authors' released agents (\"Authors' ...\") are not trained here: they are the authors' own 10 seeds (0-9), imported from their `res/` by `reproduce --authors DIR`; `cargo xtask import-authors` checks them against the authors' stored tests."
    } else {
        ""
    };
    let readme = format!(
        "# Results: profile `{name}`\n\nMade by `cargo xtask reproduce --config {file}` (tables and figures: `cargo xtask table --config {file}`) from the job results in `jobs/`. Seeds {seeds:?}; see the profile for the budgets.{authors}\n\n{paper}\n{honest}{robustness_section}\n## Figures\n\n- [Figure 1](figure1.svg): trajectories from the first {figure} test starts with mean actions (learned methods: the validation-best seed; the oracle dashed).\n- [Learning curves](learning_curves.svg): {curves}\n{robustness_figure}",
        name = profile.name,
        file = profile.file_label(),
        seeds = profile.seeds,
        paper = sweep.paper_markdown(),
        honest = sweep.honest_markdown(),
        figure = profile.figure_starts,
        curves = if profile
            .methods
            .iter()
            .any(|m| m.learns() && !m.is_imported())
        {
            "the vehicle's mean training return per iteration, mean over seeds with a min–max band."
        } else {
            "none: no method of the profile trains."
        },
    );
    let mut files = vec![
        ("README.md", readme),
        ("table.csv", rows_csv(&rows)),
        (
            "table.json",
            serde_json::to_string_pretty(&rows).expect("rows serialise") + "\n",
        ),
        ("figure1.svg", sweep.figure1()),
        ("learning_curves.svg", sweep.learning_curves()),
    ];
    if let Some(robustness) = &robustness {
        files.extend(ROBUSTNESS_FILES.into_iter().zip([
            robustness.csv(),
            robustness.fields_csv(),
            robustness.json(),
            robustness.figure(),
        ]));
    }
    Ok(files)
}

/// The files [`render_results`] writes for a profile with a `[robustness]`
/// section only: a profile without one leaves none of them (`cargo xtask
/// table` removes those an earlier run of it left).
pub const ROBUSTNESS_FILES: [&str; 4] = [
    "robustness.csv",
    "robustness_fields.csv",
    "robustness.json",
    "robustness.svg",
];

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn evaluation(lengths: &[u32], validation: &[u32]) -> JobEvaluation {
        let outcomes = |l: &[u32]| Outcomes {
            lengths: l.to_vec(),
            reached: l.iter().map(|&l| l < 101).collect(),
        };
        JobEvaluation {
            disturbance: "swirl".into(),
            test_deterministic: outcomes(lengths),
            test_stochastic: outcomes(lengths),
            validation_deterministic: outcomes(validation),
            validation_stochastic: outcomes(validation),
            figure_trajectories: vec![],
        }
    }

    #[test]
    fn table_maths_on_hand_made_seeds() {
        // Four seeds, two episodes each. With γ = 0.9999 the discounted return
        // of a length-L episode is −(1 − γ^L)/(1 − γ), which orders like −L.
        let evals = [
            evaluation(&[10, 30], &[50, 50]), // mean length 20, validation 50
            evaluation(&[12, 12], &[10, 10]), // 12, the best on validation
            evaluation(&[40, 60], &[20, 20]), // 50
            evaluation(&[8, 101], &[30, 30]), // 54.5 (one failure)
        ];
        let seeds: Vec<SeedOutcome<'_>> = evals
            .iter()
            .enumerate()
            .map(|(i, e)| SeedOutcome {
                seed: Some(i as u64),
                evaluation: e,
            })
            .collect();
        let d = |l: u32| oracle::discounted_return(l, 0.9999);

        let paper = paper_cell(&seeds, Actions::Stochastic);
        // Best on the test starts: seed 1 (mean length 12).
        assert_eq!(paper.best_seed, Some(1));
        assert_eq!(paper.best, MeanStd::of([d(12), d(12)]));
        // Best three by undiscounted mean: seeds 1, 0, 2, pooled.
        assert_eq!(
            paper.best_three,
            Some(MeanStd::of([d(12), d(12), d(10), d(30), d(40), d(60)]))
        );

        let baseline = Outcomes {
            lengths: vec![30, 30],
            reached: vec![true, true],
        };
        let oracle_outcomes = Outcomes {
            lengths: vec![10, 10],
            reached: vec![true, true],
        };
        let honest = honest_cell(
            &seeds,
            Actions::Deterministic,
            Some(&baseline),
            Some(&oracle_outcomes),
        );
        let means = [
            (d(10) + d(30)) / 2.0,
            d(12),
            (d(40) + d(60)) / 2.0,
            (d(8) + d(101)) / 2.0,
        ];
        assert_eq!(honest.across_seeds, MeanStd::of(means));
        assert_eq!(honest.seeds, 4);
        assert_eq!(honest.success_rate, (1.0 + 1.0 + 1.0 + 0.5) / 4.0);
        assert_eq!(honest.undiscounted, -(20.0 + 12.0 + 50.0 + 54.5) / 4.0);
        // Validation picks seed 1 (validation length 10), scored on test.
        assert_eq!(honest.validation_best_seed, Some(1));
        assert_eq!(honest.validation_best, MeanStd::of([d(12), d(12)]));
        // Baseline: length 30 → seeds 0 (mean of d(10), d(30) > d(30)) and 1 beat it.
        assert_eq!(honest.seeds_beating_baseline, Some(2));
        // Mean length over all seeds' episodes (34.125) minus the oracle's 10.
        assert_eq!(honest.steps_behind_oracle, Some(34.125 - 10.0));
        // Across-seed std by hand for two seeds: |a − b| / 2.
        let two = honest_cell(&seeds[..2], Actions::Deterministic, None, None);
        assert!((two.across_seeds.std - (means[0] - means[1]).abs() / 2.0).abs() < 1e-12);
        assert!(
            paper_cell(&seeds[..2], Actions::Deterministic)
                .best_three
                .is_none()
        );
    }

    #[test]
    fn a_cell_escapes_pipes_and_flattens_line_breaks() {
        assert_eq!(
            markdown_cell("PPO (trained on the field)"),
            "PPO (trained on the field)"
        );
        assert_eq!(markdown_cell("a|b"), "a\\|b");
        assert_eq!(markdown_cell("a\nb\r\nc\rd"), "a b c d");
    }

    /// The cells of a Markdown table row: its `|`s not escaped, less one.
    fn cells(line: &str) -> usize {
        let bytes = line.as_bytes();
        (0..bytes.len())
            .filter(|&i| bytes[i] == b'|' && (i == 0 || bytes[i - 1] != b'\\'))
            .count()
            - 1
    }

    /// Every row of every table in `markdown` has as many cells as the
    /// table's header.
    fn assert_tables_whole(markdown: &str) {
        let mut columns = None;
        for line in markdown.lines() {
            if !line.starts_with('|') {
                columns = None;
                continue;
            }
            let n = *columns.get_or_insert(cells(line));
            assert_eq!(cells(line), n, "{line:?} in\n{markdown}");
        }
    }

    #[test]
    fn titles_and_labels_with_a_pipe_keep_the_tables_whole() {
        let dir = crate::temp_dir::TempDir::new("experiments-table-pipes");
        std::fs::write(
            dir.join("a|b.toml"),
            "kind = \"constant\"\na = 0.3\nalpha = 1.0\n",
        )
        .unwrap();
        let text = "name = \"pipes\"\nseeds = [0]\ndisturbances = [\"swirl\", \"a|b.toml\"]\n\
            methods = [\"dr\", \"baseline\"]\ncheckpoint_every = 1\nfigure_starts = 1\n\
            [validation]\ncount = 2\nseed = 3\n[ppo]\niterations = 1\n\
            [variants.dr]\ntitle = \"DR | memory\"\nalgo = \"ppo\"\nbase = \"ppo\"\n\
            randomized_disturbance = {}\n";
        let profile = Profile::parse(text, "pipes", &dir).unwrap();
        let labels: Vec<String> = profile.fields().unwrap().into_iter().map(|f| f.0).collect();
        assert_eq!(labels, ["swirl", "a|b"]);
        let results: Vec<JobResult> = crate::sweep::jobs(&profile)
            .into_iter()
            .map(|job| JobResult {
                job,
                config: None,
                curve: vec![Some(-90.0)],
                evaluations: labels
                    .iter()
                    .map(|label| JobEvaluation {
                        disturbance: label.clone(),
                        ..evaluation(&[10, 30], &[20, 20])
                    })
                    .collect(),
                robustness: None,
                imported: None,
                evaluated: None,
            })
            .collect();
        let sweep = SweepResults::new(&profile, &results).unwrap();
        for markdown in [sweep.paper_markdown(), sweep.honest_markdown()] {
            assert_tables_whole(&markdown);
            assert!(markdown.contains("DR \\| memory"), "{markdown}");
            assert!(markdown.contains("| a\\|b |"), "{markdown}");
        }
    }

    /// The profile text of a tiny sweep on the paper's four fields.
    fn paper_fields_profile(seeds: &str, env: &str) -> Profile {
        let text = format!(
            "name = \"tiny\"\nseeds = {seeds}\n\
             disturbances = [\"swirl\", \"current_v\", \"current_h\", \"constant\"]\n\
             methods = [\"ppo\", \"baseline\"]\ncheckpoint_every = 1\nfigure_starts = 1\n\
             [validation]\ncount = 2\nseed = 3\n[ppo]\niterations = 1\n{env}"
        );
        Profile::parse(&text, "tiny", Path::new(".")).unwrap()
    }

    fn results_of(profile: &Profile) -> Vec<JobResult> {
        let labels: Vec<String> = profile.fields().unwrap().into_iter().map(|f| f.0).collect();
        crate::sweep::jobs(profile)
            .into_iter()
            .map(|job| JobResult {
                config: None,
                curve: vec![Some(-90.0)],
                evaluations: labels
                    .iter()
                    .filter(|label| job.disturbance.as_ref().is_none_or(|d| d == *label))
                    .map(|label| JobEvaluation {
                        disturbance: label.clone(),
                        ..evaluation(&[10 + job.seed.unwrap_or(0) as u32, 30], &[20, 20])
                    })
                    .collect(),
                job,
                robustness: None,
                imported: None,
                evaluated: None,
            })
            .collect()
    }

    /// The "all seeds" cell of the honest table's first PPO row.
    fn all_seeds_cell(profile: &Profile) -> String {
        let results = results_of(profile);
        let markdown = SweepResults::new(profile, &results)
            .unwrap()
            .honest_markdown();
        let row = markdown
            .lines()
            .find(|line| line.starts_with("| swirl | PPO"))
            .unwrap_or_else(|| panic!("{markdown}"))
            .to_owned();
        row.split(" | ").nth(2).unwrap().to_owned()
    }

    #[test]
    fn one_seed_shows_no_spread_across_seeds() {
        // A population std of one number, 0, printed as "± 0.00" read as a
        // measured spread.
        let one = all_seeds_cell(&paper_fields_profile("[0]", ""));
        assert!(!one.contains('±'), "{one}");
        let two = all_seeds_cell(&paper_fields_profile("[0, 1]", ""));
        assert!(two.contains(" ± "), "{two}");
    }

    #[test]
    fn the_papers_table_is_shown_only_beside_the_papers_task() {
        let paper = paper_fields_profile("[0]", "");
        assert!(is_paper_set(&paper));
        let results = results_of(&paper);
        let table = SweepResults::new(&paper, &results)
            .unwrap()
            .paper_markdown();
        assert!(table.contains("The paper's Table 1"), "{table}");
        for env in [
            "[env]\nmax_episode_steps = 40\n",
            "[env]\nfriction = 0.9\n",
            "[env]\ngoal_radius = 2.0\n",
            "[env]\nstart_position_bound = 5.0\n",
        ] {
            let other = paper_fields_profile("[0]", env);
            assert!(!is_paper_set(&other), "{env}");
            let results = results_of(&other);
            let table = SweepResults::new(&other, &results)
                .unwrap()
                .paper_markdown();
            assert!(!table.contains("The paper's Table 1"), "{env}: {table}");
        }
    }
}
