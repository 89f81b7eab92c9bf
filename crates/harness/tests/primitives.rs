//! The primitives rule flown end to end in crafted worlds at the speeds the clearance rule could
//! not keep: open ground, a wall across the route, a dead end, a row of thin poles, and a wall
//! lower than the ceiling; each touched at no speed and passed at every speed the test flies.

mod common;
mod metric;

use metric::wall;

use glam::{Quat, Vec3};
use simrun_harness::step::{clearance_constants, primitives_constants};
use simrun_harness::{AltitudeMode, FlightRecord, Outcome, Route, Settings};
use simrun_planner::Rule;
use simrun_world::{Kind, Material, Obstacle, Shape, World};

fn fly_primitives(world: &World, route: &Route, mode: AltitudeMode, cruise: f32) -> FlightRecord {
    metric::fly_metric(world, route, mode, cruise, |s| {
        Rule::Primitives(primitives_constants(s))
    })
}

#[test]
fn the_constants_come_from_the_physics_and_match_the_clearance_rules() {
    let s = Settings::default();
    let (p, c) = (primitives_constants(&s), clearance_constants(&s));
    assert_eq!(
        (
            p.deceleration,
            p.velocity_gain,
            p.reaction,
            p.radius,
            p.margin
        ),
        (
            c.deceleration,
            c.velocity_gain,
            c.reaction,
            c.radius,
            c.margin
        )
    );
    assert_eq!(p.horizon, c.lookahead);
    assert_eq!(
        (p.max_speed, p.vertical_gain, p.half_height),
        (10.0, 4.0, 0.06)
    );
    assert_eq!(p.memory, 20, "2 s at 10 Hz");
    let slow = primitives_constants(&Settings {
        latency: 0.05,
        ..Default::default()
    });
    assert!((slow.reaction - p.reaction - 0.05).abs() < 1e-6);
}

#[test]
fn open_ground_flies_straight_to_the_goal_at_cruise_speed() {
    let (world, route) = common::empty_world_and_route();
    for (mode, cruise) in [(AltitudeMode::Hold, 5.0f32), (AltitudeMode::Ceiling, 10.0)] {
        let r = fly_primitives(&world, &route, mode, cruise);
        assert_eq!(r.outcome, Outcome::Reached, "{mode:?}: {r:?}");
        // 48 m at the cruise speed plus the acceleration.
        let (lo, hi) = (48.0 / cruise as f64, 48.0 / cruise as f64 + 2.0);
        assert!((lo..hi).contains(&r.time), "{mode:?}: {}", r.time);
        assert!(r.path_length < 50.0, "{mode:?}: {}", r.path_length);
    }
}

/// In every crafted world below, at every speed and altitude mode, the rule never touches an
/// obstacle: each primitive ends in a stop that was checked free. (Where it arrives is another
/// matter: the tests after this one.)
#[test]
fn nothing_is_touched_in_any_crafted_world_at_any_speed() {
    for (name, world, route) in worlds() {
        for mode in [AltitudeMode::Hold, AltitudeMode::Ceiling] {
            for cruise in [3.0, 5.0, 8.0, 10.0] {
                let r = fly_primitives(&world, &route, mode, cruise);
                assert_ne!(
                    r.outcome,
                    Outcome::Collision,
                    "{name} {mode:?} {cruise} m/s: {r:?}"
                );
            }
        }
    }
}

/// A wall across the route, 20 m wide and higher than the ceiling, is flown around at every
/// speed.
#[test]
fn a_wall_across_the_route_is_flown_around_at_every_speed() {
    let (_, world, route) = worlds().remove(0);
    for mode in [AltitudeMode::Hold, AltitudeMode::Ceiling] {
        for cruise in [3.0, 5.0, 8.0, 10.0] {
            let r = fly_primitives(&world, &route, mode, cruise);
            assert_eq!(r.outcome, Outcome::Reached, "{mode:?} {cruise} m/s: {r:?}");
            assert!(r.min_clearance > 0.3, "{mode:?} {cruise} m/s: {r:?}");
            assert!(r.avoidance_decisions > 0);
        }
    }
}

#[test]
fn a_dead_end_is_left_at_speed() {
    let (_, world, route) = worlds().remove(1);
    for mode in [AltitudeMode::Hold, AltitudeMode::Ceiling] {
        for cruise in [3.0, 5.0, 8.0, 10.0] {
            let r = fly_primitives(&world, &route, mode, cruise);
            assert_eq!(r.outcome, Outcome::Reached, "{mode:?} {cruise} m/s: {r:?}");
            assert!(r.min_clearance > 0.3, "{mode:?} {cruise} m/s: {r:?}");
        }
    }
}

/// The wall below the ceiling is flown over or around, at every speed.
#[test]
fn a_low_wall_is_passed_at_every_speed() {
    let (_, world, route) = worlds().remove(3);
    for cruise in [3.0, 5.0, 8.0, 10.0] {
        let r = fly_primitives(&world, &route, AltitudeMode::Ceiling, cruise);
        assert_eq!(r.outcome, Outcome::Reached, "{cruise} m/s: {r:?}");
    }
}

#[test]
fn thin_poles_are_flown_between_or_around() {
    let (_, world, route) = worlds().remove(2);
    for cruise in [3.0, 8.0, 10.0] {
        let r = fly_primitives(&world, &route, AltitudeMode::Ceiling, cruise);
        assert_eq!(r.outcome, Outcome::Reached, "{cruise} m/s: {r:?}");
    }
}

/// The crafted worlds: a wall across the route (20 m wide, 15 m high, 25 m ahead), a dead end
/// (a pocket opening towards the start), a row of thin poles, and a wall 40 m wide and 6.5 m
/// high (the route flies at 5 m, its ceiling at 8 m).
fn worlds() -> Vec<(&'static str, World, Route)> {
    let (empty, route) = common::empty_world_and_route();
    let with = |obstacles: Vec<Obstacle>| {
        let mut w = empty.clone();
        w.obstacles.extend(obstacles);
        w
    };
    let poles = (-3..=3)
        .map(|i| Obstacle {
            kind: Kind::Pole,
            shape: Shape::Cylinder {
                radius: 0.075,
                half_height: 5.0,
            },
            position: Vec3::new(20.0, 4.0 * i as f32 + 0.5, 5.0),
            rotation: Quat::IDENTITY,
            material: Material::plain([60, 60, 60]),
        })
        .collect();
    vec![
        (
            "wall",
            with(vec![wall(
                Vec3::new(25.0, 0.0, 7.5),
                Vec3::new(1.0, 10.0, 7.5),
            )]),
            route.clone(),
        ),
        (
            "dead end",
            with(vec![
                wall(Vec3::new(30.0, 0.0, 7.5), Vec3::new(0.5, 6.5, 7.5)),
                wall(Vec3::new(24.0, 6.0, 7.5), Vec3::new(6.0, 0.5, 7.5)),
                wall(Vec3::new(24.0, -6.0, 7.5), Vec3::new(6.0, 0.5, 7.5)),
            ]),
            route.clone(),
        ),
        ("poles", with(poles), route.clone()),
        (
            "low wall",
            with(vec![wall(
                Vec3::new(25.0, 0.0, 3.25),
                Vec3::new(1.0, 20.0, 3.25),
            )]),
            route,
        ),
    ]
}
