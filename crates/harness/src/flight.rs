//! One closed-loop flight: render -> depth method -> planner -> velocity command -> physics.

use crate::suite::{AltitudeMode, Route, Suite, splitmix64};
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use simrun_camera::{CameraPose, Frame, Intrinsics, Renderer, Scene};
use simrun_methods::DepthMethod;
use simrun_physics::{Command, ControllerGains, DroneState, FlightSim, QuadParams};
use simrun_planner::{Decision, Planner, PlannerConfig};
use simrun_world::World;
use std::collections::VecDeque;
use std::time::Instant;

/// Simulator settings shared by every flight of a run (recorded in results).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub physics_hz: f32,
    pub control_hz: f32,
    /// Sim time from a frame to its command taking effect (s).
    pub latency: f32,
    /// Flight ceiling of [`AltitudeMode::Ceiling`]: the drone never climbs more than this many metres
    /// above its assigned altitude (a geofence). There is no floor: the ground is an obstacle the
    /// planner must avoid.
    pub altitude_band: f32,
    pub camera_width: usize,
    pub camera_height: usize,
    pub camera_hfov_deg: f32,
    pub planner: PlannerConfig,
    pub renderer: String,
    /// Test-only knob that makes the planner worse: every k-th decision is replaced by "straight to the
    /// goal" (0 = off). Exists so that tests can show the regression gate catches a worse planner.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub test_worsen_planner: u32,
}

fn is_zero(k: &u32) -> bool {
    *k == 0
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            physics_hz: 200.0,
            control_hz: 10.0,
            latency: 0.0,
            altitude_band: 3.0,
            camera_width: 256,
            camera_height: 256,
            camera_hfov_deg: 90.0,
            planner: PlannerConfig::default(),
            renderer: "cpu".into(),
            test_worsen_planner: 0,
        }
    }
}

/// How a flight ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Reached,
    Collision,
    Timeout,
    /// Cut short because its observer had seen enough ([`Observer::done`]); never happens in runs
    /// that measure collisions.
    Stopped,
}

/// The first contact of a collision flight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionInfo {
    pub time: f64,
    pub position: [f32; 3],
    pub speed: f32,
    pub kind: String,
}

/// Everything recorded about one flight. Deterministic: no wall-clock values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightRecord {
    pub index: usize,
    pub world_seed: u64,
    pub start: [f32; 3],
    pub goal: [f32; 3],
    pub altitude: f32,
    pub distance: f32,
    pub outcome: Outcome,
    /// Flight time (s).
    pub time: f64,
    pub path_length: f32,
    /// Smallest distance of the drone's collider to any obstacle or the ground, sampled every control
    /// tick and searched up to 20 m.
    pub min_clearance: f32,
    pub decisions: usize,
    /// Decisions that deviated from "straight to the goal".
    pub avoidance_decisions: usize,
    pub collision: Option<CollisionInfo>,
}

/// Wall-clock cost of a flight, by stage (not part of the deterministic record).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub render_s: f64,
    pub method_s: f64,
    pub planner_s: f64,
    pub physics_s: f64,
    pub other_s: f64,
    pub ticks: u64,
    pub physics_steps: u64,
}

impl Timing {
    pub fn add(&mut self, o: &Timing) {
        self.render_s += o.render_s;
        self.method_s += o.method_s;
        self.planner_s += o.planner_s;
        self.physics_s += o.physics_s;
        self.other_s += o.other_s;
        self.ticks += o.ticks;
        self.physics_steps += o.physics_steps;
    }
}

/// A flight could not be flown (not an outcome: a fault).
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    #[error(transparent)]
    Physics(#[from] simrun_physics::PhysicsError),
    #[error(transparent)]
    Render(#[from] simrun_camera::RenderError),
    #[error(transparent)]
    Method(#[from] simrun_methods::MethodError),
    #[error("invalid settings: {0}")]
    Settings(String),
}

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
    );
    fn finish(&mut self, record: &FlightRecord);
    /// The optical flow the method used this tick (flow methods only), just before [`Observer::tick`].
    fn flow(&mut self, _flow: &simrun_methods::FlowField) {}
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
pub fn fly(
    world: &World,
    scene: &Scene,
    route: &Route,
    settings: &Settings,
    suite: &Suite,
    tools: &mut Tools,
    mut observer: Option<&mut dyn Observer>,
) -> Result<(FlightRecord, Timing), FlightError> {
    let per_tick = settings.physics_hz / settings.control_hz;
    if (per_tick - per_tick.round()).abs() > 1e-4 || per_tick < 1.0 {
        return Err(FlightError::Settings(format!(
            "physics rate {} Hz must be a whole multiple of the control rate {} Hz",
            settings.physics_hz, settings.control_hz
        )));
    }
    if !(settings.latency.is_finite() && settings.latency >= 0.0) {
        return Err(FlightError::Settings(format!(
            "latency must be >= 0, got {} s",
            settings.latency
        )));
    }
    let per_tick = per_tick.round() as usize;
    let (cruise_speed, reach_radius) = (suite.cruise_speed, suite.reach_radius);
    let k = Intrinsics::from_hfov(
        settings.camera_width,
        settings.camera_height,
        settings.camera_hfov_deg,
    );
    let start = Vec3::from_array(route.start);
    let goal = Vec3::from_array(route.goal);
    let to_goal = (goal - start).truncate();
    let yaw0 = to_goal.y.atan2(to_goal.x);
    // Without a canopy only trunks collide: the physics gets the world without tree crowns (the
    // camera still sees them).
    let bare;
    let physical = if suite.canopy {
        world
    } else {
        bare = World {
            obstacles: world
                .obstacles
                .iter()
                .filter(|o| o.kind != simrun_world::Kind::Tree)
                .cloned()
                .collect(),
            name: world.name.clone(),
            ground: world.ground,
            atmosphere: world.atmosphere,
            ..*world
        };
        &bare
    };
    // Per-flight state of the method (a flow method's previous frame, a degradation's noise stream)
    // starts afresh from the flight's own seed, so that a flight never depends on which flight the
    // same worker flew before it.
    tools
        .method
        .begin_flight(splitmix64(route.world_seed ^ 0x6d65_7468_6f64));
    let mut sim = FlightSim::new(
        physical,
        start,
        yaw0,
        QuadParams::default(),
        ControllerGains::default(),
        settings.physics_hz,
    )?;
    // A depth camera reads everything beyond its range alike: the renderer may skip objects beyond it
    // (exact for the method's output). Not while observing: recordings show the true depth.
    let limit = match (&observer, tools.method.range()) {
        (None, Some(r)) => r,
        _ => f32::INFINITY,
    };
    tools.renderer.set_depth_limit(limit);
    let mut timing = Timing::default();
    let mut pending: VecDeque<(f64, Command)> = VecDeque::new();
    let ceiling = route.altitude + settings.altitude_band;
    let nose = Vec3::new(0.15, 0.0, 0.0);
    let mut rec = FlightRecord {
        index: route.index,
        world_seed: route.world_seed,
        start: route.start,
        goal: route.goal,
        altitude: route.altitude,
        distance: route.distance,
        outcome: Outcome::Timeout,
        time: 0.0,
        path_length: 0.0,
        min_clearance: f32::INFINITY,
        decisions: 0,
        avoidance_decisions: 0,
        collision: None,
    };
    let mut last = start;
    'flight: loop {
        let s = sim.state();
        let t_other = Instant::now();
        rec.path_length += s.position.distance(last);
        last = s.position;
        rec.min_clearance = rec.min_clearance.min(sim.clearance(20.0));
        if (goal - s.position).truncate().length() < reach_radius {
            rec.outcome = Outcome::Reached;
            break;
        }
        if s.time >= route.timeout as f64 {
            rec.outcome = Outcome::Timeout;
            break;
        }
        timing.other_s += t_other.elapsed().as_secs_f64();

        // Sense.
        let pose = CameraPose {
            position: s.position + s.rotation * nose,
            rotation: s.rotation,
        };
        let t0 = Instant::now();
        let method = &mut tools.method;
        let rgb = method.needs_rgb() || observer.as_ref().is_some_and(|o| o.wants_rgb());
        tools
            .renderer
            .render(scene, &k, &pose, rgb, &mut tools.frame)?;
        let t1 = Instant::now();
        method.estimate(&tools.frame, &mut tools.estimate)?;
        let t2 = Instant::now();
        let mut d = tools.planner.decide(&tools.estimate, k.width, k.height);
        let w = settings.test_worsen_planner as usize;
        if tools.method.flies_straight() || (w > 0 && rec.decisions.is_multiple_of(w)) {
            d.centre = true;
            d.hover = false;
        }
        let t3 = Instant::now();
        timing.render_s += (t1 - t0).as_secs_f64();
        timing.method_s += (t2 - t1).as_secs_f64();
        timing.planner_s += (t3 - t2).as_secs_f64();
        timing.ticks += 1;
        if let Some(o) = observer.as_deref_mut() {
            if let Some(flow) = tools.method.flow() {
                o.flow(flow);
            }
            o.tick(&s, &pose, &tools.frame, &tools.estimate, &d);
            if o.done() {
                rec.outcome = Outcome::Stopped;
                break;
            }
        }
        rec.decisions += 1;
        if !d.centre {
            rec.avoidance_decisions += 1;
        }

        // Decide the command.
        let horiz = (goal - s.position).truncate();
        let yaw_goal = horiz.y.atan2(horiz.x);
        let cmd = if d.hover {
            // Perez: no safe section; hover and turn to look for one.
            Command {
                velocity: Vec3::ZERO,
                yaw: s.yaw() + 0.5,
            }
        } else {
            let hold_z = 0.5 * (route.altitude - s.position.z);
            let mut v = if d.centre {
                let dir = horiz.normalize_or(Vec2::X);
                (dir * cruise_speed).extend(hold_z)
            } else {
                let dir = (pose.rotation * k.ray(d.u, d.v)).normalize();
                match suite.altitude_mode {
                    // Only the horizontal part of the direction; straight up or down means ahead.
                    AltitudeMode::Hold => {
                        let ahead = (s.rotation * Vec3::X).truncate().normalize_or(Vec2::X);
                        (dir.truncate().normalize_or(ahead) * cruise_speed).extend(hold_z)
                    }
                    AltitudeMode::Ceiling | AltitudeMode::Free => dir * cruise_speed,
                }
            };
            if suite.altitude_mode == AltitudeMode::Ceiling {
                // Geofence: never climb above the ceiling.
                v.z = v.z.min(ceiling - s.position.z);
            }
            v.z = v.z.clamp(-2.0, 2.0);
            Command {
                velocity: v,
                yaw: yaw_goal,
            }
        };
        pending.push_back((s.time + settings.latency as f64, cmd));

        // Act: one control period of physics.
        let t4 = Instant::now();
        for _ in 0..per_tick {
            let now = sim.state().time;
            while let Some(&(when, c)) = pending.front() {
                if when <= now + 1e-9 {
                    sim.set_command(c)?;
                    pending.pop_front();
                } else {
                    break;
                }
            }
            let contact = sim.step()?;
            timing.physics_steps += 1;
            if let Some(c) = contact {
                rec.outcome = Outcome::Collision;
                rec.collision = Some(CollisionInfo {
                    time: c.time,
                    position: c.position.to_array(),
                    speed: c.speed,
                    kind: c.kind.name().into(),
                });
                rec.path_length += c.position.distance(last);
                rec.time = c.time;
                rec.min_clearance = 0.0;
                timing.physics_s += t4.elapsed().as_secs_f64();
                break 'flight;
            }
        }
        timing.physics_s += t4.elapsed().as_secs_f64();
    }
    if rec.outcome != Outcome::Collision {
        rec.time = sim.state().time;
    }
    if rec.min_clearance.is_infinite() {
        rec.min_clearance = 20.0;
    }
    Ok((rec, timing))
}
