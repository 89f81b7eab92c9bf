//! The experiment: everything between the simulator and a person at a terminal.
//!
//! It must not know about command lines or terminals: a caller (the `simrun` command line, a Python
//! binding, a cluster job) chooses the settings and shows progress through the `Progress` traits.
//!
//! Modules:
//! - [`run`]: what to fly ([`run::Plan`]), flying it with a journal so that it can be resumed, flying a
//!   result again to check it reproduces;
//! - [`results`]: result files read, checked and written, and their fingerprints;
//! - [`journal`]: the flight journal;
//! - [`spec`]: a run as its caller states it (names, files, overrides), turned into a plan;
//! - [`restamp`]: a result file stamped with a new fingerprint once its flights are shown unchanged;
//! - [`shard`]: a run split into shards, and their files merged back into the run's file;
//! - [`slurm`]: a run's shards as a Slurm job array;
//! - [`gym`]: one flight at a time, stepped by an outside agent (the Python package's environment);
//! - [`gate`]: the regression gate;
//! - [`power`]: what a paired gate of so many flights catches;
//! - [`sweep`]: grids of runs (designs times methods), their paired report and selection rule;
//! - [`envelope`]: the safe-speed envelope, a grid of cruise speeds flown with the ideal camera and
//!   each method, and each method's safe speed (its report is `simrun-report`'s);
//! - [`estimate`]: one frame through a method, outside any flight (`.npy` and PNG out);
//! - [`record`]: recording options and the recording observer.
//!
//! Elsewhere: the embedded world files and the map list are `simrun-maps`'; datasets, training and
//! KITTI are `simrun-learning`'s; Table 6 and the other tables are `simrun-report`'s.

pub mod envelope;
pub mod estimate;
pub mod gate;
pub mod gym;
pub mod journal;
pub mod power;
pub mod record;
pub mod restamp;
pub mod results;
pub mod run;
pub mod shard;
pub mod slurm;
pub mod spec;
pub mod sweep;

/// The git revision this library was built from (`-dirty` with uncommitted changes); result files
/// carry it.
pub use simrun_revision::GIT_REVISION;

/// FNV-1a of the sources and data that define the simulated flights (world, physics, suites, world
/// files): result files carry it, and equal fingerprints mean the same flights.
pub const SIM_FINGERPRINT: &str = env!("SIMRUN_SIM_FINGERPRINT");

/// FNV-1a of the physics sources alone (part of [`SIM_FINGERPRINT`]), which [`restamp`] compares
/// between two binaries.
pub const PHYSICS_FINGERPRINT: &str = env!("SIMRUN_PHYSICS_FINGERPRINT");

/// An error and its causes on one line, each cause left out when the message before it already says
/// it (many errors print their source inside their own message): what the command line and the
/// Python package show.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if out.contains(&s) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&s);
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_error_line_says_each_cause_once() {
        let inner = anyhow::anyhow!("open file failed");
        let e = inner.context("open file failed").context("reading w.bin");
        assert_eq!(super::error_line(&e), "reading w.bin: open file failed");
        let e = anyhow::anyhow!("no such file").context("cannot read suite.toml");
        assert_eq!(
            super::error_line(&e),
            "cannot read suite.toml: no such file"
        );
    }
}
