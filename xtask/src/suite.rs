//! `cargo xtask suite`: draw a held-out field suite and check with the oracle
//! how feasible its fields are.

use std::path::PathBuf;

use anyhow::{Context, Result};
use dynamics::EnvConfig;
use experiments::{Suite, SuiteGenerator, SuiteStarts, check_writable, oracle_suite, write_atomic};
use oracle::OracleOptions;

/// Draw a held-out field suite (fields of each family: swirls, horizontal and
/// vertical currents, constant fields, sums of two) into a TOML file, and
/// report which share of its episodes the oracle completes.
#[derive(clap::Args)]
pub struct SuiteCmd {
    /// Where to write the suite.
    #[arg(long, value_name = "FILE.toml")]
    out: PathBuf,
    /// The suite's name: letters, digits, - or _.
    #[arg(long, default_value = "heldout")]
    name: String,
    /// The seed of the fields' draws.
    #[arg(long, default_value_t = 20261215)]
    seed: u64,
    /// Fields drawn of each of the five families (1 to 10000).
    #[arg(long, default_value_t = 8, value_parser = count_up_to(Suite::MAX_PER_FAMILY))]
    per_family: usize,
    /// Starts every field is scored on (1 to 1000000; at most 10000000
    /// episodes, fields × starts, in all).
    #[arg(long, default_value_t = 100, value_parser = count_up_to(Suite::MAX_STARTS))]
    starts: usize,
    /// The seed of the starts (a profile refuses a suite whose starts meet
    /// its validation starts or the test starts).
    #[arg(long, default_value_t = 20261216)]
    starts_seed: u64,
    /// Skip the oracle's feasibility check.
    #[arg(long)]
    no_oracle: bool,
    /// Threads for the oracle [default: the number of cores].
    #[arg(long)]
    threads: Option<usize>,
}

/// A count flag's parser: a whole number from 1 to `max`, refused by clap
/// with the flag's name and the range otherwise.
fn count_up_to(max: usize) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..=max as u64)
}

impl SuiteCmd {
    pub fn run(self) -> Result<()> {
        Suite::check_name(&self.name).map_err(|e| anyhow::anyhow!("--name {e}"))?;
        let suite = Suite::generate(
            &self.name,
            SuiteGenerator {
                seed: self.seed,
                per_family: self.per_family,
            },
            SuiteStarts {
                count: self.starts,
                seed: self.starts_seed,
            },
        );
        suite.validate().map_err(|e| {
            anyhow::anyhow!(
                "--per-family {} with --starts {}: {e}",
                self.per_family,
                self.starts
            )
        })?;
        // Everything that can refuse the command is checked before the
        // suite is written: the threads, and starts apart from the test
        // starts.
        let threads = crate::threads(self.threads)?;
        let env = EnvConfig::default();
        if !self.no_oracle {
            experiments::disjoint_suite_starts(&suite, &env, &[]).map_err(anyhow::Error::msg)?;
        }
        // No input to overwrite, but a run's own files (its checkpoint, its
        // lock) are refused as every command's outputs are.
        experiments::check_not_an_input(&self.out, "--out", &[]).map_err(anyhow::Error::msg)?;
        check_writable(&self.out).map_err(anyhow::Error::msg)?;
        write_atomic(&self.out, suite.to_toml().as_bytes())
            .with_context(|| format!("writing {}", self.out.display()))?;
        outln!(
            "wrote {} ({} fields, {} starts)",
            self.out.display(),
            suite.fields.len(),
            suite.starts.count
        )?;
        if self.no_oracle {
            return Ok(());
        }
        let bar = experiments::progress_bar(suite.fields.len() as u64, false);
        bar.set_message("oracle over the suite");
        let oracle = oracle_suite(&suite, &env, &OracleOptions::default(), threads, Some(&bar));
        bar.finish_and_clear();
        let oracle = oracle.map_err(anyhow::Error::msg)?;
        outln!(
            "\n| field | family | peak magnitude | oracle reaches | oracle mean length |\n|---|---|---|---|---|"
        )?;
        for (field, outcomes) in suite.fields.iter().zip(&oracle) {
            outln!(
                "| {} | {} | {:.3} | {:.0} % | {:.2} |",
                field.name,
                field.family(),
                field.disturbance.peak_magnitude(),
                100.0 * outcomes.success_rate(),
                outcomes.mean_length()
            )?;
        }
        let reached: usize = oracle
            .iter()
            .map(|o| o.reached.iter().filter(|&&r| r).count())
            .sum();
        let episodes: usize = oracle.iter().map(|o| o.reached.len()).sum();
        outln!(
            "\nthe oracle reaches the goal in {reached} of {episodes} episodes ({:.1} %)",
            100.0 * reached as f64 / episodes as f64
        )?;
        Ok(())
    }
}
