//! Chooses the compensating controller's velocity gain (and a floor under its
//! target speed) on a validation suite, never the held-out one: for each
//! gain, the controller's mean steps behind the oracle over the suite, how
//! many fields it is within 2 steps on, and its worst field; then the same
//! for the intercepting controller ([`dynamics::intercept_heading`]), which
//! has nothing to tune.
//!
//! ```sh
//! cargo xtask suite --out /tmp/validation.toml --name validation --seed 31337 --starts-seed 31338 --no-oracle
//! cargo run --release -p experiments --example compensator_gain -- /tmp/validation.toml 0 0.25 0.5 0.75 1 1.5 2 3
//! MIN_SPEED=0,0.75,1,1.25,1.5 cargo run --release -p experiments --example compensator_gain -- /tmp/validation.toml 0.25 0.5 0.75 1
//! ```
//!
//! `MIN_SPEED` (m/s; a comma-separated list scores each; default 0, no
//! floor) is the floor under the target speed
//! ([`dynamics::compensator_heading_with_gain`]). The controller's own
//! choice, gain `k_f` = 0.5 with the floor [`dynamics::compensator_floor`]
//! = 1 m/s, came from these runs.

use dynamics::EnvConfig;
use experiments::{Compensator, Intercept, PAPER_GAMMA, Policy, Suite, evaluate, oracle_suite};
use oracle::OracleOptions;

fn mean_length(lengths: impl Iterator<Item = u32>) -> f64 {
    let (sum, count) = lengths.fold((0.0, 0usize), |(s, n), l| (s + f64::from(l), n + 1));
    sum / count as f64
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (file, gains) = args
        .split_first()
        .ok_or("usage: compensator_gain SUITE.toml GAIN...")?;
    let suite = Suite::from_file(file.as_ref())?;
    let env = Compensator::env(&EnvConfig::default());
    let starts = suite.starts(&env);
    let min_speeds: Vec<f64> = match std::env::var("MIN_SPEED") {
        Ok(text) => text
            .split(',')
            .map(|item| {
                item.trim()
                    .parse()
                    .map_err(|e| format!("MIN_SPEED `{item}`: {e}"))
            })
            .collect::<Result<_, _>>()?,
        Err(_) => vec![0.0],
    };
    let oracle = oracle_suite(
        &suite,
        &EnvConfig::default(),
        &OracleOptions::default(),
        2,
        None,
    )?;
    let gains = gains
        .iter()
        .map(|gain| gain.parse().map_err(|e| format!("gain `{gain}`: {e}")))
        .collect::<Result<Vec<f64>, _>>()?;
    // A policy's mean steps behind the oracle over the suite, the fields it
    // is within 2 steps on, and its worst field.
    let score = |make: &dyn Fn(&EnvConfig) -> Box<dyn Policy>| -> Result<String, String> {
        let (mut total, mut within, mut worst) = (0.0, 0, (f64::MIN, String::new()));
        for (field, oracle) in suite.fields.iter().zip(&oracle) {
            let config = env.under(field.disturbance.clone());
            let episodes = evaluate(make(&config).as_mut(), &starts, &config, PAPER_GAMMA)
                .map_err(|e| format!("{}: {e}", field.name))?;
            let behind = mean_length(episodes.iter().map(|e| e.length))
                - mean_length(oracle.lengths.iter().copied());
            total += behind;
            within += usize::from(behind <= 2.0);
            if behind > worst.0 {
                worst = (behind, field.name.clone());
            }
        }
        Ok(format!(
            "{:+.2} steps behind the oracle, within 2 steps on {within} of {} fields, worst {} ({:+.2})",
            total / suite.fields.len() as f64,
            suite.fields.len(),
            worst.1,
            worst.0
        ))
    };
    for (&min_speed, &gain) in min_speeds
        .iter()
        .flat_map(|m| gains.iter().map(move |g| (m, g)))
    {
        let line = score(&|config| {
            Box::new(Compensator {
                gain,
                min_speed,
                ..Compensator::new(config)
            })
        })?;
        println!("gain {gain}, min speed {min_speed}: {line}");
    }
    let line = score(&|config| Box::new(Intercept::new(config)))?;
    println!("intercepting controller (dynamics::intercept_heading): {line}");
    Ok(())
}
