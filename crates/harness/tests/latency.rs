//! The method's latency delays every command: in an empty world the drone starts towards the goal
//! `latency` seconds later, so the flight takes that much longer.

mod common;

use simrun_camera::{CpuRenderer, Scene};
use simrun_harness::flight::{Tools, fly};
use simrun_harness::{Outcome, Settings, Suite};

fn flight_time(latency: f32) -> f64 {
    let (world, route) = common::empty_world_and_route();
    let scene = Scene::from_world(&world);
    let settings = Settings {
        latency,
        ..Settings::default()
    };
    let suite = Suite::paper();
    let mut tools = Tools::new(
        Box::new(CpuRenderer::new()),
        (simrun_methods::factory("depth255", None).unwrap().0)().unwrap(),
        settings.planner,
    );
    let (rec, _) = fly(&world, &scene, &route, &settings, &suite, &mut tools, None).unwrap();
    assert_eq!(rec.outcome, Outcome::Reached, "{rec:?}");
    rec.time
}

#[test]
fn latency_delays_the_flight_by_that_much() {
    let t0 = flight_time(0.0);
    let t1 = flight_time(1.0);
    let t2 = flight_time(2.0);
    // 10 Hz decisions: the delay is quantised to 0.1 s ticks.
    assert!((t1 - t0 - 1.0).abs() <= 0.15, "{t0} -> {t1}");
    assert!((t2 - t0 - 2.0).abs() <= 0.15, "{t0} -> {t2}");
}
