//! The project's task runner: `cargo xtask <task>`. A bare `cargo xtask` lists
//! the tasks; `cargo xtask <task> --help` documents each flag.

// The `///` docs of this crate are clap's help text, shown verbatim in a
// terminal: `<profile>` and `[ppo]` there are placeholders, not HTML or links.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

use clap::{Parser, Subcommand};

/// `print!` that returns an error where `print!` panics ("failed printing to
/// stdout"): the standard output sent to a full disk (`> file`, or
/// `> /dev/full`). A task prints after writing its files, so the error
/// loses none of them.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)
            .map_err(|e| anyhow::anyhow!("writing to the standard output: {e}"))
    }};
}

/// `println!` as [`out!`] is `print!`.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
            .map_err(|e| anyhow::anyhow!("writing to the standard output: {e}"))
    }};
}

/// `eprintln!` that drops what the standard error cannot take, where
/// `eprintln!` panics: a note about the work, never its result.
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

mod attack;
mod baseline;
mod eval;
mod import_authors;
mod oracle;
mod reproduce;
mod suite;
mod train;

/// Robust deep RL for underwater navigation: the project's tasks.
#[derive(Parser)]
#[command(
    name = "cargo xtask",
    bin_name = "cargo xtask",
    arg_required_else_help = true
)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Evaluate the paper's baseline θ = atan2(−y, −x) and print its row of Table 1.
    Baseline(baseline::Baseline),
    /// Plan minimum-time headings with a planner that knows the disturbance, beside the baseline.
    Oracle(oracle::Oracle),
    /// Reproduce Table 1 and Figure 1: run a profile's sweep, then write its tables and figures.
    Reproduce(reproduce::Reproduce),
    /// Write (or --check) a profile's tables and figures from its job results.
    Table(reproduce::Table),
    /// Train one agent (PPO on a disturbance) into a run directory, resumably.
    Train(train::Train),
    /// Evaluate a saved agent on any starts under any disturbance, or over a held-out suite.
    Eval(eval::Eval),
    /// Draw a held-out field suite into a TOML file and check its feasibility with the oracle.
    Suite(suite::SuiteCmd),
    /// Import the authors' released agents as our agent files and check them against their stored tests.
    ImportAuthors(import_authors::ImportAuthors),
    /// Train a worst-case attacker against a frozen vehicle and report its return under attack.
    Attack(attack::Attack),
}

/// `--threads`, or the number of cores; 0 is refused.
fn threads(requested: Option<usize>) -> anyhow::Result<usize> {
    match requested {
        Some(0) => anyhow::bail!("--threads must be at least 1, got 0"),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// The parser of a `--disturbance` (a field's name or a TOML file's path):
/// a path that is not UTF-8 is refused naming the flag and the value, where
/// clap's own message names neither.
fn disturbance_argument() -> impl clap::builder::TypedValueParser<Value = String> {
    use clap::builder::TypedValueParser;
    clap::builder::OsStringValueParser::new().try_map(|value| {
        value.into_string().map_err(|_| {
            "not UTF-8, which a disturbance's name or file path must be (it labels the field's rows and runs): rename the file"
        })
    })
}

/// Lets a write to a closed pipe end the process quietly, as it does any
/// Unix tool (`cargo xtask baseline | head -3`), by restoring SIGPIPE's
/// default action, which Rust's runtime sets to "ignore": ignored, the write
/// fails and `println!` panics ("failed printing to stdout: Broken pipe").
/// The process then ends as a kill ends it, which loses nothing: files are
/// written atomically (at worst a `.<name>.<pid>.<token>.<n>.tmp` is left beside one)
/// and before what is printed about them, and a run resumes after a kill.
#[cfg(unix)]
fn end_quietly_on_a_closed_pipe() {
    // SAFETY: `signal` with `SIG_DFL` installs no handler; it runs first
    // in `main`, before any thread of ours is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Elsewhere, writes to a closed pipe are errors, as Rust's runtime makes
/// them.
#[cfg(not(unix))]
fn end_quietly_on_a_closed_pipe() {}

fn main() {
    end_quietly_on_a_closed_pipe();
    let cli = Cli::parse();
    let result = match cli.task {
        Task::Baseline(task) => task.run(),
        Task::Oracle(task) => task.run(),
        Task::Reproduce(task) => task.run(),
        Task::Table(task) => task.run(),
        Task::Train(task) => task.run(),
        Task::Eval(task) => task.run(),
        Task::Attack(task) => task.run(),
        Task::ImportAuthors(task) => task.run(),
        Task::Suite(task) => task.run(),
    };
    // What `print!` left in the buffer is written now, so that a failure
    // to write it is an error too, not dropped at exit.
    let result = result.and_then(|()| {
        use std::io::Write as _;
        std::io::stdout()
            .flush()
            .map_err(|e| anyhow::anyhow!("writing to the standard output: {e}"))
    });
    if let Err(err) = result {
        note!("error: {err:#}");
        std::process::exit(1);
    }
}
