//! One module per subcommand: argument structs, and the calls into `simrun-experiment` with the
//! printing around them.

pub mod compare;
pub mod dataset;
pub mod estimate;
pub mod flow;
pub mod gate;
pub mod learn;
pub mod merge;
pub mod rerun;
pub mod restamp;
pub mod run;
pub mod slurm;
pub mod table;
