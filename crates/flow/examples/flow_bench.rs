//! Times `Farneback::calc` on one pair of PNGs, on one thread, with the
//! default parameters (or `--gaussian`); `tools/bench.py` runs it next to
//! OpenCV and prints the ratio.
//!
//! ```text
//! cargo run --release -p simrun-flow --example flow_bench -- PREV.png NEXT.png [--repeat N] [--gaussian]
//! ```

use std::time::Instant;

use simrun_flow::{Farneback, FarnebackParams, FlowField, vis};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut paths = Vec::new();
    let mut repeat = 50usize;
    let mut params = FarnebackParams::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeat" => repeat = args.next().ok_or("--repeat needs a value")?.parse()?,
            "--gaussian" => params.gaussian = true,
            _ => paths.push(a),
        }
    }
    let [prev, next] = paths.as_slice() else {
        return Err("usage: flow_bench PREV.png NEXT.png [--repeat N] [--gaussian]".into());
    };
    let prev = vis::read_png_gray(prev)?;
    let next = vis::read_png_gray(next)?;
    let mut fb = Farneback::new(params)?;
    let mut flow = FlowField::default();
    let mut times = Vec::with_capacity(repeat);
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        fb.calc(&prev, &next, &mut flow)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "flow {}x{} repeats={} mean_ms={:.3} median_ms={:.3} min_ms={:.3}",
        prev.width,
        prev.height,
        times.len(),
        times.iter().sum::<f64>() / times.len() as f64,
        times[times.len() / 2],
        times[0]
    );
    Ok(())
}
