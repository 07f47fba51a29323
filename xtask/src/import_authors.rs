//! `cargo xtask import-authors`: the authors' released networks as our
//! agents' files, checked against the test results they stored beside them.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use dynamics::EnvConfig;
use experiments::{
    AUTHORS_SEEDS, AuthorsMethod, ImportedAgent, StoredComparison, authors_res,
    compare_with_stored, paper_test_starts, write_atomic,
};

/// Import the authors' released agents (10 seeds of PPO per field, robust
/// with and without memory) from a clone of jparras/robust_drl_navigation,
/// and compare their evaluation here with the authors' stored test results.
#[derive(clap::Args)]
pub struct ImportAuthors {
    /// The authors' repository, or its res/ folder.
    #[arg(long, value_name = "DIR")]
    src: PathBuf,
    /// Where to write the agents' files (one JSON per agent) and check.md.
    #[arg(long, value_name = "DIR", default_value = "runs/authors")]
    out: PathBuf,
    /// Where to write the comparison with the authors' stored tests
    /// [default: <out>/check.md].
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
}

/// Every released vehicle network: method, seed, and (for PPO) field.
pub fn released() -> Vec<(AuthorsMethod, u64, Option<&'static str>)> {
    let mut all = Vec::new();
    for method in AuthorsMethod::ALL {
        for seed in AUTHORS_SEEDS {
            match method {
                AuthorsMethod::Ppo => {
                    for field in disturbances::PAPER_DISTURBANCES {
                        all.push((method, seed, Some(field)));
                    }
                }
                _ => all.push((method, seed, None)),
            }
        }
    }
    all
}

/// The file name of an imported agent, like a job's id.
fn file_name(method: AuthorsMethod, seed: u64, field: Option<&str>) -> String {
    match field {
        Some(field) => format!("{method}-{field}-seed{seed}.json"),
        None => format!("{method}-seed{seed}.json"),
    }
}

impl ImportAuthors {
    pub fn run(self) -> Result<()> {
        let res = authors_res(&self.src).map_err(anyhow::Error::msg)?;
        let env = EnvConfig::default();
        let starts = paper_test_starts();
        let mut comparisons = Vec::new();
        let mut missing = Vec::new();
        for (method, seed, field) in released() {
            let imported =
                ImportedAgent::read(&res, method, seed, field, &env).map_err(anyhow::Error::msg)?;
            let path = self.out.join(file_name(method, seed, field));
            imported.save(&path).map_err(|e| anyhow::anyhow!("{e}"))?;
            // PPO was tested on its own field, the robust agents on all four.
            let tested: Vec<&str> = match field {
                Some(field) => vec![field],
                None => disturbances::PAPER_DISTURBANCES.to_vec(),
            };
            for field in tested {
                let stored = method
                    .test_file(&res, seed, field)
                    .map_err(anyhow::Error::msg)?;
                if !stored.exists() {
                    missing.push(stored.display().to_string());
                    continue;
                }
                comparisons.push(
                    compare_with_stored(&res, &imported, field, &starts)
                        .map_err(anyhow::Error::msg)?,
                );
            }
        }
        if !missing.is_empty() {
            note!(
                "{} stored tests are not in {} (not compared), e.g. {}",
                missing.len(),
                res.display(),
                missing[0]
            );
        }
        if comparisons.is_empty() {
            note!(
                "wrote {} agents to {}; {} holds none of the authors' stored tests (data_test_*.pickle) to compare them with",
                released().len(),
                self.out.display(),
                res.display()
            );
            return Ok(());
        }
        let report = check_markdown(&comparisons, &self.src.display().to_string());
        let check = self.report.unwrap_or_else(|| self.out.join("check.md"));
        write_atomic(&check, report.as_bytes())
            .map_err(|e| anyhow::anyhow!("{}: {e}", check.display()))?;
        out!("{report}")?;
        note!(
            "wrote {} agents and {} to {}",
            released().len(),
            check.display(),
            self.out.display()
        );
        Ok(())
    }
}

/// The comparison as Markdown: a summary, then one row per agent and field.
fn check_markdown(comparisons: &[StoredComparison], source: &str) -> String {
    let n = comparisons.len();
    let within = |k: f64| comparisons.iter().filter(|c| c.z.abs() <= k).count();
    let starts_ok = comparisons
        .iter()
        .filter(|c| c.same_starts.0 == c.same_starts.1)
        .count();
    let mean_gap = comparisons
        .iter()
        .map(|c| (c.ours.mean - c.theirs.mean).abs())
        .sum::<f64>()
        / n as f64;
    let mut text = format!(
        "# The authors' released agents, evaluated here against their stored tests\n\n\
         Made by `cargo xtask import-authors --src {source}` (the authors' released `res/`). Each agent's stored test (`data_test_*.pickle`: sampled actions, the paper's 100 test starts) beside ours with sampled actions (our noise) and with mean actions; discounted return γ = 0.9999, mean ± population std over the 100 episodes. z is the gap between the two sampled means in standard errors, √(σ²₁/n + σ²₂/n).\n\n\
         - {n} agent × field tests; the stored starts equal ours in {starts_ok} of them (every episode, to 1e-9).\n\
         - |z| ≤ 2 in {} of {n} ({:.0} %), |z| ≤ 3 in {} ({:.0} %); mean |ours − theirs| {mean_gap:.2}.\n\n\
         | method | seed | field | theirs (sampled) | ours (sampled) | z | ours (mean actions) |\n|---|---|---|---|---|---|---|\n",
        within(2.0),
        100.0 * within(2.0) as f64 / n as f64,
        within(3.0),
        100.0 * within(3.0) as f64 / n as f64,
    );
    for c in comparisons {
        let _ = writeln!(
            text,
            "| {} | {} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:+.2} | {:.2} ± {:.2} |",
            c.method,
            c.seed,
            c.field,
            c.theirs.mean,
            c.theirs.std,
            c.ours.mean,
            c.ours.std,
            c.z,
            c.ours_mean_actions.mean,
            c.ours_mean_actions.std
        );
    }
    text
}
