//! `cargo xtask eval`: evaluate a saved agent on any starts under any field.

use std::path::PathBuf;

use anyhow::{Context, Result};
use dynamics::EnvConfig;
use experiments::{
    ActionMode, AgentPolicy, EVAL_NOISE_SEED, EvalSummary, PAPER_GAMMA, episodes_csv, evaluate,
    load_checkpoint, resolve_disturbance, write_atomic,
};
use rand::SeedableRng;

/// Evaluate a saved agent (a run directory or its checkpoint file).
#[derive(clap::Args)]
pub struct Eval {
    /// A run directory, or a checkpoint file in one.
    #[arg(long, value_name = "DIR_OR_FILE")]
    checkpoint: PathBuf,
    /// A CSV of start states with the header `x,y,vx,vy` [default: the paper's 100 test starts].
    #[arg(long, value_name = "FILE")]
    starts: Option<PathBuf>,
    /// The disturbance to evaluate under: a name or a TOML file.
    #[arg(long, value_name = "NAME_OR_TOML")]
    disturbance: String,
    /// Sample actions from the policy (the authors' protocol) instead of taking its mean.
    #[arg(long)]
    stochastic: bool,
    /// The seed of the action noise with --stochastic.
    #[arg(long, default_value_t = EVAL_NOISE_SEED)]
    seed: u64,
    /// Write every episode (start, length, arrival, returns) to this CSV file.
    #[arg(long, value_name = "FILE")]
    episodes: Option<PathBuf>,
}

impl Eval {
    pub fn run(self) -> Result<()> {
        let training = load_checkpoint(&self.checkpoint).map_err(anyhow::Error::msg)?;
        let (starts, _) = crate::baseline::starts_or_paper(self.starts.as_deref())?;
        let named = resolve_disturbance(&self.disturbance).map_err(anyhow::Error::msg)?;
        let config = EnvConfig {
            disturbance: named.field,
            ..training.env_config().clone()
        };
        let mode = if self.stochastic {
            ActionMode::Stochastic(Box::new(rand_chacha::ChaCha8Rng::seed_from_u64(self.seed)))
        } else {
            ActionMode::Deterministic
        };
        let mut policy = AgentPolicy::new(training.vehicle(), mode);
        let episodes = evaluate(&mut policy, &starts, &config, PAPER_GAMMA);
        let summary = EvalSummary::of(&episodes);
        println!(
            "{} under {} ({} actions), {} episodes:",
            self.checkpoint.display(),
            named.label,
            if self.stochastic { "sampled" } else { "mean" },
            summary.episodes
        );
        println!(
            "  discounted   {:.3} ± {:.2}\n  undiscounted {:.2} ± {:.2}\n  reached goal {:.0} %",
            summary.discounted.mean,
            summary.discounted.std,
            summary.undiscounted.mean,
            summary.undiscounted.std,
            100.0 * summary.success_rate
        );
        if let Some(path) = &self.episodes {
            write_atomic(path, episodes_csv(&episodes).as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
        Ok(())
    }
}
