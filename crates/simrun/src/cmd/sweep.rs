//! `simrun sweep GRID.toml`: fly a grid of runs (every design of the grid's axes times every
//! method), resumably cell by cell, then write its paired report (`simrun_experiment::sweep`).

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The grid file (see scenarios/*-grid.toml).
    grid: PathBuf,
    /// Write the report from the cells already finished, flying nothing.
    #[arg(long)]
    report_only: bool,
    /// Fly only these methods' cells (comma-separated or repeated, as the grid names them; a
    /// ladder spec's own keys stay with it: `depth255:erase=5,erase_frac=0.25` is one method); the
    /// report still covers every finished cell.
    #[arg(long, value_name = "METHOD,...")]
    only: Vec<String>,
    #[command(flatten)]
    common: super::Common,
}

pub fn run(a: SweepArgs) -> Result<()> {
    if a.common.worlds.is_some() {
        anyhow::bail!("--worlds: a grid flies the embedded worlds (its cells must stay paired)");
    }
    let grid = simrun_experiment::sweep::Grid::load(&a.grid)?;
    if !a.report_only {
        let bar = std::sync::Arc::new(simrun_progress::Bar::new(a.common.quiet));
        // The same command again takes the unfinished cells up (a cell with a journal resumes).
        let stop = crate::interrupt::install(
            crate::interrupt::GoOn::Again,
            "the cell being flown launches no new flight, and the flights in the air finish",
            bar.clone(),
            crate::interrupt::cell_journals_kept(grid.out.clone()),
        );
        let only: Vec<String> = a
            .only
            .iter()
            .flat_map(|m| simrun_methods::ladder::split_methods(m))
            .collect();
        let n = simrun_experiment::sweep::run(&grid, &only, a.common.threads, &*bar, &stop)?;
        if !a.common.quiet {
            eprintln!("simrun: {n} cells flown");
        }
    }
    let path = simrun_report::sweep::write_report(&grid, &a.grid)?;
    if !a.common.quiet {
        eprintln!("report written to {}", path.display());
    }
    Ok(())
}
