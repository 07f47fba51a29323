//! What the swirl-identifying controller's plan costs: the refined search
//! of 14 constant headings ([`dynamics::earliest_refined_heading_under`],
//! 8 headings refined 3 times, horizon 202) from random states under
//! random swirls, against the same search under the same swirl given as a
//! closure ([`dynamics::earliest_refined_heading`]: the field evaluated one
//! position at a time, and no heading stopped before the best arrival so
//! far or the horizon), which chooses the same headings bit for bit
//! (checked here too).
//!
//! Run with `cargo bench -p dynamics --bench plan`. The two searches run in
//! turn over the same cases; the figures are medians over the turns.
//! `PLAN_BENCH_REPEATS` sets the number of turns (default 9).

use std::time::Instant;

use disturbances::Field;
use dynamics::{State, Vehicle, earliest_refined_heading, earliest_refined_heading_under};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A start and the swirl it is planned under.
type Case = (State, Field);

/// A plan from a case: the heading and its arrival.
type Search<'a> = &'a dyn Fn(&Case) -> ([f64; 2], Option<u32>);

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() {
    let turns: usize = std::env::var("PLAN_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(9);
    let vehicle = Vehicle::default();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // Swirls as strong as the nature of robust training pushes (0.5) and a
    // little more, centred anywhere in the arena; starts as the
    // environment draws them, a little wider.
    let cases: Vec<Case> = (0..5000)
        .map(|_| {
            let swirl = Field::Swirl {
                b: rng.random_range(-0.6..0.6),
                x0: rng.random_range(-8.0..8.0),
                y0: rng.random_range(-8.0..8.0),
            };
            let state = State {
                x: rng.random_range(-10.0..10.0),
                y: rng.random_range(-10.0..10.0),
                vx: rng.random_range(-2.0..2.0),
                vy: rng.random_range(-2.0..2.0),
            };
            (state, swirl)
        })
        .collect();
    let (coarse, refinements) = (
        dynamics::IDENTIFIED_HEADINGS,
        dynamics::IDENTIFIED_REFINEMENTS,
    );
    let under = |(state, swirl): &Case| {
        earliest_refined_heading_under(state, swirl, &vehicle, 1.0, coarse, refinements, 202)
    };
    let closure = |(state, swirl): &Case| {
        let at = |x, y| swirl.at(x, y);
        earliest_refined_heading(state, at, &vehicle, 1.0, coarse, refinements, 202)
    };
    for case in &cases {
        assert_eq!(under(case), closure(case), "{case:?}");
    }
    let time = |search: Search<'_>| {
        let start = Instant::now();
        let arrivals = cases.iter().filter(|case| search(case).1.is_some()).count();
        std::hint::black_box(arrivals);
        start.elapsed().as_secs_f64() / cases.len() as f64 * 1e6
    };
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    for _ in 0..turns {
        fast.push(time(&under));
        slow.push(time(&closure));
    }
    let (fast, slow) = (median(fast), median(slow));
    println!(
        "plan of the swirl-identifying controller, {} cases",
        cases.len()
    );
    println!("  under the Field (lanes, hopeless headings stopped): {fast:.2} µs");
    println!("  under a closure (one position at a time, none stopped early): {slow:.2} µs");
    println!("  ratio: {:.2}× faster", slow / fast);
}
