//! Open-loop rollouts of a heading sequence, the adjoint that differentiates
//! them, and the replay of a plan through the environment itself.

use disturbances::Field;
use dynamics::{EnvConfig, NavEnv, State, THRUST_LIMIT, Vehicle, unit_heading};

use crate::fields::field_jacobian;

/// The raw action of heading `angle` (radians): `(cos θ, sin θ)`.
#[inline]
pub fn heading_action(angle: f64) -> [f64; 2] {
    [angle.cos(), angle.sin()]
}

/// The paper's baseline heading at position `(x, y)`: θ = atan2(−y, −x),
/// towards the goal whatever the velocity or the field. The formula of
/// `dynamics::baseline_action`, with the C library's `atan2` (and, through
/// [`heading_action`], its `cos` and `sin`), which can differ from that
/// function's own trigonometry by an ulp.
#[inline]
pub fn baseline_angle(x: f64, y: f64) -> f64 {
    (-y).atan2(-x)
}

/// One step of the environment under heading `angle`, with exactly the
/// operations `NavEnv::step` performs (so trajectories agree bit for bit).
#[inline]
pub(crate) fn step(vehicle: &Vehicle, field: &Field, state: &State, angle: f64) -> State {
    let thrust = unit_heading(heading_action(angle), THRUST_LIMIT);
    vehicle.step(state, thrust, field.at(state.x, state.y))
}

/// The first step (1-based) after which `states[step]` is within `goal_radius`
/// of the origin, if any (`states[0]` is the start and is not checked, as the
/// environment checks only after a step).
pub(crate) fn first_arrival(states: &[State], goal_radius: f64) -> Option<u32> {
    states
        .iter()
        .enumerate()
        .skip(1)
        .find(|(_, state)| state.distance_to_goal() <= goal_radius)
        .map(|(step, _)| step as u32)
}

/// Rolls `angles` out from `start` into `states` (`states[0] = start`, one more
/// state per angle), ignoring the goal: the open-loop trajectory.
pub(crate) fn rollout_into(
    vehicle: &Vehicle,
    field: &Field,
    start: &State,
    angles: &[f64],
    states: &mut Vec<State>,
) {
    states.clear();
    states.push(*start);
    let mut state = *start;
    for &angle in angles {
        state = step(vehicle, field, &state, angle);
        states.push(state);
    }
}

/// The squared distance to the goal after `angles.len() + 1` steps, when the
/// vehicle follows `angles` and then any last heading (the heading of the last
/// step moves only the velocity, not the position), and its gradient with
/// respect to each angle, by a reverse (adjoint) pass through eq. (1).
///
/// `gradient` must have the length of `angles`; `states` is scratch space.
///
/// The forward pass is the environment's own step; the backward pass treats
/// the thrust as exactly `(cos θ, sin θ)` (the environment's clipping and
/// rescaling of that vector changes it by at most an ulp).
pub(crate) fn terminal_cost_into(
    vehicle: &Vehicle,
    field: &Field,
    start: &State,
    angles: &[f64],
    gradient: &mut [f64],
    states: &mut Vec<State>,
) -> f64 {
    assert_eq!(
        gradient.len(),
        angles.len(),
        "terminal_cost: one gradient slot per angle"
    );
    rollout_into(vehicle, field, start, angles, states);
    // The position after one more step moves with the last velocity alone.
    let last = states[angles.len()];
    let x_final = last.x + last.vx * vehicle.dt;
    let y_final = last.y + last.vy * vehicle.dt;
    let cost = x_final * x_final + y_final * y_final;

    let dt = vehicle.dt;
    let decay = 1.0 - dt * vehicle.friction;
    // Adjoint of s_n = ∂cost/∂s_n, starting from the last state s_{N−1}
    // (which the final position depends on through x + Δ v_x):
    // ∂cost/∂(x, y) = 2 (x_N, y_N), ∂cost/∂(v_x, v_y) = 2 Δ (x_N, y_N).
    let [mut ax, mut ay] = [2.0 * x_final, 2.0 * y_final];
    let [mut avx, mut avy] = [2.0 * x_final * dt, 2.0 * y_final * dt];
    for n in (0..angles.len()).rev() {
        // s_{n+1} = step(s_n, θ_n); the adjoint (ax, ay, avx, avy) is that of s_{n+1}.
        // ∂v'_x/∂θ = −Δ sin θ, ∂v'_y/∂θ = Δ cos θ.
        let (sin, cos) = angles[n].sin_cos();
        gradient[n] = dt * (cos * avy - sin * avx);
        // x' = x + Δ v_x, v'_x = v_x + Δ (cos θ + d_x(x, y) − k_f v_x), same in y:
        // ∂/∂x = ax' + Δ (avx' ∂d_x/∂x + avy' ∂d_y/∂x), ∂/∂v_x = Δ ax' + (1 − Δ k_f) avx'.
        let state = &states[n];
        let [[dxdx, dxdy], [dydx, dydy]] = field_jacobian(field, state.x, state.y);
        let new_ax = ax + dt * (avx * dxdx + avy * dydx);
        let new_ay = ay + dt * (avx * dxdy + avy * dydy);
        let new_avx = dt * ax + decay * avx;
        let new_avy = dt * ay + decay * avy;
        [ax, ay, avx, avy] = [new_ax, new_ay, new_avx, new_avy];
    }
    cost
}

/// The squared distance to the goal after `angles.len() + 1` steps from
/// `start` under `config`'s vehicle and field, when the vehicle heads along
/// `angles` (radians) for the first `angles.len()` steps (the last step's
/// heading does not move the position), and its exact gradient with respect
/// to each angle, written into `gradient`, by a hand-written adjoint.
///
/// This is the objective the planner minimises for a fixed number of steps.
///
/// # Panics
/// If `gradient` and `angles` differ in length.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{EnvConfig, State};
/// use oracle::terminal_cost;
///
/// let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
/// let start = State { x: 4.0, y: 3.0, vx: 0.0, vy: 0.0 };
/// let angles = vec![std::f64::consts::PI; 30]; // 31 steps along −x
/// let mut gradient = vec![0.0; 30];
/// let cost = terminal_cost(&config, &start, &angles, &mut gradient);
/// // Turning the first heading a little changes the cost as the gradient says.
/// let mut turned = angles.clone();
/// turned[0] += 1e-6;
/// let turned_cost = terminal_cost(&config, &start, &turned, &mut vec![0.0; 30]);
/// assert!((turned_cost - cost - 1e-6 * gradient[0]).abs() < 1e-9);
/// ```
pub fn terminal_cost(
    config: &EnvConfig,
    start: &State,
    angles: &[f64],
    gradient: &mut [f64],
) -> f64 {
    let mut states = Vec::with_capacity(angles.len() + 1);
    terminal_cost_into(
        &config.vehicle(),
        &config.disturbance,
        start,
        angles,
        gradient,
        &mut states,
    )
}

/// What replaying a list of raw actions through the environment gave.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// The actions actually taken: the given ones, up to the end of the episode.
    pub actions: Vec<[f64; 2]>,
    /// The states `s_0 ..= s_steps`.
    pub trajectory: Vec<State>,
    /// The step after which the vehicle was within the goal, if it arrived.
    pub arrival_step: Option<u32>,
}

impl Replay {
    /// The number of steps the episode took.
    pub fn steps(&self) -> u32 {
        self.actions.len() as u32
    }
}

/// Replays `actions` from `start` through a fresh [`NavEnv`] under `config`
/// (`reset_to`, then `step` until the episode ends or the actions run out).
///
/// # Panics
/// If `config` is invalid, or an action is not finite.
pub fn replay(config: &EnvConfig, start: State, actions: &[[f64; 2]]) -> Replay {
    let mut env = NavEnv::new(config.clone(), 0).expect("oracle::replay: invalid env config");
    env.reset_to(start);
    let mut replay = Replay {
        actions: Vec::with_capacity(actions.len()),
        trajectory: vec![start],
        arrival_step: None,
    };
    for &action in actions {
        let transition = env.step(action);
        replay.actions.push(action);
        replay.trajectory.push(env.state());
        if transition.terminated {
            replay.arrival_step = Some(env.steps());
        }
        if transition.done() {
            break;
        }
    }
    replay
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn own_step_is_the_environments_bit_for_bit() {
        let config = EnvConfig::with_disturbance(Field::named("swirl").unwrap());
        let start = State::from_array([3.0, -4.0, 1.5, 0.25]);
        let angles: Vec<f64> = (0..40).map(|i| 0.3 * i as f64 - 2.0).collect();
        let mut states = Vec::new();
        rollout_into(
            &config.vehicle(),
            &config.disturbance,
            &start,
            &angles,
            &mut states,
        );
        let mut env = NavEnv::new(config, 0).unwrap();
        env.reset_to(start);
        for (n, &angle) in angles.iter().enumerate() {
            let transition = env.step(heading_action(angle));
            assert_eq!(env.state(), states[n + 1], "step {n}");
            if transition.done() {
                break;
            }
        }
    }

    #[test]
    fn adjoint_gradient_matches_central_differences() {
        let fields = [
            Field::Zero,
            Field::named("constant").unwrap(),
            Field::named("swirl").unwrap(),
            Field::named("current_v").unwrap(),
            Field::named("current_h").unwrap(),
            Field::Sum(vec![
                Field::named("swirl").unwrap(),
                Field::named("current_h").unwrap(),
                Field::named("current_v").unwrap(),
            ]),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for field in fields {
            let config = EnvConfig::with_disturbance(field);
            for _ in 0..3 {
                let start = config.sample_start(&mut rng);
                let n = rng.random_range(5..60);
                let angles: Vec<f64> = (0..n)
                    .map(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI))
                    .collect();
                let mut gradient = vec![0.0; n];
                terminal_cost(&config, &start, &angles, &mut gradient);
                let h = 1e-6;
                let mut scratch = vec![0.0; n];
                for i in 0..n {
                    let mut shifted = angles.clone();
                    shifted[i] = angles[i] + h;
                    let plus = terminal_cost(&config, &start, &shifted, &mut scratch);
                    shifted[i] = angles[i] - h;
                    let minus = terminal_cost(&config, &start, &shifted, &mut scratch);
                    let numeric = (plus - minus) / (2.0 * h);
                    assert!(
                        (gradient[i] - numeric).abs() <= 1e-6 * (1.0 + numeric.abs()),
                        "{:?}, {n} angles, angle {i}: adjoint {} vs differences {numeric}",
                        config.disturbance,
                        gradient[i]
                    );
                }
            }
        }
    }

    #[test]
    fn replay_stops_at_the_goal() {
        let config = EnvConfig::default();
        // From rest 1.05 m away, heading home arrives within a few steps and
        // the remaining actions are not taken.
        let start = State::from_array([1.05, 0.0, -1.0, 0.0]);
        let replay = replay(&config, start, &[[-1.0, 0.0]; 10]);
        assert_eq!(replay.arrival_step, Some(1));
        assert_eq!(replay.steps(), 1);
        assert_eq!(replay.trajectory.len(), 2);
    }
}
