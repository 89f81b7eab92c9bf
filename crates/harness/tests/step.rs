//! The step API: an agent of its own drives a [`Flight`]; the paper's [`Pilot`] driven by hand flies
//! exactly what `fly` flies; an ended flight refuses another step.

mod common;

use glam::{Quat, Vec3};
use simrun_camera::{CpuRenderer, Frame, Scene};
use simrun_harness::flight::{Tools, fly};
use simrun_harness::{Event, Flight, Outcome, Pilot, Settings, Suite};
use simrun_physics::Command;
use simrun_planner::Planner;
use simrun_world::{Kind, Material, Obstacle, Shape};

#[test]
fn an_agent_of_its_own_flies_a_flight_to_the_goal_and_an_ended_flight_refuses_a_step() {
    let (world, route) = common::empty_world_and_route();
    let (settings, suite) = (Settings::default(), Suite::paper());
    let scene = Scene::from_world(&world);
    let (mut renderer, mut frame) = (CpuRenderer::new(), Frame::default());
    let mut flight = Flight::reset(
        &world,
        &scene,
        &route,
        &settings,
        &suite,
        &mut renderer,
        &mut frame,
        false,
    )
    .unwrap();
    assert_eq!(flight.observation().frame.depth.len(), 256 * 256);
    let goal = Vec3::from_array(route.goal);
    let mut steps = 0;
    let event = loop {
        // Straight at the goal at 4 m/s, holding 5 m.
        let s = flight.observation().state;
        let to = goal - s.position;
        let v = (to.truncate().normalize() * 4.0).extend(5.0 - s.position.z);
        let e = flight
            .step(Command {
                velocity: v,
                yaw: to.y.atan2(to.x),
            })
            .unwrap();
        steps += 1;
        if !e.is_none() {
            break e;
        }
        assert!(steps < 1000, "never ended");
    };
    assert_eq!(event, Event::Reached);
    assert!(flight.step(Command::hover(0.0)).is_err());
    let (rec, timing) = flight.finish();
    assert_eq!(rec.outcome, Outcome::Reached);
    // 48 m (to within the 2 m reach radius) at 4 m/s, plus the acceleration: 12-14 s.
    assert!((12.0..14.0).contains(&rec.time), "{}", rec.time);
    assert_eq!(
        timing.ticks, steps as u64,
        "one rendered observation per step before the end"
    );
}

#[test]
fn the_pilot_driven_by_hand_flies_what_fly_flies() {
    let (mut world, route) = common::empty_world_and_route();
    for (i, y) in [-3.0f32, 2.0, 6.0].into_iter().enumerate() {
        world.obstacles.push(Obstacle {
            kind: Kind::Building,
            shape: Shape::Cuboid {
                half_extents: Vec3::new(1.5, 1.5, 4.0),
            },
            position: Vec3::new(15.0 + 10.0 * i as f32, y, 4.0),
            rotation: Quat::from_rotation_z(0.3),
            material: Material::plain([150, 150, 150]),
        });
    }
    let (settings, suite) = (Settings::default(), Suite::paper());
    let scene = Scene::from_world(&world);
    let mut tools = Tools::new(
        Box::new(CpuRenderer::new()),
        (simrun_methods::factory("depth255", None).unwrap().0)().unwrap(),
        settings.planner,
    );
    let (want, _) = fly(&world, &scene, &route, &settings, &suite, &mut tools, None).unwrap();
    assert!(
        want.avoidance_decisions > 0,
        "the buildings must be avoided"
    );

    let mut method = (simrun_methods::factory("depth255", None).unwrap().0)().unwrap();
    let mut planner = Planner::new(settings.planner);
    let mut estimate = Vec::new();
    let (mut renderer, mut frame) = (CpuRenderer::new(), Frame::default());
    let mut flight = Flight::reset(
        &world,
        &scene,
        &route,
        &settings,
        &suite,
        &mut renderer,
        &mut frame,
        false,
    )
    .unwrap();
    let mut pilot = Pilot::new(
        &route,
        &settings,
        &suite,
        &mut *method,
        &mut planner,
        &mut estimate,
    );
    while flight.event().is_none() {
        let (cmd, d) = pilot.act(flight.observation()).unwrap();
        flight.count_decision(&d);
        flight.step(cmd).unwrap();
    }
    let (got, _) = flight.finish();
    assert_eq!(got, want);
}
