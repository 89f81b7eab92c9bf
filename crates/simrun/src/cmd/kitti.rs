//! `simrun eval-kitti --kitti DIR --weights W.bin`: the paper's Table 2 on KITTI's raw data for users
//! who have it (KITTI cannot be downloaded by simrun). Writes `results/table2.md`.

use std::path::PathBuf;

use anyhow::Result;
use simrun_kitti::GroundTruth;
use simrun_kitti::eval::Protocol;
use simrun_learning::kitti::{KittiSpec, evaluate_kitti};

use simrun_progress::Bar;

/// Arguments of the `eval-kitti` subcommand.
#[derive(clap::Args, Debug)]
pub struct EvalKittiArgs {
    /// KITTI raw data's root: the folder holding 2011_09_26/ (calibration files, DATE_drive_NNNN_sync/).
    #[arg(long)]
    pub kitti: PathBuf,
    /// `eigen` (the embedded Eigen et al. test split, 697 frames) or a list file of
    /// `DATE/DRIVE FRAME l|r` lines.
    #[arg(long, default_value = "eigen")]
    pub split: String,
    /// Weights files to evaluate (one row each).
    #[arg(long, required = true, num_args = 1..)]
    pub weights: Vec<PathBuf>,
    #[arg(long, value_enum, default_value = "velodyne")]
    pub gt: GroundTruth,
    /// Scale each prediction by median(truth) / median(prediction) (for estimators without metric
    /// scale).
    #[arg(long)]
    pub median_scaling: bool,
    /// Depth cap in metres (ground truth beyond it is not counted; predictions are clamped to it).
    #[arg(long, default_value_t = 80.0)]
    pub cap: f32,
    /// Evaluate the whole image instead of Garg's crop.
    #[arg(long)]
    pub no_crop: bool,
    /// Only the first N frames of the list.
    #[arg(long)]
    pub limit: Option<usize>,
    /// The Markdown table to write.
    #[arg(long, default_value = "results/table2.md")]
    pub out: PathBuf,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: EvalKittiArgs) -> Result<()> {
    if !(a.cap.is_finite() && a.cap > simrun_kitti::eval::MIN_DEPTH) {
        anyhow::bail!("--cap {} must be a positive depth in metres", a.cap);
    }
    let (mut entries, list_name) = simrun_kitti::split::load(&a.split)?;
    if let Some(n) = a.limit {
        entries.truncate(n.max(1));
    }
    let spec = KittiSpec {
        root: a.kitti.clone(),
        entries,
        list_name,
        truth: a.gt,
        protocol: Protocol {
            cap: a.cap,
            garg_crop: !a.no_crop,
            median_scaling: a.median_scaling,
        },
        weights: a.weights.clone(),
    };
    let bar = Bar::new(a.quiet);
    let ev = evaluate_kitti(&spec, &bar)?;
    print!("{}", ev.report());
    let command = super::command_line();
    ev.write_markdown(&a.out, &command)?;
    println!("written to {}", a.out.display());
    Ok(())
}
