//! The experiment's settings (suite keys): the altitude mode, the canopy, and per-flight method state.

mod common;

use glam::{Quat, Vec3};
use simrun_camera::{CameraPose, CpuRenderer, Frame, Scene};
use simrun_harness::flight::{Tools, fly};
use simrun_harness::{
    AltitudeMode, FlightRecord, Observer, ObserverError, Outcome, Route, Settings, Suite,
};
use simrun_physics::DroneState;
use simrun_planner::Decision;
use simrun_world::{Kind, Material, Obstacle, Shape, World};

/// Records the highest altitude of a flight.
#[derive(Default)]
struct Highest(f32);

impl Observer for Highest {
    fn tick(
        &mut self,
        s: &DroneState,
        _: &CameraPose,
        _: &Frame,
        _: &[f32],
        _: &Decision,
    ) -> Result<(), ObserverError> {
        self.0 = self.0.max(s.position.z);
        Ok(())
    }
    fn finish(&mut self, _: &FlightRecord) -> Result<(), ObserverError> {
        Ok(())
    }
}

fn block(position: Vec3, half_extents: Vec3, kind: Kind) -> Obstacle {
    Obstacle {
        shape: Shape::Cuboid { half_extents },
        position,
        rotation: Quat::IDENTITY,
        kind,
        material: Material::plain([150, 150, 150]),
    }
}

fn fly_with(
    world: &World,
    route: &Route,
    suite: &Suite,
    method: &str,
    observer: Option<&mut dyn Observer>,
) -> FlightRecord {
    let settings = Settings::default();
    let mut tools = Tools::new(
        Box::new(CpuRenderer::new()),
        (simrun_methods::factory(method, None).unwrap().0)().unwrap(),
        settings.planner,
    );
    let scene = Scene::from_world(world);
    fly(world, &scene, route, &settings, suite, &mut tools, observer)
        .unwrap()
        .0
}

/// A 4 m high wall across the whole route, 25 m ahead, with the route at 3 m.
fn wall_world() -> (World, Route) {
    let (mut world, mut route) = common::empty_world_and_route();
    world.obstacles.push(block(
        Vec3::new(25.0, 0.0, 2.0),
        Vec3::new(0.5, 100.0, 2.0),
        Kind::Wall,
    ));
    route.start[2] = 3.0;
    route.goal[2] = 3.0;
    route.altitude = 3.0;
    (world, route)
}

#[test]
fn hold_keeps_the_route_altitude_and_ceiling_climbs_no_higher_than_its_band() {
    let (world, route) = wall_world();
    let mut suite = Suite::paper();

    suite.altitude_mode = AltitudeMode::Ceiling;
    let mut high = Highest::default();
    let rec = fly_with(&world, &route, &suite, "depth255", Some(&mut high));
    // Sky above the wall reads far: the drone climbs, at most 3 m (the band) above 3 m, and over it.
    assert_eq!(rec.outcome, Outcome::Reached, "{rec:?}");
    assert!(high.0 > 4.2 && high.0 < 6.3, "highest {}", high.0);

    suite.altitude_mode = AltitudeMode::Hold;
    let mut high = Highest::default();
    let rec = fly_with(&world, &route, &suite, "depth255", Some(&mut high));
    // Holding 3 m, the drone cannot pass a wall that spans the world.
    assert_ne!(rec.outcome, Outcome::Reached, "{rec:?}");
    assert!(high.0 < 3.4, "highest {}", high.0);

    suite.altitude_mode = AltitudeMode::Free;
    let mut high = Highest::default();
    let rec = fly_with(&world, &route, &suite, "depth255", Some(&mut high));
    assert_eq!(rec.outcome, Outcome::Reached, "{rec:?}");
    assert!(high.0 > 4.2, "highest {}", high.0);
}

#[test]
fn without_a_canopy_the_drone_flies_through_tree_crowns_but_not_trunks() {
    let (mut world, route) = common::empty_world_and_route();
    // A crown at the drone's height on the route, and (elsewhere) nothing else.
    world.obstacles.push(Obstacle {
        shape: Shape::Sphere { radius: 2.0 },
        position: Vec3::new(25.0, 0.0, 5.0),
        rotation: Quat::IDENTITY,
        kind: Kind::Tree,
        material: Material::plain([60, 110, 45]),
    });
    let mut suite = Suite::paper();
    suite.canopy = true;
    let rec = fly_with(&world, &route, &suite, "straight", None);
    assert_eq!(rec.outcome, Outcome::Collision, "{rec:?}");
    assert_eq!(rec.collision.as_ref().unwrap().kind, "tree");
    suite.canopy = false;
    let rec = fly_with(&world, &route, &suite, "straight", None);
    assert_eq!(rec.outcome, Outcome::Reached, "{rec:?}");

    // A trunk collides either way.
    world.obstacles[0] = block(
        Vec3::new(25.0, 0.0, 4.0),
        Vec3::new(0.3, 0.3, 4.0),
        Kind::Trunk,
    );
    let rec = fly_with(&world, &route, &suite, "straight", None);
    assert_eq!(
        rec.collision.as_ref().map(|c| c.kind.as_str()),
        Some("trunk")
    );
}

#[test]
fn straight_never_avoids() {
    let (world, route) = wall_world();
    let rec = fly_with(&world, &route, &Suite::paper(), "straight", None);
    assert_eq!(rec.outcome, Outcome::Collision);
    assert_eq!(rec.avoidance_decisions, 0);
    assert!(rec.decisions > 0);
}

#[test]
fn a_flight_does_not_depend_on_the_flight_its_worker_flew_before() {
    // Noise is reseeded from each flight: flight A flown first, or after flight B on the same tools,
    // comes out the same.
    let (world, a) = wall_world();
    let mut b = a.clone();
    b.world_seed = 99;
    b.goal = [0.0, 50.0, 3.0];
    let suite = Suite::paper();
    let settings = Settings::default();
    let scene = Scene::from_world(&world);
    let mut tools = Tools::new(
        Box::new(CpuRenderer::new()),
        (simrun_methods::factory("depth255-rel:noise=1,cell=4", None)
            .unwrap()
            .0)()
        .unwrap(),
        settings.planner,
    );
    let mut go = |r: &Route| {
        fly(&world, &scene, r, &settings, &suite, &mut tools, None)
            .unwrap()
            .0
    };
    let first = go(&a);
    go(&b);
    assert_eq!(first, go(&a));
}

#[test]
fn suite_files_carry_the_settings_and_old_files_mean_the_old_behaviour() {
    let s = Suite::parse(
        "name = \"x\"\nflights = 3\naltitude_mode = \"hold\"\ncanopy = false\naltitude = [2.0, 4.0]\n",
        "x.toml",
    )
    .unwrap();
    assert_eq!(s.altitude_mode, AltitudeMode::Hold);
    assert!(!s.canopy);
    assert_eq!(s.altitude, Some([2.0, 4.0]));
    let old = Suite::parse("name = \"x\"\nflights = 3\n", "x.toml").unwrap();
    assert_eq!(old.altitude_mode, AltitudeMode::Ceiling);
    assert!(old.canopy && old.altitude.is_none());
    for (bad, needle) in [
        ("altitude_mode = \"up\"", "altitude_mode"),
        ("altitude = [4.0, 2.0]", "altitude must be"),
        ("canopy = 3", "canopy"),
    ] {
        let e = Suite::parse(&format!("name = \"x\"\nflights = 3\n{bad}\n"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains(needle), "{bad}: {e}");
    }
}
