//! `cargo xtask oracle`: the minimum-time planner that knows the field,
//! beside the baseline, on any starts.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use dynamics::EnvConfig;
use experiments::{
    Baseline, Episode, EvalSummary, PAPER_GAMMA, Policy, check_not_an_input, check_writable,
    evaluate, file_name_for, resolve_disturbance, write_atomic,
};
use oracle::{Oracle as Planner, OracleOptions, Plan, PlanReplay};

/// Plan minimum-time headings under a known disturbance and compare them with the baseline.
#[derive(clap::Args)]
pub struct Oracle {
    /// A disturbance: swirl, current_v, current_h, constant, zero, or a TOML
    /// file describing a field.
    #[arg(long, value_name = "NAME_OR_TOML", value_parser = crate::disturbance_argument())]
    disturbance: String,
    /// A CSV of start states with the header `x,y,vx,vy` [default: the paper's 100 test starts].
    #[arg(long, value_name = "FILE")]
    starts: Option<PathBuf>,
    /// Where to write the per-start plans as CSV [default: results/oracle/<disturbance>.csv].
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
    /// The seed of the planner's random initial guesses.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Random smooth heading profiles tried per number of steps, 0 to
    /// 10000 (`oracle::MAX_GUESSES`: about 12 minutes over the paper's 100
    /// test starts) [default: the planner's, 6].
    #[arg(long, value_name = "N", value_parser = up_to(oracle::MAX_GUESSES))]
    random_guesses: Option<usize>,
    /// The most L-BFGS iterations per initial guess, 1 to 100000 [default:
    /// the planner's, 300].
    #[arg(long, value_name = "N", value_parser = up_to(oracle::MAX_ITERATIONS))]
    max_iterations: Option<usize>,
    /// Numbers of steps still tried below one where every guess failed [default: the planner's].
    #[arg(long, value_name = "N")]
    extra_levels: Option<usize>,
}

/// A count flag's parser: a whole number from 0 to `max`, refused by clap
/// with the flag's name, the value and the range otherwise.
fn up_to(max: usize) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(0..=max as u64)
}

/// Replays plans as an evaluation policy (the trait and the type live in two
/// other crates, hence the wrapper).
struct Replayed(PlanReplay);

impl Policy for Replayed {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        self.0.act(observations, obs_dim, actions);
    }
}

impl Oracle {
    pub fn run(self) -> Result<()> {
        let named = resolve_disturbance(&self.disturbance).map_err(anyhow::Error::msg)?;
        let (starts, starts_label) = crate::baseline::starts_or_paper(self.starts.as_deref())?;
        let config = EnvConfig::with_disturbance(named.field.clone());
        let defaults = OracleOptions::default();
        let options = OracleOptions {
            seed: self.seed,
            gamma: PAPER_GAMMA,
            random_guesses: self.random_guesses.unwrap_or(defaults.random_guesses),
            max_iterations: self.max_iterations.unwrap_or(defaults.max_iterations),
            extra_levels: self.extra_levels.unwrap_or(defaults.extra_levels),
            ..defaults
        };
        let planner = Planner::new(config.clone(), options)?;
        let out = self.out.clone().unwrap_or_else(|| {
            // A label that is a path names the file by the whole path, so
            // that no two fields share an output.
            PathBuf::from(format!(
                "results/oracle/{}.csv",
                file_name_for(&named.label)
            ))
        });
        // Never over the command's inputs: the starts, the field's file.
        let mut inputs = vec![Path::new(&self.disturbance)];
        inputs.extend(self.starts.as_deref());
        check_not_an_input(&out, "--out", &inputs).map_err(anyhow::Error::msg)?;
        check_writable(&out).map_err(anyhow::Error::msg)?;

        let cpu_before = cpu_seconds();
        let wall = Instant::now();
        let plans = planner.plan_all(&starts);
        let wall_seconds = wall.elapsed().as_secs_f64();
        let cpu = cpu_before.zip(cpu_seconds()).map(|(a, b)| b - a);

        // Score the plans through the evaluation protocol itself, as any policy.
        let oracle_episodes = evaluate(
            &mut Replayed(PlanReplay::new(&plans)),
            &starts,
            &config,
            PAPER_GAMMA,
        )
        .map_err(|e| anyhow::anyhow!("oracle replay: {e}"))?;
        check_agreement(&plans, &oracle_episodes)?;
        let baseline_episodes = evaluate(&mut Baseline, &starts, &config, PAPER_GAMMA)
            .map_err(|e| anyhow::anyhow!("baseline: {e}"))?;
        if let Some((i, plan)) = plans
            .iter()
            .enumerate()
            .find(|(i, plan)| plan.steps > baseline_episodes[*i].length)
        {
            bail!(
                "start {i}: the oracle's plan takes {} steps, the baseline {}",
                plan.steps,
                baseline_episodes[i].length
            );
        }

        // The file first: a failure to print loses none of it.
        write_atomic(&out, plans_csv(&plans).as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
        let oracle_summary = EvalSummary::of(&oracle_episodes);
        let baseline_summary = EvalSummary::of(&baseline_episodes);
        outln!(
            "Oracle under `{}` on {starts_label} (γ = {PAPER_GAMMA}, seed {}):\n",
            named.label,
            self.seed
        )?;
        outln!("| policy | discounted | undiscounted | success | mean steps |")?;
        outln!("|---|---|---|---|---|")?;
        for (name, summary) in [
            ("oracle (knows the field)", &oracle_summary),
            ("baseline", &baseline_summary),
        ] {
            outln!(
                "| {name} | {:.3} ± {:.2} | {:.2} ± {:.2} | {:.0} % | {:.2} |",
                summary.discounted.mean,
                summary.discounted.std,
                summary.undiscounted.mean,
                summary.undiscounted.std,
                100.0 * summary.success_rate,
                summary.mean_length
            )?;
        }
        let optimal = plans.iter().filter(|plan| plan.is_optimal()).count();
        let improved = plans
            .iter()
            .filter(|plan| plan.steps < plan.baseline_steps)
            .count();
        let bound = plans
            .iter()
            .map(|plan| f64::from(plan.lower_bound_steps))
            .sum::<f64>()
            / plans.len() as f64;
        outln!(
            "\n{improved} of {} plans beat the baseline; {optimal} are proven minimum-time; \
             mean lower bound {bound:.2} steps.",
            plans.len()
        )?;
        match cpu {
            Some(cpu) => outln!("Planning took {cpu:.3} CPU seconds ({wall_seconds:.3} s wall).")?,
            None => outln!("Planning took {wall_seconds:.3} s wall (CPU time unavailable).")?,
        }
        outln!("wrote {}", out.display())?;
        Ok(())
    }
}

/// Fails unless the protocol's episodes are the plans' own (length, arrival,
/// returns): the planner and the evaluation must agree on every start.
fn check_agreement(plans: &[Plan], episodes: &[Episode]) -> Result<()> {
    for (i, (plan, episode)) in plans.iter().zip(episodes).enumerate() {
        if plan.steps != episode.length
            || plan.reached() != episode.reached
            || plan.discounted_return != episode.discounted_return
        {
            bail!(
                "start {i}: the plan says {} steps (reached {}), the evaluation {} (reached {})",
                plan.steps,
                plan.reached(),
                episode.length,
                episode.reached
            );
        }
    }
    Ok(())
}

/// One row per start: the start, the plan's length and arrival, its bound,
/// the baseline's length, the returns, and the headings in radians
/// (`;`-separated, shortest round-trip decimals: `[cos θ, sin θ]` of each
/// replays the plan exactly).
fn plans_csv(plans: &[Plan]) -> String {
    let mut text = String::from(
        "episode,x,y,vx,vy,steps,reached,arrival_step,lower_bound_steps,optimal,method,\
         baseline_steps,undiscounted_return,discounted_return,headings\n",
    );
    for (index, plan) in plans.iter().enumerate() {
        let s = plan.start;
        let headings: Vec<String> = plan.angles.iter().map(|a| format!("{a:?}")).collect();
        let _ = writeln!(
            text,
            "{index},{:?},{:?},{:?},{:?},{},{},{},{},{},{},{},{:?},{:?},{}",
            s.x,
            s.y,
            s.vx,
            s.vy,
            plan.steps,
            plan.reached(),
            plan.arrival_step.map(|n| n.to_string()).unwrap_or_default(),
            plan.lower_bound_steps,
            plan.is_optimal(),
            plan.method.name(),
            plan.baseline_steps,
            plan.undiscounted_return,
            plan.discounted_return,
            headings.join(";")
        );
    }
    text
}

/// The CPU time of this thread so far, in seconds, from the kernel's
/// scheduler statistics (Linux; `None` elsewhere). Planning is
/// single-threaded, so this is its CPU time.
fn cpu_seconds() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanoseconds: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(nanoseconds * 1e-9)
}
