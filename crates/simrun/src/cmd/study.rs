//! `simrun study`: the depth-vs-crashes analysis (`simrun_report::depth_vs_crashes`) of a grid's
//! finished cells against an open-loop file.

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// The study's grid (its finished cells are the flights).
    #[arg(default_value = "scenarios/depth-vs-crashes-grid.toml")]
    grid: PathBuf,
    /// The open-loop file (`simrun openloop --out`) of the same estimators.
    #[arg(long, default_value = "results/depth-vs-crashes/openloop.json")]
    openloop: PathBuf,
    /// The report (Markdown).
    #[arg(long, default_value = "results/depth-vs-crashes.md")]
    out: PathBuf,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: StudyArgs) -> anyhow::Result<()> {
    let md = simrun_report::depth_vs_crashes::write(&a.grid, &a.openloop, &a.out)?;
    if !a.quiet {
        print!("{md}");
        eprintln!("simrun: wrote {}", a.out.display());
    }
    Ok(())
}
