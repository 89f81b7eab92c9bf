//! `simrun merge SHARD.json... --out RUN.json`: join the files of a run's shards into the file the
//! whole run would have written. `simrun merge --missing SHARD.json...` lists what is missing
//! instead (exit status 1 when anything is).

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
    #[arg(long, required_unless_present = "missing")]
    pub out: Option<PathBuf>,
    /// List what the shard files lack instead of merging them: files not written yet (with the
    /// flights their journals hold), incomplete files, and shards no file was given for. Exit
    /// status 1 when anything is missing, 0 when nothing is.
    #[arg(long, conflicts_with = "out")]
    pub missing: bool,
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: MergeArgs) -> Result<()> {
    let Some(out) = a.out else {
        let gaps = simrun_experiment::shard::gaps(&a.shards);
        for line in &gaps {
            println!("{line}");
        }
        if gaps.is_empty() {
            println!("nothing is missing: {} shard files", a.shards.len());
            return Ok(());
        }
        std::process::exit(1);
    };
    simrun_experiment::results::check_not_directory(
        &out,
        "--out",
        "the merged result file's path",
        "run.json",
    )?;
    if let Some(p) = a.shards.iter().find(|p| **p == out) {
        bail!(
            "--out {} is one of the shard files; write the merged run elsewhere",
            p.display()
        );
    }
    let merged = simrun_experiment::shard::merge(&a.shards)?;
    simrun_experiment::results::write_result(&out, &merged)?;
    print!("{}", summary_table(&merged.runs));
    if !a.quiet {
        eprintln!("merged {} shards into {}", a.shards.len(), out.display());
    }
    Ok(())
}
