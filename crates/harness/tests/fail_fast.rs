//! A run ends at its first failing flight: flights that have not started are not flown, and the
//! flights finished before the failure still reach the journal hook. A stop (Ctrl-C) ends a run the
//! same way, after the flights in the air.

use std::path::PathBuf;
use std::sync::Mutex;

use simrun_camera::{CameraPose, CpuRenderer, Frame, Renderer};
use simrun_harness::{
    FlightRecord, Hooks, Observer, ObserverError, RunError, Runner, Settings, Suite,
};
use simrun_physics::DroneState;
use simrun_planner::Decision;
use simrun_world::WorldConfig;

/// Fails at the first tick of its flight.
struct Failing;

impl Observer for Failing {
    fn tick(
        &mut self,
        _: &DroneState,
        _: &CameraPose,
        _: &Frame,
        _: &[f32],
        _: &Decision,
    ) -> Result<(), ObserverError> {
        Err(ObserverError::new("this flight fails on purpose"))
    }
    fn finish(&mut self, _: &FlightRecord) -> Result<(), ObserverError> {
        Ok(())
    }
}

#[test]
fn a_run_stops_at_its_first_failing_flight() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let cfg = WorldConfig::load(&repo.join("worlds/blocks.toml")).unwrap();
    let mut suite = Suite::paper();
    suite.flights = 12;
    let settings = Settings::default();
    let flown = Mutex::new(Vec::new());
    let on_flight = |f: &FlightRecord| flown.lock().unwrap().push(f.index);
    let observer = |_: &simrun_world::World, r: &simrun_harness::Route| {
        (r.index == 1).then(|| Box::new(Failing) as Box<dyn Observer>)
    };
    let make_method = simrun_methods::factory("depth255", None).unwrap().0;
    let make_renderer =
        || Ok::<_, simrun_camera::RenderError>(Box::new(CpuRenderer::new()) as Box<dyn Renderer>);
    let runner = Runner {
        suite: &suite,
        settings: &settings,
        threads: 1,
        make_method: &*make_method,
        make_renderer: &make_renderer,
        hooks: Hooks {
            on_flight: &on_flight,
            observer: &observer,
            ..Hooks::none()
        },
        batch: None,
    };
    let (err, finished) = runner.run_map("blocks", &cfg).unwrap_err();
    assert!(
        matches!(&err, RunError::Flight { index: 1, .. }),
        "the error names flight 1: {err}"
    );
    assert!(err.to_string().contains("fails on purpose"), "{err}");
    // On one thread the flights go in order: flight 0 finished, flight 1 failed, 2..12 never began.
    assert_eq!(*flown.lock().unwrap(), vec![0]);
    assert_eq!(
        finished.iter().map(|f| f.index).collect::<Vec<_>>(),
        vec![0]
    );
}

#[test]
fn a_stop_launches_no_new_flight_and_lets_those_in_the_air_finish() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let cfg = WorldConfig::load(&repo.join("worlds/blocks.toml")).unwrap();
    let mut suite = Suite::paper();
    suite.flights = 12;
    let settings = Settings::default();
    let stop = simrun_harness::Stop::new();
    let flown = Mutex::new(Vec::new());
    // The stop is asked as flight 2 ends (as Ctrl-C would be while it flies).
    let on_flight = |f: &FlightRecord| {
        flown.lock().unwrap().push(f.index);
        if f.index == 2 {
            stop.ask(2);
        }
    };
    let asked = || stop.asked();
    let make_method = simrun_methods::factory("depth255", None).unwrap().0;
    let make_renderer =
        || Ok::<_, simrun_camera::RenderError>(Box::new(CpuRenderer::new()) as Box<dyn Renderer>);
    let runner = Runner {
        suite: &suite,
        settings: &settings,
        threads: 1,
        make_method: &*make_method,
        make_renderer: &make_renderer,
        hooks: Hooks {
            on_flight: &on_flight,
            stop: &asked,
            ..Hooks::none()
        },
        batch: None,
    };
    let (err, finished) = runner.run_map("blocks", &cfg).unwrap_err();
    assert!(matches!(err, RunError::Stopped), "{err}");
    // On one thread: flights 0 to 2 finished (each reached the journal hook), 3..12 never began.
    assert_eq!(*flown.lock().unwrap(), vec![0, 1, 2]);
    assert_eq!(
        finished.iter().map(|f| f.index).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
    // A stop asked as the last flight ends launches nothing more: the run is whole.
    let late = simrun_harness::Stop::new();
    let ask_late = |f: &FlightRecord| {
        if f.index == 1 {
            late.ask(2);
        }
    };
    let asked_late = || late.asked();
    let whole = Runner {
        hooks: Hooks {
            on_flight: &ask_late,
            stop: &asked_late,
            ..Hooks::none()
        },
        ..runner
    };
    let run = whole.run_flights("blocks", &cfg, &[0, 1]).unwrap();
    assert_eq!(run.flights.len(), 2);
    assert!(late.asked());
}
