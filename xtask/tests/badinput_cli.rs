//! Bad input on the command line, end to end: suite names and counts,
//! closed output pipes, hostile pickles for `import-authors`.

use std::process::{Command, Output, Stdio};

mod common;
use common::{temp_dir, tiny_run, workspace_root, xtask};

/// Asserts that `output` failed with exit status 1 and one line on stderr
/// holding every one of `expected`; returns that line.
fn one_line_error(output: &Output, expected: &[&str]) -> String {
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(1), "{output:?}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    for part in expected {
        assert!(stderr.contains(part), "missing {part:?} in {stderr}");
    }
    stderr
}

#[test]
fn a_suite_name_that_is_not_plain_is_refused_naming_the_flag_and_value() {
    let dir = temp_dir("suitename");
    let out = dir.join("s.toml");
    let out = out.to_str().unwrap();
    for (name, shown) in [
        ("x\ninjected = 1", "`x\\ninjected = 1`"),
        ("a\x1bb", "`a\\u{1b}b`"),
        ("a\"b", "`a\\\"b`"),
        ("", "``"),
        ("held.out", "`held.out`"),
    ] {
        let output = xtask(&[
            "suite",
            "--out",
            out,
            "--name",
            name,
            "--per-family",
            "1",
            "--starts",
            "3",
            "--no-oracle",
        ]);
        one_line_error(
            &output,
            &["error: --name must be letters, digits, - or _, got ", shown],
        );
        assert!(!dir.join("s.toml").exists(), "{name:?}: a file was written");
    }
    // A plain name is written, and the file reads back.
    let output = xtask(&[
        "suite",
        "--out",
        out,
        "--name",
        "held-out_2",
        "--per-family",
        "1",
        "--starts",
        "3",
        "--no-oracle",
    ]);
    assert!(output.status.success(), "{output:?}");
    let text = std::fs::read_to_string(dir.join("s.toml")).unwrap();
    assert!(text.contains("\nname = \"held-out_2\"\n"), "{text}");
    assert!(text.contains("--name held-out_2 "), "{text}");
    let suite = experiments::Suite::from_file(&dir.join("s.toml")).unwrap();
    assert_eq!(suite.name, "held-out_2");
    assert_eq!(suite.fields.len(), 5);
}

#[test]
fn suite_counts_beyond_their_bounds_are_refused_by_their_flag() {
    let dir = temp_dir("suitecounts");
    let out = dir.join("s.toml");
    let out = out.to_str().unwrap();
    let cases: [(&[&str], &[&str]); 4] = [
        (
            &["--per-family", "1000000000", "--starts", "3"],
            &["--per-family", "1000000000", "1..=10000"],
        ),
        (
            &["--per-family", "1", "--starts", "1000000000000"],
            &["--starts", "1000000000000", "1..=1000000"],
        ),
        (
            &["--per-family", "10001", "--starts", "3"],
            &["--per-family", "10001", "1..=10000"],
        ),
        (
            &["--per-family", "1", "--starts", "1000001"],
            &["--starts", "1000001", "1..=1000000"],
        ),
    ];
    for (flags, expected) in cases {
        let mut args = vec!["suite", "--out", out, "--no-oracle"];
        args.extend_from_slice(flags);
        let output = xtask(&args);
        // clap refuses these (exit 2), naming the flag, the value and the
        // range.
        assert_eq!(output.status.code(), Some(2), "{flags:?}: {output:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        for part in expected {
            assert!(
                stderr.contains(part),
                "{flags:?}: missing {part} in {stderr}"
            );
        }
        assert!(
            !dir.join("s.toml").exists(),
            "{flags:?}: a file was written"
        );
    }
    // Each within its bound, too many episodes together: 5 × 2001 fields
    // × 1000 starts.
    let output = xtask(&[
        "suite",
        "--out",
        out,
        "--no-oracle",
        "--per-family",
        "2001",
        "--starts",
        "1000",
    ]);
    one_line_error(
        &output,
        &[
            "error: --per-family 2001 with --starts 1000: 10005 fields × 1000 starts are 10005000 episodes, more than the 10000000 a suite may hold",
        ],
    );
    assert!(!dir.join("s.toml").exists(), "a file was written");
}

#[test]
fn a_suite_file_with_absurd_counts_or_a_bad_name_is_refused_when_read() {
    let dir = temp_dir("suitefile");
    let run = tiny_run(&dir);
    let tiny = std::fs::read_to_string(
        workspace_root().join("crates/experiments/tests/data/tiny_suite.toml"),
    )
    .unwrap();
    let cases = [
        (
            "huge.toml",
            tiny.replace("count = 4", "count = 1000000000000"),
            "`starts.count` must be in 1..=1000000, got 1000000000000",
        ),
        (
            "escape.toml",
            tiny.replace("name = \"tiny\"", "name = \"a\\u001bb\""),
            "`name` must be letters, digits, - or _, got `a\\u{1b}b`",
        ),
    ];
    for (name, text, message) in cases {
        let suite = dir.join(name);
        std::fs::write(&suite, text).unwrap();
        let output = xtask(&[
            "eval",
            "--checkpoint",
            run.to_str().unwrap(),
            "--suite",
            suite.to_str().unwrap(),
            "--no-oracle",
        ]);
        one_line_error(
            &output,
            &[&format!("error: suite file {}: {message}", suite.display())],
        );
    }
}

/// Runs `args` with stdout (and, with `close_stderr`, stderr too) a pipe
/// whose reading end is already closed, as `xtask ... | true` does.
fn with_closed_pipe(args: &[&str], close_stderr: bool) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let stderr = if close_stderr {
        Stdio::from(writer.try_clone().unwrap())
    } else {
        Stdio::piped()
    };
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(workspace_root())
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(stderr)
        .output()
        .expect("xtask runs")
}

#[test]
fn a_closed_stdout_ends_the_command_quietly_never_a_panic() {
    let dir = temp_dir("pipe");
    let suite = dir.join("s.toml");
    let cases: [&[&str]; 3] = [
        &["baseline"],
        &["--help"],
        &[
            "suite",
            "--out",
            suite.to_str().unwrap(),
            "--per-family",
            "1",
            "--starts",
            "3",
            "--no-oracle",
        ],
    ];
    for args in cases {
        let output = with_closed_pipe(args, false);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(!stderr.contains("Broken pipe"), "{args:?}: {stderr}");
        assert_ne!(output.status.code(), Some(101), "{args:?}: {output:?}");
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt as _;
            // Ended by SIGPIPE (13), as `yes | true` is.
            assert_eq!(output.status.signal(), Some(13), "{args:?}: {output:?}");
        }
    }
    // The suite was written before its line was printed.
    assert!(
        std::fs::read_to_string(&suite)
            .unwrap()
            .contains("[[fields]]")
    );
    // An error on a closed stderr: no panic either (a panic exits 101).
    let output = with_closed_pipe(&["baseline", "--disturbance", "tornado"], true);
    assert_ne!(output.status.code(), Some(101), "{output:?}");
}

/// Runs `xtask` with `args`, its standard output sent to `stdout`.
fn with_stdout(args: &[&str], stdout: Stdio) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(workspace_root())
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(Stdio::piped())
        .output()
        .expect("xtask runs")
}

#[test]
fn outputs_are_written_before_a_full_or_closed_stdout_stops_the_command() {
    // The oracle, eval --episodes and attack printed their tables before
    // writing their files: `> /dev/full` panicked and `| head -1` ended the
    // command, both losing the files (the attack's minutes of training).
    let full = std::path::Path::new("/dev/full");
    let dir = temp_dir("full-stdout");
    let starts = dir.join("starts.csv");
    std::fs::write(&starts, "x,y,vx,vy\n10,5,0,0\n-8,3,0,0\n").unwrap();
    let starts = starts.to_str().unwrap();
    let run = tiny_run(&dir);
    for (i, closed) in [false, true].into_iter().enumerate() {
        let plans = dir.join(format!("plans{i}.csv"));
        let episodes = dir.join(format!("episodes{i}.csv"));
        let attack = dir.join(format!("attack{i}"));
        let cases: [(Vec<&str>, &std::path::Path); 3] = [
            (
                vec![
                    "oracle",
                    "--disturbance",
                    "swirl",
                    "--starts",
                    starts,
                    "--random-guesses",
                    "1",
                    "--max-iterations",
                    "20",
                    "--out",
                    plans.to_str().unwrap(),
                ],
                &plans,
            ),
            (
                vec![
                    "eval",
                    "--checkpoint",
                    run.to_str().unwrap(),
                    "--disturbance",
                    "swirl",
                    "--starts",
                    starts,
                    "--episodes",
                    episodes.to_str().unwrap(),
                ],
                &episodes,
            ),
            (
                vec![
                    "attack",
                    "--baseline",
                    "--iterations",
                    "1",
                    "--starts",
                    starts,
                    "--out",
                    attack.to_str().unwrap(),
                    "--quiet",
                ],
                &attack.join("attack.json"),
            ),
        ];
        for (args, written) in cases {
            let stdout = if closed {
                let (reader, writer) = std::io::pipe().unwrap();
                drop(reader);
                Stdio::from(writer)
            } else if full.exists() {
                Stdio::from(std::fs::File::create(full).unwrap())
            } else {
                continue;
            };
            let output = with_stdout(&args, stdout);
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
            assert_ne!(output.status.code(), Some(101), "{args:?}: {output:?}");
            if !closed {
                assert_eq!(output.status.code(), Some(1), "{args:?}: {output:?}");
                assert!(
                    stderr
                        .contains("error: writing to the standard output: No space left on device"),
                    "{args:?}: {stderr}"
                );
            }
            assert!(
                written.is_file(),
                "{args:?}: {} was not written",
                written.display()
            );
        }
    }
}

#[test]
fn import_authors_refuses_a_deeply_nested_pickle_naming_file_and_byte() {
    let src = temp_dir("deep");
    let res = src.join("res");
    std::fs::create_dir_all(&res).unwrap();
    // The audit's file, 300000 lists deep: a stack overflow (exit 134)
    // before the reader bounded nesting.
    let depth = 300_000;
    let mut data = b"\x80\x02".to_vec();
    data.extend(std::iter::repeat_n(b']', depth));
    data.extend(std::iter::repeat_n(b'a', depth - 1));
    data.push(b'.');
    let network = res.join("nn_data_pposwirl_0");
    std::fs::write(&network, &data).unwrap();
    let out = src.join("out");
    let output = xtask(&[
        "import-authors",
        "--src",
        src.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let byte = 2 + depth + 1000 - 1;
    one_line_error(
        &output,
        &[
            &format!("error: {}: not a legacy torch.save file", network.display()),
            &format!(
                "nesting deeper than 1000 levels of lists, tuples, dicts or calls at byte {byte}"
            ),
        ],
    );
}

#[test]
fn no_command_writes_over_its_own_inputs_or_before_its_checks() {
    let dir = temp_dir("overwrite");
    let field = dir.join("field.toml");
    let field_text = "kind = \"constant\"\na = 0.3\nalpha = 1.0\n";
    std::fs::write(&field, field_text).unwrap();
    let starts = dir.join("starts.csv");
    let starts_text = "x,y,vx,vy\n3.0,4.0,0.0,0.0\n";
    std::fs::write(&starts, starts_text).unwrap();
    let (field_arg, starts_arg) = (field.to_str().unwrap(), starts.to_str().unwrap());
    // The oracle's plans over the starts or the field they were made from.
    for target in [starts_arg, field_arg] {
        let output = xtask(&[
            "oracle",
            "--disturbance",
            field_arg,
            "--starts",
            starts_arg,
            "--out",
            target,
        ]);
        one_line_error(&output, &["--out ", "an input of this command"]);
    }
    // An agent's episodes over the field file, or over the run's lock.
    let run = tiny_run(&dir);
    for target in [field.clone(), run.join(".lock")] {
        let output = xtask(&[
            "eval",
            "--checkpoint",
            run.to_str().unwrap(),
            "--disturbance",
            field_arg,
            "--episodes",
            target.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success()
                && (stderr.contains("an input of this command")
                    || stderr.contains("would overwrite a file of the run")),
            "{target:?}: {stderr}"
        );
    }
    // A suite over a run's checkpoint, or its lock (another process could
    // then take the run while this one holds it).
    let before: Vec<Vec<u8>> = ["checkpoint.json", ".lock"]
        .iter()
        .map(|name| std::fs::read(run.join(name)).unwrap())
        .collect();
    for name in ["checkpoint.json", ".lock"] {
        let target = run.join(name);
        let output = xtask(&[
            "suite",
            "--out",
            target.to_str().unwrap(),
            "--no-oracle",
            "--per-family",
            "1",
            "--starts",
            "2",
        ]);
        one_line_error(&output, &["--out ", "would overwrite a file of the run"]);
    }
    let after: Vec<Vec<u8>> = ["checkpoint.json", ".lock"]
        .iter()
        .map(|name| std::fs::read(run.join(name)).unwrap())
        .collect();
    assert_eq!(before, after);
    assert_eq!(std::fs::read_to_string(&field).unwrap(), field_text);
    assert_eq!(std::fs::read_to_string(&starts).unwrap(), starts_text);
    // A suite refused for its threads leaves the file it would replace.
    let kept = dir.join("kept.toml");
    std::fs::write(&kept, "keep\n").unwrap();
    let output = xtask(&[
        "suite",
        "--out",
        kept.to_str().unwrap(),
        "--per-family",
        "1",
        "--starts",
        "2",
        "--threads",
        "0",
    ]);
    one_line_error(&output, &["--threads must be at least 1, got 0"]);
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "keep\n");
    // An attack's --out is a folder: a file there is named as such, kept.
    let output = xtask(&[
        "attack",
        "--baseline",
        "--iterations",
        "1",
        "--out",
        kept.to_str().unwrap(),
    ]);
    one_line_error(&output, &["--out ", "is a file: --out names a folder"]);
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "keep\n");
}

#[test]
fn devices_and_pipes_are_refused_as_inputs_before_they_are_read() {
    // Read whole, /dev/zero filled the memory (the starts file aborted the
    // process), and a pipe with no writer hung the command on its open.
    let dir = temp_dir("devices");
    let fifo = dir.join("fifo");
    let made = Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|status| status.success()), "mkfifo");
    let fifo = fifo.to_str().unwrap();
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let checkpoint = workspace_root().join("python/tests/fixtures/ppo-swirl-seed0.json");
    let checkpoint = checkpoint.to_str().unwrap();
    for input in ["/dev/zero", fifo] {
        let cases: [(Vec<&str>, &str); 6] = [
            (vec!["baseline", "--starts", input], "starts file"),
            (vec!["baseline", "--disturbance", input], "disturbance file"),
            (
                vec!["train", "--config", input, "--out", run],
                "config file",
            ),
            (vec!["table", "--config", input], "profile"),
            (
                vec!["eval", "--checkpoint", checkpoint, "--suite", input],
                "suite file",
            ),
            (
                vec!["eval", "--checkpoint", input, "--suite", input],
                "checkpoint",
            ),
        ];
        for (args, what) in cases {
            // A command that waits on the pipe is killed, and fails the test.
            let output = xtask_or_hang(&args, &dir);
            one_line_error(&output, &[&format!("{what} {input}"), "not a regular file"]);
        }
    }
    assert!(!dir.join("run").exists(), "a run was started");
}

#[test]
fn devices_and_pipes_are_refused_as_outputs_and_left_as_they_are() {
    // A write is a rename over the output, so it replaced a device or a
    // pipe with a file: `--out /dev/null`, run as root, turned the system's
    // `/dev/null` into a file. A pipe stands for both here.
    let dir = temp_dir("devices-out");
    let fifo = dir.join("fifo");
    let made = Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|status| status.success()), "mkfifo");
    std::fs::create_dir(dir.join("episodes")).unwrap();
    let in_folder = dir.join("episodes/baseline_swirl.csv");
    let made = Command::new("mkfifo").arg(&in_folder).status();
    assert!(made.is_ok_and(|status| status.success()), "mkfifo");
    std::fs::write(dir.join("starts.csv"), "x,y,vx,vy\n3,4,0,0\n").unwrap();
    let checkpoint = workspace_root().join("python/tests/fixtures/ppo-swirl-seed0.json");
    let checkpoint = checkpoint.to_str().unwrap();
    let cases: [Vec<&str>; 4] = [
        vec![
            "suite",
            "--out",
            "fifo",
            "--no-oracle",
            "--per-family",
            "1",
            "--starts",
            "3",
        ],
        vec![
            "oracle",
            "--disturbance",
            "swirl",
            "--starts",
            "starts.csv",
            "--out",
            "fifo",
        ],
        vec![
            "eval",
            "--checkpoint",
            checkpoint,
            "--disturbance",
            "swirl",
            "--starts",
            "starts.csv",
            "--episodes",
            "fifo",
        ],
        vec![
            "baseline",
            "--disturbance",
            "swirl",
            "--starts",
            "starts.csv",
            "--episodes",
            "episodes",
        ],
    ];
    for args in cases {
        let output = xtask_or_hang(&args, &dir);
        one_line_error(&output, &["cannot write ", "is not a regular file"]);
        for pipe in [&fifo, &in_folder] {
            let kind = std::fs::symlink_metadata(pipe).unwrap().file_type();
            assert!(!kind.is_file(), "{args:?} replaced {}", pipe.display());
        }
    }
}

/// Runs `xtask` with `args` from `dir`, killed (failing the test) if it has
/// not ended within ten minutes: a guard against the endless loops these
/// tests were written for, not a measure of speed (each call takes seconds).
fn xtask_or_hang(args: &[&str], dir: &std::path::Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            panic!("{args:?} still running after ten minutes: it does not end");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// The committed `quick` profile and its job results, copied into `dir`
/// (the profile's results are `dir/results/quick`).
fn copy_of_quick(dir: &std::path::Path) {
    let root = workspace_root();
    for file in ["quick.toml", "heldout.toml"] {
        std::fs::copy(root.join("configs").join(file), dir.join(file)).unwrap();
    }
    let jobs = dir.join("results/quick/jobs");
    std::fs::create_dir_all(&jobs).unwrap();
    for entry in std::fs::read_dir(root.join("results/quick/jobs")).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), jobs.join(entry.file_name())).unwrap();
    }
}

#[test]
fn table_ends_on_a_curve_spread_beyond_f64() {
    // The learning curves' axis spanned more than f64::MAX, and plotters'
    // tick search never ended (100 % CPU).
    let dir = temp_dir("curvespread");
    copy_of_quick(&dir);
    let path = dir.join("results/quick/jobs/ppo-swirl-seed2.json");
    let mut result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    result["curve"][0] = serde_json::json!(-9e307);
    result["curve"][1] = serde_json::json!(9e307);
    std::fs::write(&path, serde_json::to_string(&result).unwrap()).unwrap();
    let output = xtask_or_hang(&["table", "--config", "quick.toml"], &dir);
    // Refused, naming the job result and the bound its curve breaks.
    assert!(!output.status.success(), "{output:?}");
    one_line_error(&output, &["ppo-swirl-seed2.json", "outside [-"]);
}

#[test]
fn a_variant_title_with_a_pipe_keeps_the_results_tables_whole() {
    let dir = temp_dir("titlepipe");
    copy_of_quick(&dir);
    let profile = dir.join("quick.toml");
    let text = std::fs::read_to_string(&profile).unwrap();
    let title = "title = \"Robust, angle nature, correcting";
    assert!(text.contains(title), "the quick profile's variant changed");
    let piped = text.replace(title, "title = \"Robust | angle nature, correcting");
    std::fs::write(&profile, piped).unwrap();
    let output = xtask_or_hang(&["table", "--config", "quick.toml"], &dir);
    assert!(output.status.success(), "{output:?}");
    let readme = std::fs::read_to_string(dir.join("results/quick/README.md")).unwrap();
    // Every row of a table has its header's number of cells.
    let bars = |line: &str| line.replace("\\|", "").matches('|').count();
    let mut header = None;
    let mut escaped = 0;
    for line in readme.lines() {
        if !line.starts_with('|') {
            header = None;
            continue;
        }
        let n = *header.get_or_insert(bars(line));
        assert_eq!(bars(line), n, "{line}");
        escaped += usize::from(line.contains("Robust \\| angle nature"));
    }
    // The paper table's header, 8 rows of the honest tables, 2 of the
    // suite's, 1 per family and 1 under attack.
    assert_eq!(escaped, 1 + 8 + 2 + 1 + 1, "{readme}");
}

#[test]
fn baseline_episodes_never_replace_an_input_or_each_other() {
    let dir = temp_dir("baselineepisodes");
    let episodes = dir.join("ep");
    let field_text = "kind = \"constant\"\na = 0.3\nalpha = 1.0\n";
    for folder in ["a", "b"] {
        std::fs::create_dir_all(episodes.join(folder)).unwrap();
        std::fs::write(episodes.join(folder).join("x.toml"), field_text).unwrap();
    }
    std::fs::write(episodes.join("my field.toml"), field_text).unwrap();
    std::fs::write(episodes.join("my_field.toml"), field_text).unwrap();
    let starts = episodes.join("baseline_x.csv");
    let starts_text = "x,y,vx,vy\n3.0,4.0,0.0,0.0\n";
    std::fs::write(&starts, starts_text).unwrap();
    let path = |p: &str| episodes.join(p).to_str().unwrap().to_owned();
    let ep = episodes.to_str().unwrap();
    // The episodes of `x` over the starts.
    let (a, b) = (path("a/x.toml"), path("b/x.toml"));
    let output = xtask(&[
        "baseline",
        "--disturbance",
        &a,
        "--starts",
        starts.to_str().unwrap(),
        "--episodes",
        ep,
    ]);
    one_line_error(
        &output,
        &["--episodes ", "baseline_x.csv", "an input of this command"],
    );
    assert_eq!(std::fs::read_to_string(&starts).unwrap(), starts_text);
    // Two disturbances into one file: both named.
    let (spaced, underscored) = (path("my field.toml"), path("my_field.toml"));
    for (first, second, file) in [
        (&a, &b, "baseline_x.csv"),
        (&spaced, &underscored, "baseline_my_field.csv"),
    ] {
        let output = xtask(&[
            "baseline",
            "--disturbance",
            first,
            "--disturbance",
            second,
            "--episodes",
            ep,
        ]);
        one_line_error(
            &output,
            &[
                &format!("--disturbance {first} and --disturbance {second} would both write"),
                file,
            ],
        );
        assert!(!episodes.join("baseline_my_field.csv").exists());
    }
    assert_eq!(std::fs::read_to_string(&starts).unwrap(), starts_text);
}

#[test]
fn attack_out_never_replaces_its_starts() {
    let dir = temp_dir("attackstarts");
    let starts = dir.join("log_attacker.csv");
    let starts_text = "x,y,vx,vy\n3.0,4.0,0.0,0.0\n";
    std::fs::write(&starts, starts_text).unwrap();
    let output = xtask(&[
        "attack",
        "--baseline",
        "--iterations",
        "1",
        "--starts",
        starts.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    one_line_error(
        &output,
        &["--out ", "log_attacker.csv", "an input of this command"],
    );
    assert_eq!(std::fs::read_to_string(&starts).unwrap(), starts_text);
    assert!(!dir.join("attack.json").exists(), "a report was written");
}

#[test]
fn an_attack_that_fails_to_write_leaves_no_report() {
    // The trained attacker cannot be written (a folder is in its place):
    // the report, which marks the folder as done, is not written either,
    // so the attack can be run again once the folder is put right.
    let dir = temp_dir("attackpartial");
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("attacker.json")).unwrap();
    let starts = dir.join("starts.csv");
    std::fs::write(&starts, "x,y,vx,vy\n3.0,4.0,0.0,0.0\n").unwrap();
    let attack = || {
        xtask(&[
            "attack",
            "--baseline",
            "--iterations",
            "1",
            "--quiet",
            "--starts",
            starts.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let output = attack();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("attacker.json"),
        "{stderr}"
    );
    assert!(!out.join("attack.json").exists(), "a report was written");
    std::fs::remove_dir(out.join("attacker.json")).unwrap();
    let output = attack();
    assert!(output.status.success(), "{output:?}");
    for file in ["attack.json", "attacker.json", "log_attacker.csv"] {
        assert!(out.join(file).is_file(), "no {file}");
    }
}

#[test]
fn attack_prints_a_tiny_budget_short() {
    let dir = temp_dir("attackbudget");
    let starts = dir.join("starts.csv");
    std::fs::write(&starts, "x,y,vx,vy\n3.0,4.0,0.0,0.0\n").unwrap();
    let output = xtask(&[
        "attack",
        "--baseline",
        "--iterations",
        "1",
        "--quiet",
        "--budget",
        "1e-300",
        "--starts",
        starts.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout.lines().next().unwrap_or_default();
    assert!(
        line.contains("under pushes of length 1e-300 on"),
        "{output:?}"
    );
}

#[test]
fn oracle_random_guesses_above_their_bound_are_refused() {
    let dir = temp_dir("oracleguesses");
    let out = dir.join("plans.csv");
    for value in ["4294967295", "10001"] {
        // Accepted, the largest ran for days: killed after a minute.
        let output = xtask_or_hang(
            &[
                "oracle",
                "--disturbance",
                "swirl",
                "--random-guesses",
                value,
                "--out",
                out.to_str().unwrap(),
            ],
            &workspace_root(),
        );
        // clap refuses it (exit 2), naming the flag, the value and the range.
        assert_eq!(output.status.code(), Some(2), "{value}: {output:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        for part in ["--random-guesses", value, "0..=10000"] {
            assert!(stderr.contains(part), "{value}: missing {part} in {stderr}");
        }
        assert!(!out.exists(), "{value}: plans were written");
    }
}

#[cfg(unix)]
#[test]
fn a_disturbance_that_is_not_utf8_is_refused_naming_the_flag() {
    use std::os::unix::ffi::OsStrExt;
    let field = std::ffi::OsStr::from_bytes(b"fields/\xff.toml");
    for command in [
        &["train"][..],
        &["eval", "--checkpoint", "x"],
        &["baseline"],
        &["oracle"],
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(command)
            .arg("--disturbance")
            .arg(field)
            .current_dir(workspace_root())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{command:?}: {stderr}");
        assert!(
            stderr.contains("for '--disturbance <NAME_OR_TOML>': not UTF-8"),
            "{command:?}: {stderr}"
        );
    }
}

#[test]
fn a_value_of_the_wrong_type_in_a_config_names_its_key() {
    // Serde's message names the type alone (`invalid type: string "two",
    // expected u32`); the key is found from the value's place in the file.
    let dir = temp_dir("typed-keys");
    let config = dir.join("c.toml");
    let update = "mode = \"minibatch\"\nminibatches = 2\nmax_grad_norm = 0.5\ntarget_kl = 0.0\n";
    let cases = [
        (
            "algo = \"ppo\"\n[ppo]\niterations = \"two\"\n".to_owned(),
            "line 3, column 14: `ppo.iterations`: invalid type: string \"two\", expected u32",
        ),
        (
            "algo = \"ppo\"\n[ppo]\nhidden_sizes = [8, \"x\"]\n".to_owned(),
            "line 3, column 20: `ppo.hidden_sizes[1]`: invalid type: string \"x\", expected usize",
        ),
        (
            "algo = \"ppo\"\ncheckpoint_every = true\n".to_owned(),
            "line 2, column 20: `checkpoint_every`: invalid type: boolean `true`, expected u32",
        ),
        (
            "algo = \"rarl\"\n[nature]\nbudget = \"big\"\n".to_owned(),
            "line 3, column 10: `nature.budget`: invalid type: string \"big\", expected f64",
        ),
        // In an internally tagged table, read from a buffer: the value's
        // own key and line, not the table's header.
        (
            format!("algo = \"ppo\"\n[ppo.update]\n{update}epochs = -1\n"),
            "line 7, column 1: `epochs`: invalid value: integer `-1`, expected u32",
        ),
    ];
    for (text, expected) in cases {
        std::fs::write(&config, &text).unwrap();
        let output = xtask(&[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--out",
            dir.join("run").to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success() && stderr.contains(expected),
            "{text}\n{stderr}\nexpected {expected}"
        );
    }
}
