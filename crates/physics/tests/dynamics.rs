//! The quadcopter against analytic answers.

use glam::Vec3;
use simrun_physics::{Command, ControllerGains, FlightSim, QuadParams};
use simrun_world::{Atmosphere, Material, World};

fn empty_world() -> World {
    World {
        name: "empty".into(),
        seed: 0,
        half_extent: 100.0,
        min_altitude: 2.0,
        max_altitude: 5.0,
        ground: Material::plain([100, 100, 100]),
        atmosphere: Atmosphere::default(),
        obstacles: vec![],
    }
}

fn sim(p: QuadParams, start: Vec3) -> FlightSim {
    FlightSim::new(
        &empty_world(),
        start,
        0.0,
        p,
        ControllerGains::default(),
        400.0,
    )
    .unwrap()
}

#[test]
fn airsim_rotor_constants() {
    let p = QuadParams::default();
    // C_T rho n^2 D^4 with n = 6396.667 / 60 rev/s.
    assert!((p.max_thrust() - 4.179).abs() < 0.01, "{}", p.max_thrust());
    assert!(
        (p.max_torque() - 0.0555).abs() < 0.001,
        "{}",
        p.max_torque()
    );
}

#[test]
fn hover_thrust_equals_weight_within_one_percent() {
    let p = QuadParams::default();
    let mg = p.mass * p.gravity;
    let mut s = sim(p, Vec3::new(0.0, 0.0, 10.0));
    s.set_command(Command::hover(0.0)).unwrap();
    let mut sum = 0.0;
    let mut n = 0;
    for i in 0..4000 {
        assert!(s.step().unwrap().is_none());
        if i >= 2000 {
            sum += s.state().rotor_thrust.iter().sum::<f32>();
            n += 1;
        }
    }
    let mean = sum / n as f32;
    assert!(
        (mean - mg).abs() < 0.01 * mg,
        "mean thrust {mean} vs m g {mg}"
    );
    let st = s.state();
    assert!(
        (st.position - Vec3::new(0.0, 0.0, 10.0)).length() < 0.05,
        "{:?}",
        st.position
    );
}

#[test]
fn free_fall_without_drag_matches_half_g_t_squared() {
    let p = QuadParams {
        linear_drag: 0.0,
        quadratic_drag: 0.0,
        motor_time_constant: 1e-6,
        ..Default::default()
    };
    let g = p.gravity;
    let mut s = sim(p, Vec3::new(0.0, 0.0, 50.0));
    let steps = 800; // 2 s at 400 Hz
    for _ in 0..steps {
        s.step_with_signals([0.0; 4]).unwrap();
    }
    let st = s.state();
    let t = st.time as f32;
    assert!((t - 2.0).abs() < 1e-6);
    let drop = 50.0 - st.position.z;
    let expect = 0.5 * g * t * t;
    assert!(
        (drop - expect).abs() < 0.01 * expect,
        "fell {drop} m, expected {expect}"
    );
    assert!(
        (st.velocity.z + g * t).abs() < 0.005 * g * t,
        "{:?}",
        st.velocity
    );
}

#[test]
fn free_fall_hits_the_ground_at_the_analytic_time() {
    let p = QuadParams {
        linear_drag: 0.0,
        quadratic_drag: 0.0,
        motor_time_constant: 1e-6,
        ..Default::default()
    };
    let (g, hz) = (p.gravity, p.collider_half_extents[2]);
    let mut s = sim(p, Vec3::new(0.0, 0.0, 20.0));
    let contact = loop {
        if let Some(c) = s.step_with_signals([0.0; 4]).unwrap() {
            break c;
        }
        assert!(s.state().time < 10.0);
    };
    let expect = (2.0 * (20.0 - hz) / g).sqrt() as f64;
    assert_eq!(contact.kind, simrun_world::Kind::Ground);
    assert!(
        (contact.time - expect).abs() < 0.01,
        "{} vs {expect}",
        contact.time
    );
}

#[test]
fn velocity_step_settles() {
    let mut s = sim(QuadParams::default(), Vec3::new(0.0, 0.0, 10.0));
    for _ in 0..400 {
        s.step().unwrap();
    }
    s.set_command(Command {
        velocity: Vec3::new(5.0, 0.0, 0.0),
        yaw: 0.0,
    })
    .unwrap();
    let mut settled_at = None;
    let mut max_alt_err: f32 = 0.0;
    for i in 0..2400 {
        s.step().unwrap();
        let st = s.state();
        max_alt_err = max_alt_err.max((st.position.z - 10.0).abs());
        let err = (st.velocity - Vec3::new(5.0, 0.0, 0.0)).length();
        if err > 0.25 {
            settled_at = None;
        } else if settled_at.is_none() {
            settled_at = Some(i as f32 / 400.0);
        }
    }
    let t = settled_at.expect("never settled within 5 % of 5 m/s");
    assert!(t < 3.0, "settling time {t} s");
    assert!(max_alt_err < 0.5, "altitude wandered {max_alt_err} m");
    let st = s.state();
    assert!((st.velocity.x - 5.0).abs() < 0.05 && st.velocity.y.abs() < 0.05);
}

#[test]
fn yaw_command_is_tracked() {
    let mut s = sim(QuadParams::default(), Vec3::new(0.0, 0.0, 10.0));
    s.set_command(Command::hover(1.2)).unwrap();
    for _ in 0..2000 {
        s.step().unwrap();
    }
    assert!((s.state().yaw() - 1.2).abs() < 0.02, "{}", s.state().yaw());
}

#[test]
fn top_speed_is_reached_and_clamped() {
    let mut s = sim(QuadParams::default(), Vec3::new(0.0, 0.0, 10.0));
    s.set_command(Command {
        velocity: Vec3::new(0.0, 30.0, 0.0),
        yaw: 0.0,
    })
    .unwrap();
    for _ in 0..4000 {
        s.step().unwrap();
    }
    let v = s.state().velocity;
    assert!((v.length() - 10.0).abs() < 0.2, "{v}");
}

#[test]
fn nan_command_is_a_clear_error_not_a_silent_state() {
    let mut s = sim(QuadParams::default(), Vec3::new(0.0, 0.0, 10.0));
    let e = s
        .set_command(Command {
            velocity: Vec3::new(f32::NAN, 0.0, 0.0),
            yaw: 0.0,
        })
        .unwrap_err();
    assert!(e.to_string().contains("non-finite command"), "{e}");
    let e = s.step_with_signals([0.5, f32::NAN, 0.5, 0.5]).unwrap_err();
    assert!(e.to_string().contains("non-finite motor signal"), "{e}");
}
