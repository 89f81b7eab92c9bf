//! `simrun restamp`: give result files this binary's fingerprint once an older binary's definitions
//! show their flights unchanged (`--print` writes the definitions).

use anyhow::Result;
use clap::Args;
use simrun_experiment::restamp::{Cache, definition, restamp_files};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RestampArgs {
    /// Result files written by simrun.
    #[arg(required = true)]
    pub results: Vec<PathBuf>,
    /// Print each file's definition as this binary computes it (tab-separated: digest, this
    /// binary's fingerprint, the file's, flights, path) instead of restamping.
    #[arg(long, conflicts_with = "proof")]
    pub print: bool,
    /// Definitions printed by an older binary (`--print`), one whose fingerprint the files carry.
    #[arg(long, required_unless_present = "print")]
    pub proof: Option<PathBuf>,
    /// Directory of world files the runs were flown with, instead of the embedded ones.
    #[arg(long)]
    pub worlds: Option<PathBuf>,
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: RestampArgs) -> Result<()> {
    let mut cache = Cache::default();
    let worlds = a.worlds.as_deref();
    let Some(proof) = &a.proof else {
        for p in &a.results {
            println!("{}", definition(p, worlds, &mut cache)?.line());
        }
        return Ok(());
    };
    let quiet = a.quiet;
    let (changed, current) = restamp_files(&a.results, proof, worlds, &mut |p, from, to| {
        if !quiet {
            eprintln!("{}: {from} -> {to}", p.display());
        }
    })?;
    println!("restamped {changed} files; {current} already carried this binary's fingerprint");
    Ok(())
}
