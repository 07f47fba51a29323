//! The set of positions reachable after a number of steps: exact for uniform
//! fields (the dynamics are then affine in the unit headings), an enclosing
//! disc for any other.

use dynamics::{EnvConfig, State};

use crate::fields::{FieldHull, is_uniform};

/// The positions reachable after some number of steps from a start, whatever
/// the headings (and ignoring an earlier arrival): every `centre + b + q` with
/// `b` in the box `spread` and `inner_radius ≤ |q| ≤ radius`.
///
/// The position after `N` steps is `drift + Σ_j c_j (u_j + d_j)`, with `drift`
/// where the vehicle would coast to, `u_j` the unit headings, `d_j` the field
/// felt at step `j` and `c_j ≥ 0` how much step `j`'s acceleration moves the
/// final position.
///
/// For a uniform field `d_j = d` is known: `centre = drift + d Σ c_j`, the
/// box is the point 0, and a sum of circles is the annulus between
/// `radius = Σ c_j` and `inner_radius = max(0, 2 max c_j − Σ c_j)`. The set
/// is exact (in real arithmetic).
///
/// For any other field, `Σ c_j d_j` lies in `Σ c_j` times the convex hull of
/// the field's values, which is bounded by a box plus a disc (the swirl's
/// values are a circle, a current's a segment): `centre` is the drift
/// without field, `spread` that box and `radius` includes the disc. The set
/// then contains every reachable position, and gives a lower bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachableSet {
    /// The centre of the annulus.
    pub centre: [f64; 2],
    /// The box `[[x_lo, x_hi], [y_lo, y_hi]]` of offsets of the centre that the
    /// field may add (the point 0 for a uniform field).
    pub spread: [[f64; 2]; 2],
    /// Its outer radius.
    pub radius: f64,
    /// Its inner radius (zero for a disc, and whenever `spread` is not a point).
    pub inner_radius: f64,
    /// Whether the set is exactly the reachable set, rather than a superset.
    pub exact: bool,
}

impl ReachableSet {
    /// The distance from the goal (the origin) to the nearest reachable
    /// position: the vehicle can be within `goal_radius` after these steps
    /// if (exact) or only if (bound) this is at most `goal_radius`.
    pub fn distance_to_goal(&self) -> f64 {
        // The point of the shifted box nearest to the origin.
        let nearest = |axis: usize| {
            let [lo, hi] = self.spread[axis];
            (-self.centre[axis]).clamp(lo, hi) + self.centre[axis]
        };
        let box_distance = nearest(0).hypot(nearest(1));
        // The inner radius is zero unless the box is a point (the centre).
        (box_distance - self.radius)
            .max(self.inner_radius - box_distance)
            .max(0.0)
    }
}

/// The positions reachable from `start` after exactly `steps` steps under
/// `config` (ignoring an earlier arrival): exact for a uniform field, an
/// enclosing disc for any other (see [`ReachableSet`]).
///
/// ```
/// use dynamics::{EnvConfig, State};
/// use oracle::reachable_set;
///
/// // From rest, two steps move the vehicle by Δ² = 0.01 m in the first
/// // step's heading: a circle of radius 0.01 around the start.
/// let set = reachable_set(&EnvConfig::default(), State { x: 3.0, y: 0.0, vx: 0.0, vy: 0.0 }, 2);
/// assert_eq!(set.centre, [3.0, 0.0]);
/// assert_eq!(set.spread, [[0.0; 2]; 2]);
/// assert!((set.radius - 0.01).abs() < 1e-15 && (set.inner_radius - 0.01).abs() < 1e-15);
/// assert!(set.exact);
/// ```
pub fn reachable_set(config: &EnvConfig, start: State, steps: u32) -> ReachableSet {
    Reach::new(config, &start, steps).sets[steps as usize]
}

/// The reachable sets after `0 ..= max_steps` steps (index = steps) and the
/// coefficients they are built from.
#[derive(Debug, Clone)]
pub(crate) struct Reach {
    /// `sets[n]`: the positions reachable after `n` steps.
    pub sets: Vec<ReachableSet>,
    /// `impulse[m]`: how far a unit heading held for one step moves the
    /// position `m` steps later (so `c_j = impulse[N − j]` for a plan of `N`
    /// steps). `impulse[0] = impulse[1] = 0`.
    pub impulse: Vec<f64>,
}

/// How much slack the lower bound allows for rounding (metres): it must never
/// claim a plan impossible that the floating-point simulator achieves.
pub(crate) const BOUND_SLACK: f64 = 1e-9;

impl Reach {
    /// The reachable sets from `start` under `config` for `0 ..= max_steps` steps.
    ///
    /// Each quantity is simulated with the vehicle's own step, so it inherits
    /// its semantics: the drift is the start stepped with no thrust, `Σ c_j`
    /// the position of a vehicle at rest at the origin under a constant unit
    /// heading along x, `c_j` that of a single unit push.
    pub fn new(config: &EnvConfig, start: &State, max_steps: u32) -> Reach {
        let vehicle = config.vehicle();
        let field = &config.disturbance;
        let exact = is_uniform(field);
        let hull = FieldHull::of(field);
        let mut drift = *start;
        let mut held = State::default();
        let mut pushed = State::default();
        let mut sets = Vec::with_capacity(max_steps as usize + 1);
        let mut impulse = Vec::with_capacity(max_steps as usize + 1);
        for n in 0..=max_steps {
            if n > 0 {
                let disturbance = if exact {
                    field.at(drift.x, drift.y)
                } else {
                    [0.0, 0.0]
                };
                drift = vehicle.step(&drift, [0.0, 0.0], disturbance);
                held = vehicle.step(&held, [1.0, 0.0], [0.0, 0.0]);
                let push = if n == 1 { [1.0, 0.0] } else { [0.0, 0.0] };
                pushed = vehicle.step(&pushed, push, [0.0, 0.0]);
            }
            impulse.push(pushed.x);
            // The largest coefficient is that of the first heading, c_0 = impulse[n].
            let sum = held.x;
            let largest = pushed.x;
            sets.push(if exact {
                ReachableSet {
                    centre: [drift.x, drift.y],
                    spread: [[0.0; 2]; 2],
                    radius: sum,
                    inner_radius: (2.0 * largest - sum).max(0.0),
                    exact,
                }
            } else {
                let [[x_lo, x_hi], [y_lo, y_hi]] = hull.boxed;
                ReachableSet {
                    centre: [drift.x, drift.y],
                    spread: [[sum * x_lo, sum * x_hi], [sum * y_lo, sum * y_hi]],
                    radius: sum * (1.0 + hull.disc),
                    inner_radius: 0.0,
                    exact,
                }
            });
        }
        Reach { sets, impulse }
    }

    /// The smallest number of steps `≥ 1` after which the goal may be
    /// reached (a lower bound on any plan's arrival step, with
    /// [`BOUND_SLACK`] for rounding), or `None` if not within `max_steps`.
    pub fn first_feasible(&self, goal_radius: f64) -> Option<u32> {
        (1..self.sets.len())
            .find(|&n| self.sets[n].distance_to_goal() <= goal_radius + BOUND_SLACK)
            .map(|n| n as u32)
    }

    /// For a uniform field, headings (radians) that bring the vehicle as close
    /// to the goal after `steps` steps as the reachable set allows: a constant
    /// heading from the centre to the origin when that lands within
    /// `goal_radius`, otherwise (the centre is deep inside the reachable disc)
    /// two fans of headings whose resultant cancels the drift.
    pub fn headings(&self, steps: u32, goal_radius: f64) -> Vec<f64> {
        let n = steps as usize;
        let set = &self.sets[n];
        let [cx, cy] = set.centre;
        let centre_distance = cx.hypot(cy);
        let towards_goal = (-cy).atan2(-cx);
        if (centre_distance - set.radius).abs() <= goal_radius || n < 2 {
            return vec![towards_goal; n];
        }
        // c_j = impulse[n − j] for j = 0 .. n − 2 (the last heading does not
        // move the position), largest first: split them greedily into two
        // groups of sums A and B, tilted by ±φ about the resultant.
        let mut group = vec![false; n];
        let (mut a, mut b) = (0.0, 0.0);
        for (j, in_a) in group.iter_mut().enumerate().take(n - 1) {
            let c = self.impulse[n - j];
            if a <= b {
                a += c;
                *in_a = true;
            } else {
                b += c;
            }
        }
        // |A e^{iφ} + B e^{−iφ}|² = A² + B² + 2AB cos 2φ: choose φ for a
        // resultant of length |centre| (or as near as the split allows).
        let target = centre_distance.clamp((a - b).abs(), a + b);
        let cos_two_phi = if a * b > 0.0 {
            ((target * target - a * a - b * b) / (2.0 * a * b)).clamp(-1.0, 1.0)
        } else {
            1.0
        };
        let phi = 0.5 * cos_two_phi.acos();
        // The resultant points at atan2((A − B) sin φ, (A + B) cos φ) from the
        // groups' bisector: turn the bisector so that it points at the goal.
        let bisector = towards_goal - ((a - b) * phi.sin()).atan2((a + b) * phi.cos());
        group
            .iter()
            .map(|&in_a| if in_a { bisector + phi } else { bisector - phi })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use disturbances::Field;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::rollout::rollout_into;

    #[test]
    fn coefficients_are_the_closed_form() {
        // c_j = Δ² (1 − a^(N−1−j)) / (1 − a) with a = 1 − Δ k_f, so impulse[m]
        // = Δ² (1 − a^(m−1)) / (1 − a), and Σ c_j for N steps is
        // Δ² Σ_{m=1}^{N−1} (1 − a^m) / (1 − a).
        let config = EnvConfig::default();
        let reach = Reach::new(&config, &State::default(), 101);
        let (dt, a) = (config.dt, 1.0 - config.dt * config.friction);
        for m in 1..=101 {
            let want = dt * dt * (1.0 - a.powi(m as i32 - 1)) / (1.0 - a);
            assert!((reach.impulse[m] - want).abs() < 1e-12, "impulse[{m}]");
            let sum: f64 = (1..m)
                .map(|k| dt * dt * (1.0 - a.powi(k as i32)) / (1.0 - a))
                .sum();
            assert!((reach.sets[m].radius - sum).abs() < 1e-12, "radius[{m}]");
        }
    }

    #[test]
    fn random_headings_land_inside_the_annulus_and_the_bound() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for field in [
            Field::Zero,
            Field::named("constant").unwrap(),
            Field::named("swirl").unwrap(),
            Field::named("current_v").unwrap(),
        ] {
            let config = EnvConfig::with_disturbance(field);
            for _ in 0..20 {
                let start = config.sample_start(&mut rng);
                let reach = Reach::new(&config, &start, 60);
                let angles: Vec<f64> = (0..60).map(|_| rng.random_range(-3.2..3.2)).collect();
                let mut states = Vec::new();
                rollout_into(
                    &config.vehicle(),
                    &config.disturbance,
                    &start,
                    &angles,
                    &mut states,
                );
                for (n, state) in states.iter().enumerate() {
                    let set = &reach.sets[n];
                    // Distance from the position to the shifted box.
                    let gap = |axis: usize, p: f64| {
                        let [lo, hi] = set.spread[axis];
                        let q = p - set.centre[axis];
                        (lo - q).max(q - hi).max(0.0)
                    };
                    let offset = gap(0, state.x).hypot(gap(1, state.y));
                    assert!(
                        offset <= set.radius + 1e-9,
                        "{:?} step {n}: {offset} from the box, set {set:?}",
                        config.disturbance
                    );
                    if set.exact {
                        let offset = (state.x - set.centre[0]).hypot(state.y - set.centre[1]);
                        assert!(offset >= set.inner_radius - 1e-9, "step {n}: {offset}");
                    }
                }
            }
        }
    }

    #[test]
    fn fans_cancel_a_drift_deep_inside_the_disc() {
        // At rest 0.5 m from the goal, 40 steps reach 6 m: the constant heading
        // overshoots, the fans land on the goal.
        let config = EnvConfig::default();
        let start = State::from_array([0.0, -0.5, 0.0, 0.0]);
        let reach = Reach::new(&config, &start, 40);
        let angles = reach.headings(40, 1e-3);
        let mut states = Vec::new();
        rollout_into(
            &config.vehicle(),
            &config.disturbance,
            &start,
            &angles,
            &mut states,
        );
        assert!(states[40].distance_to_goal() < 1e-9, "{:?}", states[40]);
    }
}
