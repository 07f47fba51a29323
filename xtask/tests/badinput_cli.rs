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
            let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
                .args(&args)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            // A command that waits on the pipe is killed, and fails the test.
            let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
            while child.try_wait().unwrap().is_none() {
                if std::time::Instant::now() > deadline {
                    child.kill().unwrap();
                    panic!("{args:?} still running after 30 s");
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            let output = child.wait_with_output().unwrap();
            one_line_error(&output, &[&format!("{what} {input}"), "not a regular file"]);
        }
    }
    assert!(!dir.join("run").exists(), "a run was started");
}
