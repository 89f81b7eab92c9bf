//! Cascaded flight controller after AirSim's SimpleFlight: velocity -> attitude -> body rates -> motor
//! mix. Input: a world-frame velocity and a yaw; output: four motor control signals in `[0, 1]`.

use crate::QuadParams;
use glam::{Mat3, Mat4, Quat, Vec3, Vec4};

/// What the planner asks for: a world-frame velocity (m/s) and a heading (rad, from world `x`,
/// counter-clockwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    pub velocity: Vec3,
    pub yaw: f32,
}

impl Command {
    pub fn hover(yaw: f32) -> Self {
        Command {
            velocity: Vec3::ZERO,
            yaw,
        }
    }
}

/// Controller gains and limits.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerGains {
    /// Velocity loop: proportional (1/s) and integral (1/s^2) gains.
    pub vel_p: Vec3,
    pub vel_i: Vec3,
    /// Largest horizontal speed the controller accepts (m/s); commands are clamped to it.
    pub max_speed: f32,
    pub max_vertical_speed: f32,
    /// Largest tilt from level (rad).
    pub max_tilt: f32,
    /// Attitude loop gain (1/s) and body-rate limits (rad/s).
    pub att_p: Vec3,
    pub max_rate: Vec3,
    /// Rate loop gain (1/s).
    pub rate_p: Vec3,
}

impl Default for ControllerGains {
    fn default() -> Self {
        ControllerGains {
            vel_p: Vec3::new(2.5, 2.5, 4.0),
            vel_i: Vec3::new(0.8, 0.8, 2.0),
            max_speed: 10.0,
            max_vertical_speed: 4.0,
            max_tilt: 35f32.to_radians(),
            att_p: Vec3::new(9.0, 9.0, 4.0),
            max_rate: Vec3::new(4.0, 4.0, 1.5),
            rate_p: Vec3::new(25.0, 25.0, 12.0),
        }
    }
}

/// The cascaded controller with its integrator state.
#[derive(Clone, Debug)]
pub struct Controller {
    pub gains: ControllerGains,
    vel_integral: Vec3,
    mixer_inv: Mat4,
    max_thrust: f32,
    mass: f32,
    gravity: f32,
    inertia: Vec3,
    linear_drag: f32,
    quadratic_drag: f32,
}

/// Rotor layout (X configuration): angle of each arm from body `x`, and spin (+1 counter-clockwise seen
/// from above). Diagonal rotors spin the same way.
pub(crate) const ROTORS: [(f32, f32); 4] = [
    (std::f32::consts::FRAC_PI_4, 1.0),        // front left
    (3.0 * std::f32::consts::FRAC_PI_4, -1.0), // rear left
    (5.0 * std::f32::consts::FRAC_PI_4, 1.0),  // rear right
    (7.0 * std::f32::consts::FRAC_PI_4, -1.0), // front right
];

/// Rotor positions in the body frame.
pub(crate) fn rotor_positions(arm: f32) -> [Vec3; 4] {
    ROTORS.map(|(a, _)| Vec3::new(arm * a.cos(), arm * a.sin(), 0.0))
}

/// The mixing matrix: rotor thrusts `t` -> (total thrust, body torques): `w = M t`.
pub(crate) fn mixer(p: &QuadParams) -> Mat4 {
    let k = p.max_torque() / p.max_thrust();
    let r = rotor_positions(p.arm_length);
    let col = |i: usize| Vec4::new(1.0, r[i].y, -r[i].x, -ROTORS[i].1 * k);
    Mat4::from_cols(col(0), col(1), col(2), col(3))
}

impl Controller {
    pub fn new(p: &QuadParams, gains: ControllerGains) -> Self {
        Controller {
            gains,
            vel_integral: Vec3::ZERO,
            mixer_inv: mixer(p).inverse(),
            max_thrust: p.max_thrust(),
            mass: p.mass,
            gravity: p.gravity,
            inertia: Vec3::from_array(p.inertia()),
            linear_drag: p.linear_drag,
            quadratic_drag: p.quadratic_drag,
        }
    }

    /// Clamp a velocity command to the controller's limits.
    pub fn limit(&self, v: Vec3) -> Vec3 {
        let h = v.truncate();
        let hs = h.length();
        let h = if hs > self.gains.max_speed {
            h * (self.gains.max_speed / hs)
        } else {
            h
        };
        h.extend(v.z.clamp(
            -self.gains.max_vertical_speed,
            self.gains.max_vertical_speed,
        ))
    }

    /// One control step of `dt` seconds: returns the motor control signals in `[0, 1]`.
    pub fn update(
        &mut self,
        cmd: &Command,
        rotation: Quat,
        velocity: Vec3,
        body_rates: Vec3,
        dt: f32,
    ) -> [f32; 4] {
        let g = &self.gains;
        // Velocity loop (world frame) -> desired acceleration, with drag feed-forward.
        let v_cmd = self.limit(cmd.velocity);
        let err = v_cmd - velocity;
        // Conditional integration (anti-windup): only near the set point, where drag and model errors
        // are what is left to remove.
        let near = err.abs().cmplt(Vec3::splat(0.5));
        let step = Vec3::select(near, err * dt, Vec3::ZERO);
        self.vel_integral = (self.vel_integral + step).clamp(Vec3::splat(-2.0), Vec3::splat(2.0));
        let drag = velocity * (self.linear_drag + self.quadratic_drag * velocity.length());
        let mut acc = g.vel_p * err + g.vel_i * self.vel_integral + drag / self.mass;
        // Tilt limit: horizontal acceleration at most g tan(max_tilt) for the current vertical demand.
        let vertical = (acc.z + self.gravity).max(0.2 * self.gravity);
        let max_h = vertical * g.max_tilt.tan();
        let h = acc.truncate();
        if h.length() > max_h {
            let s = max_h / h.length();
            acc.x *= s;
            acc.y *= s;
        }
        let force = self.mass * Vec3::new(acc.x, acc.y, vertical);

        // Attitude: body z along the force, body x towards the commanded yaw.
        let z_b = force.normalize();
        let x_c = Vec3::new(cmd.yaw.cos(), cmd.yaw.sin(), 0.0);
        let y_b = z_b.cross(x_c).normalize();
        let x_b = y_b.cross(z_b);
        let desired = Quat::from_mat3(&Mat3::from_cols(x_b, y_b, z_b));
        let mut q_err = rotation.inverse() * desired;
        if q_err.w < 0.0 {
            q_err = -q_err;
        }
        let (axis, angle) = q_err.to_axis_angle();
        let att_err = axis * angle;
        let rate_cmd = (g.att_p * att_err).clamp(-g.max_rate, g.max_rate);

        // Rate loop -> body torques, with gyroscopic compensation.
        let i = self.inertia;
        let torque = i * (g.rate_p * (rate_cmd - body_rates)) + body_rates.cross(i * body_rates);
        // Collective thrust: the force's component along the current body z.
        let thrust = force.dot(rotation * Vec3::Z).max(0.0);

        let t = self.mixer_inv * Vec4::new(thrust, torque.x, torque.y, torque.z);
        [t.x, t.y, t.z, t.w].map(|ti| (ti / self.max_thrust).clamp(0.0, 1.0))
    }

    /// Forget the integrator (e.g. at a new flight).
    pub fn reset(&mut self) {
        self.vel_integral = Vec3::ZERO;
    }
}
