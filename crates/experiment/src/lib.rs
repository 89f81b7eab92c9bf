//! The experiment: everything between the simulator and a person at a terminal. Runs (what to fly,
//! flying it with a journal so that it can be resumed, result files and their fingerprints, flying a
//! result again to check it reproduces), the regression gate, the recording options, and the world files built into the
//! binary.
//!
//! It must not know about command lines or terminals: a caller (the `simrun` command line, a Python
//! binding, a cluster job) chooses the settings and shows progress through [`run::Progress`].
//!
//! Modules: [`run`] (plans, execution, result files, reruns), [`gate`] (the regression gate), [`journal`] (the flight journal),
//! [`record`] (recording options and the recording observer), [`worlds`] (embedded worlds).

pub mod dataset;
pub mod gate;
pub mod journal;
pub mod record;
pub mod run;
pub mod tables;
pub mod worlds;

/// The git revision this library was built from (`-dirty` with uncommitted changes); result files
/// carry it.
pub const GIT_REVISION: &str = env!("SIMRUN_GIT_REVISION");

/// FNV-1a of the sources and data that define the simulated flights (world, physics, suites, world
/// files): result files carry it, and equal fingerprints mean the same flights.
pub const SIM_FINGERPRINT: &str = env!("SIMRUN_SIM_FINGERPRINT");
