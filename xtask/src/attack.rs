//! `cargo xtask attack`: train a worst-case attacker against a frozen vehicle
//! and report the vehicle's return under every attacker.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use disturbances::short_number;
use dynamics::EnvConfig;
use experiments::{
    ATTACKERS, AttackConfig, FolderLock, Target, attack, check_not_an_input, check_writable,
    load_agent, write_atomic,
};

/// The files `--out DIR` receives: the report, the trained attacker and its
/// training log.
const OUT_FILES: [&str; 3] = ["attack.json", "attacker.json", "log_attacker.csv"];

/// Train an attacker (PPO, no entropy bonus, pushes of a fixed length at an
/// angle from the direction away from the goal) against a frozen vehicle, and
/// report the vehicle's return under no push, random pushes, the analytic
/// attacker (straight away from the goal) and the trained one. Exits non-zero
/// if the trained attacker hurts less than the analytic one.
#[derive(clap::Args)]
pub struct Attack {
    /// The vehicle: a run directory, or a checkpoint file in one.
    #[arg(long, value_name = "DIR_OR_FILE", required_unless_present = "baseline")]
    checkpoint: Option<PathBuf>,
    /// Attack the paper's baseline θ = atan2(−y, −x) instead of a checkpoint.
    #[arg(long, conflicts_with = "checkpoint")]
    baseline: bool,
    /// The length of every push (the thrust is 1; the paper's nature pushes 0.5).
    #[arg(long, default_value_t = AttackConfig::default().budget)]
    budget: f64,
    /// PPO iterations (of 10000 steps) to train the attacker.
    #[arg(long, default_value_t = AttackConfig::default().iterations)]
    iterations: u32,
    /// Seeds the attacker, its training starts and the random pushes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The vehicle samples its actions (the authors' protocol) instead of taking its mean.
    #[arg(long)]
    stochastic: bool,
    /// A CSV of start states with the header `x,y,vx,vy` to score on [default: the paper's 100 test starts].
    #[arg(long, value_name = "FILE")]
    starts: Option<PathBuf>,
    /// Write the report (`attack.json`), the trained attacker (`attacker.json`)
    /// and its training log (`log_attacker.csv`) into this directory: never
    /// over an earlier report, an input (the starts, the vehicle) or a run's
    /// own files; the vehicle's run folder may take them, beside it.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

impl Attack {
    pub fn run(self) -> Result<()> {
        let config = AttackConfig {
            budget: self.budget,
            seed: self.seed,
            iterations: self.iterations,
            vehicle_stochastic: self.stochastic,
            ..AttackConfig::default()
        };
        config
            .validate()
            .map_err(|e| anyhow::anyhow!("attack: {e}"))?;
        let (starts, starts_label) = crate::baseline::starts_or_paper(self.starts.as_deref())?;
        // The folder is this attack's until its files are written: a second
        // attack into it at once is refused, where both passed the check
        // for a report below and left one's report beside the other's
        // attacker.
        let mut _lock = None;
        if let Some(dir) = &self.out {
            if dir.exists() && !dir.is_dir() {
                bail!(
                    "--out {} is a file: --out names a folder (the report, the attacker and its log go in it)",
                    dir.display()
                );
            }
            _lock = Some(
                FolderLock::acquire(dir, &format!("attack folder {}", dir.display()))
                    .map_err(anyhow::Error::msg)?,
            );
            // Under the lock, which every writer of these files takes, a
            // temporary of one is a killed attack's, whatever its age.
            for file in OUT_FILES {
                ppo::remove_temporaries(dir, file, std::time::Duration::ZERO);
            }
            // An earlier report is another attack's result: never replaced.
            if dir.join("attack.json").exists() {
                bail!(
                    "--out {} already holds an attack report (attack.json): choose another folder, or remove it first",
                    dir.display()
                );
            }
            // Never over the command's inputs: the starts, the vehicle.
            let mut inputs: Vec<&Path> = self.checkpoint.iter().map(PathBuf::as_path).collect();
            inputs.extend(self.starts.as_deref());
            for file in OUT_FILES {
                check_not_an_input(&dir.join(file), "--out", &inputs)
                    .map_err(anyhow::Error::msg)?;
            }
            check_writable(&dir.join("attack.json")).map_err(anyhow::Error::msg)?;
        }
        let saved;
        let (target, env, name) = match &self.checkpoint {
            Some(path) => {
                saved = load_agent(path).map_err(anyhow::Error::msg)?;
                (
                    Target::Agent(&saved.agent),
                    saved.env.clone(),
                    path.display().to_string(),
                )
            }
            None => (
                Target::Baseline,
                EnvConfig::default(),
                "the baseline".into(),
            ),
        };
        let bar = experiments::progress_bar(u64::from(config.iterations), self.quiet);
        bar.set_message("training the attacker");
        let result = attack(target, &env, &starts, &config, Some(&bar));
        bar.finish_and_clear();
        let result = result.map_err(anyhow::Error::msg)?;
        let report = &result.report;
        // The files first: a failure to print loses none of them.
        if let Some(dir) = &self.out {
            let json = |value: serde_json::Result<String>| value.expect("serialises") + "\n";
            let contents = [
                json(serde_json::to_string_pretty(report)),
                json(serde_json::to_string_pretty(&result.attacker)),
                experiments::logs_csv(&result.log),
            ];
            // The report last: it marks the folder as holding an attack
            // (see above), so a write that fails before it leaves none.
            for (file, contents) in OUT_FILES.into_iter().zip(contents).rev() {
                let path = dir.join(file);
                write_atomic(&path, contents.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
            }
        }
        outln!(
            "{name} ({} actions) under pushes of length {} on {starts_label}; attacker trained for {} iterations (seed {}):\n",
            if self.stochastic { "sampled" } else { "mean" },
            short_number(config.budget),
            config.iterations,
            config.seed
        )?;
        outln!("| attacker | discounted | undiscounted | reached goal |\n|---|---|---|---|")?;
        for name in ATTACKERS {
            let summary = report.outcomes(name).summary();
            outln!(
                "| {name} | {:.3} ± {:.2} | {:.2} ± {:.2} | {:.0} % |",
                summary.discounted.mean,
                summary.discounted.std,
                summary.undiscounted.mean,
                summary.undiscounted.std,
                100.0 * summary.success_rate
            )?;
        }
        let (worst, worst_return) = report.worst();
        outln!(
            "\nworst case: {worst_return:.3} ({worst}); the trained attacker is iteration {} of {}, the most harmful on {} validation starts (0: the analytic attack it starts as)",
            report.selected_iteration,
            config.iterations,
            config.validation_starts
        )?;
        if let Some(dir) = &self.out {
            outln!("wrote {}", dir.display())?;
        }
        if !report.trained_learnt() {
            bail!(
                "the trained attacker has not learnt: it costs the vehicle {} steps over the starts, the analytic attacker {} (return {:.3} against {:.3}); train it longer with --iterations, or try another --seed",
                report.steps("trained"),
                report.steps("analytic"),
                report.mean_return("trained"),
                report.mean_return("analytic")
            );
        }
        Ok(())
    }
}
