//! # simrun-methods
//!
//! Depth *methods*: what turns a camera frame into the depth image the planner reads.
//!
//! - `depth10`: a 10 m depth camera (a cheap real sensor). Within 10 m it reads ground truth; beyond its
//!   range a real time-of-flight or stereo sensor has no return and reports 0, and so does this one (sky
//!   included). The max-sum planner reads 0 as "nearest", so the drone is drawn towards whatever is
//!   within 10 m; the measuring protocol's rules (clearance, primitives) read it as no return, as
//!   they read the sky. This is our choice over clamping the range: it is what real sensors do, and only it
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
//! - The metric ladder (`depth255:noise=S,...`, [`ladder`]): the same degradations of the ideal
//!   camera, left in metres, and the errors estimators make: a scale bias, lag, erased obstacles,
//!   fattened or thinned edges, noise that persists over ticks.
//!
//! Batched runs ([`batch`], `--batch B`): a batchable method (the learned networks, ONNX models, a
//! Python callable) splits into its per-flight part (resizing, flow, the previous frame), which
//! each flight's method instance keeps, and a batched core that runs once a tick on every flight's
//! input at a [`batch::Lockstep`]; [`batched_in`] builds it, and a method without a batched form
//! is refused there.
//!
//! What the planner's image is in is a protocol setting ([`DepthUnits`]): under `native` (the
//! paper's protocol) every method gives what the paper's did, metres from the depth cameras and a
//! per-frame relative 0-255 map from the learned estimators; under `metric` every method gives
//! metres ([`factory_in`]), and a method that only knows relative depth is refused.
//!
//! Every method has a latency: the simulated time between the frame and the moment the command computed
//! from it takes effect. [`modelled_latency_ms`] gives each method's default: 0 for the depth cameras,
//! and for a learned method its per-frame CPU time at the trained size (128x128, ngf 16) on the
//! development machine, as the paper runs its estimators on the CPU during flights.
//!
//! This crate reads camera frames and knows nothing about physics, planners or the harness.

pub mod batch;
pub mod estimator;
pub mod external;
pub mod ladder;
pub mod learned;
#[cfg(feature = "onnx")]
pub mod onnx;
/// Without the `onnx` feature: the `onnx:` prefix, and constructors that say how to build with it.
#[cfg(not(feature = "onnx"))]
#[path = "onnx_off.rs"]
pub mod onnx;
pub mod registry;

pub use simrun_flow::FlowField;

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use simrun_camera::Frame;

/// What the planner's image is in: a protocol setting, fixed for a whole run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthUnits {
    /// Each method as the paper's: the depth cameras in metres, the learned estimators (and the
    /// `depth255-rel` ladder, ONNX models, relative external estimators) as a per-frame relative
    /// 0-255 map.
    #[default]
    Native,
    /// Every method in metres, clipped to 0-255 m: the cameras as they read, the learned networks
    /// their own metric output, ONNX models through their sidecar's kind and scale, external
    /// estimators with metric output. A method that only gives relative depth is refused.
    Metric,
}

impl DepthUnits {
    pub fn name(self) -> &'static str {
        match self {
            DepthUnits::Native => "native",
            DepthUnits::Metric => "metric",
        }
    }

    /// Whether this is the default (result files leave it out then, so that files written before
    /// the setting existed read back as they were).
    pub fn is_native(&self) -> bool {
        *self == DepthUnits::Native
    }
}

impl std::str::FromStr for DepthUnits {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "native" => Ok(DepthUnits::Native),
            "metric" => Ok(DepthUnits::Metric),
            _ => Err(format!(
                "unknown depth units `{s}` (known: native, the paper's; metric, metres for every method)"
            )),
        }
    }
}

/// Turn an estimate in metres into the planner's image in `units`: the per-frame relative 0-255
/// map ([`DepthUnits::Native`]), or metres clipped to 0-255 m with NaN read as 0
/// ([`DepthUnits::Metric`]). The metric rules read 0 as no return (the 10 m camera's beyond its
/// range), so an estimate of 0 m or less, and NaN, reads as nothing there, not as nearest.
pub fn to_planner_units(metres: &mut [f32], units: DepthUnits) {
    match units {
        DepthUnits::Native => learned::relative_0_255(metres),
        DepthUnits::Metric => {
            for v in metres.iter_mut() {
                *v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 255.0) };
            }
        }
    }
}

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

/// The error for a method that only gives relative depth, asked for in metres.
fn relative_only(name: &str, why: &str) -> MethodError {
    MethodError::Failed {
        method: name.into(),
        message: format!(
            "{why}, and the protocol asks for metric depth (depth_units = \"metric\"); it is never rescaled into metres"
        ),
    }
}

/// What a constructor is given besides the method's spec: the run's settings that concern methods.
#[derive(Clone, Copy, Debug)]
pub struct Setup<'a> {
    /// A learned method's weights file (`None`: its default, [`learned::default_weights`]).
    pub weights: Option<&'a Path>,
    /// What the planner's image is in.
    pub units: DepthUnits,
}

/// A method's constructor: from its spec as written (`depth10`, `depth255:noise=0.5`,
/// `onnx:m.onnx`), a factory of one instance per flight, and the file it loaded (weights, an ONNX
/// model), whose digest identifies it in results. Anything it loads is loaded here, once; a bad spec
/// or file is an error here, before any flight.
pub type Constructor = fn(&str, &Setup<'_>) -> Result<(Factory, Option<ModelFile>), MethodError>;

/// Makes one method instance per flight.
pub type Factory = Arc<dyn Fn() -> Result<Box<dyn DepthMethod>, MethodError> + Send + Sync>;

/// Builds one method instance from its spec and the run's units.
pub type Instance = fn(&str, DepthUnits) -> Result<Box<dyn DepthMethod>, MethodError>;

/// The default latency of method `name` in milliseconds of simulated time: what a flight waits between
/// a frame and the command computed from it ([`registry::MethodInfo::latency_ms`]); 0 for an unknown
/// name.
pub fn modelled_latency_ms(name: &str) -> f32 {
    registry::info(name).map_or(0.0, |m| m.latency_ms)
}

/// Whether `name` is a learned method (it needs weights).
pub fn is_learned(name: &str) -> bool {
    registry::info(name).is_some_and(|m| m.model.is_some())
}

/// The file a method was loaded from: a learned method's weights or an ONNX model.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    pub path: std::path::PathBuf,
    /// FNV-1a 64 of the file: identifies it in results and journals.
    pub digest: u64,
    /// The median inference time measured at load (ONNX models), in ms.
    pub measured_latency_ms: Option<f32>,
    /// The batch a batched run uses unless told otherwise (an ONNX sidecar's `batch`).
    pub batch: Option<usize>,
}

/// The largest batch a batched run takes (`--batch`).
pub const MAX_BATCH: usize = 4096;

/// How a run's method is batched: its batched form (per-flight methods sharing one
/// [`batch::Lockstep`]), or none, and a note for the user (why it runs unbatched after all).
pub struct Batching {
    pub batched: Option<batch::Batched>,
    pub note: Option<String>,
}

/// A batchable method's constructor: from its spec, the run's setup, the batch asked for (`None`:
/// the method's own default, e.g. an ONNX sidecar's `batch`) and the run's worker threads.
pub type BatchConstructor =
    fn(&str, &Setup<'_>, Option<usize>, usize) -> Result<Batching, MethodError>;

/// The batched form of method `name` for a run of batch `asked` on `threads` threads (see
/// [`Batching`]). A method that cannot run batched is an error naming those that can.
pub fn batched_in(
    name: &str,
    weights: Option<&Path>,
    units: DepthUnits,
    asked: Option<usize>,
    threads: usize,
) -> Result<Batching, MethodError> {
    let info = registry::info(name).ok_or_else(|| MethodError::Unknown(name.into()))?;
    if let Some(b) = asked
        && !(1..=MAX_BATCH).contains(&b)
    {
        return Err(MethodError::Failed {
            method: name.into(),
            message: format!("batch {b}: give 1 to {MAX_BATCH}"),
        });
    }
    match (info.batched, asked) {
        (Some(make), _) => make(name, &Setup { weights, units }, asked, threads),
        (None, None) => Ok(Batching {
            batched: None,
            note: None,
        }),
        (None, Some(b)) => Err(MethodError::Failed {
            method: name.into(),
            message: format!(
                "--batch {b}: `{name}` does not run batched (it has no network to batch); the batchable methods are the learned networks ({}), onnx:MODEL.onnx models and Python callables (simrun.evaluate(callable, batch=B))",
                registry::METHODS
                    .iter()
                    .filter(|m| m.model.is_some())
                    .map(|m| m.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
    }
}

/// A factory for method `name`. Learned methods load their weights here, once (from `weights`, or
/// [`learned::default_weights`]), and ONNX models (`onnx:MODEL.onnx`) their model and sidecar; a
/// missing or corrupt file is an error naming it. Also returns the file loaded, whose digest
/// identifies it in results.
pub fn factory(
    name: &str,
    weights: Option<&Path>,
) -> Result<(Factory, Option<ModelFile>), MethodError> {
    factory_in(name, weights, DepthUnits::Native)
}

/// [`factory`] for a run whose planner reads `units`. Under [`DepthUnits::Metric`] a method that
/// only gives relative depth (`depth255-rel`, an ONNX model of kind `relative`) is an error here,
/// before any flight.
pub fn factory_in(
    name: &str,
    weights: Option<&Path>,
    units: DepthUnits,
) -> Result<(Factory, Option<ModelFile>), MethodError> {
    let info = registry::info(name).ok_or_else(|| MethodError::Unknown(name.into()))?;
    (info.make)(name, &Setup { weights, units })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One instance of `name` through its registry entry's constructor, in `units`.
    fn one_in(name: &str, units: DepthUnits) -> Result<Box<dyn DepthMethod>, MethodError> {
        factory_in(name, None, units).and_then(|(f, _)| f())
    }

    fn one(name: &str) -> Result<Box<dyn DepthMethod>, MethodError> {
        one_in(name, DepthUnits::Native)
    }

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
        one("depth10").unwrap().estimate(&f, &mut out).unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 0.0, 0.0]);
        one("depth10-clamp")
            .unwrap()
            .estimate(&f, &mut out)
            .unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 10.0, 10.0]);
        one("depth255").unwrap().estimate(&f, &mut out).unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 42.0, 255.0]);
    }

    #[test]
    fn metric_units_give_metres_and_refuse_relative_only_methods() {
        let f = frame(vec![1.0, 9.5, 42.0, f32::INFINITY, f32::NAN]);
        let mut out = Vec::new();
        // The cameras read the same in either unit.
        one_in("depth255", DepthUnits::Metric)
            .unwrap()
            .estimate(&f, &mut out)
            .unwrap();
        assert_eq!(out, vec![1.0, 9.5, 42.0, 255.0, 0.0]);
        // The relative oracle is refused, naming its metric form.
        let e = one_in("depth255-rel:noise=0.5", DepthUnits::Metric)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("depth255:KEY=VALUE") && e.contains("metric"),
            "{e}"
        );
        let mut v = vec![2.0, 4.0, 300.0, -1.0, f32::NAN];
        to_planner_units(&mut v, DepthUnits::Metric);
        assert_eq!(v, vec![2.0, 4.0, 255.0, 0.0, 0.0]);
        let mut v = vec![2.0, 4.0, 6.0];
        to_planner_units(&mut v, DepthUnits::Native);
        assert_eq!(v, vec![0.0, 127.5, 255.0]);
        assert_eq!("metric".parse::<DepthUnits>(), Ok(DepthUnits::Metric));
        assert!(
            "metres"
                .parse::<DepthUnits>()
                .unwrap_err()
                .contains("native")
        );
    }

    #[test]
    fn a_learned_method_in_metric_units_gives_its_networks_metres() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
        let w = root.join("results/models/pix2pix.bin");
        // At the camera's 256 x 256, twice the network's size: nearest-neighbour enlarging keeps
        // every value.
        let rgb: Vec<u8> = (0..256 * 256 * 3).map(|i| (i * 37 % 251) as u8).collect();
        let fr = Frame {
            width: 256,
            height: 256,
            rgb,
            depth: vec![10.0; 256 * 256],
            has_rgb: true,
        };
        let (metric, _) = factory_in("pix2pix", Some(&w), DepthUnits::Metric).unwrap();
        let mut m = metric().unwrap();
        let mut out = Vec::new();
        m.estimate(&fr, &mut out).unwrap();
        let raw = m.raw_output().unwrap();
        let (lo, hi) = raw
            .values
            .iter()
            .fold((f32::INFINITY, 0.0f32), |(a, b), &v| (a.min(v), b.max(v)));
        let (olo, ohi) = out
            .iter()
            .fold((f32::INFINITY, 0.0f32), |(a, b), &v| (a.min(v), b.max(v)));
        // Nearest-neighbour resizing keeps the network's extremes (clipped to 0-255 m).
        assert_eq!((olo, ohi), (lo.clamp(0.0, 255.0), hi.clamp(0.0, 255.0)));
        let (native, _) = factory("pix2pix", Some(&w)).unwrap();
        let mut m = native().unwrap();
        m.estimate(&fr, &mut out).unwrap();
        let top = out.iter().cloned().fold(0.0f32, f32::max);
        assert_eq!(top, 255.0, "the native map spans 0-255");
    }

    #[test]
    #[cfg(feature = "onnx")]
    fn an_onnx_model_of_kind_relative_is_refused_under_metric_units() {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
        let dir = std::env::temp_dir().join(format!("simrun-units-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let model = dir.join("m.onnx");
        std::fs::copy(root.join("tests/onnx/mono_unet.onnx"), &model).unwrap();
        let side = std::fs::read_to_string(root.join("tests/onnx/mono_unet.toml")).unwrap();
        std::fs::write(
            dir.join("m.toml"),
            side.replace("kind = \"metric\"", "kind = \"relative\""),
        )
        .unwrap();
        let spec = format!("onnx:{}", model.display());
        assert!(factory_in(&spec, None, DepthUnits::Native).is_ok());
        let e = factory_in(&spec, None, DepthUnits::Metric)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("relative") && e.contains("never rescaled"),
            "{e}"
        );
        let metric = format!("onnx:{}", root.join("tests/onnx/mono_unet.onnx").display());
        assert!(factory_in(&metric, None, DepthUnits::Metric).is_ok());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn unknown_and_unbuilt_methods_are_clear_errors() {
        let e = one("lidar").err().unwrap().to_string();
        assert!(e.contains("lidar") && e.contains("depth255"), "{e}");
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
