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
use tract_onnx::tract_hir::infer::Factoid;
use tract_onnx::tract_hir::internal::DimLike;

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

/// The values of an output of `b` maps of `size`, flattened; checked on every inference, not only
/// at load: a model whose output shape depends on its input's values would otherwise be read out of
/// bounds on some later frame.
fn checked_output(out: &Tensor, b: usize, size: [usize; 2]) -> Result<Vec<f32>, String> {
    let got = out.shape();
    if batch_map_size(got, b) != Some(size) {
        return Err(format!(
            "the model's output on this frame has shape {got:?}, not the {size:?} depth map{} it gave at load (an output shape that depends on the input's values is not supported)",
            if b > 1 { " per frame" } else { "" }
        ));
    }
    let view = out
        .to_plain_array_view::<f32>()
        .map_err(|e| e.to_string())?;
    Ok(view.iter().copied().collect())
}

/// The model's pass of a batched run: the flights' input tensors stacked along the batch
/// dimension and run through tract once. A model with a dynamic batch has a plan for each power of
/// two below the run's batch and for the batch itself, each made when first needed, and a batch
/// runs on the smallest that holds it, padded with copies of its first frame (their outputs are
/// dropped); a model of a fixed batch always runs at it.
pub struct OnnxCore {
    model: Arc<OnnxModel>,
    plans: Vec<(usize, Option<Arc<TypedRunnableModel>>)>,
    per: usize,
    map: usize,
    input: Vec<f32>,
    output: Vec<f32>,
}

impl OnnxCore {
    /// The plan for a batch of `n`: its size and the plan.
    fn plan(&mut self, n: usize) -> Result<(usize, Arc<TypedRunnableModel>), String> {
        let m = &self.model;
        let slot = self
            .plans
            .iter_mut()
            .find(|(k, _)| *k >= n)
            .ok_or_else(|| format!("a batch of {n} is beyond the run's batch"))?;
        let size = slot.0;
        if slot.1.is_none() {
            slot.1 = Some(if size == m.own {
                m.plan.clone()
            } else {
                plan_for(&m.bytes, &m.sidecar.batch_shape(size), &m.path)?
            });
        }
        Ok((size, slot.1.clone().expect("made above")))
    }
}

impl crate::batch::Core for OnnxCore {
    type Item<'a> = [f32];
    fn put(&mut self, k: usize, item: &[f32]) -> Result<(), String> {
        if item.len() != self.per {
            return Err(format!(
                "an input of {} values, not {}",
                item.len(),
                self.per
            ));
        }
        self.input[k * self.per..(k + 1) * self.per].copy_from_slice(item);
        Ok(())
    }
    fn run(&mut self, n: usize) -> Result<(), String> {
        let (size, plan) = self.plan(n.max(1))?;
        let per = self.per;
        for k in n.max(1)..size {
            self.input.copy_within(0..per, k * per);
        }
        let shape = self.model.sidecar.batch_shape(size);
        let t = Tensor::from_shape(&shape, &self.input[..size * per]).map_err(|e| e.to_string())?;
        let out = plan.run(tvec![t.into()]).map_err(|e| format!("{e:#}"))?;
        self.output = checked_output(&out[0], size, self.model.output_size)?;
        Ok(())
    }
    fn take(&mut self, k: usize, out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(&self.output[k * self.map..(k + 1) * self.map]);
    }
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
    #[serde(deserialize_with = "simrun_world::strict::exactly")]
    pub size: [usize; 2],
    #[serde(default = "nchw")]
    pub layout: Layout,
    #[serde(default = "rgb")]
    pub channels: Channels,
    #[serde(default = "unit")]
    pub scale: PixelScale,
    #[serde(default, deserialize_with = "simrun_world::strict::exactly")]
    pub mean: [f32; 3],
    #[serde(default = "ones", deserialize_with = "simrun_world::strict::exactly")]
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
    /// The batch a batched run of this model uses unless `--batch` says otherwise (the model's
    /// input must have a batch dimension of that size, or a dynamic one).
    #[serde(default)]
    pub batch: Option<usize>,
    pub input: InputSpec,
    pub output: OutputSpec,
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
        if let Some(b) = s.batch
            && !(1..=crate::MAX_BATCH).contains(&b)
        {
            return bad(format!("batch = {b}: give 1 to {}", crate::MAX_BATCH));
        }
        Ok(s)
    }

    /// Channels of the input tensor.
    pub fn in_channels(&self) -> usize {
        self.input.order.iter().map(|g| g.channels()).sum()
    }

    /// The input tensor's shape for one frame.
    pub fn input_shape(&self) -> [usize; 4] {
        self.batch_shape(1)
    }

    /// The input tensor's shape for a batch of `n` frames.
    pub fn batch_shape(&self, n: usize) -> [usize; 4] {
        let ([h, w], c) = (self.input.size, self.in_channels());
        match self.input.layout {
            Layout::Nchw => [n, c, h, w],
            Layout::Nhwc => [n, h, w, c],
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
    /// The batch dimension of the model's input.
    pub batch_dim: BatchDim,
    /// The model file, for the plan of a batched run.
    bytes: Arc<[u8]>,
    /// The batch the model's own plan runs at: 1, or its fixed batch.
    own: usize,
    plan: Arc<TypedRunnableModel>,
}

/// The batch dimension of a model's input, as the model declares it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BatchDim {
    /// A batch of 1: the model runs one frame at a time.
    None,
    /// A fixed batch of this many frames.
    Fixed(usize),
    /// A dynamic batch (a symbol, or undeclared): any batch.
    Dynamic,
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

/// The size of each of `b` depth maps in an output of `shape` (the batch first).
fn batch_map_size(shape: &[usize], b: usize) -> Option<[usize; 2]> {
    match shape {
        _ if b == 1 => map_size(shape),
        [n, rest @ ..] if *n == b && rest.len() >= 2 => {
            let mut one = vec![1];
            one.extend_from_slice(rest);
            map_size(&one)
        }
        _ => None,
    }
}

/// tract's runnable plan of the model in `bytes` on an input of `shape`, with every tensor whose
/// shape tract knows after optimisation checked against simrun's budget before any is allocated:
/// an upsampling or tiling bomb is an error here, not an abort in the allocator.
fn plan_for(bytes: &[u8], shape: &[usize], path: &Path) -> Result<Arc<TypedRunnableModel>, String> {
    let cannot = |e: tract_onnx::prelude::TractError| {
        format!(
            "{}: tract cannot run the model on input {shape:?} (the sidecar's input.size, layout and order, and the batch): {e:#}",
            path.display()
        )
    };
    let typed = tract_onnx::onnx()
        .model_for_read(&mut &bytes[..])
        .and_then(|m| m.with_input_fact(0, f32::fact(shape).into()))
        .and_then(|m| m.into_optimized())
        .map_err(cannot)?;
    for node in typed.nodes() {
        for o in &node.outputs {
            let Some(dims) = o.fact.shape.as_concrete() else {
                continue;
            };
            let bytes = dims
                .iter()
                .try_fold(o.fact.datum_type.size_of(), |a, &d| a.checked_mul(d));
            if bytes.is_none_or(|b| b > MAX_TENSOR_BYTES) {
                return Err(format!(
                    "{}: node `{}` makes a tensor of shape {dims:?} ({}), over simrun's budget of {} MiB a tensor",
                    path.display(),
                    node.name,
                    bytes.map_or("beyond 2^64 bytes".into(), |b| format!("{} MiB", b >> 20)),
                    MAX_TENSOR_BYTES >> 20
                ));
            }
        }
    }
    typed.into_runnable().map_err(cannot)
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
        batch: model.sidecar.batch,
    };
    let f: crate::Factory =
        Arc::new(move || Ok(Box::new(model.method_in(units)) as Box<dyn crate::DepthMethod>));
    Ok((f, Some(file)))
}

/// The `onnx:` entry's batched constructor: the model stacked `B` frames a run through tract,
/// when its input has a dynamic batch dimension or a fixed one of `B`; a model with a batch of 1
/// runs unbatched, with a note saying so.
pub fn construct_batched(
    spec: &str,
    setup: &crate::Setup<'_>,
    asked: Option<usize>,
    _threads: usize,
) -> Result<crate::Batching, MethodError> {
    let model = Arc::new(OnnxModel::load(spec)?);
    let fail = |message: String| MethodError::Failed {
        method: model.name.clone(),
        message,
    };
    let (b, note) = model.batch_for(asked).map_err(fail)?;
    let Some(b) = b else {
        return Ok(crate::Batching {
            batched: None,
            note,
        });
    };
    let core = model.core(b).map_err(fail)?;
    let units = setup.units;
    let batched = crate::batch::Batched::over(core, b, move |ls| {
        let mut m = model.method_in(units);
        m.batch = Some(ls);
        Box::new(m)
    });
    Ok(crate::Batching {
        batched: Some(batched),
        note,
    })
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
                "cannot read the sidecar {} ({e}); it says what the model takes and gives (see the user guide, docs/src/estimators.md)",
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
        // would run at another size, but not as the exporter meant), apart from its batch.
        let fact = model.input_fact(0).ok();
        let batch_dim = match fact
            .and_then(|f| f.shape.dim(0))
            .and_then(|d| d.concretize())
            .and_then(|d| d.to_usize().ok())
        {
            None => BatchDim::Dynamic,
            Some(1) => BatchDim::None,
            Some(n) => BatchDim::Fixed(n),
        };
        let declared = fact.and_then(|f| {
            let dims: Option<Vec<usize>> = f
                .shape
                .dims()
                .skip(1)
                .map(|d| d.concretize().and_then(|d| d.to_usize().ok()))
                .collect();
            (!f.shape.is_open()).then_some(dims).flatten()
        });
        if let Some(d) = declared
            && (d.len() != 3 || d.as_slice() != &shape[1..])
        {
            let batch = match batch_dim {
                BatchDim::Dynamic => "N".to_string(),
                BatchDim::None => "1".to_string(),
                BatchDim::Fixed(n) => n.to_string(),
            };
            let dims: Vec<String> = d.iter().map(|v| v.to_string()).collect();
            return Err(fail(format!(
                "{}: the model's input is [{batch}, {}], but the sidecar {} describes {shape:?} (input.size, layout and order; the batch apart)",
                path.display(),
                dims.join(", "),
                side.display(),
            )));
        }
        if let (Some(b), BatchDim::None) = (sidecar.batch, batch_dim)
            && b > 1
        {
            return Err(fail(format!(
                "{}: the sidecar {} asks for batch = {b}, but the model's input has a batch of 1 (export it with a dynamic batch dimension)",
                path.display(),
                side.display()
            )));
        }
        // A model of a fixed batch runs at that batch (one frame is padded to it).
        let own = match batch_dim {
            BatchDim::Fixed(n) => n,
            _ => 1,
        };
        let model_bytes: Arc<[u8]> = bytes.clone().into();
        let plan = plan_for(&model_bytes, &sidecar.batch_shape(own), &path).map_err(fail)?;
        let mut m = OnnxModel {
            name: name.clone(),
            path: path.clone(),
            digest: {
                let mut both = bytes;
                both.push(0);
                both.extend_from_slice(text.as_bytes());
                simrun_hash::fnv1a64(&both)
            },
            sidecar,
            output_size: [0, 0],
            latency_ms: 0.0,
            batch_dim,
            bytes: model_bytes,
            own,
            plan,
        };
        let out_shape = m.run_zeros().map_err(|e| {
            fail(format!(
                "{}: the model fails on input {:?}: {e}",
                path.display(),
                m.sidecar.batch_shape(own)
            ))
        })?;
        m.output_size = batch_map_size(&out_shape, own).ok_or_else(|| {
            fail(format!(
                "{}: output shape {out_shape:?} is not one depth map per frame (HxW, 1xHxW, 1x1xHxW or 1xHxWx1, with the batch first)",
                path.display()
            ))
        })?;
        // The latency: the median of a few timed runs after the one above.
        let mut times: Vec<f64> = (0..9)
            .map(|_| {
                let t0 = Instant::now();
                let _ = m.run_zeros();
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        m.latency_ms = times[times.len() / 2] as f32;
        Ok(m)
    }

    /// The model's own plan on an input of zeros: the output's shape.
    fn run_zeros(&self) -> Result<Vec<usize>, String> {
        let shape = self.sidecar.batch_shape(self.own);
        let t = Tensor::zero::<f32>(&shape).map_err(|e| e.to_string())?;
        let out = self
            .plan
            .run(tvec![t.into()])
            .map_err(|e| format!("{e:#}"))?;
        let first = out.first().ok_or("no output")?;
        if first.datum_type() != f32::datum_type() {
            return Err(format!("output is {:?}, not f32", first.datum_type()));
        }
        Ok(first.shape().to_vec())
    }

    /// The batch a batched run flies at when asked for `asked` (`--batch`; `None`: the sidecar's
    /// `batch`), with a note when the model cannot run it: `None` for an unbatched run.
    pub fn batch_for(
        &self,
        asked: Option<usize>,
    ) -> Result<(Option<usize>, Option<String>), String> {
        let Some(b) = asked.or(self.sidecar.batch) else {
            return Ok((None, None));
        };
        match self.batch_dim {
            BatchDim::Dynamic => Ok((Some(b), None)),
            BatchDim::Fixed(n) if n == b => Ok((Some(b), None)),
            BatchDim::Fixed(n) => Err(format!(
                "{}: the model's input has a fixed batch of {n}; fly it with --batch {n}, not {b}",
                self.path.display()
            )),
            BatchDim::None => Ok((
                None,
                (b > 1).then(|| {
                    format!(
                        "{}: the model's input has a batch of 1, so it runs one frame at a time (batch 1), not batched at {b}; export it with a dynamic batch dimension to batch it",
                        self.path.display()
                    )
                }),
            )),
        }
    }

    /// The batched network pass of a run at batch `b` (see [`OnnxModel::batch_for`]).
    pub fn core(self: &Arc<Self>, b: usize) -> Result<OnnxCore, String> {
        let sizes = match self.batch_dim {
            BatchDim::Fixed(n) => vec![n],
            _ => {
                let mut v: Vec<usize> = std::iter::successors(Some(1usize), |k| Some(k * 2))
                    .take_while(|&k| k < b)
                    .collect();
                v.push(b);
                v
            }
        };
        let per: usize = self.sidecar.input_shape().iter().product();
        let [h, w] = self.output_size;
        let mut core = OnnxCore {
            model: self.clone(),
            plans: sizes.into_iter().map(|n| (n, None)).collect(),
            per,
            map: h * w,
            input: vec![0.0; per * b.max(self.own)],
            output: Vec::new(),
        };
        // The full batch's plan now, so that a model tract cannot batch fails before any flight.
        core.plan(b)?;
        Ok(core)
    }

    /// Run the model on one input tensor (the sidecar's shape, flattened); returns the output
    /// flattened. The raw door, used to compare with other runtimes. A model of a fixed batch runs
    /// the frame padded to its batch.
    pub fn infer(&self, input: &[f32]) -> Result<Vec<f32>, String> {
        let padded;
        let input = if self.own > 1 {
            padded = input.repeat(self.own);
            &padded[..]
        } else {
            input
        };
        let t = Tensor::from_shape(&self.sidecar.batch_shape(self.own), input)
            .map_err(|e| e.to_string())?;
        let out = self
            .plan
            .run(tvec![t.into()])
            .map_err(|e| format!("{e:#}"))?;
        let mut values = checked_output(&out[0], self.own, self.output_size)?;
        values.truncate(self.output_size[0] * self.output_size[1]);
        Ok(values)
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
            batch: None,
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
    /// The batched run's rendezvous, in a batched run.
    batch: Option<Arc<crate::batch::Lockstep<OnnxCore>>>,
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
        let mut values = match &self.batch {
            None => self.model.infer(&self.input),
            Some(ls) => {
                let mut v = Vec::new();
                ls.estimate(&self.input[..], &mut v).map(|()| v)
            }
        }
        .map_err(fail)?;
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
