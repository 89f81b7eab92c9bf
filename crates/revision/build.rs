//! Stamp the crate with the git revision it was built from.
use std::process::Command;

fn main() {
    let rev = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let dirty = Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()
        .map(|o| !o.stdout.is_empty())
        .unwrap_or(false);
    let rev = if dirty { format!("{rev}-dirty") } else { rev };
    println!("cargo:rustc-env=SIMRUN_GIT_REVISION={rev}");
    // A commit or a staged change moves HEAD or the index; an edit that is not yet staged only
    // changes the sources, so those are watched too (otherwise a binary built from an edited tree
    // would keep the clean revision of the last build that ran this script).
    for p in [
        "../../.git/HEAD",
        "../../.git/index",
        "../../crates",
        "../../Cargo.toml",
        "../../Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={p}");
    }
}
