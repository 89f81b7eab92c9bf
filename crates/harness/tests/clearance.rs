//! The clearance rule flown end to end in crafted worlds: open ground, a wall across the route,
//! a dead end, and a goal boxed in (route completion of a flight that cannot arrive).

mod common;
mod metric;

use metric::wall;

use glam::Vec3;
use simrun_harness::step::clearance_constants;
use simrun_harness::{AltitudeMode, FlightRecord, Outcome, Route, Settings};
use simrun_planner::Rule;
use simrun_world::World;

fn fly_clearance(world: &World, route: &Route, mode: AltitudeMode, cruise: f32) -> FlightRecord {
    metric::fly_metric(world, route, mode, cruise, |s| {
        Rule::Clearance(clearance_constants(s))
    })
}

#[test]
fn the_constants_come_from_the_physics() {
    let s = Settings::default();
    let c = clearance_constants(&s);
    // g tan(35 deg); one 10 Hz period + no latency + 35 deg at 4 rad/s; half the 0.5 m diagonal.
    assert!((c.deceleration - 9.81 * 35f32.to_radians().tan()).abs() < 1e-4);
    assert!((c.reaction - (0.1 + 35f32.to_radians() / 4.0)).abs() < 1e-6);
    assert!((c.radius - 0.5f32.hypot(0.5) / 2.0).abs() < 1e-6);
    assert_eq!(c.velocity_gain, 2.5);
    assert!((c.lookahead - std::f32::consts::FRAC_PI_2 / 1.5).abs() < 1e-6);
    let slow = clearance_constants(&Settings {
        latency: 0.05,
        ..Default::default()
    });
    assert!(
        (slow.reaction - c.reaction - 0.05).abs() < 1e-6,
        "latency adds to the reaction"
    );
}

#[test]
fn open_ground_flies_straight_to_the_goal_at_cruise_speed() {
    let (world, route) = common::empty_world_and_route();
    for mode in [AltitudeMode::Hold, AltitudeMode::Ceiling] {
        let r = fly_clearance(&world, &route, mode, 5.0);
        assert_eq!(r.outcome, Outcome::Reached, "{mode:?}: {r:?}");
        assert_eq!(r.completion, Some(1.0));
        // 48 m at 5 m/s plus the acceleration.
        assert!((9.6..11.5).contains(&r.time), "{mode:?}: {}", r.time);
        assert!(r.path_length < 50.0, "{mode:?}: {}", r.path_length);
    }
}

#[test]
fn a_wall_across_the_route_is_flown_around_without_contact() {
    let (mut world, route) = common::empty_world_and_route();
    // 20 m wide, 15 m high, 25 m ahead: no way over under `hold`, none through.
    world
        .obstacles
        .push(wall(Vec3::new(25.0, 0.0, 7.5), Vec3::new(1.0, 10.0, 7.5)));
    for cruise in [3.0, 5.0, 8.0] {
        let r = fly_clearance(&world, &route, AltitudeMode::Hold, cruise);
        assert_eq!(r.outcome, Outcome::Reached, "{cruise} m/s: {r:?}");
        assert!(r.min_clearance > 0.3, "{cruise} m/s: {r:?}");
        assert!(r.avoidance_decisions > 0);
    }
}

#[test]
fn a_dead_end_is_left_and_a_boxed_in_goal_times_out_with_partial_completion() {
    let (mut world, route) = common::empty_world_and_route();
    // A pocket opening towards the start: back wall at x = 30, side walls along y = +-6 from
    // x = 18 to 30. The straight line to the goal runs into it.
    world.obstacles.extend([
        wall(Vec3::new(30.0, 0.0, 7.5), Vec3::new(0.5, 6.5, 7.5)),
        wall(Vec3::new(24.0, 6.0, 7.5), Vec3::new(6.0, 0.5, 7.5)),
        wall(Vec3::new(24.0, -6.0, 7.5), Vec3::new(6.0, 0.5, 7.5)),
    ]);
    let r = fly_clearance(&world, &route, AltitudeMode::Hold, 5.0);
    assert_eq!(r.outcome, Outcome::Reached, "{r:?}");
    assert!(r.decisions > r.avoidance_decisions);

    // The goal inside a closed box: the drone cannot arrive and must not touch it.
    let (mut world, route) = common::empty_world_and_route();
    world.obstacles.extend([
        wall(Vec3::new(50.0, 5.0, 7.5), Vec3::new(5.5, 0.5, 7.5)),
        wall(Vec3::new(50.0, -5.0, 7.5), Vec3::new(5.5, 0.5, 7.5)),
        wall(Vec3::new(45.0, 0.0, 7.5), Vec3::new(0.5, 5.5, 7.5)),
        wall(Vec3::new(55.0, 0.0, 7.5), Vec3::new(0.5, 5.5, 7.5)),
    ]);
    let r = fly_clearance(&world, &route, AltitudeMode::Hold, 5.0);
    assert_eq!(r.outcome, Outcome::Timeout, "{r:?}");
    let c = r.completion.unwrap();
    // It gets to the box's wall (5 m from the goal) or near it: most of the 50 m, never all.
    assert!((0.6..0.95).contains(&c), "{c}");
}
