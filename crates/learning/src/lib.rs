//! Learning: the part of the experiment that makes and judges networks rather than flying them.
//!
//! Modules:
//! - [`dataset`]: recording a training dataset from flights (RGB, depth, poses; resumable), flown by
//!   the ideal camera or by any run a caller resolves (with the ideal camera taking over near
//!   obstacles, if asked);
//! - [`learn`]: training sessions (checkpoints, resume) and evaluation (Tables 1 and 5);
//! - [`kitti`]: weights files evaluated on KITTI's raw data (Table 2), for users who have it;
//! - [`openloop`]: any method's open-loop metrics on a dataset split, the fixed list of the
//!   depth-vs-crashes study.
//!
//! It must not know about result files, suites of runs, the gate or command lines (a run a dataset
//! is flown under comes resolved, as a [`dataset::Flying`], its description opaque): a caller (the
//! `simrun` command line) chooses the settings and shows progress through the `Progress` traits
//! ([`dataset::DatasetProgress`], [`learn::TrainProgress`]). The flights it records go through the
//! harness, like any other flight.

pub mod dataset;
pub mod kitti;
pub mod learn;
pub mod openloop;
