//! Chooses the settings of the controller that identifies a swirl from the
//! measured path and plans under it
//! ([`dynamics::intercept_heading_identified`], the method
//! `intercept_swirl`, is the default `LAG = 2`, `TOL = 0.02`). A swirl's disturbance is
//! perpendicular to the line from its centre, so the normals to two
//! measured disturbances cross at the centre, and the magnitude gives `b`.
//! Every step it fits a swirl to the newest measurement and the one `LAG`
//! steps before (default 2, within the path controller's three steps of
//! history), checks it against the last `LAG + 1` measurements (each within
//! `TOL`, default 2 %, of its magnitude), and where it fits flies the
//! controller's plan under it (the refined search of constant headings that
//! the `known_field` example scores under the true field); elsewhere it is the path controller
//! ([`dynamics::intercept_heading_along_path`]).
//!
//! ```sh
//! cargo run --release -p experiments --example swirl_identification -- configs/validation.toml
//! FAMILY=swirl TOL=0.05 LAG=4 cargo run --release -p experiments --example swirl_identification -- configs/validation.toml
//! TURN=1 cargo run --release -p experiments --example swirl_identification -- configs/validation.toml
//! TURN=1 HOLD=16 cargo run --release -p experiments --example swirl_identification -- configs/validation.toml
//! ```
//!
//! With `TURN` set, the plan under the swirl also flies steering at
//! constant angles to the goal's bearing
//! ([`dynamics::earliest_refined_turning_under`], the method
//! `intercept_swirl_turning`).
//!
//! With `HOLD=k`, a plan made under an identified swirl is followed for
//! `k` steps (its constant heading kept, or its steering angle to the
//! goal's bearing held, the heading worked out afresh each step) while
//! the measurements still fit a swirl, and made again only then: what
//! planning `k` times less often costs.
//!
//! It prints the mean steps behind the oracle, the fields within 2 steps,
//! and per field the gap and (in brackets) the mean number of steps an
//! episode flew under an identified swirl.

use disturbances::Field;
use dynamics::{EnvConfig, Measurement, State, Vehicle};
use experiments::{Intercept, PAPER_GAMMA, Policy, Suite, evaluate, oracle_suite};
use oracle::OracleOptions;

/// The controller of one episode: its measurements so far, newest last.
struct Id {
    vehicle: Vehicle,
    history: Vec<([f64; 2], [f64; 2])>,
    path: Intercept,
    tolerance: f64,
    lag: usize,
    hits: usize,
    turning: bool,
    /// Steps a plan is followed for (`HOLD`, default 1: replanned every step).
    hold: usize,
    /// The plan being followed and the steps left of it.
    held: Option<(Held, usize)>,
    /// Plans made.
    plans: usize,
}

/// A plan followed for several steps.
#[derive(Clone, Copy)]
enum Held {
    /// A constant heading.
    Heading([f64; 2]),
    /// Steering at this angle to the goal's bearing.
    Steer(f64),
}

impl Held {
    /// The heading this plan gives at `state`.
    fn heading(self, state: &State) -> [f64; 2] {
        match self {
            Held::Heading(u) => u,
            Held::Steer(angle) => {
                let distance = state.x.hypot(state.y);
                let (gx, gy) = (-state.x / distance, -state.y / distance);
                let (sin, cos) = angle.sin_cos();
                [gx * cos - gy * sin, gx * sin + gy * cos]
            }
        }
    }
}

impl Id {
    /// The controller's plan under `field`
    /// ([`dynamics::earliest_refined_heading`], its settings; with `TURN`
    /// set, [`dynamics::earliest_refined_turning_under`], plans that turn
    /// as well).
    fn plan_under(&self, field: &Field, start: &State) -> Held {
        let at = |x, y| field.at(x, y);
        let (coarse, refinements) = (
            dynamics::IDENTIFIED_HEADINGS,
            dynamics::IDENTIFIED_REFINEMENTS,
        );
        let vehicle = &self.vehicle;
        let constant =
            dynamics::earliest_refined_heading(start, at, vehicle, 1.0, coarse, refinements, 202);
        if self.turning {
            let turning = dynamics::earliest_refined_turning_under(
                start,
                field,
                vehicle,
                1.0,
                coarse,
                refinements,
                202,
            );
            if turning != constant {
                // Steering: its angle from the goal's bearing.
                let [ux, uy] = turning.0;
                let (gx, gy) = (-start.x, -start.y);
                return Held::Steer((gx * uy - gy * ux).atan2(gx * ux + gy * uy));
            }
        }
        Held::Heading(constant.0)
    }
}

impl Policy for Id {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        let s = State::from_array([
            observations[0],
            observations[1],
            observations[2],
            observations[3],
        ]);
        let measured: [Option<Measurement>; 3] =
            dynamics::measurements(&s, &observations[4..22], &self.vehicle);
        if let Some(m) = measured[0] {
            self.history.push((m.position, m.disturbance));
        }
        let h = &self.history;
        let mut heading = None;
        if h.len() > self.lag {
            let newest = h[h.len() - 1];
            let older = h[h.len() - 1 - self.lag];
            let measured = |(position, disturbance)| Measurement {
                position,
                disturbance,
            };
            if let Some(field) = dynamics::swirl_through(measured(newest), measured(older)) {
                let fits = h.iter().rev().take(self.lag + 1).all(|(p, d)| {
                    let f = field.at(p[0], p[1]);
                    (f[0] - d[0]).hypot(f[1] - d[1]) <= self.tolerance * d[0].hypot(d[1]).max(1e-3)
                });
                if fits {
                    let plan = match self.held {
                        Some((plan, left)) if left > 0 => {
                            self.held = Some((plan, left - 1));
                            plan
                        }
                        _ => {
                            let plan = self.plan_under(&field, &s);
                            self.plans += 1;
                            self.held = Some((plan, self.hold - 1));
                            plan
                        }
                    };
                    heading = Some(plan.heading(&s));
                    self.hits += 1;
                }
            }
        }
        if heading.is_none() {
            self.held = None;
        }
        let heading = heading.unwrap_or_else(|| {
            let mut a = [0.0; 2];
            self.path.act(observations, obs_dim, &mut a);
            a
        });
        actions.copy_from_slice(&heading);
    }
}

fn main() {
    let file = std::env::args().nth(1).unwrap();
    let suite = Suite::from_file(file.as_ref()).unwrap();
    let base = EnvConfig::default();
    let path = Intercept::along_path(&base);
    let env = path.env(&base);
    let starts = suite.starts(&env);
    let oracle: Vec<f64> = oracle_suite(&suite, &base, &OracleOptions::default(), 2, None)
        .unwrap()
        .iter()
        .map(|o| o.lengths.iter().map(|&l| f64::from(l)).sum::<f64>() / o.lengths.len() as f64)
        .collect();
    let tolerance: f64 = std::env::var("TOL")
        .map(|v| v.parse().unwrap())
        .unwrap_or(0.02);
    let lag: usize = std::env::var("LAG")
        .map(|v| v.parse().unwrap())
        .unwrap_or(2);
    let hold: usize = std::env::var("HOLD")
        .map(|v| v.parse().unwrap())
        .unwrap_or(1)
        .max(1);
    let (mut total, mut within, mut n, mut plans, mut hits_all) = (0.0, 0, 0, 0, 0);
    let mut per = String::new();
    for (field, o) in suite.fields.iter().zip(&oracle) {
        if std::env::var("FAMILY").is_ok_and(|f| f != field.family()) {
            continue;
        }
        let config = env.under(field.disturbance.clone());
        let mut lengths = 0.0;
        let mut hits = 0;
        for start in &starts {
            let mut c = Id {
                vehicle: config.vehicle(),
                history: Vec::new(),
                path,
                tolerance,
                lag,
                hits: 0,
                turning: std::env::var("TURN").is_ok(),
                hold,
                held: None,
                plans: 0,
            };
            let e = evaluate(&mut c, std::slice::from_ref(start), &config, PAPER_GAMMA).unwrap();
            lengths += e[0].length as f64;
            hits += c.hits;
            plans += c.plans;
        }
        hits_all += hits;
        let gap = lengths / starts.len() as f64 - o;
        per.push_str(&format!(
            " {}:{:.2}({})",
            field.name,
            gap,
            hits / starts.len()
        ));
        total += gap;
        within += usize::from(gap <= 2.0);
        n += 1;
    }
    println!(
        "tol {tolerance} lag {lag} hold {hold}: {:+.2} within {within}/{n}, {plans} plans for {hits_all} steps under a swirl\n {per}",
        total / n as f64
    );
}
