//! `simrun table`: Markdown tables of results, with the collision-rate plot embedded.
//!
//! - `simrun table A.json B.json ... [--markdown F]`: collision rate per map (rows) and method (columns)
//!   with 95 % intervals; with `--markdown`, the plot is drawn beside `F` and embedded.
//! - `simrun table --paper [--data DIR]`: the paper's tables from what is committed under `results/`:
//!   Table 6 from the result files in `results/table6/` (every map and method found there, paired with
//!   McNemar's exact test of `ours` against each other method), and with `--data` Tables 1 and 5 from the
//!   weights in `results/models/` evaluated on the dataset's test split. A `README.md` beside the
//!   results directory gets its compact copy of Table 6 rewritten between the `table6` markers.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use simrun_report::table6::{write_paper, write_results_table};

#[derive(Args, Debug)]
pub struct TableArgs {
    /// Result files (JSON) to tabulate.
    files: Vec<PathBuf>,
    /// Write the paper's tables: `<results>/table6.md` from `<results>/table6/*.json`, and with --data
    /// also `table1.md` and `table5.md` from the weights in `<results>/models/`.
    #[arg(long)]
    paper: bool,
    /// The results directory (with --paper).
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Which Table 6 (with --paper): `table6` (the paper suite as it is now) or another directory of
    /// runs under the results directory, e.g. `table6-ceiling` (the runs under the old 3 m ceiling).
    /// Reads `<results>/<NAME>/*.json`, writes `<results>/<NAME>.md` and the README block `<NAME>`.
    #[arg(long, default_value = "table6", value_name = "NAME")]
    runs: String,
    /// Dataset directory for Tables 1 and 5 (its test split); without it they are left as they are.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Write the Markdown here (and the plot beside it) instead of printing it.
    #[arg(long)]
    markdown: Option<PathBuf>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: TableArgs) -> Result<()> {
    if a.paper {
        if !a.files.is_empty() {
            bail!(
                "--paper reads results/table6/*.json itself: give either --paper or result files"
            );
        }
        return paper(&a);
    }
    if a.files.is_empty() {
        bail!("give result files to tabulate (simrun table A.json B.json ...), or --paper");
    }
    let md = write_results_table(&a.files, a.markdown.as_deref())?;
    match &a.markdown {
        Some(path) if !a.quiet => eprintln!(
            "table written to {} (plot {})",
            path.display(),
            path.with_extension("svg").display()
        ),
        Some(_) => {}
        None => print!("{md}"),
    }
    Ok(())
}

fn paper(a: &TableArgs) -> Result<()> {
    let bars = simrun_progress::Bar::new(a.quiet);
    for line in write_paper(&a.results, &a.runs, a.data.as_deref(), &bars)? {
        println!("{line}");
    }
    Ok(())
}
