//! `simrun curves`: the learned methods' learning curves from their training logs
//! (`simrun_report::curves`).

use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CurvesArgs {
    /// The training runs: `<RUNS>/<network>/log.jsonl` as `simrun train` writes them.
    #[arg(long, default_value = "results/models/runs")]
    runs: PathBuf,
    /// Where to write curves.md, curves-rmse.svg/.png and curves-delta1.svg/.png.
    #[arg(long, default_value = "results/models")]
    out: PathBuf,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: CurvesArgs) -> anyhow::Result<()> {
    let md = simrun_report::curves::write(&a.runs, &a.out)?;
    if !a.quiet {
        print!("{md}");
        eprintln!("simrun: wrote {}/curves.md and its plots", a.out.display());
    }
    Ok(())
}
