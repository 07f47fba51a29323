//! A minimum-time planner that knows the dynamics and the field: the limit
//! every learned agent is judged against.
//!
//! - [`Oracle`] plans, from a start, the shortest heading sequence it can find
//!   that brings the vehicle within the goal, with the environment's exact
//!   semantics (its step, its goal check after each step, its time limit).
//!   Each [`Plan`] is replayed through `dynamics::NavEnv` before it is
//!   returned, so every reported arrival step is achieved, and it is never
//!   longer than the paper's baseline from the same start.
//! - For uniform fields (none, constant) the plan is exact: the reachable
//!   positions after `N` steps form an annulus in closed form
//!   ([`ReachableSet`]), and the fewest feasible `N` is the minimum.
//!   For any other field the headings are optimised for a fixed `N` with the
//!   exact gradient of the rollout ([`terminal_cost`], a hand-written
//!   adjoint), lowering `N` while a plan still arrives; an enclosing set
//!   gives a lower bound ([`Plan::lower_bound_steps`]).
//! - [`PlanReplay`] replays plans in the evaluation protocol's lockstep, as a
//!   batch policy (its `act` has the shape of `experiments::Policy::act`, so
//!   a table can score the oracle like any agent).
//!
//! ```
//! use disturbances::Field;
//! use dynamics::{EnvConfig, NavEnv, State};
//! use oracle::{Oracle, OracleOptions};
//!
//! let config = EnvConfig::with_disturbance(Field::named("current_v").unwrap());
//! let oracle = Oracle::new(config.clone(), OracleOptions::default()).unwrap();
//! let start = State { x: 6.0, y: -3.0, vx: 0.0, vy: 1.0 };
//! let plan = oracle.plan(start);
//! assert!(plan.reached() && plan.steps <= plan.baseline_steps);
//!
//! // The plan is a list of actions for the environment itself.
//! let mut env = NavEnv::new(config, 0).unwrap();
//! env.reset_to(start);
//! for &action in &plan.headings {
//!     env.step(action);
//! }
//! assert!(env.state().distance_to_goal() <= 1.0);
//! assert_eq!(Some(env.steps()), plan.arrival_step);
//! ```

mod fields;
mod lbfgs;
mod planner;
mod reach;
mod replay;
mod rollout;

pub use fields::{field_jacobian, is_uniform};
pub use planner::{
    MAX_GUESSES, MAX_ITERATIONS, Oracle, OracleError, OracleOptions, Plan, PlanMethod,
    discounted_return,
};
pub use reach::{ReachableSet, reachable_set};
pub use replay::PlanReplay;
pub use rollout::{Replay, baseline_angle, heading_action, replay, terminal_cost};
