//! `simrun dataset`: record a training dataset (`simrun_learning::dataset`), with a progress bar
//! and a summary of what was recorded.

use anyhow::Result;
use clap::Args;
use simrun_learning::dataset::Recipe;
use std::time::Instant;

#[derive(Args, Debug, Clone)]
pub struct DatasetArgs {
    #[command(flatten)]
    recipe: Recipe,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: DatasetArgs) -> Result<()> {
    let t0 = Instant::now();
    let bar = std::sync::Arc::new(simrun_progress::Bar::new(a.quiet));
    let r = &a.recipe;
    let stop = crate::interrupt::install(
        crate::interrupt::GoOn::Resume,
        "the batch of flights in the air finishes and is committed",
        bar.clone(),
        crate::interrupt::dataset_kept(r.out.clone(), r.train + r.val + r.test),
    );
    let g = simrun_learning::dataset::generate(&a.recipe, &*bar, &stop)?;
    print!(
        "{}",
        simrun_learning::dataset::summary(&g.manifest, &a.recipe.out, g.flown)
    );
    println!("wall time {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
