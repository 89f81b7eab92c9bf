//! `simrun openloop`: any estimators' open-loop metrics on a dataset split (the depth-vs-crashes
//! study's fixed list, `simrun_learning::openloop`).

use anyhow::{Context, Result};
use clap::Args;
use simrun_dataset::Split;
use simrun_learning::openloop::{self, Estimator};
use simrun_progress::Bar;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct OpenloopArgs {
    /// Estimators: METHOD, METHOD@WEIGHTS or LABEL=METHOD[@WEIGHTS] (e.g. depth255:noise=0.5,
    /// ours@results/models/epoch2/ours.bin, onnx:model.onnx).
    #[arg(long, required = true, num_args = 1..)]
    estimators: Vec<Estimator>,
    /// Dataset directory written by `simrun dataset`.
    #[arg(long)]
    data: PathBuf,
    /// Split to evaluate.
    #[arg(long, default_value = "test")]
    split: String,
    /// Use only N samples, spread evenly over the split (all maps).
    #[arg(long)]
    limit: Option<usize>,
    /// The clearance rule's cruise speed (m/s); the measuring protocol's by default.
    #[arg(long, default_value_t = 3.0)]
    cruise_speed: f32,
    /// Perez's threat distance, in each method's native units.
    #[arg(long, default_value_t = simrun_experiment::spec::DEFAULT_THREAT_DISTANCE)]
    threat_distance: f32,
    /// Write every estimator's summary and per-sample values here (JSON).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the summary table here (Markdown).
    #[arg(long)]
    markdown: Option<PathBuf>,
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(a: OpenloopArgs) -> Result<()> {
    let split: Split = a
        .split
        .parse()
        .map_err(|e| anyhow::anyhow!("--split: {e}"))?;
    let settings = simrun_harness::Settings::default();
    let spec = openloop::Spec {
        data: a.data.clone(),
        split,
        limit: a.limit,
        clearance: simrun_harness::step::clearance_constants(&settings),
        cruise: a.cruise_speed,
        threat_distance: a.threat_distance,
    };
    if let (Some(o), Some(m)) = (&a.out, &a.markdown)
        && o == m
    {
        anyhow::bail!("--out and --markdown are the same file {}", o.display());
    }
    let rows = openloop::evaluate(&spec, &a.estimators, &Bar::new(a.quiet))?;
    let md = openloop::markdown(&rows, split, &a.data);
    print!("{md}");
    if let Some(path) = &a.out {
        let text = serde_json::to_string(&rows)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &a.markdown {
        std::fs::write(path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
