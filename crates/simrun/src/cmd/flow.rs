//! `simrun flow PREV.png NEXT.png --out FLOW.flo [--png VIS.png]`: dense
//! Farnebäck optical flow between two images, computed by the
//! `simrun-flow` crate. Colour PNGs are converted to grey with OpenCV's
//! 0.299 / 0.587 / 0.114 weights. `--repeat N` computes the same flow N times
//! in one process and prints the time of each, for timing from outside.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, ensure};
use simrun_flow::{Farneback, FarnebackParams, FlowField, flo, vis};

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
    /// Scale between pyramid levels, in (0, 1).
    #[arg(long, default_value_t = 0.5)]
    pub pyr_scale: f64,
    /// Pyramid levels above the full-resolution one.
    #[arg(long, default_value_t = 3)]
    pub levels: usize,
    /// Averaging window size in pixels.
    #[arg(long, default_value_t = 15)]
    pub winsize: usize,
    /// Iterations per pyramid level.
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Polynomial expansion neighbourhood (5 or 7).
    #[arg(long, default_value_t = 5)]
    pub poly_n: usize,
    /// Polynomial expansion Gaussian sigma.
    #[arg(long, default_value_t = 1.2)]
    pub poly_sigma: f64,
    /// Gaussian instead of box averaging window (OpenCV's
    /// OPTFLOW_FARNEBACK_GAUSSIAN).
    #[arg(long)]
    pub gaussian: bool,
    /// Compute the same flow N times (timing).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
}

/// Runs the `flow` subcommand.
pub fn run(args: FlowArgs) -> Result<()> {
    ensure!(args.repeat >= 1, "--repeat must be at least 1");
    let prev = vis::read_png_gray(&args.prev)
        .with_context(|| format!("reading {}", args.prev.display()))?;
    let next = vis::read_png_gray(&args.next)
        .with_context(|| format!("reading {}", args.next.display()))?;
    ensure!(
        (prev.width, prev.height) == (next.width, next.height),
        "PREV is {}x{} but NEXT is {}x{}: the frames must have the same size",
        prev.width,
        prev.height,
        next.width,
        next.height
    );
    let init = match &args.init {
        Some(p) => {
            let f = flo::read_flo(p).with_context(|| format!("reading {}", p.display()))?;
            ensure!(
                (f.width, f.height) == (prev.width, prev.height),
                "initial flow is {}x{} but the frames are {}x{}",
                f.width,
                f.height,
                prev.width,
                prev.height
            );
            Some(f)
        }
        None => None,
    };
    let params = FarnebackParams {
        pyr_scale: args.pyr_scale,
        levels: args.levels,
        winsize: args.winsize,
        iterations: args.iterations,
        poly_n: args.poly_n,
        poly_sigma: args.poly_sigma,
        gaussian: args.gaussian,
        use_initial_flow: init.is_some(),
    };
    let mut fb = Farneback::new(params)?;
    let mut flow = FlowField::new(prev.width, prev.height);
    let mut times = Vec::with_capacity(args.repeat);
    for i in 0..args.repeat {
        if let Some(f) = &init {
            flow.data.copy_from_slice(&f.data);
        }
        let t0 = Instant::now();
        fb.calc(&prev, &next, &mut flow)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        times.push(ms);
        println!("repeat {i}: {ms:.3} ms");
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "flow {}x{} repeats={} mean_ms={:.3} median_ms={:.3} min_ms={:.3}",
        prev.width,
        prev.height,
        times.len(),
        times.iter().sum::<f64>() / times.len() as f64,
        sorted[sorted.len() / 2],
        sorted[0]
    );
    let mags = flow.magnitude();
    let mean_mag = mags.iter().map(|&m| f64::from(m)).sum::<f64>() / mags.len() as f64;
    println!(
        "mean |flow| {mean_mag:.4} px, max |flow| {:.4} px",
        flow.max_magnitude()
    );
    if let Some(p) = &args.out {
        flo::write_flo(p, &flow).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &args.png {
        vis::write_flow_png(p, &flow, args.vis_max)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &args.magnitude_png {
        vis::write_magnitude_png(p, &flow, args.vis_max)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
