//! The command line, end to end: output, bad input, the results check.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{temp_dir, tiny_config, tiny_run, workspace_root, xtask, xtask_in};

#[test]
fn baseline_prints_the_reference_row() {
    let output = xtask(&["baseline"]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    for row in [
        "| swirl | -79.117 ± 25.15 |",
        "| current_v | -68.897 ± 23.61 |",
        "| current_h | -69.043 ± 24.92 |",
        "| constant | -59.072 ± 17.58 |",
    ] {
        assert!(stdout.contains(row), "missing {row} in\n{stdout}");
    }
}

#[test]
fn baseline_on_own_starts_and_field_files() {
    let dir = temp_dir("own");
    let starts = dir.join("starts.csv");
    std::fs::write(&starts, "x,y,vx,vy\n3.0,4.0,0.0,0.0\n-6.0,0.0,1.0,0.0\n").unwrap();
    let field = dir.join("eddy.toml");
    std::fs::write(&field, "kind = \"swirl\"\nb = 0.2\nx0 = 0.0\ny0 = 0.0\n").unwrap();
    let episodes = dir.join("episodes");
    let output = xtask(&[
        "baseline",
        "--starts",
        starts.to_str().unwrap(),
        "--disturbance",
        field.to_str().unwrap(),
        "--disturbance",
        "zero",
        "--episodes",
        episodes.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(
        stdout.contains("| eddy |") && stdout.contains("| zero |"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(episodes.join("baseline_eddy.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(
        csv.starts_with("episode,x,y,vx,vy,length,reached,"),
        "{csv}"
    );
}

#[test]
fn bad_input_is_one_clear_error_and_a_failure() {
    let cases: [(&[&str], &str); 7] = [
        (
            &["baseline", "--disturbance", "tornado"],
            "error: unknown disturbance `tornado`",
        ),
        // Flags that would be ignored are refused.
        (
            &[
                "eval",
                "--checkpoint",
                "x",
                "--disturbance",
                "swirl",
                "--no-oracle",
            ],
            "error: --no-oracle and --threads apply to --suite only",
        ),
        (
            &[
                "eval",
                "--checkpoint",
                "x",
                "--disturbance",
                "swirl",
                "--seed",
                "5",
            ],
            "--stochastic",
        ),
        (
            &["baseline", "--starts", "/nonexistent.csv"],
            "error: cannot read starts file /nonexistent.csv",
        ),
        (&["reproduce", "--bogus"], "unexpected argument '--bogus'"),
        (
            &["attack", "--baseline", "--budget", "0"],
            "error: attack: `budget` must be in (0, 10]",
        ),
        (
            &[
                "eval",
                "--checkpoint",
                "/nonexistent",
                "--suite",
                "/nonexistent.toml",
            ],
            "error: cannot read checkpoint /nonexistent: ",
        ),
    ];
    for (args, message) in cases {
        let output = xtask(args);
        assert!(!output.status.success(), "{args:?} succeeded");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(stderr.contains(message), "{args:?}: {stderr}");
        // The OS's words once, not twice through an error chain.
        assert!(
            stderr.matches("No such file or directory").count() <= 1,
            "{args:?}: {stderr}"
        );
    }
}

#[test]
fn train_refuses_what_it_would_otherwise_ignore_or_misname() {
    let dir = temp_dir("train-refuses");
    let config = tiny_config(&dir, "ppo");
    let text = std::fs::read_to_string(&config).unwrap();
    let randomised = dir.join("dr.toml");
    std::fs::write(
        &randomised,
        text.replace("[ppo]\n", "[env.randomized_disturbance]\n[ppo]\n"),
    )
    .unwrap();
    let prior = dir.join("prior.toml");
    std::fs::write(
        &prior,
        text.replace(
            "[ppo]\n",
            "[env]\nprior = \"intercept_path\"\nmemory = { history = 3 }\n[ppo]\n",
        ),
    )
    .unwrap();
    let nan = dir.join("nan.toml");
    std::fs::write(&nan, text.replace("[ppo]\n", "[ppo]\ngamma = nan\n")).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let path = |p: &PathBuf| p.to_str().unwrap().to_owned();
    let out = path(&dir.join("run"));
    let cases: [(Vec<String>, String); 5] = [
        // A field that domain randomisation would ignore.
        (
            vec![
                "--config".into(),
                path(&randomised),
                "--disturbance".into(),
                "swirl".into(),
            ],
            "the config randomises the disturbance".into(),
        ),
        // A validation error names the file, even with a flag beside it.
        (
            vec!["--config".into(), path(&nan), "--seed".into(), "3".into()],
            format!(
                "config file {}: ppo config: `gamma` must be in [0, 1], got NaN",
                nan.display()
            ),
        ),
        // A flag's own value is named as the flag's, not the file's.
        (
            vec![
                "--config".into(),
                path(&config),
                "--iterations".into(),
                "0".into(),
            ],
            "--iterations must be at least 1, got 0".into(),
        ),
        // A refusal that comes of the flags says so: the file's prior
        // reads a memory the flag takes away.
        (
            vec![
                "--config".into(),
                path(&prior),
                "--memory".into(),
                "none".into(),
            ],
            format!("config file {} with the flags given: ", prior.display()),
        ),
        // A run directory that is a file.
        (
            vec![
                "--config".into(),
                path(&config),
                "--out".into(),
                path(&file),
            ],
            format!("{} is a file, not a folder", file.display()),
        ),
    ];
    for (args, message) in cases {
        let mut all = vec!["train".to_owned(), "--quiet".to_owned()];
        all.extend(args);
        if !all.contains(&"--out".to_owned()) {
            all.extend(["--out".to_owned(), out.clone()]);
        }
        let all: Vec<&str> = all.iter().map(String::as_str).collect();
        let output = xtask(&all);
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            !output.status.success() && stderr.contains(&message),
            "{all:?}: {stderr}"
        );
    }
    assert!(!dir.join("run").join("checkpoint.json").exists());
}

#[test]
fn committed_results_are_what_the_code_makes() {
    // The tables and figures under results/<profile>/ are regenerated from
    // the committed job results and compared byte for byte, for every
    // profile in configs/ whose results (tables and all) are committed.
    let root = workspace_root();
    let mut checked = Vec::new();
    for entry in std::fs::read_dir(root.join("configs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|ext| ext != "toml") {
            continue; // configs/fields/, the fields profiles name
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let Some(name) = text
            .lines()
            .find_map(|line| line.strip_prefix("name = \""))
            .and_then(|rest| rest.strip_suffix('"'))
        else {
            continue; // a suite, not a profile
        };
        // A sweep still running (or sharded over sessions) has job results
        // but no tables yet: only finished results are checked.
        if !root.join("results").join(name).join("README.md").exists() {
            continue;
        }
        let output = xtask(&["table", "--check", "--config", path.to_str().unwrap()]);
        assert!(
            output.status.success(),
            "results/{name} is stale: {output:?}"
        );
        checked.push(name.to_owned());
    }
    assert!(checked.iter().any(|name| name == "quick"), "{checked:?}");
    assert!(checked.iter().any(|name| name == "ablation"), "{checked:?}");
    assert!(
        checked.iter().any(|name| name == "specialists"),
        "{checked:?}"
    );
    assert!(checked.iter().any(|name| name == "paper"), "{checked:?}");
    assert!(
        checked.iter().any(|name| name == "generalisation"),
        "{checked:?}"
    );
}

#[test]
fn table_check_fails_on_a_stale_table() {
    let dir = quick_copy("stale");
    std::fs::write(dir.join("results/quick/README.md"), "old").unwrap();
    let output = xtask_in(&dir, &["table", "--check"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("committed results differ from the job results"),
        "{stderr}"
    );
}

#[test]
fn robustness_files_a_profile_no_longer_makes_are_removed_and_fail_the_check() {
    // Left by a run of the profile with a `[robustness]` section since
    // removed: they read as current, and `--check` passed.
    let dir = temp_dir("stale-robustness");
    let root = workspace_root();
    std::fs::create_dir_all(dir.join("configs")).unwrap();
    std::fs::copy(
        root.join("configs/paper-swirl.toml"),
        dir.join("configs/paper-swirl.toml"),
    )
    .unwrap();
    copy_dir(
        &root.join("results/paper-swirl"),
        &dir.join("results/paper-swirl"),
    );
    let results = dir.join("results/paper-swirl");
    let table = |check: bool| {
        let mut args = vec!["table", "--config", "configs/paper-swirl.toml"];
        if check {
            args.push("--check");
        }
        xtask_in(&dir, &args)
    };
    assert!(table(true).status.success());
    std::fs::write(results.join("robustness.csv"), "old").unwrap();
    std::fs::write(results.join("robustness.svg"), "old").unwrap();
    let output = table(true);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("robustness.csv (the profile has no `[robustness]` section)")
            && stderr.contains("robustness.svg (the profile has no `[robustness]` section)"),
        "{stderr}"
    );
    let output = table(false);
    assert!(output.status.success(), "{output:?}");
    assert!(!results.join("robustness.csv").exists() && !results.join("robustness.svg").exists());
    assert!(table(true).status.success());
}

#[test]
fn only_the_authors_jobs_results_add_their_rows() {
    // A stray file of their prefix made every `table` ask for the authors'
    // results, which this copy does not have.
    let dir = quick_copy("stray-authors");
    let jobs = dir.join("results/quick/jobs");
    for entry in std::fs::read_dir(&jobs).unwrap().flatten() {
        if entry.file_name().to_string_lossy().starts_with("authors_") {
            std::fs::remove_file(entry.path()).unwrap();
        }
    }
    std::fs::write(jobs.join("authors_notes.txt"), "mine").unwrap();
    let output = xtask_in(&dir, &["table"]);
    assert!(output.status.success(), "{output:?}");
    let readme = std::fs::read_to_string(dir.join("results/quick/README.md")).unwrap();
    assert!(
        !readme.contains("(released agents)"),
        "the authors' rows without their results"
    );
    assert!(jobs.join("authors_notes.txt").exists());
}

/// A folder holding a copy of the quick profile (and its suite) and its
/// committed results.
fn quick_copy(name: &str) -> common::TempDir {
    let dir = temp_dir(name);
    let root = workspace_root();
    std::fs::create_dir_all(dir.join("configs")).unwrap();
    for profile in ["quick.toml", "heldout.toml"] {
        std::fs::copy(
            root.join("configs").join(profile),
            dir.join("configs").join(profile),
        )
        .unwrap();
    }
    copy_dir(&root.join("results/quick"), &dir.join("results/quick"));
    dir
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &to.join(entry.file_name()));
        } else {
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
    }
}

/// Appends `text` to the file at `path`.
fn append(path: &std::path::Path, text: &str) {
    let mut contents = std::fs::read_to_string(path).unwrap();
    contents.push_str(text);
    std::fs::write(path, contents).unwrap();
}

#[test]
fn train_then_eval_round_trip() {
    let dir = temp_dir("roundtrip");
    for (algo, extra) in [
        ("ppo", vec!["--disturbance", "swirl"]),
        // Robust training in a field: nature pushes on top of it.
        ("rarl", vec!["--memory", "--disturbance", "current_h"]),
    ] {
        let config = tiny_config(&dir, algo);
        let out = dir.join(format!("run-{algo}"));
        let mut args = vec![
            "train",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        args.extend(extra.iter().copied());
        let output = xtask(&args);
        assert!(output.status.success(), "{output:?}");
        for file in [
            "config.toml",
            "checkpoint.json",
            "log_vehicle.csv",
            "summary.json",
            "summary.md",
        ] {
            assert!(out.join(file).exists(), "{algo}: no {file}");
        }
        assert_eq!(out.join("log_nature.csv").exists(), algo == "rarl");
        let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
        let field = if algo == "rarl" { "current_h" } else { "swirl" };
        assert!(written.contains(field), "{written}");
        let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
        assert!(summary.contains("| constant |"), "{summary}");

        let episodes = dir.join(format!("episodes-{algo}.csv"));
        let output = xtask(&[
            "eval",
            "--checkpoint",
            out.to_str().unwrap(),
            "--disturbance",
            "current_h",
            "--stochastic",
            "--episodes",
            episodes.to_str().unwrap(),
        ]);
        assert!(output.status.success(), "{output:?}");
        let stdout = String::from_utf8(output.stdout).unwrap();
        assert!(
            stdout.contains("discounted") && stdout.contains("reached goal"),
            "{stdout}"
        );
        assert_eq!(
            std::fs::read_to_string(&episodes).unwrap().lines().count(),
            101
        );

        // Episodes are never written over the command's inputs or the run.
        let checkpoint = out.join("checkpoint.json");
        let kept = std::fs::read(&checkpoint).unwrap();
        let starts = dir.join("starts.csv");
        std::fs::write(&starts, "x,y,vx,vy\n3.0,4.0,0.0,0.0\n").unwrap();
        for (extra, target, expected) in [
            (vec![], checkpoint.clone(), "an input of this command"),
            (
                vec![],
                out.join("summary.md"),
                "would overwrite a file of the run",
            ),
            (
                vec![],
                out.join("log_vehicle.csv"),
                "would overwrite a file of the run",
            ),
            (
                vec!["--starts", starts.to_str().unwrap()],
                starts.clone(),
                "an input of this command",
            ),
        ] {
            let mut args = vec![
                "eval",
                "--checkpoint",
                out.to_str().unwrap(),
                "--disturbance",
                "swirl",
                "--episodes",
                target.to_str().unwrap(),
            ];
            args.extend(extra);
            let output = xtask(&args);
            let stderr = String::from_utf8(output.stderr).unwrap();
            assert!(
                !output.status.success() && stderr.contains(expected),
                "{target:?}: {stderr}"
            );
        }
        assert_eq!(std::fs::read(&checkpoint).unwrap(), kept);
        assert!(std::fs::read_to_string(&starts).unwrap().starts_with("x,y"));
        // A run before its first checkpoint is a run too: its config, its
        // log and its lock (here a folder holding only a config, or only a
        // lock).
        for (file, present) in [
            ("config.toml", "config.toml"),
            ("log_vehicle.csv", "config.toml"),
            ("log_vehicle.csv", ".lock"),
        ] {
            let young = dir.join(format!("young-{present}"));
            std::fs::create_dir_all(&young).unwrap();
            std::fs::write(young.join(present), "kept").unwrap();
            let target = young.join(file);
            let output = xtask(&[
                "eval",
                "--checkpoint",
                out.to_str().unwrap(),
                "--disturbance",
                "swirl",
                "--episodes",
                target.to_str().unwrap(),
            ]);
            let stderr = String::from_utf8(output.stderr).unwrap();
            assert!(
                !output.status.success() && stderr.contains("would overwrite a file of the run"),
                "{target:?}: {stderr}"
            );
            assert_eq!(
                std::fs::read_to_string(young.join(present)).unwrap(),
                "kept"
            );
        }

        // Over a whole suite, against the oracle: one line per field and a
        // summary.
        let suite = workspace_root().join("crates/experiments/tests/data/tiny_suite.toml");
        let output = xtask(&[
            "eval",
            "--checkpoint",
            out.to_str().unwrap(),
            "--suite",
            suite.to_str().unwrap(),
        ]);
        assert!(output.status.success(), "{output:?}");
        let stdout = String::from_utf8(output.stdout).unwrap();
        for line in [
            "| swirl-1 | swirl |",
            "| constant-1 | constant |",
            "| sum-1 | sum |",
        ] {
            assert!(stdout.contains(line), "{line} missing in {stdout}");
        }
        assert!(stdout.contains("steps behind the oracle: "), "{stdout}");

        // Attacked, with the report written out.
        let report = dir.join(format!("attack-{algo}"));
        let attack = |into: &std::path::Path| {
            xtask(&[
                "attack",
                "--checkpoint",
                out.to_str().unwrap(),
                "--iterations",
                "2",
                "--quiet",
                "--out",
                into.to_str().unwrap(),
            ])
        };
        // A killed attack's temporary, however young, goes: every writer of
        // the folder's files holds its lock (one was left for a minute).
        std::fs::create_dir_all(&report).unwrap();
        let dead = report.join(".attacker.json.1.0000000000000000.0.tmp");
        std::fs::write(&dead, "half").unwrap();
        let output = attack(&report);
        assert!(!dead.exists(), "{algo}");
        let stdout = String::from_utf8(output.stdout).unwrap();
        for attacker in ["| none |", "| random |", "| analytic |", "| trained |"] {
            assert!(stdout.contains(attacker), "{attacker} missing in {stdout}");
        }
        assert!(stdout.contains("worst case: "), "{stdout}");
        for file in ["attack.json", "attacker.json", "log_attacker.csv"] {
            assert!(report.join(file).exists(), "{algo}: no {file}");
        }
        // The attacker is a network alone: evaluated as a vehicle, it is
        // refused saying so (it said only "missing field `format`").
        let output = xtask(&[
            "eval",
            "--checkpoint",
            report.join("attacker.json").to_str().unwrap(),
            "--disturbance",
            "swirl",
        ]);
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            !output.status.success()
                && stderr.contains("it is a network alone, not a training checkpoint (an attacker"),
            "{stderr}"
        );
        // A second attack into the same folder is refused, before any work.
        let first = std::fs::read(report.join("attack.json")).unwrap();
        let output = attack(&report);
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            !output.status.success() && stderr.contains("already holds an attack report"),
            "{stderr}"
        );
        assert_eq!(std::fs::read(report.join("attack.json")).unwrap(), first);
        // So is one into a folder another process works in (its lock held:
        // an attack running into it, or the run training there): two at
        // once both passed the check above and mixed their files.
        let busy = dir.join(format!("busy-{algo}"));
        std::fs::create_dir_all(&busy).unwrap();
        let held = std::fs::File::create(busy.join(".lock")).unwrap();
        held.try_lock().unwrap();
        let output = attack(&busy);
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            !output.status.success() && stderr.contains("is in use by another process"),
            "{stderr}"
        );
        assert!(!busy.join("attack.json").exists());
        drop(held);
        // The run's own folder takes the report beside the agent: its files
        // are not the attack's.
        let run_files: Vec<_> = ["checkpoint.json", "config.toml", "log_vehicle.csv"]
            .iter()
            .map(|file| std::fs::read(out.join(file)).unwrap())
            .collect();
        let output = attack(&out);
        assert!(output.status.success(), "{output:?}");
        // The same attack (its log's timings aside).
        for file in ["attack.json", "attacker.json"] {
            assert_eq!(
                std::fs::read(out.join(file)).unwrap(),
                std::fs::read(report.join(file)).unwrap(),
                "{algo}: {file}"
            );
        }
        assert!(out.join("log_attacker.csv").exists(), "{algo}");
        for (file, bytes) in ["checkpoint.json", "config.toml", "log_vehicle.csv"]
            .iter()
            .zip(&run_files)
        {
            assert_eq!(&std::fs::read(out.join(file)).unwrap(), bytes, "{file}");
        }

        // Resuming a finished run trains nothing more and succeeds: every
        // file of the run is as it was.
        let before: Vec<(String, Vec<u8>)> = folder_files(&out);
        assert!(
            before.iter().any(|(name, _)| name == "log_vehicle.csv"),
            "{before:?}"
        );
        // `train --resume` of the run in `dir` with its settings.
        let resume = |dir: &Path| {
            let mut args = vec![
                "train",
                "--config",
                config.to_str().unwrap(),
                "--out",
                dir.to_str().unwrap(),
                "--quiet",
                "--resume",
            ];
            args.extend(extra.iter().copied());
            let output = xtask(&args);
            assert!(output.status.success(), "{output:?}");
        };
        resume(&out);
        assert_eq!(
            folder_files(&out),
            before,
            "resuming a finished run changed it"
        );
        // A new run into the same directory is refused.
        let output = xtask(&[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!output.status.success());

        // A run stopped before it wrote its config.toml (killed at its
        // first write) kept nothing but its lock and a temporary: resuming
        // it was refused as "no run" whatever was given.
        let early = dir.join(format!("early-{algo}"));
        std::fs::create_dir_all(&early).unwrap();
        std::fs::write(early.join(".lock"), "").unwrap();
        std::fs::write(early.join(".config.toml.1.0000000000000000.0.tmp"), "half").unwrap();
        let output = xtask(&[
            "train",
            "--resume",
            "--out",
            early.to_str().unwrap(),
            "--quiet",
        ]);
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            !output.status.success()
                && stderr.contains("it was stopped before its config.toml was written"),
            "{stderr}"
        );
        // Resumed with its settings, it starts over and ends as the run that
        // never stopped.
        resume(&early);
        for file in ["checkpoint.json", "config.toml", "summary.json"] {
            assert_eq!(
                std::fs::read(early.join(file)).unwrap(),
                std::fs::read(out.join(file)).unwrap(),
                "{algo}: {file}"
            );
        }
        assert!(!early.join(".config.toml.1.0000000000000000.0.tmp").exists());

        // A hand-edited checkpoint is refused by its checksum, naming the
        // file.
        let checkpoint = out.join("checkpoint.json");
        let text = std::fs::read_to_string(&checkpoint).unwrap();
        let edited = dir.join(format!("edited-{algo}.json"));
        std::fs::write(&edited, text.replacen("\"data\":[", "\"data\":[1e30,", 1)).unwrap();
        let output = xtask(&[
            "eval",
            "--checkpoint",
            edited.to_str().unwrap(),
            "--disturbance",
            "swirl",
        ]);
        assert_eq!(output.status.code(), Some(1), "{output:?}");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            stderr.contains(edited.to_str().unwrap()) && stderr.contains("checksum"),
            "{stderr}"
        );

        // A checkpoint from before checksums whose log-std is absurd (its
        // sampled actions would be infinite): refused when read, naming the
        // file and the log-std, without a panic. (An evaluation that meets
        // a non-finite action says where: `experiments`' eval tests.)
        let from = text.find("\"checksum\":\"").unwrap();
        let to = from + text[from..].find("\",").unwrap() + 2;
        let old = format!("{}{}", &text[..from], &text[to..]);
        let open = old.find("\"data\":[").unwrap() + "\"data\":[".len();
        let close = open + old[open..].find(']').unwrap();
        let count = old[open..close].split(',').count();
        let huge = format!(
            "{}{}{}",
            &old[..open],
            vec!["1e30"; count].join(","),
            &old[close..]
        );
        let absurd = dir.join(format!("absurd-{algo}.json"));
        std::fs::write(&absurd, huge).unwrap();
        let output = xtask(&[
            "eval",
            "--checkpoint",
            absurd.to_str().unwrap(),
            "--disturbance",
            "swirl",
            "--stochastic",
        ]);
        assert_eq!(output.status.code(), Some(1), "{output:?}");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(
            stderr.contains(absurd.to_str().unwrap())
                && stderr.contains("log-std 1")
                && stderr.contains("is past 20: the run diverged"),
            "{stderr}"
        );
    }
}

/// Every file of a run folder but its lock, by name, with its bytes.
fn folder_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.file_name().is_some_and(|name| name != ".lock"))
        .map(|path| {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn bad_training_input_is_one_line_and_leaves_no_run() {
    let dir = temp_dir("badtrain");
    let unknown_key = dir.join("unknown.toml");
    std::fs::write(&unknown_key, "algo = \"ppo\"\n[ppo]\nlearning_rate = 3\n").unwrap();
    let missing = dir.join("missing.toml");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--algo".into(), "dqn".into()],
            "error: unknown algorithm `dqn`: expected ppo or rarl",
        ),
        (
            vec![
                "--algo".into(),
                "rarl".into(),
                "--memory".into(),
                "history9".into(),
            ],
            "error: --memory: `memory.history` must be in 1..=8, got 9",
        ),
        (
            vec![
                "--algo".into(),
                "rarl".into(),
                "--disturbance".into(),
                "tornado".into(),
            ],
            "error: unknown disturbance `tornado`",
        ),
        (
            vec!["--config".into(), missing.display().to_string()],
            "error: cannot read config file",
        ),
        (
            vec!["--config".into(), unknown_key.display().to_string()],
            "unknown field `learning_rate`",
        ),
        (
            vec![
                "--algo".into(),
                "ppo".into(),
                "--iterations".into(),
                "0".into(),
            ],
            "error: --iterations must be at least 1, got 0",
        ),
    ];
    for (extra, message) in cases {
        let out = dir.join("run");
        let mut args = vec![
            "train".to_owned(),
            "--out".to_owned(),
            out.display().to_string(),
        ];
        args.extend(extra.clone());
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = xtask(&args);
        assert!(!output.status.success(), "{extra:?} succeeded");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{extra:?}: {stderr}");
        assert!(!out.exists(), "{extra:?} left a run directory");
    }
}

#[test]
fn a_bad_sweep_profile_fails_before_any_job() {
    let dir = temp_dir("badprofile");
    let profile = dir.join("bad.toml");
    let text = std::fs::read_to_string(workspace_root().join("configs/quick.toml"))
        .unwrap()
        .replace("\"baseline\"", "\"dqn\"")
        .replace("name = \"quick\"", "name = \"bad\"");
    std::fs::write(&profile, text).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce", "--config", profile.to_str().unwrap()])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("method `dqn` is neither built in"),
        "{stderr}"
    );
    assert!(!dir.join("runs").exists() && !dir.join("results").exists());
}

#[test]
fn a_bad_suite_file_names_its_line_and_parameter() {
    let dir = temp_dir("badsuite");
    let text = std::fs::read_to_string(
        workspace_root().join("crates/experiments/tests/data/tiny_suite.toml"),
    )
    .unwrap()
    .replace("b = -0.6", "b = inf");
    let suite = dir.join("suite.toml");
    std::fs::write(&suite, &text).unwrap();
    let line = text.lines().position(|l| l.contains("b = inf")).unwrap() + 1;
    let run = tiny_run(&dir);
    // A freshly drawn suite scores (one line per field of its five
    // families)...
    let drawn = dir.join("drawn.toml");
    let output = xtask(&[
        "suite",
        "--out",
        drawn.to_str().unwrap(),
        "--per-family",
        "1",
        "--starts",
        "3",
        "--no-oracle",
    ]);
    assert!(output.status.success(), "{output:?}");
    let output = xtask(&[
        "eval",
        "--checkpoint",
        run.to_str().unwrap(),
        "--suite",
        drawn.to_str().unwrap(),
        "--no-oracle",
    ]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert_eq!(
        stdout.lines().filter(|l| l.contains("-1 | ")).count(),
        5,
        "{stdout}"
    );
    // ...and the bad one is refused before any work, naming the file, the
    // line and the parameter.
    let output = xtask(&[
        "eval",
        "--checkpoint",
        run.to_str().unwrap(),
        "--suite",
        suite.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains(&format!("suite file {}, line {line}", suite.display()))
            && stderr.contains("swirl: parameter `b` must be finite, got inf"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}

#[test]
fn robust_training_with_nature_of_its_own_and_domain_randomisation() {
    let dir = temp_dir("variants");
    // Robust training against an angle nature that persists, observing the
    // last thrust.
    let config = tiny_config(&dir, "rarl");
    append(
        &config,
        "[nature]\nparametrisation = \"angle\"\npersistence = 0.9\nbudget_warmup = 2\n",
    );
    let out = dir.join("rarl");
    let output = xtask(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--memory",
        "state_action",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(output.status.success(), "{output:?}");
    let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        written.contains("memory = \"state_action\"") && written.contains("[nature]"),
        "{written}"
    );
    // Domain randomisation: PPO with fields drawn per episode, observing
    // the disturbance it measures; evaluated under one field, it meets that
    // field only.
    let config = tiny_config(&dir, "ppo");
    append(
        &config,
        "[env.randomized_disturbance]\nmagnitude = [0.1, 0.5]\n",
    );
    let out = dir.join("dr");
    let output = xtask(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--memory",
        "estimate",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(output.status.success(), "{output:?}");
    let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(written.contains("memory = \"estimate\""), "{written}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| disturbance"))
        .collect();
    assert_eq!(rows.len(), 4, "{stdout}");
    // Four fields, four different rows (a randomised evaluation would give
    // one row four times).
    let cells: Vec<&str> = rows.iter().map(|r| r.split('|').nth(2).unwrap()).collect();
    assert!(cells.windows(2).any(|w| w[0] != w[1]), "{stdout}");
    // A nature section does not fit PPO.
    append(&config, "[nature]\nbudget = 0.3\n");
    let output = xtask(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--out",
        dir.join("refused").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("`nature` fits only algo `rarl`"),
        "{stderr}"
    );
}

#[test]
fn a_second_sweep_of_a_profile_is_refused_while_one_runs() {
    let dir = temp_dir("locked");
    let data = workspace_root().join("crates/experiments/tests/data");
    for file in ["tiny.toml", "tiny_suite.toml"] {
        std::fs::copy(data.join(file), dir.join(file)).unwrap();
    }
    // Another process's sweep holds the profile's lock.
    let held = experiments::FolderLock::acquire(&dir.join("results/tiny"), "held").unwrap();
    let output = xtask_in(&dir, &["reproduce", "--config", "tiny.toml", "--quiet"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("profile `tiny` is in use by another process"),
        "{stderr}"
    );
    assert!(!dir.join("runs").exists(), "the refused sweep trained");
    drop(held);
    // Another shard's claim is shared: a shard runs beside it, and the
    // whole sweep waits for both.
    let other_shard =
        experiments::FolderLock::acquire_shared(&dir.join("results/tiny"), "held").unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce", "--config", "tiny.toml", "--quiet"])
        .args(["--shard", "2/16", "--threads", "1"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("jobs of other shards have no current result yet"),
        "{stderr}"
    );
    let output = xtask_in(&dir, &["reproduce", "--config", "tiny.toml", "--quiet"]);
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        !output.status.success() && stderr.contains("profile `tiny` is in use by another process"),
        "{stderr}"
    );
    drop(other_shard);
    // And --threads 0 is refused rather than run on one.
    let output = xtask_in(
        &dir,
        &["reproduce", "--config", "tiny.toml", "--threads", "0"],
    );
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("--threads must be at least 1, got 0"),
        "{stderr}"
    );
}

#[test]
fn huge_values_are_refused_when_read_never_a_panic() {
    let dir = temp_dir("huge");
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_owned()
    };
    let swirl = write(
        "swirl.toml",
        "kind = \"swirl\"\nb = 1e308\nx0 = 0.0\ny0 = 0.0\n",
    );
    let constant = write(
        "constant.toml",
        "kind = \"constant\"\na = 1e200\nalpha = 0.0\n",
    );
    let starts = write("starts.csv", "x,y,vx,vy\n1e300,0,0,0\n");
    let config = |name: &str, env: &str, ppo: &str| {
        write(
            name,
            &format!(
                "algo = \"ppo\"\ncheckpoint_every = 1\n{env}[ppo]\niterations = 1\nn_envs = 2\nn_steps = 10\n{ppo}\n[ppo.update]\nmode = \"minibatch\"\nepochs = 1\nminibatches = 2\nmax_grad_norm = 0.5\ntarget_kl = 0.0\n"
            ),
        )
    };
    let bound = config(
        "bound.toml",
        "[env]\nstart_position_bound = 1e308\n",
        "hidden_sizes = [8]",
    );
    let log_std = config(
        "logstd.toml",
        "",
        "hidden_sizes = [8]\nlog_std_init = 100.0",
    );
    let wide = config("wide.toml", "", "hidden_sizes = [100000, 100000]");
    let out = dir.join("run").to_str().unwrap().to_owned();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["baseline", "--disturbance", &swirl],
            "swirl: parameter `b` must be at most 100 in size (the thrust is 1), got 1e308",
        ),
        (
            vec!["oracle", "--disturbance", &constant],
            "constant: parameter `a` must be at most 100 in size",
        ),
        (
            vec!["baseline", "--starts", &starts],
            "line 2: `x` must be within 1000 m of the goal, got 1e300",
        ),
        (
            vec!["train", "--config", &bound, "--out", &out],
            "`start_position_bound` must be in [0, 1000] metres, got 1e308",
        ),
        (
            vec!["train", "--config", &log_std, "--out", &out],
            "`log_std_init` must be in [-20, 5]",
        ),
        (
            vec!["train", "--config", &wide, "--out", &out],
            "`hidden_sizes` must be at most 16 layers of widths from 1 to 4096, got [100000, 100000]",
        ),
    ];
    for (args, message) in cases {
        let output = xtask(&args);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {output:?}");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(stderr.contains(message), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    }
    assert!(!dir.join("run").exists());
}

#[test]
fn references_labels_and_outputs_say_what_they_are() {
    let dir = temp_dir("labels");
    // Other starts: no reference columns (they are the paper's starts').
    let starts = dir.join("starts.csv");
    std::fs::write(&starts, "x,y,vx,vy\n3.0,4.0,0.0,0.0\n").unwrap();
    let output = xtask(&[
        "baseline",
        "--starts",
        starts.to_str().unwrap(),
        "--disturbance",
        "swirl",
    ]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(
        !stdout.contains("reference") && !stdout.contains("-79.117"),
        "{stdout}"
    );
    // A field file called swirl.toml is not the paper's swirl: it is called
    // by its path, has no reference, and gives the table two rows apart.
    let own = dir.join("swirl.toml");
    std::fs::write(&own, "kind = \"swirl\"\nb = -0.2\nx0 = 2.0\ny0 = 2.0\n").unwrap();
    let own = own.to_str().unwrap();
    let output = xtask(&["baseline", "--disturbance", "swirl", "--disturbance", own]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(
        stdout.contains("| swirl | -79.117 ± 25.15 | -79.117 ± 25.15 |"),
        "{stdout}"
    );
    let own_row = stdout
        .lines()
        .find(|l| l.starts_with(&format!("| {own} |")))
        .unwrap();
    assert!(own_row.contains("| | |"), "{own_row}");
    // The oracle writes it beside, not over, the paper's swirl.
    let output = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "oracle",
            "--disturbance",
            own,
            "--starts",
            starts.to_str().unwrap(),
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let written: Vec<String> = std::fs::read_dir(dir.join("results/oracle"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        written.len() == 1 && written[0] != "swirl.csv",
        "{written:?}"
    );
    // An output that cannot be written is found before the work.
    std::fs::write(dir.join("plain"), "x").unwrap();
    let blocked = dir.join("plain/plans.csv");
    let output = xtask(&[
        "oracle",
        "--disturbance",
        "swirl",
        "--out",
        blocked.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1), "{output:?}");
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains(&format!("cannot write {}", blocked.display())),
        "{stderr}"
    );
}

#[test]
fn a_second_profile_file_of_the_same_name_is_told_it_shares_the_results() {
    let dir = quick_copy("same-name");
    std::fs::copy(
        dir.join("configs/quick.toml"),
        dir.join("configs/other.toml"),
    )
    .unwrap();
    let table = |profile: &str| xtask_in(&dir, &["table", "--check", "--config", profile]);
    // The same settings: the tables differ only by the file they name.
    let output = table("configs/other.toml");
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("was made from the profile configs/quick.toml; configs/other.toml has the same `name` (`quick`)"),
        "{stderr}"
    );
    let output = table("configs/quick.toml");
    assert!(output.status.success(), "{output:?}");
    assert!(
        !String::from_utf8(output.stderr)
            .unwrap()
            .contains("was made from")
    );
}

#[test]
fn reproduce_says_which_jobs_it_makes_again_and_why() {
    // Without a terminal nothing said which jobs a sweep made again.
    let dir = quick_copy("what-will-run");
    let job = dir.join("results/quick/jobs/baseline-swirl.json");
    let text = std::fs::read_to_string(&job).unwrap();
    let edited = text.replacen("\"b\":0.5,", "\"b\":0.25,", 1);
    assert_ne!(edited, text);
    std::fs::write(&job, edited).unwrap();
    let output = xtask_in(&dir, &["reproduce", "--quiet", "--threads", "1"]);
    assert!(output.status.success(), "{output:?}");
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains(" jobs to run: 0 without a result, 1 whose result is stale")
            && stderr.contains("baseline-swirl.json: it was scored under other settings")
            && stderr.contains("\"b\":0.25"),
        "{stderr}"
    );
    // Made again as committed.
    assert_eq!(
        std::fs::read_to_string(&job).unwrap(),
        std::fs::read_to_string(workspace_root().join("results/quick/jobs/baseline-swirl.json"))
            .unwrap()
    );
}

#[test]
fn a_stale_job_result_says_why() {
    let dir = quick_copy("stale-why");
    let job = dir.join("results/quick/jobs/ppo-swirl-seed0.json");
    let text = std::fs::read_to_string(&job).unwrap();
    std::fs::write(
        &job,
        text.replacen("\"iterations\":200", "\"iterations\":201", 1),
    )
    .unwrap();
    // Two more: every job without a current result is named (only the
    // first was).
    let second = dir.join("results/quick/jobs/ppo-swirl-seed1.json");
    let text = std::fs::read_to_string(&second).unwrap();
    std::fs::write(
        &second,
        text.replacen("\"iterations\":200", "\"iterations\":202", 1),
    )
    .unwrap();
    std::fs::remove_file(dir.join("results/quick/jobs/baseline-swirl.json")).unwrap();
    let output = xtask_in(&dir, &["table", "--check"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("job ppo-swirl-seed0's result is stale")
            && stderr.contains("ppo.iterations (201 against 200)")
            && stderr.contains("job ppo-swirl-seed1's result is stale")
            && stderr.contains("ppo.iterations (202 against 200)")
            && stderr.contains("job baseline-swirl has no result")
            && stderr.contains("3 of the "),
        "{stderr}"
    );
}

#[test]
fn a_suite_of_no_fields_or_no_starts_is_refused_by_its_flag() {
    let dir = temp_dir("emptysuite");
    let out = dir.join("suite.toml");
    for flag in ["--per-family", "--starts"] {
        let output = xtask(&["suite", "--out", out.to_str().unwrap(), flag, "0"]);
        assert!(!output.status.success(), "{output:?}");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(stderr.contains(flag), "{flag}: {stderr}");
        assert!(!out.exists(), "{flag}: a file was written");
    }
}

/// A tiny PPO config ([`tiny_config`]) whose learning rates do not anneal,
/// so that its run may train on to more iterations; written to `dir`.
fn config_that_trains_on(dir: &Path) -> PathBuf {
    let config = tiny_config(dir, "ppo");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text.replace("[ppo]\n", "[ppo]\nanneal_lr = false\n"),
    )
    .unwrap();
    config
}

#[test]
fn a_run_resumes_under_its_own_config_without_restating_it() {
    let dir = temp_dir("own-config");
    let config = config_that_trains_on(&dir);
    let train = |out: &str, extra: &[&str]| {
        let mut args = vec!["train", "--quiet", "--out", out];
        args.extend(extra);
        xtask(&args)
    };
    let (straight, resumed) = (dir.join("straight"), dir.join("resumed"));
    let (straight, resumed) = (straight.to_str().unwrap(), resumed.to_str().unwrap());
    let config = config.to_str().unwrap();
    let flags = ["--config", config, "--disturbance", "swirl", "--iterations"];
    let output = train(straight, &[&flags[..], &["3"]].concat());
    assert!(output.status.success(), "{output:?}");
    let output = train(resumed, &[&flags[..], &["2"]].concat());
    assert!(output.status.success(), "{output:?}");
    // Neither --config nor --disturbance: the run's own config.toml.
    let output = train(resumed, &["--resume", "--iterations", "3"]);
    assert!(output.status.success(), "{output:?}");
    let checkpoint = |run: &str| std::fs::read(Path::new(run).join("checkpoint.json")).unwrap();
    assert_eq!(checkpoint(resumed), checkpoint(straight));
    // A flag that changes the run is still refused, naming the key.
    let output = train(resumed, &["--resume", "--seed", "5"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("ppo.seed (0 against 5)"),
        "{stderr}"
    );
}

#[test]
fn a_lengthening_stopped_before_its_first_checkpoint_is_taken_up_again() {
    // A resume to more iterations writes the longer config.toml, then
    // trains; a full disk or a kill before its first checkpoint leaves
    // config.toml ahead of the checkpoint (and the summaries removed).
    // Resuming again, with or without --iterations, trains on to the same
    // run as a straight one.
    let dir = temp_dir("stopped-lengthening");
    let config = config_that_trains_on(&dir);
    let config = config.to_str().unwrap();
    let straight = dir.join("straight");
    let flags = [
        "train",
        "--quiet",
        "--config",
        config,
        "--disturbance",
        "swirl",
    ];
    let output = xtask(
        &[
            &flags[..],
            &["--iterations", "3", "--out", straight.to_str().unwrap()],
        ]
        .concat(),
    );
    assert!(output.status.success(), "{output:?}");
    for again in [&["--resume"][..], &["--resume", "--iterations", "3"]] {
        let run = dir.join(format!("run{}", again.len()));
        let out = run.to_str().unwrap();
        let output = xtask(&[&flags[..], &["--iterations", "2", "--out", out]].concat());
        assert!(output.status.success(), "{output:?}");
        // The state a lengthening to 3 leaves when stopped before it saves.
        let stored = std::fs::read_to_string(run.join("config.toml")).unwrap();
        assert!(stored.contains("iterations = 2\n"), "{stored}");
        std::fs::write(
            run.join("config.toml"),
            stored.replace("iterations = 2\n", "iterations = 3\n"),
        )
        .unwrap();
        std::fs::remove_file(run.join("summary.json")).unwrap();
        std::fs::remove_file(run.join("summary.md")).unwrap();
        let output = xtask(&[&["train", "--quiet", "--out", out][..], again].concat());
        assert!(output.status.success(), "{again:?}: {output:?}");
        for file in ["checkpoint.json", "config.toml", "summary.json"] {
            assert_eq!(
                std::fs::read(run.join(file)).unwrap(),
                std::fs::read(straight.join(file)).unwrap(),
                "{again:?}: {file}"
            );
        }
    }
}

#[test]
fn a_run_whose_folder_or_files_are_removed_while_it_trains_stops_with_an_error() {
    // They were made again: the run went on from a later iteration with a
    // log that lacked the rows before, its lock gone, and exited 0.
    let dir = temp_dir("removed-mid-run");
    let config = tiny_config(&dir, "ppo");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text.replace("iterations = 2", "iterations = 100000")
            .replace("checkpoint_every = 1", "checkpoint_every = 1000000"),
    )
    .unwrap();
    type Removal = fn(&Path);
    let removals: [(&str, Removal, &str); 4] = [
        (
            "log",
            |run| std::fs::remove_file(run.join("log_vehicle.csv")).unwrap(),
            "the run's log was removed",
        ),
        (
            "lock",
            |run| std::fs::remove_file(run.join(".lock")).unwrap(),
            "was removed or replaced while in use",
        ),
        (
            "config",
            |run| std::fs::remove_file(run.join("config.toml")).unwrap(),
            "config.toml was removed",
        ),
        (
            "folder",
            // Moved away at once, then removed.
            |run| {
                let gone = run.with_extension("gone");
                std::fs::rename(run, &gone).unwrap();
                std::fs::remove_dir_all(gone).unwrap();
            },
            "was removed or replaced while in use",
        ),
    ];
    for (what, remove, message) in removals {
        let run = dir.join(what);
        let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["train", "--quiet", "--disturbance", "swirl", "--config"])
            .arg(&config)
            .arg("--out")
            .arg(&run)
            .current_dir(workspace_root())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Once it has logged a few iterations.
        let log = run.join("log_vehicle.csv");
        let started = std::time::Instant::now();
        while std::fs::read_to_string(&log).map_or(0, |t| t.lines().count()) < 4 {
            assert!(started.elapsed().as_secs() < 600, "{what}: no rows logged");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        remove(&run);
        // It stops at its next iteration; a run that trains on is stopped
        // here, and fails the test.
        let started = std::time::Instant::now();
        while child.try_wait().unwrap().is_none() {
            if started.elapsed().as_secs() > 300 {
                child.kill().unwrap();
                panic!("{what}: the run trained on");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let output = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{what}: {stderr}");
        // A folder removed between two of an iteration's checks is found
        // missing by the next: its lock's, its config's, or its log's, each
        // message true of it (CI saw all three).
        let found = if what == "folder" {
            [
                message,
                "config.toml was removed",
                "the run's log was removed",
            ]
            .iter()
            .any(|m| stderr.contains(m))
        } else {
            stderr.contains(message)
        };
        assert!(found, "{what}: {stderr}");
        // Nothing was made again.
        match what {
            "folder" => assert!(!run.exists(), "{what}: the folder was made again"),
            "log" => assert!(!log.exists(), "{what}: the log was made again"),
            _ => {}
        }
    }
}

/// The columns `docs/outputs.md` documents under each of its sections, in
/// order (the first cell of each row of its tables).
fn documented_columns() -> Vec<(String, Vec<String>)> {
    let text = std::fs::read_to_string(workspace_root().join("docs/outputs.md")).unwrap();
    let mut sections: Vec<(String, Vec<String>)> = Vec::new();
    for line in text.lines() {
        if let Some(title) = line.strip_prefix("## ") {
            sections.push((title.to_owned(), Vec::new()));
        } else if let Some(rest) = line.strip_prefix("| `")
            && let Some((column, _)) = rest.split_once("` |")
        {
            sections.last_mut().unwrap().1.push(column.to_owned());
        }
    }
    sections
}

/// The header row of a CSV file.
fn header(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect()
}

#[test]
fn the_output_columns_are_those_documented() {
    let dir = temp_dir("documented-columns");
    let run = tiny_run(&dir);
    let starts = dir.join("starts.csv");
    std::fs::write(&starts, "x,y,vx,vy\n3.0,4.0,0.0,0.0\n").unwrap();
    let episodes = dir.join("episodes");
    let output = xtask(&[
        "baseline",
        "--disturbance",
        "swirl",
        "--starts",
        starts.to_str().unwrap(),
        "--episodes",
        episodes.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    let plans = dir.join("plans.csv");
    let output = xtask(&[
        "oracle",
        "--disturbance",
        "zero",
        "--starts",
        starts.to_str().unwrap(),
        "--out",
        plans.to_str().unwrap(),
        "--random-guesses",
        "0",
        "--max-iterations",
        "1",
    ]);
    assert!(output.status.success(), "{output:?}");
    let quick = workspace_root().join("results/quick");
    let files = [
        ("Training logs", run.join("log_vehicle.csv")),
        ("Episodes", episodes.join("baseline_swirl.csv")),
        ("The oracle's plans", plans),
        ("Table 1", quick.join("table.csv")),
        ("Robustness:", quick.join("robustness.csv")),
        ("Robustness per field", quick.join("robustness_fields.csv")),
    ];
    let sections = documented_columns();
    assert_eq!(sections.len(), files.len(), "{sections:?}");
    for ((title, documented), (starts_with, file)) in sections.iter().zip(&files) {
        assert!(title.starts_with(starts_with), "{title}");
        let mut written = header(file);
        // One column per family of the suite, documented as a pattern.
        if let Some(at) = documented.iter().position(|c| c == "behind_<family>") {
            let families = written
                .iter()
                .filter(|c| c.starts_with("behind_") && !c.starts_with("behind_oracle"))
                .count();
            assert!(families > 0, "{written:?}");
            written.splice(at..at + families, ["behind_<family>".to_owned()]);
        }
        assert_eq!(&written, documented, "{title}: {}", file.display());
    }
}

#[test]
fn a_profile_outside_the_current_folder_is_named_alike_however_spelled() {
    // Its README quoted the path as typed, so `table --check` failed on
    // another spelling of the same file.
    let dir = temp_dir("outside-profile");
    let work = dir.join("work");
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let root = workspace_root();
    std::fs::copy(
        root.join("configs/paper-swirl.toml"),
        elsewhere.join("paper-swirl.toml"),
    )
    .unwrap();
    copy_dir(
        &root.join("results/paper-swirl"),
        &work.join("results/paper-swirl"),
    );
    let table = |config: &str, check: bool| {
        let mut args = vec!["table", "--config", config];
        if check {
            args.push("--check");
        }
        xtask_in(&work, &args)
    };
    let absolute = elsewhere.join("paper-swirl.toml");
    let output = table(absolute.to_str().unwrap(), false);
    assert!(output.status.success(), "{output:?}");
    for spelling in [
        "../elsewhere/paper-swirl.toml",
        "./../elsewhere/./paper-swirl.toml",
    ] {
        let output = table(spelling, true);
        assert!(output.status.success(), "{spelling}: {output:?}");
    }
    let readme = std::fs::read_to_string(work.join("results/paper-swirl/README.md")).unwrap();
    let canonical = std::fs::canonicalize(&absolute).unwrap();
    assert!(
        readme.contains(&format!("--config {}", canonical.display())),
        "{readme}"
    );
}
