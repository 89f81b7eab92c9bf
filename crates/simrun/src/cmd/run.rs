//! `simrun [run] ...` and `simrun bench ...`: fly a suite with one method and write its result file
//! (`bench` also prints wall time, real-time factor and per-tick costs).

use crate::progress::Bar;
use anyhow::{Result, bail};
use clap::Args;
use simrun_experiment::record;
use simrun_experiment::run::{Plan, default_out};
use simrun_experiment::spec::{PlannerChoice, RendererChoice, RunSpec};
use simrun_harness::summary_table;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Map to fly: blocks, city, coastline, neighborhood, or `all`.
    #[arg(long, default_value = "city")]
    pub map: String,
    /// Depth method: depth10 (no return beyond 10 m), depth10-clamp, depth255, a learned estimator:
    /// pix2pix, pix2pix-flow, cyclegan, ours (weights from --weights or results/models/<method>.bin),
    /// or onnx:MODEL.onnx (any ONNX depth model, described by its sidecar MODEL.toml).
    #[arg(long, default_value = "depth255")]
    pub method: String,
    /// Weights file of a learned method (default: results/models/<method>.bin).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// The sidecar of an onnx: method, if not MODEL.toml beside the model (the method becomes
    /// `onnx:MODEL.onnx,config=FILE`).
    #[arg(long, value_name = "FILE")]
    pub onnx_config: Option<PathBuf>,
    /// Flights per map (default: the suite's; 400 for the paper suite), 1 to 1,000,000.
    #[arg(long, allow_negative_numbers = true)]
    pub flights: Option<usize>,
    /// Suite seed (default: the suite's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Result file (JSON). Default: out/<suite>_<map>_<method>_s<seed>.json
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Suite: `paper` (built in) or a suite TOML file (see scenarios/).
    #[arg(long, default_value = "paper")]
    pub suite: String,
    /// Latency of the depth method (ms of sim time from frame to command). Default: the method's
    /// modelled CPU inference time (0 for depth cameras; pix2pix 8, pix2pix-flow 10, cyclegan 20, ours 12).
    #[arg(long)]
    pub latency_ms: Option<f32>,
    /// Latency from the paper's inference-time table instead: the method's time on the Jetson
    /// Nano, the Xavier NX or the RTX 2070 SUPER (depth cameras 0; stamped into the result file).
    #[arg(long, value_name = "DEVICE", value_parser = ["nano", "xavier", "rtx2070"], conflicts_with = "latency_ms")]
    pub latency_profile: Option<String>,
    /// Renderer: cpu (default), wgpu, or auto (wgpu where a real GPU exists).
    #[arg(long, value_enum, default_value = "cpu")]
    pub renderer: RendererChoice,
    /// Planner rule: paper (max-sum), perez, or clearance (needs --depth-units metric). Default:
    /// the suite's protocol's, else paper.
    #[arg(long, value_enum)]
    pub planner: Option<PlannerChoice>,
    /// Perez's rule: pixels nearer than this (in the method's units) are threats. Default: the
    /// suite's protocol's, else 5.
    #[arg(long)]
    pub threat_distance: Option<f32>,
    /// What the planner's image is in: native (the paper's: cameras in metres, learned methods
    /// relative 0-255) or metric (every method in metres). Default: the suite's protocol's.
    #[arg(long, value_name = "UNITS")]
    pub depth_units: Option<simrun_methods::DepthUnits>,
    /// Cruise speed in m/s (default: the suite's).
    #[arg(long, value_name = "M/S")]
    pub cruise_speed: Option<f32>,
    /// How the chosen direction is flown vertically: hold (the route's altitude, horizontal steering
    /// only), ceiling (3D, at most 3 m above the route's altitude), free (3D, no ceiling). Default:
    /// the suite's.
    #[arg(long, value_name = "MODE")]
    pub altitude_mode: Option<simrun_harness::AltitudeMode>,
    /// Whether tree crowns collide (trunks always do). Default: the suite's.
    #[arg(long, value_name = "BOOL")]
    pub canopy: Option<bool>,
    /// Route altitude range: MIN,MAX in metres on every map, or `world` for each world file's own
    /// range. Default: the suite's.
    #[arg(long, value_name = "MIN,MAX|world")]
    pub altitude: Option<simrun_experiment::spec::AltitudeRange>,
    /// Physics rate (Hz), 200 to 20,000.
    #[arg(long, default_value_t = 200.0)]
    pub physics_hz: f32,
    /// Continue an interrupted run from its journal (`<out>.jsonl`).
    #[arg(long)]
    pub resume: bool,
    /// Write an MCAP recording (Foxglove schemas) of each recorded flight into DIR.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Flights to record, by index: `--record-flights 0,5,17`.
    #[arg(long, value_delimiter = ',', value_name = "I,J,...")]
    pub record_flights: Vec<usize>,
    /// Record every flight that collided (flown again with the recorder attached).
    #[arg(long)]
    pub record_collisions: bool,
    /// Chunk compression of recordings: zstd (level 1), lz4 or none. On the development machine lz4
    /// costs the same CPU time as zstd for 25 % larger files.
    #[arg(long, value_enum, default_value = "zstd")]
    pub record_compression: simrun_record::Compression,
    /// Write a PNG contact sheet and a top-down map of each recorded flight into DIR.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// Fly only shard K of N: the flights i with i % N == K of every map, into a shard file that
    /// `simrun merge` joins with the others (see `simrun slurm`).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    #[command(flatten)]
    pub common: super::Common,
}

impl RunArgs {
    /// The run as the library states it. `auto` becomes wgpu where a hardware adapter exists.
    pub fn spec(&self) -> Result<RunSpec> {
        let (renderer, adapter) = self.renderer.resolve()?;
        if let (Some(ad), false) = (adapter, self.common.quiet) {
            eprintln!("renderer: wgpu on {ad}");
        }
        let method = match &self.onnx_config {
            Some(c) if self.method.starts_with("onnx:") => {
                format!("{},config={}", self.method, c.display())
            }
            Some(_) => bail!(
                "--onnx-config applies to onnx: methods, not `{}`",
                self.method
            ),
            None => self.method.clone(),
        };
        Ok(RunSpec {
            map: self.map.clone(),
            method,
            weights: self.weights.clone(),
            suite: self.suite.clone(),
            flights: self.flights,
            seed: self.seed,
            threads: self.common.threads,
            worlds: self.common.worlds.clone(),
            latency_ms: self.latency_ms,
            latency_profile: self
                .latency_profile
                .as_deref()
                .map(simrun_methods::registry::Device::parse)
                .transpose()
                .map_err(anyhow::Error::msg)?,
            renderer,
            planner: self.planner,
            threat_distance: self.threat_distance,
            depth_units: self.depth_units,
            cruise_speed: self.cruise_speed,
            altitude_mode: self.altitude_mode,
            canopy: self.canopy,
            altitude: self.altitude,
            physics_hz: self.physics_hz,
        })
    }
}

/// The plan of a run's arguments: the suite with the command line's overrides.
pub fn plan_from_args(a: &RunArgs) -> Result<Plan> {
    let plan = a.spec()?.plan()?;
    // An ONNX model flies with its measured inference time as latency unless told one.
    if let (Some(ms), None) = (plan.measured_latency_ms, a.latency_ms) {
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
    Ok(plan)
}

pub fn run(a: RunArgs, bench: bool) -> Result<()> {
    let mut plan = plan_from_args(&a)?;
    if let Some(spec) = &a.shard {
        let (k, n) = simrun_experiment::shard::parse_spec(spec).map_err(anyhow::Error::msg)?;
        plan = plan.sharded(k, n)?;
    }
    let out = a.out.clone().unwrap_or_else(|| {
        let whole = default_out(&plan.suite, &a.map, &a.method);
        match &plan.shard {
            Some(s) => whole.with_extension(format!("shard-{}-of-{}.json", s.index, s.count)),
            None => whole,
        }
    });
    let rec = record::RecordOpts {
        dir: a.record.clone(),
        frames: a.frames.clone(),
        flights: a.record_flights.clone(),
        collisions: a.record_collisions,
        compression: a.record_compression,
    };
    rec.prepare()?;
    if let Some(&i) = rec.flights.iter().find(|&&i| i >= plan.suite.flights) {
        bail!(
            "--record-flights {i}: the run has flights 0 to {} only",
            plan.suite.flights - 1
        );
    }
    let file = plan.execute(Some(&out), a.resume, &rec, &Bar::new(a.common.quiet))?;
    print!("{}", summary_table(&file.runs));
    let rows = simrun_experiment::tables::rate_rows(file.runs.iter());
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
