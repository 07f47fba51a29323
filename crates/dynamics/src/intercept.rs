//! The intercepting controller: every step it plans the earliest arrival a
//! constant heading can make if the field were uniform and equal to the last
//! step's disturbance estimate `d̂`, and steers along that plan.
//!
//! Under a uniform field `d` and a constant thrust `u` (`|u| = 1`), eq. (1)
//! ([`Vehicle::step`]) is linear: after `n` steps from `(p_0, v_0)`,
//!
//! ```text
//! v_n = α_n v_0 + β_n (u + d),   α_0 = 1, β_0 = 0, α_n = q α_{n−1}, β_n = q β_{n−1} + Δ,
//! p_n = p_0 + A_n v_0 + B_n (u + d),   A_n = A_{n−1} + Δ α_{n−1}, B_n = B_{n−1} + Δ β_{n−1},
//! ```
//!
//! with `q = 1 − k_f Δ`. With `c_n = p_0 + A_n v_0 + B_n d`, the positions a
//! unit heading can reach at step `n` form the disc of radius `B_n` around
//! `c_n`, so the goal's disc (radius `r`) can be reached at step `n` exactly
//! when `|c_n| ≤ r + B_n`, and `u = −c_n / |c_n|` brings the vehicle nearest
//! the goal then. [`intercept_heading`] takes the first such `n` within its
//! horizon (where none is, the `n` whose disc comes nearest the goal) and
//! returns that `u`. Replanned every step under a field that really is
//! uniform and known, it arrives no later than its first plan says: the plan
//! it is following stays feasible one step on (a test checks this).
//!
//! Where the compensator ([`crate::compensator_heading`]) holds a velocity
//! along the straight line to the goal, this controller uses the drift: it
//! aims at where the vehicle will be carried, so across a current as strong
//! as its thrust it still arrives by the quickest constant heading.

use crate::vehicle::{State, Vehicle};

/// How many steps ahead the intercepting controller plans in an episode of
/// at most `max_episode_steps` steps: twice that, so that where the goal
/// cannot be reached in time a plan beyond the limit still points the
/// vehicle the quickest way in.
pub fn intercept_horizon(max_episode_steps: u32) -> u32 {
    max_episode_steps.saturating_mul(2)
}

/// The intercepting controller's unit heading at `state`, for the vehicle
/// `vehicle`, given the disturbance estimate `estimate` `(d̂_x, d̂_y)`, the goal's
/// radius `goal_radius`, looking at most `horizon` steps ahead (see the
/// module's documentation). At the goal's centre, and for a horizon of 0, it
/// heads at the goal (no thrust exactly at the centre).
///
/// ```
/// use dynamics::{State, Vehicle, intercept_heading};
/// // At rest on the x axis with no disturbance: straight at the goal.
/// let h = intercept_heading(&State { x: 5.0, y: 0.0, vx: 0.0, vy: 0.0 }, [0.0, 0.0], &Vehicle::default(), 1.0, 200);
/// assert!((h[0] + 1.0).abs() < 1e-15 && h[1].abs() < 1e-15);
/// ```
pub fn intercept_heading(
    state: &State,
    estimate: [f64; 2],
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
) -> [f64; 2] {
    let (aim_x, aim_y) = match plan(state, estimate, vehicle, goal_radius, horizon) {
        Some(plan) => plan.centre,
        None => (state.x, state.y),
    };
    // Head from the drifting centre towards the goal.
    let length = aim_x.hypot(aim_y);
    if length > 0.0 && length.is_finite() {
        [-aim_x / length, -aim_y / length]
    } else {
        [0.0, 0.0]
    }
}

/// The plan [`intercept_heading`] steers by.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Plan {
    /// The step it arrives at (or comes nearest the goal at).
    step: u32,
    /// `c_n`: where the vehicle drifts to by then with no thrust of its own.
    centre: (f64, f64),
    /// `|c_n| − B_n`: how far from the goal the nearest reachable point is.
    gap: f64,
}

/// The earliest step within `horizon` at which a constant heading reaches
/// the goal's disc under the uniform field `estimate`, else the step whose
/// reachable disc comes nearest it; `None` for a horizon of 0.
///
/// A test on squares (no root) first rules out the steps whose disc is
/// clearly short of the goal's, by a relative margin of 10⁻⁹ that rounding
/// cannot cross; the exact test decides the others. So the step found, and
/// with it the heading, is the one a single pass of exact tests finds
/// ([`plan_by_exact_tests`] in the tests), at a fraction of its cost.
fn plan(
    state: &State,
    estimate: [f64; 2],
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
) -> Option<Plan> {
    for (step, (cx, cy), b) in discs(state, estimate, vehicle, horizon) {
        let reach = goal_radius + b;
        if cx * cx + cy * cy > reach * reach * (1.0 + 1e-9) {
            continue;
        }
        let gap = cx.hypot(cy) - b;
        if gap <= goal_radius {
            return Some(Plan {
                step,
                centre: (cx, cy),
                gap,
            });
        }
    }
    // No step arrives: the one whose disc comes nearest the goal.
    let mut best: Option<Plan> = None;
    for (step, centre, b) in discs(state, estimate, vehicle, horizon) {
        let gap = centre.0.hypot(centre.1) - b;
        if best.is_none_or(|best| gap < best.gap) {
            best = Some(Plan { step, centre, gap });
        }
    }
    best
}

/// The discs a constant heading can reach, step by step within `horizon`
/// under the uniform field `estimate`: `(n, c_n, B_n)`, from the first step
/// the heading moves the vehicle (`B_1 = 0`: the first step moves with the
/// old velocity alone).
fn discs(
    state: &State,
    estimate: [f64; 2],
    vehicle: &Vehicle,
    horizon: u32,
) -> impl Iterator<Item = (u32, (f64, f64), f64)> {
    let (x, y, vx, vy) = (state.x, state.y, state.vx, state.vy);
    (1..=horizon)
        .zip(coefficients(vehicle))
        .filter(|&(_, [_, b])| b > 0.0)
        .map(move |(step, [a, b])| {
            let centre = (x + a * vx + b * estimate[0], y + a * vy + b * estimate[1]);
            (step, centre, b)
        })
}

/// `[A_n, B_n]` for `n = 1, 2, ...`: the weights of `v_0` and of `u + d` in
/// the position after `n` steps under a constant `u + d`.
fn coefficients(vehicle: &Vehicle) -> Coefficients {
    Coefficients {
        q: 1.0 - vehicle.friction * vehicle.dt,
        dt: vehicle.dt,
        alpha: 1.0,
        beta: 0.0,
        a: 0.0,
        b: 0.0,
    }
}

/// The recurrences of [`coefficients`]: `(α, β, A, B)` after the steps so far.
struct Coefficients {
    q: f64,
    dt: f64,
    alpha: f64,
    beta: f64,
    a: f64,
    b: f64,
}

impl Iterator for Coefficients {
    type Item = [f64; 2];

    #[inline]
    fn next(&mut self) -> Option<[f64; 2]> {
        let Coefficients {
            q,
            dt,
            alpha,
            beta,
            a,
            b,
        } = *self;
        (self.alpha, self.beta) = (q * alpha, q * beta + dt);
        (self.a, self.b) = (a + dt * alpha, b + dt * beta);
        Some([self.a, self.b])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A state with its position and velocity components uniform in
    /// `[-position, position]` and `[-speed, speed]`.
    fn random_state(rng: &mut ChaCha8Rng, position: f64, speed: f64) -> State {
        let [x, y] = [(); 2].map(|()| rng.random_range(-position..position));
        let [vx, vy] = [(); 2].map(|()| rng.random_range(-speed..speed));
        State { x, y, vx, vy }
    }

    #[test]
    fn the_closed_form_is_the_simulated_position() {
        // p_n = p_0 + A_n v_0 + B_n (u + d), against eq. (1) stepped n times.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let mut state = random_state(&mut rng, 5.0, 5.0);
            let start = state;
            let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let u = [angle.cos(), angle.sin()];
            let d = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            for [a, b] in coefficients(&vehicle).take(150) {
                state = vehicle.step(&state, u, d);
                let x = start.x + a * start.vx + b * (u[0] + d[0]);
                let y = start.y + a * start.vy + b * (u[1] + d[1]);
                assert!(
                    (x - state.x).abs() < 1e-9 && (y - state.y).abs() < 1e-9,
                    "{start:?} {u:?} {d:?}: ({x}, {y}) against {state:?}"
                );
            }
        }
    }

    /// The plan as a single pass of exact tests: the definition
    /// [`plan`] must agree with.
    fn plan_by_exact_tests(
        state: &State,
        estimate: [f64; 2],
        vehicle: &Vehicle,
        goal_radius: f64,
        horizon: u32,
    ) -> Option<Plan> {
        let mut best: Option<Plan> = None;
        for (step, centre, b) in discs(state, estimate, vehicle, horizon) {
            let gap = centre.0.hypot(centre.1) - b;
            if best.is_none_or(|best| gap < best.gap) {
                best = Some(Plan { step, centre, gap });
            }
            if gap <= goal_radius {
                break;
            }
        }
        best
    }

    #[test]
    fn the_plan_is_that_of_exact_tests_bit_for_bit() {
        // Starts anywhere in and beyond the arena, estimates up to twice the
        // thrust (many with no arrival in the horizon), short horizons and
        // small goals too.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut arrivals = 0;
        for case in 0..200_000 {
            let state = random_state(&mut rng, 15.0, 3.0);
            let d = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
            let (radius, horizon) = match case % 4 {
                0 => (1.0, 202),
                1 => (1.0, 30),
                2 => (0.05, 202),
                _ => (rng.random_range(0.1..3.0), rng.random_range(0..300)),
            };
            let fast = plan(&state, d, &vehicle, radius, horizon);
            let exact = plan_by_exact_tests(&state, d, &vehicle, radius, horizon);
            assert_eq!(fast, exact, "{state:?} {d:?} {radius} {horizon}");
            arrivals += usize::from(fast.is_some_and(|p| p.gap <= radius));
        }
        assert!(
            (40_000..160_000).contains(&arrivals),
            "{arrivals} of 200000 plans arrive: the cases test one side only"
        );
    }

    #[test]
    fn the_heading_has_length_one() {
        let vehicle = Vehicle::default();
        for (state, d) in [
            (State::from_array([3.0, -4.0, 1.0, 2.0]), [0.3, -0.2]),
            (State::from_array([-8.0, 1.0, -2.0, 0.0]), [-0.9, 0.1]),
            (State::from_array([0.5, 0.5, 0.0, 0.0]), [2.0, 2.0]),
        ] {
            let [hx, hy] = intercept_heading(&state, d, &vehicle, 1.0, 200);
            assert!((hx.hypot(hy) - 1.0).abs() < 1e-12, "{state:?} {d:?}");
        }
        assert_eq!(
            intercept_heading(
                &State::from_array([0.0, 0.0, 0.0, 0.0]),
                [0.0, 0.0],
                &vehicle,
                1.0,
                0
            ),
            [0.0, 0.0]
        );
    }

    /// Flies the controller under the uniform field `d`, known exactly, from
    /// `start`; returns the step it reaches the goal at, if it does.
    fn fly(start: State, d: [f64; 2], heading: impl Fn(&State) -> [f64; 2]) -> Option<u32> {
        let vehicle = Vehicle::default();
        let mut state = start;
        for step in 1..=300 {
            state = vehicle.step(&state, heading(&state), d);
            if state.distance_to_goal() <= 1.0 {
                return Some(step);
            }
        }
        None
    }

    #[test]
    fn under_a_known_uniform_field_it_arrives_no_later_than_planned() {
        // Replanning keeps the plan it follows feasible, so the first plan's
        // step is an upper bound on the arrival; and no slower than the
        // compensator, which holds the straight line to the goal.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut faster = 0;
        for _ in 0..200 {
            let start = random_state(&mut rng, 10.0, 2.0);
            let d = [rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9)];
            let first = plan(&start, d, &vehicle, 1.0, 300).expect("a horizon of 300 plans");
            if first.gap > 1.0 {
                continue;
            }
            let arrived = fly(start, d, |s| intercept_heading(s, d, &vehicle, 1.0, 300))
                .unwrap_or_else(|| panic!("{start:?} {d:?}: planned for step {}", first.step));
            assert!(
                arrived <= first.step,
                "{start:?} {d:?}: {arrived} > {}",
                first.step
            );
            let compensator = fly(start, d, |s| {
                crate::compensator_heading(s, d, vehicle.friction)
            });
            assert!(
                compensator.is_none_or(|c| arrived <= c),
                "{start:?} {d:?}: {arrived} after the compensator's {compensator:?}"
            );
            faster += usize::from(compensator.is_none_or(|c| arrived < c));
        }
        assert!(
            faster > 50,
            "faster than the compensator from only {faster} starts"
        );
    }
}
