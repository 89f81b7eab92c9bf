//! Drone-like camera poses and the embedded worlds' scenes, shared by the raster tests and the
//! render bench (`#[path]`-included by both).

use std::path::Path;

use glam::{Quat, Vec3};
use simrun_camera::{CameraPose, Scene};

/// `n` poses over the middle 80 % of a world of half extent `half`: height `lo + u * span` m,
/// random heading, pitch and roll each uniform in `[-tilt / 2, tilt / 2]` rad. Deterministic in
/// `seed` (xorshift).
pub fn poses(
    half: f32,
    n: usize,
    mut s: u64,
    (lo, span): (f32, f32),
    tilt: f32,
) -> Vec<CameraPose> {
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n)
        .map(|_| {
            let p = Vec3::new(
                (next() * 2.0 - 1.0) * half * 0.8,
                (next() * 2.0 - 1.0) * half * 0.8,
                lo + next() * span,
            );
            let yaw = next() * std::f32::consts::TAU;
            let pitch = (next() - 0.5) * tilt;
            let roll = (next() - 0.5) * tilt;
            CameraPose {
                position: p,
                rotation: Quat::from_rotation_z(yaw)
                    * Quat::from_rotation_y(pitch)
                    * Quat::from_rotation_x(roll),
            }
        })
        .collect()
}

/// The embedded world `map` (`worlds/<map>.toml`, seed 1): its half extent and its scene.
pub fn scene(map: &str) -> (f32, Scene) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let cfg = simrun_world::WorldConfig::load(&dir.join(format!("{map}.toml")))
        .unwrap_or_else(|e| panic!("{e}"));
    let world = simrun_world::generate(&cfg, 1);
    (world.half_extent, Scene::from_world(&world))
}
