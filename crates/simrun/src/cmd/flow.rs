//! `simrun flow PREV.png NEXT.png --out FLOW.flo [--png VIS.png]`: dense
//! Farnebäck optical flow between two images, computed by the
//! `simrun-flow` crate. Colour PNGs are converted to grey with OpenCV's
//! 0.299 / 0.587 / 0.114 weights. `--repeat N` computes the same flow N times
//! in one process and prints the time of each, for timing from outside.

use std::path::PathBuf;

use anyhow::Result;
use simrun_flow::files::flow_files;
use simrun_flow::{FarnebackParams, flo, vis};

/// Arguments of the `flow` subcommand.
#[derive(clap::Args, Debug)]
pub struct FlowArgs {
    /// Previous frame (PNG, grey or colour).
    pub prev: PathBuf,
    /// Next frame (PNG, same size as PREV).
    pub next: PathBuf,
    /// Write the flow as a Middlebury .flo file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the colour-wheel visualisation as PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Write the flow magnitude ("simplified depth") as a grey PNG.
    #[arg(long)]
    pub magnitude_png: Option<PathBuf>,
    /// Flow length (pixels) shown at full saturation / full white in the
    /// PNGs; default: the field's largest magnitude.
    #[arg(long)]
    pub vis_max: Option<f32>,
    /// Initial flow estimate (.flo, same size as the images).
    #[arg(long)]
    pub init: Option<PathBuf>,
    #[command(flatten)]
    pub params: FarnebackParams,
    /// Compute the same flow N times (timing).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
}

/// Runs the `flow` subcommand.
pub fn run(args: FlowArgs) -> Result<()> {
    let r = flow_files(
        &args.prev,
        &args.next,
        args.init.as_deref(),
        args.params,
        args.repeat,
        &mut |i, ms| println!("repeat {i}: {ms:.3} ms"),
    )?;
    print!("{}", r.summary());
    if let Some(p) = &args.out {
        flo::write_flo(p, &r.flow)?;
    }
    if let Some(p) = &args.png {
        vis::write_flow_png(p, &r.flow, args.vis_max)?;
    }
    if let Some(p) = &args.magnitude_png {
        vis::write_magnitude_png(p, &r.flow, args.vis_max)?;
    }
    Ok(())
}
