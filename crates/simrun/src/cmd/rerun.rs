//! `simrun rerun RESULT.json [--map M] [--restamp]`: fly a result file's runs again and check every
//! flight.

use crate::progress::Bar;
use anyhow::{Result, bail};
use simrun_harness::summary_table;
use std::path::Path;

/// Fly a result file's runs again and check that every flight comes out the same.
pub fn rerun(
    path: &Path,
    map: Option<&str>,
    threads: Option<usize>,
    worlds_dir: Option<&Path>,
    restamp: bool,
    quiet: bool,
) -> Result<()> {
    let r = simrun_experiment::run::rerun(path, map, threads, worlds_dir, &Bar::new(quiet))?;
    print!("{}", summary_table(&r.new.runs));
    for d in r.differences.iter().take(10) {
        println!(
            "{} flight {}: was {:?} at {:.2} s, now {:?} at {:.2} s",
            d.map, d.was.index, d.was.outcome, d.was.time, d.now.outcome, d.now.time
        );
    }
    if !r.differences.is_empty() {
        bail!(
            "{} of {} flights differ from {}",
            r.differences.len(),
            r.flights,
            path.display()
        );
    }
    println!(
        "reproduced: all {} flights identical to {}",
        r.flights,
        path.display()
    );
    if restamp {
        use simrun_experiment::restamp::{Restamped, after_rerun};
        match after_rerun(path, &r)? {
            Restamped::AlreadyCurrent => println!("the file already carries this fingerprint"),
            Restamped::Changed { from, to } => println!("restamped: {from} -> {to}"),
        }
    }
    Ok(())
}
