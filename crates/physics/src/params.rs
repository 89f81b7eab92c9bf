//! The AirSim generic quadrotor's parameters and the derived rotor constants.

/// Physical parameters of the quadcopter. Defaults are AirSim's generic quadrotor
/// (`MultiRotorParams::setupFrameGenericQuad`): mass 1 kg, arm 0.2275 m, propeller 0.2286 m,
/// C_T 0.109919, C_P 0.040164, 6396.667 RPM, air density 1.225 kg/m^3.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadParams {
    pub mass: f32,
    pub arm_length: f32,
    pub propeller_diameter: f32,
    pub c_thrust: f32,
    pub c_power: f32,
    pub max_rpm: f32,
    pub air_density: f32,
    /// Mass of each motor (kg), placed at the arm's end; the rest is the central body box.
    pub motor_mass: f32,
    /// Central body box (m).
    pub body_size: [f32; 3],
    /// Collider half extents (m): the frame with its propellers, about 0.5 m across.
    pub collider_half_extents: [f32; 3],
    /// First-order motor lag time constant (s).
    pub motor_time_constant: f32,
    /// Linear drag (N per m/s) and quadratic drag (N per (m/s)^2).
    pub linear_drag: f32,
    pub quadratic_drag: f32,
    /// Angular drag (N m per rad/s).
    pub angular_drag: f32,
    pub gravity: f32,
}

impl Default for QuadParams {
    fn default() -> Self {
        QuadParams {
            mass: 1.0,
            arm_length: 0.2275,
            propeller_diameter: 0.2286,
            c_thrust: 0.109919,
            c_power: 0.040164,
            max_rpm: 6396.667,
            air_density: 1.225,
            motor_mass: 0.055,
            body_size: [0.18, 0.11, 0.04],
            collider_half_extents: [0.25, 0.25, 0.06],
            motor_time_constant: 0.005,
            linear_drag: 0.1,
            quadratic_drag: 0.02,
            angular_drag: 0.002,
            gravity: 9.81,
        }
    }
}

impl QuadParams {
    /// Revolutions per second at full throttle.
    pub fn max_rev_per_s(&self) -> f32 {
        self.max_rpm / 60.0
    }

    /// Thrust of one rotor at full throttle: `C_T rho n^2 D^4` (N).
    pub fn max_thrust(&self) -> f32 {
        let n = self.max_rev_per_s();
        self.c_thrust * self.air_density * n * n * self.propeller_diameter.powi(4)
    }

    /// Reaction torque of one rotor at full throttle: `C_P rho n^2 D^5 / (2 pi)` (N m).
    pub fn max_torque(&self) -> f32 {
        let n = self.max_rev_per_s();
        self.c_power * self.air_density * n * n * self.propeller_diameter.powi(5)
            / std::f32::consts::TAU
    }

    /// Principal moments of inertia: the body box plus four point-mass motors on the arms.
    pub fn inertia(&self) -> [f32; 3] {
        let body = self.mass - 4.0 * self.motor_mass;
        let [x, y, z] = self.body_size;
        let bx = body / 12.0 * (y * y + z * z);
        let by = body / 12.0 * (x * x + z * z);
        let bz = body / 12.0 * (x * x + y * y);
        // Motors at 45 degrees (X configuration): each is arm/sqrt(2) from both the x and y axes.
        let d2 = self.arm_length * self.arm_length * 0.5;
        let m = 4.0 * self.motor_mass;
        [bx + m * d2, by + m * d2, bz + m * 2.0 * d2]
    }
}
