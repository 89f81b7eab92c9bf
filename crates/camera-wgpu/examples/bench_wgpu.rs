//! Milliseconds per frame, CPU renderer vs wgpu renderer, on ~500 boxes at 256x256.
//!
//! `cargo run --release -p simrun-camera-wgpu --example bench_wgpu [-- FRAMES [BOXES]]`
//!
//! Uses the best wgpu adapter, a software one (lavapipe) if nothing else.

use glam::{Quat, Vec3};
use simrun_camera::{CameraPose, CpuRenderer, Frame, Intrinsics, Renderer, Scene};
use simrun_camera_wgpu::{WgpuOptions, WgpuRenderer};
use simrun_world::{Atmosphere, Kind, Material, Obstacle, Pattern, Shape, World};
use std::time::Instant;

/// Deterministic 0..1 sequence (xorshift), so every run sees the same scene.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.next()
    }
}

fn boxes_world(n: usize) -> World {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let obstacles = (0..n)
        .map(|_| {
            let h = Vec3::new(
                rng.range(0.5, 3.0),
                rng.range(0.5, 3.0),
                rng.range(1.0, 12.0),
            );
            let material = if rng.next() < 0.5 {
                Material::noise([150, 140, 130], 1.0, 0.2)
            } else {
                Material {
                    color: [170, 165, 160],
                    pattern: Pattern::Windows {
                        spacing: 2.0,
                        floor: 3.0,
                    },
                }
            };
            Obstacle {
                shape: Shape::Cuboid { half_extents: h },
                position: Vec3::new(rng.range(-100.0, 100.0), rng.range(-100.0, 100.0), h.z),
                rotation: Quat::from_rotation_z(rng.range(0.0, 3.1)),
                kind: Kind::Block,
                material,
            }
        })
        .collect();
    World {
        name: "bench-boxes".into(),
        seed: 1,
        half_extent: 100.0,
        min_altitude: 2.0,
        max_altitude: 10.0,
        ground: Material::noise([110, 120, 90], 2.0, 0.15),
        atmosphere: Atmosphere::default(),
        obstacles,
    }
}

fn time(
    r: &mut dyn Renderer,
    scene: &Scene,
    k: &Intrinsics,
    poses: &[CameraPose],
    want_rgb: bool,
) -> f64 {
    let mut f = Frame::default();
    // Warm-up: scene upload, allocation.
    r.render(scene, k, &poses[0], want_rgb, &mut f).unwrap();
    let t = Instant::now();
    for p in poses {
        r.render(scene, k, p, want_rgb, &mut f).unwrap();
    }
    t.elapsed().as_secs_f64() * 1e3 / poses.len() as f64
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let frames: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let boxes: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(500);
    let scene = Scene::from_world(&boxes_world(boxes));
    let k = Intrinsics::default_drone();
    let poses: Vec<CameraPose> = (0..frames)
        .map(|i| {
            let a = i as f32 / frames as f32 * std::f32::consts::TAU;
            CameraPose {
                position: Vec3::new(80.0 * a.cos(), 80.0 * a.sin(), 4.0 + 2.0 * (3.0 * a).sin()),
                rotation: Quat::from_rotation_z(a + std::f32::consts::FRAC_PI_2)
                    * Quat::from_rotation_y(0.1 * (5.0 * a).sin())
                    * Quat::from_rotation_x(0.1 * (7.0 * a).cos()),
            }
        })
        .collect();
    println!(
        "scene: {} boxes, {} triangles; {}x{}, {} frames",
        boxes,
        scene.triangle_count(),
        k.width,
        k.height,
        frames
    );

    let mut cpu = CpuRenderer::new();
    let cpu_rgb = time(&mut cpu, &scene, &k, &poses, true);
    let cpu_depth = time(&mut cpu, &scene, &k, &poses, false);
    println!(
        "cpu                : {cpu_rgb:7.3} ms/frame (rgb+depth), {cpu_depth:7.3} ms/frame (depth)"
    );

    let t = Instant::now();
    let mut gpu = match WgpuRenderer::new(WgpuOptions::allow_software()) {
        Ok(g) => g,
        Err(e) => {
            println!("wgpu               : no adapter ({e})");
            return;
        }
    };
    let setup = t.elapsed().as_secs_f64() * 1e3;
    let gpu_rgb = time(&mut gpu, &scene, &k, &poses, true);
    let gpu_depth = time(&mut gpu, &scene, &k, &poses, false);
    println!(
        "wgpu               : {gpu_rgb:7.3} ms/frame (rgb+depth), {gpu_depth:7.3} ms/frame (depth); \
         setup {setup:.0} ms; adapter {}",
        gpu.adapter_info()
    );
}
