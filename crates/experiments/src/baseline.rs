//! The baseline row of Table 1: the paper's baseline evaluated under a list of
//! disturbances, and its tables.

use std::fmt::Write as _;

use disturbances::Field;
use dynamics::EnvConfig;

use std::path::Path;

use crate::eval::{Baseline, EvalSummary, PAPER_GAMMA, evaluate_streaming};
use crate::files::{EpisodeWriter, NamedField, file_name_for};
use crate::starts::Starts;

/// The baseline's discounted mean and std on the paper's test starts, as
/// REFERENCE.md gives them (reproduced from the authors' simulator), and as
/// the paper's Table 1 prints them.
pub const PAPER_BASELINE: [(&str, &str, &str); 4] = [
    ("swirl", "-79.117 ± 25.15", "-79.11 ± 25.2"),
    ("current_v", "-68.897 ± 23.61", "-68.90 ± 23.6"),
    ("current_h", "-69.043 ± 24.92", "-69.04 ± 24.9"),
    ("constant", "-59.072 ± 17.58", "-59.07 ± 17.6"),
];

/// The baseline under one disturbance.
#[derive(Debug, Clone)]
pub struct BaselineRow {
    /// The disturbance's label.
    pub label: String,
    /// The summary of its episodes.
    pub summary: EvalSummary,
    /// The reference values (REFERENCE.md's, the paper's Table 1) when they
    /// apply: the paper's field, on the paper's test starts.
    pub reference: Option<(&'static str, &'static str)>,
}

/// Evaluates the baseline from `starts` under each of `fields` (the authors'
/// environment otherwise), with the paper's discount, in bounded memory
/// ([`evaluate_streaming`]); with `episodes_dir`, every episode goes to
/// `<dir>/baseline_<label>.csv` as it ends.
pub fn baseline_rows(
    starts: &Starts,
    fields: &[NamedField],
    episodes_dir: Option<&Path>,
) -> Result<Vec<BaselineRow>, String> {
    let paper_starts = starts.are_paper_test_starts();
    fields
        .iter()
        .map(|named| {
            let config = EnvConfig::with_disturbance(named.field.clone());
            let mut writer = episodes_dir
                .map(|dir| {
                    EpisodeWriter::create(
                        &dir.join(format!("baseline_{}.csv", file_name_for(&named.label))),
                    )
                })
                .transpose()?;
            let outcomes = evaluate_streaming(&mut Baseline, starts, &config, |episode| {
                writer.as_mut().map_or(Ok(()), |w| w.write(episode))
            })?;
            if let Some(writer) = writer {
                writer.finish()?;
            }
            let reference = PAPER_BASELINE
                .iter()
                .find(|(name, _, _)| {
                    paper_starts && Field::named(name).is_ok_and(|paper| paper == named.field)
                })
                .map(|(_, reference, paper)| (*reference, *paper));
            Ok(BaselineRow {
                label: named.label.clone(),
                summary: outcomes.summary(),
                reference,
            })
        })
        .collect()
}

/// `mean ± std` with the digits REFERENCE.md shows (3 and 2).
pub fn format_discounted(summary: &EvalSummary) -> String {
    format!(
        "{:.3} ± {:.2}",
        summary.discounted.mean, summary.discounted.std
    )
}

/// The rows as a Markdown table, with the reference values beside ours
/// where they apply (the paper's fields on its test starts; the columns are
/// left out when no row has them). `starts_label` says which starts were
/// used.
pub fn baseline_markdown(rows: &[BaselineRow], starts_label: &str) -> String {
    let mut text = String::new();
    writeln!(text, "Baseline θ = atan2(−y, −x) on {starts_label}; discounted return γ = {PAPER_GAMMA}, mean ± population std.\n").unwrap();
    let references = rows.iter().any(|row| row.reference.is_some());
    if references {
        text.push_str("| disturbance | discounted | reference | paper's Table 1 | undiscounted | reached goal |\n");
        text.push_str("|---|---|---|---|---|---|\n");
    } else {
        text.push_str("| disturbance | discounted | undiscounted | reached goal |\n");
        text.push_str("|---|---|---|---|\n");
    }
    for row in rows {
        let s = &row.summary;
        let columns = match (references, row.reference) {
            (false, _) => String::new(),
            (true, Some((reference, paper))) => format!(" {reference} | {paper} |"),
            (true, None) => " | |".to_owned(),
        };
        writeln!(
            text,
            "| {} | {} |{columns} {:.2} ± {:.2} | {:.0} % |",
            row.label,
            format_discounted(s),
            s.undiscounted.mean,
            s.undiscounted.std,
            100.0 * s.success_rate,
        )
        .unwrap();
    }
    text
}

/// The rows as CSV, full precision.
pub fn baseline_csv(rows: &[BaselineRow]) -> String {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer
        .write_record([
            "disturbance",
            "episodes",
            "discounted_mean",
            "discounted_std",
            "undiscounted_mean",
            "undiscounted_std",
            "success_rate",
            "mean_length",
        ])
        .expect("writing to memory");
    for row in rows {
        let s = &row.summary;
        writer
            .write_record([
                row.label.clone(),
                s.episodes.to_string(),
                format!("{:?}", s.discounted.mean),
                format!("{:?}", s.discounted.std),
                format!("{:?}", s.undiscounted.mean),
                format!("{:?}", s.undiscounted.std),
                format!("{:?}", s.success_rate),
                format!("{:?}", s.mean_length),
            ])
            .expect("writing to memory");
    }
    String::from_utf8(writer.into_inner().expect("writing to memory")).expect("CSV is UTF-8")
}
