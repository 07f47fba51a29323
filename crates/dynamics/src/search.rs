//! Plans found by flying: constant headings flown from a state under a
//! known (or identified) field with eq. (1), keeping the earliest arrival.
//!
//! [`earliest_constant_heading`] flies evenly spaced headings,
//! [`earliest_refined_heading`] a few refined around the best, and
//! [`earliest_refined_heading_under`] the same under a [`Field`], which the
//! swirl-identifying controller plans with every step. Whatever the order
//! the headings are flown in here, the choice is that of flying them one
//! after the other, each cut off at the best arrival so far (a test holds
//! the search to that reference, bit for bit):
//!
//! - up to [`LANES`] headings are flown side by side, one step of each in
//!   turn, in lanes the compiler vectorises (AVX-512 where the CPU has it:
//!   the same IEEE operations as [`Vehicle::step`], in the same order);
//! - the arrival test and the nearest approach use the squared distance,
//!   whose root is taken once per flight (the root is monotone);
//! - under a [`Field`], whose magnitude is bounded
//!   ([`Field::peak_magnitude`]), a heading that can provably neither arrive
//!   nor come nearer the goal than it has before its flight would end is
//!   stopped: its speed towards the goal cannot grow faster than thrust and
//!   field together accelerate it against friction.
//!
//! [`earliest_refined_turning_under`] also flies plans that turn: steering
//! at a constant angle to the goal's bearing, the heading worked out afresh
//! every step (the plan of [`crate::intercept_heading_identified_turning`]).
//!
//! [`many`] makes the plans of many states under swirls at once (a
//! `BatchEnv` step), their flights sharing the lanes, with the same choices
//! (one kind of plan at a time: constant headings or steering).

mod many;

use disturbances::Field;

pub(crate) use many::{SwirlCase, earliest_refined_headings_under_swirls};

use crate::batch::arrival_threshold;
use crate::vehicle::{State, Vehicle};

/// The earliest-arriving of `headings` constant unit headings (evenly
/// spaced from `(1, 0)`), each flown from `state` under the field `field`
/// (a known or identified one) with eq. (1) for at most `horizon` steps:
/// `(heading, Some(arrival step))`, or where none arrives the one that
/// comes nearest the goal, `(heading, None)`. Ties go to the first heading.
/// The intercepting controller's kind of plan, flown rather than solved,
/// so any field will do (the `known_field` and `swirl_identification`
/// examples replan it every step).
///
/// ```
/// use dynamics::{State, Vehicle, earliest_constant_heading};
/// // At rest on the x axis with no disturbance: straight at the goal, in 4 m.
/// let state = State { x: 5.0, y: 0.0, vx: 0.0, vy: 0.0 };
/// let (u, arrival) = earliest_constant_heading(&state, |_, _| [0.0, 0.0], &Vehicle::default(), 1.0, 4, 200);
/// assert!((u[0] + 1.0).abs() < 1e-12 && arrival.is_some());
/// ```
pub fn earliest_constant_heading(
    state: &State,
    field: impl Fn(f64, f64) -> [f64; 2],
    vehicle: &Vehicle,
    goal_radius: f64,
    headings: usize,
    horizon: u32,
) -> ([f64; 2], Option<u32>) {
    let field = PointField(field);
    search(
        state,
        &field,
        vehicle,
        goal_radius,
        Angles::Even(headings),
        horizon,
    )
}

/// [`earliest_constant_heading`] at a fraction of the flights: `coarse`
/// headings evenly spaced from the one straight at the goal, then
/// `refinements` times the two headings half the last spacing either side
/// of the best so far (`coarse + 2 refinements` flights, each cut off at
/// the best arrival so far), for the resolution of `coarse · 2^refinements`
/// evenly spaced headings where the arrival changes smoothly with the
/// heading. Ties go to the heading listed first.
///
/// ```
/// use dynamics::{State, Vehicle, earliest_refined_heading};
/// // Across a uniform current: the refined search finds an arrival.
/// let state = State { x: 6.0, y: 3.0, vx: 0.0, vy: 0.0 };
/// let (_, arrival) = earliest_refined_heading(&state, |_, _| [0.0, 0.6], &Vehicle::default(), 1.0, 8, 3, 200);
/// assert!(arrival.is_some());
/// ```
#[allow(clippy::too_many_arguments)]
pub fn earliest_refined_heading(
    state: &State,
    field: impl Fn(f64, f64) -> [f64; 2],
    vehicle: &Vehicle,
    goal_radius: f64,
    coarse: usize,
    refinements: u32,
    horizon: u32,
) -> ([f64; 2], Option<u32>) {
    let field = PointField(field);
    let angles = Angles::Refined(coarse, refinements);
    search(state, &field, vehicle, goal_radius, angles, horizon)
}

/// [`earliest_refined_heading`] under `field`, the same choice bit for
/// bit, faster: the field is evaluated in vectorised lanes, and a heading
/// that can no longer change the choice is stopped early (see the module's
/// documentation). The plan of [`crate::intercept_heading_identified`].
///
/// ```
/// use disturbances::Field;
/// use dynamics::{State, Vehicle, earliest_refined_heading, earliest_refined_heading_under};
/// let swirl = Field::Swirl { b: 0.6, x0: 2.0, y0: 1.0 };
/// let state = State { x: 6.0, y: 3.0, vx: 0.0, vy: 0.0 };
/// let vehicle = Vehicle::default();
/// let under = earliest_refined_heading_under(&state, &swirl, &vehicle, 1.0, 8, 3, 200);
/// let flown = earliest_refined_heading(&state, |x, y| swirl.at(x, y), &vehicle, 1.0, 8, 3, 200);
/// assert_eq!(under, flown);
/// ```
#[allow(clippy::too_many_arguments)]
pub fn earliest_refined_heading_under(
    state: &State,
    field: &Field,
    vehicle: &Vehicle,
    goal_radius: f64,
    coarse: usize,
    refinements: u32,
    horizon: u32,
) -> ([f64; 2], Option<u32>) {
    let angles = Angles::Refined(coarse, refinements);
    search(state, field, vehicle, goal_radius, angles, horizon)
}

/// [`earliest_refined_heading_under`] with plans that turn as well: the
/// same refined search is flown a second time with steering at a constant
/// angle `φ` to the goal's bearing (every step the heading is the unit
/// vector at the goal rotated by `φ`, so the vehicle turns as it passes
/// the goal by), `coarse` angles evenly spaced from `φ = 0` and refined
/// `refinements` times as the headings are. The steering is kept where it
/// arrives strictly sooner than the constant heading, or where neither
/// arrives and it comes strictly nearer; the first step's heading is
/// returned with the arrival of the plan kept. Twice the flights of the
/// constant search alone, and under swirls nearer the oracle (see the
/// README's robustness section); under a uniform field the constant
/// heading is already the quickest, and is kept.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{State, Vehicle, earliest_refined_heading_under, earliest_refined_turning_under};
/// let swirl = Field::Swirl { b: 0.9, x0: -5.0, y0: 4.6 };
/// let state = State { x: -7.3, y: 2.4, vx: 0.4, vy: -1.1 };
/// let vehicle = Vehicle::default();
/// let constant = earliest_refined_heading_under(&state, &swirl, &vehicle, 1.0, 8, 3, 202);
/// let turning = earliest_refined_turning_under(&state, &swirl, &vehicle, 1.0, 8, 3, 202);
/// // Never a later arrival than the constant heading's.
/// assert!(turning.1.is_some());
/// assert!(constant.1.is_none_or(|c| turning.1.unwrap() <= c));
/// ```
#[allow(clippy::too_many_arguments)]
pub fn earliest_refined_turning_under(
    state: &State,
    field: &Field,
    vehicle: &Vehicle,
    goal_radius: f64,
    coarse: usize,
    refinements: u32,
    horizon: u32,
) -> ([f64; 2], Option<u32>) {
    let refined = (coarse, refinements);
    let (kept, _) = refined_plan_under(state, field, vehicle, goal_radius, refined, horizon, true);
    (kept.heading, kept.arrival)
}

/// The plan [`earliest_refined_heading_under`] makes (`coarse` headings
/// refined `refinements` times), or with `turning` the one
/// [`earliest_refined_turning_under`] keeps, whole, and whether it steers.
pub(crate) fn refined_plan_under(
    state: &State,
    field: &Field,
    vehicle: &Vehicle,
    goal_radius: f64,
    (coarse, refinements): (usize, u32),
    horizon: u32,
    turning: bool,
) -> (Flown, bool) {
    let angles = Angles::Refined(coarse, refinements);
    let constant = search_flown(state, field, vehicle, goal_radius, angles, horizon, false);
    if !turning {
        return (constant, false);
    }
    let steering = search_flown(state, field, vehicle, goal_radius, angles, horizon, true);
    turning_kept(constant, steering)
}

/// The plan [`earliest_refined_turning_under`] keeps of `constant`, the
/// best of its search of constant headings, and `turning`, the best of its
/// search of steering: the steering where it arrives strictly sooner (or,
/// neither arriving, comes strictly nearer); and whether it kept the
/// steering.
pub(crate) fn turning_kept(constant: Flown, turning: Flown) -> (Flown, bool) {
    let turns = match (turning.arrival, constant.arrival) {
        (Some(turning), constant) => constant.is_none_or(|constant| turning < constant),
        (None, None) => turning.nearest < constant.nearest,
        (None, Some(_)) => false,
    };
    if turns {
        (turning, true)
    } else {
        (constant, false)
    }
}

/// Which headings a search flies.
#[derive(Clone, Copy)]
enum Angles {
    /// This many, evenly spaced from `(1, 0)` ([`earliest_constant_heading`]).
    Even(usize),
    /// This many evenly spaced from the one at the goal, refined this many
    /// times ([`earliest_refined_heading`]).
    Refined(usize, u32),
}

/// The search `angles` describes, compiled for the widest vectors the CPU
/// has: AVX-512 (one register for [`LANES`] lanes), else AVX2, else
/// SSE2. The same IEEE operations in the same order whichever, so the
/// same bits (Rust never fuses a multiply and an add of its own accord).
fn search<L: LaneField>(
    state: &State,
    field: &L,
    vehicle: &Vehicle,
    goal_radius: f64,
    angles: Angles,
    horizon: u32,
) -> ([f64; 2], Option<u32>) {
    let best = search_flown(state, field, vehicle, goal_radius, angles, horizon, false);
    (best.heading, best.arrival)
}

/// [`search`]'s best plan, of constant headings or (`bearing`) of
/// steering at constant angles to the goal's bearing (see
/// [`earliest_refined_turning_under`]).
fn search_flown<L: LaneField>(
    state: &State,
    field: &L,
    vehicle: &Vehicle,
    goal_radius: f64,
    angles: Angles,
    horizon: u32,
    bearing: bool,
) -> Flown {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, as just checked.
            return unsafe {
                search_avx512(state, field, vehicle, goal_radius, angles, horizon, bearing)
            };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, as just checked.
            return unsafe {
                search_avx2(state, field, vehicle, goal_radius, angles, horizon, bearing)
            };
        }
    }
    search_inline(state, field, vehicle, goal_radius, angles, horizon, bearing)
}

/// [`search`] compiled with AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn search_avx512<L: LaneField>(
    state: &State,
    field: &L,
    vehicle: &Vehicle,
    goal_radius: f64,
    angles: Angles,
    horizon: u32,
    bearing: bool,
) -> Flown {
    search_inline(state, field, vehicle, goal_radius, angles, horizon, bearing)
}

/// [`search`] compiled with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn search_avx2<L: LaneField>(
    state: &State,
    field: &L,
    vehicle: &Vehicle,
    goal_radius: f64,
    angles: Angles,
    horizon: u32,
    bearing: bool,
) -> Flown {
    search_inline(state, field, vehicle, goal_radius, angles, horizon, bearing)
}

/// [`search`]'s body, inlined into each of its compilations.
#[inline(always)]
fn search_inline<L: LaneField>(
    state: &State,
    field: &L,
    vehicle: &Vehicle,
    goal_radius: f64,
    angles: Angles,
    horizon: u32,
    bearing: bool,
) -> Flown {
    let mut search = HeadingSearch::new(state, field, vehicle, goal_radius, horizon);
    match angles {
        Angles::Even(headings) => {
            let angles: Vec<f64> = (0..headings)
                .map(|i| std::f64::consts::TAU * i as f64 / headings as f64)
                .collect();
            search.fly_steered(bearing, &angles);
        }
        Angles::Refined(coarse, refinements) => {
            search.fly_steered(bearing, &coarse_angles(state, coarse, bearing));
            let mut spacing = std::f64::consts::TAU / coarse.max(1) as f64;
            for _ in 0..refinements {
                spacing *= 0.5;
                let centre = search.best.angle;
                search.fly_steered(bearing, &[centre - spacing, centre + spacing]);
            }
        }
    }
    search.best
}

/// The first angles of a refined search from `state`: `coarse` evenly
/// spaced, from the heading straight at the goal, or (`bearing`, angles to
/// the goal's bearing) from 0.
#[inline(always)]
fn coarse_angles(state: &State, coarse: usize, bearing: bool) -> Vec<f64> {
    let towards = if bearing {
        0.0
    } else {
        (-state.y).atan2(-state.x)
    };
    let spacing = std::f64::consts::TAU / coarse.max(1) as f64;
    (0..coarse).map(|i| towards + spacing * i as f64).collect()
}

/// The headings of steering at angles to the goal's bearing, from the
/// positions `(x[i], y[i])`: the unit vector at the goal, `−p/|p|`,
/// rotated by `(cos φ, sin φ)` = `rotation`, into `heading`. (At the
/// goal's centre it is not a number, and a flight there has arrived.)
#[inline(always)]
fn bearing_headings<const N: usize>(
    x: &[f64; N],
    y: &[f64; N],
    [cos, sin]: [&[f64; N]; 2],
    [ux, uy]: [&mut [f64; N]; 2],
) {
    for i in 0..N {
        let distance = (x[i] * x[i] + y[i] * y[i]).sqrt();
        let (gx, gy) = (-x[i] / distance, -y[i] / distance);
        ux[i] = gx * cos[i] - gy * sin[i];
        uy[i] = gx * sin[i] + gy * cos[i];
    }
}

/// A field evaluated at several positions at once.
trait LaneField {
    /// The disturbance at `(x[i], y[i])` into `(dx[i], dy[i])`, bit for bit
    /// as at one position.
    fn at_lanes<const N: usize>(
        &self,
        x: &[f64; N],
        y: &[f64; N],
        dx: &mut [f64; N],
        dy: &mut [f64; N],
    );

    /// An upper bound on the field's magnitude anywhere, where one is known.
    fn peak(&self) -> Option<f64>;
}

/// A field known only as a function of position.
struct PointField<F>(F);

impl<F: Fn(f64, f64) -> [f64; 2]> LaneField for PointField<F> {
    #[inline(always)]
    fn at_lanes<const N: usize>(
        &self,
        x: &[f64; N],
        y: &[f64; N],
        dx: &mut [f64; N],
        dy: &mut [f64; N],
    ) {
        for i in 0..N {
            [dx[i], dy[i]] = (self.0)(x[i], y[i]);
        }
    }

    fn peak(&self) -> Option<f64> {
        None
    }
}

impl LaneField for Field {
    #[inline(always)]
    fn at_lanes<const N: usize>(
        &self,
        x: &[f64; N],
        y: &[f64; N],
        dx: &mut [f64; N],
        dy: &mut [f64; N],
    ) {
        self.eval_batch(x, y, dx, dy);
    }

    fn peak(&self) -> Option<f64> {
        Some(self.peak_magnitude()).filter(|peak| peak.is_finite())
    }
}

/// `N` flights, borrowed for one step of each: positions and velocities
/// (`state`: x, y, v_x, v_y), headings and the field at the positions
/// (`push`: u_x, u_y, d_x, d_y), whether each flies, the steps it has flown,
/// its nearest squared distance to the goal and its arrival step (0: none).
struct Flights<'a, const N: usize> {
    state: [&'a mut [f64; N]; 4],
    push: [&'a [f64; N]; 4],
    flying: &'a mut [bool; N],
    steps: &'a mut [u32; N],
    nearest: &'a mut [f64; N],
    arrival: &'a mut [u32; N],
}

impl<const N: usize> Flights<'_, N> {
    /// One step of eq. (1) for every lane, with the same IEEE operations in
    /// the same order as [`Vehicle::step`] (`dt`, `friction` its `Δ` and
    /// `k_f`); for the flying ones, the step counted, the nearest approach
    /// kept and an arrival (squared distance within `threshold`) recorded,
    /// which ends the flight. Whether one arrived.
    #[inline(always)]
    fn step(self, dt: f64, friction: f64, threshold: f64) -> bool {
        let Flights {
            state: [x, y, vx, vy],
            push: [ux, uy, dx, dy],
            flying,
            steps,
            nearest,
            arrival,
        } = self;
        let mut arrived = false;
        for i in 0..N {
            let (px, py, pvx, pvy) = (x[i], y[i], vx[i], vy[i]);
            x[i] = px + pvx * dt;
            y[i] = py + pvy * dt;
            vx[i] = (ux[i] + dx[i] - friction * pvx) * dt + pvx;
            vy[i] = (uy[i] + dy[i] - friction * pvy) * dt + pvy;
            let squared = x[i] * x[i] + y[i] * y[i];
            let on = flying[i];
            steps[i] += u32::from(on);
            if on & (squared < nearest[i]) {
                nearest[i] = squared;
            }
            let arrives = on & (squared <= threshold);
            if arrives {
                arrival[i] = steps[i];
            }
            flying[i] = on & !arrives;
            arrived |= arrives;
        }
        arrived
    }
}

/// Steering's heading at `state`: the unit vector at the goal rotated by
/// `rotation`, `(cos φ, sin φ)`, bit for bit as a search's flight of that
/// steering works it out ([`bearing_headings`]).
#[inline]
pub(crate) fn steered_heading(state: &State, [cos, sin]: [f64; 2]) -> [f64; 2] {
    let (mut ux, mut uy) = ([0.0], [0.0]);
    bearing_headings(&[state.x], &[state.y], [&[cos], &[sin]], [&mut ux, &mut uy]);
    [ux[0], uy[0]]
}

/// The best constant heading (or steering) found so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Flown {
    /// Its angle from `(1, 0)` (from the goal's bearing, for steering).
    angle: f64,
    /// Its unit vector (the first step's, for steering).
    pub(crate) heading: [f64; 2],
    /// The step it arrives at, if it does within the horizon.
    pub(crate) arrival: Option<u32>,
    /// Where it does not, the nearest it comes to the goal.
    nearest: f64,
}

impl Flown {
    /// `(cos, sin)` of its angle: the constant heading, or steering's
    /// rotation from the goal's bearing, bit for bit as its flight had it.
    pub(crate) fn rotation(&self) -> [f64; 2] {
        [self.angle.cos(), self.angle.sin()]
    }
}

/// How many headings [`HeadingSearch::fly`] flies side by side: one
/// AVX-512 register of `f64`s.
const LANES: usize = 8;

/// How many steps apart [`HeadingSearch::fly`] looks for headings to stop.
const STOP_CHECK_EVERY: u32 = 8;

/// Constant headings flown from one state under one field, keeping the
/// earliest arrival (where none arrives, the nearest approach).
struct HeadingSearch<'a, L> {
    state: &'a State,
    field: &'a L,
    vehicle: &'a Vehicle,
    goal_radius: f64,
    /// The largest squared distance within `goal_radius` (see
    /// [`arrival_threshold`]).
    threshold: f64,
    horizon: u32,
    /// The bound that stops hopeless headings, where the field has one.
    bound: Option<SpeedBound>,
    best: Flown,
}

impl<'a, L: LaneField> HeadingSearch<'a, L> {
    #[inline(always)]
    fn new(
        state: &'a State,
        field: &'a L,
        vehicle: &'a Vehicle,
        goal_radius: f64,
        horizon: u32,
    ) -> Self {
        let best = Flown {
            angle: 0.0,
            heading: [0.0, 0.0],
            arrival: None,
            nearest: f64::INFINITY,
        };
        HeadingSearch {
            state,
            field,
            vehicle,
            goal_radius,
            threshold: arrival_threshold(goal_radius),
            horizon,
            bound: field.peak().and_then(|peak| SpeedBound::new(vehicle, peak)),
            best,
        }
    }

    /// Flies the headings at `angles`, in that order, as if one after the
    /// other, each cut off at the best arrival so far, keeping one where it
    /// arrives strictly sooner (or, while none arrives, comes strictly
    /// nearer). Up to [`LANES`] of them are flown side by side, one step of
    /// each in turn, stopping all at the earliest arrival among them: the
    /// same choice, since a heading cut off there could at best tie with
    /// one listed before it or lose to it.
    ///
    /// With `BEARING`, each angle is steering at that angle to the goal's
    /// bearing instead (see [`earliest_refined_turning_under`]): the
    /// heading is recomputed every step, and the bound that stops hopeless
    /// flights allows any heading.
    #[inline(always)]
    fn fly<const BEARING: bool>(&mut self, angles: &[f64]) {
        for chunk in angles.chunks(LANES) {
            match chunk.len() {
                0..=2 => self.fly_side_by_side::<2, BEARING>(chunk),
                3..=4 => self.fly_side_by_side::<4, BEARING>(chunk),
                _ => self.fly_side_by_side::<LANES, BEARING>(chunk),
            }
        }
    }

    /// [`HeadingSearch::fly`] of constant headings, or with `bearing` of
    /// steering at angles to the goal's bearing.
    #[inline(always)]
    fn fly_steered(&mut self, bearing: bool, angles: &[f64]) {
        if bearing {
            self.fly::<true>(angles)
        } else {
            self.fly::<false>(angles)
        }
    }

    /// [`HeadingSearch::fly`] for at most `N` headings, in `N` lanes.
    #[inline(always)]
    fn fly_side_by_side<const N: usize, const BEARING: bool>(&mut self, angles: &[f64]) {
        let n = angles.len();
        let Vehicle { dt, friction } = *self.vehicle;
        let (mut ux, mut uy) = ([0.0; N], [0.0; N]);
        for (i, &angle) in angles.iter().enumerate() {
            (ux[i], uy[i]) = (angle.cos(), angle.sin());
        }
        // Steering: the rotation `(cos φ, sin φ)` of each lane, and the
        // first step's heading (that of the plan).
        let (rotation_x, rotation_y) = (ux, uy);
        let s = *self.state;
        if BEARING {
            bearing_headings(
                &[s.x; N],
                &[s.y; N],
                [&rotation_x, &rotation_y],
                [&mut ux, &mut uy],
            );
        }
        let first = (ux, uy);
        let (mut x, mut y, mut vx, mut vy) = ([s.x; N], [s.y; N], [s.vx; N], [s.vy; N]);
        let (mut dx, mut dy) = ([0.0; N], [0.0; N]);
        let mut flying = [false; N];
        flying[..n].fill(true);
        // The step each arrives at (0: none yet) and its nearest squared
        // distance so far.
        let mut arrival = [0u32; N];
        let mut nearest = [f64::INFINITY; N];
        // Steps flown (each flying lane's is `step`).
        let mut steps = [0u32; N];
        let mut earliest = self.best.arrival;
        for step in 1..=self.horizon {
            if earliest.is_some_and(|arrival| step >= arrival) || !flying.contains(&true) {
                break;
            }
            if BEARING && step > 1 {
                bearing_headings(&x, &y, [&rotation_x, &rotation_y], [&mut ux, &mut uy]);
            }
            self.field.at_lanes(&x, &y, &mut dx, &mut dy);
            let flight = Flights {
                state: [&mut x, &mut y, &mut vx, &mut vy],
                push: [&ux, &uy, &dx, &dy],
                flying: &mut flying,
                steps: &mut steps,
                nearest: &mut nearest,
                arrival: &mut arrival,
            };
            if flight.step(dt, friction, self.threshold) {
                earliest = Some(step);
            }
            if let Some(bound) = self.bound
                && step % STOP_CHECK_EVERY == 0
            {
                self.stop_hopeless::<N, BEARING>(
                    &bound,
                    step,
                    earliest,
                    [&x, &y, &vx, &vy, &ux, &uy],
                    &nearest,
                    &mut flying,
                );
            }
        }
        let (ux, uy) = first;
        for i in 0..n {
            self.keep(angles[i], [ux[i], uy[i]], arrival[i], nearest[i]);
        }
    }

    /// Keeps the heading at `angle` (unit vector `heading`) as the best if
    /// it arrives strictly sooner, or while none arrives comes strictly
    /// nearer: `arrival` is its arrival step (0 for none), `nearest` its
    /// nearest squared distance.
    #[inline(always)]
    fn keep(&mut self, angle: f64, heading: [f64; 2], arrival: u32, nearest: f64) {
        let arrival = (arrival > 0).then_some(arrival);
        let nearest = nearest.sqrt();
        let keep = match (arrival, self.best.arrival) {
            (Some(step), best) => best.is_none_or(|best| step < best),
            (None, None) => nearest < self.best.nearest,
            (None, Some(_)) => false,
        };
        if keep {
            self.best = Flown {
                angle,
                heading,
                arrival,
                nearest,
            };
        }
    }
}

impl<L: LaneField> HeadingSearch<'_, L> {
    /// Stops the headings still flying that can no longer change the
    /// choice: those that cannot arrive in the steps left to them (up to
    /// the earliest arrival so far, else the horizon) and, while nothing
    /// has arrived, cannot come nearer the goal than they already have or
    /// than another heading has (whose nearest approach, kept or not, is
    /// at least the best's: a heading stopped for that comes out no nearer
    /// than the best, and the first to come nearest is the same). `lanes`
    /// holds the positions, velocities and headings; `nearest` the squared
    /// nearest approaches. With `ANY_HEADING` (steered flights, whose
    /// heading changes) the bound allows any heading.
    #[inline(always)]
    fn stop_hopeless<const N: usize, const ANY_HEADING: bool>(
        &self,
        bound: &SpeedBound,
        step: u32,
        earliest: Option<u32>,
        [x, y, vx, vy, ux, uy]: [&[f64; N]; 6],
        nearest: &[f64; N],
        flying: &mut [bool; N],
    ) {
        let last = earliest.map_or(self.horizon, |arrival| arrival - 1);
        let remaining = last.min(self.horizon).saturating_sub(step);
        let fall = bound.fall(remaining);
        let mut nearest_root = [0.0; N];
        for i in 0..N {
            nearest_root[i] = nearest[i].sqrt();
        }
        for i in 0..N {
            if !flying[i] {
                continue;
            }
            let mut rival = self.best.nearest.min(nearest_root[i]);
            for (j, &other) in nearest_root.iter().enumerate() {
                if j != i {
                    rival = rival.min(other);
                }
            }
            let floor = if ANY_HEADING {
                bound.nearest_ahead_any_heading([x[i], y[i]], [vx[i], vy[i]], fall)
            } else {
                bound.nearest_ahead([x[i], y[i]], [vx[i], vy[i]], [ux[i], uy[i]], fall)
            };
            if self.hopeless(floor, rival, earliest.is_some()) {
                flying[i] = false;
            }
        }
    }

    /// Whether a heading that cannot come nearer the goal than `floor` in
    /// the steps left to it ([`SpeedBound::nearest_ahead`]) can no longer
    /// change the choice: it cannot come within the goal, and either
    /// something has arrived (`arrived`: it could only arrive later) or it
    /// cannot come nearer than `rival`, the least of the best's nearest
    /// approach, its own and its rivals' (see
    /// [`HeadingSearch::stop_hopeless`]).
    #[inline(always)]
    fn hopeless(&self, floor: f64, rival: f64, arrived: bool) -> bool {
        floor > self.goal_radius && (arrived || floor > rival)
    }
}

/// A lower bound on how near the goal a flight of a constant heading can
/// come in its remaining steps, under a field of magnitude at most `peak`.
///
/// With `e` the unit vector from the goal to the vehicle at `p`, its
/// distance `k` steps on is at least its position along `e` then, `|p| +
/// Δ Σ_{j<k} w_j`, with `w_j` the velocity along `e` (positions move with
/// the old velocity). Eq. (1) gives `w_{j+1} = a w_j + Δ (u + d_j)·e`, at
/// least `a w_j − Δ k_f W` with `a = 1 − k_f Δ` and `W = (peak − u·e) /
/// k_f` (the heading `u` is constant, the field's part along `e` at least
/// `−peak`); so `w_j ≥ −W + (w_0 + W) aʲ`. Where `W ≥ 0` those bounds fall
/// with `j` (or are all negative), and their sum over the first `k ≤ m`
/// steps is smallest at `k = 1` (`w_0`) or `k = m` (`−W m + (w_0 + W)(1 −
/// aᵐ)/(1 − a)`); where `W < 0` each is at least `min(0, (w_0 + W) aʲ)`,
/// whose sum is at least `min(0, w_0 + W)(1 − aᵐ)/(1 − a)`. A margin far
/// above the rounding of a flight keeps the bound safe.
#[derive(Debug, Clone, Copy)]
struct SpeedBound {
    /// `a = 1 − k_f Δ`.
    a: f64,
    /// `Δ`.
    dt: f64,
    /// `k_f`.
    friction: f64,
    /// The field's largest magnitude, slightly enlarged.
    peak: f64,
}

impl SpeedBound {
    /// The bound for `vehicle` under a field of magnitude at most `peak`;
    /// `None` unless friction damps the velocity (`0 < k_f Δ < 1`).
    fn new(vehicle: &Vehicle, peak: f64) -> Option<SpeedBound> {
        let Vehicle { dt, friction } = *vehicle;
        let a = 1.0 - friction * dt;
        let peak = peak * (1.0 + 1e-9) + 1e-12;
        (a > 0.0 && a < 1.0 && dt > 0.0 && friction > 0.0 && peak.is_finite()).then_some(
            SpeedBound {
                a,
                dt,
                friction,
                peak,
            },
        )
    }

    /// `(1 − aᵐ)/(1 − a)` and `m` for `m` remaining steps.
    #[inline(always)]
    fn fall(&self, remaining: u32) -> [f64; 2] {
        let m = f64::from(remaining);
        [
            (1.0 - self.a.powi(remaining.min(i32::MAX as u32) as i32)) / (1.0 - self.a),
            m,
        ]
    }

    /// The least distance to the goal that a flight at `p` with velocity
    /// `v` and the constant unit heading `u` can come to within the steps
    /// `fall` describes, less a safety margin (where there are none left,
    /// or the vehicle is at the goal's centre, −∞). Computed in full before
    /// that case is told apart, without an early return.
    #[inline(always)]
    fn nearest_ahead(
        &self,
        [x, y]: [f64; 2],
        [vx, vy]: [f64; 2],
        [ux, uy]: [f64; 2],
        [fall, m]: [f64; 2],
    ) -> f64 {
        let distance = (x * x + y * y).sqrt();
        let pushed = (ux * x + uy * y) / distance;
        self.nearest_ahead_pushed([x, y], [vx, vy], pushed, [fall, m])
    }

    /// [`SpeedBound::nearest_ahead`] for a flight whose heading may change
    /// from step to step: the heading taken as straight at the goal, the
    /// most it can pull towards it (`u·e = −1`).
    #[inline(always)]
    fn nearest_ahead_any_heading(&self, p: [f64; 2], v: [f64; 2], fall: [f64; 2]) -> f64 {
        self.nearest_ahead_pushed(p, v, -1.0, fall)
    }

    /// [`SpeedBound::nearest_ahead`] given `pushed`, the heading's part
    /// `u·e` along the unit vector from the goal to the vehicle.
    #[inline(always)]
    fn nearest_ahead_pushed(
        &self,
        [x, y]: [f64; 2],
        [vx, vy]: [f64; 2],
        pushed: f64,
        [fall, m]: [f64; 2],
    ) -> f64 {
        let distance = (x * x + y * y).sqrt();
        let along = (vx * x + vy * y) / distance;
        // The heading's part along e, rounded towards the goal.
        let pull = (self.peak - pushed + 1e-9) / self.friction;
        let falling = along.min(-pull * m + (along + pull) * fall);
        let rising = (along + pull).min(0.0) * fall;
        let sum = if pull >= 0.0 { falling } else { rising };
        let floor = distance + self.dt * sum;
        let floor = floor - 1e-6 * (1.0 + distance + self.dt * sum.abs());
        let none = m == 0.0 || distance.is_nan() || distance == 0.0;
        if none { f64::NEG_INFINITY } else { floor }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intercept::tests::random_state;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The search flown one heading after the other for at most `horizon`
    /// steps, as written first: the reference [`HeadingSearch::fly`] must
    /// agree with.
    fn one_after_the_other_for(
        state: &State,
        field: &dyn Fn(f64, f64) -> [f64; 2],
        angles: &[f64],
        best: &mut ([f64; 2], Option<u32>, f64, f64),
        horizon: u32,
    ) {
        steered_one_after_the_other_for(state, field, angles, best, horizon, false);
    }

    /// [`one_after_the_other_for`] of constant headings or (`bearing`) of
    /// steering at the angles to the goal's bearing, whose heading is
    /// worked out afresh every step; the best's heading is its first.
    fn steered_one_after_the_other_for(
        state: &State,
        field: &dyn Fn(f64, f64) -> [f64; 2],
        angles: &[f64],
        best: &mut ([f64; 2], Option<u32>, f64, f64),
        horizon: u32,
        bearing: bool,
    ) {
        let vehicle = Vehicle::default();
        let steer = |angle: f64, at: &State| {
            let (cos, sin) = (angle.cos(), angle.sin());
            if bearing {
                let distance = (at.x * at.x + at.y * at.y).sqrt();
                let (gx, gy) = (-at.x / distance, -at.y / distance);
                [gx * cos - gy * sin, gx * sin + gy * cos]
            } else {
                [cos, sin]
            }
        };
        for &angle in angles {
            let first = steer(angle, state);
            let mut flown = *state;
            for step in 1..=horizon {
                if best.1.is_some_and(|arrival| step >= arrival) {
                    break;
                }
                let u = steer(angle, &flown);
                flown = vehicle.step(&flown, u, field(flown.x, flown.y));
                let u = first;
                let distance = flown.distance_to_goal();
                if distance <= 1.0 {
                    *best = (u, Some(step), distance, angle);
                    break;
                }
                if best.1.is_none() && distance < best.2 {
                    *best = (u, None, distance, angle);
                }
            }
        }
    }

    /// The refined search of 8 headings refined 3 times, one after the
    /// other (the reference of [`earliest_refined_heading`]).
    fn refined_one_after_the_other(
        state: &State,
        field: &dyn Fn(f64, f64) -> [f64; 2],
        horizon: u32,
    ) -> ([f64; 2], Option<u32>) {
        let reference = steered_refined_one_after_the_other(state, field, horizon, false);
        (reference.0, reference.1)
    }

    /// [`refined_one_after_the_other`] of constant headings or of steering
    /// at angles to the goal's bearing (from 0): heading, arrival, nearest
    /// distance and angle of the best.
    fn steered_refined_one_after_the_other(
        state: &State,
        field: &dyn Fn(f64, f64) -> [f64; 2],
        horizon: u32,
        bearing: bool,
    ) -> ([f64; 2], Option<u32>, f64, f64) {
        let mut reference = ([0.0, 0.0], None, f64::INFINITY, 0.0);
        let towards = if bearing {
            0.0
        } else {
            (-state.y).atan2(-state.x)
        };
        let mut spacing = std::f64::consts::TAU / 8.0;
        let coarse: Vec<f64> = (0..8).map(|i| towards + spacing * i as f64).collect();
        let fly = steered_one_after_the_other_for;
        fly(state, field, &coarse, &mut reference, horizon, bearing);
        for _ in 0..3 {
            spacing *= 0.5;
            let centre = reference.3;
            let pair = [centre - spacing, centre + spacing];
            fly(state, field, &pair, &mut reference, horizon, bearing);
        }
        reference
    }

    /// A swirl of strength up to 1.3 centred within `centres` of the goal
    /// (`kind` 0), the same plus a constant field of up to `constant`
    /// (1), or a vertical (2) or horizontal (3) current of up to 1.5.
    fn random_field(rng: &mut ChaCha8Rng, kind: usize, centres: f64, constant: f64) -> Field {
        let swirl = Field::Swirl {
            b: rng.random_range(-1.3..1.3),
            x0: rng.random_range(-centres..centres),
            y0: rng.random_range(-centres..centres),
        };
        let (c, axis, w) = (
            rng.random_range(-1.5..1.5),
            rng.random_range(-8.0..8.0),
            rng.random_range(0.5..4.0),
        );
        match kind {
            0 => swirl,
            1 => Field::Sum(vec![
                swirl,
                Field::Constant {
                    a: rng.random_range(0.0..constant),
                    alpha: rng.random_range(0.0..6.3),
                },
            ]),
            2 => Field::CurrentV { c, x0: axis, w },
            _ => Field::CurrentH { c, y0: axis, w },
        }
    }

    #[test]
    fn headings_flown_side_by_side_choose_what_one_after_the_other_would() {
        // Swirls, sums and uniform fields, from anywhere, with horizons that
        // some headings do not arrive within: the same heading and arrival,
        // bit for bit, evenly spaced and refined.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let (mut arrived, mut missed) = (0, 0);
        for case in 0..300 {
            let swirl = disturbances::Field::Swirl {
                b: rng.random_range(-1.2..1.2),
                x0: rng.random_range(-10.0..10.0),
                y0: rng.random_range(-10.0..10.0),
            };
            let drift = [rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6)];
            let field = move |x: f64, y: f64| {
                let [sx, sy] = swirl.at(x, y);
                if case % 3 == 0 {
                    [sx + drift[0], sy + drift[1]]
                } else if case % 3 == 1 {
                    [sx, sy]
                } else {
                    drift
                }
            };
            let state = random_state(&mut rng, 14.0, 2.0);
            let empty = ([0.0, 0.0], None, f64::INFINITY, 0.0);
            for headings in [5, 8, 32] {
                let mut reference = empty;
                let angles: Vec<f64> = (0..headings)
                    .map(|i| std::f64::consts::TAU * i as f64 / headings as f64)
                    .collect();
                one_after_the_other_for(&state, &field, &angles, &mut reference, 202);
                let got = earliest_constant_heading(&state, &field, &vehicle, 1.0, headings, 202);
                assert_eq!(got, (reference.0, reference.1), "case {case}, {headings}");
                if reference.1.is_some() {
                    arrived += 1
                } else {
                    missed += 1
                }
            }
            let reference = refined_one_after_the_other(&state, &field, 202);
            let got = earliest_refined_heading(&state, &field, &vehicle, 1.0, 8, 3, 202);
            assert_eq!(got, reference, "case {case}, refined");
        }
        assert!(
            arrived > 300 && missed > 20,
            "{arrived} arrived, {missed} did not"
        );
    }

    #[test]
    fn under_a_field_the_search_chooses_what_one_after_the_other_would() {
        // Swirls (strong ones, which many headings never arrive under and
        // fly away from), sums with a constant field or a current, and
        // currents: the lanes and the stopped headings make the same choice
        // as flying every heading to its end, bit for bit.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(37);
        let (mut arrived, mut missed) = (0, 0);
        for case in 0..400 {
            let field = random_field(&mut rng, [0, 0, 1, 2][case % 4], 10.0, 0.6);
            let state = random_state(&mut rng, 14.0, 2.5);
            let horizon = [202, 60][case % 2];
            let reference = refined_one_after_the_other(&state, &|x, y| field.at(x, y), horizon);
            let got = earliest_refined_heading_under(&state, &field, &vehicle, 1.0, 8, 3, horizon);
            assert_eq!(got, reference, "case {case}: {field:?}");
            if reference.1.is_some() {
                arrived += 1
            } else {
                missed += 1
            }
        }
        assert!(
            arrived > 100 && missed > 50,
            "{arrived} arrived, {missed} did not"
        );
    }

    #[test]
    fn turning_plans_choose_what_flying_them_one_after_the_other_would() {
        // Both refined searches, constant and steered at angles to the
        // goal's bearing, flown one heading after the other: the turning
        // search keeps the steering only where it arrives strictly sooner
        // (or, neither arriving, comes strictly nearer), bit for bit, under
        // swirls, sums and currents; and the steering does win some.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(43);
        let (mut turned, mut kept, mut missed) = (0, 0, 0);
        for case in 0..400 {
            let field = random_field(&mut rng, [0, 0, 1, 2][case % 4], 10.0, 0.6);
            let state = random_state(&mut rng, 14.0, 2.5);
            let horizon = [202, 60][case % 2];
            let at = |x, y| field.at(x, y);
            let constant = steered_refined_one_after_the_other(&state, &at, horizon, false);
            let steered = steered_refined_one_after_the_other(&state, &at, horizon, true);
            let turns = match (steered.1, constant.1) {
                (Some(s), c) => c.is_none_or(|c| s < c),
                (None, None) => steered.2 < constant.2,
                (None, Some(_)) => false,
            };
            let reference = if turns { steered } else { constant };
            let got = earliest_refined_turning_under(&state, &field, &vehicle, 1.0, 8, 3, horizon);
            assert_eq!(got, (reference.0, reference.1), "case {case}: {field:?}");
            turned += usize::from(turns);
            kept += usize::from(!turns);
            missed += usize::from(reference.1.is_none());
        }
        assert!(
            turned > 40 && kept > 100 && missed > 20,
            "turned {turned}, kept {kept}, missed {missed}"
        );
    }

    #[test]
    fn no_turning_flight_comes_nearer_than_the_bound_says() {
        // The bound for any heading, against flights that steer at a random
        // angle to the goal's bearing (or straight at the goal).
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(47);
        let mut tight = 0;
        for case in 0..300 {
            let field = random_field(&mut rng, [0, 1, 3][case % 3], 5.0, 0.8);
            let bound = SpeedBound::new(&vehicle, field.peak_magnitude()).unwrap();
            let start = random_state(&mut rng, 14.0, 3.0);
            let angle: f64 = if case % 2 == 0 {
                0.0
            } else {
                rng.random_range(-1.5..1.5)
            };
            let mut flown = start;
            for m in 1..=150u32 {
                let distance = flown.distance_to_goal();
                if distance < 1e-9 {
                    break;
                }
                let (gx, gy) = (-flown.x / distance, -flown.y / distance);
                let u = [
                    gx * angle.cos() - gy * angle.sin(),
                    gx * angle.sin() + gy * angle.cos(),
                ];
                flown = vehicle.step(&flown, u, field.at(flown.x, flown.y));
                let floor = bound.nearest_ahead_any_heading(
                    [start.x, start.y],
                    [start.vx, start.vy],
                    bound.fall(m),
                );
                let distance = flown.distance_to_goal();
                assert!(
                    floor <= distance,
                    "{field:?} from {start:?} at {angle}, {m} steps: {distance} under the bound {floor}"
                );
                tight += usize::from(distance - floor < 0.5);
            }
        }
        assert!(
            tight > 500,
            "the bound is rarely near a flight ({tight} within 0.5)"
        );
    }

    #[test]
    fn no_flight_comes_nearer_than_the_bound_says() {
        // The bound that stops headings, against flights of constant
        // headings (random ones, and the one at the goal from the start)
        // under swirls, sums and currents: the distance m steps on is never
        // below the bound for m steps, and often near it.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        let (mut tight, mut exact) = (0, 0);
        for case in 0..600 {
            let field = random_field(&mut rng, [0, 1, 3][case % 3], 5.0, 0.8);
            let bound = SpeedBound::new(&vehicle, field.peak_magnitude()).unwrap();
            let start = random_state(&mut rng, 14.0, 3.0);
            let u = if case % 2 == 0 {
                let d = start.distance_to_goal();
                [-start.x / d, -start.y / d]
            } else {
                let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                [angle.cos(), angle.sin()]
            };
            let mut flown = start;
            for m in 1..=150u32 {
                flown = vehicle.step(&flown, u, field.at(flown.x, flown.y));
                let floor =
                    bound.nearest_ahead([start.x, start.y], [start.vx, start.vy], u, bound.fall(m));
                let distance = flown.distance_to_goal();
                assert!(
                    floor <= distance,
                    "{field:?} from {start:?} heading {u:?}, {m} steps: {distance} under the bound {floor}"
                );
                tight += usize::from(distance - floor < 0.5);
                exact += usize::from(distance - floor < 0.01);
            }
        }
        assert!(
            tight > 2000 && exact > 20,
            "the bound is rarely near a flight ({tight} within 0.5, {exact} within 0.01)"
        );
    }
}
