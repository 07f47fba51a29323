//! The vehicle model of eq. (1): state, headings and one Euler step.

use serde::{Deserialize, Serialize};

/// The largest thrust component of the vehicle, and the length of its thrust
/// vector: the vehicle accelerates with unit magnitude in the direction it picks.
pub const THRUST_LIMIT: f64 = 1.0;

/// The largest component of nature's action, and the length of the
/// disturbance it applies (the paper's `0.5 · (cos β, sin β)`): nature obfuscates
/// the vehicle but cannot overpower it.
pub const NATURE_LIMIT: f64 = 0.5;

/// The state `s_n = (x, y, v_x, v_y)` of the vehicle: position in metres and
/// velocity in metres per second, in the frame whose origin is the goal.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct State {
    /// Horizontal position.
    pub x: f64,
    /// Vertical position.
    pub y: f64,
    /// Horizontal velocity.
    pub vx: f64,
    /// Vertical velocity.
    pub vy: f64,
}

impl State {
    /// A state from `[x, y, v_x, v_y]`.
    pub fn from_array([x, y, vx, vy]: [f64; 4]) -> State {
        State { x, y, vx, vy }
    }

    /// The state as `[x, y, v_x, v_y]`, the layout of an observation.
    pub fn to_array(self) -> [f64; 4] {
        [self.x, self.y, self.vx, self.vy]
    }

    /// The distance from the vehicle to the goal at the origin.
    #[inline]
    pub fn distance_to_goal(&self) -> f64 {
        // sqrt(x² + y²) rather than hypot, as the authors' code computes it, so
        // that arrivals at the edge of the goal disc agree with theirs.
        (self.x * self.x + self.y * self.y).sqrt()
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// 2^600: brings any non-zero subnormal or tiny component into the normal range
/// with room to square it.
const TINY_RESCALE: f64 = 4.149515568880993e180;

/// Maps a raw 2-D action to a thrust (or disturbance) vector of length `limit`:
/// each component is clipped to `[-limit, limit]`, then the vector is scaled to
/// length `limit`, so that only its direction matters.
///
/// With `limit` = [`THRUST_LIMIT`] this is the vehicle's `(cos θ, sin θ)`; with
/// [`NATURE_LIMIT`] it is nature's disturbance. The zero vector, which has no
/// direction, gives heading θ = 0, that is `[limit, 0]`, rather than NaN.
///
/// A non-finite component gives a non-finite result; the environments refuse
/// such actions before they get here.
///
/// ```
/// use dynamics::unit_heading;
/// assert_eq!(unit_heading([3.0, 0.0], 1.0), [1.0, 0.0]);
/// assert_eq!(unit_heading([0.0, 0.0], 0.5), [0.5, 0.0]);
/// // Clipping comes first: (5, 0.5) is clipped to (1, 0.5) before scaling.
/// let [x, y] = unit_heading([5.0, 0.5], 1.0);
/// assert!((x - 2.0 / 5f64.sqrt()).abs() < 1e-15 && (y - 1.0 / 5f64.sqrt()).abs() < 1e-15);
/// ```
#[inline]
pub fn unit_heading(action: [f64; 2], limit: f64) -> [f64; 2] {
    let mut ax = action[0].clamp(-limit, limit);
    let mut ay = action[1].clamp(-limit, limit);
    let mut norm_squared = ax * ax + ay * ay;
    if norm_squared < f64::MIN_POSITIVE {
        if ax == 0.0 && ay == 0.0 {
            return [limit, 0.0];
        }
        // Tiny actions still have a direction, but their squares underflow:
        // scale by a power of two (exact) first.
        ax *= TINY_RESCALE;
        ay *= TINY_RESCALE;
        norm_squared = ax * ax + ay * ay;
    }
    let norm = norm_squared.sqrt();
    // `limit * a / |a|`, in the authors' order of operations.
    [limit * ax / norm, limit * ay / norm]
}

/// The push of a player that heads `angle` radians (counter-clockwise) from
/// the direction straight away from the goal, with length `budget`:
/// `budget · R(angle) · (x, y) / |(x, y)|`, along +x at the goal itself.
///
/// An angle measured from the goal direction favours no direction of the
/// sea (unlike clipping a vector per component, which favours the
/// diagonals), and angle 0 is the analytic attacker: straight away from the
/// goal.
pub fn angle_push(angle: f64, budget: f64, x: f64, y: f64) -> [f64; 2] {
    let r = x.hypot(y);
    let (ux, uy) = if r > 0.0 { (x / r, y / r) } else { (1.0, 0.0) };
    let (sin, cos) = angle.sin_cos();
    [
        budget * (cos * ux - sin * uy),
        budget * (sin * ux + cos * uy),
    ]
}

/// [`unit_heading`] of every row of `actions` (row-major `n × 2`) into
/// `(thrust_x[i], thrust_y[i])`, bit for bit, in a loop the compiler can
/// vectorise: every row takes the common path, and the rare rows whose
/// squared norm is tiny (which that path turns into NaN) are redone one by one.
///
/// # Panics
/// If `actions` does not hold twice as many values as each output.
#[inline(always)]
pub(crate) fn unit_headings<A: Copy + Into<f64>>(
    actions: &[A],
    limit: f64,
    thrust_x: &mut [f64],
    thrust_y: &mut [f64],
) {
    let n = thrust_x.len();
    let (actions, thrust_y) = (&actions[..2 * n], &mut thrust_y[..n]);
    let mut any_tiny = false;
    for i in 0..n {
        let ax = actions[2 * i].into().clamp(-limit, limit);
        let ay = actions[2 * i + 1].into().clamp(-limit, limit);
        let norm_squared = ax * ax + ay * ay;
        any_tiny |= norm_squared < f64::MIN_POSITIVE;
        let norm = norm_squared.sqrt();
        thrust_x[i] = limit * ax / norm;
        thrust_y[i] = limit * ay / norm;
    }
    if any_tiny {
        for i in 0..n {
            let action = [actions[2 * i].into(), actions[2 * i + 1].into()];
            let [ax, ay] = action.map(|a| a.clamp(-limit, limit));
            if ax * ax + ay * ay < f64::MIN_POSITIVE {
                [thrust_x[i], thrust_y[i]] = unit_heading(action, limit);
            }
        }
    }
}

/// The vehicle model of eq. (1): explicit Euler with time step `dt` (Δ) and
/// linear friction `friction` (k_f).
///
/// ```text
/// x'   = x   + Δ · v_x
/// y'   = y   + Δ · v_y
/// v_x' = v_x + Δ · (cos θ + d_x(x, y) − k_f · v_x)
/// v_y' = v_y + Δ · (sin θ + d_y(x, y) − k_f · v_y)
/// ```
///
/// The position moves with the old velocity. The step is computed in the
/// authors' order of floating-point operations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// The time step Δ in seconds (paper: 0.1).
    pub dt: f64,
    /// The friction coefficient k_f in 1/s (paper: 0.5).
    pub friction: f64,
}

impl Default for Vehicle {
    fn default() -> Vehicle {
        Vehicle {
            dt: 0.1,
            friction: 0.5,
        }
    }
}

impl Vehicle {
    /// One step of eq. (1) from `state` under the thrust vector `thrust` (already
    /// a heading, see [`unit_heading`]) and the disturbance `disturbance`
    /// `(d_x, d_y)` felt at the current position.
    #[inline]
    pub fn step(&self, state: &State, thrust: [f64; 2], disturbance: [f64; 2]) -> State {
        let Vehicle { dt, friction } = *self;
        State {
            x: state.x + state.vx * dt,
            y: state.y + state.vy * dt,
            vx: (thrust[0] + disturbance[0] - friction * state.vx) * dt + state.vx,
            vy: (thrust[1] + disturbance[1] - friction * state.vy) * dt + state.vy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_pushes_are_measured_from_away_from_the_goal() {
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15;
        // From (3, 4): away from the goal is (0.6, 0.8).
        assert!(close(angle_push(0.0, 0.5, 3.0, 4.0), [0.3, 0.4]));
        // A quarter turn counter-clockwise: (−0.8, 0.6).
        let quarter = angle_push(std::f64::consts::FRAC_PI_2, 1.0, 3.0, 4.0);
        assert!(close(quarter, [-0.8, 0.6]), "{quarter:?}");
        // Half a turn pushes towards the goal.
        assert!(close(
            angle_push(std::f64::consts::PI, 0.5, 3.0, 4.0),
            [-0.3, -0.4]
        ));
        // At the goal: along +x. The length is always the budget.
        assert_eq!(angle_push(0.0, 0.5, 0.0, 0.0), [0.5, 0.0]);
        for angle in [-7.0, -1.0, 0.3, 2.0, 100.0] {
            let [dx, dy] = angle_push(angle, 0.5, -2.0, 9.0);
            assert!((dx.hypot(dy) - 0.5).abs() < 1e-15);
        }
    }

    #[test]
    fn one_step_by_hand() {
        // From (1, 2, 3, -4) with thrust (0, 1) and disturbance (0.5, 0):
        // x' = 1 + 0.1·3 = 1.3, y' = 2 + 0.1·(−4) = 1.6,
        // vx' = 3 + 0.1·(0 + 0.5 − 0.5·3) = 2.9, vy' = −4 + 0.1·(1 + 0 + 2) = −3.7.
        let next = Vehicle::default().step(
            &State::from_array([1.0, 2.0, 3.0, -4.0]),
            [0.0, 1.0],
            [0.5, 0.0],
        );
        let expected = [1.3, 1.6, 2.9, -3.7];
        for (got, want) in next.to_array().iter().zip(expected) {
            assert!((got - want).abs() < 1e-15, "{next:?}");
        }
    }

    #[test]
    fn friction_alone_decays_velocity_geometrically() {
        // With no thrust or disturbance, v' = v (1 − Δ k_f) = 0.95 v.
        let vehicle = Vehicle::default();
        let next = vehicle.step(
            &State::from_array([0.0, 0.0, 2.0, -1.0]),
            [0.0; 2],
            [0.0; 2],
        );
        assert!((next.vx - 1.9).abs() < 1e-15 && (next.vy + 0.95).abs() < 1e-15);
    }

    #[test]
    fn heading_has_the_limit_as_length() {
        for action in [
            [0.3, -0.4],
            [-7.0, 2.0],
            [1e-200, -3e-200],
            [0.0, -1e-310],
            [-1.0, -1.0],
        ] {
            for limit in [THRUST_LIMIT, NATURE_LIMIT] {
                let [hx, hy] = unit_heading(action, limit);
                let length = hx.hypot(hy);
                assert!(
                    (length - limit).abs() < 1e-15,
                    "{action:?} -> |h| = {length}"
                );
                // Direction is kept (after clipping).
                assert!(hx * action[0] >= 0.0 && hy * action[1] >= 0.0, "{action:?}");
            }
        }
    }

    #[test]
    fn zero_action_heads_along_positive_x() {
        assert_eq!(unit_heading([0.0, 0.0], THRUST_LIMIT), [1.0, 0.0]);
        assert_eq!(unit_heading([-0.0, 0.0], NATURE_LIMIT), [0.5, 0.0]);
    }

    #[test]
    fn nature_clips_to_its_own_limit() {
        // (2, 0.25) clips to (0.5, 0.25): direction atan(1/2), length 0.5.
        let [hx, hy] = unit_heading([2.0, 0.25], NATURE_LIMIT);
        assert!((hy / hx - 0.5).abs() < 1e-15);
    }
}
