//! Depth estimators exported to ONNX, flown at run time: `--method onnx:MODEL.onnx`.
//!
//! The model runs with tract (pure Rust, on the CPU, on the calling thread, so outcomes do not
//! depend on `--threads`). A sidecar `MODEL.toml` beside the model says what the model takes and
//! gives ([`Sidecar`]): the input size and layout, colour order, pixel scaling and normalisation,
//! whether the previous frame and the Farnebäck flow are extra channels, and what the output is
//! (metric, relative or inverse depth, or disparity). The output is turned into depth-like values
//! (larger = farther), rescaled per frame to the planner's relative 0-255 map and resized to the
//! camera's size, as the built-in learned methods are. Under metric depth units
//! ([`crate::DepthUnits::Metric`]) the values are read as metres (`metric`: value times `scale`;
//! `inverse` and `disparity`: one over value times `scale`), clipped to 0-255 m, and a model of
//! kind `relative` is refused.
//!
//! Everything is checked when the model is loaded, before any flight: the files, every sidecar key,
//! that tract can run the model at the sidecar's input shape, and the output's shape. Loading also
//! measures the model's median inference time, the latency a run uses unless told otherwise.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::Deserialize;
use simrun_camera::Frame;
use simrun_flow::{Farneback, FarnebackParams, FlowField};
use tract_onnx::prelude::*;

use crate::{DepthMethod, MethodError};

/// The prefix of an ONNX method's name.
pub const PREFIX: &str = "onnx:";

/// The largest input side a sidecar may ask for.
pub const MAX_SIDE: usize = 2048;

/// How pixels are laid out in the input tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    Nchw,
    Nhwc,
}

/// The order of the colour channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Channels {
    Rgb,
    Bgr,
}

/// How pixel values are scaled before `mean` and `std`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelScale {
    /// 0 to 1.
    Unit,
    /// 0 to 255.
    Byte,
}

/// A group of input channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Group {
    /// The current frame: 3 colour channels.
    Image,
    /// The previous frame: 3 colour channels, scaled like the image (the first frame of a flight
    /// repeats the current one).
    Previous,
    /// Farnebäck flow from the previous frame to this one at the model's size: 2 channels (x, y)
    /// in pixels times `flow_scale` (zero on a flight's first frame).
    Flow,
}

impl Group {
    fn channels(self) -> usize {
        match self {
            Group::Image | Group::Previous => 3,
            Group::Flow => 2,
        }
    }
}

/// What the model's output means.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputKind {
    /// Depth in metres (times `scale`).
    Metric,
    /// Depth up to an unknown scale: larger is farther.
    Relative,
    /// Inverse depth: larger is nearer (depth = 1 / (scale * value)).
    Inverse,
    /// Disparity: larger is nearer, as inverse depth.
    Disparity,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// `[height, width]` of the model's input.
    #[serde(deserialize_with = "exactly")]
    pub size: [usize; 2],
    #[serde(default = "nchw")]
    pub layout: Layout,
    #[serde(default = "rgb")]
    pub channels: Channels,
    #[serde(default = "unit")]
    pub scale: PixelScale,
    #[serde(default, deserialize_with = "exactly")]
    pub mean: [f32; 3],
    #[serde(default = "ones", deserialize_with = "exactly")]
    pub std: [f32; 3],
    /// The channel groups, in order along the channel axis.
    #[serde(default = "image_only")]
    pub order: Vec<Group>,
    #[serde(default = "one")]
    pub flow_scale: f32,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    pub kind: OutputKind,
    #[serde(default = "one")]
    pub scale: f32,
}

/// The sidecar `MODEL.toml`: what the model takes and gives.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub input: InputSpec,
    pub output: OutputSpec,
}

/// A fixed-length array read strictly: exactly `N` values (serde's arrays take the first `N` of a
/// longer list and drop the rest silently).
fn exactly<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    let v: Vec<T> = Vec::deserialize(d)?;
    let n = v.len();
    v.try_into()
        .map_err(|_| serde::de::Error::custom(format!("expected {N} values, got {n}")))
}

fn nchw() -> Layout {
    Layout::Nchw
}
fn rgb() -> Channels {
    Channels::Rgb
}
fn unit() -> PixelScale {
    PixelScale::Unit
}
fn ones() -> [f32; 3] {
    [1.0; 3]
}
fn one() -> f32 {
    1.0
}
fn image_only() -> Vec<Group> {
    vec![Group::Image]
}

impl Sidecar {
    /// Parse a sidecar's text; errors name `path` and the bad key or value.
    pub fn parse(text: &str, path: &Path) -> Result<Sidecar, String> {
        let s: Sidecar =
            toml::from_str(text).map_err(|e| format!("{}: bad sidecar: {e}", path.display()))?;
        let bad = |m: String| Err(format!("{}: {m}", path.display()));
        let [h, w] = s.input.size;
        if h == 0 || w == 0 || h > MAX_SIDE || w > MAX_SIDE {
            return bad(format!(
                "input.size [{h}, {w}] must be 1 to {MAX_SIDE} on each side"
            ));
        }
        if s.input.std.iter().any(|v| !(v.is_finite() && *v != 0.0))
            || s.input.mean.iter().any(|v| !v.is_finite())
        {
            return bad("input.mean must be finite and input.std finite and non-zero".into());
        }
        if !s.input.order.contains(&Group::Image) {
            return bad("input.order must contain \"image\"".into());
        }
        for (i, g) in s.input.order.iter().enumerate() {
            if s.input.order[..i].contains(g) {
                return bad(format!("input.order names {g:?} twice"));
            }
        }
        if !(s.input.flow_scale.is_finite() && s.output.scale.is_finite() && s.output.scale > 0.0) {
            return bad("input.flow_scale must be finite and output.scale finite and > 0".into());
        }
        Ok(s)
    }

    /// Channels of the input tensor.
    pub fn in_channels(&self) -> usize {
        self.input.order.iter().map(|g| g.channels()).sum()
    }

    /// The input tensor's shape.
    pub fn input_shape(&self) -> [usize; 4] {
        let ([h, w], c) = (self.input.size, self.in_channels());
        match self.input.layout {
            Layout::Nchw => [1, c, h, w],
            Layout::Nhwc => [1, h, w, c],
        }
    }
}

/// The largest tensor a model may make (bytes), judged from tract's shapes after optimisation.
pub const MAX_TENSOR_BYTES: usize = 1 << 30;

/// A loaded ONNX model, shared by every flight of a run.
pub struct OnnxModel {
    /// The method's name: `onnx:PATH`.
    pub name: String,
    pub path: PathBuf,
    /// FNV-1a 64 of the model file, a zero byte and the sidecar's text: identifies both in results
    /// and journals, so that a rerun refuses a changed model or a changed sidecar.
    pub digest: u64,
    pub sidecar: Sidecar,
    /// `[height, width]` of the output depth map.
    pub output_size: [usize; 2],
    /// Median wall time of one inference, measured at load (ms).
    pub latency_ms: f32,
    plan: Arc<TypedRunnableModel>,
}

impl std::fmt::Debug for OnnxModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxModel")
            .field("name", &self.name)
            .field("output_size", &self.output_size)
            .finish()
    }
}

/// The output's depth map size, from its shape: one map (every other dimension 1).
fn map_size(shape: &[usize]) -> Option<[usize; 2]> {
    match shape {
        [h, w] | [1, h, w] | [1, 1, h, w] | [1, h, w, 1] if *h > 0 && *w > 0 => Some([*h, *w]),
        _ => None,
    }
}

/// The `onnx:MODEL.onnx` entry's constructor: the model and its sidecar loaded once for all
/// flights. Under metric units a model of kind `relative` is refused here, before any flight.
pub fn construct(
    spec: &str,
    setup: &crate::Setup<'_>,
) -> Result<(crate::Factory, Option<crate::ModelFile>), MethodError> {
    let model = Arc::new(OnnxModel::load(spec)?);
    let units = setup.units;
    if units == crate::DepthUnits::Metric && model.sidecar.output.kind == OutputKind::Relative {
        return Err(crate::relative_only(
            spec,
            "its sidecar says its output is of kind `relative` (depth up to an unknown scale)",
        ));
    }
    let file = crate::ModelFile {
        path: model.path.clone(),
        digest: model.digest,
        measured_latency_ms: Some(model.latency_ms),
    };
    let f: crate::Factory =
        Arc::new(move || Ok(Box::new(model.method_in(units)) as Box<dyn crate::DepthMethod>));
    Ok((f, Some(file)))
}

impl OnnxModel {
    /// Load `onnx:PATH` (or a bare path) with its sidecar `PATH.toml`, or
    /// `onnx:PATH,config=SIDECAR.toml` with a sidecar from elsewhere (`--onnx-config`).
    pub fn load(spec: &str) -> Result<OnnxModel, MethodError> {
        let bare = spec.strip_prefix(PREFIX).unwrap_or(spec);
        let (path, side) = match bare.rsplit_once(",config=") {
            Some((p, c)) => (PathBuf::from(p), Some(PathBuf::from(c))),
            None => (PathBuf::from(bare), None),
        };
        let name = match &side {
            Some(c) => format!("{PREFIX}{},config={}", path.display(), c.display()),
            None => format!("{PREFIX}{}", path.display()),
        };
        let fail = |message: String| MethodError::Failed {
            method: name.clone(),
            message,
        };
        let bytes = std::fs::read(&path)
            .map_err(|e| fail(format!("cannot read model file {}: {e}", path.display())))?;
        let side = side.unwrap_or_else(|| path.with_extension("toml"));
        let text = std::fs::read_to_string(&side).map_err(|e| {
            fail(format!(
                "cannot read the sidecar {} ({e}); it says what the model takes and gives (see the README, \"Bring your own estimator\")",
                side.display()
            ))
        })?;
        let sidecar = Sidecar::parse(&text, &side).map_err(fail)?;
        let shape = sidecar.input_shape();
        let model = tract_onnx::onnx()
            .model_for_read(&mut &bytes[..])
            .map_err(|e| {
                fail(format!(
                    "{}: not an ONNX model tract can read: {e}",
                    path.display()
                ))
            })?;
        if model.inputs.len() != 1 || model.outputs.is_empty() {
            return Err(fail(format!(
                "{}: the model has {} inputs and {} outputs; simrun feeds one input (the channel groups of the sidecar's input.order, concatenated) and reads the first output",
                path.display(),
                model.inputs.len(),
                model.outputs.len()
            )));
        }
        // A model that states its input shape must be given that shape (a fully convolutional one
        // would run at another size, but not as the exporter meant).
        let declared = model
            .input_fact(0)
            .ok()
            .and_then(|f| f.shape.as_concrete_finite().ok().flatten());
        if let Some(d) = declared
            && d.as_slice() != shape
        {
            return Err(fail(format!(
                "{}: the model's input is {:?}, but the sidecar {} describes {shape:?} (input.size, layout and order)",
                path.display(),
                d.as_slice(),
                side.display()
            )));
        }
        let cannot = |e: tract_onnx::prelude::TractError| {
            fail(format!(
                "{}: tract cannot run the model on input {shape:?} (the sidecar's input.size, layout and order): {e:#}",
                path.display()
            ))
        };
        let typed = model
            .with_input_fact(0, f32::fact(shape).into())
            .and_then(|m| m.into_optimized())
            .map_err(cannot)?;
        // Every tensor whose shape tract knows after optimisation, before any is allocated: an
        // upsampling or tiling bomb is an error here, not an abort in the allocator.
        for node in typed.nodes() {
            for o in &node.outputs {
                let Some(dims) = o.fact.shape.as_concrete() else {
                    continue;
                };
                let bytes = dims
                    .iter()
                    .try_fold(o.fact.datum_type.size_of(), |a, &d| a.checked_mul(d));
                if bytes.is_none_or(|b| b > MAX_TENSOR_BYTES) {
                    return Err(fail(format!(
                        "{}: node `{}` makes a tensor of shape {dims:?} ({}), over simrun's budget of {} MiB a tensor",
                        path.display(),
                        node.name,
                        bytes.map_or("beyond 2^64 bytes".into(), |b| format!("{} MiB", b >> 20)),
                        MAX_TENSOR_BYTES >> 20
                    )));
                }
            }
        }
        let plan = typed.into_runnable().map_err(cannot)?;
        let zeros = vec![0f32; shape.iter().product()];
        let run_once = |plan: &Arc<TypedRunnableModel>| -> Result<Vec<usize>, String> {
            let t = Tensor::from_shape(&shape, &zeros).map_err(|e| e.to_string())?;
            let out = plan.run(tvec![t.into()]).map_err(|e| format!("{e:#}"))?;
            let first = out.first().ok_or("no output")?;
            if first.datum_type() != f32::datum_type() {
                return Err(format!("output is {:?}, not f32", first.datum_type()));
            }
            Ok(first.shape().to_vec())
        };
        let out_shape = run_once(&plan).map_err(|e| {
            fail(format!(
                "{}: the model fails on input {shape:?}: {e}",
                path.display()
            ))
        })?;
        let output_size = map_size(&out_shape).ok_or_else(|| {
            fail(format!(
                "{}: output shape {out_shape:?} is not one depth map (HxW, 1xHxW, 1x1xHxW or 1xHxWx1)",
                path.display()
            ))
        })?;
        // The latency: the median of a few timed runs after the one above.
        let mut times: Vec<f64> = (0..9)
            .map(|_| {
                let t0 = Instant::now();
                let _ = run_once(&plan);
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        Ok(OnnxModel {
            name,
            path,
            digest: {
                let mut both = bytes;
                both.push(0);
                both.extend_from_slice(text.as_bytes());
                simrun_hash::fnv1a64(&both)
            },
            sidecar,
            output_size,
            latency_ms: times[times.len() / 2] as f32,
            plan,
        })
    }

    /// Run the model on one input tensor (the sidecar's shape, flattened); returns the output
    /// flattened. The raw door, used to compare with other runtimes.
    pub fn infer(&self, input: &[f32]) -> Result<Vec<f32>, String> {
        let t =
            Tensor::from_shape(&self.sidecar.input_shape(), input).map_err(|e| e.to_string())?;
        let out = self
            .plan
            .run(tvec![t.into()])
            .map_err(|e| format!("{e:#}"))?;
        // Checked on every inference, not only at load: a model whose output shape depends on its
        // input's values would otherwise be read out of bounds on some later frame.
        let got = out[0].shape();
        if map_size(got) != Some(self.output_size) {
            return Err(format!(
                "the model's output on this frame has shape {got:?}, not the {:?} depth map it gave at load (an output shape that depends on the input's values is not supported)",
                self.output_size
            ));
        }
        let view = out[0]
            .to_plain_array_view::<f32>()
            .map_err(|e| e.to_string())?;
        Ok(view.iter().copied().collect())
    }

    /// A fresh per-flight method (its own previous frame and flow state), in the paper's units.
    pub fn method(self: &Arc<Self>) -> OnnxMethod {
        self.method_in(crate::DepthUnits::Native)
    }

    /// A fresh per-flight method giving the planner `units` (metric: the sidecar's kind and scale
    /// read as metres; refuse kind `relative` before calling this, as [`crate::factory_in`] does).
    pub fn method_in(self: &Arc<Self>, units: crate::DepthUnits) -> OnnxMethod {
        OnnxMethod {
            model: self.clone(),
            units,
            prev: None,
            farneback: Farneback::new(FarnebackParams::default()).expect("default flow parameters"),
            field: FlowField::new(0, 0),
            have_flow: false,
            input: Vec::new(),
            raw: Vec::new(),
        }
    }
}

/// One flight's ONNX method.
pub struct OnnxMethod {
    model: Arc<OnnxModel>,
    units: crate::DepthUnits,
    /// The previous frame at the model's size.
    prev: Option<Vec<u8>>,
    farneback: Farneback,
    field: FlowField,
    have_flow: bool,
    input: Vec<f32>,
    /// The model's last raw output.
    raw: Vec<f32>,
}

impl OnnxMethod {
    /// Fill `self.input` from the current frame (already at the model's size).
    fn encode(&mut self, cur: &[u8]) -> Result<(), String> {
        let s = &self.model.sidecar;
        let [h, w] = s.input.size;
        let n = h * w;
        let wants_flow = s.input.order.contains(&Group::Flow);
        self.have_flow = false;
        if wants_flow {
            match &self.prev {
                Some(prev) => {
                    let gray = |img: &[u8]| -> Vec<u8> {
                        img.chunks_exact(3)
                            .map(|p| simrun_flow::rgb_to_gray_u8(p[0], p[1], p[2]))
                            .collect()
                    };
                    self.farneback
                        .calc_slices(w, h, &gray(prev), &gray(cur), &mut self.field)
                        .map_err(|e| format!("optical flow: {e}"))?;
                    self.have_flow = true;
                }
                None => {
                    self.field.resize(w, h);
                    self.field.fill_zero();
                }
            }
        }
        let c_total = s.in_channels();
        self.input.clear();
        self.input.resize(c_total * n, 0.0);
        let layout = s.input.layout;
        let mut put = |c: usize, i: usize, v: f32| match layout {
            Layout::Nchw => self.input[c * n + i] = v,
            Layout::Nhwc => self.input[i * c_total + c] = v,
        };
        let k = match s.input.scale {
            PixelScale::Unit => 1.0 / 255.0,
            PixelScale::Byte => 1.0,
        };
        let mut c0 = 0;
        for g in &s.input.order {
            match g {
                Group::Image | Group::Previous => {
                    let img = match g {
                        Group::Previous => self.prev.as_deref().unwrap_or(cur),
                        _ => cur,
                    };
                    for (i, px) in img.chunks_exact(3).enumerate() {
                        for c in 0..3 {
                            let src = match s.input.channels {
                                Channels::Rgb => c,
                                Channels::Bgr => 2 - c,
                            };
                            let v = (px[src] as f32 * k - s.input.mean[c]) / s.input.std[c];
                            put(c0 + c, i, v);
                        }
                    }
                }
                Group::Flow => {
                    for i in 0..n {
                        let (u, v) = self.field.get(i % w, i / w);
                        let f = |x: f32| {
                            if x.is_finite() {
                                x * s.input.flow_scale
                            } else {
                                0.0
                            }
                        };
                        put(c0, i, f(u));
                        put(c0 + 1, i, f(v));
                    }
                }
            }
            c0 += g.channels();
        }
        Ok(())
    }
}

impl DepthMethod for OnnxMethod {
    fn name(&self) -> &str {
        &self.model.name
    }
    fn needs_rgb(&self) -> bool {
        true
    }
    fn needs_previous(&self) -> bool {
        let o = &self.model.sidecar.input.order;
        o.contains(&Group::Previous) || o.contains(&Group::Flow)
    }
    fn flow(&self) -> Option<&FlowField> {
        self.have_flow.then_some(&self.field)
    }
    fn begin_flight(&mut self, _seed: u64) {
        self.prev = None;
        self.have_flow = false;
    }
    fn raw_output(&self) -> Option<crate::RawOutput<'_>> {
        let [h, w] = self.model.output_size;
        (self.raw.len() == w * h).then_some(crate::RawOutput {
            values: &self.raw,
            width: w,
            height: h,
            units: "the model's raw output (see the sidecar's [output] kind and scale)",
        })
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        let name = self.model.name.clone();
        let fail = |message: String| MethodError::Failed {
            method: name.clone(),
            message,
        };
        if !frame.has_rgb {
            return Err(fail("the renderer gave no colour frame".into()));
        }
        let [h, w] = self.model.sidecar.input.size;
        let cur = simrun_nets::input::resize_rgb_to(&frame.rgb, frame.width, frame.height, w, h);
        self.encode(&cur).map_err(fail)?;
        let mut values = self.model.infer(&self.input).map_err(fail)?;
        self.prev = Some(cur);
        self.raw.clear();
        self.raw.extend_from_slice(&values);
        let out_spec = &self.model.sidecar.output;
        for v in values.iter_mut() {
            if !v.is_finite() {
                return Err(fail(format!(
                    "the model's output holds a non-finite value ({v})"
                )));
            }
            let scaled = *v * out_spec.scale;
            if !scaled.is_finite() {
                return Err(fail(format!(
                    "the model's output {v} times the sidecar's [output] scale {} is not a finite number",
                    out_spec.scale
                )));
            }
            *v = match out_spec.kind {
                OutputKind::Metric | OutputKind::Relative => scaled,
                OutputKind::Inverse | OutputKind::Disparity => 1.0 / scaled.max(1e-6),
            };
        }
        crate::to_planner_units(&mut values, self.units);
        let [oh, ow] = self.model.output_size;
        simrun_nets::input::resize_nearest_from(&values, ow, oh, frame.width, frame.height, out);
        Ok(())
    }
}
