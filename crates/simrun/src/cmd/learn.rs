//! `simrun train` and `simrun eval`: the arguments, progress bars and printing around
//! `simrun_learning::learn`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use simrun_dataset::Split;
use simrun_learning::learn::{TableKind, TrainSpec, evaluate_files, write_markdown};
use simrun_progress::Bar;

#[derive(Args, Debug)]
pub struct TrainArgs {
    #[command(flatten)]
    spec: TrainSpec,
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Weights files to evaluate (several make a table).
    #[arg(long, required = true, num_args = 1..)]
    weights: Vec<PathBuf>,
    /// Dataset directory written by `simrun dataset`.
    #[arg(long)]
    data: PathBuf,
    /// Split to evaluate.
    #[arg(long, default_value = "test")]
    split: String,
    /// Use only N samples, spread evenly over the split (all maps).
    #[arg(long)]
    limit: Option<usize>,
    /// Append the Markdown row(s) to this file (with --table: write the whole table).
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Write a whole table laid out like the paper's, with the paper's numbers beside ours.
    #[arg(long, value_enum)]
    table: Option<TableKind>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn train(a: TrainArgs) -> Result<()> {
    let bar = std::sync::Arc::new(Bar::new(a.quiet));
    let stop = crate::interrupt::install(
        crate::interrupt::GoOn::Resume,
        "the training step being taken finishes, and a checkpoint is written",
        bar.clone(),
        crate::interrupt::checkpoint_kept(a.spec.run_dir()?.join("checkpoint.bin")),
    );
    let t = simrun_learning::learn::train(&a.spec, &*bar, &stop)?;
    let cfg = &t.config;
    // The paper's linear targets go unnamed, as before the encoding could be chosen.
    let encoding = if cfg.encoding.is_linear() {
        String::new()
    } else {
        format!(", {} targets", cfg.encoding)
    };
    println!(
        "trained {} ({}, {}x{}, ngf {}{encoding}) for {} epochs, {} steps, {:.0} s of training: {}",
        cfg.kind,
        cfg.ablation_label(),
        cfg.size,
        cfg.size,
        cfg.ngf,
        t.epochs,
        t.steps,
        t.wall_s,
        t.weights.display()
    );
    Ok(())
}

pub fn eval(a: EvalArgs) -> Result<()> {
    let split: Split = a
        .split
        .parse()
        .map_err(|e| anyhow::anyhow!("--split: {e}"))?;
    let ev = evaluate_files(&a.data, split, a.limit, &a.weights, &Bar::new(a.quiet))?;
    print!("{}", ev.report());
    let Some(md) = &a.markdown else {
        return Ok(());
    };
    write_markdown(md, a.table, &ev)?;
    if !a.quiet {
        eprintln!("Markdown written to {}", md.display());
    }
    Ok(())
}
