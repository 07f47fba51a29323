//! Many refined searches under swirls at once: the plans of a batch of
//! environments that each identified a swirl in the same step.
//!
//! One search alone flies its headings in passes (8 coarse ones, then
//! rounds of 2), and a pass goes on until its last heading ends, so most
//! lanes idle: the stopping rule ends most headings early, and the rounds
//! fly 2. Under a swirl a step's cost is mostly its square root and two
//! divisions, whose throughput per value is the same at every vector
//! width, so idle lanes cost as much as busy ones. Here the flights of all
//! the searches share [`LANES`] lanes: a lane whose flight ends takes the
//! next waiting one (the next heading of any search whose round is under
//! way), and a search's next round waits only for its own last one. Each
//! flight keeps its own step count, so it is cut off, checked and stopped
//! exactly as in its search alone; where that stopping rule compares a
//! heading with the others of its round, it sees their nearest approach so
//! far, never below the one they end with, and so stops no heading that
//! could change the choice (see `super::HeadingSearch::stop_hopeless`).
//! Per search, the choice is that of
//! [`super::earliest_refined_heading_under`], bit for bit (a test holds
//! them to it).

use disturbances::Field;

use super::{Flights, Flown, HeadingSearch, LANES, STOP_CHECK_EVERY};
use crate::vehicle::{State, Vehicle};

/// A start and the swirl `(b, x0, y0)` its plan is made under.
pub(crate) type SwirlCase = (State, [f64; 3]);

/// The best of [`super::earliest_refined_heading_under`]'s search from
/// every case (`coarse` headings refined `refinements` times, flights of
/// at most `horizon` steps), or with `bearing` of its second search, of
/// steering at angles to the goal's bearing (see
/// [`super::earliest_refined_turning_under`]), into `plans` (cleared
/// first), in the order of `cases`.
pub(crate) fn earliest_refined_headings_under_swirls(
    cases: &[SwirlCase],
    vehicle: &Vehicle,
    goal_radius: f64,
    (coarse, refinements): (usize, u32),
    horizon: u32,
    bearing: bool,
    plans: &mut Vec<Flown>,
) {
    let fields: Vec<Field> = cases
        .iter()
        .map(|&(_, [b, x0, y0])| Field::Swirl { b, x0, y0 })
        .collect();
    let plan = Plan {
        vehicle,
        goal_radius,
        coarse,
        refinements,
        horizon,
        bearing,
    };
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, as just checked.
            return unsafe { many_avx512(cases, &fields, &plan, plans) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, as just checked.
            return unsafe { many_avx2(cases, &fields, &plan, plans) };
        }
    }
    many_inline(cases, &fields, &plan, plans);
}

/// What every search of a batch shares.
struct Plan<'a> {
    vehicle: &'a Vehicle,
    goal_radius: f64,
    coarse: usize,
    refinements: u32,
    horizon: u32,
    /// Whether the searches steer at angles to the goal's bearing.
    bearing: bool,
}

/// [`earliest_refined_headings_under_swirls`] compiled with AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn many_avx512(cases: &[SwirlCase], fields: &[Field], plan: &Plan<'_>, plans: &mut Vec<Flown>) {
    many_inline(cases, fields, plan, plans);
}

/// [`earliest_refined_headings_under_swirls`] compiled with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn many_avx2(cases: &[SwirlCase], fields: &[Field], plan: &Plan<'_>, plans: &mut Vec<Flown>) {
    many_inline(cases, fields, plan, plans);
}

/// The body of [`earliest_refined_headings_under_swirls`], inlined into
/// each of its compilations.
#[inline(always)]
fn many_inline(cases: &[SwirlCase], fields: &[Field], plan: &Plan<'_>, plans: &mut Vec<Flown>) {
    if plan.bearing {
        many_flown::<true>(cases, fields, plan, plans)
    } else {
        many_flown::<false>(cases, fields, plan, plans)
    }
}

/// [`many_inline`] of constant headings or (`BEARING`) of steering.
#[inline(always)]
fn many_flown<const BEARING: bool>(
    cases: &[SwirlCase],
    fields: &[Field],
    plan: &Plan<'_>,
    plans: &mut Vec<Flown>,
) {
    if plan.coarse == 0 || plan.coarse > LANES || plan.horizon == 0 {
        // Nothing to fly, more than a round holds, or no step to fly it:
        // the search alone.
        plans.clear();
        for ((state, _), field) in cases.iter().zip(fields) {
            let angles = super::Angles::Refined(plan.coarse, plan.refinements);
            let (vehicle, goal_radius) = (plan.vehicle, plan.goal_radius);
            let best = super::search_inline(
                state,
                field,
                vehicle,
                goal_radius,
                angles,
                plan.horizon,
                BEARING,
            );
            plans.push(best);
        }
        return;
    }
    // Loops, not closures: a closure is compiled without the caller's
    // target features unless it is inlined, and the flights are long.
    let mut searches: Vec<Search<'_>> = Vec::with_capacity(cases.len());
    let mut waiting = Vec::with_capacity(plan.coarse * cases.len());
    for (k, ((state, swirl), field)) in cases.iter().zip(fields).enumerate() {
        let search = HeadingSearch::new(state, field, plan.vehicle, plan.goal_radius, plan.horizon);
        let angles = super::coarse_angles(state, plan.coarse, BEARING);
        let round = Round::new::<BEARING>(state, &angles, search.best.arrival, plan.horizon);
        waiting.extend((0..round.len).map(|h| Flight {
            search: k,
            heading: h,
        }));
        searches.push(Search {
            search,
            swirl: *swirl,
            round,
            rounds_left: plan.refinements,
            spacing: std::f64::consts::TAU / plan.coarse.max(1) as f64,
        });
    }
    // The waiting flights, the next one last.
    waiting.reverse();
    // `SpeedBound::fall` for every number of steps left (it depends on the
    // vehicle alone), computed once.
    let falls: Vec<[f64; 2]> = match searches.iter().find_map(|s| s.search.bound) {
        Some(bound) => (0..=plan.horizon).map(|m| bound.fall(m)).collect(),
        None => Vec::new(),
    };
    let mut pool = Pool::new();
    loop {
        pool.fill(&mut waiting, &mut searches);
        if !pool.busy.contains(&true) {
            break;
        }
        pool.fly_a_while::<BEARING>();
        pool.end_flights::<BEARING>(&mut searches, &mut waiting, &falls);
    }
    plans.clear();
    for s in &searches {
        plans.push(s.search.best);
    }
}

/// One search of a batch and its round under way.
struct Search<'a> {
    search: HeadingSearch<'a, Field>,
    /// Its swirl `(b, x0, y0)`.
    swirl: [f64; 3],
    round: Round,
    /// Refinement rounds after this one.
    rounds_left: u32,
    /// The spacing of the headings of this round's refinement (halved for
    /// the next).
    spacing: f64,
}

/// The headings of one round of a search and what their flights found:
/// at most [`LANES`] (the coarse ones or a refinement's two), the first
/// `len` of each array.
struct Round {
    len: usize,
    angles: [f64; LANES],
    /// Their unit vectors `(cos, sin)`: the headings, or for steering the
    /// rotations from the goal's bearing.
    rotations: [[f64; 2]; LANES],
    /// Their first steps' headings (for constant headings, the rotations).
    headings: [[f64; 2]; LANES],
    /// Per heading: its arrival step (0: none), and its nearest squared
    /// distance (so far, while it flies; infinite before it starts).
    arrival: [u32; LANES],
    nearest: [f64; LANES],
    /// The lane each heading flies in ([`LANES`] where it does not).
    lane: [usize; LANES],
    /// Flights of this round that have ended.
    ended: usize,
    /// The last step a heading may arrive at and still be kept, from the
    /// search's best before the round (one before its arrival), else the
    /// horizon.
    last: u32,
    /// Whether the search's best before the round arrived.
    arrived_before: bool,
    /// The earliest arrival among the round's headings, and the first
    /// heading to arrive then.
    earliest: Option<(u32, usize)>,
}

impl Round {
    /// The round of `angles` from `state`, of steering with `BEARING`.
    #[inline(always)]
    fn new<const BEARING: bool>(
        state: &State,
        angles: &[f64],
        best_arrival: Option<u32>,
        horizon: u32,
    ) -> Round {
        let mut round = Round {
            len: angles.len(),
            angles: [0.0; LANES],
            rotations: [[0.0; 2]; LANES],
            headings: [[0.0; 2]; LANES],
            arrival: [0; LANES],
            nearest: [f64::INFINITY; LANES],
            lane: [LANES; LANES],
            ended: 0,
            last: best_arrival.map_or(horizon, |arrival| (arrival - 1).min(horizon)),
            arrived_before: best_arrival.is_some(),
            earliest: None,
        };
        for (h, &angle) in angles.iter().enumerate() {
            round.angles[h] = angle;
            let [cos, sin] = [angle.cos(), angle.sin()];
            round.rotations[h] = [cos, sin];
            round.headings[h] = [cos, sin];
            if BEARING {
                round.headings[h] = super::steered_heading(state, [cos, sin]);
            }
        }
        round
    }

    /// Records that `heading` arrived at `step`.
    fn arrive(&mut self, heading: usize, step: u32) {
        self.arrival[heading] = step;
        self.earliest = match self.earliest {
            Some((e, first)) if e < step || (e == step && first < heading) => Some((e, first)),
            _ => Some((step, heading)),
        };
    }

    /// The last step `heading` (not yet arrived) may fly: where another of
    /// the round arrived, at its step if that one comes after it in the
    /// round's order (a tie would be this one's), else the step before.
    /// The search alone flies its round in step and gives the same choice.
    fn last_for(&self, heading: usize) -> u32 {
        match self.earliest {
            Some((step, first)) => self.last.min(if first < heading { step - 1 } else { step }),
            None => self.last,
        }
    }

    /// Whether a heading has arrived, before the round or in it.
    fn arrived(&self) -> bool {
        self.arrived_before || self.earliest.is_some()
    }
}

/// A flight waiting for a lane: heading `heading` of the round of search
/// `search`.
#[derive(Clone, Copy)]
struct Flight {
    search: usize,
    heading: usize,
}

/// [`LANES`] lanes, each flying one heading of one search, with the
/// search's swirl and its own step count.
struct Pool {
    x: [f64; LANES],
    y: [f64; LANES],
    vx: [f64; LANES],
    vy: [f64; LANES],
    ux: [f64; LANES],
    uy: [f64; LANES],
    /// Steering's rotations from the goal's bearing `(cos φ, sin φ)`.
    rx: [f64; LANES],
    ry: [f64; LANES],
    b: [f64; LANES],
    x0: [f64; LANES],
    y0: [f64; LANES],
    /// Steps flown.
    step: [u32; LANES],
    /// The nearest squared distance so far, and the arrival step (0: none).
    nearest: [f64; LANES],
    arrival: [u32; LANES],
    /// Whether the lane's flight goes on, and the flight it holds (until
    /// its end is recorded, [`Pool::end_flights`]).
    busy: [bool; LANES],
    flight: [Option<Flight>; LANES],
    /// The last step each lane's flight may fly, as its round stood when
    /// these steps began (see [`Pool::fly_a_while`]).
    last: [u32; LANES],
    /// The arrival test's squared threshold, `Δ` and `k_f` (the same for
    /// every search of a batch).
    threshold: f64,
    dt: f64,
    friction: f64,
}

impl Pool {
    fn new() -> Pool {
        // A lane that has not flown yet steps a null swirl from (1, 1), away
        // from its centre (where every lane would take the slow path of
        // `swirls_at`).
        Pool {
            x: [1.0; LANES],
            y: [1.0; LANES],
            vx: [0.0; LANES],
            vy: [0.0; LANES],
            ux: [0.0; LANES],
            uy: [0.0; LANES],
            rx: [0.0; LANES],
            ry: [0.0; LANES],
            b: [0.0; LANES],
            x0: [0.0; LANES],
            y0: [0.0; LANES],
            step: [0; LANES],
            nearest: [f64::INFINITY; LANES],
            arrival: [0; LANES],
            busy: [false; LANES],
            flight: [None; LANES],
            last: [0; LANES],
            threshold: 0.0,
            dt: 0.0,
            friction: 0.0,
        }
    }

    /// Gives every free lane the next waiting flight, if any.
    #[inline(always)]
    fn fill(&mut self, waiting: &mut Vec<Flight>, searches: &mut [Search<'_>]) {
        for lane in 0..LANES {
            if self.flight[lane].is_some() {
                continue;
            }
            let Some(flight) = waiting.pop() else {
                continue;
            };
            let s = &mut searches[flight.search];
            s.round.lane[flight.heading] = lane;
            let state = s.search.state;
            [self.ux[lane], self.uy[lane]] = s.round.headings[flight.heading];
            [self.rx[lane], self.ry[lane]] = s.round.rotations[flight.heading];
            (self.x[lane], self.y[lane]) = (state.x, state.y);
            (self.vx[lane], self.vy[lane]) = (state.vx, state.vy);
            [self.b[lane], self.x0[lane], self.y0[lane]] = s.swirl;
            self.step[lane] = 0;
            self.nearest[lane] = f64::INFINITY;
            self.arrival[lane] = 0;
            self.busy[lane] = true;
            self.flight[lane] = Some(flight);
            self.last[lane] = s.round.last_for(flight.heading);
            let Vehicle { dt, friction } = *s.search.vehicle;
            self.threshold = s.search.threshold;
            (self.dt, self.friction) = (dt, friction);
        }
    }

    /// [`STOP_CHECK_EVERY`] steps of every lane (fewer where none is left
    /// flying): eq. (1), then the busy lanes' nearest approach and arrival,
    /// as `HeadingSearch::fly_side_by_side` does, each lane stopping after
    /// its last step; with `BEARING`, each step's heading worked out from
    /// the position first, as the search alone does. Flights start together at multiples of
    /// [`STOP_CHECK_EVERY`] steps, so the stopping rule sees them all at
    /// once, at the steps where the search alone checks them.
    ///
    /// Where a flight of the same search arrives in these steps, the last
    /// step of the others is not lowered until they end: a flight past it
    /// arrives later than that one or ties with it after it in the round's
    /// order, or does not arrive, and so is not kept either way.
    #[inline(always)]
    fn fly_a_while<const BEARING: bool>(&mut self) {
        let (dt, friction, threshold) = (self.dt, self.friction, self.threshold);
        // Locals, which the compiler keeps in registers, written back after.
        let (mut x, mut y, mut vx, mut vy) = (self.x, self.y, self.vx, self.vy);
        let (mut ux, mut uy, rx, ry) = (self.ux, self.uy, self.rx, self.ry);
        let (b, x0, y0) = (self.b, self.x0, self.y0);
        let (mut dx, mut dy) = ([0.0; LANES], [0.0; LANES]);
        let (mut step, mut nearest, mut arrival) = (self.step, self.nearest, self.arrival);
        let (mut busy, last) = (self.busy, self.last);
        for _ in 0..STOP_CHECK_EVERY {
            for i in 0..LANES {
                busy[i] &= step[i] < last[i];
            }
            if !busy.contains(&true) {
                break;
            }
            if BEARING {
                // At a flight's first step, from its start: the heading its
                // round holds, bit for bit.
                super::bearing_headings(&x, &y, [&rx, &ry], [&mut ux, &mut uy]);
            }
            swirls_at(&b, &x0, &y0, &x, &y, &mut dx, &mut dy);
            let flights = Flights {
                state: [&mut x, &mut y, &mut vx, &mut vy],
                push: [&ux, &uy, &dx, &dy],
                flying: &mut busy,
                steps: &mut step,
                nearest: &mut nearest,
                arrival: &mut arrival,
            };
            flights.step(dt, friction, threshold);
        }
        (self.x, self.y, self.vx, self.vy) = (x, y, vx, vy);
        (self.ux, self.uy) = (ux, uy);
        (self.step, self.nearest, self.arrival, self.busy) = (step, nearest, arrival, busy);
    }

    /// Records the flights that arrived, reached their cut-off or their
    /// horizon, or are hopeless, and frees their lanes; a search whose
    /// round has ended keeps its best and queues its next round.
    #[inline(always)]
    fn end_flights<const BEARING: bool>(
        &mut self,
        searches: &mut [Search<'_>],
        waiting: &mut Vec<Flight>,
        falls: &[[f64; 2]],
    ) {
        // Arrivals first: they cut off the other flights of their search.
        for lane in 0..LANES {
            if let Some(flight) = self.flight[lane]
                && self.arrival[lane] > 0
            {
                searches[flight.search]
                    .round
                    .arrive(flight.heading, self.arrival[lane]);
            }
        }
        // Which flights fly on, as the search alone decides: no step past
        // the last one that could be kept; and every `STOP_CHECK_EVERY`
        // steps (where every flight still flying is now), the stopping
        // rule, its bounds for all lanes at once.
        let mut flies = [false; LANES];
        let mut check = [false; LANES];
        let mut fall = [[0.0, 0.0]; LANES];
        let mut peak = [0.0; LANES];
        let mut rival = [0.0; LANES];
        let mut arrived = [false; LANES];
        let mut shared = None;
        for lane in 0..LANES {
            let Some(flight) = self.flight[lane] else {
                continue;
            };
            let s = &searches[flight.search];
            let step = self.step[lane];
            let last = s.round.last_for(flight.heading);
            flies[lane] = self.busy[lane] && step < last;
            let Some(bound) = s.search.bound else {
                continue;
            };
            if !flies[lane] || !step.is_multiple_of(STOP_CHECK_EVERY) {
                continue;
            }
            check[lane] = true;
            shared = Some(bound);
            (fall[lane], peak[lane]) = (falls[last.saturating_sub(step) as usize], bound.peak);
            // The least nearest approach of the round's other headings so
            // far (in flight: its lane's value), the square root of the
            // least taken once (it is monotone).
            let round = &s.round;
            let mut others = f64::INFINITY;
            for (h, (&recorded, &l)) in round.nearest.iter().zip(&round.lane).enumerate() {
                if h != flight.heading {
                    others = others.min(if l < LANES { self.nearest[l] } else { recorded });
                }
            }
            let own = self.nearest[lane].sqrt();
            rival[lane] = s.search.best.nearest.min(own).min(others.sqrt());
            arrived[lane] = s.round.arrived();
        }
        if let Some(bound) = shared {
            let mut floor = [0.0; LANES];
            for i in 0..LANES {
                let bound = super::SpeedBound {
                    peak: peak[i],
                    ..bound
                };
                let (p, v, u) = (
                    [self.x[i], self.y[i]],
                    [self.vx[i], self.vy[i]],
                    [self.ux[i], self.uy[i]],
                );
                floor[i] = if BEARING {
                    bound.nearest_ahead_any_heading(p, v, fall[i])
                } else {
                    bound.nearest_ahead(p, v, u, fall[i])
                };
            }
            for lane in 0..LANES {
                if let Some(flight) = self.flight[lane]
                    && check[lane]
                {
                    let s = &searches[flight.search].search;
                    flies[lane] = !s.hopeless(floor[lane], rival[lane], arrived[lane]);
                }
            }
        }
        for (lane, &flies) in flies.iter().enumerate() {
            let Some(flight) = self.flight[lane] else {
                continue;
            };
            if flies {
                continue;
            }
            // The flight ends: its findings go to its round.
            self.busy[lane] = false;
            self.flight[lane] = None;
            let s = &mut searches[flight.search];
            // (An arrival is already recorded, above.)
            s.round.nearest[flight.heading] = self.nearest[lane];
            s.round.lane[flight.heading] = LANES;
            s.round.ended += 1;
            if s.round.ended == s.round.len {
                end_round::<BEARING>(s, flight.search, waiting);
            }
        }
    }
}

/// A search's round has ended: its headings are kept or not, in order, as
/// `HeadingSearch::fly` keeps them, and the next round (if any) waits for
/// lanes, before every flight already waiting.
fn end_round<const BEARING: bool>(s: &mut Search<'_>, index: usize, waiting: &mut Vec<Flight>) {
    let round = &s.round;
    for h in 0..round.len {
        let (angle, heading) = (round.angles[h], round.headings[h]);
        s.search
            .keep(angle, heading, round.arrival[h], round.nearest[h]);
    }
    if s.rounds_left == 0 {
        return;
    }
    s.rounds_left -= 1;
    s.spacing *= 0.5;
    let centre = s.search.best.angle;
    let angles = [centre - s.spacing, centre + s.spacing];
    let (state, arrival, horizon) = (s.search.state, s.search.best.arrival, s.search.horizon);
    s.round = Round::new::<BEARING>(state, &angles, arrival, horizon);
    waiting.push(Flight {
        search: index,
        heading: 1,
    });
    waiting.push(Flight {
        search: index,
        heading: 0,
    });
}

/// The swirl `(b[i], x0[i], y0[i])` at `(x[i], y[i])` into `(dx[i], dy[i])`,
/// bit for bit as [`Field::at`]: the common formula in a loop that
/// vectorises, and [`Field::at`] itself for a lane within about 1e-154 of
/// its centre (where the formula would give NaN).
#[inline(always)]
fn swirls_at<const N: usize>(
    b: &[f64; N],
    x0: &[f64; N],
    y0: &[f64; N],
    x: &[f64; N],
    y: &[f64; N],
    dx: &mut [f64; N],
    dy: &mut [f64; N],
) {
    let mut tiny = false;
    for i in 0..N {
        let (ex, ey) = (x[i] - x0[i], y[i] - y0[i]);
        let squared = ex * ex + ey * ey;
        tiny |= squared < f64::MIN_POSITIVE;
        let r = squared.sqrt();
        dx[i] = b[i] * ey / r;
        dy[i] = -b[i] * ex / r;
    }
    if tiny {
        for i in 0..N {
            let swirl = Field::Swirl {
                b: b[i],
                x0: x0[i],
                y0: y0[i],
            };
            [dx[i], dy[i]] = swirl.at(x[i], y[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intercept::tests::random_state;
    use crate::search::{
        earliest_refined_heading_under, earliest_refined_turning_under, search_flown, turning_kept,
    };
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn many_searches_choose_what_each_alone_would() {
        // Batches of every size up to three rounds of groups and a part,
        // swirls strong and weak, some starts at a swirl's very centre and
        // some within the goal's reach; horizons that many do not arrive
        // within: each search's best the same as its search alone, bit for
        // bit, of constant headings and of steering, and the plan kept of
        // the two the turning search's alone.
        let vehicle = Vehicle::default();
        let mut rng = ChaCha8Rng::seed_from_u64(43);
        let (mut arrived, mut missed) = (0, 0);
        let (mut plans, mut steered) = (Vec::new(), Vec::new());
        let mut turned = 0;
        for batch in 0..60 {
            let horizon = [202, 60, 25][batch % 3];
            let cases: Vec<SwirlCase> = (0..1 + batch % 20)
                .map(|k| {
                    let state = random_state(&mut rng, 14.0, 2.5);
                    let (x0, y0) = if k % 7 == 3 {
                        (state.x, state.y)
                    } else {
                        (rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0))
                    };
                    (state, [rng.random_range(-1.3..1.3), x0, y0])
                })
                .collect();
            let search = earliest_refined_headings_under_swirls;
            search(&cases, &vehicle, 1.0, (8, 3), horizon, false, &mut plans);
            assert_eq!(plans.len(), cases.len());
            search(&cases, &vehicle, 1.0, (8, 3), horizon, true, &mut steered);
            assert_eq!(steered.len(), cases.len());
            for (k, &(state, [b, x0, y0])) in cases.iter().enumerate() {
                let (plan, turn) = (plans[k], steered[k]);
                let swirl = Field::Swirl { b, x0, y0 };
                let angles = super::super::Angles::Refined(8, 3);
                // The whole best, its nearest approach too (the turning
                // plan's choice reads it).
                let alone = search_flown(&state, &swirl, &vehicle, 1.0, angles, horizon, false);
                assert_eq!(
                    plan, alone,
                    "batch {batch}, case {k}: {swirl:?} from {state:?}"
                );
                let alone = search_flown(&state, &swirl, &vehicle, 1.0, angles, horizon, true);
                assert_eq!(turn, alone, "batch {batch}, case {k}: steering");
                let flown =
                    earliest_refined_heading_under(&state, &swirl, &vehicle, 1.0, 8, 3, horizon);
                assert_eq!((plan.heading, plan.arrival), flown);
                let turns =
                    earliest_refined_turning_under(&state, &swirl, &vehicle, 1.0, 8, 3, horizon);
                let (kept, _) = turning_kept(plan, turn);
                assert_eq!(
                    (kept.heading, kept.arrival),
                    turns,
                    "batch {batch}, case {k}"
                );
                turned += usize::from(kept == turn && turn != plan);
                if plan.arrival.is_some() {
                    arrived += 1
                } else {
                    missed += 1
                }
            }
        }
        assert!(
            arrived > 100 && missed > 50 && turned > 50,
            "{arrived} arrived, {missed} did not, {turned} turned"
        );
    }
}
