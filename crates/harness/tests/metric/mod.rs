//! What the goal-directed rules' integration tests (`clearance.rs`, `primitives.rs`) share: a
//! box-shaped building, and one flight of the ideal camera in metres under a rule made from the
//! flight's settings.

use glam::{Quat, Vec3};
use simrun_camera::{CpuRenderer, Scene};
use simrun_harness::flight::{Tools, fly};
use simrun_harness::{AltitudeMode, FlightRecord, Route, Settings, Suite};
use simrun_methods::DepthUnits;
use simrun_planner::Rule;
use simrun_world::{Kind, Material, Obstacle, Shape, World};

/// A building: an axis-aligned box of half-extents `half` around `centre`.
pub fn wall(centre: Vec3, half: Vec3) -> Obstacle {
    Obstacle {
        kind: Kind::Building,
        shape: Shape::Cuboid { half_extents: half },
        position: centre,
        rotation: Quat::IDENTITY,
        material: Material::plain([150, 120, 100]),
    }
}

/// `route` in `world` flown by `depth255` in metres at `cruise` m/s under altitude mode `mode`,
/// with the rule `rule` makes of the flight's settings.
pub fn fly_metric(
    world: &World,
    route: &Route,
    mode: AltitudeMode,
    cruise: f32,
    rule: fn(&Settings) -> Rule,
) -> FlightRecord {
    let mut settings = Settings {
        depth_units: DepthUnits::Metric,
        ..Default::default()
    };
    settings.planner.rule = rule(&settings);
    let suite = Suite {
        altitude_mode: mode,
        cruise_speed: cruise,
        ..Suite::paper()
    };
    let scene = Scene::from_world(world);
    let mut tools = Tools::new(
        Box::new(CpuRenderer::new()),
        (simrun_methods::factory_in("depth255", None, DepthUnits::Metric)
            .unwrap()
            .0)()
        .unwrap(),
        settings.planner,
    );
    fly(world, &scene, route, &settings, &suite, &mut tools, None)
        .unwrap()
        .0
}
