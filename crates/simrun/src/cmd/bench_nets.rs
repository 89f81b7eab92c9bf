//! `simrun bench-nets`: the paper's Tables 3 and 4 on this machine. Times the seven networks of its
//! comparison (`simrun_nets::zoo`) at 256x256 and 256x1024, batch 1, on one thread and on all, and
//! writes `results/table3.md` and `results/table4.md` with the paper's three devices beside.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use simrun_nets::cpu;
use simrun_nets::zoo::bench::{Cell, Journal, Protocol, time};
use simrun_nets::zoo::table::{Meta, Row, markdown};
use simrun_nets::zoo::{Network, PUBLISHED_NGF, ZooNet, check_size, cost, inputs};

use crate::progress::Bar;

/// Arguments of the `bench-nets` subcommand.
#[derive(clap::Args, Debug)]
pub struct BenchNetsArgs {
    /// Tables to make: 3 (256x256, AirSim), 4 (256x1024, KITTI).
    #[arg(long, value_delimiter = ',', default_value = "3,4")]
    pub tables: Vec<u8>,
    /// Networks, by name (eigen, pix2pix, pix2pix-flow, cyclegan, xin, kuznietsov, ours); default all.
    #[arg(long, value_delimiter = ',')]
    pub nets: Vec<String>,
    /// Timed runs per cell (the paper: 1000).
    #[arg(long, default_value_t = 1000)]
    pub runs: usize,
    /// Untimed runs before each cell.
    #[arg(long, default_value_t = 10)]
    pub warmup: usize,
    /// Stop a cell's timed runs after this many seconds (at least --min-runs); the table says how
    /// many runs each cell had. Default: no limit.
    #[arg(long)]
    pub budget_s: Option<f64>,
    /// Fewest timed runs of a cell under --budget-s.
    #[arg(long, default_value_t = 10)]
    pub min_runs: usize,
    /// Thread counts to time; 0 means all cores. Default: 1 and all.
    #[arg(long, value_delimiter = ',', default_value = "1,0")]
    pub threads: Vec<usize>,
    /// Width of the flown methods' networks (Pix2Pix's and CycleGAN's published 64).
    #[arg(long, default_value_t = PUBLISHED_NGF)]
    pub ngf: usize,
    /// Directory for table3.md and table4.md.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Continue an interrupted run: reuse the cells in OUT/bench-nets.jsonl timed with the same
    /// settings (the journal is removed once all tables are written).
    #[arg(long)]
    pub resume: bool,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

fn machine(cores: usize) -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    format!("{model}, {cores} cores")
}

pub fn run(a: BenchNetsArgs) -> Result<()> {
    let nets: Vec<Network> = if a.nets.is_empty() {
        Network::ALL.to_vec()
    } else {
        a.nets
            .iter()
            .map(|n| {
                Network::from_name(n).with_context(|| {
                    format!(
                        "unknown network `{n}` (one of: {})",
                        Network::ALL.map(|n| n.name()).join(", ")
                    )
                })
            })
            .collect::<Result<_>>()?
    };
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    if let Some(b) = a.budget_s
        && !(b.is_finite() && b >= 0.0)
    {
        bail!("--budget-s {b} must be a non-negative number of seconds");
    }
    if !(1..=256).contains(&a.ngf) {
        bail!("--ngf {} must be 1..=256", a.ngf);
    }
    if let Some(t) = a.tables.iter().find(|t| !matches!(t, 3 | 4)) {
        bail!("--tables {t}: the paper's inference tables are 3 and 4");
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut threads: Vec<usize> = a
        .threads
        .iter()
        .map(|&t| if t == 0 { cores } else { t })
        .collect();
    threads.dedup();
    let protocol = Protocol {
        warmup: a.warmup,
        runs: a.runs,
        budget: a.budget_s.map(Duration::from_secs_f64),
        min_runs: a.min_runs.clamp(1, a.runs),
    };
    let command = std::iter::once("simrun".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}", a.out.display()))?;
    let mut journal =
        Journal::open(&a.out.join("bench-nets.jsonl"), a.resume).map_err(anyhow::Error::msg)?;
    let bar = Bar::new(a.quiet);
    let device = cpu();
    for &table in &a.tables {
        let (h, w) = if table == 3 { (256, 256) } else { (256, 1024) };
        check_size(h, w).map_err(anyhow::Error::msg)?;
        let mut rows = Vec::new();
        for &net in &nets {
            // Built only when a cell is not in the journal already.
            let mut built: Option<(ZooNet, simrun_nets::zoo::Inputs)> = None;
            let mut timings = Vec::new();
            for &t in &threads {
                let mut cell = Cell {
                    table,
                    net: net.name().to_string(),
                    threads: t,
                    ngf: a.ngf,
                    warmup: protocol.warmup,
                    runs: protocol.runs,
                    budget_s: a.budget_s,
                    min_runs: protocol.min_runs,
                    timing: simrun_nets::zoo::bench::Timing::of(&[0.0]),
                };
                let (timing, from) = match journal.find(&cell) {
                    Some(timing) => (timing, " (from the journal)"),
                    None => {
                        bar.begin(
                            &format!("table {table} {} {t} thread(s)", net.name()),
                            a.runs,
                            "runs",
                        );
                        let (net_built, x) = built.get_or_insert_with(|| {
                            (
                                ZooNet::new(net, h, w, a.ngf, &device),
                                inputs(net, h, w, &device),
                            )
                        });
                        let timing = time(net_built, x, t, &protocol, |k| bar.set(k));
                        bar.done();
                        cell.timing = timing;
                        journal.append(cell).map_err(anyhow::Error::msg)?;
                        (timing, "")
                    }
                };
                bar.line(&format!(
                    "table {table} {:<13} {t} thread(s): mean {:.2} ms, median {:.2} ms ({} runs){from}",
                    net.name(),
                    timing.mean_ms,
                    timing.median_ms,
                    timing.runs
                ));
                timings.push((t, timing));
            }
            rows.push(Row {
                net,
                cost: cost(net, h, w, a.ngf),
                timings,
            });
        }
        let meta = Meta {
            table,
            h,
            w,
            ngf: a.ngf,
            machine: machine(cores),
            command: command.clone(),
            protocol: protocol.clone(),
        };
        let md = markdown(&meta, &rows);
        let path = a.out.join(format!("table{table}.md"));
        std::fs::write(&path, &md).with_context(|| format!("writing {}", path.display()))?;
        print!("{md}");
        println!("(written to {})\n", path.display());
    }
    journal.finish().map_err(anyhow::Error::msg)?;
    Ok(())
}
