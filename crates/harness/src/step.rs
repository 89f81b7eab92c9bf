//! The step API of one flight, split as Gymnasium splits an environment from its agent and rapier
//! splits its pipeline into stages:
//!
//! - [`Flight`] is the environment: physics, the camera and the rules that end a flight.
//!   [`Flight::reset`] places the drone at the route's start and renders the first [`Observation`];
//!   [`Flight::step`] takes a [`Command`], runs one control period of physics (commands take effect
//!   after the settings' latency, so the flight keeps a queue of commands in flight), checks the
//!   goal and the time limit, and renders the next observation. It returns the [`Event`] that
//!   ended the flight, or [`Event::None`].
//! - [`Pilot`] is the agent of the paper: a depth method, the planner, and the rule that turns a
//!   planner decision into a velocity command under the suite's altitude mode.
//!
//! [`crate::flight::fly`] is the loop `observation -> pilot -> flight.step`. Another agent (a Python
//! policy, a different planner) can drive a [`Flight`] directly with its own commands.

use crate::suite::{AltitudeMode, Route, Suite, splitmix64};
use crate::types::{CollisionInfo, FlightError, FlightRecord, Outcome, Settings, Timing};
use glam::{Vec2, Vec3};
use simrun_camera::{CameraPose, Frame, Intrinsics, Renderer, Scene};
use simrun_methods::DepthMethod;
use simrun_physics::{Command, ControllerGains, DroneState, FlightSim, QuadParams};
use simrun_planner::{Clearance, Decision, Motion, Planner, Primitives};
use simrun_world::World;
use std::collections::VecDeque;
use std::time::Instant;

/// What the drone senses at a control tick: its state, the camera's pose and the rendered frame.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'f> {
    pub state: DroneState,
    pub pose: CameraPose,
    pub frame: &'f Frame,
}

/// What a step ended with.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Still flying.
    None,
    /// The drone touched an obstacle or the ground.
    Collision(CollisionInfo),
    /// Within the suite's reach radius of the goal (horizontally).
    Reached,
    /// The route's time limit passed.
    Timeout,
}

impl Event {
    pub fn is_none(&self) -> bool {
        matches!(self, Event::None)
    }
}

/// The camera's offset from the drone's centre, in the body frame.
const NOSE: Vec3 = Vec3::new(0.15, 0.0, 0.0);

/// One flight: physics, camera and the end rules (the environment).
pub struct Flight<'a> {
    sim: FlightSim,
    scene: &'a Scene,
    renderer: &'a mut dyn Renderer,
    frame: &'a mut Frame,
    k: Intrinsics,
    want_rgb: bool,
    per_tick: usize,
    latency: f64,
    pending: VecDeque<(f64, Command)>,
    goal: Vec3,
    reach_radius: f32,
    timeout: f64,
    rec: FlightRecord,
    last: Vec3,
    timing: Timing,
    event: Event,
    stopped: bool,
    state: DroneState,
    pose: CameraPose,
}

impl<'a> Flight<'a> {
    /// Place the drone at `route`'s start, facing the goal, and render the first observation.
    /// `want_rgb`: render colour as well as depth. Without the suite's canopy, the physics gets the
    /// world without tree crowns (the camera still sees them).
    #[allow(clippy::too_many_arguments)]
    pub fn reset(
        world: &World,
        scene: &'a Scene,
        route: &Route,
        settings: &Settings,
        suite: &Suite,
        renderer: &'a mut dyn Renderer,
        frame: &'a mut Frame,
        want_rgb: bool,
    ) -> Result<Flight<'a>, FlightError> {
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
        let k = Intrinsics::from_hfov(
            settings.camera_width,
            settings.camera_height,
            settings.camera_hfov_deg,
        );
        let start = Vec3::from_array(route.start);
        let to_goal = (Vec3::from_array(route.goal) - start).truncate();
        let yaw0 = to_goal.y.atan2(to_goal.x);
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
        let sim = FlightSim::new(
            physical,
            start,
            yaw0,
            QuadParams::default(),
            ControllerGains::default(),
            settings.physics_hz,
        )?;
        let state = sim.state();
        let mut flight = Flight {
            sim,
            scene,
            renderer,
            frame,
            k,
            want_rgb,
            per_tick: per_tick.round() as usize,
            latency: settings.latency as f64,
            pending: VecDeque::new(),
            goal: Vec3::from_array(route.goal),
            reach_radius: suite.reach_radius,
            timeout: route.timeout as f64,
            rec: FlightRecord {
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
                completion: None,
            },
            last: start,
            timing: Timing::default(),
            event: Event::None,
            stopped: false,
            pose: CameraPose {
                position: state.position + state.rotation * NOSE,
                rotation: state.rotation,
            },
            state,
        };
        flight.arrive()?;
        Ok(flight)
    }

    /// The camera's intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }

    /// The latest observation (after the last [`Flight::step`], or [`Flight::reset`]). Once the flight
    /// has ended it is the last frame flown, not rendered again.
    pub fn observation(&self) -> Observation<'_> {
        Observation {
            state: self.state,
            pose: self.pose,
            frame: self.frame,
        }
    }

    /// How the flight stands: [`Event::None`] while it flies.
    pub fn event(&self) -> &Event {
        &self.event
    }

    /// Count a pilot decision in the flight record (its `decisions` and `avoidance_decisions`).
    pub fn count_decision(&mut self, d: &Decision) {
        self.rec.decisions += 1;
        if !d.centre {
            self.rec.avoidance_decisions += 1;
        }
    }

    /// End the flight here with outcome [`Outcome::Stopped`] (an observer has seen enough).
    pub fn stop(&mut self) {
        self.stopped = true;
    }

    /// Apply `cmd` (after the latency) and run one control period of physics; then check the end
    /// rules and render the next observation. Stepping an ended flight is an error.
    pub fn step(&mut self, cmd: Command) -> Result<Event, FlightError> {
        if !self.event.is_none() || self.stopped {
            return Err(FlightError::Settings(
                "step called on a flight that has ended".into(),
            ));
        }
        self.pending
            .push_back((self.state.time + self.latency, cmd));
        let t4 = Instant::now();
        for _ in 0..self.per_tick {
            let now = self.sim.state().time;
            while let Some(&(when, c)) = self.pending.front() {
                if when <= now + 1e-9 {
                    self.sim.set_command(c)?;
                    self.pending.pop_front();
                } else {
                    break;
                }
            }
            let contact = self.sim.step()?;
            self.timing.physics_steps += 1;
            if let Some(c) = contact {
                let info = CollisionInfo {
                    time: c.time,
                    position: c.position.to_array(),
                    speed: c.speed,
                    kind: c.kind.name().into(),
                };
                self.rec.outcome = Outcome::Collision;
                self.rec.collision = Some(info.clone());
                self.rec.path_length += c.position.distance(self.last);
                self.rec.time = c.time;
                self.rec.min_clearance = 0.0;
                self.timing.physics_s += t4.elapsed().as_secs_f64();
                self.event = Event::Collision(info);
                return Ok(self.event.clone());
            }
        }
        self.timing.physics_s += t4.elapsed().as_secs_f64();
        self.arrive()?;
        Ok(self.event.clone())
    }

    /// At a control tick: account the path, check the goal and the time limit, and render.
    fn arrive(&mut self) -> Result<(), FlightError> {
        let s = self.sim.state();
        self.state = s;
        let t_other = Instant::now();
        self.rec.path_length += s.position.distance(self.last);
        self.last = s.position;
        self.rec.min_clearance = self.rec.min_clearance.min(self.sim.clearance(20.0));
        if (self.goal - s.position).truncate().length() < self.reach_radius {
            self.rec.outcome = Outcome::Reached;
            self.event = Event::Reached;
            return Ok(());
        }
        if s.time >= self.timeout {
            self.rec.outcome = Outcome::Timeout;
            self.event = Event::Timeout;
            return Ok(());
        }
        self.timing.other_s += t_other.elapsed().as_secs_f64();
        self.pose = CameraPose {
            position: s.position + s.rotation * NOSE,
            rotation: s.rotation,
        };
        let t0 = Instant::now();
        self.renderer
            .render(self.scene, &self.k, &self.pose, self.want_rgb, self.frame)?;
        self.timing.render_s += t0.elapsed().as_secs_f64();
        self.timing.ticks += 1;
        Ok(())
    }

    /// The flight's record and its wall-clock cost (render, physics and bookkeeping; the pilot keeps
    /// its own).
    pub fn finish(mut self) -> (FlightRecord, Timing) {
        if self.stopped {
            self.rec.outcome = Outcome::Stopped;
        }
        if self.rec.outcome != Outcome::Collision {
            self.rec.time = self.sim.state().time;
        }
        if self.rec.min_clearance.is_infinite() {
            self.rec.min_clearance = 20.0;
        }
        let end = match &self.rec.collision {
            Some(c) => Vec3::from_array(c.position),
            None => self.sim.state().position,
        };
        self.rec.completion = Some(if self.rec.outcome == Outcome::Reached {
            1.0
        } else {
            completion(Vec3::from_array(self.rec.start), self.goal, end)
        });
        (self.rec, self.timing)
    }
}

/// The fraction of the horizontal start-goal distance closed at `end`, 0 to 1.
pub fn completion(start: Vec3, goal: Vec3, end: Vec3) -> f32 {
    let total = (goal - start).truncate().length();
    if total <= 0.0 {
        return 1.0;
    }
    (1.0 - (goal - end).truncate().length() / total).clamp(0.0, 1.0)
}

/// The clearance rule's constants for a flight with these settings, from the physics crate's
/// quadrotor and controller (see the planner crate's doc):
/// - deceleration `g tan(max tilt)`, the largest horizontal acceleration the attitude limit allows,
///   and the velocity loop's gain, below whose saturation the drone brakes exponentially;
/// - reaction time: one control period, the method's latency, and the time to tilt into the brake
///   at the body-rate limit;
/// - radius: half the collider's horizontal diagonal; margin 1 m; slowest speed 0.5 m/s;
/// - lookahead: the time to turn 90 degrees at the yaw-rate limit;
/// - near distance: the 5th percentile of a section's corridor.
pub fn clearance_constants(settings: &Settings) -> Clearance {
    let p = QuadParams::default();
    let g = ControllerGains::default();
    let [hx, hy, _] = p.collider_half_extents;
    Clearance {
        percentile: 0.05,
        deceleration: p.gravity * g.max_tilt.tan(),
        velocity_gain: g.vel_p.x,
        reaction: 1.0 / settings.control_hz + settings.latency + g.max_tilt / g.max_rate.x,
        radius: hx.hypot(hy),
        margin: 1.0,
        min_speed: 0.5,
        lookahead: std::f32::consts::FRAC_PI_2 / g.max_rate.z,
    }
}

/// The primitives rule's constants for a flight with these settings, from the physics crate's
/// quadrotor and controller, as [`clearance_constants`]' are (the same deceleration, gain,
/// reaction time, radius and margin), and:
/// - the vertical velocity loop's gain, a vertical acceleration of 5 m/s^2 (half of g, well inside
///   the thrust's reach) and climbing primitives of 1 and 2 m/s (`climb` 1);
/// - the velocity controller's speed limit;
/// - the collider's vertical half-extent, with a vertical margin of 0.5 m;
/// - a horizon of the clearance rule's lookahead (the time to turn 90 degrees);
/// - a memory of 2 s of frames.
pub fn primitives_constants(settings: &Settings) -> Primitives {
    let c = clearance_constants(settings);
    let p = QuadParams::default();
    let g = ControllerGains::default();
    Primitives {
        deceleration: c.deceleration,
        velocity_gain: c.velocity_gain,
        vertical_gain: g.vel_p.z,
        vertical_acceleration: 5.0,
        climb: 1.0,
        max_speed: g.max_speed,
        reaction: c.reaction,
        radius: c.radius,
        half_height: p.collider_half_extents[2],
        margin: c.margin,
        vertical_margin: 0.5,
        horizon: c.lookahead,
        memory: (2.0 * settings.control_hz).round().max(1.0) as usize,
    }
}

/// The primitives pilot's yaw command when it turns stopped (rad ahead of the present yaw); flying,
/// its yaw command is at most twice this ahead of the present yaw. A larger one saturates the
/// rotors' mix, which costs thrust, and the drone sinks.
pub const MOTION_TURN: f32 = 0.25;

/// The primitives pilot, stopped, turns only below this horizontal speed (m/s).
pub const TURN_BELOW: f32 = 1.0;

/// The primitives rule plans no path below this height (m): the routes fly at 2 m and more, and
/// the ground below the drone leaves the camera's view.
pub const FLOOR_M: f32 = 1.5;

/// The clearance pilot leaves an obstacle's boundary once it is this much nearer the goal
/// (horizontally) than where the obstacle stopped it (m).
pub const LEAVE_M: f32 = 1.0;

/// The clearance pilot following an obstacle's boundary (see [`Pilot::act`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Follow {
    /// The way it turns when blocked: +1 left (the obstacle then on its right), -1 right.
    side: f32,
    /// Its horizontal distance to the goal when the obstacle stopped it (m).
    hit: f32,
}

/// The paper's agent: a depth method, the planner, and the rule from a planner decision to a velocity
/// command.
pub struct Pilot<'a> {
    method: &'a mut dyn DepthMethod,
    planner: &'a mut Planner,
    estimate: &'a mut Vec<f32>,
    steering: Steering,
    /// The clearance rule's memory: the obstacle boundary it follows, if any.
    follow: Option<Follow>,
    /// Wall-clock cost of the method and the planner.
    pub timing: Timing,
}

/// The rule from a planner decision to a velocity command, under the suite's altitude mode: the
/// paper's pilot uses it, and so can any agent that chooses sections itself.
#[derive(Clone, Debug)]
pub struct Steering {
    k: Intrinsics,
    goal: Vec3,
    altitude: f32,
    ceiling: f32,
    cruise_speed: f32,
    mode: AltitudeMode,
    clearance: Option<Clearance>,
    /// The rule plans motion (the primitives rule): it gets the flight's [`Motion`].
    motion: bool,
    /// The clearance rule's per-pixel rays (camera frame, planar depth 1).
    rays: Vec<[f32; 3]>,
}

impl<'a> Pilot<'a> {
    /// A pilot for `route`. The method starts a new flight: its per-flight state (a flow method's
    /// previous frame, a degradation's noise stream) starts afresh from the flight's own seed, so
    /// that a flight never depends on which flight the same worker flew before it.
    pub fn new(
        route: &Route,
        settings: &Settings,
        suite: &Suite,
        method: &'a mut dyn DepthMethod,
        planner: &'a mut Planner,
        estimate: &'a mut Vec<f32>,
    ) -> Pilot<'a> {
        method.begin_flight(splitmix64(route.world_seed ^ 0x6d65_7468_6f64));
        planner.begin_flight();
        Pilot {
            method,
            planner,
            estimate,
            steering: Steering::new(route, settings, suite),
            follow: None,
            timing: Timing::default(),
        }
    }

    /// The depth method.
    pub fn method(&self) -> &dyn DepthMethod {
        &*self.method
    }

    /// The planner's image of the last [`Pilot::act`] (the method's estimate).
    pub fn estimate(&self) -> &[f32] {
        self.estimate
    }

    /// Estimate depth from the observation's frame, let the planner decide, and turn the decision
    /// into a command.
    pub fn act(&mut self, obs: Observation) -> Result<(Command, Decision), FlightError> {
        let t1 = Instant::now();
        self.method.estimate(obs.frame, self.estimate)?;
        let t2 = Instant::now();
        let preferred = self.steering.goal_directed().then(|| {
            if self.steering.motion {
                // The primitives rule finds its own way to the goal (its guide).
                (self.steering.goal - obs.state.position).normalize_or(Vec3::X)
            } else {
                self.preferred(&obs)
            }
        });
        let k = &self.steering.k;
        let mut d = if let Some(preferred) = preferred {
            let sections = self
                .steering
                .sections(&obs, preferred, &self.planner.config);
            let view = simrun_planner::View {
                rays: &self.steering.rays,
                sections: &sections,
            };
            let cruise = self.steering.cruise_speed;
            if self.steering.motion {
                let motion = self.steering.motion(&obs, preferred);
                self.planner.decide_moving(
                    self.estimate,
                    k.width,
                    k.height,
                    (&view, cruise),
                    &motion,
                )
            } else {
                self.planner
                    .decide_toward(self.estimate, k.width, k.height, &view, cruise)
            }
        } else {
            self.planner.decide(self.estimate, k.width, k.height)
        };
        if self.method.flies_straight() {
            d.centre = true;
            d.hover = false;
            d.near = None;
            d.velocity = None;
        }
        let t3 = Instant::now();
        self.timing.method_s += (t2 - t1).as_secs_f64();
        self.timing.planner_s += (t3 - t2).as_secs_f64();
        let mut cmd = self.command(&obs, &d);
        if self.steering.motion && !d.hover {
            // The primitives rule turns towards its guide's way when it stops, the same way
            // for as long as it stays stopped.
            self.follow = None;
        }
        if self.steering.goal_directed() && d.near.is_some() && d.hover {
            // Nothing open: stop and turn, always the same way while following one boundary.
            let s = &obs.state;
            let to_goal = (self.steering.goal - s.position).truncate();
            // The primitives rule turns gentler, and only once it has about stopped: a hard yaw
            // while braking saturates the rotors' mix, and the drone sinks.
            let turn = if !self.steering.motion {
                0.5
            } else if s.velocity.truncate().length() > TURN_BELOW {
                0.0
            } else {
                MOTION_TURN
            };
            let toward = match self.planner.guided() {
                Some(g) if self.steering.motion => Vec2::new(g[0], g[1]),
                _ => to_goal,
            };
            let follow = *self.follow.get_or_insert_with(|| Follow {
                side: if wrap(toward.y.atan2(toward.x) - s.yaw()) >= 0.0 {
                    1.0
                } else {
                    -1.0
                },
                hit: to_goal.length(),
            });
            cmd = Command {
                velocity: Vec3::ZERO,
                yaw: s.yaw() + turn * follow.side,
            };
        }
        Ok((cmd, d))
    }

    /// The direction the clearance rule prefers. Towards the goal, until an obstacle stops the
    /// drone (no section open). From then on it follows the obstacle's boundary, as the Bug
    /// algorithms do: it prefers the direction square to its heading on the obstacle's side (the
    /// open section nearest the obstacle: the obstacle kept beside it at the clearance the rule
    /// keeps), turning the same way whenever it is blocked again, until it is [`LEAVE_M`] nearer
    /// the goal than where it was stopped; then the goal again. So it leaves a dead end along its
    /// walls instead of turning straight back into it.
    fn preferred(&mut self, obs: &Observation) -> Vec3 {
        let s = &obs.state;
        let to_goal = self.steering.goal - s.position;
        if let Some(f) = self.follow
            && to_goal.truncate().length() < f.hit - LEAVE_M
        {
            self.follow = None;
        }
        match self.follow {
            Some(f) => {
                let yaw = s.yaw() - f.side * std::f32::consts::FRAC_PI_2;
                Vec3::new(yaw.cos(), yaw.sin(), 0.0)
            }
            None => to_goal.normalize_or(Vec3::X),
        }
    }

    /// The velocity command of decision `d` at observation `obs`.
    pub fn command(&self, obs: &Observation, d: &Decision) -> Command {
        self.steering.command(obs, d)
    }
}

impl Steering {
    /// The steering of `route`'s flight.
    pub fn new(route: &Route, settings: &Settings, suite: &Suite) -> Steering {
        Steering {
            k: Intrinsics::from_hfov(
                settings.camera_width,
                settings.camera_height,
                settings.camera_hfov_deg,
            ),
            goal: Vec3::from_array(route.goal),
            altitude: route.altitude,
            ceiling: route.altitude + settings.altitude_band,
            cruise_speed: suite.cruise_speed,
            mode: suite.altitude_mode,
            clearance: settings.planner.rule.clearance(),
            motion: settings.planner.rule.plans_motion(),
            rays: Vec::new(),
        }
        .with_rays()
    }

    /// Whether the rule flies towards a preferred direction (the goal, or along an obstacle's
    /// boundary; see [`Pilot::act`]): the clearance and primitives rules.
    fn goal_directed(&self) -> bool {
        self.clearance.is_some() || self.motion
    }

    /// The flight's motion for a rule that plans it: the camera's pose, the drone's velocity,
    /// `preferred`, and the altitude limits of the suite's mode (under `hold` no climbing, under
    /// `ceiling` the route's ceiling; never below [`FLOOR_M`]).
    pub fn motion(&self, obs: &Observation, preferred: Vec3) -> Motion {
        let q = obs.pose.rotation;
        Motion {
            position: obs.pose.position.to_array(),
            rotation: [
                (q * Vec3::X).to_array(),
                (q * Vec3::Y).to_array(),
                (q * Vec3::Z).to_array(),
            ],
            velocity: obs.state.velocity.to_array(),
            preferred: preferred.to_array(),
            goal: Some(self.goal.to_array()),
            vertical: self.mode != AltitudeMode::Hold,
            hold_altitude: self.altitude,
            ceiling: if self.mode == AltitudeMode::Ceiling {
                self.ceiling
            } else {
                f32::INFINITY
            },
            floor: FLOOR_M,
            pinhole: [self.k.fx, self.k.cx, self.k.cy],
        }
    }

    fn with_rays(mut self) -> Self {
        if self.goal_directed() {
            let (w, h) = (self.k.width, self.k.height);
            self.rays = (0..w * h)
                .map(|i| {
                    self.k
                        .ray((i % w) as f32 + 0.5, (i / w) as f32 + 0.5)
                        .to_array()
                })
                .collect();
        }
        self
    }

    /// The clearance rule's view of each section (`row * cols + col`): the direction the drone
    /// would fly along it (its centre pixel's ray, made level under `hold`), in the camera frame,
    /// and its cost, the angle between that direction in the world and `preferred`. Under `hold`
    /// only the sections that hold the horizontal through the camera are candidates (all, should the
    /// drone be tilted so far that none does).
    pub fn sections(
        &self,
        obs: &Observation,
        preferred: Vec3,
        cfg: &simrun_planner::PlannerConfig,
    ) -> Vec<simrun_planner::SectionEntry> {
        let (w, h) = (self.k.width, self.k.height);
        let q = obs.pose.rotation;
        let world = |u: f32, v: f32| (q * self.k.ray(u, v)).normalize();
        let mut out = vec![(f32::INFINITY, [1.0, 0.0, 0.0]); cfg.rows * cfg.cols];
        let mut any = false;
        for pass in 0..2 {
            for row in 0..cfg.rows {
                for col in 0..cfg.cols {
                    let r = cfg.section(row, col, w, h);
                    let u = (r.x0 + r.x1) as f32 * 0.5;
                    let mut dir = world(u, (r.y0 + r.y1) as f32 * 0.5);
                    if self.mode == AltitudeMode::Hold {
                        if pass == 0 {
                            let (top, bottom) = (world(u, r.y0 as f32), world(u, r.y1 as f32));
                            if !(top.z >= 0.0 && bottom.z <= 0.0) {
                                continue;
                            }
                        }
                        dir = dir.with_z(0.0).normalize_or(dir);
                    }
                    let cost = dir.dot(preferred).clamp(-1.0, 1.0).acos();
                    out[row * cfg.cols + col] = (cost, (q.inverse() * dir).to_array());
                    any = true;
                }
            }
            if any || self.mode != AltitudeMode::Hold {
                break;
            }
        }
        out
    }

    /// The velocity command of decision `d` at observation `obs`: the centre section flies at the
    /// goal at cruise speed; another flies along its ray through the camera (horizontally only
    /// under `hold`, under the ceiling under `ceiling`); Perez's hover stops and turns.
    pub fn command(&self, obs: &Observation, d: &Decision) -> Command {
        let s = &obs.state;
        let horiz = (self.goal - s.position).truncate();
        let yaw_goal = horiz.y.atan2(horiz.x);
        if let Some(v) = d.velocity {
            return self.primitive_command(obs, d, Vec3::from_array(v));
        }
        if let (Some(c), Some(near)) = (self.clearance, d.near) {
            return self.clearance_command(obs, d, &c, near);
        }
        if d.hover {
            // Perez: no safe section; hover and turn to look for one.
            return Command {
                velocity: Vec3::ZERO,
                yaw: s.yaw() + 0.5,
            };
        }
        let hold_z = 0.5 * (self.altitude - s.position.z);
        let mut v = if d.centre {
            let dir = horiz.normalize_or(Vec2::X);
            (dir * self.cruise_speed).extend(hold_z)
        } else {
            let dir = (obs.pose.rotation * self.k.ray(d.u, d.v)).normalize();
            match self.mode {
                // Only the horizontal part of the direction; straight up or down means ahead.
                AltitudeMode::Hold => {
                    let ahead = (s.rotation * Vec3::X).truncate().normalize_or(Vec2::X);
                    (dir.truncate().normalize_or(ahead) * self.cruise_speed).extend(hold_z)
                }
                AltitudeMode::Ceiling | AltitudeMode::Free => dir * self.cruise_speed,
            }
        };
        if self.mode == AltitudeMode::Ceiling {
            // Geofence: never climb above the ceiling.
            v.z = v.z.min(self.ceiling - s.position.z);
        }
        v.z = v.z.clamp(-2.0, 2.0);
        Command {
            velocity: v,
            yaw: yaw_goal,
        }
    }

    /// The primitives rule's command: its velocity (under the ceiling under `ceiling`), facing
    /// where it flies; stop when it stops (the pilot adds the turn).
    fn primitive_command(&self, obs: &Observation, d: &Decision, mut v: Vec3) -> Command {
        let s = &obs.state;
        if d.hover {
            return Command::hover(s.yaw());
        }
        if self.mode == AltitudeMode::Ceiling {
            v.z = v.z.min(self.ceiling - s.position.z);
        }
        v.z = v.z.clamp(-2.0, 2.0);
        let flat = v.truncate();
        let yaw = if flat.length() > 0.1 {
            s.yaw()
                + wrap(flat.y.atan2(flat.x) - s.yaw()).clamp(-2.0 * MOTION_TURN, 2.0 * MOTION_TURN)
        } else {
            s.yaw()
        };
        Command { velocity: v, yaw }
    }

    /// The clearance rule's command: along the chosen section's ray (level under `hold`) at the
    /// fastest speed its near distance allows, facing where it flies; stop when nothing is open
    /// (the pilot adds the turn).
    fn clearance_command(
        &self,
        obs: &Observation,
        d: &Decision,
        c: &Clearance,
        near: f32,
    ) -> Command {
        let s = &obs.state;
        if d.hover {
            return Command::hover(s.yaw());
        }
        let speed = c.speed_for(near, self.cruise_speed);
        let hold_z = 0.5 * (self.altitude - s.position.z);
        let dir = (obs.pose.rotation * self.k.ray(d.u, d.v)).normalize();
        let ahead = (s.rotation * Vec3::X).truncate().normalize_or(Vec2::X);
        let flat = dir.truncate().normalize_or(ahead);
        let mut v = match self.mode {
            AltitudeMode::Hold => (flat * speed).extend(hold_z),
            AltitudeMode::Ceiling | AltitudeMode::Free => dir * speed,
        };
        if self.mode == AltitudeMode::Ceiling {
            v.z = v.z.min(self.ceiling - s.position.z);
        }
        v.z = v.z.clamp(-2.0, 2.0);
        Command {
            velocity: v,
            yaw: flat.y.atan2(flat.x),
        }
    }
}

/// An angle wrapped to (-pi, pi].
fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f32::consts::PI { r - t } else { r }
}
