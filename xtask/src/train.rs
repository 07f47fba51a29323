//! `cargo xtask train`: one training run into a run directory.

use std::path::PathBuf;

use anyhow::{Result, bail};
use dynamics::Memory;
use experiments::{
    Algo, RunOptions, TrainConfig, resolve_disturbance, run_training, summary_markdown,
};

/// Train one agent and evaluate it on the paper's test starts.
#[derive(clap::Args)]
pub struct Train {
    /// The algorithm: `ppo` (trained on a known disturbance) or `rarl` (robust, against nature).
    #[arg(long, value_name = "ALGO")]
    algo: Option<String>,
    /// The field trained on: a name or a TOML file [default: the config's, else none]; for
    /// `rarl`, the sea that nature pushes on top of.
    #[arg(long, value_name = "NAME_OR_TOML", value_parser = crate::disturbance_argument())]
    disturbance: Option<String>,
    /// Observe the past too: bare `--memory` is the paper's [s_n, s_{n-1}];
    /// `--memory state_action` adds the thrust executed from s_{n-1};
    /// `--memory history<k>` the last k states and thrusts (k ≤ 8);
    /// `--memory estimate` observes s_n and the last step's disturbance as
    /// the vehicle measures it.
    #[arg(long, value_name = "KIND", num_args = 0..=1, default_missing_value = "state")]
    memory: Option<String>,
    /// The run's seed [default: the config's, else 0].
    #[arg(long)]
    seed: Option<u64>,
    /// A TOML file with the run's config (keys: algo, checkpoint_every, [env], [ppo], [nature]).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Training iterations [default: the config's].
    #[arg(long)]
    iterations: Option<u32>,
    /// The run directory [default: runs/ppo-<disturbance>-seed<seed>, runs/rarl[-<disturbance>][-memory]-seed<seed>;
    /// other memories than the paper's are named, e.g. runs/rarl-state_action-seed0].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint (under the run's
    /// own config.toml unless --config is given).
    #[arg(long)]
    resume: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Parses `--memory`'s kind: `none`, `state`, `state_action`, `estimate`,
/// `history<k>` or `estimates<k>` (the names runs and tables use).
fn parse_memory(kind: &str) -> Result<Memory> {
    let numbered = |prefix: &str| kind.strip_prefix(prefix).and_then(|k| k.parse().ok());
    let memory = match kind {
        "none" => Memory::None,
        "state" => Memory::State,
        "state_action" => Memory::History(1),
        "estimate" => Memory::Estimate,
        other => match (numbered("history"), numbered("estimates")) {
            (Some(k), _) => Memory::History(k),
            (_, Some(1)) => Memory::Estimate,
            (_, Some(k)) => Memory::Estimates(k),
            _ => bail!(
                "--memory must be none, state, state_action, estimate, history<k> or estimates<k> (k from 1 to {}), got `{other}`",
                Memory::MAX_HISTORY
            ),
        },
    };
    memory
        .validate()
        .map_err(|e| anyhow::anyhow!("--memory: {e}"))?;
    Ok(memory)
}

/// Parses an algorithm name.
pub fn parse_algo(name: &str) -> Result<Algo> {
    match name {
        "ppo" => Ok(Algo::Ppo),
        "rarl" => Ok(Algo::Rarl),
        other => bail!("unknown algorithm `{other}`: expected ppo or rarl"),
    }
}

impl Train {
    pub fn run(self) -> Result<()> {
        // Resumed without --config, a run goes on under its own config (the
        // flags given still apply, and a change is refused as ever).
        let own_config = match (&self.config, self.resume, &self.out) {
            (None, true, Some(out)) => {
                Some(out.join(experiments::run_files::CONFIG)).filter(|path| path.is_file())
            }
            _ => None,
        };
        let config_file = self.config.clone().or(own_config);
        let mut config = match &config_file {
            Some(path) => TrainConfig::from_file(path).map_err(anyhow::Error::msg)?,
            None => TrainConfig::default(),
        };
        if let Some(name) = &self.algo {
            config.algo = parse_algo(name)?;
        }
        if let Some(kind) = &self.memory {
            config.env.memory = parse_memory(kind)?;
        }
        let mut label = "none".to_owned();
        if config.env.randomized_disturbance.is_some() {
            label = "randomized".to_owned();
        }
        if let Some(argument) = &self.disturbance {
            if config.env.randomized_disturbance.is_some() {
                bail!(
                    "--disturbance {argument}: the config randomises the disturbance (`[env.randomized_disturbance]`), so every episode draws its own field; leave out --disturbance, or the randomisation"
                );
            }
            let named = resolve_disturbance(argument).map_err(anyhow::Error::msg)?;
            // A field called by its path (`fields/swirl.toml`) names a run,
            // not folders.
            label = experiments::path_component(&named.label);
            config.env.disturbance = named.field;
        } else if config.env.disturbance != disturbances::Field::Zero {
            label = config.env.disturbance.kind().to_owned();
        }
        if let Some(seed) = self.seed {
            config.ppo.seed = seed;
        }
        if let Some(iterations) = self.iterations {
            if iterations == 0 {
                bail!("--iterations must be at least 1, got 0");
            }
            config.ppo.iterations = iterations;
        }
        // A refusal that the file alone would not meet comes of the flags,
        // and the message says so.
        let flagged = self.algo.is_some()
            || self.memory.is_some()
            || self.disturbance.is_some()
            || self.seed.is_some()
            || self.iterations.is_some();
        config.validate().map_err(|e| match &config_file {
            Some(path)
                if flagged
                    && TrainConfig::from_file(path).is_ok_and(|alone| alone.validate().is_ok()) =>
            {
                anyhow::anyhow!("config file {} with the flags given: {e}", path.display())
            }
            Some(path) => anyhow::anyhow!("config file {}: {e}", path.display()),
            None => anyhow::Error::msg(e),
        })?;
        let out = self.out.unwrap_or_else(|| {
            let memory = match config.env.memory {
                Memory::None => String::new(),
                Memory::State => "-memory".to_owned(),
                other => format!("-{other}"),
            };
            let name = match config.algo {
                Algo::Ppo => format!("ppo-{label}{memory}"),
                Algo::Rarl if label == "none" => format!("rarl{memory}"),
                Algo::Rarl => format!("rarl-{label}{memory}"),
            };
            PathBuf::from(format!("runs/{name}-seed{}", config.ppo.seed))
        });
        // A run stopped before it wrote its config kept nothing: resumed
        // with its settings it starts over, as one stopped before its first
        // checkpoint does; without them, what to train is not known.
        let mut resume = self.resume;
        if resume && experiments::stopped_before_its_config(&out) {
            if config_file.is_none() && !flagged {
                bail!(
                    "cannot resume: {} holds no run: it was stopped before its config.toml was written, so it kept nothing; start it over with its settings (--config, --algo, --disturbance, ...), with or without --resume",
                    out.display()
                );
            }
            note!(
                "{}: the run was stopped before its config.toml was written: starting it over",
                out.display()
            );
            resume = false;
        }
        let summary = run_training(
            &out,
            &config,
            RunOptions {
                resume,
                quiet: self.quiet,
            },
            None,
        )
        .map_err(anyhow::Error::msg)?;
        out!("{}", summary_markdown(&summary))?;
        outln!("run directory: {}", out.display())?;
        Ok(())
    }
}
