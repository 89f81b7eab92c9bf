//! # simrun-physics
//!
//! The quadcopter and everything that moves it: a rapier3d rigid body with the AirSim generic
//! quadrotor's parameters ([`QuadParams`]), four rotors with thrust `C_T rho n^2 D^4`, reaction torque
//! from `C_P`, first-order motor lag, linear and quadratic drag, a cascaded velocity / attitude / rate
//! controller ([`Controller`]) and collision detection against a [`simrun_world::World`].
//!
//! Collision detection is exact and swept: every physics step casts the drone's collider (a box around
//! frame and propellers) from its previous pose along its displacement against every obstacle and the
//! ground (rapier's broad-phase BVH with parry's shape casts), and tests the final pose for intersection.
//! Any contact, however brief, is reported with its time, position, speed and obstacle kind, so nothing
//! tunnels at any speed. The drone does not bounce off obstacles: a flight ends at its first contact.
//!
//! This crate knows worlds, not cameras, planners, depth methods or the harness.

mod controller;
mod params;

pub use controller::{Command, Controller, ControllerGains};
pub use params::QuadParams;

use glam::{Quat, Vec3};
use rapier3d::parry::query::{DefaultQueryDispatcher, ShapeCastOptions};
use rapier3d::parry::shape::Cuboid;
use rapier3d::prelude::*;
use simrun_world::{Kind, Shape, World};

/// The drone's kinematic state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DroneState {
    /// Simulation time (s).
    pub time: f64,
    pub position: Vec3,
    pub velocity: Vec3,
    /// Body to world rotation (body axes: `x` forward, `y` left, `z` up).
    pub rotation: Quat,
    /// Body-frame angular velocity (rad/s).
    pub body_rates: Vec3,
    /// Current thrust of each rotor (N).
    pub rotor_thrust: [f32; 4],
}

impl DroneState {
    /// Heading (rad from world `x`, counter-clockwise).
    pub fn yaw(&self) -> f32 {
        let f = self.rotation * Vec3::X;
        f.y.atan2(f.x)
    }
}

/// The first contact of the drone with anything.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub time: f64,
    /// Drone position at contact.
    pub position: Vec3,
    pub speed: f32,
    pub kind: Kind,
    /// Index of the obstacle in `World::obstacles`; `None` for the ground plane.
    pub obstacle: Option<usize>,
}

/// Physics failed (non-finite state) or was set up wrongly.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    #[error("physics produced a non-finite {what} at t = {time:.3} s (state: {state})")]
    NonFinite {
        what: &'static str,
        time: f64,
        state: String,
    },
    #[error("invalid physics setting: {0}")]
    Invalid(String),
    #[error("obstacle {index} ({kind}): cannot build its collider: {message}")]
    Collider {
        index: usize,
        kind: &'static str,
        message: String,
    },
}

/// Step rate of the physics (Hz) unless set otherwise.
pub const DEFAULT_PHYSICS_HZ: f32 = 400.0;

/// One drone in one world.
pub struct FlightSim {
    params: QuadParams,
    pub controller: Controller,
    command: Command,
    dt: f32,
    time: f64,
    motors: [f32; 4],
    drone_shape: Cuboid,
    // rapier
    gravity: Vector,
    integration: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    drone: RigidBodyHandle,
    kinds: Vec<Kind>,
    steps: u64,
}

/// `user_data` of the ground collider.
const GROUND_ID: u128 = u128::MAX;

impl FlightSim {
    /// A drone at rest at `start` with heading `yaw`, hovering, in `world`, stepped at `physics_hz`.
    pub fn new(
        world: &World,
        start: Vec3,
        yaw: f32,
        params: QuadParams,
        gains: ControllerGains,
        physics_hz: f32,
    ) -> Result<Self, PhysicsError> {
        if !(physics_hz.is_finite() && physics_hz >= 200.0) {
            return Err(PhysicsError::Invalid(format!(
                "physics rate must be at least 200 Hz, got {physics_hz}"
            )));
        }
        if !start.is_finite() {
            return Err(PhysicsError::Invalid(format!(
                "start {start} is not finite"
            )));
        }
        let dt = 1.0 / physics_hz;
        let mut colliders = ColliderSet::new();
        let mut bodies = RigidBodySet::new();
        // Static obstacles. Parry's cylinders and cones are along local y: turn them to our z.
        let y_to_z = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let mut kinds = Vec::with_capacity(world.obstacles.len());
        for (index, o) in world.obstacles.iter().enumerate() {
            let builder = match &o.shape {
                Shape::Cuboid { half_extents: h } => {
                    ColliderBuilder::cuboid(h.x, h.y, h.z).rotation(o.rotation.to_scaled_axis())
                }
                Shape::Cylinder {
                    radius,
                    half_height,
                } => ColliderBuilder::cylinder(*half_height, *radius)
                    .rotation((o.rotation * y_to_z).to_scaled_axis()),
                Shape::Cone {
                    radius,
                    half_height,
                } => ColliderBuilder::cone(*half_height, *radius)
                    .rotation((o.rotation * y_to_z).to_scaled_axis()),
                Shape::Sphere { radius } => ColliderBuilder::ball(*radius),
                Shape::Mesh(m) => {
                    let v = m.vertices.iter().map(|p| Vec3::from_array(*p)).collect();
                    ColliderBuilder::trimesh(v, m.triangles.clone())
                        .map_err(|e| PhysicsError::Collider {
                            index,
                            kind: o.kind.name(),
                            message: e.to_string(),
                        })?
                        .rotation(o.rotation.to_scaled_axis())
                }
            };
            colliders.insert(
                builder
                    .translation(o.position)
                    .user_data(index as u128)
                    .build(),
            );
            kinds.push(o.kind);
        }
        // The ground plane z = 0, as a thick slab.
        colliders.insert(
            ColliderBuilder::cuboid(1.0e4, 1.0e4, 10.0)
                .translation(Vec3::new(0.0, 0.0, -10.0))
                .user_data(GROUND_ID)
                .build(),
        );
        let inertia = Vec3::from_array(params.inertia());
        let body = RigidBodyBuilder::dynamic()
            .translation(start)
            .rotation(Quat::from_rotation_z(yaw).to_scaled_axis())
            .additional_mass_properties(MassProperties::new(Vec3::ZERO, params.mass, inertia))
            .can_sleep(false)
            .build();
        let drone = bodies.insert(body);
        let integration = IntegrationParameters {
            dt,
            ..Default::default()
        };
        let hover = params.mass * params.gravity / (4.0 * params.max_thrust());
        let mut sim = FlightSim {
            controller: Controller::new(&params, gains),
            command: Command::hover(yaw),
            dt,
            time: 0.0,
            motors: [hover; 4],
            drone_shape: Cuboid::new(Vec3::from_array(params.collider_half_extents)),
            gravity: Vec3::new(0.0, 0.0, -params.gravity),
            params,
            integration,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            drone,
            kinds,
            steps: 0,
        };
        // One empty update so that the broad phase knows every collider before the first query.
        sim.pipeline.step(
            Vec3::ZERO,
            &IntegrationParameters {
                dt: 0.0,
                ..Default::default()
            },
            &mut sim.islands,
            &mut sim.broad_phase,
            &mut sim.narrow_phase,
            &mut sim.bodies,
            &mut sim.colliders,
            &mut sim.impulse_joints,
            &mut sim.multibody_joints,
            &mut sim.soft_bodies,
            &mut sim.ccd,
            &(),
            &(),
        );
        Ok(sim)
    }

    pub fn params(&self) -> &QuadParams {
        &self.params
    }

    /// Physics time step (s).
    pub fn dt(&self) -> f32 {
        self.dt
    }

    /// Set the command the controller tracks from the next step on. A non-finite command is refused.
    pub fn set_command(&mut self, cmd: Command) -> Result<(), PhysicsError> {
        if !(cmd.velocity.is_finite() && cmd.yaw.is_finite()) {
            return Err(PhysicsError::NonFinite {
                what: "command",
                time: self.time,
                state: format!("{cmd:?}"),
            });
        }
        self.command = cmd;
        Ok(())
    }

    /// Give the drone a velocity directly (tests and scenario starts).
    pub fn set_velocity(&mut self, v: Vec3) {
        self.bodies[self.drone].set_linvel(v, true);
    }

    /// Override the controller: drive the motors with fixed control signals (tests).
    pub fn motors(&self) -> [f32; 4] {
        self.motors
    }

    pub fn state(&self) -> DroneState {
        let b = &self.bodies[self.drone];
        let rotation = *b.rotation();
        DroneState {
            time: self.time,
            position: b.translation(),
            velocity: b.linvel(),
            rotation,
            body_rates: rotation.inverse() * b.angvel(),
            rotor_thrust: self.motors.map(|m| m * self.params.max_thrust()),
        }
    }

    /// Advance one physics step under the controller. Returns the first contact, if any happened
    /// during the step.
    pub fn step(&mut self) -> Result<Option<Contact>, PhysicsError> {
        let s = self.state();
        let u =
            self.controller
                .update(&self.command, s.rotation, s.velocity, s.body_rates, self.dt);
        self.step_with_signals(u)
    }

    /// Advance one physics step with the given motor control signals in `[0, 1]` (the controller is
    /// bypassed). Returns the first contact during the step.
    pub fn step_with_signals(&mut self, u: [f32; 4]) -> Result<Option<Contact>, PhysicsError> {
        if !u.iter().all(|x| x.is_finite()) {
            return Err(PhysicsError::NonFinite {
                what: "motor signal",
                time: self.time,
                state: format!("{u:?}"),
            });
        }
        let p = &self.params;
        // First-order motor lag, exact for a constant input over the step.
        let alpha = 1.0 - (-self.dt / p.motor_time_constant).exp();
        for (m, ui) in self.motors.iter_mut().zip(u) {
            *m += alpha * (ui.clamp(0.0, 1.0) - *m);
        }
        let t_max = p.max_thrust();
        let k = p.max_torque() / t_max;
        let rotors = controller::rotor_positions(p.arm_length);
        let mut thrust = 0.0;
        let mut torque_b = Vec3::ZERO;
        for ((m, r), (_, spin)) in self.motors.iter().zip(rotors).zip(controller::ROTORS) {
            let t = m * t_max;
            thrust += t;
            torque_b += r.cross(Vec3::new(0.0, 0.0, t));
            torque_b.z -= spin * k * t;
        }
        let prev = *self.bodies[self.drone].position();
        {
            let b = &mut self.bodies[self.drone];
            let rot = *b.rotation();
            let v = b.linvel();
            let drag = -v * (p.linear_drag + p.quadratic_drag * v.length());
            let w = b.angvel();
            b.reset_forces(true);
            b.reset_torques(true);
            b.add_force(rot * Vec3::new(0.0, 0.0, thrust) + drag, true);
            b.add_torque(rot * torque_b - w * p.angular_drag, true);
        }
        self.pipeline.step(
            self.gravity,
            &self.integration,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
        self.steps += 1;
        self.time = self.steps as f64 * self.dt as f64;
        let s = self.state();
        for (what, ok) in [
            ("position", s.position.is_finite()),
            ("velocity", s.velocity.is_finite()),
            ("attitude", s.rotation.is_finite()),
            ("body rate", s.body_rates.is_finite()),
        ] {
            if !ok {
                return Err(PhysicsError::NonFinite {
                    what,
                    time: self.time,
                    state: format!("{s:?}"),
                });
            }
        }
        let now = *self.bodies[self.drone].position();
        Ok(self.sweep(&prev, &now, s.velocity.length()))
    }

    fn query(&self) -> QueryPipeline<'_> {
        self.broad_phase.as_query_pipeline(
            &DefaultQueryDispatcher,
            &self.bodies,
            &self.colliders,
            QueryFilter::default(),
        )
    }

    fn kind_of(&self, data: u128) -> (Kind, Option<usize>) {
        if data == GROUND_ID {
            (Kind::Ground, None)
        } else {
            (self.kinds[data as usize], Some(data as usize))
        }
    }

    /// Swept test of the collider from `prev` to `now` (translation), then an intersection test at
    /// `now` (catches contacts made by rotation alone).
    fn sweep(&self, prev: &Pose, now: &Pose, speed: f32) -> Option<Contact> {
        let q = self.query();
        let motion = now.translation - prev.translation;
        let opts = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: 0.0,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: false,
        };
        let t0 = self.time - self.dt as f64;
        if let Some((h, hit)) = q.cast_shape(prev, motion, &self.drone_shape, opts) {
            let (kind, obstacle) = self.kind_of(self.colliders[h].user_data);
            let toi = hit.time_of_impact.clamp(0.0, 1.0);
            return Some(Contact {
                time: t0 + (toi * self.dt) as f64,
                position: prev.translation + motion * toi,
                speed,
                kind,
                obstacle,
            });
        }
        q.intersect_shape(*now, &self.drone_shape)
            .next()
            .map(|(_, c)| {
                let (kind, obstacle) = self.kind_of(c.user_data);
                Contact {
                    time: self.time,
                    position: now.translation,
                    speed,
                    kind,
                    obstacle,
                }
            })
    }

    /// Distance from the drone's collider to the nearest obstacle or the ground (m), searched up to
    /// `max` metres (returns `max` when nothing is nearer).
    pub fn clearance(&self, max: f32) -> f32 {
        let q = self.query();
        let pose = *self.bodies[self.drone].position();
        let mut best = max.min(pose.translation.z - self.params.collider_half_extents[2]);
        let probe = Ball::new(max);
        for (_, c) in q.intersect_shape(pose, &probe) {
            if c.user_data == GROUND_ID {
                continue;
            }
            if let Ok(d) =
                rapier3d::parry::query::distance(&pose, &self.drone_shape, c.position(), c.shape())
            {
                best = best.min(d.distance);
            }
        }
        best.max(0.0)
    }
}
