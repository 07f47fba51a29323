//! The planner: the exact minimum for uniform fields, a descent over the
//! number of steps with an adjoint-gradient optimiser for any other field.

use std::f64::consts::PI;
use std::fmt;

use dynamics::{ConfigError, EnvConfig, State};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::lbfgs::{Stopping, minimise};
use crate::reach::Reach;
use crate::rollout::{
    baseline_angle, first_arrival, heading_action, replay, rollout_into, step, terminal_cost_into,
};

/// How hard the planner searches. With the defaults the paper's 100 test
/// starts take about a second under any one field (release build, one thread).
///
/// As TOML (every key optional; unknown keys are refused):
/// ```toml
/// seed = 0
/// gamma = 0.9999
/// random_guesses = 6
/// constant_guesses = 8
/// max_iterations = 300
/// extra_levels = 1
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OracleOptions {
    /// Seeds the ChaCha8 RNG of the random initial guesses. Each start's plan
    /// draws from its own RNG seeded with this, so a plan does not depend on
    /// the other starts or their order.
    pub seed: u64,
    /// The discount of [`Plan::discounted_return`] (the paper's γ = 0.9999).
    pub gamma: f64,
    /// Random smooth heading profiles tried per number of steps, after the
    /// warm starts (half of them perturb the best plan so far).
    pub random_guesses: usize,
    /// Constant headings, evenly spaced, tried per number of steps last.
    pub constant_guesses: usize,
    /// The most L-BFGS iterations per initial guess.
    pub max_iterations: usize,
    /// How many more numbers of steps to try below one where every guess
    /// failed (feasibility need not be monotone in the number of steps).
    pub extra_levels: usize,
}

/// The most random or constant guesses per number of steps an
/// [`Oracle`] takes: each costs about 0.07 s over the paper's 100 test
/// starts under the swirl (a release build, one thread of a 2-core AVX2
/// EPYC: 6, 60 and 600 random guesses took 1.4, 5.2 and 44.7 s), so 10 000
/// take about 12 minutes, far beyond any use (600 plan no shorter than the
/// default's 6: 63.28 steps on average either way).
pub const MAX_GUESSES: usize = 10_000;

/// The most L-BFGS iterations per guess an [`Oracle`] takes (the default
/// is 300).
pub const MAX_ITERATIONS: usize = 100_000;

impl Default for OracleOptions {
    fn default() -> OracleOptions {
        OracleOptions {
            seed: 0,
            gamma: 0.9999,
            random_guesses: 6,
            constant_guesses: 8,
            max_iterations: 300,
            extra_levels: 1,
        }
    }
}

/// Why an [`Oracle`] could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum OracleError {
    /// The environment config is invalid.
    Config(ConfigError),
    /// An option is out of its range; the message says which and why.
    Invalid {
        /// The option's name.
        parameter: &'static str,
        /// What the value must be.
        requirement: &'static str,
        /// The value given, as text.
        value: String,
    },
}

impl fmt::Display for OracleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OracleError::Config(err) => err.fmt(f),
            OracleError::Invalid {
                parameter,
                requirement,
                value,
            } => write!(
                f,
                "oracle options: `{parameter}` must be {requirement}, got {value}"
            ),
        }
    }
}

impl std::error::Error for OracleError {}

impl From<ConfigError> for OracleError {
    fn from(err: ConfigError) -> OracleError {
        OracleError::Config(err)
    }
}

/// How a plan was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanMethod {
    /// The closed form of a uniform field: the plan is a minimum-time plan.
    Exact,
    /// The gradient search of a non-uniform field (near-minimum time).
    Optimised,
    /// Nothing better than the baseline was found (or nothing can arrive at
    /// all): the plan is the baseline's own headings.
    Baseline,
}

impl PlanMethod {
    /// The method's name in result files: `exact`, `optimised`, `baseline`.
    pub fn name(self) -> &'static str {
        match self {
            PlanMethod::Exact => "exact",
            PlanMethod::Optimised => "optimised",
            PlanMethod::Baseline => "baseline",
        }
    }
}

/// An open-loop plan from one start, as replayed through the environment.
///
/// Every field is what a fresh `NavEnv` did when `reset_to(start)` and
/// stepped with `headings`: the plan is achievable by construction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// The start it runs from.
    pub start: State,
    /// The heading of each step in radians, one per step taken.
    pub angles: Vec<f64>,
    /// The raw action of each step, `[cos θ, sin θ]` of `angles`: what to pass
    /// to `NavEnv::step`.
    pub headings: Vec<[f64; 2]>,
    /// The states `s_0 ..= s_steps`.
    pub trajectory: Vec<State>,
    /// The step after which the vehicle is within the goal, or `None` if the
    /// episode is truncated. Where `lower_bound_steps` is also
    /// `max_episode_steps`, no plan at all arrives in time; otherwise none
    /// was found.
    pub arrival_step: Option<u32>,
    /// The episode's length: the arrival step, or `max_episode_steps`.
    pub steps: u32,
    /// `−steps`.
    pub undiscounted_return: f64,
    /// `Σ_{t=1}^{steps} −γ^(t−1)`, summed as the evaluation protocol sums it.
    pub discounted_return: f64,
    /// A proven lower bound on the episode length of any plan from this
    /// start (exact for uniform fields; the enclosing-disc bound otherwise).
    pub lower_bound_steps: u32,
    /// The episode length of the paper's baseline from this start.
    pub baseline_steps: u32,
    /// How the plan was found.
    pub method: PlanMethod,
}

impl Plan {
    /// Whether the plan reaches the goal.
    pub fn reached(&self) -> bool {
        self.arrival_step.is_some()
    }

    /// Whether the plan is proven minimum-time: its length meets the lower bound.
    pub fn is_optimal(&self) -> bool {
        self.steps == self.lower_bound_steps
    }
}

/// `Σ_{t=1}^{steps} −γ^(t−1)`: the discounted return of an episode of `steps`
/// steps at −1 per step, summed in the order (and with the `powf`) of the
/// evaluation protocol, so that the two agree bit for bit.
///
/// The partial sums are kept per thread for the last `gamma` (the tables
/// ask for millions of these): each is the previous one minus `γ^(t−1)`,
/// the same operations in the same order as summing afresh.
pub fn discounted_return(steps: u32, gamma: f64) -> f64 {
    /// Episodes longer than this are summed afresh rather than kept.
    const KEPT: u32 = 1 << 16;
    if steps > KEPT {
        return summed_afresh(steps, gamma);
    }
    PARTIAL_SUMS.with(|cell| {
        let mut cache = cell.borrow_mut();
        let (bits, sums) = &mut *cache;
        if *bits != gamma.to_bits() || sums.is_empty() {
            *bits = gamma.to_bits();
            sums.clear();
            sums.push(0.0);
        }
        while sums.len() <= steps as usize {
            let t = u32::try_from(sums.len()).expect("at most KEPT + 1 sums");
            let next = sums[sums.len() - 1] - gamma.powf(f64::from(t - 1));
            sums.push(next);
        }
        sums[steps as usize]
    })
}

/// [`discounted_return`] summed afresh.
fn summed_afresh(steps: u32, gamma: f64) -> f64 {
    // The protocol adds `γ^(t−1) · (−1)`: adding that is subtracting `γ^(t−1)`, bit for bit.
    (1..=steps).fold(0.0, |sum, t| sum - gamma.powf(f64::from(t - 1)))
}

thread_local! {
    /// `γ`'s bits and the partial sums `Σ_{t=1}^{n} −γ^(t−1)`, `n = 0, 1, ...`.
    static PARTIAL_SUMS: std::cell::RefCell<(u64, Vec<f64>)> =
        const { std::cell::RefCell::new((0, Vec::new())) };
}

/// A minimum-time planner that knows the environment: its vehicle, its field,
/// its goal and its time limit.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{EnvConfig, State};
/// use oracle::{Oracle, OracleOptions, PlanMethod};
///
/// let config = EnvConfig::with_disturbance(Field::named("constant").unwrap());
/// let oracle = Oracle::new(config, OracleOptions::default()).unwrap();
/// let plan = oracle.plan(State { x: 6.0, y: -3.0, vx: 0.0, vy: 1.0 });
/// assert_eq!(plan.method, PlanMethod::Exact);
/// assert!(plan.is_optimal() && plan.steps <= plan.baseline_steps);
/// ```
#[derive(Debug, Clone)]
pub struct Oracle {
    config: EnvConfig,
    options: OracleOptions,
}

/// A plan under construction: the headings of its steps and its first arrival.
#[derive(Debug, Clone)]
struct Candidate {
    angles: Vec<f64>,
    arrival: Option<u32>,
    method: PlanMethod,
}

impl Candidate {
    /// The episode length, with a non-arriving plan one step past the limit
    /// so that any arrival beats it.
    fn rank(&self, max_steps: u32) -> u32 {
        self.arrival.unwrap_or(max_steps + 1)
    }
}

impl Oracle {
    /// A planner for `config`'s environment. It plans thrusts, so an action
    /// prior of the config (a controller a policy corrects) is dropped.
    pub fn new(config: EnvConfig, options: OracleOptions) -> Result<Oracle, OracleError> {
        config.validate()?;
        let config = config.without_prior();
        if !(options.gamma > 0.0 && options.gamma <= 1.0) {
            return Err(OracleError::Invalid {
                parameter: "gamma",
                requirement: "in (0, 1]",
                value: options.gamma.to_string(),
            });
        }
        // Without iterations the planner is the baseline under another name.
        if options.max_iterations == 0 {
            return Err(OracleError::Invalid {
                parameter: "max_iterations",
                requirement: "at least 1",
                value: "0".into(),
            });
        }
        // Each guess is an L-BFGS descent per number of steps: the bounds
        // keep a mistyped count from running for days.
        for (parameter, value, max, requirement) in [
            (
                "random_guesses",
                options.random_guesses,
                MAX_GUESSES,
                "at most 10000",
            ),
            (
                "constant_guesses",
                options.constant_guesses,
                MAX_GUESSES,
                "at most 10000",
            ),
            (
                "max_iterations",
                options.max_iterations,
                MAX_ITERATIONS,
                "at most 100000",
            ),
        ] {
            if value > max {
                return Err(OracleError::Invalid {
                    parameter,
                    requirement,
                    value: value.to_string(),
                });
            }
        }
        Ok(Oracle { config, options })
    }

    /// The environment it plans for.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Its options.
    pub fn options(&self) -> &OracleOptions {
        &self.options
    }

    /// Plans from each of `starts`, in order (each independently, see
    /// [`OracleOptions::seed`]).
    pub fn plan_all(&self, starts: &[State]) -> Vec<Plan> {
        starts.iter().map(|&start| self.plan(start)).collect()
    }

    /// A (near-)minimum-time plan from `start`, never longer than the
    /// baseline's episode from it.
    ///
    /// # Panics
    /// If `start` is not finite.
    pub fn plan(&self, start: State) -> Plan {
        assert!(
            start.is_finite(),
            "Oracle::plan: start {start:?} is not finite"
        );
        let max_steps = self.config.max_episode_steps;
        let goal_radius = self.config.goal_radius;
        let reach = Reach::new(&self.config, &start, max_steps);
        let baseline = self.baseline(&start);
        let lower_bound = reach.first_feasible(goal_radius);
        let mut best = baseline.clone();
        if let Some(lower_bound) = lower_bound {
            if reach.sets[0].exact
                && let Some(exact) = self.exact(&start, &reach, lower_bound)
            {
                best = exact;
            }
            if best.rank(max_steps) > lower_bound {
                let mut rng = ChaCha8Rng::seed_from_u64(self.options.seed);
                best = self.descend(&start, &reach, lower_bound, &baseline, best, &mut rng);
            }
        }
        let lower_bound_steps = lower_bound.unwrap_or(max_steps);
        self.finish(start, best, &baseline, lower_bound_steps)
    }

    /// The baseline's headings along its own trajectory, up to its end.
    fn baseline(&self, start: &State) -> Candidate {
        let vehicle = self.config.vehicle();
        let field = &self.config.disturbance;
        let mut state = *start;
        let mut angles = Vec::new();
        let mut arrival = None;
        for n in 1..=self.config.max_episode_steps {
            let angle = baseline_angle(state.x, state.y);
            angles.push(angle);
            state = step(&vehicle, field, &state, angle);
            if state.distance_to_goal() <= self.config.goal_radius {
                arrival = Some(n);
                break;
            }
        }
        Candidate {
            angles,
            arrival,
            method: PlanMethod::Baseline,
        }
    }

    /// The closed-form plan of a uniform field at the fewest feasible steps,
    /// if the simulator confirms it arrives then.
    fn exact(&self, start: &State, reach: &Reach, steps: u32) -> Option<Candidate> {
        let angles = reach.headings(steps, self.config.goal_radius);
        let arrival = self.arrival(start, &angles)?;
        (arrival <= steps).then_some(Candidate {
            angles,
            arrival: Some(arrival),
            method: PlanMethod::Exact,
        })
    }

    /// The first arrival of `angles` followed from `start`, if any.
    fn arrival(&self, start: &State, angles: &[f64]) -> Option<u32> {
        let mut states = Vec::with_capacity(angles.len() + 1);
        rollout_into(
            &self.config.vehicle(),
            &self.config.disturbance,
            start,
            angles,
            &mut states,
        );
        first_arrival(&states, self.config.goal_radius)
    }

    /// Lowers the number of steps from one below the best plan's while some
    /// initial guess, optimised, still arrives in that many.
    fn descend(
        &self,
        start: &State,
        reach: &Reach,
        lower_bound: u32,
        baseline: &Candidate,
        mut best: Candidate,
        rng: &mut ChaCha8Rng,
    ) -> Candidate {
        let max_steps = self.config.max_episode_steps;
        let mut level = (best.rank(max_steps) - 1).min(max_steps);
        let mut failures = 0;
        while level >= lower_bound && level >= 1 {
            match self.try_level(start, reach, level, baseline, &best, rng) {
                Some(found) => {
                    level = found.rank(max_steps) - 1;
                    best = found;
                    failures = 0;
                }
                None => {
                    failures += 1;
                    if failures > self.options.extra_levels {
                        break;
                    }
                    level -= 1;
                }
            }
        }
        best
    }

    /// Tries to arrive within `steps` steps: minimises the squared distance to
    /// the goal after `steps` steps from each initial guess in turn, and
    /// returns the first plan that arrives by then.
    fn try_level(
        &self,
        start: &State,
        reach: &Reach,
        steps: u32,
        baseline: &Candidate,
        best: &Candidate,
        rng: &mut ChaCha8Rng,
    ) -> Option<Candidate> {
        let vehicle = self.config.vehicle();
        let field = &self.config.disturbance;
        let goal_radius = self.config.goal_radius;
        // The last step's heading does not move the position: optimise the
        // first `steps − 1` and repeat the last of them.
        let variables = steps as usize - 1;
        let complete = |mut angles: Vec<f64>| {
            let last = angles
                .last()
                .copied()
                .unwrap_or_else(|| baseline_angle(start.x, start.y));
            angles.push(last);
            angles
        };
        let stopping = Stopping {
            max_iterations: self.options.max_iterations,
            // Aim for the centre of the goal, well inside it: the margin
            // makes the plan a good warm start for one step fewer.
            target: 1e-6 * goal_radius * goal_radius,
        };
        let mut states = Vec::with_capacity(steps as usize + 1);
        let mut guesses = Guesses::new(self, reach, steps, baseline, best);
        while let Some(mut angles) = guesses.next(rng) {
            debug_assert_eq!(angles.len(), variables);
            minimise(
                |x, gradient| terminal_cost_into(&vehicle, field, start, x, gradient, &mut states),
                &mut angles,
                stopping,
            );
            let angles = complete(angles);
            if let Some(arrival) = self.arrival(start, &angles)
                && arrival <= steps
            {
                let mut angles = angles;
                angles.truncate(arrival as usize);
                return Some(Candidate {
                    angles,
                    arrival: Some(arrival),
                    method: PlanMethod::Optimised,
                });
            }
        }
        None
    }

    /// Replays the best candidate through the environment into a [`Plan`].
    fn finish(
        &self,
        start: State,
        best: Candidate,
        baseline: &Candidate,
        lower_bound_steps: u32,
    ) -> Plan {
        let max_steps = self.config.max_episode_steps;
        let headings: Vec<[f64; 2]> = best.angles.iter().map(|&a| heading_action(a)).collect();
        let replayed = replay(&self.config, start, &headings);
        // Our rollout is the environment's step, operation for operation.
        assert_eq!(
            replayed.arrival_step, best.arrival,
            "Oracle::plan: the environment disagrees with the planner's rollout from {start:?}"
        );
        let steps = replayed.steps();
        assert!(
            lower_bound_steps <= steps,
            "Oracle::plan: a plan of {steps} steps from {start:?} beats the lower bound {lower_bound_steps}"
        );
        let mut angles = best.angles;
        angles.truncate(steps as usize);
        Plan {
            start,
            angles,
            headings: replayed.actions,
            trajectory: replayed.trajectory,
            arrival_step: replayed.arrival_step,
            steps,
            undiscounted_return: -f64::from(steps),
            discounted_return: discounted_return(steps, self.options.gamma),
            lower_bound_steps,
            baseline_steps: baseline.arrival.unwrap_or(max_steps),
            method: best.method,
        }
    }
}

/// The initial guesses for one number of steps, in the order they are tried:
/// the best plan so far cut and stretched to length, the baseline, a
/// constant heading against the drift, random smooth profiles (half around
/// the best plan), evenly spaced constant headings.
struct Guesses<'a> {
    oracle: &'a Oracle,
    reach: &'a Reach,
    variables: usize,
    baseline: &'a Candidate,
    best: &'a Candidate,
    index: usize,
}

impl<'a> Guesses<'a> {
    fn new(
        oracle: &'a Oracle,
        reach: &'a Reach,
        steps: u32,
        baseline: &'a Candidate,
        best: &'a Candidate,
    ) -> Guesses<'a> {
        Guesses {
            oracle,
            reach,
            variables: steps as usize - 1,
            baseline,
            best,
            index: 0,
        }
    }

    fn next(&mut self, rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        let n = self.variables;
        let options = &self.oracle.options;
        let fixed = 4;
        let random = options.random_guesses;
        let constant = options.constant_guesses;
        loop {
            let index = self.index;
            self.index += 1;
            let guess = match index {
                0 => Some(cut(&self.best.angles, n)),
                1 => Some(resample(&self.best.angles, n)),
                2 if self.best.method != PlanMethod::Baseline => {
                    Some(cut(&self.baseline.angles, n))
                }
                2 => None,
                3 => {
                    let [cx, cy] = self.reach.sets[n + 1].centre;
                    Some(vec![(-cy).atan2(-cx); n])
                }
                i if i < fixed + random => {
                    let around_best = (i - fixed) % 2 == 0;
                    Some(smooth_profile(
                        rng,
                        n,
                        around_best.then(|| resample(&self.best.angles, n)),
                    ))
                }
                i if i < fixed + random + constant => {
                    let k = i - fixed - random;
                    let angle = -PI + 2.0 * PI * k as f64 / constant as f64;
                    Some(vec![angle; n])
                }
                _ => return None,
            };
            if guess.is_some() {
                return guess;
            }
        }
    }
}

/// The first `n` angles of `angles`, padded with its last if too short.
fn cut(angles: &[f64], n: usize) -> Vec<f64> {
    let last = angles.last().copied().unwrap_or(0.0);
    (0..n)
        .map(|i| angles.get(i).copied().unwrap_or(last))
        .collect()
}

/// `angles` (unwrapped) resampled by linear interpolation onto `n` points
/// spanning the same time, so that a plan's shape carries over to fewer steps.
fn resample(angles: &[f64], n: usize) -> Vec<f64> {
    if angles.len() < 2 || n < 2 {
        return cut(angles, n);
    }
    let mut unwrapped = Vec::with_capacity(angles.len());
    unwrapped.push(angles[0]);
    for window in angles.windows(2) {
        let previous = *unwrapped.last().expect("non-empty");
        let mut delta = window[1] - window[0];
        delta -= (2.0 * PI) * (delta / (2.0 * PI)).round();
        unwrapped.push(previous + delta);
    }
    let last = (unwrapped.len() - 1) as f64;
    (0..n)
        .map(|i| {
            let t = i as f64 * last / (n - 1) as f64;
            let lo = (t.floor() as usize).min(unwrapped.len() - 2);
            let frac = t - lo as f64;
            unwrapped[lo] * (1.0 - frac) + unwrapped[lo + 1] * frac
        })
        .collect()
}

/// A random smooth heading profile of `n` angles: a few low-frequency
/// harmonics over the plan's duration, added to `around` (or to a random
/// constant heading).
fn smooth_profile(rng: &mut ChaCha8Rng, n: usize, around: Option<Vec<f64>>) -> Vec<f64> {
    let amplitude = if around.is_some() { 0.5 } else { 1.5 };
    let base = around.unwrap_or_else(|| vec![rng.random_range(-PI..PI); n]);
    let harmonics: Vec<(f64, f64)> = (1..=3)
        .map(|k| {
            let scale = amplitude / k as f64;
            (
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
            )
        })
        .collect();
    base.iter()
        .enumerate()
        .map(|(j, &angle)| {
            let s = if n > 1 {
                j as f64 / (n - 1) as f64
            } else {
                0.0
            };
            angle
                + harmonics
                    .iter()
                    .enumerate()
                    .map(|(k, &(a, b))| {
                        let w = PI * (k + 1) as f64 * s;
                        a * w.cos() + b * w.sin()
                    })
                    .sum::<f64>()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discounted_return_sums_like_the_protocol() {
        assert_eq!(discounted_return(0, 0.9999), 0.0);
        assert_eq!(discounted_return(1, 0.9999), -1.0);
        assert_eq!(discounted_return(3, 1.0), -3.0);
        let by_hand = -(1.0 + 0.9999 + 0.9999f64.powf(2.0));
        assert_eq!(discounted_return(3, 0.9999), by_hand);
        // The kept partial sums are the sums afresh, bit for bit, in any
        // order of lengths and across changes of γ.
        for gamma in [0.9999, 0.99, 0.9999, 1.0] {
            for steps in [101, 0, 7, 300, 1, 150, (1 << 16) + 1] {
                assert_eq!(
                    discounted_return(steps, gamma).to_bits(),
                    summed_afresh(steps, gamma).to_bits(),
                    "{steps} steps at {gamma}"
                );
            }
        }
    }

    #[test]
    fn resample_keeps_the_ends_and_unwraps() {
        let angles = [3.0, -3.0, -2.9];
        let resampled = resample(&angles, 5);
        assert_eq!(resampled.len(), 5);
        assert_eq!(resampled[0], 3.0);
        // −3 is 3 + (2π − 6) after unwrapping: no swing through zero.
        assert!(resampled.iter().all(|a| *a > 2.9), "{resampled:?}");
        assert_eq!(cut(&angles, 5), vec![3.0, -3.0, -2.9, -2.9, -2.9]);
    }

    #[test]
    fn invalid_options_are_refused() {
        let cases = [
            (
                OracleOptions {
                    gamma: 1.5,
                    ..OracleOptions::default()
                },
                "oracle options: `gamma` must be in (0, 1], got 1.5",
            ),
            (
                OracleOptions {
                    max_iterations: 0,
                    ..OracleOptions::default()
                },
                "oracle options: `max_iterations` must be at least 1, got 0",
            ),
            (
                OracleOptions {
                    max_iterations: 100_001,
                    ..OracleOptions::default()
                },
                "oracle options: `max_iterations` must be at most 100000, got 100001",
            ),
            (
                OracleOptions {
                    random_guesses: 4_294_967_295,
                    ..OracleOptions::default()
                },
                "oracle options: `random_guesses` must be at most 10000, got 4294967295",
            ),
            (
                OracleOptions {
                    constant_guesses: 10_001,
                    ..OracleOptions::default()
                },
                "oracle options: `constant_guesses` must be at most 10000, got 10001",
            ),
        ];
        for (options, expected) in cases {
            let err = Oracle::new(EnvConfig::default(), options).unwrap_err();
            assert_eq!(err.to_string(), expected);
        }
    }

    #[test]
    fn the_oracle_drops_an_action_prior_and_its_residual_scale() {
        // It plans thrusts itself: an agent's config with a weighted prior
        // gives the plans of the same config without one.
        let plain = EnvConfig {
            memory: dynamics::Memory::Estimate,
            ..EnvConfig::with_disturbance(disturbances::Field::named("current_v").unwrap())
        };
        let with_prior = EnvConfig {
            prior: dynamics::Prior::Compensator,
            residual_scale: 0.5,
            ..plain.clone()
        };
        let oracle = Oracle::new(with_prior, OracleOptions::default()).unwrap();
        assert_eq!(oracle.config(), &plain);
        let start = State {
            x: 6.0,
            y: -3.0,
            vx: 0.0,
            vy: 1.0,
        };
        let reference = Oracle::new(plain, OracleOptions::default()).unwrap();
        assert_eq!(oracle.plan(start).steps, reference.plan(start).steps);
    }
}
