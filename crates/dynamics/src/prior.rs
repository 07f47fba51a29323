//! An action prior: a controller that steers by the measured disturbance,
//! whose heading the policy's action corrects (residual learning).
//!
//! Both controllers treat the last step's disturbance estimate `d̂` (from
//! eq. 1, see [`crate::Memory::Estimate`]) as a uniform field.
//! [`compensator_heading`] (here) steers the velocity towards the fastest
//! velocity that points at the goal and can be held against `d̂`;
//! [`crate::intercept_heading`] heads for the earliest arrival a constant
//! heading can make. Under [`Prior::Compensator`] or [`Prior::Intercept`]
//! the environment adds that heading to the policy's raw action before
//! clipping and normalising it, so a policy that outputs zero flies the
//! controller and a learned policy corrects it.

use std::fmt;

use serde::{Deserialize, Deserializer, Serialize, Serializer, de};

use crate::identify::{HeldPlan, Holding, Replan, identified_plan, planned_headings_identified};
use crate::intercept::{intercept_heading, intercept_heading_along_path, intercept_horizon};
use crate::memory::{Memory, measurements};
use crate::vehicle::{State, THRUST_LIMIT, Vehicle};

/// What the environment adds to the policy's raw action (`prior` in an
/// [`crate::EnvConfig`]; `"none"`, the default, adds nothing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Prior {
    /// The action is the heading (the paper's task).
    #[default]
    None,
    /// The action corrects [`compensator_heading`]: the vehicle flies the
    /// controller when the action is zero. Needs a memory that holds the
    /// disturbance estimate (`"estimate"` or `{ estimates = k }`).
    Compensator,
    /// The action corrects [`crate::intercept_heading`] (planning
    /// [`crate::intercept_horizon`] steps ahead), under the same memory.
    Intercept,
    /// The action corrects [`crate::intercept_heading_along_path`] (the same
    /// horizon), which fits the field's change along the path to the last
    /// three measured disturbances. Needs a memory of the last `k ≥ 3`
    /// states and thrusts (`{ history = k }`), from which it measures them.
    InterceptPath,
    /// The action corrects [`crate::intercept_heading_identified`] (the
    /// same horizon): under a swirl identified from the last three measured
    /// disturbances, the earliest constant heading a refined search finds;
    /// elsewhere [`Prior::InterceptPath`]'s heading. The same memory.
    InterceptSwirl,
    /// The action corrects [`crate::intercept_heading_identified_turning`]:
    /// [`Prior::InterceptSwirl`] with plans that turn as well (under an
    /// identified swirl, steering at a constant angle to the goal's bearing
    /// where that arrives sooner). The same memory.
    InterceptSwirlTurning,
}

impl Prior {
    /// Whether this is [`Prior::None`].
    pub fn is_none(&self) -> bool {
        *self == Prior::None
    }

    /// Whether it plans under identified swirls ([`Prior::InterceptSwirl`],
    /// [`Prior::InterceptSwirlTurning`]), whose plans
    /// [`crate::EnvConfig::replan_every`] spaces.
    pub fn plans_under_swirls(self) -> bool {
        matches!(self, Prior::InterceptSwirl | Prior::InterceptSwirlTurning)
    }

    /// Its name in configs.
    pub fn name(self) -> &'static str {
        match self {
            Prior::None => "none",
            Prior::Compensator => "compensator",
            Prior::Intercept => "intercept",
            Prior::InterceptPath => "intercept_path",
            Prior::InterceptSwirl => "intercept_swirl",
            Prior::InterceptSwirlTurning => "intercept_swirl_turning",
        }
    }

    /// The prior's heading at `state` for the vehicle `vehicle`, given the
    /// values the memory holds after `s_n` (`past`: the estimate first under
    /// an estimate memory, the states and thrusts under a history), the
    /// goal's radius and the episode's step limit; `None` for
    /// [`Prior::None`]. With `held` (under [`Prior::InterceptSwirl`] and
    /// [`Prior::InterceptSwirlTurning`]), the environment's plan and how a
    /// plan is followed ([`HeldPlan`]). [`crate::NavEnv`] and
    /// [`crate::BatchEnv`] both add the action to this.
    #[inline]
    pub(crate) fn heading(
        self,
        state: &State,
        past: &[f64],
        vehicle: &Vehicle,
        goal_radius: f64,
        max_episode_steps: u32,
        held: Option<(&mut HeldPlan, Replan)>,
    ) -> Option<[f64; 2]> {
        let horizon = intercept_horizon(max_episode_steps);
        match self {
            Prior::None => None,
            Prior::Compensator => Some(compensator_heading(
                state,
                [past[0], past[1]],
                vehicle.friction,
            )),
            Prior::Intercept => Some(intercept_heading(
                state,
                [past[0], past[1]],
                vehicle,
                goal_radius,
                horizon,
            )),
            Prior::InterceptPath => {
                let measured = measurements(state, past, vehicle);
                let path = intercept_heading_along_path;
                Some(path(state, measured, vehicle, goal_radius, horizon))
            }
            Prior::InterceptSwirl | Prior::InterceptSwirlTurning => {
                let measured = measurements(state, past, vehicle);
                let turning = self == Prior::InterceptSwirlTurning;
                Some(identified_plan(
                    state,
                    measured,
                    vehicle,
                    goal_radius,
                    horizon,
                    turning,
                    held,
                ))
            }
        }
    }

    /// [`Prior::heading`] (not [`Prior::None`]) of many states at once:
    /// `inputs` gives each state with its memory's values, `headings`
    /// receives the headings in order, bit for bit those of
    /// [`Prior::heading`], with `held` each state's plan as there. Under
    /// [`Prior::InterceptSwirl`] and [`Prior::InterceptSwirlTurning`] the
    /// plans are made together
    /// ([`crate::identify::planned_headings_identified`]).
    pub(crate) fn headings<'p>(
        self,
        inputs: impl Iterator<Item = (State, &'p [f64])>,
        vehicle: &Vehicle,
        goal_radius: f64,
        max_episode_steps: u32,
        headings: &mut [[f64; 2]],
        held: Option<Holding<'_>>,
    ) {
        if matches!(self, Prior::InterceptSwirl | Prior::InterceptSwirlTurning) {
            let measured = inputs.map(|(state, past)| (state, measurements(&state, past, vehicle)));
            let horizon = intercept_horizon(max_episode_steps);
            let turning = self == Prior::InterceptSwirlTurning;
            planned_headings_identified(
                measured,
                vehicle,
                goal_radius,
                horizon,
                headings,
                turning,
                held,
            );
            return;
        }
        for ((state, past), heading) in inputs.zip(headings) {
            *heading = self
                .heading(&state, past, vehicle, goal_radius, max_episode_steps, None)
                .expect("a prior has a heading");
        }
    }

    /// Whether `memory` holds what the prior steers by: an estimate for the
    /// compensator and the intercepting controller, three steps of history for
    /// [`Prior::InterceptPath`], [`Prior::InterceptSwirl`] and
    /// [`Prior::InterceptSwirlTurning`]; the requirement in words otherwise.
    pub(crate) fn check_memory(self, memory: Memory) -> Result<(), &'static str> {
        match (self, memory) {
            (Prior::None, _)
            | (Prior::Compensator | Prior::Intercept, Memory::Estimate | Memory::Estimates(_)) => {
                Ok(())
            }
            (
                Prior::InterceptPath | Prior::InterceptSwirl | Prior::InterceptSwirlTurning,
                Memory::History(k),
            ) if k >= 3 => Ok(()),
            (Prior::Compensator | Prior::Intercept, _) => Err(
                "steers by the disturbance estimate: it needs `memory = \"estimate\"` or `{ estimates = k }`",
            ),
            (Prior::InterceptPath | Prior::InterceptSwirl | Prior::InterceptSwirlTurning, _) => {
                Err(
                    "measures the last three steps' disturbances: it needs `memory = { history = k }` with k ≥ 3",
                )
            }
        }
    }
}

impl fmt::Display for Prior {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Prior {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Prior {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Prior, D::Error> {
        let name = String::deserialize(deserializer)?;
        match name.as_str() {
            "none" => Ok(Prior::None),
            "compensator" => Ok(Prior::Compensator),
            "intercept" => Ok(Prior::Intercept),
            "intercept_path" => Ok(Prior::InterceptPath),
            "intercept_swirl" => Ok(Prior::InterceptSwirl),
            "intercept_swirl_turning" => Ok(Prior::InterceptSwirlTurning),
            other => Err(de::Error::custom(format!(
                "unknown prior `{other}`: expected \"none\", \"compensator\", \"intercept\", \"intercept_path\", \"intercept_swirl\" or \"intercept_swirl_turning\""
            ))),
        }
    }
}

/// The compensating controller's unit heading at `state`, given the
/// disturbance estimate `estimate` `(d̂_x, d̂_y)` and the friction `k_f`:
/// [`compensator_heading_with_gain`] with the gain `k_f`, which corrects a
/// velocity error at the rate friction damps it, and the floor
/// [`compensator_floor`] under its target speed, half the speed the thrust
/// holds in still water.
///
/// Both were chosen on a validation suite drawn from a seed of its own,
/// never the held-out one (`cargo run --release -p experiments --example
/// compensator_gain`, gains × floors): without a floor, gains of 0.25-0.75
/// per second were within 0.15 steps of one another there (+1.18 to +1.32
/// steps behind the oracle), 2-3 per second 0.65-0.9 steps worse; the floor
/// took gain `k_f` from +1.21 to +0.97 (floors of 0.75-1.5 m/s: +0.94 to
/// +1.02) and from 32 to 35 of 40 fields within 2 steps.
///
/// ```
/// use dynamics::{State, compensator_heading};
/// // At rest on the x axis with no disturbance: straight at the goal.
/// let h = compensator_heading(&State { x: 5.0, y: 0.0, vx: 0.0, vy: 0.0 }, [0.0, 0.0], 0.5);
/// assert!((h[0] + 1.0).abs() < 1e-15 && h[1].abs() < 1e-15);
/// ```
pub fn compensator_heading(state: &State, estimate: [f64; 2], friction: f64) -> [f64; 2] {
    compensator_heading_with_gain(
        state,
        estimate,
        friction,
        friction,
        compensator_floor(friction),
    )
}

/// The floor under the compensating controller's target speed (m/s) for
/// the friction `k_f`: half the speed a thrust of length 1 holds in still
/// water, `1 / (2 k_f)` (1 m/s for the paper's `k_f = 0.5`). Across a
/// current as strong as the thrust, where no speed along the line to the
/// goal can be held, the controller then gives up part of the line and
/// advances instead of stalling.
pub fn compensator_floor(friction: f64) -> f64 {
    THRUST_LIMIT / (2.0 * friction)
}

/// The compensating controller with the velocity gain `gain` (per second)
/// and a floor `min_speed` (m/s) under its target speed.
///
/// With `g` the unit vector towards the goal, the target velocity is `w = s g`
/// with `s` the largest speed for which a thrust of length 1 holds it against
/// a uniform `d̂` (`|k_f s g − d̂| = 1`; 0 where none can), or `min_speed` if
/// that is larger: where the field allows less, the thrust's scaling to
/// length 1 then compensates only part of the drift rather than stalling
/// against it. The thrust is `k_f w − d̂ + gain · (w − v)`, the steady thrust
/// of `w` plus a correction of the velocity error, scaled to length 1 (no
/// thrust at the goal itself). [`compensator_heading`] is `gain = k_f`,
/// `min_speed =` [`compensator_floor`]`(k_f)`.
pub fn compensator_heading_with_gain(
    state: &State,
    estimate: [f64; 2],
    friction: f64,
    gain: f64,
    min_speed: f64,
) -> [f64; 2] {
    let [dx, dy] = estimate;
    let distance = state.x.hypot(state.y);
    if distance <= 0.0 {
        return [0.0, 0.0];
    }
    let (gx, gy) = (-state.x / distance, -state.y / distance);
    // s solves k_f² s² − 2 k_f s (g·d̂) + |d̂|² − 1 = 0: its larger root.
    let along = gx * dx + gy * dy;
    let discriminant = (along * along - (dx * dx + dy * dy) + THRUST_LIMIT * THRUST_LIMIT).max(0.0);
    let speed = if friction > 0.0 {
        ((along + discriminant.sqrt()) / friction).max(min_speed)
    } else {
        // Without friction no thrust is needed to hold a speed: a large one.
        f64::from(u8::MAX)
    };
    let (wx, wy) = (speed * gx, speed * gy);
    let ux = friction * wx - dx + gain * (wx - state.vx);
    let uy = friction * wy - dy + gain * (wy - state.vy);
    let length = ux.hypot(uy);
    if length > 0.0 && length.is_finite() {
        [ux / length, uy / length]
    } else {
        [gx, gy]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;

    #[test]
    fn the_heading_has_length_one() {
        for (state, d) in [
            (State::from_array([3.0, -4.0, 1.0, 2.0]), [0.3, -0.2]),
            (State::from_array([-8.0, 1.0, -2.0, 0.0]), [-0.9, 0.1]),
            (State::from_array([0.5, 0.5, 0.0, 0.0]), [2.0, 2.0]),
        ] {
            let [hx, hy] = compensator_heading(&state, d, 0.5);
            assert!((hx.hypot(hy) - 1.0).abs() < 1e-12, "{state:?} {d:?}");
        }
        // At the goal itself there is no direction: no thrust.
        assert_eq!(
            compensator_heading(&State::from_array([0.0, 0.0, 1.0, 1.0]), [0.1, 0.0], 0.5),
            [0.0, 0.0]
        );
    }

    #[test]
    fn it_holds_the_line_to_the_goal_across_a_crosswind() {
        // A uniform current of 0.6 across the line from (10, 0) to the goal:
        // the baseline, heading at the goal, drifts far off the line; the
        // compensator, given the exact disturbance, stays near it.
        let vehicle = Vehicle::default();
        let d = [0.0, 0.6];
        let fly = |heading: &dyn Fn(&State) -> [f64; 2]| {
            let mut state = State::from_array([10.0, 0.0, 0.0, 0.0]);
            let mut worst: f64 = 0.0;
            for step in 1..=101 {
                state = vehicle.step(&state, heading(&state), d);
                worst = worst.max(state.y.abs());
                if state.distance_to_goal() <= 1.0 {
                    return (step, worst);
                }
            }
            (101, worst)
        };
        let (steps, off_line) = fly(&|s| compensator_heading(s, d, vehicle.friction));
        let (baseline_steps, baseline_off_line) = fly(&|s| crate::baseline_action(s.x, s.y));
        assert!(off_line < 0.5, "compensator {off_line} m off the line");
        assert!(baseline_off_line > 2.0, "baseline {baseline_off_line} m");
        assert!(steps < baseline_steps, "{steps} against {baseline_steps}");
    }

    #[test]
    fn a_floor_under_the_target_speed_keeps_it_moving_across_a_current_as_strong_as_the_thrust() {
        // Across a uniform current of 1, the thrust, nothing holds the line
        // to the goal: the controller without a floor stalls against the
        // current, with its floor of 1 m/s it gives up part of the line and
        // advances.
        let vehicle = Vehicle::default();
        let d = [0.0, 1.0];
        let fly = |min_speed: f64| {
            let mut state = State::from_array([10.0, 0.0, 0.0, 0.0]);
            for _ in 0..50 {
                let heading = compensator_heading_with_gain(
                    &state,
                    d,
                    vehicle.friction,
                    vehicle.friction,
                    min_speed,
                );
                state = vehicle.step(&state, heading, d);
            }
            state
        };
        let (stalled, moving) = (fly(0.0), fly(compensator_floor(vehicle.friction)));
        assert_eq!(compensator_floor(vehicle.friction), 1.0);
        assert!(stalled.x > 9.5, "{stalled:?}");
        assert!(moving.x < 8.0, "{moving:?}");
        // The floor and the gain k_f are the controller itself, bit for bit.
        let state = State::from_array([3.0, -4.0, 1.0, 2.0]);
        assert_eq!(
            compensator_heading_with_gain(&state, [0.3, -0.2], 0.5, 0.5, 1.0),
            compensator_heading(&state, [0.3, -0.2], 0.5)
        );
        // Across the current the floor is what changes the heading.
        let across = State::from_array([10.0, 0.0, 0.0, 0.0]);
        assert_ne!(
            compensator_heading_with_gain(&across, d, 0.5, 0.5, 0.0),
            compensator_heading(&across, d, 0.5)
        );
    }

    #[test]
    fn it_names_itself_and_refuses_unknown_priors() {
        #[derive(Deserialize, Serialize)]
        struct Holder {
            prior: Prior,
        }
        let holder: Holder = toml::from_str("prior = \"compensator\"").unwrap();
        assert_eq!(holder.prior, Prior::Compensator);
        assert_eq!(
            toml::to_string(&holder).unwrap().trim(),
            "prior = \"compensator\""
        );
        let err = toml::from_str::<Holder>("prior = \"pid\"")
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("unknown prior `pid`"), "{err}");
    }
}
