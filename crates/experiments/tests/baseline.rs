//! The baseline row of the paper's Table 1, which any correct simulator
//! reproduces to every digit the reference shows.

use disturbances::{Field, PAPER_DISTURBANCES};
use dynamics::EnvConfig;
use experiments::{Baseline, EvalSummary, PAPER_GAMMA, evaluate, paper_test_starts};

fn baseline_summary(disturbance: &str) -> EvalSummary {
    let config = EnvConfig::with_disturbance(Field::named(disturbance).unwrap());
    EvalSummary::of(&evaluate(&mut Baseline, &paper_test_starts(), &config, PAPER_GAMMA).unwrap())
}

#[test]
fn baseline_row_of_table_1_to_every_digit_shown() {
    // REFERENCE.md: discounted return (γ = 0.9999), mean ± population std over
    // the authors' 100 test starts.
    let expected = [
        ("swirl", "-79.117 ± 25.15"),
        ("current_v", "-68.897 ± 23.61"),
        ("current_h", "-69.043 ± 24.92"),
        ("constant", "-59.072 ± 17.58"),
    ];
    assert_eq!(PAPER_DISTURBANCES, expected.map(|(name, _)| name));
    for (disturbance, row) in expected {
        let summary = baseline_summary(disturbance);
        let got = format!(
            "{:.3} ± {:.2}",
            summary.discounted.mean, summary.discounted.std
        );
        assert_eq!(got, row, "baseline under {disturbance}");
    }
}

#[test]
fn baseline_undiscounted_means_and_arrivals_match_the_authors_results() {
    // REFERENCE.md's last table: the baseline's undiscounted mean and the share
    // of episodes that reach the goal, as the authors' stored results show.
    // Those results hold only episode lengths, so the share counts episodes
    // shorter than 101 steps; an arrival on the 101st (last) step is a goal
    // reached (`terminated`) for us and indistinguishable from a time-out for
    // them. The last column counts those last-step arrivals.
    let expected = [
        ("swirl", "-79.5", 63, 1),
        ("current_v", "-69.2", 83, 0),
        ("current_h", "-69.3", 80, 3),
        ("constant", "-59.3", 100, 0),
    ];
    for (disturbance, mean, shorter_than_101, arrived_on_last_step) in expected {
        let config = EnvConfig::with_disturbance(Field::named(disturbance).unwrap());
        let episodes = evaluate(&mut Baseline, &paper_test_starts(), &config, PAPER_GAMMA).unwrap();
        let summary = EvalSummary::of(&episodes);
        assert_eq!(
            format!("{:.1}", summary.undiscounted.mean),
            mean,
            "{disturbance}"
        );
        let short = episodes.iter().filter(|e| e.length < 101).count();
        assert_eq!(short, shorter_than_101, "{disturbance}");
        assert!(
            episodes
                .iter()
                .filter(|e| e.length < 101)
                .all(|e| e.reached)
        );
        let last_step = episodes
            .iter()
            .filter(|e| e.reached && e.length == 101)
            .count();
        assert_eq!(last_step, arrived_on_last_step, "{disturbance}");
        let reached = (shorter_than_101 + arrived_on_last_step) as f64 / 100.0;
        assert_eq!(summary.success_rate, reached, "{disturbance}");
    }
}
