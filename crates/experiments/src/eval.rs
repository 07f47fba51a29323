//! The evaluation protocol: run a policy from each of a list of starts and
//! record every episode.

use dynamics::{EnvConfig, NavEnv, State};

use crate::starts::Starts;
use serde::{Deserialize, Serialize};

/// The discount of the paper's Table 1 (γ = 0.9999).
pub const PAPER_GAMMA: f64 = 0.9999;

/// A policy that maps a batch of observations to a batch of actions.
///
/// Evaluation calls it with the observations of the episodes still running,
/// row-major `n × obs_dim`, and expects `n × 2` raw actions back (the
/// environment clips and normalises them).
pub trait Policy {
    /// Writes one action per observation row into `actions`.
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]);
}

/// The paper's baseline (eq. 10): accelerate towards the goal,
/// θ = atan2(−y, −x), whatever the velocity or the disturbance
/// ([`dynamics::baseline_action`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct Baseline;

impl Baseline {
    /// The baseline's action `(cos θ, sin θ)` at position `(x, y)`, computed as
    /// the authors do (through the angle, not by normalising `(−x, −y)`).
    #[inline]
    pub fn action(x: f64, y: f64) -> [f64; 2] {
        dynamics::baseline_action(x, y)
    }
}

impl Policy for Baseline {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        dynamics::baseline_actions(observations, obs_dim, actions);
    }
}

/// The compensating controller ([`dynamics::compensator_heading`]): it
/// steers by the last step's disturbance estimate as if the field were
/// uniform. It reads the estimate from the observation, so it runs under a
/// memory that holds one (`"estimate"` or `{ estimates = k }`, the latest
/// estimate right after `s_n`; see [`Compensator::env`]) and no prior.
#[derive(Debug, Clone, Copy)]
pub struct Compensator {
    /// The friction `k_f` of the vehicle it steers.
    pub friction: f64,
    /// Its velocity gain per second (`k_f` in [`Compensator::new`]).
    pub gain: f64,
    /// The floor under its target speed in m/s ([`dynamics::compensator_floor`]
    /// in [`Compensator::new`]; see [`dynamics::compensator_heading_with_gain`]).
    pub min_speed: f64,
}

impl Compensator {
    /// The controller of the vehicle `env` describes: that of
    /// [`dynamics::compensator_heading`], bit for bit.
    pub fn new(env: &EnvConfig) -> Compensator {
        Compensator {
            friction: env.friction,
            gain: env.friction,
            min_speed: dynamics::compensator_floor(env.friction),
        }
    }

    /// `env` with the memory the controller reads (`"estimate"`) and no
    /// prior: how it is evaluated wherever the baseline is.
    pub fn env(env: &EnvConfig) -> EnvConfig {
        EnvConfig {
            memory: dynamics::Memory::Estimate,
            probes: 0,
            ..env.clone()
        }
        .without_prior()
    }
}

impl Policy for Compensator {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        steer_by_estimate(
            "the compensator",
            observations,
            obs_dim,
            actions,
            |state, d| {
                dynamics::compensator_heading_with_gain(
                    state,
                    d,
                    self.friction,
                    self.gain,
                    self.min_speed,
                )
            },
        );
    }
}

/// Writes `heading(s_n, d̂)` for each row of `observations` (the state, then
/// the disturbance estimate) into `actions`: a controller on the estimate,
/// called `name` where the observations hold none.
fn steer_by_estimate(
    name: &str,
    observations: &[f64],
    obs_dim: usize,
    actions: &mut [f64],
    heading: impl Fn(&State, [f64; 2]) -> [f64; 2],
) {
    assert!(
        obs_dim >= 6,
        "{name} reads the disturbance estimate: observations of {obs_dim} values have none"
    );
    for (row, action) in observations
        .chunks_exact(obs_dim)
        .zip(actions.chunks_exact_mut(2))
    {
        let state = State::from_array([row[0], row[1], row[2], row[3]]);
        action.copy_from_slice(&heading(&state, [row[4], row[5]]));
    }
}

/// The intercepting controller ([`dynamics::intercept_heading`]): every step
/// it plans the earliest arrival a constant heading can make if the field
/// were uniform and equal to the last step's disturbance estimate, and
/// steers along that plan. It reads the estimate as the [`Compensator`]
/// does, under the same environment ([`Intercept::env`]).
///
/// [`Intercept::along_path`] is the same controller under a field fitted to
/// the change of the last three measured disturbances along the path
/// ([`dynamics::intercept_heading_along_path`]), and
/// [`FieldModel::IdentifiedSwirl`] the one that plans under a swirl identified
/// from them where one fits ([`dynamics::intercept_heading_identified`]);
/// both measure them from a history of three steps in the observation.
#[derive(Debug, Clone, Copy)]
pub struct Intercept {
    /// The vehicle it steers.
    pub vehicle: dynamics::Vehicle,
    /// The goal's radius.
    pub goal_radius: f64,
    /// How many steps ahead it plans ([`dynamics::intercept_horizon`] in
    /// [`Intercept::new`]: twice the episode's limit, as under the prior).
    pub horizon: u32,
    /// The field it plans under.
    pub model: FieldModel,
}

/// The field an [`Intercept`] plans under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FieldModel {
    /// The last estimate, as a uniform field.
    Uniform,
    /// The field's change fitted along the path.
    AlongPath,
    /// A swirl identified from the measurements, where one fits; else along
    /// the path.
    IdentifiedSwirl,
    /// [`FieldModel::IdentifiedSwirl`], planning under the swirl with plans
    /// that turn as well ([`dynamics::intercept_heading_identified_turning`]).
    IdentifiedSwirlTurning,
}

impl Intercept {
    /// The controller of the vehicle and goal `env` describes.
    pub fn new(env: &EnvConfig) -> Intercept {
        Intercept {
            vehicle: dynamics::Vehicle {
                dt: env.dt,
                friction: env.friction,
            },
            goal_radius: env.goal_radius,
            horizon: dynamics::intercept_horizon(env.max_episode_steps),
            model: FieldModel::Uniform,
        }
    }

    /// The controller planning under `model`, for the vehicle and goal `env`
    /// describes.
    pub fn with_model(env: &EnvConfig, model: FieldModel) -> Intercept {
        Intercept {
            model,
            ..Intercept::new(env)
        }
    }

    /// The controller that fits the field along the path, for the vehicle
    /// and goal `env` describes.
    pub fn along_path(env: &EnvConfig) -> Intercept {
        Intercept::with_model(env, FieldModel::AlongPath)
    }

    /// `env` with the memory the controller reads and no prior: that of
    /// [`Compensator::env`], or a history of three steps (`{ history = 3
    /// }`) for the controllers that measure the path.
    pub fn env(&self, env: &EnvConfig) -> EnvConfig {
        if self.model == FieldModel::Uniform {
            Compensator::env(env)
        } else {
            EnvConfig {
                memory: dynamics::Memory::History(3),
                probes: 0,
                ..env.clone()
            }
            .without_prior()
        }
    }
}

impl Policy for Intercept {
    fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
        let Intercept {
            vehicle,
            goal_radius,
            horizon,
            model,
        } = *self;
        let turning = match model {
            FieldModel::Uniform => {
                return steer_by_estimate(
                    "the intercepting controller",
                    observations,
                    obs_dim,
                    actions,
                    |state, d| {
                        dynamics::intercept_heading(state, d, &vehicle, goal_radius, horizon)
                    },
                );
            }
            FieldModel::AlongPath => None,
            FieldModel::IdentifiedSwirl => Some(false),
            FieldModel::IdentifiedSwirlTurning => Some(true),
        };
        assert!(
            obs_dim >= 22,
            "the intercepting controller measuring the path reads three steps of history: observations of {obs_dim} values have none"
        );
        let measured = observations.chunks_exact(obs_dim).map(|row| {
            let state = State::from_array([row[0], row[1], row[2], row[3]]);
            (state, dynamics::measurements(&state, &row[4..22], &vehicle))
        });
        let Some(turning) = turning else {
            for ((state, three), action) in measured.zip(actions.chunks_exact_mut(2)) {
                let heading = dynamics::intercept_heading_along_path(
                    &state,
                    three,
                    &vehicle,
                    goal_radius,
                    horizon,
                );
                action.copy_from_slice(&heading);
            }
            return;
        };
        // The swirl plans of all the rows made together, bit for bit those
        // made one by one.
        let headings = actions.as_chunks_mut::<2>().0;
        dynamics::intercept_headings_identified(
            measured,
            &vehicle,
            goal_radius,
            horizon,
            turning,
            headings,
        );
    }
}

/// One evaluated episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Episode {
    /// The start it ran from.
    pub start: State,
    /// The number of steps taken.
    pub length: u32,
    /// Whether it reached the goal (`terminated`), rather than being truncated.
    pub reached: bool,
    /// The sum of the rewards.
    pub undiscounted_return: f64,
    /// `Σ_t γ^(t−1) r_t` over the steps `t = 1..=length`.
    pub discounted_return: f64,
    /// The states `s_0 ..= s_length`.
    pub trajectory: Vec<State>,
    /// The raw actions the policy returned, one per step.
    pub actions: Vec<[f64; 2]>,
}

/// A source of disturbances other than a field: an attacker that pushes the
/// vehicle each step (see [`evaluate_disturbed`]).
pub trait Disturber {
    /// Writes the disturbance `[d_x, d_y]` of each running episode into
    /// `disturbances` (row-major `n × 2`), given the observations the vehicle
    /// acts on (row-major `n × obs_dim`, the position first).
    fn disturb(&mut self, observations: &[f64], obs_dim: usize, disturbances: &mut [f64]);
}

/// A rollout met a number that is not finite: the policy's action, the
/// disturber's push, or the state it led to (a policy with absurd weights,
/// say). It names the episode, its start and the step.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutError {
    /// The episode's index in the starts.
    pub episode: usize,
    /// The start it ran from.
    pub start: State,
    /// The step (1-based) at which the number appeared.
    pub step: u32,
    /// What was not finite: `"action"`, `"disturbance"` or `"state"`.
    pub what: &'static str,
    /// Its values.
    pub values: Vec<f64>,
}

impl std::fmt::Display for RolloutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let State { x, y, vx, vy } = self.start;
        write!(
            f,
            "episode {} (start x = {x}, y = {y}, vx = {vx}, vy = {vy}), step {}: the {} {:?} is not finite",
            self.episode, self.step, self.what, self.values
        )
    }
}

impl std::error::Error for RolloutError {}

/// Runs `policy` once from each start under `config` and records the episodes,
/// in the order of `starts`, with discount `gamma` for the discounted return.
///
/// All episodes advance in lockstep, so the policy sees one batch per step
/// (the observations of the episodes still running, in start order).
///
/// # Errors
/// A [`RolloutError`] if the policy returns a non-finite action or a state
/// stops being finite.
///
/// # Panics
/// If `config` is invalid or a start is not finite.
pub fn evaluate<P: Policy + ?Sized>(
    policy: &mut P,
    starts: &[State],
    config: &EnvConfig,
    gamma: f64,
) -> Result<Vec<Episode>, RolloutError> {
    run_episodes(
        policy,
        None::<&mut dyn Disturber>,
        starts,
        config,
        gamma,
        true,
    )
}

/// The most starts [`evaluate_streaming`] runs together.
pub const EVAL_CHUNK: usize = 65_536;

/// As [`evaluate`], in bounded memory: the starts run in chunks of
/// [`EVAL_CHUNK`] (a starts file too large to hold is read chunk by chunk,
/// [`Starts::File`]), no trajectory is kept (an episode's `trajectory` holds
/// its start only, its `actions` nothing), and each episode is handed to
/// `each` in start order, then dropped. Returns the outcomes, five bytes an
/// episode.
///
/// The discount is the paper's, as in [`Outcomes`]. Up to [`EVAL_CHUNK`]
/// starts the episodes are [`evaluate`]'s, bit for bit; beyond, a policy
/// that samples draws its noise chunk by chunk.
pub fn evaluate_streaming<P: Policy + ?Sized>(
    policy: &mut P,
    starts: &Starts,
    config: &EnvConfig,
    each: impl FnMut(&Episode) -> Result<(), String>,
) -> Result<Outcomes, String> {
    evaluate_in_chunks(policy, starts, config, EVAL_CHUNK, each)
}

fn evaluate_in_chunks<P: Policy + ?Sized>(
    policy: &mut P,
    starts: &Starts,
    config: &EnvConfig,
    chunk_size: usize,
    mut each: impl FnMut(&Episode) -> Result<(), String>,
) -> Result<Outcomes, String> {
    let mut outcomes = Outcomes {
        lengths: Vec::with_capacity(starts.len()),
        reached: Vec::with_capacity(starts.len()),
    };
    starts.for_each_chunk(chunk_size, |chunk| {
        let offset = outcomes.lengths.len();
        let episodes = run_episodes(
            policy,
            None::<&mut dyn Disturber>,
            chunk,
            config,
            PAPER_GAMMA,
            false,
        )
        .map_err(|mut e| {
            e.episode += offset;
            e.to_string()
        })?;
        for episode in &episodes {
            each(episode)?;
            outcomes.lengths.push(episode.length);
            outcomes.reached.push(episode.reached);
        }
        Ok(())
    })?;
    Ok(outcomes)
}

/// As [`evaluate`], but each step's disturbance comes from `disturber`
/// instead of `config`'s field: it sees the same observations as the policy,
/// before the policy acts.
///
/// # Errors
/// As [`evaluate`], and if the disturber writes a non-finite disturbance.
///
/// # Panics
/// As [`evaluate`].
pub fn evaluate_disturbed<P: Policy + ?Sized, D: Disturber + ?Sized>(
    policy: &mut P,
    disturber: &mut D,
    starts: &[State],
    config: &EnvConfig,
    gamma: f64,
) -> Result<Vec<Episode>, RolloutError> {
    run_episodes(policy, Some(disturber), starts, config, gamma, true)
}

/// As [`evaluate`] (with `disturber`: [`evaluate_disturbed`]), the same
/// episodes bit for bit, keeping no trajectory (an episode's `trajectory`
/// holds its start only, its `actions` nothing): for what needs their
/// lengths and returns alone. A trajectory is 48 bytes a step, which under
/// a long `max_episode_steps` grew to gigabytes.
pub fn evaluate_untraced<P: Policy + ?Sized>(
    policy: &mut P,
    disturber: Option<&mut dyn Disturber>,
    starts: &[State],
    config: &EnvConfig,
    gamma: f64,
) -> Result<Vec<Episode>, RolloutError> {
    run_episodes(policy, disturber, starts, config, gamma, false)
}

fn run_episodes<P: Policy + ?Sized, D: Disturber + ?Sized>(
    policy: &mut P,
    mut disturber: Option<&mut D>,
    starts: &[State],
    config: &EnvConfig,
    gamma: f64,
    record: bool,
) -> Result<Vec<Episode>, RolloutError> {
    let obs_dim = config.obs_dim();
    let mut envs: Vec<NavEnv> = Vec::with_capacity(starts.len());
    let mut episodes: Vec<Episode> = Vec::with_capacity(starts.len());
    for &start in starts {
        // The seed is never used: every episode starts from a given state.
        let mut env = NavEnv::new(config.clone(), 0).expect("evaluate: invalid env config");
        env.reset_to(start);
        envs.push(env);
        episodes.push(Episode {
            start,
            length: 0,
            reached: false,
            undiscounted_return: 0.0,
            discounted_return: 0.0,
            trajectory: vec![start],
            actions: Vec::new(),
        });
    }
    let mut running: Vec<usize> = (0..starts.len()).collect();
    let mut observations = Vec::with_capacity(starts.len() * obs_dim);
    let mut actions = Vec::with_capacity(starts.len() * 2);
    let mut disturbances = Vec::with_capacity(starts.len() * 2);
    // Every running episode has taken as many steps as the loop has: γ^(t−1)
    // is one `powf` per step of the loop, as the authors' `gamma ** (t − 1)`.
    let mut steps_taken: u32 = 0;
    while !running.is_empty() {
        let discount = gamma.powf(f64::from(steps_taken));
        steps_taken += 1;
        observations.clear();
        for &i in &running {
            observations.extend_from_slice(&envs[i].observation());
        }
        if let Some(disturber) = disturber.as_deref_mut() {
            disturbances.clear();
            disturbances.resize(running.len() * 2, 0.0);
            disturber.disturb(&observations, obs_dim, &mut disturbances);
        }
        actions.clear();
        actions.resize(running.len() * 2, 0.0);
        policy.act(&observations, obs_dim, &mut actions);
        let mut still_running = Vec::with_capacity(running.len());
        for (row, &i) in running.iter().enumerate() {
            let fault = |what, values: &[f64]| RolloutError {
                episode: i,
                start: starts[i],
                step: episodes[i].length + 1,
                what,
                values: values.to_vec(),
            };
            let action = [actions[2 * row], actions[2 * row + 1]];
            if !action.iter().all(|a| a.is_finite()) {
                return Err(fault("action", &action));
            }
            let transition = if disturber.is_some() {
                let push = [disturbances[2 * row], disturbances[2 * row + 1]];
                if !push.iter().all(|d| d.is_finite()) {
                    return Err(fault("disturbance", &push));
                }
                envs[i].step_with_disturbance(action, push)
            } else {
                envs[i].step(action)
            };
            if !envs[i].state().is_finite() {
                return Err(fault("state", &envs[i].state().to_array()));
            }
            let episode = &mut episodes[i];
            episode.length += 1;
            debug_assert_eq!(episode.length, steps_taken);
            episode.undiscounted_return += transition.reward;
            episode.discounted_return += discount * transition.reward;
            if record {
                episode.trajectory.push(envs[i].state());
                episode.actions.push(action);
            }
            if transition.done() {
                episode.reached = transition.terminated;
            } else {
                still_running.push(i);
            }
        }
        running = still_running;
    }
    Ok(episodes)
}

/// The arithmetic mean of `values` (summed in order; NaN for none): of a
/// slice or of an iterator of numbers.
pub(crate) fn mean_of<V: std::borrow::Borrow<f64>>(values: impl IntoIterator<Item = V>) -> f64 {
    let mut count = 0usize;
    let sum: f64 = values
        .into_iter()
        .map(|v| {
            count += 1;
            *v.borrow()
        })
        .sum();
    sum / count as f64
}

/// Mean and population standard deviation of a list of numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// The arithmetic mean.
    pub mean: f64,
    /// The population standard deviation (divides by n, as numpy's `std`).
    pub std: f64,
}

impl MeanStd {
    /// Mean and population std of `values` (NaN for an empty list).
    pub fn of(values: impl IntoIterator<Item = f64>) -> MeanStd {
        let values: Vec<f64> = values.into_iter().collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let variance = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        MeanStd {
            mean,
            std: variance.sqrt(),
        }
    }
}

/// What a table row says about a set of episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EvalSummary {
    /// The number of episodes.
    pub episodes: usize,
    /// Discounted return, mean ± population std (Table 1's metric).
    pub discounted: MeanStd,
    /// Undiscounted return (minus the episode length), mean ± population std.
    pub undiscounted: MeanStd,
    /// The share of episodes that reached the goal, in [0, 1].
    pub success_rate: f64,
    /// The mean episode length in steps.
    pub mean_length: f64,
}

impl EvalSummary {
    /// Summarises `episodes`.
    pub fn of(episodes: &[Episode]) -> EvalSummary {
        let n = episodes.len();
        EvalSummary {
            episodes: n,
            discounted: MeanStd::of(episodes.iter().map(|e| e.discounted_return)),
            undiscounted: MeanStd::of(episodes.iter().map(|e| e.undiscounted_return)),
            success_rate: episodes.iter().filter(|e| e.reached).count() as f64 / n as f64,
            mean_length: episodes.iter().map(|e| f64::from(e.length)).sum::<f64>() / n as f64,
        }
    }
}

/// Per-episode outcomes: enough to recompute every statistic exactly (the
/// discounted return is a function of the length, the reward being −1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outcomes {
    /// Episode lengths in steps.
    pub lengths: Vec<u32>,
    /// Whether each episode reached the goal.
    pub reached: Vec<bool>,
}

impl Outcomes {
    /// The outcomes of evaluated episodes.
    pub fn of(episodes: &[Episode]) -> Outcomes {
        Outcomes {
            lengths: episodes.iter().map(|e| e.length).collect(),
            reached: episodes.iter().map(|e| e.reached).collect(),
        }
    }

    /// Discounted returns (γ = 0.9999), bit-identical to [`evaluate`]'s.
    pub fn discounted(&self) -> Vec<f64> {
        self.lengths
            .iter()
            .map(|&l| oracle::discounted_return(l, PAPER_GAMMA))
            .collect()
    }

    /// Undiscounted returns (minus the lengths).
    pub fn undiscounted(&self) -> Vec<f64> {
        self.lengths.iter().map(|&l| -f64::from(l)).collect()
    }

    /// The share that reached the goal.
    pub fn success_rate(&self) -> f64 {
        self.reached.iter().filter(|&&r| r).count() as f64 / self.reached.len() as f64
    }

    /// The mean discounted return.
    pub fn mean_discounted(&self) -> f64 {
        mean_of(self.discounted())
    }

    /// The mean episode length in steps.
    pub fn mean_length(&self) -> f64 {
        mean_of(self.lengths.iter().map(|&l| f64::from(l)))
    }

    /// What a table row says about these episodes, as [`EvalSummary::of`]
    /// says it of the episodes themselves.
    pub fn summary(&self) -> EvalSummary {
        EvalSummary {
            episodes: self.lengths.len(),
            discounted: MeanStd::of(self.discounted()),
            undiscounted: MeanStd::of(self.undiscounted()),
            success_rate: self.success_rate(),
            mean_length: self.mean_length(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::starts::paper_test_starts;
    use crate::temp_dir::TempDir;
    use disturbances::Field;

    /// The baseline until step `at` of its second episode, then NaN there.
    struct FailsAt {
        at: u32,
        step: u32,
    }

    impl Policy for FailsAt {
        fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
            self.step += 1;
            Baseline.act(observations, obs_dim, actions);
            if self.step == self.at {
                actions[2] = f64::NAN;
            }
        }
    }

    #[test]
    fn a_non_finite_action_is_an_error_naming_episode_start_and_step() {
        let starts = paper_test_starts();
        let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
        let err = evaluate(
            &mut FailsAt { at: 3, step: 0 },
            &starts,
            &config,
            PAPER_GAMMA,
        )
        .unwrap_err();
        assert_eq!((err.episode, err.step, err.what), (1, 3, "action"));
        assert_eq!(err.start, starts[1]);
        let message = err.to_string();
        assert!(
            message.starts_with(&format!("episode 1 (start x = {}, ", starts[1].x))
                && message.contains("step 3: the action [NaN, "),
            "{message}"
        );
        // Streamed in chunks, the episode keeps its index in the starts.
        let list = Starts::from(starts.clone());
        let err = evaluate_in_chunks(&mut FailsAt { at: 1, step: 0 }, &list, &config, 7, |_| {
            Ok(())
        })
        .unwrap_err();
        assert!(err.starts_with("episode 1 "), "{err}");
        // A disturber's push is checked as well.
        struct NanPush;
        impl Disturber for NanPush {
            fn disturb(&mut self, _: &[f64], _: usize, disturbances: &mut [f64]) {
                disturbances.fill(f64::INFINITY);
            }
        }
        let err = evaluate_disturbed(&mut Baseline, &mut NanPush, &starts, &config, PAPER_GAMMA)
            .unwrap_err();
        assert_eq!((err.episode, err.step, err.what), (0, 1, "disturbance"));
    }

    /// A policy asked for one row at a time.
    struct RowByRow<P>(P);

    impl<P: Policy> Policy for RowByRow<P> {
        fn act(&mut self, observations: &[f64], obs_dim: usize, actions: &mut [f64]) {
            let rows = observations.chunks_exact(obs_dim);
            for (row, action) in rows.zip(actions.chunks_exact_mut(2)) {
                self.0.act(row, obs_dim, action);
            }
        }
    }

    #[test]
    fn the_swirl_controllers_act_on_a_batch_as_on_each_row_alone() {
        // Their plans under identified swirls are made together for the
        // whole batch: the same episodes, step for step, as one by one.
        let starts = &paper_test_starts()[..30];
        let sea = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
        for model in [
            FieldModel::AlongPath,
            FieldModel::IdentifiedSwirl,
            FieldModel::IdentifiedSwirlTurning,
        ] {
            let controller = Intercept::with_model(&sea, model);
            let config = controller.env(&sea);
            let batch = evaluate(&mut controller.clone(), starts, &config, PAPER_GAMMA).unwrap();
            let alone = evaluate(&mut RowByRow(controller), starts, &config, PAPER_GAMMA).unwrap();
            assert_eq!(batch, alone, "{model:?}");
            assert!(
                batch.iter().filter(|e| e.reached).count() >= 25,
                "{model:?}"
            );
        }
    }

    #[test]
    fn untraced_episodes_are_the_traced_ones_without_their_paths() {
        // Summaries and attacks kept every step's state and action (48
        // bytes a step): gigabytes under a long `max_episode_steps`.
        let starts = paper_test_starts();
        let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
        let traced = evaluate(&mut Baseline, &starts, &config, PAPER_GAMMA).unwrap();
        let untraced =
            evaluate_untraced(&mut Baseline, None, &starts, &config, PAPER_GAMMA).unwrap();
        let mut push = crate::attack::AwayFromGoal { budget: 0.5 };
        let pushed =
            evaluate_disturbed(&mut Baseline, &mut push, &starts, &config, PAPER_GAMMA).unwrap();
        let mut push = crate::attack::AwayFromGoal { budget: 0.5 };
        let pushed_untraced = evaluate_untraced(
            &mut Baseline,
            Some(&mut push),
            &starts,
            &config,
            PAPER_GAMMA,
        )
        .unwrap();
        for (full, bare) in traced
            .iter()
            .zip(&untraced)
            .chain(pushed.iter().zip(&pushed_untraced))
        {
            assert_eq!(
                (full.start, full.length, full.reached),
                (bare.start, bare.length, bare.reached)
            );
            assert_eq!(
                full.discounted_return.to_bits(),
                bare.discounted_return.to_bits()
            );
            assert_eq!(
                full.undiscounted_return.to_bits(),
                bare.undiscounted_return.to_bits()
            );
            assert!(
                full.trajectory.len() > 1 && bare.trajectory.len() <= 1 && bare.actions.is_empty()
            );
        }
        assert_ne!(
            traced.iter().map(|e| e.length).collect::<Vec<_>>(),
            pushed.iter().map(|e| e.length).collect::<Vec<_>>()
        );
    }

    #[test]
    fn streaming_in_chunks_gives_the_episodes_of_one_batch() {
        let starts = paper_test_starts();
        let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
        let whole = evaluate(&mut Baseline, &starts, &config, PAPER_GAMMA).unwrap();
        // The same starts from a file read chunk by chunk, holding 10 at most.
        let dir = TempDir::new("eval-chunks");
        let path = dir.join("starts.csv");
        let mut csv = String::from("x,y,vx,vy\n");
        for s in &starts {
            csv.push_str(&format!("{},{},{},{}\n", s.x, s.y, s.vx, s.vy));
        }
        std::fs::write(&path, csv).unwrap();
        let file = Starts::open(&path, 10).unwrap();
        assert_eq!(
            file,
            Starts::File {
                path: path.clone(),
                count: 100
            }
        );
        assert_eq!(
            Starts::open(&path, 100).unwrap(),
            Starts::from(starts.clone())
        );
        let mut from_file = Vec::new();
        let outcomes = evaluate_in_chunks(&mut Baseline, &file, &config, 7, |e| {
            from_file.push(e.clone());
            Ok(())
        })
        .unwrap();
        assert_eq!(outcomes, Outcomes::of(&whole));
        let starts = Starts::from(starts);
        let mut seen = Vec::new();
        let outcomes = evaluate_in_chunks(&mut Baseline, &starts, &config, 7, |e| {
            seen.push(e.clone());
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, from_file);
        assert_eq!(outcomes, Outcomes::of(&whole));
        assert_eq!(outcomes.summary(), EvalSummary::of(&whole));
        for (streamed, kept) in seen.iter().zip(&whole) {
            // The same episode, without its trajectory.
            assert_eq!(streamed.trajectory, vec![kept.start]);
            assert!(streamed.actions.is_empty());
            assert_eq!(
                streamed.discounted_return.to_bits(),
                kept.discounted_return.to_bits()
            );
            assert_eq!(
                (streamed.length, streamed.reached),
                (kept.length, kept.reached)
            );
        }
        // An error from the consumer stops the run, from a file as well.
        for starts in [&starts, &file] {
            let err = evaluate_in_chunks(&mut Baseline, starts, &config, 7, |_| {
                Err("disk full".into())
            })
            .unwrap_err();
            assert_eq!(err, "disk full");
        }
    }
}
