//! One module per subcommand: argument structs, and the calls into `simrun-experiment` with the
//! printing around them.

pub mod bench_nets;
pub mod compare;
pub mod curves;
pub mod dataset;
pub mod envelope;
pub mod estimate;
pub mod flow;
pub mod gate;
pub mod kitti;
pub mod learn;
pub mod merge;
pub mod nets_report;
pub mod openloop;
pub mod power;
pub mod rerun;
pub mod restamp;
pub mod run;
pub mod slurm;
pub mod study;
pub mod sweep;
pub mod table;

/// The arguments every command that flies shares, flattened into each.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct Common {
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory of world files to use instead of the embedded ones (worlds/<map>.toml).
    #[arg(long)]
    pub worlds: Option<std::path::PathBuf>,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The command line as typed (`simrun ...`), which the tables written say made them.
pub fn command_line() -> String {
    std::iter::once("simrun".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ")
}
