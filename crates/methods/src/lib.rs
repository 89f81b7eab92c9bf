//! # simrun-methods
//!
//! Depth *methods*: what turns a camera frame into the depth image the planner reads.
//!
//! - `depth10`: a 10 m depth camera (a cheap real sensor). Within 10 m it reads ground truth; beyond its
//!   range a real time-of-flight or stereo sensor has no return and reports 0, and so does this one (sky
//!   included). The max-sum planner reads 0 as "nearest", so the drone is drawn towards whatever is
//!   within 10 m. This is our choice over clamping the range: it is what real sensors do, and only it
//!   explains the paper's 70.5 % collisions with a 10 m camera on the nearly empty Coastline.
//! - `depth10-clamp`: the clamping variant: ground truth clipped to 10 m, anything farther reads 10 m.
//! - `depth255`: the ideal 255 m camera, ground truth clipped to 255 m.
//! - The learned monocular estimators (`pix2pix`, `pix2pix-flow`, `cyclegan`, `ours`): a trained network
//!   from a weights file ([`learned`]), giving the planner a per-frame relative 0-255 map as the paper's
//!   estimators do. Build them with [`factory`], which loads the weights once for all flights.
//! - The ladder of known-bad depth ([`ladder`]): `depth255-rel` (the ideal camera through the learned
//!   methods' relative 0-255 normalisation), its degradations `depth255-rel:noise=S,blur=R,...`, and
//!   the floors `constant` and `straight`. They measure how much the collision rate responds to depth.
//! - Estimators outside simrun ([`external`]): a Python callable or a closure, read as metric or
//!   relative depth.
//!
//! Every method has a latency: the simulated time between the frame and the moment the command computed
//! from it takes effect. [`modelled_latency_ms`] gives each method's default: 0 for the depth cameras,
//! and for a learned method its per-frame CPU time at the trained size (128x128, ngf 16) on the
//! development machine, as the paper runs its estimators on the CPU during flights.
//!
//! This crate reads camera frames and knows nothing about physics, planners or the harness.

pub mod external;
pub mod ladder;
pub mod learned;
pub mod onnx;
pub mod registry;

pub use simrun_flow::FlowField;

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use simrun_camera::Frame;

/// A depth method, run once per control tick.
pub trait DepthMethod: Send {
    fn name(&self) -> &str;
    /// Whether the method needs the frame's RGB (renderers skip colour otherwise).
    fn needs_rgb(&self) -> bool;
    /// Whether the method also wants the previous frame (optical-flow methods).
    fn needs_previous(&self) -> bool {
        false
    }
    /// Range of a depth camera: every true depth beyond it reads the same. `None`: the method looks at
    /// everything (learned methods).
    fn range(&self) -> Option<f32> {
        None
    }
    /// Turn a frame into the planner's image (larger = farther), written to `out` (`width*height`).
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError>;
    /// The optical flow the last `estimate` used, for methods that use flow (recordings show it).
    fn flow(&self) -> Option<&FlowField> {
        None
    }
    /// A new flight starts: forget per-flight state (a previous frame) and reseed any randomness from
    /// `seed`, a pure function of the flight. Called before the flight's first `estimate`.
    fn begin_flight(&mut self, _seed: u64) {}
    /// Whether the method ignores the planner and always flies at the goal (the ladder's `straight`).
    fn flies_straight(&self) -> bool {
        false
    }
    /// The last `estimate`'s output in the method's own units, before it became the planner's
    /// image: a network's depth at its own size, an ONNX model's raw output, an external
    /// estimator's values (`simrun estimate` writes it). `None` for methods without one.
    fn raw_output(&self) -> Option<RawOutput<'_>> {
        None
    }
}

/// A method's output in its own units (see [`DepthMethod::raw_output`]).
#[derive(Clone, Copy, Debug)]
pub struct RawOutput<'a> {
    /// Row-major, `width * height`.
    pub values: &'a [f32],
    pub width: usize,
    pub height: usize,
    /// What the values are, in words (e.g. "metres", "the model's output (kind inverse)").
    pub units: &'static str,
}

/// A method failed or cannot be built.
#[derive(Clone, Debug, thiserror::Error)]
pub enum MethodError {
    #[error("unknown method `{0}`; known methods: {known}", known = registry::usages().join(", "))]
    Unknown(String),
    #[error("method `{0}` needs a weights file: build it with `factory(name, weights)`")]
    NotBuilt(String),
    #[error("method `{method}`: {message}")]
    Failed { method: String, message: String },
}

/// What a depth camera reports beyond its range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeyondRange {
    /// Read the maximum range (the clamping camera, `depth10-clamp`).
    Clamp,
    /// No return: read 0, as real time-of-flight and stereo sensors do (`depth10`).
    Zero,
}

/// A ground-truth depth camera with a maximum range.
#[derive(Clone, Debug)]
pub struct DepthCamera {
    name: String,
    pub range: f32,
    pub beyond: BeyondRange,
}

impl DepthCamera {
    pub fn new(name: &str, range: f32, beyond: BeyondRange) -> Self {
        DepthCamera {
            name: name.to_owned(),
            range,
            beyond,
        }
    }
}

impl DepthMethod for DepthCamera {
    fn name(&self) -> &str {
        &self.name
    }
    fn needs_rgb(&self) -> bool {
        false
    }
    fn range(&self) -> Option<f32> {
        Some(self.range)
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        out.clear();
        let (r, beyond) = (self.range, self.beyond);
        out.extend(frame.depth.iter().map(|&d| read_camera(d, r, beyond)));
        Ok(())
    }
}

/// What a depth camera of range `range` reads for a true depth `d` (m).
pub fn read_camera(d: f32, range: f32, beyond: BeyondRange) -> f32 {
    if d.is_nan() {
        // Never produced by the renderers; "no information" must not read as "far".
        0.0
    } else if d <= range {
        d.max(0.0)
    } else {
        match beyond {
            BeyondRange::Clamp => range,
            BeyondRange::Zero => 0.0,
        }
    }
}

/// Build a method by name (from its [`registry`] entry). Learned methods need weights: build them
/// with [`factory`].
pub fn by_name(name: &str) -> Result<Box<dyn DepthMethod>, MethodError> {
    let info = registry::info(name).ok_or_else(|| MethodError::Unknown(name.into()))?;
    match info.build {
        registry::Build::Camera { range, beyond } => {
            Ok(Box::new(DepthCamera::new(name, range, beyond)))
        }
        registry::Build::Constant => Ok(Box::new(ladder::Floor::constant())),
        registry::Build::Straight => Ok(Box::new(ladder::Floor::straight())),
        registry::Build::Learned(_) | registry::Build::Onnx => {
            Err(MethodError::NotBuilt(name.into()))
        }
        registry::Build::Ladder => match ladder::parse(name) {
            Some(d) => Ok(Box::new(ladder::RelCamera::new(d?))),
            None => Err(MethodError::Unknown(name.into())),
        },
    }
}

/// Makes one method instance per flight.
pub type Factory = Arc<dyn Fn() -> Result<Box<dyn DepthMethod>, MethodError> + Send + Sync>;

/// The default latency of method `name` in milliseconds of simulated time: what a flight waits between
/// a frame and the command computed from it ([`registry::MethodInfo::latency_ms`]); 0 for an unknown
/// name.
pub fn modelled_latency_ms(name: &str) -> f32 {
    registry::info(name).map_or(0.0, |m| m.latency_ms)
}

/// Whether `name` is a learned method (it needs weights).
pub fn is_learned(name: &str) -> bool {
    registry::info(name).is_some_and(|m| matches!(m.build, registry::Build::Learned(_)))
}

/// The file a method was loaded from: a learned method's weights or an ONNX model.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    pub path: std::path::PathBuf,
    /// FNV-1a 64 of the file: identifies it in results and journals.
    pub digest: u64,
    /// The median inference time measured at load (ONNX models), in ms.
    pub measured_latency_ms: Option<f32>,
}

/// A factory for method `name`. Learned methods load their weights here, once (from `weights`, or
/// [`learned::default_weights`]), and ONNX models (`onnx:MODEL.onnx`) their model and sidecar; a
/// missing or corrupt file is an error naming it. Also returns the file loaded, whose digest
/// identifies it in results.
pub fn factory(
    name: &str,
    weights: Option<&Path>,
) -> Result<(Factory, Option<ModelFile>), MethodError> {
    if is_learned(name) {
        let path = weights
            .map(Path::to_path_buf)
            .unwrap_or_else(|| learned::default_weights(name));
        let model = Arc::new(learned::LearnedModel::load(name, &path)?);
        let file = ModelFile {
            path: model.path.clone(),
            digest: model.digest,
            measured_latency_ms: None,
        };
        let f: Factory = Arc::new(move || Ok(Box::new(model.method()) as Box<dyn DepthMethod>));
        return Ok((f, Some(file)));
    }
    if registry::info(name).is_some_and(|m| m.build == registry::Build::Onnx) {
        let model = Arc::new(onnx::OnnxModel::load(name)?);
        let file = ModelFile {
            path: model.path.clone(),
            digest: model.digest,
            measured_latency_ms: Some(model.latency_ms),
        };
        let f: Factory = Arc::new(move || Ok(Box::new(model.method()) as Box<dyn DepthMethod>));
        return Ok((f, Some(file)));
    }
    by_name(name)?;
    let name = name.to_string();
    Ok((Arc::new(move || by_name(&name)), None))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(depth: Vec<f32>) -> Frame {
        Frame {
            width: depth.len(),
            height: 1,
            rgb: vec![],
            depth,
            has_rgb: false,
        }
    }

    #[test]
    fn depth10_has_no_return_beyond_range_and_the_clamp_variant_clamps() {
        let f = frame(vec![1.0, 9.5, 10.0, 42.0, f32::INFINITY]);
        let mut out = Vec::new();
        by_name("depth10").unwrap().estimate(&f, &mut out).unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 0.0, 0.0]);
        by_name("depth10-clamp")
            .unwrap()
            .estimate(&f, &mut out)
            .unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 10.0, 10.0]);
        by_name("depth255").unwrap().estimate(&f, &mut out).unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 42.0, 255.0]);
    }

    #[test]
    fn unknown_and_unbuilt_methods_are_clear_errors() {
        let e = by_name("lidar").err().unwrap().to_string();
        assert!(e.contains("lidar") && e.contains("depth255"), "{e}");
        let e = by_name("ours").err().unwrap().to_string();
        assert!(e.contains("needs a weights file"), "{e}");
        let e = factory("ours", Some(Path::new("/nonexistent/ours.bin")))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("/nonexistent/ours.bin") && e.contains("simrun train"),
            "{e}"
        );
    }
}
