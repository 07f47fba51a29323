//! `cargo xtask eval`: evaluate a saved agent on any starts under any field,
//! or over a whole held-out suite against the oracle.

use std::path::{Path, PathBuf};

use anyhow::Result;
use disturbances::Field;
use dynamics::EnvConfig;
use experiments::{
    ActionMode, AgentPolicy, EVAL_NOISE_SEED, EpisodeWriter, Outcomes, Suite, SuiteGaps, Target,
    evaluate_streaming, load_agent, oracle_suite, resolve_disturbance, suite_outcomes,
};
use oracle::OracleOptions;
use ppo::ActorCritic;
use rand::SeedableRng;

/// Evaluate a saved agent (a run directory or its checkpoint file).
#[derive(clap::Args)]
pub struct Eval {
    /// A run directory, a checkpoint file in one, or an imported agent's file.
    #[arg(long, value_name = "DIR_OR_FILE")]
    checkpoint: PathBuf,
    /// A CSV of start states with the header `x,y,vx,vy` [default: the paper's 100 test starts].
    #[arg(long, value_name = "FILE")]
    starts: Option<PathBuf>,
    /// The disturbance to evaluate under: a name or a TOML file.
    #[arg(long, value_name = "NAME_OR_TOML", value_parser = crate::disturbance_argument(), required_unless_present = "suite")]
    disturbance: Option<String>,
    /// Score over every field of a held-out suite (a TOML file such as
    /// configs/heldout.toml) on its own starts, against the oracle: one line
    /// per field and a summary.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["disturbance", "starts", "episodes"])]
    suite: Option<PathBuf>,
    /// With --suite: skip the oracle (no steps behind it).
    #[arg(long, requires = "suite")]
    no_oracle: bool,
    /// With --suite: threads for the oracle [default: the number of cores].
    #[arg(long, requires = "suite")]
    threads: Option<usize>,
    /// Sample actions from the policy (the authors' protocol) instead of taking its mean.
    #[arg(long)]
    stochastic: bool,
    /// With --stochastic: the seed of the action noise [default: the evaluations' own, 0x5EED_E7A1].
    #[arg(long, requires = "stochastic", value_name = "SEED")]
    seed: Option<u64>,
    /// Write every episode (start, length, arrival, returns) to this CSV file.
    #[arg(long, value_name = "FILE")]
    episodes: Option<PathBuf>,
}

impl Eval {
    /// The seed of the action noise ([`EVAL_NOISE_SEED`] unless given).
    fn noise_seed(&self) -> u64 {
        self.seed.unwrap_or(EVAL_NOISE_SEED)
    }

    pub fn run(self) -> Result<()> {
        // clap drops `requires = "suite"` when --disturbance (which
        // conflicts with --suite) is given.
        if self.suite.is_none() && (self.no_oracle || self.threads.is_some()) {
            anyhow::bail!("--no-oracle and --threads apply to --suite only");
        }
        let saved = load_agent(&self.checkpoint).map_err(anyhow::Error::msg)?;
        if let Some(suite) = &self.suite {
            return self.run_suite(&saved.agent, &saved.env, suite);
        }
        if let Some(episodes) = &self.episodes {
            let mut inputs = vec![self.checkpoint.as_path()];
            inputs.extend(self.starts.as_deref());
            // A disturbance given as a TOML file is an input too.
            inputs.extend(self.disturbance.as_deref().map(Path::new));
            experiments::check_not_an_input(episodes, "--episodes", &inputs)
                .map_err(anyhow::Error::msg)?;
        }
        let (starts, _) = crate::baseline::streamed_starts_or_paper(self.starts.as_deref())?;
        // Checked before the work, and written as the episodes end.
        let mut writer = self
            .episodes
            .as_deref()
            .map(EpisodeWriter::create)
            .transpose()
            .map_err(anyhow::Error::msg)?;
        let disturbance = self.disturbance.as_deref().expect("clap requires it");
        let named = resolve_disturbance(disturbance).map_err(anyhow::Error::msg)?;
        let config = saved.env.under(named.field);
        let mode = if self.stochastic {
            ActionMode::Stochastic(Box::new(rand_chacha::ChaCha8Rng::seed_from_u64(
                self.noise_seed(),
            )))
        } else {
            ActionMode::Deterministic
        };
        let mut policy = AgentPolicy::new(&saved.agent, mode);
        let outcomes = evaluate_streaming(&mut policy, &starts, &config, |episode| {
            writer.as_mut().map_or(Ok(()), |w| w.write(episode))
        })
        .map_err(anyhow::Error::msg)?;
        // The file first: a failure to print loses none of it.
        if let Some(writer) = writer {
            writer.finish().map_err(anyhow::Error::msg)?;
        }
        let summary = outcomes.summary();
        outln!(
            "{} under {} ({} actions), {} episodes:",
            self.checkpoint.display(),
            named.label,
            if self.stochastic { "sampled" } else { "mean" },
            summary.episodes
        )?;
        outln!(
            "  discounted   {:.3} ± {:.2}\n  undiscounted {:.2} ± {:.2}\n  reached goal {:.0} %",
            summary.discounted.mean,
            summary.discounted.std,
            summary.undiscounted.mean,
            summary.undiscounted.std,
            100.0 * summary.success_rate
        )?;
        if let Some(path) = &self.episodes {
            outln!("wrote {}", path.display())?;
        }
        Ok(())
    }
}

impl Eval {
    /// `--suite`: one line per field of the suite and a summary.
    fn run_suite(&self, agent: &ActorCritic, env: &EnvConfig, path: &Path) -> Result<()> {
        let suite = Suite::from_file(path).map_err(anyhow::Error::msg)?;
        let threads = crate::threads(self.threads)?;
        let env = env.under(Field::Zero);
        let starts = suite.starts(&env);
        let noise = self.stochastic.then_some(self.noise_seed());
        let scores = suite_outcomes(Target::Agent(agent), &suite, &env, noise)
            .map_err(anyhow::Error::msg)?;
        let oracle = if self.no_oracle {
            None
        } else {
            let bar = experiments::progress_bar(suite.fields.len() as u64, false);
            bar.set_message("oracle over the suite");
            let planned =
                oracle_suite(&suite, &env, &OracleOptions::default(), threads, Some(&bar));
            bar.finish_and_clear();
            Some(planned.map_err(anyhow::Error::msg)?)
        };
        outln!(
            "{} over suite `{}` ({} fields, {} starts, {} actions):\n",
            self.checkpoint.display(),
            suite.name,
            suite.fields.len(),
            starts.len(),
            if self.stochastic { "sampled" } else { "mean" }
        )?;
        outln!(
            "| field | family | discounted | reached | oracle | oracle reached | behind oracle |\n|---|---|---|---|---|---|---|"
        )?;
        for (i, (field, outcomes)) in suite.fields.iter().zip(&scores).enumerate() {
            let summary = outcomes.summary();
            let reference = oracle.as_ref().map_or(String::from("| | "), |o| {
                format!(
                    "{:.3} | {:.0} % | {:+.2}",
                    o[i].mean_discounted(),
                    100.0 * o[i].success_rate(),
                    outcomes.mean_length() - o[i].mean_length()
                )
            });
            outln!(
                "| {} | {} | {:.3} ± {:.2} | {:.0} % | {reference} |",
                field.name,
                field.family(),
                summary.discounted.mean,
                summary.discounted.std,
                100.0 * summary.success_rate,
            )?;
        }
        let mean_return =
            scores.iter().map(Outcomes::mean_discounted).sum::<f64>() / scores.len() as f64;
        let reached = scores
            .iter()
            .map(|o| o.reached.iter().filter(|&&r| r).count())
            .sum::<usize>() as f64
            / (scores.len() * starts.len()) as f64;
        outln!(
            "\nover the suite: mean discounted return {mean_return:.3}, reached goal {:.1} %",
            100.0 * reached
        )?;
        if let Some(oracle) = &oracle {
            let gaps = SuiteGaps::of(&scores, oracle);
            outln!(
                "steps behind the oracle: {:+.2} on average, worst {} ({:+.2}); the oracle reaches {:.1} %",
                gaps.mean,
                suite.fields[gaps.worst.0].name,
                gaps.worst.1,
                100.0 * SuiteGaps::of(oracle, oracle).success_rate
            )?;
        }
        Ok(())
    }
}
