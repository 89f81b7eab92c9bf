//! `simrun [run] ...` and `simrun bench ...`: fly a suite with one method and write its result file
//! (`bench` also prints wall time, real-time factor and per-tick costs).

use anyhow::{Context, Result, bail};
use clap::Args;
use simrun_experiment::record;
use simrun_experiment::run::{Plan, default_out};
use simrun_experiment::spec::{RendererChoice, RunSpec};
use simrun_harness::summary_table;
use simrun_progress::Bar;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// The run itself: map, method, suite and every setting (declared once, on the library's
    /// `RunSpec`).
    #[command(flatten)]
    pub spec: RunSpec,
    /// Fly the run a JSON file describes (a `RunSpec`, as `simrun slurm` writes one for its tasks)
    /// instead of the run options; `--threads` still applies.
    #[arg(long = "spec", value_name = "RUN.json", conflicts_with_all = ["RunSpec", "onnx_config", "renderer", "worlds"])]
    pub spec_file: Option<PathBuf>,
    /// The sidecar of an onnx: method, if not MODEL.toml beside the model (the method becomes
    /// `onnx:MODEL.onnx,config=FILE`).
    #[arg(long, value_name = "FILE")]
    pub onnx_config: Option<PathBuf>,
    /// Renderer: cpu (default), wgpu, or auto (wgpu where a real GPU exists).
    #[arg(long, value_enum, default_value = "cpu")]
    pub renderer: RendererChoice,
    /// Result file (JSON). Default: out/<suite>_<map>_<method>_s<seed>.json
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue an interrupted run from its journal (`<out>.jsonl`). Ctrl-C or SIGTERM stops a run
    /// cleanly: no new flight is launched, those in the air finish and are journalled, and a line
    /// says how many flights are kept (exit status 130 or 143; a second signal stops at once).
    #[arg(long)]
    pub resume: bool,
    #[command(flatten)]
    pub record: record::RecordOpts,
    /// Fly only shard K of N: the flights i with i % N == K of every map, into a shard file that
    /// `simrun merge` joins with the others (see `simrun slurm`).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    #[command(flatten)]
    pub common: super::Common,
}

impl RunArgs {
    /// The run as the library states it: the parsed `RunSpec` with the shared options (threads,
    /// worlds), the renderer (`auto` becomes wgpu where a hardware adapter exists) and the ONNX
    /// sidecar filled in.
    pub fn spec(&self) -> Result<RunSpec> {
        if let Some(file) = &self.spec_file {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            let spec = RunSpec::from_json(&text).with_context(|| format!("{}", file.display()))?;
            return Ok(RunSpec {
                threads: self.common.threads,
                ..spec
            });
        }
        let (renderer, adapter) = self.renderer.resolve()?;
        if let (Some(ad), false) = (adapter, self.common.quiet) {
            eprintln!("renderer: wgpu on {ad}");
        }
        let method = &self.spec.method;
        let method = match &self.onnx_config {
            Some(c) if method.starts_with("onnx:") => format!("{method},config={}", c.display()),
            Some(_) => bail!("--onnx-config applies to onnx: methods, not `{method}`"),
            None => method.clone(),
        };
        Ok(RunSpec {
            method,
            threads: self.common.threads,
            worlds: self.common.worlds.clone(),
            renderer,
            ..self.spec.clone()
        })
    }
}

/// The run of the arguments and its plan: the suite with the command line's overrides.
pub fn plan_from_args(a: &RunArgs) -> Result<(RunSpec, Plan)> {
    let spec = a.spec()?;
    let plan = spec.plan()?;
    // An ONNX model flies with its measured inference time as latency unless told one.
    if let (Some(ms), None) = (plan.measured_latency_ms, spec.latency_ms) {
        if a.shard.is_some() {
            bail!(
                "--shard with an ONNX model needs --latency-ms: the measured inference time differs between machines, and every shard must fly with the same"
            );
        }
        if !a.common.quiet {
            eprintln!(
                "simrun: {}: median inference {ms:.2} ms, flown as the latency (stamped into the result; --latency-ms sets one)",
                plan.method
            );
        }
    }
    Ok((spec, plan))
}

pub fn run(a: RunArgs, bench: bool) -> Result<()> {
    let (spec, mut plan) = plan_from_args(&a)?;
    if let Some(spec) = &a.shard {
        let (k, n) = simrun_experiment::shard::parse_spec(spec).map_err(anyhow::Error::msg)?;
        plan = plan.sharded(k, n)?;
    }
    let out = a.out.clone().unwrap_or_else(|| {
        let whole = default_out(&plan.suite, &spec.map, &spec.method);
        match &plan.shard {
            Some(s) => whole.with_extension(format!("shard-{}-of-{}.json", s.index, s.count)),
            None => whole,
        }
    });
    let rec = &a.record;
    rec.prepare()?;
    if let Some(&i) = rec.flights.iter().find(|&&i| i >= plan.suite.flights) {
        bail!(
            "--record-flights {i}: the run has flights 0 to {} only",
            plan.suite.flights - 1
        );
    }
    let bar = std::sync::Arc::new(Bar::new(a.common.quiet));
    let total = plan.flight_indices().len() * plan.maps.len();
    let stop = crate::interrupt::install(
        crate::interrupt::GoOn::Resume,
        "no new flight is launched, and the flights in the air finish",
        bar.clone(),
        crate::interrupt::journal_kept(out.with_extension("jsonl"), total),
    );
    let file = plan.execute_until(Some(&out), a.resume, rec, &*bar, &stop)?;
    print!("{}", summary_table(&file.runs));
    let rows = simrun_report::table6::rate_rows(file.runs.iter());
    if let Err(e) = simrun_record::rate_plot(
        &out.with_extension("svg"),
        &out.with_extension("png"),
        &rows,
    ) {
        eprintln!("simrun: cannot draw the rate plot: {e}");
    }
    if bench {
        print!("\n{}", simrun_harness::bench_table(&file.runs));
    }
    if !a.common.quiet {
        eprintln!("results written to {}", out.display());
    }
    Ok(())
}
