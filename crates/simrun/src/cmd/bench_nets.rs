//! `simrun bench-nets`: the paper's Tables 3 and 4 on this machine. Times the seven networks of its
//! comparison (`simrun_nets::zoo`) at 256x256 and 256x1024, batch 1, on one thread and on all, and
//! writes `results/table3.md` and `results/table4.md` with the paper's three devices beside.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, bail};
use simrun_nets::zoo::bench::Protocol;
use simrun_nets::zoo::{Network, PUBLISHED_NGF, run};

use simrun_progress::Bar;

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

pub fn run(a: BenchNetsArgs) -> Result<()> {
    let nets = Network::parse_list(&a.nets).map_err(anyhow::Error::msg)?;
    if let Some(b) = a.budget_s
        && !(b.is_finite() && b >= 0.0)
    {
        bail!("--budget-s {b} must be a non-negative number of seconds");
    }
    let spec = run::Spec {
        tables: a.tables.clone(),
        nets,
        threads: run::Spec::thread_counts(&a.threads),
        ngf: a.ngf,
        protocol: Protocol {
            warmup: a.warmup,
            runs: a.runs,
            budget: a.budget_s.map(Duration::from_secs_f64),
            min_runs: a.min_runs.clamp(1, a.runs.max(1)),
        },
        command: super::command_line(),
    };
    let written =
        run::run(&spec, &a.out, a.resume, &Bar::new(a.quiet)).map_err(anyhow::Error::msg)?;
    for (path, md) in written {
        print!("{md}");
        println!("(written to {})\n", path.display());
    }
    Ok(())
}
