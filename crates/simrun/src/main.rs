//! # simrun
//!
//! The command line: `simrun --map city --method depth255 --flights 400` flies the suite and prints the
//! collision rate; subcommands compare result files (`compare`), benchmark a run (`bench`) and compute
//! optical flow (`flow`). This crate owns argument parsing, the embedded default worlds, progress
//! output and writing result files; the experiment itself lives in `simrun-harness`.

mod dataset_cmd;
mod flow_cmd;
mod gate;
mod journal;
mod learn_cmd;
mod record;
mod table_cmd;
mod worlds;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use simrun_camera::{CpuRenderer, Renderer};
use simrun_harness::{Hooks, MapRun, ResultFile, Runner, Settings, Suite, compare, summary_table};
use simrun_planner::Rule;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "simrun",
    version,
    about = "Closed-loop quadcopter flights through procedural worlds: how well does a depth method keep the drone from crashing?",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Fly a suite (the default command).
    Run(RunArgs),
    /// Run a suite and report wall time, real-time factor and per-tick costs.
    Bench(RunArgs),
    /// Pair two result files flight by flight: McNemar's exact test per map.
    Compare {
        /// Result file of the first method.
        a: PathBuf,
        /// Result file of the second method.
        b: PathBuf,
    },
    /// Fly a result file's suite again and check every flight comes out identical.
    Rerun {
        /// A result file written by simrun.
        result: PathBuf,
        /// Fly only this map's flights of the file (e.g. one cell of Table 6).
        #[arg(long)]
        map: Option<String>,
        #[arg(long)]
        threads: Option<usize>,
        /// Directory of world files instead of the embedded ones.
        #[arg(long)]
        worlds: Option<PathBuf>,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Regression gate: rerun a suite and fail if a method collides more than its committed baseline.
    Gate(gate::GateArgs),
    /// Summarise an MCAP recording: topics, message counts, duration, outcome.
    Replay {
        /// A recording written with --record.
        file: PathBuf,
    },
    /// Dense Farnebäck optical flow between two PNG images.
    Flow(flow_cmd::FlowArgs),
    /// Record a training dataset (previous RGB, RGB, depth) from depth255 flights through all maps.
    Dataset(dataset_cmd::DatasetArgs),
    /// Train a learned estimator on a dataset (checkpoints every epoch, --resume).
    Train(learn_cmd::TrainArgs),
    /// Depth error and accuracy (RMSE, Rel, delta1-3) of weights files on a dataset split.
    Eval(learn_cmd::EvalArgs),
    /// Markdown tables of result files with the rate plot embedded; `--paper` writes the paper's tables.
    Table(table_cmd::TableArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RendererKind {
    Cpu,
    Wgpu,
    Auto,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RecordCompression {
    Zstd,
    Lz4,
    None,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PlannerRule {
    /// The paper's rule: the section with the largest total depth.
    Paper,
    /// Perez's rule: the least share of threat pixels; hover when none is safe.
    Perez,
}

#[derive(Args, Debug, Clone)]
struct RunArgs {
    /// Map to fly: blocks, city, coastline, neighborhood, or `all`.
    #[arg(long, default_value = "city")]
    map: String,
    /// Depth method: depth10 (no return beyond 10 m), depth10-clamp, depth255, or a learned estimator:
    /// pix2pix, pix2pix-flow, cyclegan, ours (weights from --weights or results/models/<method>.bin).
    #[arg(long, default_value = "depth255")]
    method: String,
    /// Weights file of a learned method (default: results/models/<method>.bin).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Flights per map (default: the suite's; 400 for the paper suite).
    #[arg(long)]
    flights: Option<usize>,
    /// Suite seed (default: the suite's).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Result file (JSON). Default: out/<suite>_<map>_<method>_s<seed>.json
    #[arg(long)]
    out: Option<PathBuf>,
    /// Suite: `paper` (built in) or a suite TOML file (see scenarios/).
    #[arg(long, default_value = "paper")]
    suite: String,
    /// Directory of world files to use instead of the embedded ones (worlds/<map>.toml).
    #[arg(long)]
    worlds: Option<PathBuf>,
    /// Latency of the depth method (ms of sim time from frame to command). Default: the method's
    /// modelled CPU inference time (0 for depth cameras; pix2pix 8, pix2pix-flow 10, cyclegan 20, ours 12).
    #[arg(long)]
    latency_ms: Option<f32>,
    /// Renderer: cpu (default), wgpu, or auto (wgpu where a real GPU exists).
    #[arg(long, value_enum, default_value = "cpu")]
    renderer: RendererKind,
    /// Planner rule.
    #[arg(long, value_enum, default_value = "paper")]
    planner: PlannerRule,
    /// Perez's rule: pixels nearer than this (in the method's units) are threats.
    #[arg(long, default_value_t = 5.0)]
    threat_distance: f32,
    /// How the chosen direction is flown vertically: hold (the route's altitude, horizontal steering
    /// only), ceiling (3D, at most 3 m above the route's altitude), free (3D, no ceiling). Default:
    /// the suite's.
    #[arg(long, value_name = "MODE")]
    altitude_mode: Option<simrun_harness::AltitudeMode>,
    /// Whether tree crowns collide (trunks always do). Default: the suite's.
    #[arg(long, value_name = "BOOL")]
    canopy: Option<bool>,
    /// Physics rate (Hz), at least 200.
    #[arg(long, default_value_t = 200.0)]
    physics_hz: f32,
    /// Continue an interrupted run from its journal (`<out>.jsonl`).
    #[arg(long)]
    resume: bool,
    /// Write an MCAP recording (Foxglove schemas) of each recorded flight into DIR.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Flights to record, by index: `--record-flights 0,5,17`.
    #[arg(long, value_delimiter = ',', value_name = "I,J,...")]
    record_flights: Vec<usize>,
    /// Record every flight that collided (flown again with the recorder attached).
    #[arg(long)]
    record_collisions: bool,
    /// Chunk compression of recordings: zstd (level 1), lz4 or none. On the development machine lz4
    /// costs the same CPU time as zstd for 25 % larger files.
    #[arg(long, value_enum, default_value = "zstd")]
    record_compression: RecordCompression,
    /// Write a PNG contact sheet and a top-down map of each recorded flight into DIR.
    #[arg(long, value_name = "DIR")]
    frames: Option<PathBuf>,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(cli.run, false),
        Some(Cmd::Run(a)) => run(a, false),
        Some(Cmd::Bench(a)) => run(a, true),
        Some(Cmd::Compare { a, b }) => compare_files(&a, &b),
        Some(Cmd::Rerun {
            result,
            map,
            threads,
            worlds,
            quiet,
        }) => rerun(&result, map.as_deref(), threads, worlds.as_deref(), quiet),
        Some(Cmd::Gate(a)) => gate::run(a),
        Some(Cmd::Replay { file }) => simrun_record::inspect(&file)
            .map(|s| print!("{s}"))
            .map_err(anyhow::Error::from),
        Some(Cmd::Flow(a)) => flow_cmd::run(a),
        Some(Cmd::Dataset(a)) => dataset_cmd::run(a),
        Some(Cmd::Train(a)) => learn_cmd::train(a),
        Some(Cmd::Eval(a)) => learn_cmd::eval(a),
        Some(Cmd::Table(a)) => table_cmd::run(a),
    };
    if let Err(e) = result {
        eprintln!("simrun: error: {e:#}");
        std::process::exit(1);
    }
}

fn load_suite(name: &str) -> Result<Suite> {
    if name == "paper" {
        return Ok(Suite::paper());
    }
    let p = Path::new(name);
    let path = if p.exists() {
        p.to_path_buf()
    } else {
        let in_dir = Path::new("scenarios").join(format!("{name}.toml"));
        if in_dir.exists() {
            in_dir
        } else {
            bail!("unknown suite `{name}`: not `paper`, not a file, and no scenarios/{name}.toml")
        }
    };
    Ok(Suite::load(&path)?)
}

fn settings_of(a: &RunArgs) -> Result<Settings> {
    let latency_ms = a
        .latency_ms
        .unwrap_or_else(|| simrun_methods::modelled_latency_ms(&a.method));
    if !(latency_ms.is_finite() && latency_ms >= 0.0) {
        bail!("--latency-ms must be >= 0, got {latency_ms}");
    }
    let rule = match a.planner {
        PlannerRule::Paper => Rule::MaxSum,
        PlannerRule::Perez => Rule::Threat {
            threshold: a.threat_distance,
            max_share: 0.15,
        },
    };
    let renderer = match a.renderer {
        RendererKind::Cpu => "cpu",
        RendererKind::Wgpu => "wgpu",
        RendererKind::Auto => {
            if simrun_camera_wgpu::hardware_adapter_available() {
                "wgpu"
            } else {
                "cpu"
            }
        }
    };
    if renderer == "wgpu" && !a.quiet {
        match simrun_camera_wgpu::list_adapters().first() {
            Some(ad) => eprintln!("renderer: wgpu on {ad}"),
            None => bail!(
                "--renderer wgpu: no wgpu adapter found (install a GPU driver, or Mesa's lavapipe: apt-get install mesa-vulkan-drivers)"
            ),
        }
    }
    Ok(Settings {
        physics_hz: a.physics_hz,
        latency: latency_ms / 1000.0,
        planner: simrun_planner::PlannerConfig {
            rule,
            ..Default::default()
        },
        renderer: renderer.into(),
        ..Default::default()
    })
}

/// What to fly: everything a result file records about how it was produced.
struct Plan {
    suite: Suite,
    settings: Settings,
    method: String,
    /// Makes the method of each flight (a learned method's weights are loaded once, here).
    factory: simrun_methods::Factory,
    /// `path#digest` of a learned method's weights file.
    weights: Option<String>,
    maps: Vec<(String, simrun_world::WorldConfig)>,
    threads: usize,
    quiet: bool,
}

impl Plan {
    fn from_args(a: &RunArgs) -> Result<Plan> {
        let mut suite = load_suite(&a.suite)?;
        if let Some(n) = a.flights {
            suite.flights = n;
        }
        if let Some(s) = a.seed {
            suite.seed = s;
        }
        if let Some(m) = a.altitude_mode {
            suite.altitude_mode = m;
        }
        if let Some(c) = a.canopy {
            suite.canopy = c;
        }
        let settings = settings_of(a)?;
        let maps: Vec<String> = if a.map == "all" {
            suite.maps.clone()
        } else {
            vec![a.map.clone()]
        };
        Plan::new(
            suite,
            settings,
            (&a.method, a.weights.as_deref()),
            &maps,
            a.worlds.as_deref(),
            a.threads,
            a.quiet,
        )
    }

    /// `(method, weights)`: the method's name and, for a learned one, its weights file (`None`: the
    /// default, `results/models/<method>.bin`).
    fn new(
        suite: Suite,
        settings: Settings,
        (method, weights): (&str, Option<&Path>),
        maps: &[String],
        worlds_dir: Option<&Path>,
        threads: Option<usize>,
        quiet: bool,
    ) -> Result<Plan> {
        // Fail on an unknown method or map, or on missing or corrupt weights, before any work.
        let (factory, model) = simrun_methods::factory(method, weights)?;
        // The method's own name: a ladder spec in its canonical form.
        let method = factory()?.name().to_string();
        let method = method.as_str();
        let weights = model.map(|m| format!("{}#{:016x}", m.path.display(), m.digest));
        let maps = maps
            .iter()
            .map(|m| Ok((m.clone(), worlds::load(m, worlds_dir)?)))
            .collect::<Result<Vec<_>>>()?;
        let threads =
            threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        Ok(Plan {
            suite,
            settings,
            method: method.into(),
            factory,
            weights,
            maps,
            threads,
            quiet,
        })
    }

    /// What defines the flights: the world, scenario and physics sources the binary was built from and
    /// the suite.
    fn fingerprint(&self) -> String {
        fingerprint_of(&self.suite)
    }

    /// The part of a run that a resumed run must share with the interrupted one.
    fn identity(&self) -> serde_json::Value {
        serde_json::json!({
            "suite": self.suite,
            "method": self.method,
            "weights": self.weights,
            "settings": self.settings,
            "maps": self.maps.iter().map(|(m, _)| m).collect::<Vec<_>>(),
        })
    }

    /// Fly every map. With `out`, finished flights are journalled to `<out>.jsonl` as they end and the
    /// result file is rewritten after each map; `resume` continues an interrupted journal.
    fn execute(
        &self,
        out: Option<&Path>,
        resume: bool,
        rec: &record::RecordOpts,
    ) -> Result<ResultFile> {
        let mut file = ResultFile {
            simrun_version: env!("CARGO_PKG_VERSION").into(),
            git_revision: env!("SIMRUN_GIT_REVISION").into(),
            suite: self.suite.clone(),
            method: self.method.clone(),
            weights: self.weights.clone(),
            settings: self.settings.clone(),
            fingerprint: self.fingerprint(),
            runs: vec![],
        };
        let (journal, done) = match out {
            Some(out) => {
                let (j, d) =
                    journal::Journal::open(&out.with_extension("jsonl"), &self.identity(), resume)?;
                (Some(j), d)
            }
            None => (None, journal::Done::new()),
        };
        let failed_append = std::sync::atomic::AtomicBool::new(false);
        let factory = self.factory.clone();
        let make_method = move || factory();
        let use_wgpu = self.settings.renderer == "wgpu";
        let make_renderer = || -> Result<Box<dyn Renderer>, simrun_camera::RenderError> {
            if use_wgpu {
                let opts = simrun_camera_wgpu::WgpuOptions::allow_software();
                Ok(Box::new(simrun_camera_wgpu::WgpuRenderer::new(opts)?))
            } else {
                Ok(Box::new(CpuRenderer::new()))
            }
        };
        let empty = std::collections::BTreeMap::new();
        for (map, cfg) in &self.maps {
            let label = format!("{map} / {}", self.method);
            let progress = Progress::new(&label, self.quiet);
            let report = |done: usize, total: usize| progress.update(done, total);
            let append = |f: &simrun_harness::FlightRecord| {
                if let Some(j) = &journal
                    && let Err(e) = j.append(map, f)
                    && !failed_append.swap(true, std::sync::atomic::Ordering::Relaxed)
                {
                    eprintln!("simrun: cannot append to {}: {e:#}", j.path.display());
                }
            };
            let done_here = done.get(map).unwrap_or(&empty);
            let resumed = done_here.range(..self.suite.flights).count();
            if resumed > 0 && !self.quiet {
                eprintln!("{label}: resuming with {resumed} flights already flown");
            }
            let observe = |all: bool| {
                let method = self.method.clone();
                let (map, planner, seed) = (map.clone(), self.settings.planner, self.suite.seed);
                let settings = self.settings.clone();
                let rec = rec.clone();
                move |world: &simrun_world::World, route: &simrun_harness::Route| {
                    if !(all || (rec.active() && rec.flights.contains(&route.index))) {
                        return None;
                    }
                    let meta = serde_json::json!({
                        "map": map, "method": method, "index": route.index, "suite_seed": seed,
                        "settings": settings,
                    });
                    Some(Box::new(record::FlightObserver::new(
                        &rec, &map, &method, planner, world, route, meta,
                    )) as Box<dyn simrun_harness::Observer>)
                }
            };
            let chosen = observe(false);
            let runner = Runner {
                suite: &self.suite,
                settings: &self.settings,
                threads: self.threads,
                make_method: &make_method,
                make_renderer: &make_renderer,
                hooks: Hooks {
                    progress: &report,
                    on_flight: &append,
                    done: done_here,
                    observer: &chosen,
                },
            };
            let result = runner.run_map(map, cfg);
            progress.finish();
            match result {
                Ok(r) if rec.collisions => {
                    // Fly the collided flights again with the recorder attached; flights are
                    // deterministic, so they must come out the same.
                    let others: std::collections::BTreeMap<usize, simrun_harness::FlightRecord> = r
                        .flights
                        .iter()
                        .filter(|f| f.outcome != simrun_harness::Outcome::Collision)
                        .map(|f| (f.index, f.clone()))
                        .collect();
                    let all = observe(true);
                    let again = Runner {
                        hooks: Hooks {
                            done: &others,
                            observer: &all,
                            ..Hooks::none()
                        },
                        ..runner
                    };
                    let r2 = again.run_map(map, cfg).map_err(|(e, _)| e)?;
                    if r2.flights != r.flights {
                        eprintln!(
                            "simrun: warning: recorded flights of {map} differ from the first run"
                        );
                    }
                    file.runs.push(r);
                    if let Some(out) = out {
                        write_json(out, &file)?;
                    }
                }
                Ok(r) => {
                    file.runs.push(r);
                    if let Some(out) = out {
                        write_json(out, &file)?;
                    }
                }
                Err((e, partial)) => {
                    let kept = match &journal {
                        Some(j) => format!(
                            "; {} finished flights of {map} are kept in {} (rerun with --resume to continue)",
                            partial.len(),
                            j.path.display()
                        ),
                        None => String::new(),
                    };
                    return Err(anyhow::Error::new(e).context(format!("run stopped{kept}")));
                }
            }
        }
        if failed_append.into_inner() {
            bail!(
                "the flight journal could not be written; the results above are complete but were not journalled"
            );
        }
        if let Some(j) = journal {
            j.remove()?;
        }
        Ok(file)
    }
}

/// What defines a suite's flights: the world, scenario and physics sources this binary was built from,
/// and the suite.
fn fingerprint_of(suite: &Suite) -> String {
    let text = serde_json::to_string(suite).unwrap_or_default();
    format!(
        "{}-{:016x}",
        env!("SIMRUN_SIM_FINGERPRINT"),
        simrun_nets::io::fnv1a64(text.as_bytes())
    )
}

fn default_out(suite: &Suite, map: &str, method: &str) -> PathBuf {
    PathBuf::from("out").join(format!(
        "{}_{map}_{method}_s{}.json",
        suite.name, suite.seed
    ))
}

fn run(a: RunArgs, bench: bool) -> Result<()> {
    let plan = Plan::from_args(&a)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| default_out(&plan.suite, &a.map, &a.method));
    let rec = record::RecordOpts {
        dir: a.record.clone(),
        frames: a.frames.clone(),
        flights: a.record_flights.clone(),
        collisions: a.record_collisions,
        compression: match a.record_compression {
            RecordCompression::Lz4 => simrun_record::Compression::Lz4,
            RecordCompression::Zstd => simrun_record::Compression::Zstd,
            RecordCompression::None => simrun_record::Compression::None,
        },
    };
    rec.validate()?;
    let file = plan.execute(Some(&out), a.resume, &rec)?;
    for e in record::ERRORS.lock().unwrap().iter() {
        eprintln!("simrun: recording: {e}");
    }
    print!("{}", summary_table(&file.runs));
    let rows = table_cmd::rate_rows(file.runs.iter());
    if let Err(e) = simrun_record::rate_plot(
        &out.with_extension("svg"),
        &out.with_extension("png"),
        &rows,
    ) {
        eprintln!("simrun: cannot draw the rate plot: {e}");
    }
    if bench {
        print_bench(&file.runs);
    }
    if !a.quiet {
        eprintln!("results written to {}", out.display());
    }
    Ok(())
}

/// Fly a result file's runs again and check that every flight comes out the same.
fn rerun(
    path: &Path,
    map: Option<&str>,
    threads: Option<usize>,
    worlds_dir: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    let mut old = read_results(path)?;
    if let Some(m) = map {
        if !old.runs.iter().any(|r| r.map == m) {
            bail!(
                "{}: no run of map `{m}` (it has: {})",
                path.display(),
                old.runs
                    .iter()
                    .map(|r| r.map.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        old.runs.retain(|r| r.map == m);
    }
    let maps: Vec<String> = old.runs.iter().map(|r| r.map.clone()).collect();
    if maps.is_empty() {
        bail!("{}: the result file has no runs", path.display());
    }
    // A learned run is flown again with the weights it recorded, and they must be the same file.
    let weights = old
        .weights
        .as_deref()
        .map(|w| PathBuf::from(w.rsplit_once('#').map_or(w, |(p, _)| p)));
    let plan = Plan::new(
        old.suite.clone(),
        old.settings.clone(),
        (&old.method, weights.as_deref()),
        &maps,
        worlds_dir,
        threads,
        quiet,
    )?;
    if old.weights.is_some() && plan.weights != old.weights {
        bail!(
            "{}: made with weights {}, but {} now holds other weights (digest differs)",
            path.display(),
            old.weights.as_deref().unwrap_or("-"),
            plan.weights.as_deref().unwrap_or("-")
        );
    }
    if old.git_revision != env!("SIMRUN_GIT_REVISION") {
        eprintln!(
            "note: {} was made by revision {}, this binary is {}",
            path.display(),
            old.git_revision,
            env!("SIMRUN_GIT_REVISION")
        );
    }
    let new = plan.execute(None, false, &record::RecordOpts::default())?;
    print!("{}", summary_table(&new.runs));
    let mut differ = 0;
    for (o, n) in old.runs.iter().zip(&new.runs) {
        if o.world_file != n.world_file {
            eprintln!(
                "{}: the world file differs from the one the result was made with",
                o.map
            );
        }
        for (a, b) in o.flights.iter().zip(&n.flights) {
            if a != b {
                differ += 1;
                if differ <= 10 {
                    println!(
                        "{} flight {}: was {:?} at {:.2} s, now {:?} at {:.2} s",
                        o.map, a.index, a.outcome, a.time, b.outcome, b.time
                    );
                }
            }
        }
    }
    let total: usize = new.runs.iter().map(|r| r.flights.len()).sum();
    if differ > 0 {
        bail!("{differ} of {total} flights differ from {}", path.display());
    }
    println!(
        "reproduced: all {total} flights identical to {}",
        path.display()
    );
    Ok(())
}

fn print_bench(runs: &[MapRun]) {
    println!(
        "\n{:<13} {:>7} {:>8} {:>10} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "map",
        "threads",
        "wall s",
        "sim s",
        "RTF",
        "render ms",
        "method ms",
        "plan ms",
        "phys ms",
        "step us",
        "setup ms"
    );
    for r in runs {
        let p = &r.perf;
        println!(
            "{:<13} {:>7} {:>8.1} {:>10.1} {:>8.1} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.2} {:>9.1}",
            r.map,
            p.threads,
            p.wall_s,
            r.summary.simulated_time,
            p.real_time_factor,
            p.render_ms_per_tick,
            p.method_ms_per_tick,
            p.planner_ms_per_tick,
            p.physics_ms_per_tick,
            p.physics_us_per_step,
            p.world_setup_ms_per_flight
        );
    }
    println!(
        "(per-tick costs are CPU time per control tick, summed over threads; physics covers one control period)"
    );
}

fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    // Write beside and rename, so that a crash never leaves a truncated result file.
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn read_results(path: &Path) -> Result<ResultFile> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a simrun result file", path.display()))
}

fn compare_files(a: &Path, b: &Path) -> Result<()> {
    let (fa, fb) = (read_results(a)?, read_results(b)?);
    println!(
        "{:<13} {:<17} {:<17} {:>7} {:>8} {:>8} {:>6} {:>6} {:>12} {:>12}",
        "map",
        "a",
        "b",
        "flights",
        "a rate%",
        "b rate%",
        "only a",
        "only b",
        "McNemar p",
        "p(b worse)"
    );
    let mut paired = 0;
    for ra in &fa.runs {
        let Some(rb) = fb.runs.iter().find(|r| r.map == ra.map) else {
            continue;
        };
        let p = compare(ra, rb).map_err(anyhow::Error::msg)?;
        paired += 1;
        println!(
            "{:<13} {:<17} {:<17} {:>7} {:>8.2} {:>8.2} {:>6} {:>6} {:>12.3e} {:>12.3e}",
            p.map,
            p.a,
            p.b,
            p.flights,
            100.0 * ra.summary.collision_rate,
            100.0 * rb.summary.collision_rate,
            p.only_a,
            p.only_b,
            p.p_two_sided,
            p.p_b_worse
        );
    }
    if paired == 0 {
        bail!("{} and {} share no map", a.display(), b.display());
    }
    Ok(())
}

/// Progress bar on stderr (indicatif) with rate and ETA; hidden with `--quiet` or when stdout is not a
/// terminal (logs and pipes get only the results).
struct Progress {
    bar: indicatif::ProgressBar,
    first: std::sync::Once,
}

impl Progress {
    fn new(label: &str, quiet: bool) -> Self {
        let bar = if quiet || !std::io::stdout().is_terminal() {
            indicatif::ProgressBar::hidden()
        } else {
            let b = indicatif::ProgressBar::with_draw_target(
                None,
                indicatif::ProgressDrawTarget::stderr(),
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{msg} [{bar:30}] {pos}/{len} flights, {per_sec}, ETA {eta}",
            ) {
                b.set_style(style.progress_chars("=> "));
            }
            b
        };
        bar.set_message(label.to_string());
        Progress {
            bar,
            first: std::sync::Once::new(),
        }
    }

    fn update(&self, done: usize, total: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        // Flights taken over from a journal arrive at once: rate and ETA count from here on.
        self.first.call_once(|| self.bar.reset_eta());
    }

    fn finish(&self) {
        self.bar.finish();
    }
}
