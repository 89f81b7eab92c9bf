//! Speed of the CPU rasteriser on the embedded worlds, depth only and depth plus colour.
//!
//! `cargo bench -p simrun-camera --bench render` renders `SIMRUN_BENCH_FRAMES` (default 200) frames
//! of each world from drone-like poses (1.5 to 6 m up, level or tilted up to 20 degrees, random
//! heading) at 256x256, 90 degrees, on one thread, and prints the mean time per frame for each
//! raster path, from the fastest of `SIMRUN_BENCH_PASSES` (default 5) passes over the poses.
//! `SIMRUN_BENCH_MAPS=city` picks worlds, `SIMRUN_BENCH_PATHS=fast` the paths, and
//! `SIMRUN_BENCH_RGB=0` times depth only (for profiling).

use std::time::Instant;

use simrun_camera::{CpuRenderer, Frame, Intrinsics, RasterPath, Renderer};

#[path = "../tests/support/poses.rs"]
mod poses;

fn main() {
    let frames: usize = std::env::var("SIMRUN_BENCH_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    let passes: usize = std::env::var("SIMRUN_BENCH_PASSES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let maps = std::env::var("SIMRUN_BENCH_MAPS")
        .unwrap_or_else(|_| "blocks,city,coastline,neighborhood".into());
    let paths: Vec<RasterPath> = std::env::var("SIMRUN_BENCH_PATHS")
        .unwrap_or_else(|_| "scalar,fast".into())
        .split(',')
        .map(|p| match p {
            "scalar" => RasterPath::Scalar,
            "fast" => RasterPath::Fast,
            _ => panic!("SIMRUN_BENCH_PATHS: unknown path `{p}` (scalar, fast)"),
        })
        .collect();
    let rgb = std::env::var("SIMRUN_BENCH_RGB").map_or(true, |v| v != "0");
    let k = Intrinsics::default_drone();
    println!(
        "{:<14}{:>12}{:>9}{:>12}{:>12}",
        "world", "triangles", "path", "depth ms", "+rgb ms"
    );
    for map in maps.split(',') {
        let (half, scene) = poses::scene(map);
        let ps = poses::poses(half, frames, 0x9e37_79b9_7f4a_7c15, (1.5, 4.5), 0.7);
        for path in paths.iter().copied() {
            let mut r = CpuRenderer::new();
            r.path = path;
            let mut out = Frame::default();
            let mut ms = [0.0; 2];
            for (j, want_rgb) in [false, true]
                .into_iter()
                .enumerate()
                .take(if rgb { 2 } else { 1 })
            {
                // The best of several passes over the poses: this machine's timings are noisy.
                let mut best = f64::INFINITY;
                for _ in 0..passes {
                    let t = Instant::now();
                    for p in &ps {
                        r.render(&scene, &k, p, want_rgb, &mut out).unwrap();
                    }
                    best = best.min(t.elapsed().as_secs_f64());
                }
                ms[j] = best * 1e3 / frames as f64;
            }
            let rgb_ms = if rgb {
                format!("{:.3}", ms[1])
            } else {
                "-".into()
            };
            println!(
                "{:<14}{:>12}{:>9}{:>12.3}{:>12}",
                map,
                scene.triangle_count(),
                path.name(),
                ms[0],
                rgb_ms
            );
        }
    }
}
