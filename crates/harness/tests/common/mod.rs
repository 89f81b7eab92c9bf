//! Fixtures shared by the harness's integration tests.

use simrun_harness::Route;
use simrun_world::{Atmosphere, Material, World};

/// An empty 200 m world (ground only) and a 50 m route across it at 5 m.
pub fn empty_world_and_route() -> (World, Route) {
    let world = World {
        name: "empty".into(),
        seed: 0,
        half_extent: 100.0,
        min_altitude: 5.0,
        max_altitude: 5.0,
        ground: Material::plain([90, 90, 90]),
        atmosphere: Atmosphere::default(),
        obstacles: vec![],
    };
    let route = Route {
        index: 0,
        world_seed: 0,
        start: [0.0, 0.0, 5.0],
        goal: [50.0, 0.0, 5.0],
        altitude: 5.0,
        distance: 50.0,
        timeout: 60.0,
    };
    (world, route)
}
