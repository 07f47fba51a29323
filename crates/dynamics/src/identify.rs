//! Identifying a swirl from the measured path, and the controller that plans
//! under the swirl it identifies.
//!
//! A swirl's disturbance (eq. 3) is perpendicular to the line from its
//! centre, `d = b (e_y, −e_x) / r` with `e = p − c`, so the centre lies on
//! the normal to a measured disturbance through the place it was felt, and
//! the normals of two measurements cross at it; `b` follows from either.
//! [`swirl_through`] fits that swirl, [`identified_swirl`] keeps it only
//! where it reproduces all three of the last measurements, and
//! [`intercept_heading_identified`] flies the earliest constant heading
//! under it that a refined search finds
//! ([`crate::earliest_refined_heading_under`]), or is the intercepting controller
//! along the path ([`crate::intercept_heading_along_path`]) where no swirl
//! fits. It knows one family: currents and constant fields never fit a
//! swirl (the test of all three measurements) and are flown as the path
//! controller flies them; a sum is flown as a swirl where three
//! measurements happen to agree with one to within the tolerance (far from
//! its other term, or by chance: a swirl and a constant field can fit a
//! small swirl next to the path).
//!
//! As an environment's prior the plan under a swirl may be followed for
//! several steps before the next is made (`replan_every` in an
//! [`crate::EnvConfig`], [`HeldPlan`]).

use disturbances::Field;
use serde::{Deserialize, Serialize};

use crate::intercept::intercept_heading_along_path;
use crate::memory::Measurement;
use crate::search::{
    Flown, SwirlCase, earliest_refined_headings_under_swirls, refined_plan_under, steered_heading,
    turning_kept,
};
use crate::vehicle::{State, Vehicle};

/// How near each of the last three measurements a fitted swirl must come,
/// relative to the measurement's magnitude, for [`identified_swirl`] to keep
/// it (chosen on the validation suite with the `swirl_identification`
/// example; 5 % scored the same).
pub const SWIRL_FIT_TOLERANCE: f64 = 0.02;

/// How many evenly spaced constant headings, from the one at the goal,
/// [`intercept_heading_identified`] flies under an identified swirl before
/// refining the best ([`crate::earliest_refined_heading_under`]).
pub const IDENTIFIED_HEADINGS: usize = 8;

/// How many times [`intercept_heading_identified`] halves the spacing
/// around the best heading: 3, for 14 flights at the resolution of 64
/// evenly spaced headings. Under the true field, on the validation suite
/// (`K=8 REFINE=3 cargo run --release -p experiments --example known_field
/// -- configs/validation.toml`), this search comes +0.28 steps behind the
/// oracle, 32 evenly spaced headings +0.35.
pub const IDENTIFIED_REFINEMENTS: u32 = 3;

/// The swirl whose disturbance is `a.disturbance` at `a.position` and
/// `b.disturbance` at `b.position`, if the normals of the two cross (they
/// are not parallel) away from `a`'s position.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{Measurement, swirl_through};
/// let swirl = Field::Swirl { b: 0.8, x0: -2.0, y0: 3.0 };
/// let at = |x: f64, y: f64| Measurement { position: [x, y], disturbance: swirl.at(x, y) };
/// let Some(Field::Swirl { b, x0, y0 }) = swirl_through(at(1.0, 1.0), at(1.2, 0.7)) else { panic!() };
/// assert!((b - 0.8).abs() < 1e-12 && (x0 + 2.0).abs() < 1e-12 && (y0 - 3.0).abs() < 1e-12);
/// ```
pub fn swirl_through(a: Measurement, b: Measurement) -> Option<Field> {
    let ([pax, pay], [dax, day]) = (a.position, a.disturbance);
    let ([pbx, pby], [dbx, dby]) = (b.position, b.disturbance);
    // p_a + s (−d_ay, d_ax) = p_b + t (−d_by, d_bx), solved for s.
    let det = dax * dby - day * dbx;
    let scale = dax.hypot(day) * dbx.hypot(dby);
    if !(det.abs() > 1e-9 * scale && scale > 0.0) {
        return None;
    }
    let (rx, ry) = (pbx - pax, pby - pay);
    let s = (rx * dbx + ry * dby) / det;
    let (cx, cy) = (pax - s * day, pay + s * dax);
    let (ex, ey) = (pax - cx, pay - cy);
    let r = ex.hypot(ey);
    let strength = (dax * ey - day * ex) / r;
    (r > 0.0 && strength.is_finite() && cx.is_finite() && cy.is_finite()).then_some(Field::Swirl {
        b: strength,
        x0: cx,
        y0: cy,
    })
}

/// The swirl through the newest and the oldest of the last three
/// measurements (newest first), if it reproduces all three to within
/// [`SWIRL_FIT_TOLERANCE`] of their magnitudes; `None` where one is
/// missing or no swirl fits.
pub fn identified_swirl(measurements: [Option<Measurement>; 3]) -> Option<Field> {
    let [Some(newest), Some(middle), Some(oldest)] = measurements else {
        return None;
    };
    let swirl = swirl_through(newest, oldest)?;
    reproduces(&swirl, [newest, middle, oldest]).then_some(swirl)
}

/// Whether `field` reproduces each of `measurements` to within
/// [`SWIRL_FIT_TOLERANCE`] of its magnitude.
fn reproduces(field: &Field, measurements: [Measurement; 3]) -> bool {
    measurements.iter().all(|m| {
        let [fx, fy] = field.at(m.position[0], m.position[1]);
        let [dx, dy] = m.disturbance;
        (fx - dx).hypot(fy - dy) <= SWIRL_FIT_TOLERANCE * dx.hypot(dy).max(1e-3)
    })
}

/// The intercepting controller that identifies swirls: the unit heading at
/// `state` given the last three measurements, newest first. Where a swirl
/// fits them ([`identified_swirl`]), the earliest-arriving constant heading
/// under it that [`crate::earliest_refined_heading_under`] finds
/// ([`IDENTIFIED_HEADINGS`] headings refined [`IDENTIFIED_REFINEMENTS`]
/// times, flown for at most `horizon` steps); elsewhere
/// [`intercept_heading_along_path`], bit for bit. Where it plans under a
/// swirl it makes up to 14 flights of up to `horizon` steps each, every
/// call (`cargo bench -p dynamics --bench plan` times them; `cargo bench
/// -p rarl --bench variants` has the prior's worst case, a swirl every
/// step).
pub fn intercept_heading_identified(
    state: &State,
    measurements: [Option<Measurement>; 3],
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
) -> [f64; 2] {
    identified_plan(
        state,
        measurements,
        vehicle,
        goal_radius,
        horizon,
        false,
        None,
    )
}

/// [`intercept_heading_identified`] with plans that turn as well: under an
/// identified swirl, the earliest of the refined constant heading and the
/// refined steering at a constant angle to the goal's bearing
/// ([`crate::earliest_refined_turning_under`], up to 28 flights);
/// elsewhere [`intercept_heading_along_path`], bit for bit. Nearer the
/// oracle under swirls than [`intercept_heading_identified`], at twice
/// its flights there.
pub fn intercept_heading_identified_turning(
    state: &State,
    measurements: [Option<Measurement>; 3],
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
) -> [f64; 2] {
    identified_plan(
        state,
        measurements,
        vehicle,
        goal_radius,
        horizon,
        true,
        None,
    )
}

/// [`intercept_heading_identified`] (or with `turning`
/// [`intercept_heading_identified_turning`]) of many states at once, each
/// with its last three measurements (newest first), into `headings` in
/// order: the same headings bit for bit, the plans of the states that
/// identify a swirl made together, which fills the vector lanes that one
/// plan's refinements leave idle.
///
/// # Panics
/// If `headings` holds fewer entries than `inputs` yields.
pub fn intercept_headings_identified(
    inputs: impl Iterator<Item = (State, [Option<Measurement>; 3])>,
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
    turning: bool,
    headings: &mut [[f64; 2]],
) {
    planned_headings_identified(
        inputs,
        vehicle,
        goal_radius,
        horizon,
        headings,
        turning,
        None,
    );
}

/// The heading of [`intercept_heading_identified`], or with `turning` of
/// [`intercept_heading_identified_turning`]; with `held`, a plan and how
/// it is followed, the plan made under a swirl followed for that many
/// steps while swirls keep fitting ([`HeldPlan`]).
pub(crate) fn identified_plan(
    state: &State,
    measurements: [Option<Measurement>; 3],
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
    turning: bool,
    held: Option<(&mut HeldPlan, Replan)>,
) -> [f64; 2] {
    let Some(swirl) = identified_swirl(measurements) else {
        if let Some((held, _)) = held {
            *held = HeldPlan::default();
        }
        return intercept_heading_along_path(state, measurements, vehicle, goal_radius, horizon);
    };
    let mut held = held;
    let followed = held.as_mut().and_then(|(held, replan)| {
        let on_misfit = replan.on_misfit;
        held.follow(state, measurements, on_misfit)
    });
    if let Some(heading) = followed {
        return heading;
    }
    let refined = (IDENTIFIED_HEADINGS, IDENTIFIED_REFINEMENTS);
    let plan = refined_plan_under(
        state,
        &swirl,
        vehicle,
        goal_radius,
        refined,
        horizon,
        turning,
    );
    if let Some((held, replan)) = held {
        *held = HeldPlan::new(plan, &swirl, replan.every);
    }
    plan.0.heading
}

/// A plan made under an identified swirl and followed for several steps
/// (`replan_every` in an [`crate::EnvConfig`]): its constant heading kept,
/// or its steering at an angle to the goal's bearing held, the heading
/// worked out afresh every step as its flight did. The plan is made again
/// when it has been followed for its steps, and dropped at any step that
/// no swirl fits (and at an episode's start). Under the true swirl the
/// plan is the path its search flew, so following it longer changes
/// little: on the validation suite the turning controller scores the same
/// (0.42 steps behind the oracle) replanning every step or every 16
/// (`TURN=1 HOLD=16 cargo run --release -p experiments --example
/// swirl_identification -- configs/validation.toml`), at a twelfth of the
/// plans.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct HeldPlan {
    /// Steps it is still followed for (0: none, a plan is made at the next
    /// step a swirl fits).
    left: u32,
    /// Whether it steers (else it keeps a constant heading).
    steer: bool,
    /// The constant heading, or steering's rotation `(cos φ, sin φ)` from
    /// the goal's bearing.
    vector: [f64; 2],
    /// The swirl `(b, x0, y0)` it was made under.
    #[serde(default)]
    swirl: [f64; 3],
}

/// How the plans under identified swirls are followed: for `every` steps
/// ([`crate::EnvConfig::replan_every`]), and with `on_misfit` only while
/// the plan's swirl still reproduces the last three measurements
/// ([`crate::EnvConfig::replan_on_misfit`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Replan {
    /// Steps a plan is followed for.
    pub(crate) every: u32,
    /// Whether a plan whose swirl no longer fits is made again at once.
    pub(crate) on_misfit: bool,
}

impl HeldPlan {
    /// Whether it could have been made under `replan_every = every`: fewer
    /// steps left than that, a finite unit vector, or none held (for a plan
    /// read from a file).
    pub(crate) fn fits(&self, every: u32) -> bool {
        let [x, y] = self.vector;
        let length = x.hypot(y);
        let finite = self.swirl.iter().all(|v| v.is_finite());
        self.is_default() || (self.left < every && (length - 1.0).abs() < 1e-9 && finite)
    }

    /// Whether this is the default, no plan held (which a checkpoint
    /// leaves out).
    pub(crate) fn is_default(&self) -> bool {
        *self == HeldPlan::default()
    }

    /// `plan` (a search's best and whether it steers), just made under
    /// `swirl` and followed for `every` steps, this one the first.
    fn new((plan, steer): (Flown, bool), swirl: &Field, every: u32) -> HeldPlan {
        let swirl = match *swirl {
            Field::Swirl { b, x0, y0 } => [b, x0, y0],
            _ => [0.0; 3],
        };
        HeldPlan {
            left: every.saturating_sub(1),
            steer,
            vector: if steer { plan.rotation() } else { plan.heading },
            swirl,
        }
    }

    /// The plan's heading at `state`, one of its steps followed; `None`
    /// where none is left, or (`on_misfit`) where its swirl no longer
    /// reproduces the last three measurements `measured` (the plan is then
    /// done with).
    fn follow(
        &mut self,
        state: &State,
        measured: [Option<Measurement>; 3],
        on_misfit: bool,
    ) -> Option<[f64; 2]> {
        if self.left == 0 {
            return None;
        }
        if on_misfit {
            let [b, x0, y0] = self.swirl;
            let fits = match measured {
                [Some(newest), Some(middle), Some(oldest)] => {
                    reproduces(&Field::Swirl { b, x0, y0 }, [newest, middle, oldest])
                }
                _ => false,
            };
            if !fits {
                self.left = 0;
                return None;
            }
        }
        self.left -= 1;
        Some(if self.steer {
            steered_heading(state, self.vector)
        } else {
            self.vector
        })
    }
}

/// Each state's [`HeldPlan`] and how a plan is followed, for
/// [`planned_headings_identified`].
pub(crate) struct Holding<'a> {
    /// How a plan is followed.
    pub(crate) replan: Replan,
    /// One per state, in order.
    pub(crate) plans: &'a mut [HeldPlan],
}

/// [`intercept_heading_identified`] of many states at once (each with its
/// last three measurements, newest first), into `headings`: the same
/// headings bit for bit, the plans of the states that identify a swirl
/// made together ([`crate::search::earliest_refined_headings_under_swirls`]),
/// which fills the vector lanes that one plan's refinements leave idle.
/// With `turning`, those of [`intercept_heading_identified_turning`]: the
/// constant searches made together, then the steering searches together.
/// With `held`, each state's plan is followed as [`identified_plan`]
/// follows it, and only the states that need a new one plan.
pub(crate) fn planned_headings_identified(
    inputs: impl Iterator<Item = (State, [Option<Measurement>; 3])>,
    vehicle: &Vehicle,
    goal_radius: f64,
    horizon: u32,
    headings: &mut [[f64; 2]],
    turning: bool,
    mut held: Option<Holding<'_>>,
) {
    let mut cases: Vec<SwirlCase> = Vec::new();
    let mut planned = Vec::new();
    for (i, (state, measured)) in inputs.enumerate() {
        match identified_swirl(measured) {
            Some(Field::Swirl { b, x0, y0 }) => {
                let on_misfit = held.as_ref().is_some_and(|h| h.replan.on_misfit);
                let followed = held
                    .as_mut()
                    .and_then(|h| h.plans[i].follow(&state, measured, on_misfit));
                if let Some(heading) = followed {
                    headings[i] = heading;
                    continue;
                }
                cases.push((state, [b, x0, y0]));
                planned.push(i);
            }
            _ => {
                if let Some(held) = held.as_mut() {
                    held.plans[i] = HeldPlan::default();
                }
                headings[i] =
                    intercept_heading_along_path(&state, measured, vehicle, goal_radius, horizon);
            }
        }
    }
    if cases.is_empty() {
        return;
    }
    let search = |bearing| {
        let mut plans = Vec::with_capacity(cases.len());
        let refined = (IDENTIFIED_HEADINGS, IDENTIFIED_REFINEMENTS);
        earliest_refined_headings_under_swirls(
            &cases,
            vehicle,
            goal_radius,
            refined,
            horizon,
            bearing,
            &mut plans,
        );
        plans
    };
    let mut plans: Vec<(Flown, bool)> = search(false).into_iter().map(|p| (p, false)).collect();
    if turning {
        for (plan, turn) in plans.iter_mut().zip(search(true)) {
            *plan = turning_kept(plan.0, turn);
        }
    }
    for (k, (&i, plan)) in planned.iter().zip(plans).enumerate() {
        headings[i] = plan.0.heading;
        if let Some(held) = held.as_mut() {
            let [b, x0, y0] = cases[k].1;
            held.plans[i] = HeldPlan::new(plan, &Field::Swirl { b, x0, y0 }, held.replan.every);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A controller on the last three measurements.
    type Controller<'a> = dyn Fn(&State, [Option<Measurement>; 3]) -> [f64; 2] + 'a;

    fn measured(field: &Field, x: f64, y: f64) -> Measurement {
        Measurement {
            position: [x, y],
            disturbance: field.at(x, y),
        }
    }

    #[test]
    fn a_held_plan_is_followed_for_its_steps_and_ends_where_its_swirl_stops_fitting() {
        // A plan held for 4 steps: three more steps of it, then none; with
        // `on_misfit`, none as soon as the measurements come from another
        // swirl, and the plan is done with; without, it goes on.
        let (vehicle, state) = (Vehicle::default(), State::from_array([6.0, -3.0, 0.5, 0.2]));
        let swirl = Field::Swirl {
            b: 0.8,
            x0: 2.0,
            y0: 1.0,
        };
        let other = Field::Swirl {
            b: -0.6,
            x0: -3.0,
            y0: 4.0,
        };
        let along = |field: &Field| {
            let at = |k: f64| Some(measured(field, 6.0 + 0.05 * k, -3.0 + 0.02 * k));
            [at(0.0), at(1.0), at(2.0)]
        };
        let plan = refined_plan_under(&state, &swirl, &vehicle, 1.0, (8, 3), 202, true);
        for on_misfit in [false, true] {
            let mut held = HeldPlan::new(plan, &swirl, 4);
            for _ in 0..3 {
                let heading = held.follow(&state, along(&swirl), on_misfit);
                assert_eq!(heading, Some(plan.0.heading), "{on_misfit}");
            }
            assert_eq!(held.follow(&state, along(&swirl), on_misfit), None);
            let mut held = HeldPlan::new(plan, &swirl, 4);
            let heading = held.follow(&state, along(&other), on_misfit);
            assert_eq!(heading.is_some(), !on_misfit);
            assert_eq!(held.left, if on_misfit { 0 } else { 2 });
            assert!(held.fits(4) && !held.fits(2) || held.left == 0);
        }
        // Steering is held as its rotation, the heading worked out afresh:
        // the first of some starts near a strong swirl whose plan turns.
        let strong = Field::Swirl {
            b: 1.0,
            x0: -5.0,
            y0: 4.6,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let plan = (0..200)
            .map(|_| {
                let start = State::from_array([
                    rng.random_range(-9.0..-3.0),
                    rng.random_range(1.0..8.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ]);
                refined_plan_under(&start, &strong, &vehicle, 1.0, (8, 3), 202, true)
            })
            .find(|&(_, steer)| steer)
            .expect("a plan that turns");
        let turns = plan.0;
        let mut held = HeldPlan::new(plan, &strong, 3);
        let elsewhere = State::from_array([-4.0, 5.0, 0.0, 0.0]);
        let heading = held.follow(&elsewhere, along(&strong), true).unwrap();
        assert_eq!(heading, steered_heading(&elsewhere, turns.rotation()));
        assert_ne!(heading, turns.heading);
    }

    #[test]
    fn three_measurements_of_a_swirl_identify_it() {
        // Any swirl, measured at three points a step apart along a straight
        // path: the fit is the swirl, to rounding (`b` within 5e-16 of it
        // over these 948 cases, the centre within 6e-11, where the normals
        // cross at a shallow angle and magnify the rounding).
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for _ in 0..1000 {
            let b = rng.random_range(-1.0..1.0);
            let (x0, y0) = (rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
            let swirl = Field::Swirl { b, x0, y0 };
            let (x, y) = (rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
            if (x - x0).hypot(y - y0) < 0.5 || b.abs() < 0.05 {
                continue;
            }
            let (vx, vy) = (rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
            let at = |k: f64| measured(&swirl, x - 0.1 * k * vx, y - 0.1 * k * vy);
            let Some(Field::Swirl {
                b: fb,
                x0: fx,
                y0: fy,
            }) = identified_swirl([Some(at(0.0)), Some(at(1.0)), Some(at(2.0))])
            else {
                // Only where the path runs along the radius are the normals
                // parallel.
                let along =
                    ((x - x0) * vy - (y - y0) * vx).abs() / (vx.hypot(vy) * (x - x0).hypot(y - y0));
                assert!(
                    along < 1e-3,
                    "{swirl:?} from ({x}, {y}) along ({vx}, {vy}) not identified"
                );
                continue;
            };
            assert!(
                (fb - b).abs() < 1e-12 && (fx - x0).abs() < 1e-9 && (fy - y0).abs() < 1e-9,
                "{swirl:?}: fitted ({fb}, {fx}, {fy})"
            );
        }
    }

    #[test]
    fn other_fields_are_not_taken_for_a_swirl() {
        // Currents and constant fields: the three measurements along a path
        // never fit one swirl, and the controller is the path controller's,
        // bit for bit.
        let vehicle = Vehicle::default();
        let fields = [
            Field::CurrentV {
                c: 0.8,
                x0: 1.0,
                w: 2.0,
            },
            Field::CurrentH {
                c: -0.6,
                y0: -2.0,
                w: 3.0,
            },
            Field::Constant { a: 0.7, alpha: 1.0 },
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        for field in &fields {
            for _ in 0..200 {
                let (x, y) = (rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0));
                let (vx, vy) = (rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
                let at = |k: f64| measured(field, x - 0.1 * k * vx, y - 0.1 * k * vy);
                let three = [Some(at(0.0)), Some(at(1.0)), Some(at(2.0))];
                assert_eq!(identified_swirl(three), None, "{field:?} at ({x}, {y})");
                let state = State { x, y, vx, vy };
                assert_eq!(
                    intercept_heading_identified(&state, three, &vehicle, 1.0, 202),
                    intercept_heading_along_path(&state, three, &vehicle, 1.0, 202)
                );
            }
        }
    }

    #[test]
    fn many_states_at_once_get_the_headings_each_gets_alone_bit_for_bit() {
        // States under random swirls (most identify one) and under a
        // current (none does), with and without turning plans.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        let current = Field::CurrentV {
            c: 0.8,
            x0: 1.0,
            w: 2.0,
        };
        let inputs: Vec<(State, [Option<Measurement>; 3])> = (0..40)
            .map(|i| {
                let field = if i % 5 == 4 {
                    current.clone()
                } else {
                    Field::Swirl {
                        b: rng.random_range(-1.0..1.0),
                        x0: rng.random_range(-8.0..8.0),
                        y0: rng.random_range(-8.0..8.0),
                    }
                };
                let (x, y) = (rng.random_range(-9.0..9.0), rng.random_range(-9.0..9.0));
                let (vx, vy) = (rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
                let at = |k: f64| measured(&field, x - 0.1 * k * vx, y - 0.1 * k * vy);
                (
                    State { x, y, vx, vy },
                    [Some(at(0.0)), Some(at(1.0)), Some(at(2.0))],
                )
            })
            .collect();
        let swirls = inputs
            .iter()
            .filter(|(_, m)| identified_swirl(*m).is_some());
        assert!(swirls.count() >= 25);
        for turning in [false, true] {
            let mut headings = vec![[f64::NAN; 2]; inputs.len()];
            let many = inputs.iter().copied();
            intercept_headings_identified(many, &vehicle, 1.0, 202, turning, &mut headings);
            for ((state, three), got) in inputs.iter().zip(&headings) {
                let alone = if turning {
                    intercept_heading_identified_turning(state, *three, &vehicle, 1.0, 202)
                } else {
                    intercept_heading_identified(state, *three, &vehicle, 1.0, 202)
                };
                assert_eq!(got.map(f64::to_bits), alone.map(f64::to_bits), "{state:?}");
            }
        }
    }

    #[test]
    fn behind_a_strong_swirl_it_goes_round_where_the_path_controller_stalls() {
        // The held-out suite's swirl-8 (b = 0.956 at (-5.057, 4.638)) from a
        // start west of its centre: the path controller heads into the
        // swirl's near side and does not arrive in 101 steps; the swirl,
        // identified, takes the vehicle round the far side, and it arrives
        // (in 74 steps; the oracle in 52).
        let swirl = Field::Swirl {
            b: 0.956,
            x0: -5.057,
            y0: 4.638,
        };
        let vehicle = Vehicle::default();
        let start = State::from_array([-7.74, 4.58, 1.74, -1.55]);
        let fly = |controller: &Controller<'_>| {
            let arrival = crate::intercept::tests::fly_measuring(start, &swirl, controller);
            (arrival <= 101).then_some(arrival)
        };
        let path = fly(&|s, m| intercept_heading_along_path(s, m, &vehicle, 1.0, 202));
        let identified = fly(&|s, m| intercept_heading_identified(s, m, &vehicle, 1.0, 202));
        assert_eq!(path, None);
        assert!(identified.is_some(), "{identified:?}");
    }
}
