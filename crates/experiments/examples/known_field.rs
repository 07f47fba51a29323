//! A diagnostic, not a method: how near the oracle a controller that knew
//! the field could come with the intercepting controller's kind of plan.
//! Every step it flies `K` constant headings (default 32, evenly spaced)
//! under the true field for up to twice the episode's limit and takes the
//! one that arrives first (where none does, the one that comes nearest):
//! [`dynamics::earliest_constant_heading`]; with `REFINE=n`, `K` headings
//! from the one at the goal refined `n` times instead
//! ([`dynamics::earliest_refined_heading`]).
//! Its gap to the oracle bounds what identifying the field would buy a
//! controller that plans constant headings; the rest is what only a plan
//! that turns (the oracle's) finds.
//!
//! ```sh
//! cargo run --release -p experiments --example known_field -- configs/validation.toml
//! K=8 REFINE=3 cargo run --release -p experiments --example known_field -- configs/validation.toml
//! K=64 FAMILY=swirl cargo run --release -p experiments --example known_field -- configs/validation.toml
//! ```

use dynamics::{EnvConfig, State, Vehicle};
use experiments::{PAPER_GAMMA, Policy, Suite, evaluate, oracle_suite};
use oracle::OracleOptions;

/// The earliest-arriving constant heading among `headings`, flown under
/// `field` ([`dynamics::earliest_constant_heading`]).
struct KnownField {
    field: disturbances::Field,
    vehicle: Vehicle,
    headings: usize,
    refinements: Option<u32>,
    horizon: u32,
    goal_radius: f64,
}

impl KnownField {
    fn heading(&self, start: &State) -> [f64; 2] {
        let field = |x, y| self.field.at(x, y);
        match self.refinements {
            None => dynamics::earliest_constant_heading(
                start,
                field,
                &self.vehicle,
                self.goal_radius,
                self.headings,
                self.horizon,
            ),
            Some(refinements) => dynamics::earliest_refined_heading(
                start,
                field,
                &self.vehicle,
                self.goal_radius,
                self.headings,
                refinements,
                self.horizon,
            ),
        }
        .0
    }
}

impl Policy for KnownField {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        for (row, action) in observations
            .chunks_exact(obs_dim)
            .zip(actions.chunks_exact_mut(2))
        {
            let state = State::from_array([row[0], row[1], row[2], row[3]]);
            action.copy_from_slice(&self.heading(&state));
        }
    }
}

fn main() -> Result<(), String> {
    let file = std::env::args()
        .nth(1)
        .ok_or("usage: known_field SUITE.toml")?;
    let suite = Suite::from_file(file.as_ref())?;
    let base = EnvConfig::default();
    let starts = suite.starts(&base);
    let headings = match std::env::var("K") {
        Ok(k) => k.parse().map_err(|e| format!("K `{k}`: {e}"))?,
        Err(_) => 32,
    };
    let refinements = match std::env::var("REFINE") {
        Ok(r) => Some(r.parse().map_err(|e| format!("REFINE `{r}`: {e}"))?),
        Err(_) => None,
    };
    let family = std::env::var("FAMILY").ok();
    let oracle = oracle_suite(&suite, &base, &OracleOptions::default(), 2, None)?;
    let (mut total, mut within, mut fields) = (0.0, 0, 0);
    for (field, oracle) in suite.fields.iter().zip(&oracle) {
        if family.as_deref().is_some_and(|f| f != field.family()) {
            continue;
        }
        let config = base.under(field.disturbance.clone());
        let mut controller = KnownField {
            field: field.disturbance.clone(),
            vehicle: config.vehicle(),
            headings,
            refinements,
            horizon: dynamics::intercept_horizon(config.max_episode_steps),
            goal_radius: config.goal_radius,
        };
        let episodes = evaluate(&mut controller, &starts, &config, PAPER_GAMMA)
            .map_err(|e| format!("{}: {e}", field.name))?;
        let mean = |lengths: &mut dyn Iterator<Item = u32>| {
            let (sum, n) = lengths.fold((0.0, 0), |(s, n), l| (s + f64::from(l), n + 1));
            sum / f64::from(n)
        };
        let gap = mean(&mut episodes.iter().map(|e| e.length))
            - mean(&mut oracle.lengths.iter().copied());
        println!("{}: {gap:+.2} steps behind the oracle", field.name);
        total += gap;
        within += usize::from(gap <= 2.0);
        fields += 1;
    }
    println!(
        "{headings} headings under the known field: {:+.2} steps behind the oracle, within 2 steps on {within} of {fields} fields",
        total / f64::from(fields)
    );
    Ok(())
}
