//! What the command-line tests share: running the binary, and folders.

#[path = "../../../crates/test_support/temp_dir.rs"]
mod temp_dir;
pub use temp_dir::TempDir;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `xtask` with `args` from the workspace root.
pub fn xtask(args: &[&str]) -> Output {
    xtask_in(&workspace_root(), args)
}

/// Runs `xtask` with `args` from `dir`.
pub fn xtask_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("xtask runs")
}

/// The workspace's root folder.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

/// A fresh, empty folder of this test process, named `name`: removed when
/// the test passes.
pub fn temp_dir(name: &str) -> TempDir {
    TempDir::new(&format!("xtask-test-{name}"))
}

/// A tiny training config, written to `dir`.
pub fn tiny_config(dir: &std::path::Path, algo: &str) -> PathBuf {
    let path = dir.join(format!("{algo}.toml"));
    let text = format!(
        "algo = \"{algo}\"\ncheckpoint_every = 1\n[ppo]\niterations = 2\nn_envs = 4\nn_steps = 25\nhidden_sizes = [8]\n[ppo.update]\nmode = \"minibatch\"\nepochs = 1\nminibatches = 2\nmax_grad_norm = 0.5\ntarget_kl = 0.0\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// A tiny PPO run ([`tiny_config`]) trained on the constant field, in
/// `dir/run`.
pub fn tiny_run(dir: &std::path::Path) -> PathBuf {
    let config = tiny_config(dir, "ppo");
    let run = dir.join("run");
    let output = xtask(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--disturbance",
        "constant",
        "--out",
        run.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(output.status.success(), "{output:?}");
    run
}
