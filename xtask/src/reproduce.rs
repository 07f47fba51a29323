//! `cargo xtask reproduce` and `cargo xtask table`: the sweep behind Table 1
//! and Figure 1, and the tables and figures made from its job results.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use experiments::{
    FolderLock, Job, JobStatus, Profile, ROBUSTNESS_FILES, SweepPaths, authors_res, job_status,
    jobs, read_job_result, render_results, run_sweep, shard, write_atomic,
};

/// The default profile: `configs/quick.toml`.
const DEFAULT_PROFILE: &str = "configs/quick.toml";

/// Run the sweep of a profile (training resumably, in parallel), then write
/// its tables and figures under results/<profile>/.
#[derive(clap::Args)]
pub struct Reproduce {
    /// The sweep profile (TOML).
    #[arg(long, value_name = "FILE", default_value = DEFAULT_PROFILE)]
    config: PathBuf,
    /// Start over: delete the jobs' results and run directories first
    /// (without --authors, the authors' agents' results too).
    #[arg(long)]
    fresh: bool,
    /// Run only the K-th of N slices of the job list (1-based), e.g. 3/10 for
    /// a cluster's job array; `cargo xtask table` then merges the shards.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Worker threads [default: the number of cores].
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Add the authors' released agents to the tables: their repository
    /// (a clone of jparras/robust_drl_navigation) or its res/ folder. Their
    /// rows stay in the profile's results once made.
    #[arg(long, value_name = "DIR")]
    authors: Option<PathBuf>,
}

/// Write the tables and figures of a profile from its job results.
#[derive(clap::Args)]
pub struct Table {
    /// The sweep profile (TOML).
    #[arg(long, value_name = "FILE", default_value = DEFAULT_PROFILE)]
    config: PathBuf,
    /// Regenerate in memory and fail if the files under results/<profile>/
    /// differ, instead of writing.
    #[arg(long)]
    check: bool,
}

/// Parses `K/N`.
fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let parsed = text
        .split_once('/')
        .and_then(|(k, n)| Some((k.parse::<usize>().ok()?, n.parse::<usize>().ok()?)));
    match parsed {
        Some((k, n)) if n >= 1 && (1..=n).contains(&k) => Ok((k, n)),
        _ => bail!("--shard must be K/N with 1 ≤ K ≤ N, got `{text}`"),
    }
}

impl Reproduce {
    pub fn run(self) -> Result<()> {
        let mut profile = Profile::from_file(&self.config).map_err(anyhow::Error::msg)?;
        let mut paths = SweepPaths::new(Path::new("."), &profile);
        if let Some(dir) = &self.authors {
            paths.authors = Some(authors_res(dir).map_err(anyhow::Error::msg)?);
        }
        // One sweep of a profile at a time (two would run each job twice),
        // but its shards, whose jobs are apart, side by side (a cluster's
        // array, docs/slurm.md).
        let what = format!("profile `{}`", profile.name);
        let _lock = match &self.shard {
            Some(_) => FolderLock::acquire_shared(&paths.results, &what),
            None => FolderLock::acquire(&paths.results, &what),
        }
        .map_err(anyhow::Error::msg)?;
        note_another_profile_file(&profile, &paths);
        if self.shard.is_none() {
            // The profile is ours alone: what a killed sweep left half
            // written goes (a job result's temporary was left for good, as
            // the job is not written again).
            experiments::remove_results_temporaries(&paths.results);
        }
        let shard_of = self.shard.as_deref().map(parse_shard).transpose()?;
        if self.fresh && self.authors.is_none() {
            // Starting over without the authors' files: their rows cannot be
            // made again, so they go with the rest; a shard's share of them
            // only (below), as the other shards may be reading theirs.
            let authors = authors_jobs(&profile);
            let mine = match shard_of {
                Some((k, n)) => shard(&authors, k, n),
                None => authors,
            };
            let removed = remove_results(&paths, &mine)?;
            if removed > 0 {
                note!(
                    "--fresh without --authors: removed the {removed} results of the authors' agents (run with --authors DIR to add them back)"
                );
            }
        }
        if self.authors.is_some() || has_authors_results(&paths, &profile) {
            profile.add_authors();
            profile.validate().map_err(|e| {
                // Their rows come with their results, unasked for: say how
                // to go without them.
                let without = if self.authors.is_none() {
                    format!(
                        " (their rows are added because {} holds their results: remove those `authors_*.json` files, or run with --fresh, to go on without them)",
                        paths.results.join("jobs").display()
                    )
                } else {
                    String::new()
                };
                anyhow::anyhow!(
                    "{}: with the authors' agents: {e}{without}",
                    self.config.display()
                )
            })?;
        }
        let all = jobs(&profile);
        let selected = match shard_of {
            Some((k, n)) => shard(&all, k, n),
            None => all.clone(),
        };
        let threads = crate::threads(self.threads)?;
        note!(
            "profile `{}`: {} jobs{} on {threads} threads",
            profile.name,
            selected.len(),
            self.shard
                .as_ref()
                .map_or(String::new(), |s| format!(" (shard {s} of {})", all.len()))
        );
        if !self.fresh {
            note_what_will_run(&paths, &profile, &selected)?;
        }
        let started = Instant::now();
        let failures = run_sweep(&paths, &profile, &selected, threads, self.fresh, self.quiet)
            .map_err(anyhow::Error::msg)?;
        note!("sweep took {:.0} s", started.elapsed().as_secs_f64());
        if !failures.is_empty() {
            for (job, err) in &failures {
                note!("job {job} failed: {err}");
            }
            bail!(
                "{} of {} jobs failed (above). A job stopped by a kill or a divergence keeps its last checkpoint, and running again resumes it; one refused for its settings or its files fails again until they are fixed",
                failures.len(),
                selected.len()
            );
        }
        if self.shard.is_some() {
            let missing = all
                .iter()
                .filter(|job| read_job_result(&paths, &profile, job).map_or(true, |r| r.is_none()))
                .count();
            if missing > 0 {
                note!(
                    "{missing} jobs of other shards have no current result yet (none, or a stale one): run `cargo xtask table` once their shards have run"
                );
                return Ok(());
            }
        }
        write_tables(&profile, &paths, false)
    }
}

impl Table {
    pub fn run(self) -> Result<()> {
        let mut profile = Profile::from_file(&self.config).map_err(anyhow::Error::msg)?;
        let paths = SweepPaths::new(Path::new("."), &profile);
        note_another_profile_file(&profile, &paths);
        if has_authors_results(&paths, &profile) {
            profile.add_authors();
        }
        let _lock = if self.check {
            None
        } else {
            let lock = FolderLock::acquire(&paths.results, &format!("profile `{}`", profile.name))
                .map_err(anyhow::Error::msg)?;
            experiments::remove_results_temporaries(&paths.results);
            Some(lock)
        };
        write_tables(&profile, &paths, self.check)
    }
}

/// Says how many of `jobs` will run, and why the stale ones will (without a
/// terminal's progress bar, nothing else says which were made again).
fn note_what_will_run(paths: &SweepPaths, profile: &Profile, jobs: &[Job]) -> Result<()> {
    let (mut missing, mut stale) = (0, Vec::new());
    for job in jobs {
        match job_status(paths, profile, job).map_err(anyhow::Error::msg)? {
            JobStatus::Current(_) => {}
            JobStatus::Missing => missing += 1,
            JobStatus::Stale(reason) => stale.push(reason),
        }
    }
    // Nothing stale, and none or all to run (all current, or a first run):
    // nothing to tell.
    if stale.is_empty() && (missing == 0 || missing == jobs.len()) {
        return Ok(());
    }
    const SHOWN: usize = 3;
    let mut lines: Vec<String> = stale
        .iter()
        .take(SHOWN)
        .map(|r| format!("\n  {r}"))
        .collect();
    if stale.len() > SHOWN {
        lines.push(format!("\n  and {} more", stale.len() - SHOWN));
    }
    note!(
        "{} of the {} jobs to run: {missing} without a result, {} whose result is stale{}",
        missing + stale.len(),
        jobs.len(),
        stale.len(),
        lines.concat()
    );
    Ok(())
}

/// Says so where the profile's results were made from another profile file
/// of the same `name` (their README names it): the two share the results,
/// each making again what the other made under other settings.
fn note_another_profile_file(profile: &Profile, paths: &SweepPaths) {
    const MARK: &str = "Made by `cargo xtask reproduce --config ";
    let Ok(readme) = std::fs::read_to_string(paths.results.join("README.md")) else {
        return;
    };
    let made = readme
        .find(MARK)
        .map(|at| &readme[at + MARK.len()..])
        .and_then(|rest| rest.find('`').map(|end| &rest[..end]));
    let mine = profile.file_label();
    if let Some(made) = made
        && made != mine
    {
        note!(
            "{} was made from the profile {made}; {mine} has the same `name` (`{}`), so the two share those results: each makes again what the other made under other settings, and the tables name the last one run. Give this one a `name` of its own to keep both",
            paths.results.display(),
            profile.name
        );
    }
}

/// The jobs of the authors' agents: those `add_authors` adds to the
/// profile (or it lists already), in the profile's order.
fn authors_jobs(profile: &Profile) -> Vec<Job> {
    let mut with_authors = profile.clone();
    with_authors.add_authors();
    jobs(&with_authors)
        .into_iter()
        .filter(|job| job.method.is_imported())
        .collect()
}

/// Whether the profile's results hold a result of the authors' agents' jobs
/// (made by an earlier `reproduce --authors`; by the jobs' ids, not any
/// file of that prefix): then its tables show them.
fn has_authors_results(paths: &SweepPaths, profile: &Profile) -> bool {
    authors_jobs(profile)
        .iter()
        .any(|job| paths.job_result(job).is_file())
}

/// Deletes the results of `jobs` that exist; returns how many.
fn remove_results(paths: &SweepPaths, jobs: &[Job]) -> Result<usize> {
    let mut removed = 0;
    for path in jobs.iter().map(|job| paths.job_result(job)) {
        if path.is_file() {
            std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// Renders the tables and figures from every job's result, and writes them
/// (or, with `check`, compares them with the files).
fn write_tables(profile: &Profile, paths: &SweepPaths, check: bool) -> Result<()> {
    let mut results = Vec::new();
    // Every job without a current result, not the first alone.
    let mut wanting = Vec::new();
    let mut authors_missing = false;
    let all = jobs(profile);
    for job in &all {
        match job_status(paths, profile, job).map_err(anyhow::Error::msg)? {
            JobStatus::Current(result) => results.push(*result),
            JobStatus::Missing => {
                authors_missing |= job.method.is_imported();
                wanting.push(format!(
                    "job {job} has no result in {}",
                    paths.job_result(job).display()
                ));
            }
            JobStatus::Stale(reason) => {
                wanting.push(format!("job {job}'s result is stale, {reason}"));
            }
        }
    }
    if !wanting.is_empty() {
        const SHOWN: usize = 5;
        let more = wanting.len().saturating_sub(SHOWN);
        bail!(
            "{} of the {} jobs {} no current result:\n  {}{}\nrun `cargo xtask reproduce --config <profile>{}`",
            wanting.len(),
            all.len(),
            if wanting.len() == 1 { "has" } else { "have" },
            wanting[..wanting.len().min(SHOWN)].join("\n  "),
            if more > 0 {
                format!("\n  and {more} more")
            } else {
                String::new()
            },
            if authors_missing {
                " --authors DIR"
            } else {
                ""
            }
        );
    }
    let files = render_results(profile, &results).map_err(anyhow::Error::msg)?;
    let mut stale = Vec::new();
    for (name, contents) in &files {
        let path = paths.results.join(name);
        if check {
            if std::fs::read_to_string(&path).map_or(true, |existing| existing != *contents) {
                stale.push(path.display().to_string());
            }
        } else {
            write_atomic(&path, contents.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    // What an earlier run made and this profile no longer does (its
    // `[robustness]` section removed): left, it would read as current.
    for name in ROBUSTNESS_FILES {
        let path = paths.results.join(name);
        if files.iter().any(|(made, _)| *made == name) || !path.exists() {
            continue;
        }
        if check {
            stale.push(format!(
                "{} (the profile has no `[robustness]` section)",
                path.display()
            ));
        } else {
            std::fs::remove_file(&path).with_context(|| {
                format!(
                    "removing {}, which the profile no longer makes",
                    path.display()
                )
            })?;
        }
    }
    if !stale.is_empty() {
        bail!(
            "committed results differ from the job results: {} (run `cargo xtask table` and commit)",
            stale.join(", ")
        );
    }
    if !check {
        out!("{}", files[0].1)?;
        note!("wrote {}", paths.results.display());
        let unrecorded = results.iter().filter(|r| r.evaluated.is_none()).count();
        if unrecorded > 0 {
            note!(
                "{unrecorded} of the {} job results predate the record of what they were scored under (`evaluated`): a change since they were made to `[oracle]`, `[validation]`'s seed, a field file's parameters, or `[env]` for a job that does not train, is not detected for them; delete those files in {} to have `reproduce` score them again (from their runs' checkpoints where those exist)",
                results.len(),
                paths.results.join("jobs").display()
            );
        }
    }
    Ok(())
}
