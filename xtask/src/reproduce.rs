//! `cargo xtask reproduce`: the paper's results, regenerated into `results/`.
//!
//! For now this is the baseline row of Table 1 on the paper's test starts;
//! the learned methods join it as their crates land.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use disturbances::PAPER_DISTURBANCES;
use experiments::{
    baseline_csv, baseline_markdown, baseline_rows, paper_test_starts, resolve_disturbance,
    write_atomic,
};

/// Reproduce the paper's results (for now: the baseline row of Table 1).
#[derive(clap::Args)]
pub struct Reproduce {
    /// Where to write the results.
    #[arg(long, value_name = "DIR", default_value = "results/quick")]
    out: PathBuf,
    /// Regenerate the results in memory and fail if the files under `--out`
    /// differ from them, instead of writing.
    #[arg(long)]
    check: bool,
}

impl Reproduce {
    pub fn run(self) -> Result<()> {
        let fields = PAPER_DISTURBANCES
            .iter()
            .map(|name| resolve_disturbance(name).map_err(anyhow::Error::msg))
            .collect::<Result<Vec<_>>>()?;
        let rows = baseline_rows(&paper_test_starts(), &fields);
        let markdown = format!(
            "# Baseline row of Table 1\n\nMade by `cargo xtask reproduce`.\n\n{}",
            baseline_markdown(&rows, "the paper's 100 test starts")
        );
        print!("{markdown}");
        let outputs = [
            ("baseline.md", markdown),
            ("baseline.csv", baseline_csv(&rows)),
        ];
        let mut stale = Vec::new();
        for (name, contents) in outputs {
            let path = self.out.join(name);
            if self.check {
                if !same_contents(&path, &contents) {
                    stale.push(path.display().to_string());
                }
            } else {
                write_atomic(&path, contents.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?;
                println!("wrote {}", path.display());
            }
        }
        if !stale.is_empty() {
            bail!(
                "committed results differ from a fresh run: {} (run `cargo xtask reproduce` and commit)",
                stale.join(", ")
            );
        }
        Ok(())
    }
}

fn same_contents(path: &Path, contents: &str) -> bool {
    std::fs::read_to_string(path).is_ok_and(|existing| existing == contents)
}
