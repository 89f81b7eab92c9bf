//! # simrun-camera
//!
//! The drone's forward camera: a pinhole, 256x256 and 90 degree horizontal field of view by default, that
//! yields an RGB image (u8) and a planar depth image (f32 metres along the optical axis, `inf` for sky).
//!
//! This crate owns:
//! - [`Scene`]: a world tessellated once into triangles with flat normals and materials ([`Scene::from_world`]);
//! - [`Intrinsics`], [`CameraPose`] and the projection conventions (below);
//! - [`shade`]: the one shading model (sun, ambient, procedural textures, sky gradient, fog) that every
//!   renderer must reproduce;
//! - the [`Renderer`] trait and the pure-Rust, deterministic z-buffer rasteriser [`CpuRenderer`], the
//!   embedded default, whose scan takes eight rows at once, one per SIMD lane, or one pixel at a
//!   time ([`RasterPath`]), with the same frames bit for bit.
//!
//! It knows worlds (it reads [`simrun_world::World`]) but nothing about physics, depth methods, planners or
//! the harness.
//!
//! ## Conventions
//! World: metres, `z` up, ground plane `z = 0`. Camera frame: `x` forward (the optical axis), `y` left,
//! `z` up, the same axes as the drone's body. A [`CameraPose`] maps camera coordinates to world
//! coordinates. Image: column `u` to the right, row `v` down; pixel `(col, row)` has its centre at
//! `(col + 0.5, row + 0.5)`. A camera-frame point `(x, y, z)` with `x > 0` projects to
//! `u = cx - fx * y / x`, `v = cy - fy * z / x`, and its planar depth is `x`.

mod cpu;
mod scene;
mod shade;

pub use cpu::{CpuRenderer, RasterPath};
pub use scene::{Scene, SceneObject};
pub use shade::{hash3, pattern_factor, shade, shade_lit, sky_color, sun_direction};

use glam::{Quat, Vec3};

/// Pinhole intrinsics, in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub width: usize,
    pub height: usize,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre, the given horizontal field of view.
    pub fn from_hfov(width: usize, height: usize, hfov_deg: f32) -> Self {
        let fx = width as f32 * 0.5 / (hfov_deg.to_radians() * 0.5).tan();
        Intrinsics {
            width,
            height,
            fx,
            fy: fx,
            cx: width as f32 * 0.5,
            cy: height as f32 * 0.5,
        }
    }

    /// The simulator's default camera: 256x256, 90 degree horizontal FOV (AirSim's default).
    pub fn default_drone() -> Self {
        Self::from_hfov(256, 256, 90.0)
    }

    /// Direction (camera frame, forward component 1) through continuous pixel coordinates `(u, v)`.
    pub fn ray(&self, u: f32, v: f32) -> Vec3 {
        Vec3::new(1.0, -(u - self.cx) / self.fx, -(v - self.cy) / self.fy)
    }

    /// Project a camera-frame point; `None` behind the camera.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        (p.x > 0.0).then(|| (self.cx - self.fx * p.y / p.x, self.cy - self.fy * p.z / p.x))
    }
}

/// Camera pose: `world = rotation * camera + position`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    pub position: Vec3,
    pub rotation: Quat,
}

impl CameraPose {
    /// Camera at `position` looking along heading `yaw` (radians from world `x`, counter-clockwise) with
    /// pitch 0 and no roll.
    pub fn level(position: Vec3, yaw: f32) -> Self {
        CameraPose {
            position,
            rotation: Quat::from_rotation_z(yaw),
        }
    }
}

/// One rendered frame. `rgb` is row-major RGB8; `depth` is row-major planar depth in metres (`inf` for
/// sky).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
    pub depth: Vec<f32>,
    /// Whether `rgb` holds this frame's colour (renderers may skip it when not asked for).
    pub has_rgb: bool,
}

impl Frame {
    pub fn new(width: usize, height: usize) -> Self {
        Frame {
            width,
            height,
            rgb: vec![0; width * height * 3],
            depth: vec![f32::INFINITY; width * height],
            has_rgb: false,
        }
    }
}

/// A renderer failed (device lost, unsupported size, ...).
#[derive(Debug, thiserror::Error)]
#[error("{renderer} renderer: {message}")]
pub struct RenderError {
    pub renderer: &'static str,
    pub message: String,
}

/// Something that turns a scene and a pose into a frame. Every implementation must match [`CpuRenderer`]
/// to its documented tolerance.
pub trait Renderer: Send {
    /// Short name (`cpu`, `wgpu`).
    fn name(&self) -> &'static str;
    /// Render `scene` from `pose` into `out` (resized as needed). Colour is computed only when
    /// `want_rgb`; depth always.
    fn render(
        &mut self,
        scene: &Scene,
        intrinsics: &Intrinsics,
        pose: &CameraPose,
        want_rgb: bool,
        out: &mut Frame,
    ) -> Result<(), RenderError>;

    /// Hint: the consumer reads every depth beyond `metres` the same way (a depth camera's range), so
    /// objects wholly beyond it may be skipped. Colour and depth beyond the limit are then unspecified.
    /// `f32::INFINITY` (the default) draws everything.
    fn set_depth_limit(&mut self, _metres: f32) {}
}

/// Farthest distance any renderer draws (m); farther surfaces read as sky.
pub const FAR_PLANE: f32 = 2000.0;
/// Nearest distance any renderer draws (m).
pub const NEAR_PLANE: f32 = 0.02;
