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

use crate::memory::Measurement;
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
    aim(plan(state, estimate, vehicle, goal_radius, horizon), state)
}

/// The heading that follows `plan`: from its drifting centre towards the
/// goal (at the goal's centre, or without a plan, from the vehicle's
/// position).
fn aim(plan: Option<Plan>, state: &State) -> [f64; 2] {
    let (aim_x, aim_y) = plan.map_or((state.x, state.y), |plan| plan.centre);
    let length = aim_x.hypot(aim_y);
    if length > 0.0 && length.is_finite() {
        [-aim_x / length, -aim_y / length]
    } else {
        [0.0, 0.0]
    }
}

/// The intercepting controller under a field that changes along the path:
/// the unit heading at `state` given the vehicle's last three measurements
/// of the disturbance, newest first (see [`crate::measurements`]).
///
/// It fits the field's change along the path, `d(p) = d̂ + g ((p − p̂) ·
/// t)`: `d̂` and `p̂` the newest measurement and its position, `t` the unit
/// direction to it from the one before, `g` the change of the disturbance
/// per metre between those two. It trusts the fit only where the step
/// before changed at the same rate, to within [`PATH_SLOPE_TOLERANCE`] of
/// the larger slope: a field is smooth over a step, a push that changes
/// every step (an adversary's, or noise) is not. With a fit it plans as
/// [`intercept_heading`] does on `d̂`, flies that plan (its heading, its
/// number of steps) under the fitted field with eq. (1), and replans once
/// under the uniform field that would bring it to the same point: the mean
/// of the fitted field over the plan, weighted as each step's disturbance
/// moves the vehicle. Without one (fewer than three measurements, two at
/// one place, slopes that disagree, or a flight that is not finite) it is
/// [`intercept_heading`] on the newest estimate (zero before any), bit for
/// bit. Where the field is uniform the fitted plan is the uniform one, up to
/// rounding; where it grows or turns along the way, the plan allows for it.
///
/// The fit, the test of the slopes, one replanning and no cap on the fitted
/// field were chosen on the validation suite (`configs/validation.toml`,
/// never the held-out one; `cargo run --release -p experiments --example
/// field_model -- configs/validation.toml`, which scores the alternatives,
/// and with `ATTACK=1` the same under random pushes instead of the field).
/// Mean steps behind the oracle over the suite: +0.58 for
/// [`intercept_heading`], +0.47 for the fit (39 of 40 fields within 2
/// steps, against 36), whether the slopes are tested or not; 3 or 6
/// replannings +0.47, a fit capped at the largest magnitude measured +0.53,
/// a field that turns rather than grows +0.53, one continued in time rather
/// than space +0.52. Under random pushes of 0.5 the untested fit lost 10.6
/// in mean discounted return to [`intercept_heading`] (-64.75 against
/// -54.19), the tested one nothing (-54.19 at a tolerance of 0.25, -54.21 at
/// 0.5; at 0.1 it gave up fields, +0.48).
///
/// ```
/// use dynamics::{Measurement, State, Vehicle, intercept_heading, intercept_heading_along_path};
/// let state = State { x: 5.0, y: 2.0, vx: -1.0, vy: 0.0 };
/// let newest = Measurement { position: [5.1, 2.0], disturbance: [0.0, 0.3] };
/// let vehicle = Vehicle::default();
/// let one = intercept_heading_along_path(&state, [Some(newest), None, None], &vehicle, 1.0, 200);
/// assert_eq!(one, intercept_heading(&state, [0.0, 0.3], &vehicle, 1.0, 200));
/// ```
pub fn intercept_heading_along_path(
    state: &State,
    measurements: [Option<Measurement>; 3],
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
) -> [f64; 2] {
    let estimate = measurements[0].map_or([0.0, 0.0], |m| m.disturbance);
    let first = plan(state, estimate, vehicle, goal_radius, horizon);
    let (Some(first), Some(field)) = (first, PathGradient::fit(measurements)) else {
        return aim(first, state);
    };
    let heading = aim(Some(first), state);
    let mut flown = *state;
    for _ in 0..first.step {
        flown = vehicle.step(&flown, heading, field.at(flown.x, flown.y));
    }
    // p_n = c_n + B_n (u + d̄ − d̂) solved for d̄, the uniform field that
    // brings the plan to where the fitted field does.
    let felt = [
        (flown.x - first.centre.0) / first.reach - heading[0] + estimate[0],
        (flown.y - first.centre.1) / first.reach - heading[1] + estimate[1],
    ];
    if !(felt[0].is_finite() && felt[1].is_finite()) {
        return heading;
    }
    aim(plan(state, felt, vehicle, goal_radius, horizon), state)
}

/// How far apart the slopes of the last two steps may be, relative to the
/// larger, for [`intercept_heading_along_path`] to trust its fit (chosen on
/// the validation suite, see there).
pub const PATH_SLOPE_TOLERANCE: f64 = 0.25;

/// A field fitted to the last measurements: the newest disturbance,
/// changing linearly along the line from the one before and constant across
/// it.
#[derive(Debug, Clone, Copy)]
struct PathGradient {
    /// The newest measurement.
    at: Measurement,
    /// The unit direction from the position before to the newest.
    along: [f64; 2],
    /// The change of the disturbance per metre along it.
    gradient: [f64; 2],
}

impl PathGradient {
    /// The fit to three measurements, newest first, or `None` where one is
    /// missing, two positions coincide (or are too far apart for their
    /// distance to be finite), or the slopes of the two steps disagree by
    /// more than [`PATH_SLOPE_TOLERANCE`] of the larger.
    fn fit([newest, middle, oldest]: [Option<Measurement>; 3]) -> Option<PathGradient> {
        let (newest, middle, oldest) = (newest?, middle?, oldest?);
        let (along, gradient) = slope(middle, newest)?;
        let (_, before) = slope(oldest, middle)?;
        let gap = (gradient[0] - before[0]).hypot(gradient[1] - before[1]);
        let size = gradient[0]
            .hypot(gradient[1])
            .max(before[0].hypot(before[1]));
        (gap <= PATH_SLOPE_TOLERANCE * size).then_some(PathGradient {
            at: newest,
            along,
            gradient,
        })
    }

    /// The fitted disturbance at `(x, y)`.
    #[inline]
    fn at(&self, x: f64, y: f64) -> [f64; 2] {
        let [px, py] = self.at.position;
        let along = (x - px) * self.along[0] + (y - py) * self.along[1];
        [
            self.at.disturbance[0] + self.gradient[0] * along,
            self.at.disturbance[1] + self.gradient[1] * along,
        ]
    }
}

/// The unit direction from `from` to `to` and the change of the
/// disturbance per metre along it; `None` where the positions coincide or
/// their distance is not finite.
fn slope(from: Measurement, to: Measurement) -> Option<([f64; 2], [f64; 2])> {
    let step = [
        to.position[0] - from.position[0],
        to.position[1] - from.position[1],
    ];
    let length = step[0].hypot(step[1]);
    (length > 0.0 && length.is_finite()).then(|| {
        (
            [step[0] / length, step[1] / length],
            [
                (to.disturbance[0] - from.disturbance[0]) / length,
                (to.disturbance[1] - from.disturbance[1]) / length,
            ],
        )
    })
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
    /// `B_n`: the radius of the disc a unit heading reaches by then.
    reach: f64,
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
                reach: b,
            });
        }
    }
    // No step arrives: the one whose disc comes nearest the goal.
    let mut best: Option<Plan> = None;
    for (step, centre, b) in discs(state, estimate, vehicle, horizon) {
        let gap = centre.0.hypot(centre.1) - b;
        if best.is_none_or(|best| gap < best.gap) {
            best = Some(Plan {
                step,
                centre,
                gap,
                reach: b,
            });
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
pub(crate) mod tests {
    use super::*;
    use crate::search::earliest_constant_heading;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A state with its position and velocity components uniform in
    /// `[-position, position]` and `[-speed, speed]`.
    pub(crate) fn random_state(rng: &mut ChaCha8Rng, position: f64, speed: f64) -> State {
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
                best = Some(Plan {
                    step,
                    centre,
                    gap,
                    reach: b,
                });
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

    #[test]
    fn along_a_path_that_measures_no_change_it_is_the_uniform_plan() {
        // Three measurements of the same disturbance at different places:
        // the fitted field is uniform, and the replanned heading the first
        // one (up to the rounding of flying the plan).
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..2000 {
            let state = random_state(&mut rng, 10.0, 2.0);
            let d = [rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9)];
            let at = |x: f64, y: f64| Measurement {
                position: [x, y],
                disturbance: d,
            };
            let (x, y) = (state.x - 0.1 * state.vx, state.y - 0.1 * state.vy);
            let (newest, middle, oldest) = (at(x, y), at(x - 0.2, y + 0.1), at(x - 0.3, y + 0.3));
            let uniform = intercept_heading(&state, d, &vehicle, 1.0, 202);
            let along = intercept_heading_along_path(
                &state,
                [Some(newest), Some(middle), Some(oldest)],
                &vehicle,
                1.0,
                202,
            );
            assert!(
                (uniform[0] - along[0]).abs() < 1e-9 && (uniform[1] - along[1]).abs() < 1e-9,
                "{state:?} {d:?}: {uniform:?} against {along:?}"
            );
            // Fewer measurements, or two at one place: the uniform plan
            // exactly.
            for measured in [
                [Some(newest), None, None],
                [Some(newest), Some(middle), None],
                [Some(newest), Some(newest), Some(oldest)],
                [Some(newest), Some(middle), Some(middle)],
            ] {
                let along = intercept_heading_along_path(&state, measured, &vehicle, 1.0, 202);
                assert_eq!(along, uniform);
            }
        }
    }

    #[test]
    fn slopes_that_disagree_leave_the_uniform_plan_and_a_steady_slope_changes_it() {
        // Along a straight path, the disturbance changing by 0.1 per metre
        // on the last step: after a step that changed it as much, the fit
        // steers elsewhere; after one that changed it the other way (a push
        // that changes every step), the controller keeps the uniform plan,
        // bit for bit.
        let vehicle = Vehicle::default();
        let state = State::from_array([4.0, 3.0, -1.0, 0.0]);
        let at = |x: f64, dy: f64| Measurement {
            position: [x, 3.0],
            disturbance: [0.0, dy],
        };
        let uniform = intercept_heading(&state, [0.0, 0.5], &vehicle, 1.0, 202);
        let steady = [Some(at(4.1, 0.5)), Some(at(4.2, 0.51)), Some(at(4.3, 0.52))];
        let along = intercept_heading_along_path(&state, steady, &vehicle, 1.0, 202);
        assert!(
            (along[0] - uniform[0]).hypot(along[1] - uniform[1]) > 1e-2,
            "{along:?} against {uniform:?}"
        );
        for oldest in [0.5, 0.55, 0.49] {
            let unsteady = [
                Some(at(4.1, 0.5)),
                Some(at(4.2, 0.51)),
                Some(at(4.3, oldest)),
            ];
            let along = intercept_heading_along_path(&state, unsteady, &vehicle, 1.0, 202);
            assert_eq!(along, uniform, "oldest {oldest}");
        }
    }

    /// Flies `controller` from `start` under `field`, handing it the last
    /// three disturbances the vehicle felt and where (exactly, as the
    /// estimate from eq. 1 gives them up to rounding); the step it arrives
    /// at, or 300.
    pub(crate) fn fly_measuring(
        start: State,
        field: &disturbances::Field,
        controller: impl Fn(&State, [Option<Measurement>; 3]) -> [f64; 2],
    ) -> u32 {
        let vehicle = Vehicle::default();
        let (mut state, mut measured) = (start, [None, None, None]);
        for step in 1..=300 {
            let heading = controller(&state, measured);
            let d = field.at(state.x, state.y);
            measured = [
                Some(Measurement {
                    position: [state.x, state.y],
                    disturbance: d,
                }),
                measured[0],
                measured[1],
            ];
            state = vehicle.step(&state, heading, d);
            if state.distance_to_goal() <= 1.0 {
                return step;
            }
        }
        300
    }

    #[test]
    fn across_a_current_it_arrives_sooner_for_fitting_the_path() {
        // A strong vertical current the vehicle must cross: the uniform plan
        // meets a current it did not expect, the fitted one foresees it.
        let vehicle = Vehicle::default();
        let field = disturbances::Field::CurrentV {
            c: 0.9,
            x0: 2.0,
            w: 3.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (mut uniform, mut along, mut sooner, mut later) = (0, 0, 0, 0);
        for _ in 0..200 {
            let start = random_state(&mut rng, 10.0, 2.0);
            let u = fly_measuring(start, &field, |s, m| {
                let d = m[0].map_or([0.0, 0.0], |m| m.disturbance);
                intercept_heading(s, d, &vehicle, 1.0, 202)
            });
            let a = fly_measuring(start, &field, |s, m| {
                intercept_heading_along_path(s, m, &vehicle, 1.0, 202)
            });
            (uniform, along) = (uniform + u, along + a);
            sooner += usize::from(a < u);
            later += usize::from(a > u);
        }
        assert!(
            along < uniform && sooner > 2 * later,
            "{along} steps against {uniform}; sooner from {sooner} starts, later from {later}"
        );
    }

    #[test]
    fn the_best_of_many_constant_headings_arrives_when_the_exact_plan_does() {
        // Under a uniform field the intercepting controller's plan is the
        // earliest arrival over every constant heading: flown headings never
        // beat it, and enough of them come within a step of it.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut compared = 0;
        for _ in 0..100 {
            let state = random_state(&mut rng, 10.0, 2.0);
            let d = [rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9)];
            if vehicle.step(&state, [1.0, 0.0], d).distance_to_goal() <= 1.0 {
                // Arrives on the first step whatever the heading (the plan
                // starts at the second, the first step's thrust moving the
                // vehicle only after it).
                continue;
            }
            let exact = plan(&state, d, &vehicle, 1.0, 202).expect("a plan");
            let (_, coarse) = earliest_constant_heading(&state, |_, _| d, &vehicle, 1.0, 32, 202);
            let (_, fine) = earliest_constant_heading(&state, |_, _| d, &vehicle, 1.0, 720, 202);
            if exact.gap > 1.0 {
                assert_eq!(fine, None, "{state:?} {d:?}");
                continue;
            }
            let (coarse, fine) = (coarse.unwrap_or(u32::MAX), fine.expect("arrives"));
            assert!(fine >= exact.step && coarse >= fine, "{state:?} {d:?}");
            assert!(
                fine <= exact.step + 1,
                "{state:?} {d:?}: {fine} against {}",
                exact.step
            );
            compared += 1;
        }
        assert!(compared > 50, "only {compared} starts arrive");
    }
}
