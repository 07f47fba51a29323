//! The navigation environment, one vehicle at a time, in Gymnasium's shape.

use std::fmt;

use disturbances::{Field, FieldError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::families::FieldFamilies;
use crate::identify::{HeldPlan, Replan};
use crate::memory::Memory;
use crate::prior::Prior;
use crate::vehicle::{State, THRUST_LIMIT, Vehicle, unit_heading};

/// Everything that defines the navigation task. The defaults are the authors'
/// environment: Δ = 0.1 s, k_f = 0.5, goal radius 1 m, at most 101 steps,
/// starts uniform over `x, y ∈ [−10, 10]`, `v_x, v_y ∈ [−2, 2]`, no field and
/// no memory.
///
/// As TOML (every key optional; unknown keys are refused):
/// ```toml
/// dt = 0.1
/// friction = 0.5
/// goal_radius = 1.0
/// max_episode_steps = 101
/// start_position_bound = 10.0
/// start_velocity_bound = 2.0
/// disturbance = "swirl"   # or a table, or a list (see the disturbances crate)
/// memory = false          # true (the paper's), "state_action", { history = k }
/// probes = 0              # the field at k points towards the goal (see `probes`)
/// prior = "none"           # "compensator", "intercept", "intercept_path", "intercept_swirl" or "intercept_swirl_turning": the action corrects a controller
/// residual_scale = 1.0     # with a prior: the action's weight in that correction
/// clip_residual = false    # with a prior: clip the action to [-1, 1] per component before weighing it
/// observe_memory = true    # false (with a prior): the memory feeds the prior only
/// replan_every = 1         # with "intercept_swirl(_turning)": follow a plan under a swirl this many steps
/// replan_on_misfit = false # with replan_every > 1: plan again as soon as the plan's swirl stops fitting
///
/// # Domain randomisation: every episode draws its field from these families
/// # instead (every key optional; see `FieldFamilies`).
/// [randomized_disturbance]
/// magnitude = [0.1, 1.0]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// The time step Δ in seconds.
    pub dt: f64,
    /// The friction coefficient k_f in 1/s.
    pub friction: f64,
    /// An episode terminates when, after a step, the vehicle is within this
    /// distance of the origin (metres).
    pub goal_radius: f64,
    /// An episode is truncated after this many steps if it has not terminated
    /// (the authors' `n_max = 100`, checked before incrementing, allows 101).
    pub max_episode_steps: u32,
    /// Starts are drawn with `x, y` uniform in `[−bound, bound]`.
    pub start_position_bound: f64,
    /// Starts are drawn with `v_x, v_y` uniform in `[−bound, bound]`.
    pub start_velocity_bound: f64,
    /// The field that disturbs the vehicle (not used by the entry points that
    /// take an external disturbance, nor when `randomized_disturbance` is set).
    pub disturbance: Field,
    /// What the observation remembers: nothing (`s_n`, 4 values), the paper's
    /// `[s_n, s_{n−1}]` (8 values, starting from `[s_0, s_0]`), or a history
    /// of states and thrusts (see [`Memory`]).
    pub memory: Memory,
    /// Domain randomisation: when set, every episode draws its field from
    /// these families, from the environment's RNG right after its start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub randomized_disturbance: Option<FieldFamilies>,
    /// A sensing diagnostic, beyond the paper (0, the default, is off): the
    /// observation ends with the field's `(d_x, d_y)` at this many points
    /// evenly spaced on the segment from the vehicle to the goal, the first
    /// at the vehicle (see [`crate::write_probes`]); up to [`MAX_PROBES`].
    /// Information the paper's vehicle does not have: what a current
    /// profiler looking ahead would measure.
    #[serde(skip_serializing_if = "is_zero")]
    pub probes: usize,
    /// What the environment adds to the policy's raw action before clipping
    /// and normalising it: nothing (the paper's task), or the heading of the
    /// compensating controller ([`crate::compensator_heading`]) or of the
    /// intercepting one ([`crate::intercept_heading`]), which the action
    /// then corrects (needs a memory holding the disturbance estimate, whose
    /// latest value the controller steers by).
    #[serde(skip_serializing_if = "Prior::is_none")]
    pub prior: Prior,
    /// Under a prior, the weight of the policy's action in the correction:
    /// the environment flies the prior's heading plus `residual_scale`
    /// times the action (1, the default, adds it as it is; smaller values
    /// keep the policy, and its exploration, nearer the prior). Must stay 1
    /// without a prior.
    #[serde(skip_serializing_if = "is_one")]
    pub residual_scale: f64,
    /// Under a prior, whether the action is clipped to `[−1, 1]` per
    /// component before it is weighed (false, the default: it is weighed as
    /// it is). Without the clip `residual_scale` does not bound the
    /// correction, since the policy's mean can grow to make up for it; with
    /// it, the correction is at most `residual_scale · √2` long. Needs a
    /// prior.
    #[serde(skip_serializing_if = "is_false")]
    pub clip_residual: bool,
    /// Whether the observation holds the memory (true, the default). With
    /// false, the environment still keeps the memory, but only for the
    /// prior, which steers by its estimate: the policy observes `s_n` (and
    /// any probes) alone. The memoryless counterpart of a residual policy.
    /// Needs a prior.
    #[serde(skip_serializing_if = "is_true")]
    pub observe_memory: bool,
    /// Under `prior = "intercept_swirl"` or `"intercept_swirl_turning"`,
    /// the steps a plan made under an identified swirl is followed for
    /// before the next is made, while swirls keep fitting (1, the default:
    /// a plan every step). The constant heading is kept, or the steering
    /// angle to the goal's bearing held; at a step where no swirl fits the
    /// plan is dropped (and at an episode's start). At most
    /// [`MAX_REPLAN_EVERY`].
    #[serde(skip_serializing_if = "is_one_step")]
    pub replan_every: u32,
    /// With [`EnvConfig::replan_every`] above 1, whether a plan is also
    /// made again as soon as the swirl it was made under no longer
    /// reproduces the last three measurements (each within
    /// [`crate::SWIRL_FIT_TOLERANCE`] of its magnitude, as
    /// [`crate::identified_swirl`] tests a fit), where another swirl fits
    /// them (false, the default: the plan is followed while any swirl
    /// fits).
    #[serde(skip_serializing_if = "is_false")]
    pub replan_on_misfit: bool,
}

/// The most steps [`EnvConfig::replan_every`] may follow a plan for: an
/// episode's length in the paper.
pub const MAX_REPLAN_EVERY: u32 = 101;

/// The correction a policy's `action` makes under a prior before it is
/// weighed: the action, clipped to `[−1, 1]` per component with `clip`
/// ([`EnvConfig::clip_residual`]).
#[inline(always)]
pub(crate) fn residual(action: [f64; 2], clip: bool) -> [f64; 2] {
    if clip {
        [action[0].clamp(-1.0, 1.0), action[1].clamp(-1.0, 1.0)]
    } else {
        action
    }
}

/// The most probes an observation may hold.
pub const MAX_PROBES: usize = 8;

fn is_zero(value: &usize) -> bool {
    *value == 0
}

fn is_one(value: &f64) -> bool {
    *value == 1.0
}

fn is_one_step(value: &u32) -> bool {
    *value == 1
}

fn is_true(value: &bool) -> bool {
    *value
}

fn is_false(value: &bool) -> bool {
    !*value
}

impl Default for EnvConfig {
    fn default() -> EnvConfig {
        let vehicle = Vehicle::default();
        EnvConfig {
            dt: vehicle.dt,
            friction: vehicle.friction,
            goal_radius: 1.0,
            max_episode_steps: 101,
            start_position_bound: 10.0,
            start_velocity_bound: 2.0,
            disturbance: Field::Zero,
            memory: Memory::None,
            randomized_disturbance: None,
            probes: 0,
            prior: Prior::None,
            residual_scale: 1.0,
            clip_residual: false,
            observe_memory: true,
            replan_every: 1,
            replan_on_misfit: false,
        }
    }
}

/// Why an [`EnvConfig`] was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigError {
    /// A parameter is out of its range; the message says which and why.
    Invalid {
        /// The config key.
        parameter: &'static str,
        /// What the value must be.
        requirement: &'static str,
        /// The value given, as text.
        value: String,
    },
    /// The disturbance field is invalid.
    Disturbance(FieldError),
    /// The memory is invalid.
    Memory {
        /// What is wrong.
        message: String,
    },
    /// The families of `randomized_disturbance` are invalid.
    Families {
        /// What is wrong.
        message: String,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Invalid {
                parameter,
                requirement,
                value,
            } => write!(
                f,
                "env config: `{parameter}` must be {requirement}, got {value}"
            ),
            ConfigError::Disturbance(err) => write!(f, "env config: `disturbance`: {err}"),
            ConfigError::Memory { message } => write!(f, "env config: {message}"),
            ConfigError::Families { message } => {
                write!(f, "env config: `randomized_disturbance`: {message}")
            }
        }
    }
}

impl std::error::Error for ConfigError {}

impl EnvConfig {
    /// The authors' environment under `disturbance`.
    pub fn with_disturbance(disturbance: Field) -> EnvConfig {
        EnvConfig {
            disturbance,
            ..EnvConfig::default()
        }
    }

    /// The same task under `disturbance` alone, with no domain
    /// randomisation: how an agent trained under this config is evaluated
    /// on one field (its memory and everything else kept).
    pub fn under(&self, disturbance: Field) -> EnvConfig {
        EnvConfig {
            disturbance,
            randomized_disturbance: None,
            ..self.clone()
        }
    }

    /// The vehicle model this config describes.
    pub fn vehicle(&self) -> Vehicle {
        Vehicle {
            dt: self.dt,
            friction: self.friction,
        }
    }

    /// The number of values in an observation: 4, 8 with the paper's memory,
    /// `4 + 6k` with a history of `k` steps (see [`Memory`]), and 2 more per
    /// probe.
    pub fn obs_dim(&self) -> usize {
        self.observed_memory().obs_dim() + 2 * self.probes
    }

    /// The memory as the observation holds it: [`EnvConfig::memory`], or
    /// none where `observe_memory` is false (the environment then keeps it
    /// for the prior alone).
    pub fn observed_memory(&self) -> Memory {
        if self.observe_memory {
            self.memory
        } else {
            Memory::None
        }
    }

    /// Draws the field of a new episode under domain randomisation (`None`
    /// without it: the config's field applies).
    pub fn sample_field<R: Rng + ?Sized>(&self, rng: &mut R) -> Option<Field> {
        self.randomized_disturbance
            .as_ref()
            .map(|families| families.sample_any(rng))
    }

    /// Checks every parameter; the environments call this on construction.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn check(
            parameter: &'static str,
            value: f64,
            requirement: &'static str,
            ok: bool,
        ) -> Result<(), ConfigError> {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    parameter,
                    requirement,
                    value: if value.is_finite() && value.abs() >= 1e6 {
                        format!("{value:e}")
                    } else {
                        value.to_string()
                    },
                })
            }
        }
        // The physical ranges keep every trajectory of a valid field finite.
        check(
            "dt",
            self.dt,
            "in (0, 10] seconds",
            self.dt > 0.0 && self.dt <= 10.0,
        )?;
        check(
            "friction",
            self.friction,
            "in [0, 100] per second",
            (0.0..=100.0).contains(&self.friction),
        )?;
        // Eq. (1)'s explicit Euler step scales the velocity by 1 − k_f·Δ:
        // beyond 2 it grows without bound, alternating in sign, to inf.
        check(
            "friction",
            self.friction,
            "at most 2 / dt (friction · dt ≤ 2, where the explicit Euler step of eq. (1) is stable; beyond, the velocity grows without bound)",
            self.friction * self.dt <= 2.0,
        )?;
        check(
            "goal_radius",
            self.goal_radius,
            "in (0, 10000] metres",
            self.goal_radius > 0.0 && self.goal_radius <= MAX_START_POSITION * 10.0,
        )?;
        check(
            "start_position_bound",
            self.start_position_bound,
            "in [0, 1000] metres",
            (0.0..=MAX_START_POSITION).contains(&self.start_position_bound),
        )?;
        check(
            "start_velocity_bound",
            self.start_velocity_bound,
            "in [0, 100] metres per second",
            (0.0..=MAX_START_SPEED).contains(&self.start_velocity_bound),
        )?;
        if self.max_episode_steps == 0 || self.max_episode_steps > 1_000_000 {
            return Err(ConfigError::Invalid {
                parameter: "max_episode_steps",
                requirement: "in 1..=1000000",
                value: self.max_episode_steps.to_string(),
            });
        }
        self.memory
            .validate()
            .map_err(|message| ConfigError::Memory { message })?;
        if self.probes > MAX_PROBES {
            return Err(ConfigError::Invalid {
                parameter: "probes",
                requirement: "in 0..=8",
                value: self.probes.to_string(),
            });
        }
        if let Err(requirement) = self.prior.check_memory(self.memory) {
            return Err(ConfigError::Memory {
                message: format!(
                    "`prior = \"{}\"` {requirement}, got `{}`",
                    self.prior, self.memory
                ),
            });
        }
        if !(self.residual_scale > 0.0 && self.residual_scale <= 10.0) {
            return Err(ConfigError::Invalid {
                parameter: "residual_scale",
                requirement: "in (0, 10]",
                value: self.residual_scale.to_string(),
            });
        }
        if self.residual_scale != 1.0 && self.prior.is_none() {
            return Err(ConfigError::Invalid {
                parameter: "residual_scale",
                requirement: "1 without a prior (it weighs the correction of a `prior`)",
                value: self.residual_scale.to_string(),
            });
        }
        if self.clip_residual && self.prior.is_none() {
            return Err(ConfigError::Invalid {
                parameter: "clip_residual",
                requirement: "false without a prior (it clips the correction of a `prior`)",
                value: self.clip_residual.to_string(),
            });
        }
        if !self.observe_memory && self.prior.is_none() {
            return Err(ConfigError::Invalid {
                parameter: "observe_memory",
                requirement: "true without a prior (a memory kept from the observation serves only the prior's estimate)",
                value: self.observe_memory.to_string(),
            });
        }
        if !(1..=MAX_REPLAN_EVERY).contains(&self.replan_every) {
            return Err(ConfigError::Invalid {
                parameter: "replan_every",
                requirement: "in 1..=101",
                value: self.replan_every.to_string(),
            });
        }
        if self.replan_every != 1 && !self.prior.plans_under_swirls() {
            return Err(ConfigError::Invalid {
                parameter: "replan_every",
                requirement: "1 without `prior = \"intercept_swirl\"` or `\"intercept_swirl_turning\"` (it spaces their plans)",
                value: self.replan_every.to_string(),
            });
        }
        if self.replan_on_misfit && self.replan_every == 1 {
            return Err(ConfigError::Invalid {
                parameter: "replan_on_misfit",
                requirement: "false with `replan_every = 1` (it ends plans that are followed for several steps)",
                value: self.replan_on_misfit.to_string(),
            });
        }
        if let Some(families) = &self.randomized_disturbance {
            families
                .validate()
                .map_err(|message| ConfigError::Families { message })?;
        }
        self.disturbance
            .validate()
            .map_err(ConfigError::Disturbance)
    }

    /// How the prior's plans under swirls are followed, where they are
    /// followed for more than one step.
    pub(crate) fn replan(&self) -> Option<Replan> {
        (self.replan_every > 1).then_some(Replan {
            every: self.replan_every,
            on_misfit: self.replan_on_misfit,
        })
    }

    /// This config with no action prior (and so the residual scale 1, and
    /// the memory observed): the environment flies the action as given, for
    /// a planner or controller that chooses thrusts itself (and may read
    /// the estimate from the observation).
    pub fn without_prior(self) -> EnvConfig {
        EnvConfig {
            prior: Prior::None,
            residual_scale: 1.0,
            clip_residual: false,
            observe_memory: true,
            replan_every: 1,
            replan_on_misfit: false,
            ..self
        }
    }

    /// Draws a start uniformly: `x, y` in `[−start_position_bound, +]`, then
    /// `v_x, v_y` in `[−start_velocity_bound, +]`, in that order, from `rng`.
    pub fn sample_start<R: Rng + ?Sized>(&self, rng: &mut R) -> State {
        let (p, v) = (self.start_position_bound, self.start_velocity_bound);
        // `u · (high − low) + low`, as the authors draw it.
        let mut uniform = |bound: f64| rng.random::<f64>() * (2.0 * bound) - bound;
        let x = uniform(p);
        let y = uniform(p);
        let vx = uniform(v);
        let vy = uniform(v);
        State { x, y, vx, vy }
    }

    /// `count` starts drawn by [`EnvConfig::sample_start`] from one ChaCha8
    /// RNG seeded with `seed`: how a held-out suite's, a profile's
    /// validation and an attack's validation starts are drawn.
    pub fn sample_starts(&self, seed: u64, count: usize) -> Vec<State> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..count).map(|_| self.sample_start(&mut rng)).collect()
    }
}

/// The largest start coordinate, in metres from the goal: larger starts are
/// refused where starts are read and configured (a hundred times the paper's
/// start box).
pub const MAX_START_POSITION: f64 = 1000.0;
/// The largest start velocity component, in metres per second (fifty times
/// the paper's).
pub const MAX_START_SPEED: f64 = 100.0;

/// The RNG of environment number `index` of a batch seeded with `seed`: a
/// ChaCha8 generator seeded from `seed`, on stream `index`. Streams do not
/// overlap, so environments draw independent starts, and environment `i` of a
/// batch replays exactly in a [`NavEnv`] built with `env_rng(seed, i)`.
pub fn env_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// The reward of every step, the one that reaches the goal included: the
/// return of an episode is minus its length.
pub const STEP_REWARD: f64 = -1.0;

/// Writes the probes of an observation: with `k = out.len() / 2`, the
/// field at the points `(1 − j/k) · (x, y)` for `j = 0, …, k − 1`, from the
/// vehicle at `(x, y)` towards the goal at the origin, as `(d_x, d_y)` pairs.
/// Nothing for an empty `out`.
#[inline]
pub fn write_probes<T>(field: &Field, x: f64, y: f64, out: &mut [T], from: impl Fn(f64) -> T) {
    let k = out.len() / 2;
    for (j, pair) in out.chunks_exact_mut(2).enumerate() {
        let along = 1.0 - j as f64 / k as f64;
        let [dx, dy] = field.at(along * x, along * y);
        pair[0] = from(dx);
        pair[1] = from(dy);
    }
}

/// The most values an observation holds (a history of
/// [`Memory::MAX_HISTORY`] steps and [`MAX_PROBES`] probes).
const MAX_OBS_DIM: usize = 4 + 6 * Memory::MAX_HISTORY + 2 * MAX_PROBES;

/// An observation: `s_n` (4 values), with the paper's memory `[s_n, s_{n−1}]`
/// (8 values), or with a history (see [`Memory`]). It dereferences to a slice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    values: [f64; MAX_OBS_DIM],
    len: usize,
}

impl Observation {
    pub(crate) fn new(
        config: &EnvConfig,
        field: &Field,
        current: &State,
        previous: &State,
        history: &[f64],
    ) -> Observation {
        let mut values = [0.0; MAX_OBS_DIM];
        values[..4].copy_from_slice(&current.to_array());
        let memory = config.observed_memory();
        let past = memory.obs_dim();
        memory.write_past(previous.to_array(), history, &mut values[4..past], |v| v);
        let len = config.obs_dim();
        write_probes(field, current.x, current.y, &mut values[past..len], |v| v);
        Observation { values, len }
    }

    /// The values of the observation.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

impl std::ops::Deref for Observation {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

/// What [`NavEnv::step`] returns, as Gymnasium's `step` does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The observation after the step.
    pub observation: Observation,
    /// The reward of the step: −1 on every step, the arriving one included.
    pub reward: f64,
    /// The episode ended because the vehicle reached the goal (an MDP end:
    /// nothing follows, do not bootstrap).
    pub terminated: bool,
    /// The episode was cut by the time limit without reaching the goal
    /// (bootstrap from the observation if the time limit is not part of the task).
    /// Never true together with `terminated`.
    pub truncated: bool,
}

impl Transition {
    /// Whether the episode is over, either way.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// The navigation environment for one vehicle.
///
/// [`NavEnv::reset`] (or [`NavEnv::reset_to`] for a given start) begins an
/// episode; [`NavEnv::step`] advances it until the transition says `terminated`
/// (goal reached) or `truncated` (time limit). Starts come only from the RNG
/// the environment was given, so one seed gives one sequence of episodes.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{EnvConfig, NavEnv};
///
/// let mut env = NavEnv::new(EnvConfig::with_disturbance(Field::named("swirl").unwrap()), 7).unwrap();
/// let mut observation = env.reset();
/// let mut steps = 0;
/// loop {
///     // Head for the goal.
///     let transition = env.step([-observation[0], -observation[1]]);
///     steps += 1;
///     observation = transition.observation;
///     if transition.done() {
///         break;
///     }
/// }
/// assert!(steps <= 101);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavEnv {
    config: EnvConfig,
    vehicle: Vehicle,
    rng: ChaCha8Rng,
    state: State,
    previous: State,
    /// `[s_{n−1}, u_{n−1}, …]` for a history memory, `d̂_{n−1}` for an
    /// estimate (empty otherwise).
    #[serde(default)]
    history: Vec<f64>,
    /// The episode's field under domain randomisation.
    #[serde(default)]
    field: Option<Field>,
    /// The prior's plan under a swirl, followed for
    /// [`EnvConfig::replan_every`] steps (unused at 1).
    #[serde(default, skip_serializing_if = "HeldPlan::is_default")]
    held: HeldPlan,
    steps: u32,
    running: bool,
}

impl NavEnv {
    /// An environment whose starts come from a ChaCha8 RNG seeded with `seed`
    /// (the same as `NavEnv::with_rng(config, env_rng(seed, 0))`).
    pub fn new(config: EnvConfig, seed: u64) -> Result<NavEnv, ConfigError> {
        NavEnv::with_rng(config, env_rng(seed, 0))
    }

    /// An environment whose starts come from `rng`.
    pub fn with_rng(config: EnvConfig, rng: ChaCha8Rng) -> Result<NavEnv, ConfigError> {
        config.validate()?;
        Ok(NavEnv {
            vehicle: config.vehicle(),
            rng,
            state: State::default(),
            previous: State::default(),
            history: vec![0.0; config.memory.stored()],
            field: None,
            held: HeldPlan::default(),
            steps: 0,
            running: false,
            config,
        })
    }

    /// The environment's config.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Starts an episode from a start drawn from the environment's RNG.
    pub fn reset(&mut self) -> Observation {
        let start = self.config.sample_start(&mut self.rng);
        self.reset_to(start)
    }

    /// Re-seeds the environment's RNG with `seed`, then resets, as Gymnasium's
    /// `reset(seed=seed)`: later [`NavEnv::reset`]s continue from that seed.
    pub fn reset_with_seed(&mut self, seed: u64) -> Observation {
        self.rng = env_rng(seed, 0);
        self.reset()
    }

    /// Starts an episode from `start`, which is used as given (the authors'
    /// code clipped it to the start box, a no-op for starts drawn from it).
    /// Under domain randomisation the episode's field is drawn now.
    ///
    /// # Panics
    /// If `start` is not finite.
    pub fn reset_to(&mut self, start: State) -> Observation {
        assert!(
            start.is_finite(),
            "NavEnv::reset_to: start {start:?} is not finite"
        );
        self.state = start;
        self.previous = start;
        self.config
            .memory
            .fresh_past(start.to_array(), &mut self.history);
        self.field = self.config.sample_field(&mut self.rng);
        self.held = HeldPlan::default();
        self.steps = 0;
        self.running = true;
        self.observation()
    }

    /// The current observation.
    pub fn observation(&self) -> Observation {
        Observation::new(
            &self.config,
            self.field(),
            &self.state,
            &self.previous,
            &self.history,
        )
    }

    /// The field of the current episode: the config's, or the one drawn for
    /// it under domain randomisation.
    pub fn field(&self) -> &Field {
        self.field.as_ref().unwrap_or(&self.config.disturbance)
    }

    /// The current state of the vehicle.
    pub fn state(&self) -> State {
        self.state
    }

    /// The number of steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// One step under the policy's `action`, disturbed by the config's field.
    ///
    /// The action is clipped to `[−1, 1]` per component and scaled to unit
    /// length ([`unit_heading`]).
    ///
    /// # Panics
    /// If the episode is over or was never reset, or if `action` is not finite.
    pub fn step(&mut self, action: [f64; 2]) -> Transition {
        let disturbance = self.field().at(self.state.x, self.state.y);
        self.advance(action, disturbance)
    }

    /// One step under the policy's `action`, disturbed by `disturbance`
    /// `(d_x, d_y)` instead of the config's field: the entry point of an
    /// adversary, whose action becomes a disturbance through
    /// `unit_heading(nature_action, NATURE_LIMIT)`.
    ///
    /// # Panics
    /// As [`NavEnv::step`], and if `disturbance` is not finite.
    pub fn step_with_disturbance(&mut self, action: [f64; 2], disturbance: [f64; 2]) -> Transition {
        assert!(
            disturbance.iter().all(|d| d.is_finite()),
            "NavEnv::step_with_disturbance: disturbance {disturbance:?} is not finite"
        );
        self.advance(action, disturbance)
    }

    /// One step under the policy's `action`, disturbed by the config's field
    /// plus `push` `(p_x, p_y)`: an adversary acting on top of the sea, as
    /// [`crate::BatchEnv::step_with_added_disturbance`] does for a batch.
    ///
    /// # Panics
    /// As [`NavEnv::step`], and if `push` is not finite.
    pub fn step_with_added_disturbance(&mut self, action: [f64; 2], push: [f64; 2]) -> Transition {
        assert!(
            push.iter().all(|p| p.is_finite()),
            "NavEnv::step_with_added_disturbance: push {push:?} is not finite"
        );
        let [dx, dy] = self.field().at(self.state.x, self.state.y);
        self.advance(action, [dx + push[0], dy + push[1]])
    }

    fn advance(&mut self, action: [f64; 2], disturbance: [f64; 2]) -> Transition {
        assert!(
            self.running,
            "NavEnv::step: the episode is over (or never began); call reset first"
        );
        assert!(
            action.iter().all(|a| a.is_finite()),
            "NavEnv::step: action {action:?} is not finite"
        );
        let action = if self.config.prior.is_none() {
            action
        } else {
            // The config checks that the memory holds what the prior reads.
            let replan = self.config.replan();
            let held = replan.map(|replan| (&mut self.held, replan));
            let [hx, hy] = self
                .config
                .prior
                .heading(
                    &self.state,
                    &self.history,
                    &self.vehicle,
                    self.config.goal_radius,
                    self.config.max_episode_steps,
                    held,
                )
                .expect("a prior has a heading");
            let scale = self.config.residual_scale;
            let [ax, ay] = residual(action, self.config.clip_residual);
            [hx + scale * ax, hy + scale * ay]
        };
        let thrust = unit_heading(action, THRUST_LIMIT);
        let next = self.vehicle.step(&self.state, thrust, disturbance);
        self.config
            .memory
            .push_past(&self.vehicle, &self.state, thrust, &next, &mut self.history);
        self.previous = self.state;
        self.state = next;
        self.steps += 1;
        let terminated = next.distance_to_goal() <= self.config.goal_radius;
        let truncated = !terminated && self.steps >= self.config.max_episode_steps;
        self.running = !(terminated || truncated);
        Transition {
            observation: self.observation(),
            reward: STEP_REWARD,
            terminated,
            truncated,
        }
    }
}
