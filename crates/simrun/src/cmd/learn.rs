//! `simrun train` and `simrun eval`: the arguments, progress bars and printing around
//! `simrun_experiment::learn`.

use std::io::Write;
use std::path::PathBuf;

use crate::progress::Bar;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use simrun_dataset::Split;
use simrun_experiment::learn::{
    TableKind, TrainSpec, evaluate_files, metrics_line, table_markdown,
};

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Network: ours, pix2pix, pix2pix-flow or cyclegan.
    #[arg(long)]
    model: String,
    /// Dataset directory written by `simrun dataset`.
    #[arg(long)]
    data: PathBuf,
    /// Run directory: checkpoint.bin (every epoch), log.jsonl, and the final weights.bin.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also copy the final weights here (e.g. results/models/ours.bin).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Network input size (square, power of two). Camera frames are resized to it.
    #[arg(long, default_value_t = 128)]
    size: usize,
    /// Generator base width.
    #[arg(long, default_value_t = 16)]
    ngf: usize,
    #[arg(long, default_value_t = 10)]
    epochs: usize,
    #[arg(long, default_value_t = 8)]
    batch: usize,
    #[arg(long, default_value_t = 2e-4)]
    lr: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Use only N training samples, spread evenly over the split (all maps).
    #[arg(long)]
    limit: Option<usize>,
    /// Validation samples evaluated after each epoch (0: none).
    #[arg(long, default_value_t = 200)]
    val_limit: usize,
    /// Epochs of the perceptual discriminator's feature-CNN pretraining.
    #[arg(long, default_value_t = 2)]
    feature_epochs: usize,
    /// `ours` ablation: without the optical-flow attention block.
    #[arg(long)]
    no_attention: bool,
    /// `ours` ablation: without skip connections.
    #[arg(long)]
    no_skips: bool,
    /// `ours` ablation: without the perceptual discriminator.
    #[arg(long)]
    no_perceptual: bool,
    /// Continue from the run directory's checkpoint.
    #[arg(long)]
    resume: bool,
    #[arg(long, short)]
    quiet: bool,
}

/// Which of the paper's tables `--table` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TableArg {
    /// One row per weights file, labelled by method (the paper's Table 1).
    Table1,
    /// One row per weights file, labelled by its ablation switches (Table 5).
    Table5,
}

impl From<TableArg> for TableKind {
    fn from(t: TableArg) -> TableKind {
        match t {
            TableArg::Table1 => TableKind::Table1,
            TableArg::Table5 => TableKind::Table5,
        }
    }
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
    table: Option<TableArg>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn train(a: TrainArgs) -> Result<()> {
    let spec = TrainSpec {
        model: a.model,
        data: a.data,
        out: a.out,
        weights: a.weights,
        size: a.size,
        ngf: a.ngf,
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        limit: a.limit,
        val_limit: a.val_limit,
        feature_epochs: a.feature_epochs,
        no_attention: a.no_attention,
        no_skips: a.no_skips,
        no_perceptual: a.no_perceptual,
        resume: a.resume,
    };
    let t = simrun_experiment::learn::train(&spec, &Bar::new(a.quiet))?;
    let cfg = &t.config;
    println!(
        "trained {} ({}, {}x{}, ngf {}) for {} epochs, {} steps, {:.0} s of training: {}",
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
    for (cfg, path, _, _, m) in &ev.rows {
        println!(
            "{:<14} {:<7} {}  {}",
            cfg.kind.name(),
            cfg.ablation_label(),
            metrics_line(m),
            path.display()
        );
    }
    println!(
        "{:<14} {:<7} {}  (the training median, {:.2} m, everywhere)",
        "constant",
        "-",
        metrics_line(&ev.constant),
        ev.median
    );
    println!(
        "{} split: {} samples, valid pixels: finite ground truth in [{}, {}) m",
        split,
        ev.samples,
        simrun_nets::metrics::EVAL_MIN_M,
        simrun_nets::metrics::EVAL_MAX_M
    );
    let Some(md) = &a.markdown else {
        return Ok(());
    };
    let text = table_markdown(a.table.map(TableKind::from), &ev);
    if a.table.is_some() {
        std::fs::write(md, &text)
    } else {
        std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(md)
            .and_then(|mut f| f.write_all(text.as_bytes()))
    }
    .with_context(|| format!("cannot write {}", md.display()))?;
    if !a.quiet {
        eprintln!("Markdown written to {}", md.display());
    }
    Ok(())
}
