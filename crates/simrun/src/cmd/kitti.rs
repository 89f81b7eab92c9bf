//! `simrun eval-kitti --kitti DIR --weights W.bin`: the paper's Table 2 on KITTI's raw data for users
//! who have it (KITTI cannot be downloaded by simrun). Writes `results/table2.md`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use simrun_kitti::GroundTruth;
use simrun_kitti::eval::Protocol;
use simrun_kitti::split::{EIGEN_TEST, parse};
use simrun_learning::kitti::{KittiSpec, evaluate_kitti};

use crate::progress::Bar;

/// Where the ground truth comes from.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Truth {
    /// Velodyne scans projected with the calibration files (the Eigen split's usual truth).
    Velodyne,
    /// KITTI depth's annotated maps, placed as DRIVE/proj_depth/groundtruth/image_02/FRAME.png.
    Annotated,
}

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
    pub gt: Truth,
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
    let (mut entries, list_name) = if a.split == "eigen" {
        (
            parse(EIGEN_TEST, std::path::Path::new("eigen split"))?,
            "the Eigen test split (697 frames)".to_string(),
        )
    } else {
        let path = PathBuf::from(&a.split);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "--split {}: neither `eigen` nor a readable list file",
                path.display()
            )
        })?;
        (parse(&text, &path)?, format!("`{}`", path.display()))
    };
    if let Some(n) = a.limit {
        entries.truncate(n.max(1));
    }
    let spec = KittiSpec {
        root: a.kitti.clone(),
        entries,
        list_name,
        truth: match a.gt {
            Truth::Velodyne => GroundTruth::Velodyne,
            Truth::Annotated => GroundTruth::Annotated,
        },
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
    let command = std::iter::once("simrun".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    }
    std::fs::write(&a.out, ev.markdown(&command))
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    println!("written to {}", a.out.display());
    Ok(())
}
