//! `simrun rerun RESULT.json [--map M] [--restamp]`: fly a result file's runs again and check every
//! flight.

use anyhow::Result;
use clap::Args;
use simrun_harness::summary_table;
use simrun_progress::Bar;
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
    println!("{}", r.verdict(path)?);
    if a.restamp {
        use simrun_experiment::restamp::{Restamped, after_rerun};
        match after_rerun(path, &r)? {
            Restamped::AlreadyCurrent => println!("the file already carries this fingerprint"),
            Restamped::Changed { from, to } => println!("restamped: {from} -> {to}"),
        }
    }
    Ok(())
}
