//! An observer sees every control tick with colour when it asks for it, and ends the flight when it
//! has seen enough.

mod common;

use simrun_camera::{CameraPose, CpuRenderer, Frame, Scene};
use simrun_harness::flight::{Tools, fly};
use simrun_harness::{FlightRecord, Observer, ObserverError, Outcome, Settings, Suite};
use simrun_physics::DroneState;
use simrun_planner::Decision;

struct Counter {
    ticks: usize,
    coloured: usize,
    stop_after: usize,
}

impl Observer for Counter {
    fn tick(
        &mut self,
        _: &DroneState,
        _: &CameraPose,
        frame: &Frame,
        _: &[f32],
        _: &Decision,
    ) -> Result<(), ObserverError> {
        self.ticks += 1;
        self.coloured += usize::from(frame.has_rgb);
        Ok(())
    }
    fn finish(&mut self, _: &FlightRecord) -> Result<(), ObserverError> {
        Ok(())
    }
    fn wants_rgb(&self) -> bool {
        true
    }
    fn done(&self) -> bool {
        self.ticks >= self.stop_after
    }
}

#[test]
fn an_observer_gets_colour_and_can_end_the_flight() {
    let (world, route) = common::empty_world_and_route();
    let scene = Scene::from_world(&world);
    let settings = Settings::default();
    let suite = Suite::paper();
    let mut tools = Tools::new(
        Box::new(CpuRenderer::new()),
        (simrun_methods::factory("depth255", None).unwrap().0)().unwrap(),
        settings.planner,
    );
    let mut o = Counter {
        ticks: 0,
        coloured: 0,
        stop_after: 7,
    };
    let (rec, _) = fly(
        &world,
        &scene,
        &route,
        &settings,
        &suite,
        &mut tools,
        Some(&mut o),
    )
    .unwrap();
    assert_eq!(rec.outcome, Outcome::Stopped, "{rec:?}");
    assert_eq!((o.ticks, o.coloured), (7, 7));
    // Ticks 0..=6: six control periods flown.
    assert!((rec.time - 0.6).abs() < 1e-6, "{}", rec.time);

    // An observer that never stops sees the whole flight.
    let mut o = Counter {
        ticks: 0,
        coloured: 0,
        stop_after: usize::MAX,
    };
    let (rec, _) = fly(
        &world,
        &scene,
        &route,
        &settings,
        &suite,
        &mut tools,
        Some(&mut o),
    )
    .unwrap();
    assert_eq!(rec.outcome, Outcome::Reached, "{rec:?}");
    assert!(o.ticks > 90 && o.ticks == o.coloured, "{}", o.ticks);
}
