//! Inference speed of each network at batch 1 (and batched), on one thread and on all threads.
//!
//! `cargo bench -p simrun-nets --bench inference` runs the default set: every network at 256x256 and
//! at 128x128 with ngf 16, batch 1, on 1 and 2 threads. `SIMRUN_BENCH_SIZES=256`, `SIMRUN_BENCH_NGF=16`,
//! `SIMRUN_BENCH_BATCH=1,4`, `SIMRUN_BENCH_THREADS=1,2`, `SIMRUN_BENCH_REPEAT=20` and
//! `SIMRUN_BENCH_KINDS=ours,pix2pix` change it. Weights are random: speed does not depend on them.

use std::time::Instant;

use simrun_nets::burn::prelude::*;
use simrun_nets::fast::{FastNet, Workspace};
use simrun_nets::input::{Encoder, stack};
use simrun_nets::{Generator, ModelKind, NetConfig, cpu};

fn list(var: &str, default: &str) -> Vec<String> {
    std::env::var(var)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

fn nums(var: &str, default: &str) -> Vec<usize> {
    list(var, default)
        .iter()
        .map(|s| {
            s.parse()
                .unwrap_or_else(|_| panic!("{var}: `{s}` is not a number"))
        })
        .collect()
}

fn main() {
    let sizes = nums("SIMRUN_BENCH_SIZES", "256,128");
    let ngfs = nums("SIMRUN_BENCH_NGF", "16");
    let batches = nums("SIMRUN_BENCH_BATCH", "1");
    let threads = nums("SIMRUN_BENCH_THREADS", "1,2");
    let repeat = nums("SIMRUN_BENCH_REPEAT", "20")[0].max(1);
    let kinds: Vec<ModelKind> = list("SIMRUN_BENCH_KINDS", "pix2pix,pix2pix-flow,cyclegan,ours")
        .iter()
        .map(|k| ModelKind::from_name(k).unwrap_or_else(|| panic!("unknown network `{k}`")))
        .collect();
    println!(
        "{:<14}{:>6}{:>5}{:>7}{:>9}{:>12}{:>12}{:>12}{:>11}",
        "network", "size", "ngf", "batch", "threads", "ms/frame", "min ms", "flow ms", "params"
    );
    println!(
        "(burn: the burn module; then `fast`: simrun_nets::fast, batch 1, on the calling thread)"
    );
    let device = cpu();
    // Random weights (std 0.02) shrink activations layer by layer into subnormal floats, which are
    // slow on x86: `SIMRUN_BENCH_WEIGHTS=results/models` times the trained networks instead (their
    // own size and width), which is what the closed loop runs.
    let mut cases: Vec<(NetConfig, Generator)> = Vec::new();
    if let Ok(dir) = std::env::var("SIMRUN_BENCH_WEIGHTS") {
        for &kind in &kinds {
            let path = std::path::Path::new(&dir).join(format!("{}.bin", kind.name()));
            let (cfg, net, _) = simrun_nets::model::load_generator(&path, &device)
                .unwrap_or_else(|e| panic!("{e}"));
            cases.push((cfg, net.valid()));
        }
    } else {
        for &size in &sizes {
            for &ngf in &ngfs {
                for &kind in &kinds {
                    let cfg = NetConfig::new(kind, size, ngf);
                    device.seed(1);
                    cases.push((cfg.clone(), Generator::new(&cfg, &device).valid()));
                }
            }
        }
    }
    {
        {
            for (cfg, net) in &cases {
                let (cfg, kind, size, ngf) = (cfg.clone(), cfg.kind, cfg.size, cfg.ngf);
                let params = net.num_params();
                for &batch in &batches {
                    for &t in &threads {
                        let pool = rayon::ThreadPoolBuilder::new()
                            .num_threads(t)
                            .build()
                            .unwrap();
                        let (mean, min, flow_ms) = pool.install(|| {
                            // The encoder (resize + Farnebäck flow where the network uses it) is
                            // part of a frame's cost in the closed loop.
                            let mut enc = Encoder::new(&cfg);
                            let prev = vec![90u8; size * size * 3];
                            let cur: Vec<u8> =
                                (0..size * size * 3).map(|i| (i * 7 % 251) as u8).collect();
                            let t0 = Instant::now();
                            let input = enc.encode(Some(&prev), &cur).unwrap();
                            let flow_ms = t0.elapsed().as_secs_f64() * 1e3;
                            let images: Vec<&[f32]> =
                                (0..batch).map(|_| input.image.as_slice()).collect();
                            let flows: Vec<&[f32]> =
                                (0..batch).map(|_| input.flow.as_slice()).collect();
                            let run = || {
                                let x = stack(&images, 3, size, &device);
                                let f = (!input.flow.is_empty())
                                    .then(|| stack(&flows, 2, size, &device));
                                let out = net.forward(x, f).into_data();
                                std::hint::black_box(out);
                            };
                            run();
                            run();
                            let mut times = Vec::with_capacity(repeat);
                            for _ in 0..repeat {
                                let t0 = Instant::now();
                                run();
                                times.push(t0.elapsed().as_secs_f64() * 1e3 / batch as f64);
                            }
                            let mean = times.iter().sum::<f64>() / times.len() as f64;
                            let min = times.iter().cloned().fold(f64::INFINITY, f64::min);
                            (mean, min, flow_ms)
                        });
                        println!(
                            "{:<14}{:>6}{:>5}{:>7}{:>9}{:>12.2}{:>12.2}{:>12.2}{:>11}",
                            format!("{} burn", kind.name()),
                            size,
                            ngf,
                            batch,
                            t,
                            mean,
                            min,
                            flow_ms,
                            params
                        );
                    }
                }
                // The fast path: batch 1 on the calling thread (threads do not matter to it).
                let fast = FastNet::new(net);
                let mut enc = Encoder::new(&cfg);
                let prev = vec![90u8; size * size * 3];
                let cur: Vec<u8> = (0..size * size * 3).map(|i| (i * 7 % 251) as u8).collect();
                let t0 = Instant::now();
                let input = enc.encode(Some(&prev), &cur).unwrap();
                let flow_ms = t0.elapsed().as_secs_f64() * 1e3;
                let mut ws = Workspace::default();
                let mut out = Vec::new();
                for _ in 0..2 {
                    fast.forward(&mut ws, size, &input.image, &input.flow, &mut out);
                }
                let mut times = Vec::with_capacity(repeat);
                for _ in 0..repeat {
                    let t0 = Instant::now();
                    fast.forward(&mut ws, size, &input.image, &input.flow, &mut out);
                    std::hint::black_box(&out);
                    times.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                let mean = times.iter().sum::<f64>() / times.len() as f64;
                let min = times.iter().cloned().fold(f64::INFINITY, f64::min);
                println!(
                    "{:<14}{:>6}{:>5}{:>7}{:>9}{:>12.2}{:>12.2}{:>12.2}{:>11}",
                    format!("{} fast", kind.name()),
                    size,
                    ngf,
                    1,
                    1,
                    mean,
                    min,
                    flow_ms,
                    params
                );
            }
        }
    }
}
