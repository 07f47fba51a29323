//! The baseline row of Table 1: the paper's baseline evaluated under a list of
//! disturbances, and its tables.

use std::fmt::Write as _;

use disturbances::Field;
use dynamics::EnvConfig;

use std::path::Path;

use crate::eval::{Baseline, EvalSummary, PAPER_GAMMA, evaluate_streaming};
use crate::files::{EpisodeWriter, NamedField, check_writable, file_name_for};
use crate::starts::Starts;
use crate::tables::markdown_cell;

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

/// The file [`baseline_rows`] writes the episodes under the field labelled
/// `label` to: `<dir>/baseline_<label as a file name>.csv`.
pub fn baseline_episodes_file(dir: &Path, label: &str) -> std::path::PathBuf {
    dir.join(format!("baseline_{}.csv", file_name_for(label)))
}

/// Evaluates the baseline from `starts` under each of `fields` (the authors'
/// environment otherwise), with the paper's discount, in bounded memory
/// ([`evaluate_streaming`]); with `episodes_dir`, every episode goes to
/// `<dir>/baseline_<label>.csv` as it ends (the label as a file name:
/// anything but letters, digits, `-` and `_` made `_`). Before any work, two
/// fields whose files would have one name are refused, naming both, and
/// every file is checked writable.
pub fn baseline_rows(
    starts: &Starts,
    fields: &[NamedField],
    episodes_dir: Option<&Path>,
) -> Result<Vec<BaselineRow>, String> {
    if let Some(dir) = episodes_dir {
        for (i, named) in fields.iter().enumerate() {
            let path = baseline_episodes_file(dir, &named.label);
            if let Some(earlier) = fields[..i]
                .iter()
                .find(|earlier| baseline_episodes_file(dir, &earlier.label) == path)
            {
                return Err(format!(
                    "disturbances `{}` and `{}` would both write their episodes to {}: give each its own name",
                    earlier.label,
                    named.label,
                    path.display()
                ));
            }
            check_writable(&path)?;
        }
    }
    let paper_starts = starts.are_paper_test_starts();
    fields
        .iter()
        .map(|named| {
            let config = EnvConfig::with_disturbance(named.field.clone());
            let mut writer = episodes_dir
                .map(|dir| EpisodeWriter::create(&baseline_episodes_file(dir, &named.label)))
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
            markdown_cell(&row.label),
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

#[cfg(test)]
mod tests {
    use super::*;

    use crate::eval::Outcomes;
    use crate::temp_dir::TempDir;

    #[test]
    fn a_label_with_a_pipe_keeps_its_row_whole() {
        let row = BaselineRow {
            label: "a|b".into(),
            summary: Outcomes {
                lengths: vec![10, 20],
                reached: vec![true, true],
            }
            .summary(),
            reference: None,
        };
        let text = baseline_markdown(&[row], "two starts");
        let line = text.lines().find(|l| l.contains("a\\|b")).expect("escaped");
        // Four cells: five bars, the escaped one aside.
        assert_eq!(line.replace("\\|", "").matches('|').count(), 5, "{line}");
    }

    #[test]
    fn two_fields_writing_one_episodes_file_are_refused_before_any_work() {
        let dir = TempDir::new("experiments-baseline-twice");
        let field = |label: &str| NamedField {
            label: label.into(),
            field: disturbances::Field::Zero,
        };
        let starts: Starts = crate::paper_test_starts().into();
        let err = baseline_rows(
            &starts,
            &[field("my field"), field("swirl"), field("my_field")],
            Some(&dir),
        )
        .unwrap_err();
        assert!(
            err.starts_with("disturbances `my field` and `my_field` would both write")
                && err.contains("baseline_my_field.csv"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "a file was written"
        );
    }
}
