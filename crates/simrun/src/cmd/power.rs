//! `simrun power`: what the paired gate catches with a given number of flights
//! (`simrun_experiment::power`): the generic table (a regression of a fraction of flights, with chance
//! churn), or a named regression measured on two paired result files.

use anyhow::{Result, bail};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct PowerArgs {
    /// Result file of the reference (what the gate's baseline would hold), with --new.
    #[arg(long, requires = "new")]
    reference: Option<PathBuf>,
    /// Result file of the regression to catch, paired with --reference (same suite and flights).
    #[arg(long, requires = "reference")]
    new: Option<PathBuf>,
    /// Maps of the files to pool (default: all the reference's).
    #[arg(long, value_delimiter = ',')]
    maps: Vec<String>,
    /// Paired flights (generic table) or flights per map (with --reference).
    #[arg(long, value_delimiter = ',', default_values_t = [400usize, 600, 800])]
    flights: Vec<usize>,
    /// Chance churn of the generic table, as fractions of flights flipping each way.
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.02, 0.05])]
    churn: Vec<f64>,
}

pub fn run(a: PowerArgs) -> Result<()> {
    if a.flights.contains(&0) || a.flights.iter().any(|&n| n > 100_000) {
        bail!("--flights: each count must be 1 to 100000");
    }
    if let (Some(r), Some(n)) = (&a.reference, &a.new) {
        let reference = simrun_experiment::results::read_results(r)?;
        let new = simrun_experiment::results::read_results(n)?;
        print!(
            "{}",
            simrun_experiment::power::paired_table(&reference, &new, &a.maps, &a.flights)?
        );
        return Ok(());
    }
    if !a.maps.is_empty() {
        bail!("--maps needs --reference and --new");
    }
    if a.churn.iter().any(|c| !(0.0..=0.5).contains(c)) {
        bail!("--churn: each fraction must be 0 to 0.5");
    }
    print!(
        "{}",
        simrun_experiment::power::generic_table(&a.flights, &a.churn)
    );
    Ok(())
}
