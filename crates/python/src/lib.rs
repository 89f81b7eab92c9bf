//! # simrun-python
//!
//! The native module (`simrun._simrun`) of simrun's Python package, whose Python side is in
//! `python/simrun/`. It owns the glue between Python objects and the experiment library:
//!
//! - `Session`: one map of a suite flown a flight at a time ([`simrun_experiment::gym`]), under the
//!   package's `simrun.Env` (a `gymnasium.Env`);
//! - `evaluate`: a run ([`simrun_experiment::spec::RunSpec`]) with a built-in method, or with a
//!   Python callable as the depth estimator ([`simrun_methods::external`]); it returns the result
//!   file's JSON and can write the file itself, journalled and resumable like the command line's;
//! - `read_results` and `summary_table`: result files read and checked by simrun's own reader.
//!
//! The bindings are behind the `extension` feature, which maturin turns on, so that a workspace
//! build needs no Python. Without it the crate holds only what the bindings use that needs no
//! Python ([`Lines`]), tested with the workspace.
//!
//! It must not hold experiment logic: what a run, a flight or a result file is lives below.

#[cfg(feature = "extension")]
mod bindings;

use simrun_experiment::run::Progress;
use std::io::Write;
use std::sync::Mutex;

/// Progress as lines on stderr, at most one per `step` flights (and the last), for callers without
/// a terminal bar (a notebook, a log).
pub struct Lines {
    step: usize,
    state: Mutex<(String, usize)>,
}

impl Lines {
    pub fn new(step: usize) -> Lines {
        Lines {
            step: step.max(1),
            state: Mutex::new((String::new(), 0)),
        }
    }

    /// The line shown after `done` of `total` flights of `label`, if one is due.
    pub fn line(&self, done: usize, total: usize) -> Option<String> {
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if done == total || done >= s.1 + self.step {
            s.1 = done;
            Some(format!("simrun: {}: {done}/{total} flights", s.0))
        } else {
            None
        }
    }
}

impl Progress for Lines {
    fn start(&self, label: &str) {
        *self.state.lock().unwrap_or_else(|p| p.into_inner()) = (label.to_string(), 0);
    }
    fn update(&self, done: usize, total: usize) {
        if let Some(l) = self.line(done, total) {
            let _ = writeln!(std::io::stderr(), "{l}");
        }
    }
    fn note(&self, message: &str) {
        let _ = writeln!(std::io::stderr(), "simrun: {message}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_come_every_step_flights_and_at_the_end() {
        let p = Lines::new(10);
        p.start("city / toy");
        let shown: Vec<usize> = (1..=25).filter(|&k| p.line(k, 25).is_some()).collect();
        assert_eq!(shown, vec![10, 20, 25]);
        p.start("blocks / toy");
        assert_eq!(p.line(3, 3).unwrap(), "simrun: blocks / toy: 3/3 flights");
    }
}
