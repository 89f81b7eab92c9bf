//! `simrun merge SHARD.json... --out RUN.json`: join the files of a run's shards into the file the
//! whole run would have written.

use anyhow::{Result, bail};
use clap::Args;
use simrun_harness::summary_table;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shard files (written with `--shard K/N`), in any order.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The merged result file.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: MergeArgs) -> Result<()> {
    simrun_experiment::results::check_not_directory(
        &a.out,
        "--out",
        "the merged result file's path",
        "run.json",
    )?;
    if let Some(p) = a.shards.iter().find(|p| **p == a.out) {
        bail!(
            "--out {} is one of the shard files; write the merged run elsewhere",
            p.display()
        );
    }
    let merged = simrun_experiment::shard::merge(&a.shards)?;
    simrun_experiment::results::write_result(&a.out, &merged)?;
    print!("{}", summary_table(&merged.runs));
    if !a.quiet {
        eprintln!("merged {} shards into {}", a.shards.len(), a.out.display());
    }
    Ok(())
}
