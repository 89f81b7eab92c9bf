//! One closed-loop flight: render -> depth method -> planner -> velocity command -> physics, flown
//! with the step API of [`crate::step`].

use crate::step::{Flight, Pilot};
use crate::suite::{Route, Suite};
pub use crate::types::{
    CollisionInfo, FlightError, FlightRecord, ObserverError, Outcome, RendererKind, Settings,
    Timing,
};
use simrun_camera::{CameraPose, Frame, Renderer, Scene};
use simrun_methods::DepthMethod;
use simrun_physics::DroneState;
use simrun_planner::{Decision, Planner, PlannerConfig};
use simrun_world::World;

/// Per-thread tools a flight uses; reused across flights.
pub struct Tools {
    pub renderer: Box<dyn Renderer>,
    pub method: Box<dyn DepthMethod>,
    pub planner: Planner,
    frame: Frame,
    estimate: Vec<f32>,
}

impl Tools {
    pub fn new(
        renderer: Box<dyn Renderer>,
        method: Box<dyn DepthMethod>,
        planner: PlannerConfig,
    ) -> Self {
        Tools {
            renderer,
            method,
            planner: Planner::new(planner),
            frame: Frame::default(),
            estimate: Vec::new(),
        }
    }
}

/// Optional per-tick observer (recording, pictures): sees the drone, the frame, the estimate and the
/// decision of every control tick, then the flight's record.
pub trait Observer {
    fn tick(
        &mut self,
        state: &DroneState,
        pose: &CameraPose,
        frame: &Frame,
        estimate: &[f32],
        decision: &Decision,
    ) -> Result<(), ObserverError>;
    /// The flight has ended. An error fails the flight (and so the run), naming what went wrong.
    fn finish(&mut self, record: &FlightRecord) -> Result<(), ObserverError>;
    /// The optical flow the method used this tick (flow methods only), just before [`Observer::tick`].
    fn flow(&mut self, _flow: &simrun_methods::FlowField) {}
    /// The observation of a control tick, before the pilot acts on it (the method has not seen the
    /// frame yet); [`Observer::tick`] follows with the same tick. For observers that steer which
    /// method flies (a training dataset's takeover by the ideal camera).
    fn before(&mut self, _state: &DroneState, _pose: &CameraPose, _frame: &Frame) {}
    /// Whether the observer needs colour frames even when the method does not.
    fn wants_rgb(&self) -> bool {
        false
    }
    /// Whether the observer has seen enough: asked after each tick; `true` ends the flight there with
    /// outcome [`Outcome::Stopped`] (for observers that only collect frames, e.g. a training dataset).
    fn done(&self) -> bool {
        false
    }
}

/// Fly `route` in `world` (with its tessellated `scene`) until it reaches the goal, collides or times out.
///
/// The loop of the step API ([`crate::step`]): the [`Flight`] renders an observation, the [`Pilot`]
/// turns it into a command, the flight steps one control period of physics with it, until an
/// [`Event`] ends the flight.
pub fn fly(
    world: &World,
    scene: &Scene,
    route: &Route,
    settings: &Settings,
    suite: &Suite,
    tools: &mut Tools,
    mut observer: Option<&mut dyn Observer>,
) -> Result<(FlightRecord, Timing), FlightError> {
    let Tools {
        renderer,
        method,
        planner,
        frame,
        estimate,
    } = tools;
    let want_rgb = method.needs_rgb() || observer.as_ref().is_some_and(|o| o.wants_rgb());
    // A depth camera reads everything beyond its range alike: the renderer may skip objects beyond it
    // (exact for the method's output). Not while observing: recordings show the true depth.
    let limit = match (&observer, method.range()) {
        (None, Some(r)) => r,
        _ => f32::INFINITY,
    };
    renderer.set_depth_limit(limit);
    let mut flight = Flight::reset(
        world,
        scene,
        route,
        settings,
        suite,
        &mut **renderer,
        frame,
        want_rgb,
    )?;
    let mut pilot = Pilot::new(route, settings, suite, &mut **method, planner, estimate);
    while flight.event().is_none() {
        if let Some(o) = observer.as_deref_mut() {
            let obs = flight.observation();
            o.before(&obs.state, &obs.pose, obs.frame);
        }
        let (cmd, d) = pilot.act(flight.observation())?;
        if let Some(o) = observer.as_deref_mut() {
            if let Some(flow) = pilot.method().flow() {
                o.flow(flow);
            }
            let obs = flight.observation();
            o.tick(&obs.state, &obs.pose, obs.frame, pilot.estimate(), &d)?;
            if o.done() {
                flight.stop();
                break;
            }
        }
        flight.count_decision(&d);
        flight.step(cmd)?;
    }
    let (rec, mut timing) = flight.finish();
    timing.method_s += pilot.timing.method_s;
    timing.planner_s += pilot.timing.planner_s;
    Ok((rec, timing))
}
