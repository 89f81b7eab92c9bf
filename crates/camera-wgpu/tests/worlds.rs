//! The wgpu renderer on the project's worlds (`worlds/*.toml`, seed 1): depth against parry3d ray casts
//! through every pixel centre (the ground truth), sky/hit classification against the CPU renderer, and
//! RGB against the CPU renderer where the ground pattern allows (see `vs_cpu.rs`, `checker_ground`).
//!
//! Needs a wgpu adapter, like `vs_cpu.rs` (`SIMRUN_REQUIRE_WGPU=1` turns a missing one into a failure).

use glam::{Quat, Vec3};
use parry3d::query::{Ray, RayCast};
use simrun_camera::{CameraPose, CpuRenderer, FAR_PLANE, Frame, Intrinsics, Renderer, Scene};
use simrun_world::{Pattern, World, WorldConfig};
use std::path::Path;

mod common;

use common::{RGB_CLOSE, compare, renderer};

/// Fraction of pixels where the ray cast hits whose wgpu depth must be within 1e-4 (relative).
/// Measured on lavapipe: >= 99.99 % at every pose.
const MIN_TRUTH_DEPTH: f64 = 0.999;
/// Sky/hit classification agreement with the ray casts and with the CPU renderer.
const MIN_CLASS_AGREE: f64 = 0.998;
/// RGB against the CPU (worlds whose ground pattern does not depend on `z` only).
const MAX_RGB_MEAN: f64 = 1.0;
const MIN_RGB_CLOSE: f64 = 0.98;

fn load(name: &str) -> World {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../worlds/{name}.toml"));
    let cfg = WorldConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
    simrun_world::generate(&cfg, 1)
}

/// A few poses in free space (away from obstacle bounding boxes), looking across the world.
fn poses(world: &World) -> Vec<CameraPose> {
    let mut out = Vec::new();
    let alt = 0.5 * (world.min_altitude + world.max_altitude);
    for j in 0..200 {
        if out.len() == 4 {
            break;
        }
        let a = j as f32 * 0.77;
        let r = world.half_extent * (0.2 + 0.6 * ((j * 7) % 10) as f32 / 10.0);
        let p = Vec3::new(r * a.cos(), r * a.sin(), alt);
        if world.aabb_clearance(p) < 2.0 {
            continue;
        }
        out.push(CameraPose {
            position: p,
            rotation: Quat::from_rotation_z(a + 2.0)
                * Quat::from_rotation_y(0.05 + 0.1 * (out.len() % 2) as f32)
                * Quat::from_rotation_x(0.05 * out.len() as f32),
        });
    }
    assert!(out.len() >= 3, "{}: no free poses found", world.name);
    out
}

/// Ray-cast planar depth (`inf` for sky) through every pixel centre.
fn ray_cast(
    scene: &Scene,
    mesh: &parry3d::shape::TriMesh,
    k: &Intrinsics,
    pose: &CameraPose,
) -> Frame {
    let mut f = Frame::new(k.width, k.height);
    for row in 0..k.height {
        for col in 0..k.width {
            let dir = pose.rotation * k.ray(col as f32 + 0.5, row as f32 + 0.5);
            // Parameter t along `dir` (forward component 1) is the planar depth.
            let t_mesh = if scene.triangles.is_empty() {
                None
            } else {
                mesh.cast_local_ray(&Ray::new(pose.position, dir), FAR_PLANE, true)
            };
            let t_ground = (pose.position.z > 0.0 && dir.z < 0.0)
                .then(|| -pose.position.z / dir.z)
                .filter(|t| *t < FAR_PLANE);
            let t = match (t_mesh, t_ground) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            f.depth[row * k.width + col] = t.unwrap_or(f32::INFINITY);
        }
    }
    f
}

#[test]
fn project_worlds() {
    let Some(mut gpu) = renderer() else { return };
    let mut cpu = CpuRenderer::new();
    let k = Intrinsics::default_drone();
    let mut failures = Vec::new();
    for name in simrun_maps::MAPS {
        let world = load(name);
        let scene = Scene::from_world(&world);
        let mesh = parry3d::shape::TriMesh::new(scene.positions.clone(), scene.triangles.clone())
            .expect("scene mesh");
        // Checker and noise grounds depend on the ground point's z cell (see vs_cpu.rs).
        let rgb_comparable = matches!(
            world.ground.pattern,
            Pattern::Plain | Pattern::Stripes { .. }
        );
        for (j, pose) in poses(&world).iter().enumerate() {
            let (mut g, mut c) = (Frame::default(), Frame::default());
            gpu.render(&scene, &k, pose, true, &mut g).unwrap();
            cpu.render(&scene, &k, pose, true, &mut c).unwrap();
            let truth = ray_cast(&scene, &mesh, &k, pose);
            let vs_truth = compare(&truth, &g);
            let cpu_vs_truth = compare(&truth, &c);
            let vs_cpu = compare(&c, &g);
            eprintln!(
                "{name:12} pose {j} ({} triangles): vs ray casts: class {:.3} %, depth {:.3} % \
                 (cpu: {:.3} %); vs cpu: class {:.3} %, rgb mean {:.3}, within {RGB_CLOSE} {:.3} %{}",
                scene.triangle_count(),
                100.0 * vs_truth.class_agree,
                100.0 * vs_truth.depth_agree,
                100.0 * cpu_vs_truth.depth_agree,
                100.0 * vs_cpu.class_agree,
                vs_cpu.rgb_mean,
                100.0 * vs_cpu.rgb_close,
                if rgb_comparable {
                    ""
                } else {
                    " (not checked: z-dependent ground pattern)"
                }
            );
            if vs_truth.class_agree < MIN_CLASS_AGREE
                || vs_truth.depth_agree < MIN_TRUTH_DEPTH
                || vs_cpu.class_agree < MIN_CLASS_AGREE
                || (rgb_comparable
                    && (vs_cpu.rgb_mean > MAX_RGB_MEAN || vs_cpu.rgb_close < MIN_RGB_CLOSE))
            {
                failures.push(format!("{name} pose {j}"));
            }
        }
    }
    assert!(failures.is_empty(), "outside tolerance: {failures:?}");
}
