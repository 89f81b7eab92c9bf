//! Collision detection: thin poles and walls approached at top speed must always register.

use glam::{Quat, Vec2, Vec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use simrun_physics::{Command, ControllerGains, FlightSim, QuadParams};
use simrun_world::{Atmosphere, Kind, Material, Obstacle, Shape, World};

fn world(obstacles: Vec<Obstacle>) -> World {
    World {
        name: "t".into(),
        seed: 0,
        half_extent: 100.0,
        min_altitude: 2.0,
        max_altitude: 5.0,
        ground: Material::plain([100, 100, 100]),
        atmosphere: Atmosphere::default(),
        obstacles,
    }
}

fn pole(radius: f32) -> Obstacle {
    Obstacle {
        shape: Shape::Cylinder {
            radius,
            half_height: 10.0,
        },
        position: Vec3::new(0.0, 0.0, 10.0),
        rotation: Quat::IDENTITY,
        kind: Kind::Pole,
        material: Material::plain([1, 1, 1]),
    }
}

/// Fly from 4 m away at `speed` towards a point `offset` m to the side of the origin; returns the
/// contact kind, if any, within 1.5 s.
fn approach(
    w: &World,
    rng: &mut ChaCha8Rng,
    offset: f32,
    hz: f32,
    controlled: bool,
) -> Option<Kind> {
    let theta = rng.random_range(0.0..std::f32::consts::TAU);
    approach_at(w, rng, theta, offset, hz, controlled)
}

fn approach_at(
    w: &World,
    rng: &mut ChaCha8Rng,
    theta: f32,
    offset: f32,
    hz: f32,
    controlled: bool,
) -> Option<Kind> {
    let gains = ControllerGains::default();
    let speed = gains.max_speed;
    let dir = Vec2::new(theta.cos(), theta.sin());
    let side = Vec2::new(-dir.y, dir.x);
    let z = rng.random_range(3.0..8.0);
    let start = (-dir * 4.0 + side * offset).extend(z);
    let yaw = rng.random_range(0.0..std::f32::consts::TAU);
    let mut s = FlightSim::new(w, start, yaw, QuadParams::default(), gains, hz).unwrap();
    let v = (dir * speed).extend(0.0);
    s.set_velocity(v);
    s.set_command(Command { velocity: v, yaw }).unwrap();
    let hover = [0.587; 4];
    for _ in 0..(1.5 * hz) as usize {
        let c = if controlled {
            s.step().unwrap()
        } else {
            s.step_with_signals(hover).unwrap()
        };
        if let Some(c) = c {
            return Some(c.kind);
        }
    }
    None
}

#[test]
fn thin_pole_at_top_speed_never_missed() {
    let w = world(vec![pole(0.025)]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut misses = 0;
    for _ in 0..1000 {
        let offset = rng.random_range(-0.24..0.24);
        if approach(&w, &mut rng, offset, 200.0, true) != Some(Kind::Pole) {
            misses += 1;
        }
    }
    assert_eq!(
        misses, 0,
        "{misses} of 1000 approaches at a 5 cm pole missed"
    );
}

#[test]
fn wall_at_top_speed_never_missed() {
    let wall = Obstacle {
        shape: Shape::Cuboid {
            half_extents: Vec3::new(0.025, 30.0, 10.0),
        },
        position: Vec3::new(0.0, 0.0, 10.0),
        rotation: Quat::IDENTITY,
        kind: Kind::Wall,
        material: Material::plain([1, 1, 1]),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut misses = 0;
    for _ in 0..1000 {
        // The wall's normal is world x; approach within 60 degrees of it, from either side.
        let w2 = world(vec![wall.clone()]);
        let back = if rng.random_range(0..2) == 0 {
            0.0
        } else {
            std::f32::consts::PI
        };
        let theta = back + rng.random_range(-1.05..1.05);
        let offset = rng.random_range(-2.0..2.0);
        let kind = approach_at(&w2, &mut rng, theta, offset, 200.0, true);
        if kind != Some(Kind::Wall) {
            misses += 1;
        }
    }
    assert_eq!(misses, 0, "{misses} of 1000 wall approaches missed");
}

#[test]
fn near_misses_are_not_collisions() {
    let w = world(vec![pole(0.025)]);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let offset = rng.random_range(0.5..1.5)
            * if rng.random_range(0..2) == 0 {
                -1.0
            } else {
                1.0
            };
        assert_eq!(
            approach(&w, &mut rng, offset, 200.0, true),
            None,
            "offset {offset}"
        );
    }
}

#[test]
fn swept_test_catches_a_wire_far_thinner_than_a_step() {
    // 1 cm wire, 50 m/s, 200 Hz: 25 cm per step, so a check at step ends alone would miss it.
    let w = world(vec![pole(0.005)]);
    for k in 0..50 {
        let offset = -0.2 + 0.008 * k as f32;
        let start = Vec3::new(-3.0 - 0.0037 * k as f32, offset, 5.0);
        let mut s = FlightSim::new(
            &w,
            start,
            0.0,
            QuadParams::default(),
            ControllerGains::default(),
            200.0,
        )
        .unwrap();
        s.set_velocity(Vec3::new(50.0, 0.0, 0.0));
        let mut hit = None;
        for _ in 0..40 {
            if let Some(c) = s.step_with_signals([0.587; 4]).unwrap() {
                hit = Some(c);
                break;
            }
        }
        let c = hit.expect("wire missed");
        assert_eq!(c.kind, Kind::Pole);
        // Contact where the collider's front face meets the wire (x = -0.25 - 0.005).
        assert!(
            (c.position.x + 0.255).abs() < 0.02,
            "contact at {}",
            c.position
        );
    }
}
