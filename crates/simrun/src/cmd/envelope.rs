//! `simrun envelope --method M [--method M2 ...] [--speeds 3,5,8,10]`: the safe-speed envelope.
//! Every speed's suite flown with the ideal camera (the reference) and each method on the same
//! flights, one resumable cell per (speed, method) under `--out`
//! (`simrun_experiment::envelope`), then the report with each method's safe speed and its figure
//! (`simrun_report::envelope`).

use anyhow::{Result, bail};
use clap::Args;
use simrun_experiment::envelope::{self, DEFAULT_SUITE, Envelope};
use simrun_experiment::slurm::Done;
use simrun_experiment::spec::PlannerChoice;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct EnvelopeArgs {
    /// A method to fly beside the reference depth255 (repeat --method for more): a built-in
    /// method, a ladder rung (`depth255:noise=0.25`), a learned one (`ours`, or
    /// `LABEL=METHOD@WEIGHTS`), or onnx:MODEL.onnx (with --latency-ms). `python:NAME` names the
    /// cells of a Python callable flown by the package's simrun.envelope.
    #[arg(long = "method", value_name = "METHOD", required = true)]
    methods: Vec<String>,
    /// Cruise speeds (m/s), above 0 and at most the velocity controller's 10 m/s.
    #[arg(long, value_delimiter = ',', value_name = "M/S,...", default_values_t = envelope::DEFAULT_SPEEDS, value_parser = envelope::parse_speed, allow_negative_numbers = true)]
    speeds: Vec<f32>,
    /// Suite: a name in scenarios/ or a suite file; its protocol (planner, depth units) unless
    /// --planner is given.
    #[arg(long, default_value = DEFAULT_SUITE)]
    suite: String,
    /// Flights per map (default: the suite's).
    #[arg(long, allow_negative_numbers = true)]
    flights: Option<usize>,
    /// Planner rule (default: the suite's protocol's).
    #[arg(long, value_name = "RULE")]
    planner: Option<PlannerChoice>,
    /// The methods' latency in ms (the reference keeps 0 ms); needed for an onnx: method, whose
    /// measured inference time would differ between cells. Default: each method's own.
    #[arg(long)]
    latency_ms: Option<f32>,
    /// Directory of the cells (`<out>/v<speed>/<method>.json`).
    #[arg(long, default_value = "out/envelope")]
    out: PathBuf,
    /// The report (default: <out>/envelope.md), its figure beside it (.svg, .png).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Continue an envelope already begun: finished cells are not flown again, a cell with a
    /// journal resumes from it. Without it, cells already under --out are an error.
    #[arg(long)]
    resume: bool,
    /// Write the report from the cells already finished, flying nothing.
    #[arg(long, conflicts_with = "resume")]
    report_only: bool,
    /// Fly each cell not yet finished as a Slurm job array of N shards (`simrun slurm`'s
    /// machinery; a dependent job merges each into its cell's file) and return without waiting;
    /// `--report-only` writes the report once the jobs are done, and the same command again
    /// submits only what is still missing.
    #[arg(long, value_name = "N", conflicts_with = "report_only")]
    slurm_shards: Option<usize>,
    /// Slurm partition of the jobs (with --slurm-shards).
    #[arg(long, requires = "slurm_shards")]
    partition: Option<String>,
    /// Time limit of each task, in Slurm's notation (with --slurm-shards).
    #[arg(long, requires = "slurm_shards")]
    time: Option<String>,
    /// CPUs per task; each shard flies on that many threads (with --slurm-shards).
    #[arg(long, requires = "slurm_shards", default_value_t = 1)]
    cpus_per_task: usize,
    /// How many times each cell's follow-up job submits the shards that did not finish again,
    /// from their journals (with --slurm-shards).
    #[arg(long, requires = "slurm_shards", default_value_t = 2)]
    retries: usize,
    #[command(flatten)]
    common: super::Common,
}

pub fn run(a: EnvelopeArgs) -> Result<()> {
    if a.common.worlds.is_some() {
        bail!("--worlds: an envelope flies the embedded worlds (its cells must stay paired)");
    }
    if let Some(report) = &a.report {
        // Its figure goes beside it (`.svg`, `.png`).
        simrun_experiment::results::check_not_directory(
            report,
            "--report",
            "the report's path",
            "envelope.md",
        )?;
    }
    let e = Envelope {
        suite: a.suite,
        flights: a.flights,
        planner: a.planner,
        methods: a.methods,
        speeds: a.speeds,
        report: a.report.unwrap_or_else(|| a.out.join("envelope.md")),
        out: a.out,
        latency_ms: a.latency_ms,
    }
    .checked()?;
    if let Some(shards) = a.slurm_shards {
        if a.common.threads.is_some() {
            bail!("--threads: each task flies on --cpus-per-task threads under --slurm-shards");
        }
        if !a.resume
            && let Some(p) = e.existing_cells().first()
        {
            bail!(
                "{} exists: the envelope is begun; pass --resume to submit only what is missing",
                p.display()
            );
        }
        let submit = simrun_experiment::slurm::Submit {
            shards,
            partition: a.partition,
            time: a.time,
            cpus_per_task: a.cpus_per_task,
            retries: a.retries,
            no_wait: true,
            poll: 2.0,
        };
        let bar = simrun_progress::Bar::new(a.common.quiet);
        let pending = e.pending()?;
        for (spec, cell) in &pending {
            if let Some(dir) = cell.parent() {
                std::fs::create_dir_all(dir)?;
            }
            let job = submit.job(spec.clone(), cell, vec![])?;
            let poll = std::time::Duration::from_secs_f64(submit.poll);
            match job.run(true, poll, &bar)? {
                Done::Submitted { array, merge } => {
                    println!("{}: array {array}, merge job {merge}", cell.display())
                }
                Done::Merged(_) => println!("{}: merged", cell.display()),
            }
        }
        if !a.common.quiet {
            eprintln!(
                "simrun: {} cells submitted; `--report-only` writes the report once they are merged",
                pending.len()
            );
        }
        return Ok(());
    }
    if !a.report_only {
        let bar = std::sync::Arc::new(simrun_progress::Bar::new(a.common.quiet));
        let stop = crate::interrupt::install(
            crate::interrupt::GoOn::Resume,
            "the cell being flown launches no new flight, and the flights in the air finish",
            bar.clone(),
            crate::interrupt::cell_journals_kept(e.out.clone()),
        );
        let n = e.run(a.common.threads, a.resume, &*bar, &stop)?;
        if !a.common.quiet {
            eprintln!("simrun: {n} cells flown");
        }
    }
    let path = simrun_report::envelope::write(&e)?;
    if !a.common.quiet {
        eprintln!("report written to {}", path.display());
    }
    Ok(())
}
