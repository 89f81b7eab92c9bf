//! True optical flow from a depth image and two camera poses.
//!
//! Conventions (OpenCV's camera frame): x right, y down, z forward. The
//! depth is *planar*: the z coordinate of the surface point in the previous
//! camera's frame. Pixel `(col, row)` has its centre at continuous image
//! coordinates `(col + 0.5, row + 0.5)`, and a camera point `(x, y, z)`
//! projects to `(fx x / z + cx, fy y / z + cy)`.

use crate::error::{FlowError, check_len};
use crate::field::FlowField;

/// Pinhole intrinsics in pixels. For the simulator's 256x256 camera with a
/// 90° horizontal field of view: `fx = fy = 128`, `cx = cy = 128`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, in continuous image coordinates.
    pub cx: f32,
    /// Principal point y, in continuous image coordinates.
    pub cy: f32,
}

impl Pinhole {
    /// Intrinsics of a `width x height` image with horizontal field of view
    /// `hfov_rad`, square pixels, principal point at the image centre.
    pub fn from_hfov(width: usize, height: usize, hfov_rad: f32) -> Self {
        let f = width as f32 * 0.5 / (hfov_rad * 0.5).tan();
        Self {
            fx: f,
            fy: f,
            cx: width as f32 * 0.5,
            cy: height as f32 * 0.5,
        }
    }
}

/// A camera pose as `world_from_camera`: `p_world = rotation * p_cam +
/// translation` (`rotation` row-major, `rotation[row][col]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    /// Rotation from camera to world axes, row-major.
    pub rotation: [[f32; 3]; 3],
    /// Camera centre in world coordinates.
    pub translation: [f32; 3],
}

impl CameraPose {
    /// The identity pose.
    pub const IDENTITY: Self = Self {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };
}

impl Default for CameraPose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// The true flow of every pixel of the previous frame: where its surface
/// point projects in the next frame minus where it was (the convention of
/// [`crate::Farneback`]'s output).
///
/// * `depth_prev`: `width * height` planar depths of the previous frame,
///   row-major.
/// * A depth of `f32::INFINITY` (sky) is a point at infinity: its flow is
///   the rotation-only flow, independent of the translation.
/// * Pixels without a defined flow get NaN: depth NaN, zero, negative or
///   `-inf`, or a point that is not in front of the next camera.
pub fn ground_truth_flow(
    depth_prev: &[f32],
    width: usize,
    height: usize,
    intrinsics: &Pinhole,
    pose_prev: &CameraPose,
    pose_next: &CameraPose,
) -> Result<FlowField, FlowError> {
    let mut out = FlowField::default();
    ground_truth_flow_into(
        depth_prev, width, height, intrinsics, pose_prev, pose_next, &mut out,
    )?;
    Ok(out)
}

/// [`ground_truth_flow`] into a reused field.
pub fn ground_truth_flow_into(
    depth_prev: &[f32],
    width: usize,
    height: usize,
    k: &Pinhole,
    pose_prev: &CameraPose,
    pose_next: &CameraPose,
    out: &mut FlowField,
) -> Result<(), FlowError> {
    check_len(depth_prev.len(), width, height, 1)?;
    if !(k.fx.is_finite() && k.fy.is_finite() && k.fx != 0.0 && k.fy != 0.0) {
        return Err(FlowError::InvalidParam(format!(
            "focal lengths must be finite and non-zero, got fx={} fy={}",
            k.fx, k.fy
        )));
    }
    out.resize(width, height);
    let r0 = to_f64(&pose_prev.rotation);
    let r1 = to_f64(&pose_next.rotation);
    let t0 = pose_prev.translation.map(f64::from);
    let t1 = pose_next.translation.map(f64::from);
    // next_from_prev: q = R1^T (R0 p + t0 - t1) = R p + t.
    let mut rot = [[0.0f64; 3]; 3];
    for (i, row) in rot.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| r1[k][i] * r0[k][j]).sum();
        }
    }
    let dt = [t0[0] - t1[0], t0[1] - t1[1], t0[2] - t1[2]];
    let tr: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| r1[k][i] * dt[k]).sum());
    let (fx, fy, cx, cy) = (
        f64::from(k.fx),
        f64::from(k.fy),
        f64::from(k.cx),
        f64::from(k.cy),
    );
    for (row, (drow, orow)) in depth_prev
        .chunks_exact(width)
        .zip(out.data.chunks_exact_mut(2 * width))
        .enumerate()
    {
        let v = row as f64 + 0.5;
        let ry = (v - cy) / fy;
        for (col, (&d, o)) in drow.iter().zip(orow.chunks_exact_mut(2)).enumerate() {
            let u = col as f64 + 0.5;
            let ray = [(u - cx) / fx, ry, 1.0];
            let d = f64::from(d);
            let q = if d == f64::INFINITY {
                mul(&rot, &ray)
            } else if d > 0.0 && d.is_finite() {
                let p = [ray[0] * d, ray[1] * d, d];
                let q = mul(&rot, &p);
                [q[0] + tr[0], q[1] + tr[1], q[2] + tr[2]]
            } else {
                [f64::NAN; 3]
            };
            let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
            if q[2] > 1e-9 * norm {
                o[0] = (fx * q[0] / q[2] + cx - u) as f32;
                o[1] = (fy * q[1] / q[2] + cy - v) as f32;
            } else {
                o[0] = f32::NAN;
                o[1] = f32::NAN;
            }
        }
    }
    Ok(())
}

fn to_f64(r: &[[f32; 3]; 3]) -> [[f64; 3]; 3] {
    r.map(|row| row.map(f64::from))
}

fn mul(r: &[[f64; 3]; 3], p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
}
