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

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .map(std::path::PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    let ticks: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(300);
    std::fs::create_dir_all(&dir).expect("output directory");
    let world = synthetic::world();
    // Pre-build the inputs so only the recorder is timed.
    let frames: Vec<_> = (0..8).map(|i| synthetic::frame(W, H, i, true)).collect();
    let estimates: Vec<_> = frames.iter().map(synthetic::estimate).collect();
    let flows: Vec<_> = (0..8).map(|i| synthetic::flow(W, H, i)).collect();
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
    println!("{ticks} ticks of {W}x{H} RGB + depth + estimate (2 cores shared with other work)");
    println!(
        "{:<38} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9}",
        "mode", "mean ms", "p50 ms", "p95 ms", "finish ms", "MB", "KB/tick"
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
            let f = &frames[i % 8];
            let (d, sec) = synthetic::decision(W, H, i);
            let flow = with_flow.then(|| flows[i % 8].as_slice());
            let t0 = Instant::now();
            rec.tick(
                &s,
                &synthetic::pose(&s),
                f,
                &estimates[i % 8],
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
        let mean = times.iter().sum::<f64>() / times.len() as f64;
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
            mean,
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
    let t0 = Instant::now();
    for _ in 0..reps {
        simrun_record::depth_to_rgb(&frames[0].depth, &mut colour);
    }
    println!(
        "depth colour map: {:.3} ms per image",
        t0.elapsed().as_secs_f64() * 1e3 / reps as f64
    );
}
