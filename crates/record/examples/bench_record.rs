//! Cost of `FlightRecorder::tick` at 256x256 with RGB + depth + estimate, to compare with a ~3 ms
//! control tick. Writes the recordings under the directory given as the first argument (default: the
//! system temp dir) and prints ms per tick for each mode, the file sizes, and the cost of PNG-encoding
//! one frame for comparison.
//!
//! `cargo run --release -p simrun-record --example bench_record -- [DIR] [TICKS]`

#[path = "../tests/synthetic/mod.rs"]
mod synthetic;

use simrun_record::{Compression, FlightRecorder, RecordOptions, inspect};
use std::time::Instant;

const W: usize = 256;
const H: usize = 256;
/// Distinct frames cycled through (more than a zstd window apart, so compression is not flattered).
const NF: usize = 32;

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .map(std::path::PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    let ticks: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(300);
    std::fs::create_dir_all(&dir).expect("output directory");
    // Realistic images: 8 frames of the city map rendered by the CPU renderer along a street-level
    // line (falls back to synthetic gradients when the world files are not found).
    let city = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds/city.toml");
    let (world, frames, render_ms) = match simrun_world::WorldConfig::load(&city) {
        Ok(cfg) => {
            let world = simrun_world::generate(&cfg, 1);
            let scene = simrun_camera::Scene::from_world(&world);
            let k = simrun_camera::Intrinsics::from_hfov(W, H, 90.0);
            let mut r = simrun_camera::CpuRenderer::new();
            let t0 = Instant::now();
            let frames: Vec<_> = (0..NF)
                .map(|i| {
                    let mut f = simrun_camera::Frame::default();
                    let pose = simrun_camera::CameraPose::level(
                        glam::Vec3::new(-60.0 + 3.0 * i as f32, 3.0 + 0.25 * i as f32, 6.0),
                        0.1 * i as f32,
                    );
                    simrun_camera::Renderer::render(&mut r, &scene, &k, &pose, true, &mut f)
                        .expect("render");
                    f
                })
                .collect();
            let ms = t0.elapsed().as_secs_f64() * 1e3 / NF as f64;
            (world, frames, Some(ms))
        }
        Err(e) => {
            eprintln!("{e}; using synthetic frames");
            let frames = (0..NF).map(|i| synthetic::frame(W, H, i, true)).collect();
            (synthetic::world(), frames, None)
        }
    };
    if let Some(ms) = render_ms {
        println!("city frames: CPU render {ms:.2} ms per 256x256 RGB + depth frame (for scale)");
    }
    let estimates: Vec<_> = frames.iter().map(synthetic::estimate).collect();
    let flows: Vec<_> = (0..NF).map(|i| synthetic::flow(W, H, i)).collect();
    let modes: [(&str, RecordOptions, bool); 6] = [
        (
            "zstd-1 background (default)",
            RecordOptions::default(),
            false,
        ),
        ("zstd-1 background + flow", RecordOptions::default(), true),
        (
            "zstd-1 on the calling thread",
            RecordOptions {
                background: false,
                ..Default::default()
            },
            false,
        ),
        (
            "lz4 on the calling thread",
            RecordOptions {
                background: false,
                compression: Compression::Lz4,
                ..Default::default()
            },
            false,
        ),
        (
            "uncompressed on the calling thread",
            RecordOptions {
                background: false,
                compression: Compression::None,
                ..Default::default()
            },
            false,
        ),
        (
            "zstd-1 + raw 32FC1, calling thread",
            RecordOptions {
                background: false,
                raw_depth: true,
                ..Default::default()
            },
            false,
        ),
    ];
    // Warm up (allocator, page cache, zstd tables) with a short unmeasured recording.
    {
        let path = dir.join("bench_warmup.mcap");
        let mut rec = FlightRecorder::create(
            &path,
            &world,
            synthetic::START,
            synthetic::GOAL,
            serde_json::Value::Null,
        )
        .expect("create");
        for i in 0..30 {
            let s = synthetic::state(i);
            let (d, sec) = synthetic::decision(W, H, i);
            rec.tick(
                &s,
                &synthetic::pose(&s),
                &frames[i % NF],
                &estimates[i % NF],
                &d,
                sec,
                None,
            )
            .expect("tick");
        }
        rec.finish(&synthetic::outcome(30)).expect("finish");
    }
    println!("{ticks} ticks of {W}x{H} RGB + depth + estimate (2 cores shared with other work)");
    println!(
        "{:<38} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9}",
        "mode", "min ms", "p50 ms", "p95 ms", "finish ms", "MB", "KB/tick"
    );
    for (k, (name, options, with_flow)) in modes.into_iter().enumerate() {
        let path = dir.join(format!("bench_{k}.mcap"));
        let mut rec = FlightRecorder::create_with(
            &path,
            &world,
            synthetic::START,
            synthetic::GOAL,
            serde_json::json!({"bench": name}),
            options,
        )
        .expect("create");
        let mut times = Vec::with_capacity(ticks);
        let wall = Instant::now();
        for i in 0..ticks {
            let s = synthetic::state(i);
            let f = &frames[i % NF];
            let (d, sec) = synthetic::decision(W, H, i);
            let flow = with_flow.then(|| simrun_record::FlowImage {
                width: W,
                height: H,
                rgb: flows[i % NF].as_slice(),
            });
            let t0 = Instant::now();
            rec.tick(
                &s,
                &synthetic::pose(&s),
                f,
                &estimates[i % NF],
                &d,
                sec,
                flow,
            )
            .expect("tick");
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            // Leave the writer thread time a real tick would leave it (render + method + physics).
            if !matches!(k, 2..=5) {
                let until = t0 + std::time::Duration::from_millis(3);
                while Instant::now() < until {
                    std::hint::spin_loop();
                }
            }
        }
        let t0 = Instant::now();
        rec.finish(&synthetic::outcome(ticks)).expect("finish");
        let finish_ms = t0.elapsed().as_secs_f64() * 1e3;
        let _ = wall;
        times.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let p = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
        let bytes = std::fs::metadata(&path).unwrap().len() as f64;
        let summary = inspect(&path).expect("inspect");
        assert_eq!(
            summary
                .topics
                .iter()
                .find(|t| t.topic == "/camera/rgb")
                .unwrap()
                .messages as usize,
            ticks
        );
        println!(
            "{:<38} {:>9.3} {:>9.3} {:>9.3} {:>10.1} {:>10.1} {:>9.1}",
            name,
            times[0],
            p(0.5),
            p(0.95),
            finish_ms,
            bytes / 1e6,
            bytes / 1e3 / ticks as f64
        );
    }
    // For comparison: PNG (fast) encoding of one RGB frame and one colour-mapped depth frame.
    let mut colour = Vec::new();
    simrun_record::depth_to_rgb(&frames[0].depth, &mut colour);
    let reps = 50;
    let t0 = Instant::now();
    let mut size = 0;
    for _ in 0..reps {
        for img in [&frames[0].rgb, &colour] {
            let mut out = Vec::new();
            let mut enc = png::Encoder::new(&mut out, W as u32, H as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_compression(png::Compression::Fast);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(img).unwrap();
            w.finish().unwrap();
            size += out.len();
        }
    }
    println!(
        "PNG (fast) encode, RGB + colour-mapped depth: {:.3} ms per tick, {:.1} KB per tick",
        t0.elapsed().as_secs_f64() * 1e3 / reps as f64,
        size as f64 / reps as f64 / 1e3
    );
    let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
    let t0 = Instant::now();
    for i in 0..reps {
        a.clear();
        a.extend_from_slice(&frames[i % NF].rgb);
        b.clear();
        b.extend_from_slice(&frames[i % NF].depth);
        c.clear();
        c.extend_from_slice(&estimates[i % NF]);
    }
    println!(
        "copying one tick's inputs (what a background tick must do): {:.3} ms",
        t0.elapsed().as_secs_f64() * 1e3 / reps as f64
    );
    let t0 = Instant::now();
    for _ in 0..reps {
        simrun_record::depth_to_rgb(&frames[0].depth, &mut colour);
    }
    println!(
        "depth colour map: {:.3} ms per image",
        t0.elapsed().as_secs_f64() * 1e3 / reps as f64
    );
    // Pictures of the same frames and world, to look at.
    let sheet: Vec<_> = (0..4)
        .map(|i| {
            let f = &frames[i * NF / 4];
            let (d, sec) = synthetic::decision(W, H, i);
            simrun_record::SheetTick::capture(
                i as f64,
                f,
                &estimates[i * NF / 4],
                Some(&flows[i]),
                sec,
                format!("r{} c{}", d.row, d.col),
            )
        })
        .collect();
    let t0 = Instant::now();
    simrun_record::contact_sheet(&dir.join("sheet.png"), &sheet).expect("contact sheet");
    let sheet_ms = t0.elapsed().as_secs_f64() * 1e3;
    let path: Vec<[f32; 2]> = (0..NF)
        .map(|i| [-60.0 + 3.0 * i as f32, 3.0 + 0.25 * i as f32])
        .collect();
    let flight = simrun_record::MapPath {
        start: path[0],
        goal: [40.0, 20.0],
        collision: Some(path[NF - 1]),
        points: path,
    };
    let t0 = Instant::now();
    simrun_record::top_down_map(&dir.join("map.png"), &world, &[flight]).expect("map");
    println!(
        "contact sheet (4 rows) {sheet_ms:.1} ms, top-down map ({} obstacles) {:.1} ms, in {}",
        world.obstacles.len(),
        t0.elapsed().as_secs_f64() * 1e3,
        dir.display()
    );
}
