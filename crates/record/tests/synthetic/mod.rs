//! Synthetic worlds, frames and drone states for the tests and examples (no renderer, no physics).
#![allow(dead_code)]

use glam::{Quat, Vec3};
use simrun_camera::{CameraPose, Frame};
use simrun_physics::DroneState;
use simrun_planner::{Decision, PlannerConfig, SectionRect};
use simrun_world::{Atmosphere, Kind, Material, Obstacle, Shape, TriMesh, World};
use std::sync::Arc;

/// A 60 m world with one obstacle of every shape, a road slab and a water slab.
pub fn world() -> World {
    let o = |shape, position: Vec3, kind, color| Obstacle {
        shape,
        position,
        rotation: Quat::IDENTITY,
        kind,
        material: Material::plain(color),
    };
    let mesh = TriMesh {
        vertices: vec![
            [-1.0, -1.0, 0.0],
            [1.0, -1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 2.0],
        ],
        triangles: vec![[0, 1, 2], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
    };
    let mut rotated = o(
        Shape::Cuboid {
            half_extents: Vec3::new(4.0, 1.0, 6.0),
        },
        Vec3::new(-15.0, 12.0, 6.0),
        Kind::Building,
        [150, 110, 90],
    );
    rotated.rotation = Quat::from_rotation_z(0.5);
    World {
        name: "synthetic".into(),
        seed: 7,
        half_extent: 30.0,
        max_altitude: 20.0,
        min_altitude: 2.0,
        ground: Material::plain([120, 140, 90]),
        atmosphere: Atmosphere::default(),
        obstacles: vec![
            o(
                Shape::Cuboid {
                    half_extents: Vec3::new(30.0, 3.0, 0.05),
                },
                Vec3::new(0.0, -5.0, 0.05),
                Kind::Road,
                [90, 90, 90],
            ),
            o(
                Shape::Cuboid {
                    half_extents: Vec3::new(6.0, 6.0, 0.02),
                },
                Vec3::new(18.0, 18.0, 0.02),
                Kind::Water,
                [60, 110, 200],
            ),
            rotated,
            o(
                Shape::Cylinder {
                    radius: 0.3,
                    half_height: 4.0,
                },
                Vec3::new(5.0, 3.0, 4.0),
                Kind::Pole,
                [60, 60, 60],
            ),
            o(
                Shape::Cone {
                    radius: 2.0,
                    half_height: 3.0,
                },
                Vec3::new(10.0, -14.0, 5.0),
                Kind::Tree,
                [40, 140, 50],
            ),
            o(
                Shape::Sphere { radius: 1.5 },
                Vec3::new(-8.0, -12.0, 1.5),
                Kind::Rock,
                [130, 120, 110],
            ),
            o(
                Shape::Mesh(Arc::new(mesh)),
                Vec3::new(15.0, 5.0, 0.0),
                Kind::Mesh,
                [150, 100, 170],
            ),
        ],
    }
}

pub const START: Vec3 = Vec3::new(-25.0, 0.0, 5.0);
pub const GOAL: Vec3 = Vec3::new(25.0, 2.0, 5.0);

/// The drone `i` ticks (0.1 s each) into a straight flight from START towards GOAL.
pub fn state(i: usize) -> DroneState {
    let t = i as f64 * 0.1;
    let dir = (GOAL - START).normalize();
    DroneState {
        time: t,
        position: START + dir * (t as f32 * 3.0),
        velocity: dir * 3.0,
        rotation: Quat::from_rotation_z(dir.y.atan2(dir.x)),
        body_rates: Vec3::new(0.0, 0.0, 0.01),
        rotor_thrust: [2.0, 2.1, 2.0, 2.1],
    }
}

/// The camera 0.15 m ahead of the drone, body axes.
pub fn pose(s: &DroneState) -> CameraPose {
    CameraPose {
        position: s.position + s.rotation * Vec3::new(0.15, 0.0, 0.0),
        rotation: s.rotation,
    }
}

/// A frame with a moving gradient (RGB when `rgb`), depth rising towards the top, sky in the top rows.
pub fn frame(w: usize, h: usize, i: usize, rgb: bool) -> Frame {
    let mut f = Frame::new(w, h);
    f.has_rgb = rgb;
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            f.depth[k] = if y < h / 5 {
                f32::INFINITY
            } else {
                1.0 + 200.0 * (1.0 - y as f32 / h as f32) + ((x + i) % 7) as f32
            };
            if rgb {
                f.rgb[3 * k] = (x * 255 / w) as u8;
                f.rgb[3 * k + 1] = (y * 255 / h) as u8;
                f.rgb[3 * k + 2] = ((x + y + 5 * i) % 256) as u8;
            }
        }
    }
    f
}

/// A depth estimate: the ground truth, halved and clipped to 255 (relative units).
pub fn estimate(f: &Frame) -> Vec<f32> {
    f.depth.iter().map(|d| (d * 0.5).min(255.0)).collect()
}

/// A colour-wheel-like flow image.
pub fn flow(w: usize, h: usize, i: usize) -> Vec<u8> {
    (0..w * h)
        .flat_map(|k| {
            let (x, y) = (k % w, k / w);
            [((x + i) % 256) as u8, 128, ((y * 3) % 256) as u8]
        })
        .collect()
}

/// A decision cycling through a few sections, with its rectangle.
pub fn decision(w: usize, h: usize, i: usize) -> (Decision, SectionRect) {
    let cfg = PlannerConfig::default();
    let (row, col) = [(8, 8), (8, 10), (6, 8), (8, 4)][i % 4];
    let r = cfg.section(row, col, w, h);
    (
        Decision {
            row,
            col,
            u: (r.x0 + r.x1) as f32 * 0.5,
            v: (r.y0 + r.y1) as f32 * 0.5,
            score: 1234.5 + i as f64,
            centre: row == 8 && col == 8,
            hover: i == 7,
            near: None,
            velocity: None,
        },
        r,
    )
}

/// The outcome JSON of a flight that collided after `ticks` ticks.
pub fn outcome(ticks: usize) -> serde_json::Value {
    let s = state(ticks);
    serde_json::json!({
        "index": 3,
        "world_seed": 7,
        "start": START.to_array(),
        "goal": GOAL.to_array(),
        "altitude": 5.0,
        "distance": 50.0,
        "outcome": "collision",
        "time": s.time,
        "path_length": 3.0 * s.time,
        "min_clearance": 0.0,
        "decisions": ticks,
        "avoidance_decisions": ticks / 2,
        "collision": {"time": s.time, "position": s.position.to_array(), "speed": 3.0, "kind": "pole"},
    })
}
