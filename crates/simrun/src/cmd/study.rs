//! `simrun study`: the depth-vs-crashes analysis (`simrun_report::depth_vs_crashes`) of a grid's
//! finished cells against an open-loop file.

use std::path::{Path, PathBuf};

const DEFAULT_OUT: &str = "results/depth-vs-crashes.md";

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// The study's grid (its finished cells are the flights).
    #[arg(default_value = "scenarios/depth-vs-crashes-grid.toml")]
    grid: PathBuf,
    /// The open-loop file (`simrun openloop --out`) of the same estimators.
    #[arg(long, default_value = "results/depth-vs-crashes/openloop.json")]
    openloop: PathBuf,
    /// The report (Markdown); its plots are written beside it.
    #[arg(long, default_value = DEFAULT_OUT)]
    out: PathBuf,
    /// The README whose `depth-vs-crashes` block (between its markers) gets the study's findings
    /// and plot; default: README.md when --out is the default report, none otherwise.
    #[arg(long)]
    readme: Option<PathBuf>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: StudyArgs) -> anyhow::Result<()> {
    // Its plots go beside it (`<stem>-<protocol>.svg`).
    simrun_experiment::results::check_not_directory(
        &a.out,
        "--out",
        "the report's path",
        "study.md",
    )?;
    let readme = a
        .readme
        .or_else(|| (a.out == Path::new(DEFAULT_OUT)).then(|| PathBuf::from("README.md")));
    let md =
        simrun_report::depth_vs_crashes::write(&a.grid, &a.openloop, &a.out, readme.as_deref())?;
    if !a.quiet {
        print!("{md}");
        eprintln!("simrun: wrote {}", a.out.display());
    }
    Ok(())
}
