//! # simrun
//!
//! The command line: `simrun --map city --method ours --flights 400` flies the suite and prints the
//! collision rate. One module per subcommand under `cmd/` parses its arguments, calls
//! `simrun-experiment` (runs, reruns, the gate, Table 6) and prints; `simrun-progress` draws the
//! progress bars. Only these two crates know about terminals, and only this one about signals
//! (`interrupt`: Ctrl-C and SIGTERM stop a run cleanly, exit status 130 or 143).

mod cmd;
mod interrupt;

use clap::{Parser, Subcommand};
use cmd::run::RunArgs;
use cmd::{
    bench_nets, compare, curves, dataset, envelope, estimate, flow, gate, kitti, learn, merge,
    nets_report, openloop, power, rerun, restamp, run, slurm, study, sweep, table,
};
use std::path::PathBuf;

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
    /// Time the seven networks of the paper's Tables 3 and 4 and write results/table3.md, table4.md.
    BenchNets(bench_nets::BenchNetsArgs),
    /// Pair two result files flight by flight: McNemar's exact test per map.
    Compare {
        /// Result file of the first method.
        a: PathBuf,
        /// Result file of the second method.
        b: PathBuf,
    },
    /// Fly a result file's suite again and check every flight comes out identical.
    Rerun(rerun::RerunArgs),
    /// Give result files this binary's fingerprint where an older binary shows their flights unchanged.
    Restamp(restamp::RestampArgs),
    /// Join the files of a run's shards (`--shard K/N`) into the file the whole run would have written.
    Merge(merge::MergeArgs),
    /// Fly a run as a Slurm job array of shards, wait, and merge them into one result file.
    Slurm(slurm::SlurmArgs),
    /// The follow-up job of `simrun slurm --no-wait`: merge, or resubmit the unfinished shards.
    #[command(hide = true)]
    SlurmNext(slurm::NextArgs),
    /// Regression gate: rerun a suite and fail if a method collides more than its committed baseline.
    Gate(gate::GateArgs),
    /// Fly a grid of runs (designs times methods) resumably and write its paired report.
    Sweep(sweep::SweepArgs),
    /// The safe-speed envelope: each method and the ideal camera flown at every cruise speed on the same flights, resumably; writes each method's safe speed (the fastest at which it does not fail more than depth255), its 10 % failure speed and the figure.
    Envelope(envelope::EnvelopeArgs),
    /// Power of the paired gate: what McNemar's test catches with so many flights.
    Power(power::PowerArgs),
    /// Summarise an MCAP recording: topics, message counts, duration, outcome.
    Replay {
        /// A recording written with --record.
        file: PathBuf,
    },
    /// Dense Farnebäck optical flow between two PNG images.
    Flow(flow::FlowArgs),
    /// One frame through a method: its raw output (.npy) and the planner's image (.png).
    Estimate(estimate::EstimateArgs),
    /// Record a training dataset (previous RGB, RGB, true depth) from flights of any run: by default depth255 under the paper's max-sum planner, or any suite and method (--takeover: the ideal camera takes over near obstacles).
    Dataset(dataset::DatasetArgs),
    /// Train a learned estimator on a dataset (checkpoints every epoch, --resume).
    Train(learn::TrainArgs),
    /// Depth error and accuracy (RMSE, Rel, delta1-3) of weights files on a dataset split.
    Eval(learn::EvalArgs),
    /// Open-loop metrics of any estimators on a dataset split: depth error overall and near, planner agreement per rule, section error.
    Openloop(openloop::OpenloopArgs),
    /// The depth-vs-crashes analysis: Spearman's rho of every open-loop metric against the failure rate, per protocol, with bootstrap intervals; writes results/depth-vs-crashes.md.
    Study(study::StudyArgs),
    /// Learning curves of the training runs (validation RMSE and delta1 by epoch from each run's log.jsonl); writes results/models/curves.md and its plots.
    Curves(curves::CurvesArgs),
    /// Issue 50's training experiment report (the arms, the DAgger rounds, the final weights, checkpoints, error by distance, learning curves); writes results/flying-nets.md and its figures.
    NetsReport(nets_report::NetsReportArgs),
    /// Table 2: weights files on KITTI's raw data (Eigen split, Garg crop, 80 m cap); writes results/table2.md.
    EvalKitti(kitti::EvalKittiArgs),
    /// Markdown tables of result files with the rate plot embedded; `--paper` writes the paper's tables.
    Table(table::TableArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run::run(cli.run, false),
        Some(Cmd::Run(a)) => run::run(a, false),
        Some(Cmd::Bench(a)) => run::run(a, true),
        Some(Cmd::BenchNets(a)) => bench_nets::run(a),
        Some(Cmd::Compare { a, b }) => compare::compare_files(&a, &b),
        Some(Cmd::Rerun(a)) => rerun::run(a),
        Some(Cmd::Restamp(a)) => restamp::run(a),
        Some(Cmd::Merge(a)) => merge::run(a),
        Some(Cmd::Slurm(a)) => slurm::run(a),
        Some(Cmd::SlurmNext(a)) => slurm::next(a),
        Some(Cmd::Gate(a)) => gate::run(a),
        Some(Cmd::Sweep(a)) => sweep::run(a),
        Some(Cmd::Envelope(a)) => envelope::run(a),
        Some(Cmd::Power(a)) => power::run(a),
        Some(Cmd::Replay { file }) => simrun_record::inspect(&file)
            .map(|s| print!("{s}"))
            .map_err(anyhow::Error::from),
        Some(Cmd::Flow(a)) => flow::run(a),
        Some(Cmd::Estimate(a)) => estimate::run(a),
        Some(Cmd::Dataset(a)) => dataset::run(a),
        Some(Cmd::Train(a)) => learn::train(a),
        Some(Cmd::Eval(a)) => learn::eval(a),
        Some(Cmd::Openloop(a)) => openloop::run(a),
        Some(Cmd::Study(a)) => study::run(a),
        Some(Cmd::Curves(a)) => curves::run(a),
        Some(Cmd::NetsReport(a)) => nets_report::run(a),
        Some(Cmd::EvalKitti(a)) => kitti::run(a),
        Some(Cmd::Table(a)) => table::run(a),
    };
    if let Err(e) = result {
        if let Some((line, status)) = interrupt::stopped_line(&e) {
            eprintln!("{line}");
            std::process::exit(status);
        }
        eprintln!("simrun: error: {}", simrun_experiment::error_line(&e));
        std::process::exit(1);
    }
}
