//! The vehicle model of the underwater navigation paper and its navigation
//! environment, single and batched, in Gymnasium's shape.
//!
//! - [`Vehicle`] is eq. (1): one explicit-Euler step of a vehicle of state
//!   [`State`] `(x, y, v_x, v_y)` under a unit thrust and a disturbance.
//! - [`NavEnv`] is the task: reach within 1 m of the origin, −1 reward per
//!   step, at most 101 steps, with `reset` and `step` returning a
//!   [`Transition`] whose `terminated` (goal reached) and `truncated` (time
//!   limit) are told apart.
//! - [`BatchEnv`] steps many environments at once with automatic reset, in a
//!   layout that feeds a network directly.
//! - [`baseline_action`] is the paper's baseline policy (eq. 10), and
//!   [`baseline_actions`] the same for a batch of observations.
//! - [`compensator_heading`] is a controller that compensates the measured
//!   disturbance; under [`Prior::Compensator`] the environment flies it and
//!   the policy's action corrects it.
//! - [`intercept_heading`] is a controller that replans, every step, the
//!   earliest arrival a constant heading can make if the field were uniform
//!   and equal to the measured disturbance; [`intercept_heading_along_path`]
//!   plans the same under the field's change fitted along the path, and
//!   [`intercept_heading_identified`] under a swirl identified from the
//!   measurements, where one fits.
//! - [`FieldFamilies`] draws fields from families wider than the paper's four
//!   (swirls, currents, constant fields anywhere, of either sign, and sums of
//!   two), from an RNG it is given: the source of held-out suites.
//!
//! The semantics are the authors' code's, to the order of floating-point
//! operations: starts uniform over positions and velocities, no clipping of
//! the state after reset, the position moving with the old velocity.
//! Randomness comes only from the ChaCha8 RNG each environment is given, so a
//! seed fixes the run bit for bit. The crate does no I/O.
//!
//! A user needs only this crate (and `disturbances` for fields) to run the
//! environment:
//!
//! ```
//! use disturbances::Field;
//! use dynamics::{EnvConfig, NavEnv, State};
//!
//! let config = EnvConfig::with_disturbance(Field::named("current_v").unwrap());
//! let mut env = NavEnv::new(config, 0).unwrap();
//!
//! // The paper's baseline: always accelerate towards the goal, θ = atan2(−y, −x).
//! let mut observation = env.reset_to(State { x: 6.0, y: -3.0, vx: 0.0, vy: 1.0 });
//! let mut episode_return = 0.0;
//! loop {
//!     let transition = env.step(dynamics::baseline_action(observation[0], observation[1]));
//!     episode_return += transition.reward;
//!     observation = transition.observation;
//!     if transition.terminated {
//!         break;
//!     }
//!     assert!(!transition.truncated, "the baseline arrives from this start");
//! }
//! assert!(env.state().distance_to_goal() <= 1.0);
//! assert_eq!(episode_return, -(env.steps() as f64));
//! ```
//!
//! The vehicle model can also be stepped by hand:
//!
//! ```
//! use dynamics::{State, Vehicle, unit_heading};
//!
//! let vehicle = Vehicle::default(); // Δ = 0.1 s, k_f = 0.5
//! let start = State { x: 1.0, y: 0.0, vx: 0.0, vy: 0.0 };
//! let thrust = unit_heading([-2.0, 0.0], 1.0); // clipped, then scaled: (−1, 0)
//! let next = vehicle.step(&start, thrust, [0.0, 0.0]);
//! assert_eq!(next, State { x: 1.0, y: 0.0, vx: -0.1, vy: 0.0 });
//! ```

mod baseline;
mod batch;
mod env;
mod families;
mod identify;
mod intercept;
mod memory;
mod prior;
mod search;
mod trig;
mod vehicle;

pub use baseline::{baseline_action, baseline_actions};
pub use batch::{BatchEnv, ObsScalar};
pub use env::{
    ConfigError, EnvConfig, MAX_PROBES, MAX_REPLAN_EVERY, MAX_START_POSITION, MAX_START_SPEED,
    NavEnv, Observation, STEP_REWARD, Transition, env_rng, write_probes,
};
pub use families::{FieldFamilies, FieldFamily};
pub use identify::{
    IDENTIFIED_HEADINGS, IDENTIFIED_REFINEMENTS, SWIRL_FIT_TOLERANCE, identified_swirl,
    intercept_heading_identified, intercept_heading_identified_turning,
    intercept_headings_identified, swirl_through,
};
pub use intercept::{
    PATH_SLOPE_TOLERANCE, intercept_heading, intercept_heading_along_path, intercept_horizon,
};
pub use memory::{Measurement, Memory, measurements};
pub use prior::{Prior, compensator_floor, compensator_heading, compensator_heading_with_gain};
pub use search::{
    earliest_constant_heading, earliest_refined_heading, earliest_refined_heading_under,
    earliest_refined_turning_under,
};
pub use vehicle::{NATURE_LIMIT, State, THRUST_LIMIT, Vehicle, angle_push, unit_heading};
