//! `cargo xtask baseline`: the baseline's row of Table 1 on any starts and fields.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use disturbances::PAPER_DISTURBANCES;
use experiments::{
    EVAL_CHUNK, NamedField, Starts, baseline_episodes_file, baseline_markdown, baseline_rows,
    check_not_an_input, paper_test_starts, resolve_disturbance,
};

/// Evaluate the baseline on test starts under one or more disturbances.
#[derive(clap::Args)]
pub struct Baseline {
    /// A CSV of start states with the header `x,y,vx,vy` [default: the paper's 100 test starts].
    #[arg(long, value_name = "FILE")]
    starts: Option<PathBuf>,
    /// A disturbance: swirl, current_v, current_h, constant, zero, or a TOML
    /// file describing a field. Repeat for several [default: the paper's four].
    #[arg(long, value_name = "NAME_OR_TOML", value_parser = crate::disturbance_argument())]
    disturbance: Vec<String>,
    /// Also write every episode (start, length, arrival, returns) as CSV files
    /// into this directory, one per disturbance: `baseline_<label>.csv`
    /// (the label as a file name). Never over an input, nor two
    /// disturbances into one file.
    #[arg(long, value_name = "DIR")]
    episodes: Option<PathBuf>,
}

/// The starts of `--starts FILE`, or the paper's test starts, with how
/// tables call them.
pub fn starts_or_paper(path: Option<&std::path::Path>) -> Result<(Vec<dynamics::State>, String)> {
    match starts_holding(path, usize::MAX)? {
        (Starts::List(starts), label) => Ok((starts, label)),
        (Starts::File { .. }, _) => unreachable!("a file of any length is held"),
    }
}

/// As [`starts_or_paper`], for commands that stream their episodes: a
/// file of more than [`EVAL_CHUNK`] starts is checked whole, then read
/// chunk by chunk as it is evaluated, never held.
pub fn streamed_starts_or_paper(path: Option<&std::path::Path>) -> Result<(Starts, String)> {
    starts_holding(path, EVAL_CHUNK)
}

/// The starts of `path` (held in memory up to `hold` of them), or the
/// paper's test starts, with how tables call them.
fn starts_holding(path: Option<&std::path::Path>, hold: usize) -> Result<(Starts, String)> {
    Ok(match path {
        Some(path) => (
            Starts::open(path, hold)?,
            format!("the starts of {}", path.display()),
        ),
        None => (
            paper_test_starts().into(),
            "the paper's 100 test starts".to_owned(),
        ),
    })
}

impl Baseline {
    pub fn run(self) -> Result<()> {
        let arguments: Vec<String> = if self.disturbance.is_empty() {
            PAPER_DISTURBANCES
                .iter()
                .map(|name| name.to_string())
                .collect()
        } else {
            self.disturbance.clone()
        };
        let fields = arguments
            .iter()
            .map(|argument| resolve_disturbance(argument).map_err(anyhow::Error::msg))
            .collect::<Result<Vec<_>>>()?;
        if let Some(dir) = &self.episodes {
            self.check_episodes(dir, &arguments, &fields)?;
        }
        let (starts, starts_label) = streamed_starts_or_paper(self.starts.as_deref())?;
        let rows = baseline_rows(&starts, &fields, self.episodes.as_deref())
            .map_err(anyhow::Error::msg)?;
        out!("{}", baseline_markdown(&rows, &starts_label))?;
        if let Some(dir) = &self.episodes {
            outln!(
                "wrote the episodes of each disturbance into {}",
                dir.display()
            )?;
        }
        Ok(())
    }

    /// Refuses, before any work, an episodes file in `dir` that would
    /// replace one of the command's inputs (the starts, a disturbance's
    /// file) or another disturbance's episodes, naming both.
    fn check_episodes(
        &self,
        dir: &Path,
        arguments: &[String],
        fields: &[NamedField],
    ) -> Result<()> {
        let mut inputs: Vec<&Path> = arguments.iter().map(Path::new).collect();
        inputs.extend(self.starts.as_deref());
        let files: Vec<PathBuf> = fields
            .iter()
            .map(|named| baseline_episodes_file(dir, &named.label))
            .collect();
        for (i, file) in files.iter().enumerate() {
            if let Some(earlier) = files[..i].iter().position(|f| f == file) {
                bail!(
                    "--disturbance {} and --disturbance {} would both write their episodes to {}: give one of them another name",
                    arguments[earlier],
                    arguments[i],
                    file.display()
                );
            }
            check_not_an_input(file, "--episodes", &inputs).map_err(anyhow::Error::msg)?;
        }
        Ok(())
    }
}
