//! `simrun estimate --method M [--weights F] PREV.png RGB.png --out DEPTH [--png]`: one frame
//! through a method; writes `DEPTH.npy` (the raw output, float32), `DEPTH.png` (the planner's 0-255
//! image) and with `--png` `DEPTH.color.png`.

use anyhow::Result;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct EstimateArgs {
    /// A learned method (pix2pix, pix2pix-flow, cyclegan, ours) or onnx:MODEL.onnx.
    #[arg(long)]
    pub method: String,
    /// Weights file of a learned method (default: results/models/<method>.bin).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// The previous frame (PNG; used by methods that read two frames).
    pub prev: PathBuf,
    /// The current frame (PNG, the same size).
    pub rgb: PathBuf,
    /// Output stem: writes DEPTH.npy, DEPTH.png (and DEPTH.color.png with --png).
    #[arg(long, value_name = "DEPTH")]
    pub out: PathBuf,
    /// Also write the planner's image in colour (near red, far blue), as recordings show it.
    #[arg(long)]
    pub png: bool,
}

pub fn run(a: EstimateArgs) -> Result<()> {
    use simrun_experiment::estimate;
    // Before the model loads: a stem that is a directory is refused at once.
    simrun_experiment::results::check_not_directory(&a.out, "--out", "a file stem", "depth")?;
    let e = estimate::estimate(&a.method, a.weights.as_deref(), &a.prev, &a.rgb)?;
    let files = estimate::write(&e, &a.out, a.png, &[&a.prev, &a.rgb])?;
    print!("{}", files.report(&e));
    Ok(())
}
