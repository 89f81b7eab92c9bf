//! `simrun nets-report`: issue 50's training experiment report, `results/flying-nets.md`, from the
//! cells, checkpoint scores and logs that `scenarios/nets-training.sh` left
//! (`simrun_report::flying_nets`).

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct NetsReportArgs {
    /// The rounds' grid, whose methods are every stage (today's ours, the arms, the rounds) and the
    /// noise ladder.
    #[arg(long, default_value = "scenarios/nets-dagger-grid.toml")]
    grid: PathBuf,
    /// The final weights' grid (the measured grid's flights).
    #[arg(long, default_value = "scenarios/nets-final-grid.toml")]
    final_grid: PathBuf,
    /// The training folder: checkpoints.json (simrun openloop) and <stage>.log.jsonl (simrun train).
    #[arg(long, default_value = "results/flying-nets/training")]
    training: PathBuf,
    /// The report; its figures are written beside it.
    #[arg(long, default_value = "results/flying-nets.md")]
    out: PathBuf,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: NetsReportArgs) -> anyhow::Result<()> {
    let spec = simrun_report::flying_nets::Spec {
        grid: a.grid,
        final_grid: a.final_grid,
        training: a.training,
        out: a.out,
    };
    let md = simrun_report::flying_nets::write(&spec)?;
    if !a.quiet {
        print!("{md}");
        eprintln!("simrun: wrote {}", spec.out.display());
    }
    Ok(())
}
