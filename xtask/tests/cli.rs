//! The command line, end to end: output, bad input, the results check.

use std::path::PathBuf;
use std::process::{Command, Output};

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(workspace_root())
        .output()
        .expect("xtask runs")
}

fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("xtask-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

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
    let cases: [(&[&str], &str); 3] = [
        (
            &["baseline", "--disturbance", "tornado"],
            "error: unknown disturbance `tornado`",
        ),
        (
            &["baseline", "--starts", "/nonexistent.csv"],
            "error: cannot read starts file /nonexistent.csv",
        ),
        (&["reproduce", "--bogus"], "unexpected argument '--bogus'"),
    ];
    for (args, message) in cases {
        let output = xtask(args);
        assert!(!output.status.success(), "{args:?} succeeded");
        let stderr = String::from_utf8(output.stderr).unwrap();
        assert!(stderr.contains(message), "{args:?}: {stderr}");
    }
}

#[test]
fn committed_results_are_what_the_code_makes() {
    let output = xtask(&["reproduce", "--check"]);
    assert!(
        output.status.success(),
        "results/quick is stale: {output:?}"
    );
}

#[test]
fn reproduce_check_fails_on_a_stale_table() {
    let dir = temp_dir("stale");
    std::fs::write(dir.join("baseline.md"), "old").unwrap();
    let output = xtask(&["reproduce", "--check", "--out", dir.to_str().unwrap()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(
        stderr.contains("committed results differ from a fresh run"),
        "{stderr}"
    );
}
