//! `simrun dataset`: record a training dataset (`simrun_experiment::dataset`), with a progress bar
//! and a summary of what was recorded.

use anyhow::Result;
use clap::Args;
use simrun_experiment::dataset::Recipe;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug, Clone)]
pub struct DatasetArgs {
    /// Dataset directory (created; must be empty unless --resume).
    #[arg(long)]
    out: PathBuf,
    /// Training samples (shared equally by the four maps).
    #[arg(long, default_value_t = 9000)]
    train: usize,
    /// Validation samples.
    #[arg(long, default_value_t = 1000)]
    val: usize,
    /// Test samples.
    #[arg(long, default_value_t = 1000)]
    test: usize,
    /// A sample every this many control ticks (10 Hz).
    #[arg(long, default_value_t = 5)]
    every: usize,
    /// At most this many samples from one flight.
    #[arg(long, default_value_t = 40)]
    max_per_flight: usize,
    /// Route and world seed (not the paper suite's 2023 or the ci suite's 7: training routes must not
    /// be the evaluation routes).
    #[arg(long, default_value_t = 4242)]
    seed: u64,
    /// Worker threads (default: all cores). The dataset does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Continue an interrupted dataset in --out.
    #[arg(long)]
    resume: bool,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
    /// Test knob: stop with an error after this many committed batches, as if killed.
    #[arg(long, hide = true)]
    stop_after_batches: Option<usize>,
}

pub fn run(a: DatasetArgs) -> Result<()> {
    let t0 = Instant::now();
    let recipe = Recipe {
        out: a.out.clone(),
        train: a.train,
        val: a.val,
        test: a.test,
        every: a.every,
        max_per_flight: a.max_per_flight,
        seed: a.seed,
        threads: a.threads,
        resume: a.resume,
        stop_after_batches: a.stop_after_batches,
    };
    let g = simrun_experiment::dataset::generate(&recipe, &crate::progress::Bar::new(a.quiet))?;
    print!(
        "{}",
        simrun_experiment::dataset::summary(&g.manifest, &a.out, g.flown)
    );
    println!("wall time {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
