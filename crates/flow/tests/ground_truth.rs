//! Ground-truth flow from depth and poses, against motions with known flow.

use simrun_flow::{
    CameraPose, Farneback, FarnebackParams, FlowField, GrayImage, Pinhole, ground_truth_flow,
};

const K: Pinhole = Pinhole {
    fx: 128.0,
    fy: 128.0,
    cx: 128.0,
    cy: 128.0,
};
const W: usize = 256;
const H: usize = 256;

fn yaw(theta: f32) -> [[f32; 3]; 3] {
    // Rotation about the camera's y axis (down), world_from_camera.
    let (s, c) = theta.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn simulator_intrinsics_from_hfov() {
    let k = Pinhole::from_hfov(256, 256, std::f32::consts::FRAC_PI_2);
    assert!(close(k.fx, 128.0, 1e-4) && close(k.fy, 128.0, 1e-4));
    assert_eq!((k.cx, k.cy), (128.0, 128.0));
}

#[test]
fn lateral_translation_of_fronto_parallel_plane() {
    let z = 4.0f32;
    let depth = vec![z; W * H];
    let next = CameraPose {
        translation: [0.25, -0.1, 0.0],
        ..CameraPose::IDENTITY
    };
    let f = ground_truth_flow(&depth, W, H, &K, &CameraPose::IDENTITY, &next).unwrap();
    // The camera moves right/up, the scene moves left/down: u = -fx tx / z.
    let (eu, ev) = (-128.0 * 0.25 / z, 128.0 * 0.1 / z);
    for y in 0..H {
        for x in 0..W {
            let (u, v) = f.get(x, y);
            assert!(
                close(u, eu, 1e-4) && close(v, ev, 1e-4),
                "({x},{y}): {u} {v}"
            );
        }
    }
}

#[test]
fn forward_translation_expands_about_the_principal_point() {
    let z = 5.0f32;
    let tz = 1.0f32;
    let depth = vec![z; W * H];
    let next = CameraPose {
        translation: [0.0, 0.0, tz],
        ..CameraPose::IDENTITY
    };
    let f = ground_truth_flow(&depth, W, H, &K, &CameraPose::IDENTITY, &next).unwrap();
    let gain = z / (z - tz) - 1.0;
    for (x, y) in [(0, 0), (128, 128), (200, 31), (255, 255)] {
        let (u, v) = f.get(x, y);
        let (px, py) = (x as f32 + 0.5 - 128.0, y as f32 + 0.5 - 128.0);
        assert!(close(u, px * gain, 1e-3) && close(v, py * gain, 1e-3));
    }
    // The pixel whose centre is nearest the principal point barely moves.
    let (u, v) = f.get(128, 128);
    assert!(u.abs() < 0.2 && v.abs() < 0.2);
}

#[test]
fn pure_rotation_is_independent_of_depth_and_matches_the_homography() {
    let theta = 0.05f32;
    let next = CameraPose {
        rotation: yaw(theta),
        translation: [0.0; 3],
    };
    let near = vec![1.0f32; W * H];
    let sky = vec![f32::INFINITY; W * H];
    let a = ground_truth_flow(&near, W, H, &K, &CameraPose::IDENTITY, &next).unwrap();
    let b = ground_truth_flow(&sky, W, H, &K, &CameraPose::IDENTITY, &next).unwrap();
    for (p, q) in a.data.iter().zip(&b.data) {
        assert!(close(*p, *q, 1e-3));
    }
    // Homography K R^T K^-1 (R: next camera's axes in the previous frame).
    for (x, y) in [(0usize, 0usize), (128, 128), (17, 240), (250, 90)] {
        let (u0, v0) = (x as f64 + 0.5, y as f64 + 0.5);
        let d = [(u0 - 128.0) / 128.0, (v0 - 128.0) / 128.0, 1.0];
        let (s, c) = (f64::from(theta).sin(), f64::from(theta).cos());
        // R^T d for R = yaw(theta).
        let q = [c * d[0] - s * d[2], d[1], s * d[0] + c * d[2]];
        let (eu, ev) = (
            128.0 * q[0] / q[2] + 128.0 - u0,
            128.0 * q[1] / q[2] + 128.0 - v0,
        );
        let (u, v) = b.get(x, y);
        assert!(
            close(u, eu as f32, 1e-3) && close(v, ev as f32, 1e-3),
            "({x},{y}) got ({u},{v}) want ({eu},{ev})"
        );
    }
    // Yawing right (about +y, down) moves the image content left.
    assert!(b.get(128, 128).0 < -6.0);
}

#[test]
fn sky_ignores_translation_and_undefined_pixels_are_nan() {
    let mut depth = vec![f32::INFINITY; W * H];
    depth[0] = 0.0;
    depth[1] = -1.0;
    depth[2] = f32::NAN;
    depth[3] = 0.5; // will be behind the next camera
    let next = CameraPose {
        translation: [0.0, 0.0, 2.0],
        ..CameraPose::IDENTITY
    };
    let f = ground_truth_flow(&depth, W, H, &K, &CameraPose::IDENTITY, &next).unwrap();
    for i in 0..4 {
        assert!(
            f.data[2 * i].is_nan() && f.data[2 * i + 1].is_nan(),
            "pixel {i}"
        );
    }
    assert!(f.data[8..].iter().all(|v| v.abs() < 1e-5));
    assert!(ground_truth_flow(&depth[1..], W, H, &K, &next, &next).is_err());
}

#[test]
#[allow(clippy::needless_range_loop)]
fn poses_compose_in_world_coordinates() {
    // The same relative motion from a rotated and translated start pose
    // gives the same flow.
    let depth: Vec<f32> = (0..W * H).map(|i| 3.0 + (i % 7) as f32).collect();
    let rel = CameraPose {
        rotation: yaw(0.03),
        translation: [0.2, 0.05, 0.3],
    };
    let a = ground_truth_flow(&depth, W, H, &K, &CameraPose::IDENTITY, &rel).unwrap();
    let base = CameraPose {
        rotation: yaw(1.1),
        translation: [10.0, -3.0, 7.0],
    };
    // next = base * rel
    let mut r = [[0.0f32; 3]; 3];
    let mut t = base.translation;
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3)
                .map(|k| base.rotation[i][k] * rel.rotation[k][j])
                .sum();
        }
        t[i] += (0..3)
            .map(|k| base.rotation[i][k] * rel.translation[k])
            .sum::<f32>();
    }
    let next = CameraPose {
        rotation: r,
        translation: t,
    };
    let b = ground_truth_flow(&depth, W, H, &K, &base, &next).unwrap();
    for (p, q) in a.data.iter().zip(&b.data) {
        assert!(close(*p, *q, 2e-3), "{p} vs {q}");
    }
}

/// Renders a textured fronto-parallel plane at depth `z` seen from a camera
/// at lateral offset `(tx, ty)`.
fn render_plane(z: f32, tx: f32, ty: f32) -> GrayImage {
    // A few incommensurate waves, 10-40 px periods at this depth.
    let tex = |x: f32, y: f32| {
        128.0
            + 30.0 * (9.0 * x + 1.0).sin() * (7.3 * y).cos()
            + 25.0 * (13.1 * x - 11.7 * y).sin()
            + 20.0 * (17.9 * y + 5.3 * x + 2.0).cos()
            + 15.0 * (21.7 * x).sin() * (19.3 * y + 0.7).sin()
    };
    let data = (0..W * H)
        .map(|i| {
            let (u, v) = ((i % W) as f32 + 0.5, (i / W) as f32 + 0.5);
            let (x, y) = ((u - K.cx) / K.fx * z + tx, (v - K.cy) / K.fy * z + ty);
            tex(x, y)
        })
        .collect();
    GrayImage::from_f32(W, H, data).unwrap()
}

#[test]
fn farneback_estimate_against_ground_truth_on_a_rendered_plane() {
    let z = 3.0;
    let (tx, ty) = (0.04, -0.025);
    let prev = render_plane(z, 0.0, 0.0);
    let next = render_plane(z, tx, ty);
    let depth = vec![z; W * H];
    let pose_next = CameraPose {
        translation: [tx, ty, 0.0],
        ..CameraPose::IDENTITY
    };
    let gt = ground_truth_flow(&depth, W, H, &K, &CameraPose::IDENTITY, &pose_next).unwrap();
    let mut fb = Farneback::new(FarnebackParams::default()).unwrap();
    let mut est = FlowField::default();
    fb.calc(&prev, &next, &mut est).unwrap();
    let epe = est.endpoint_error_inner(&gt, 16).unwrap();
    assert!(epe.mean < 0.05, "EPE {epe:?}");
}
