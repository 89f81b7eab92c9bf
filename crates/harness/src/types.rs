//! The types a flight is described and recorded by: its [`Settings`], its [`FlightRecord`] (the
//! [`Outcome`], [`CollisionInfo`], [`Timing`]) and its [`FlightError`]. Both ways of flying use them,
//! the loop of [`crate::flight`] and the step API of [`crate::step`]; this module imports neither.

use serde::{Deserialize, Serialize};
use simrun_methods::DepthUnits;
use simrun_planner::PlannerConfig;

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
    pub renderer: RendererKind,
    /// Where `latency` came from when it is the paper's inference time on one of its devices
    /// (`--latency-profile nano|xavier|rtx2070`); provenance only, absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_profile: Option<String>,
    /// What the planner's image is in: `native` (the paper's; left out of result files) or
    /// `metric`. The methods are built for it; the clearance rule needs `metric`.
    #[serde(default, skip_serializing_if = "DepthUnits::is_native")]
    pub depth_units: DepthUnits,
}

/// Which renderer a run's flights use (recorded in result files as `"cpu"` or `"wgpu"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RendererKind {
    /// The CPU z-buffer rasteriser (the default; what every committed result used).
    Cpu,
    /// The wgpu renderer (a GPU, or Mesa's lavapipe on the CPU).
    Wgpu,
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
            renderer: RendererKind::Cpu,
            latency_profile: None,
            depth_units: DepthUnits::Native,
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
    /// Route completion: the fraction of the start-goal distance (horizontal) closed when the
    /// flight ended, 0 to 1 (1 when it reached the goal). Absent in files written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completion: Option<f32>,
}

impl FlightRecord {
    /// Whether the flight succeeded: it reached the goal (a contact would have ended it first).
    pub fn succeeded(&self) -> bool {
        self.outcome == Outcome::Reached
    }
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
    #[error(transparent)]
    Observer(#[from] ObserverError),
    #[error("invalid settings: {0}")]
    Settings(String),
}

/// An observer could not do its work (a recording that cannot be written): the message says what and
/// where.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ObserverError(pub String);

impl ObserverError {
    pub fn new(message: impl std::fmt::Display) -> Self {
        ObserverError(message.to_string())
    }
}
