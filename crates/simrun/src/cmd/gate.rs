//! `simrun gate`: the command line of the regression gate (`simrun_experiment::gate`). Reruns a suite
//! for each gated method and compares every flight with the committed baseline
//! (`results/baseline/<suite>_<method>.json`). By default it gates four suites: the paper's
//! protocol on `ci` (the depth cameras), the measuring protocol on `primitives-gate` (`depth255`)
//! and `primitives-gate-ours` (`ours`), and the 3 m/s clearance protocol it replaced on
//! `measuring-gate` (`depth255` and `ours`).
//!
//! It fails (exit 1, with a report) when
//! - a method collides more than its baseline: paired one-sided McNemar exact test over all the suite's
//!   flights (maps pooled), p < 0.05; or
//! - a method fails more than its baseline (collisions and timeouts), by the same test; or
//! - any flight's outcome changed although the world, scenario and physics code and the settings are the
//!   same as the baseline's (equal fingerprints), unless `--accept-changes` says the change is wanted.
//!
//! `--update` rewrites the baselines on purpose.

use anyhow::{Result, bail};
use simrun_experiment::gate::Gate;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct GateArgs {
    /// Suite to gate (a name in scenarios/ or a file; default: `ci`, `primitives-gate`,
    /// `primitives-gate-ours` and `measuring-gate`, or `ci` alone when --methods is given).
    #[arg(long)]
    pub suite: Option<String>,
    /// Methods the gate covers (default: depth255 on `primitives-gate`, ours on
    /// `primitives-gate-ours`, both on `measuring-gate`; on other suites the
    /// methods the registry marks as gated, today depth10, depth255 and depth10-clamp).
    /// (Comma-separated or repeated; a ladder spec's own keys stay with it:
    /// `depth255:erase=5,erase_frac=0.25` is one method.)
    #[arg(long, visible_alias = "method")]
    pub methods: Vec<String>,
    /// Directory of the committed baselines.
    #[arg(long, default_value = "results/baseline")]
    pub baseline: PathBuf,
    /// Rewrite the baselines with this run's outcomes.
    #[arg(long)]
    pub update: bool,
    /// Gate one method against a result file instead (with --method): fly the file's suite, maps
    /// and protocol with it, and fail when it collides or fails more on the same flights.
    #[arg(long, value_name = "RESULT.json", conflicts_with = "update")]
    pub against: Option<PathBuf>,
    /// A learned method's weights (with --against; default: results/models/<method>.bin).
    #[arg(long, requires = "against")]
    pub weights: Option<PathBuf>,
    /// Outcome changes are intended (a planner or method change): gate on McNemar only.
    #[arg(long)]
    pub accept_changes: bool,
    #[command(flatten)]
    pub common: super::Common,
}

pub fn run(mut a: GateArgs) -> Result<()> {
    a.methods = a
        .methods
        .iter()
        .flat_map(|m| simrun_methods::ladder::split_methods(m))
        .collect();
    if let Some(file) = &a.against {
        let [method] = a.methods.as_slice() else {
            bail!(
                "--against gates one method: give it with --method (e.g. --method onnx:new.onnx)"
            );
        };
        let bar = simrun_progress::Bar::new(a.common.quiet);
        let v = simrun_experiment::gate::against(
            method,
            a.weights.as_deref(),
            file,
            a.common.threads,
            &bar,
        )?;
        return verdict(&v, false);
    }
    let template = Gate {
        baseline: a.baseline.clone(),
        update: a.update,
        accept_changes: a.accept_changes,
        threads: a.common.threads,
        worlds: a.common.worlds.clone(),
        ..Default::default()
    };
    let gates = simrun_experiment::gate::gates(a.suite.as_deref(), &a.methods, &template);
    let v = simrun_experiment::gate::run_all(&gates, &simrun_progress::Bar::new(a.common.quiet))?;
    verdict(&v, a.update)
}

fn verdict(v: &simrun_experiment::gate::Verdict, update: bool) -> Result<()> {
    print!("{}", v.report);
    if !update {
        println!("{}", v.conclusion());
    }
    if update || v.failures.is_empty() {
        return Ok(());
    }
    bail!("regression gate failed for {} method(s)", v.failures.len())
}
