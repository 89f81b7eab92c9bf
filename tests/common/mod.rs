//! What the end-to-end tests (`end_to_end.rs`, `envelope.rs`, `faults.rs`) share: the binary run
//! with arguments, its stderr, result files read, and a temporary folder per test binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `simrun` binary run with `args`, to its end.
pub fn simrun(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(args)
        .output()
        .expect("run simrun")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A JSON file read whole.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `name` in a temporary folder of this test binary and process.
#[allow(dead_code)] // not every test binary uses it
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "simrun-{}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The number of lines of a journal (0 when it does not exist).
#[allow(dead_code)] // not every test binary uses it
pub fn journal_lines(p: &Path) -> usize {
    std::fs::read_to_string(p)
        .map(|s| s.lines().count())
        .unwrap_or(0)
}

/// A result file's JSON without its runs' `perf` (wall times differ from run to run).
#[allow(dead_code)] // not every test binary uses it
pub fn without_perf(mut v: serde_json::Value) -> serde_json::Value {
    for r in v["runs"].as_array_mut().unwrap() {
        r.as_object_mut().unwrap().remove("perf");
    }
    v
}
