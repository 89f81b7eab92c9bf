//! `simrun rerun RESULT.json [--map M] [--restamp]`: fly a result file's runs again and check every
//! flight.

use crate::progress::Bar;
use anyhow::{Result, bail};
use clap::Args;
use simrun_harness::summary_table;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RerunArgs {
    /// A result file written by simrun.
    pub result: PathBuf,
    /// Fly only this map's flights of the file (e.g. one cell of Table 6).
    #[arg(long)]
    pub map: Option<String>,
    /// Once every flight reproduces, give the file this binary's fingerprint.
    #[arg(long, conflicts_with = "map")]
    pub restamp: bool,
    #[command(flatten)]
    pub common: super::Common,
}

/// Fly a result file's runs again and check that every flight comes out the same.
pub fn run(a: RerunArgs) -> Result<()> {
    let path = a.result.as_path();
    let c = &a.common;
    let r = simrun_experiment::run::rerun(
        path,
        a.map.as_deref(),
        c.threads,
        c.worlds.as_deref(),
        &Bar::new(c.quiet),
    )?;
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
    if a.restamp {
        use simrun_experiment::restamp::{Restamped, after_rerun};
        match after_rerun(path, &r)? {
            Restamped::AlreadyCurrent => println!("the file already carries this fingerprint"),
            Restamped::Changed { from, to } => println!("restamped: {from} -> {to}"),
        }
    }
    Ok(())
}
