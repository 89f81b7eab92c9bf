//! # simrun
//!
//! The command line: `simrun --map city --method depth255 --flights 400` flies the suite and prints the
//! collision rate; subcommands compare result files (`compare`), benchmark a run (`bench`) and compute
//! optical flow (`flow`). This crate owns argument parsing, the embedded default worlds, progress
//! output and writing result files; the experiment itself lives in `simrun-harness`.

mod flow_cmd;
mod worlds;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use simrun_camera::{CpuRenderer, Renderer};
use simrun_harness::{MapRun, ResultFile, Settings, Suite, compare, run_map, summary_table};
use simrun_planner::Rule;
use std::io::{IsTerminal, Write};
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
    /// Dense Farnebäck optical flow between two PNG images.
    Flow(flow_cmd::FlowArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RendererKind {
    Cpu,
    Wgpu,
    Auto,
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
    /// Depth method: depth10 (no return beyond 10 m), depth10-clamp, depth255 (learned methods come later).
    #[arg(long, default_value = "depth255")]
    method: String,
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
    /// Latency of the depth method (ms of sim time from frame to command).
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f32,
    /// Renderer: cpu (default), wgpu, or auto (wgpu where a real GPU exists).
    #[arg(long, value_enum, default_value = "cpu")]
    renderer: RendererKind,
    /// Planner rule.
    #[arg(long, value_enum, default_value = "paper")]
    planner: PlannerRule,
    /// Perez's rule: pixels nearer than this (in the method's units) are threats.
    #[arg(long, default_value_t = 5.0)]
    threat_distance: f32,
    /// Physics rate (Hz), at least 200.
    #[arg(long, default_value_t = 200.0)]
    physics_hz: f32,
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
        Some(Cmd::Flow(a)) => flow_cmd::run(a),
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
    if !(a.latency_ms.is_finite() && a.latency_ms >= 0.0) {
        bail!("--latency-ms must be >= 0, got {}", a.latency_ms);
    }
    let rule = match a.planner {
        PlannerRule::Paper => Rule::MaxSum,
        PlannerRule::Perez => Rule::Threat {
            threshold: a.threat_distance,
            max_share: 0.15,
        },
    };
    let renderer = match a.renderer {
        RendererKind::Cpu | RendererKind::Auto => "cpu",
        RendererKind::Wgpu => {
            bail!("--renderer wgpu: the wgpu renderer is not built into this binary yet")
        }
    };
    Ok(Settings {
        physics_hz: a.physics_hz,
        latency: a.latency_ms / 1000.0,
        planner: simrun_planner::PlannerConfig {
            rule,
            ..Default::default()
        },
        renderer: renderer.into(),
        ..Default::default()
    })
}

fn run(a: RunArgs, bench: bool) -> Result<()> {
    let mut suite = load_suite(&a.suite)?;
    if let Some(n) = a.flights {
        suite.flights = n;
    }
    if let Some(s) = a.seed {
        suite.seed = s;
    }
    let settings = settings_of(&a)?;
    // Fail on an unknown method before any work.
    simrun_methods::by_name(&a.method)?;
    let maps: Vec<String> = if a.map == "all" {
        suite.maps.clone()
    } else {
        vec![a.map.clone()]
    };
    let configs = maps
        .iter()
        .map(|m| worlds::load(m, a.worlds.as_deref()))
        .collect::<Result<Vec<_>>>()?;
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("out").join(format!(
            "{}_{}_{}_s{}.json",
            suite.name, a.map, a.method, suite.seed
        ))
    });
    let mut file = ResultFile {
        simrun_version: env!("CARGO_PKG_VERSION").into(),
        git_revision: env!("SIMRUN_GIT_REVISION").into(),
        suite: suite.clone(),
        method: a.method.clone(),
        settings: settings.clone(),
        runs: vec![],
    };
    let method = a.method.clone();
    let make_method = move || simrun_methods::by_name(&method);
    let make_renderer = || -> Box<dyn Renderer> { Box::new(CpuRenderer::new()) };
    for (map, cfg) in maps.iter().zip(&configs) {
        let label = format!("{map} / {}", a.method);
        let progress = Progress::new(&label, a.quiet);
        let report = |done: usize, total: usize| progress.update(done, total);
        let result = run_map(
            map,
            cfg,
            &suite,
            &settings,
            threads,
            &make_method,
            &make_renderer,
            &report,
        );
        progress.finish();
        match result {
            Ok(r) => {
                file.runs.push(r);
                write_json(&out, &file)?;
            }
            Err((e, partial)) => {
                // Keep what was flown: the finished flights of this map go to a side file.
                let side = out.with_extension(format!("{map}.partial.json"));
                let _ = write_json(&side, &partial);
                if !file.runs.is_empty() {
                    write_json(&out, &file)?;
                }
                return Err(anyhow::Error::new(e).context(format!(
                    "run stopped; {} finished flights of {map} saved to {}",
                    partial.len(),
                    side.display()
                )));
            }
        }
    }
    print!("{}", summary_table(&file.runs));
    if bench {
        print_bench(&file.runs);
    }
    if !a.quiet {
        eprintln!("results written to {}", out.display());
    }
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

/// Progress on stderr: a live line on a terminal, a line every 10 % otherwise.
struct Progress {
    label: String,
    quiet: bool,
    tty: bool,
    start: std::time::Instant,
    last_decile: std::sync::atomic::AtomicUsize,
}

impl Progress {
    fn new(label: &str, quiet: bool) -> Self {
        Progress {
            label: label.into(),
            quiet,
            tty: std::io::stderr().is_terminal(),
            start: std::time::Instant::now(),
            last_decile: std::sync::atomic::AtomicUsize::new(0),
        }
    }

    fn update(&self, done: usize, total: usize) {
        if self.quiet || total == 0 {
            return;
        }
        let el = self.start.elapsed().as_secs_f64();
        let eta = el / done as f64 * (total - done) as f64;
        let line = format!(
            "{}: {done}/{total} flights, {el:.0} s elapsed, ETA {eta:.0} s",
            self.label
        );
        if self.tty {
            eprint!("\r{line}   ");
            let _ = std::io::stderr().flush();
        } else {
            let decile = done * 10 / total;
            let prev = self
                .last_decile
                .fetch_max(decile, std::sync::atomic::Ordering::Relaxed);
            if decile > prev {
                eprintln!("{line}");
            }
        }
    }

    fn finish(&self) {
        if self.tty && !self.quiet {
            eprintln!();
        }
    }
}
