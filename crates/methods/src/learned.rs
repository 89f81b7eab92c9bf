//! The learned monocular estimators as depth methods: a trained network (see `simrun-nets`) run on
//! every control tick.
//!
//! The network sees the frame resized to its input size (and, for `ours` and `pix2pix-flow`, the
//! optical flow from the previous frame) and estimates depth in metres. As in the paper, the planner
//! then gets a *relative* map: each frame's estimate is rescaled to span 0 (its nearest pixel) to 255
//! (its farthest), and resized back to the camera's resolution (nearest neighbour). Under metric
//! depth units ([`crate::DepthUnits::Metric`]) it gets the network's metres instead, clipped to
//! 0-255 m and resized the same way. The network's output becomes metres by its weights file's
//! target encoding (`linear` or `log`, [`simrun_nets::DepthEncoding`]), in the batched pass too.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use simrun_camera::Frame;
use simrun_nets::fast::FastNet;
use simrun_nets::{Estimator, Generator, NetConfig};

use crate::{DepthMethod, MethodError};

/// Where `simrun` finds a method's weights unless told otherwise: `results/models/<name>.bin`, found
/// by [`locate`]. When it is nowhere, the working directory's path (the error then lists every place
/// looked in).
pub fn default_weights(name: &str) -> PathBuf {
    let rel = PathBuf::from(format!("results/models/{name}.bin"));
    locate(&rel).unwrap_or(rel)
}

/// The places a path of the repository (`results/models/ours.bin`, `scenarios/ci.toml`) is looked
/// for, in order: the working directory, `$SIMRUN_HOME`, and the repository this binary was built
/// from. An absolute path is only itself.
pub fn search_path(rel: &Path) -> Vec<PathBuf> {
    if rel.is_absolute() {
        return vec![rel.to_path_buf()];
    }
    let mut v = vec![rel.to_path_buf()];
    if let Some(home) = std::env::var_os("SIMRUN_HOME").filter(|h| !h.is_empty()) {
        v.push(Path::new(&home).join(rel));
    }
    v.push(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(rel),
    );
    v
}

/// The first place in [`search_path`] where `rel` exists. A path found in the working directory stays
/// relative, as result files record it.
pub fn locate(rel: &Path) -> Option<PathBuf> {
    search_path(rel).into_iter().find(|p| p.exists())
}

/// "looked in A, B and C" for an error message.
pub fn looked_in(rel: &Path) -> String {
    let v: Vec<String> = search_path(rel)
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    format!(
        "looked in {} (set SIMRUN_HOME to the repository to find it from anywhere)",
        v.join(", ")
    )
}

/// A loaded network, shared by every flight of a run.
pub struct LearnedModel {
    pub name: String,
    pub path: PathBuf,
    pub config: NetConfig,
    /// FNV-1a 64 of the weights file: identifies the weights in results and journals.
    pub digest: u64,
    pub meta: serde_json::Value,
    net: Generator,
    fast: Arc<FastNet>,
}

/// A learned method's constructor (its registry entry's `make`): its weights loaded once, from
/// `setup.weights` or [`default_weights`], for all flights.
pub fn construct(
    name: &str,
    setup: &crate::Setup<'_>,
) -> Result<(crate::Factory, Option<crate::ModelFile>), MethodError> {
    let path = setup
        .weights
        .map(Path::to_path_buf)
        .unwrap_or_else(|| default_weights(name));
    let model = Arc::new(LearnedModel::load(name, &path)?);
    let file = crate::ModelFile {
        path: model.path.clone(),
        digest: model.digest,
        measured_latency_ms: None,
        batch: None,
    };
    let units = setup.units;
    let f: crate::Factory =
        Arc::new(move || Ok(Box::new(model.method_in(units)) as Box<dyn crate::DepthMethod>));
    Ok((f, Some(file)))
}

/// A learned method's batched constructor: each flight encodes its own frame (resizing, and the
/// optical flow from its own previous frame), and the batch's inputs go through the network in
/// one [`NetCore`] pass. No batch asked: unbatched.
pub fn construct_batched(
    name: &str,
    setup: &crate::Setup<'_>,
    asked: Option<usize>,
    threads: usize,
) -> Result<crate::Batching, MethodError> {
    let Some(b) = asked else {
        return Ok(crate::Batching {
            batched: None,
            note: None,
        });
    };
    let path = setup
        .weights
        .map(Path::to_path_buf)
        .unwrap_or_else(|| default_weights(name));
    let model = Arc::new(LearnedModel::load(name, &path)?);
    let core = NetCore::new(model.fast.clone(), &model.config, b, threads).map_err(|e| {
        MethodError::Failed {
            method: name.into(),
            message: e,
        }
    })?;
    let units = setup.units;
    let batched = crate::batch::Batched::over(core, b, move |ls| {
        let mut m = model.method_in(units);
        m.batch = Some(ls);
        Box::new(m)
    });
    Ok(crate::Batching {
        batched: Some(batched),
        note: None,
    })
}

/// A learned network's pass of a batched run: each place's input through the compiled network,
/// the places of a batch spread over the run's threads, each place with its own workspace. The
/// compiled network is batch-1 code, so on the CPU a batch computes what the flights would have
/// computed one by one, on as many threads; it runs a built-in network in the same lockstep as an
/// ONNX model or a Python callable.
pub struct NetCore {
    fast: Arc<FastNet>,
    /// The network's size and output encoding (its weights file's).
    config: NetConfig,
    inputs: Vec<simrun_nets::input::NetInput>,
    places: Vec<(simrun_nets::fast::Workspace, Vec<f32>, Vec<f32>)>,
    pool: rayon::ThreadPool,
}

impl NetCore {
    /// The pass of batches of up to `b` inputs of the network `config` describes (its size and
    /// output encoding), on `threads` threads.
    pub fn new(
        fast: Arc<FastNet>,
        config: &NetConfig,
        b: usize,
        threads: usize,
    ) -> Result<NetCore, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()
            .map_err(|e| format!("cannot build the network's thread pool: {e}"))?;
        Ok(NetCore {
            fast,
            config: config.clone(),
            inputs: vec![Default::default(); b],
            places: (0..b).map(|_| Default::default()).collect(),
            pool,
        })
    }
}

impl crate::batch::Core for NetCore {
    type Item<'a> = simrun_nets::input::NetInput;
    fn put(&mut self, k: usize, item: &simrun_nets::input::NetInput) -> Result<(), String> {
        self.inputs[k].image.clone_from(&item.image);
        self.inputs[k].flow.clone_from(&item.flow);
        Ok(())
    }
    fn run(&mut self, n: usize) -> Result<(), String> {
        use rayon::prelude::*;
        let (fast, config) = (&self.fast, &self.config);
        let (places, inputs) = (&mut self.places[..n], &self.inputs[..n]);
        self.pool.install(|| {
            places
                .par_iter_mut()
                .zip(inputs)
                .for_each(|((ws, raw, out), input)| {
                    simrun_nets::estimator::metres(fast, ws, config, input, raw, out)
                })
        });
        Ok(())
    }
    fn take(&mut self, k: usize, out: &mut Vec<f32>) {
        out.clone_from(&self.places[k].2);
    }
}

impl LearnedModel {
    /// Load the weights of method `name` from `path`; the file's network must be that method's.
    pub fn load(name: &str, path: &Path) -> Result<LearnedModel, MethodError> {
        let fail = |message: String| MethodError::Failed {
            method: name.into(),
            message,
        };
        let kind = simrun_nets::ModelKind::from_name(name)
            .ok_or_else(|| MethodError::Unknown(name.into()))?;
        let bytes = std::fs::read(path).map_err(|e| {
            let looked = if path == default_weights(name) && !path.exists() {
                format!(" ({})", looked_in(path))
            } else {
                String::new()
            };
            fail(format!(
                "cannot read weights file {}: {e}{looked}; train one with `simrun train --model \
                 {name}` or pass `--weights FILE`",
                path.display()
            ))
        })?;
        let file = simrun_nets::io::Container::from_bytes(&bytes, path)
            .map_err(|e| fail(e.to_string()))?;
        if file.config.kind != kind {
            return Err(fail(format!(
                "weights file {} holds a `{}` network, not `{name}`",
                path.display(),
                file.config.kind
            )));
        }
        let (config, net, meta) =
            simrun_nets::model::generator_from_file(file, path, &simrun_nets::cpu())
                .map_err(|e| fail(e.to_string()))?;
        let fast = Arc::new(FastNet::new(&net));
        Ok(LearnedModel {
            name: name.into(),
            path: path.to_path_buf(),
            config,
            digest: simrun_hash::fnv1a64(&bytes),
            meta,
            net,
            fast,
        })
    }

    /// A fresh per-flight method (its own flow state and previous frame), in the paper's units.
    pub fn method(self: &Arc<Self>) -> LearnedMethod {
        self.method_in(crate::DepthUnits::Native)
    }

    /// A fresh per-flight method giving the planner `units`: the relative 0-255 map, or the
    /// network's own metres clipped to 0-255 m.
    pub fn method_in(self: &Arc<Self>, units: crate::DepthUnits) -> LearnedMethod {
        LearnedMethod {
            model: self.clone(),
            units,
            estimator: Estimator::with_fast(
                self.config.clone(),
                self.net.clone(),
                self.fast.clone(),
                simrun_nets::cpu(),
            ),
            raw: Vec::new(),
            batch: None,
        }
    }
}

/// One flight's learned method.
pub struct LearnedMethod {
    model: Arc<LearnedModel>,
    units: crate::DepthUnits,
    estimator: Estimator,
    /// The network's last output (m, at its own size).
    raw: Vec<f32>,
    /// The batched run's rendezvous, in a batched run.
    batch: Option<Arc<crate::batch::Lockstep<NetCore>>>,
}

/// Rescale `metres` to span 0..=255 (nearest pixel 0, farthest 255); a constant map reads 255.
pub fn relative_0_255(metres: &mut [f32]) {
    let (lo, hi) = metres
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let span = hi - lo;
    for v in metres.iter_mut() {
        *v = if span > 1e-6 {
            (*v - lo) / span * 255.0
        } else {
            255.0
        };
    }
}

impl DepthMethod for LearnedMethod {
    fn name(&self) -> &str {
        &self.model.name
    }
    fn needs_rgb(&self) -> bool {
        true
    }
    fn needs_previous(&self) -> bool {
        simrun_nets::input::needs_flow(&self.model.config)
    }
    fn flow(&self) -> Option<&crate::FlowField> {
        self.estimator.last_flow()
    }
    fn begin_flight(&mut self, _seed: u64) {
        self.estimator.reset();
    }
    fn raw_output(&self) -> Option<crate::RawOutput<'_>> {
        let n = self.model.config.size;
        (self.raw.len() == n * n).then_some(crate::RawOutput {
            values: &self.raw,
            width: n,
            height: n,
            units: "metres (the network's depth at its own size)",
        })
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        if !frame.has_rgb {
            return Err(MethodError::Failed {
                method: self.model.name.clone(),
                message: "the renderer gave no colour frame".into(),
            });
        }
        let fail = |message: String| MethodError::Failed {
            method: self.model.name.clone(),
            message,
        };
        let mut metres = match &self.batch {
            None => self
                .estimator
                .estimate(&frame.rgb, frame.width, frame.height)
                .map_err(|e| fail(e.to_string()))?,
            Some(ls) => {
                let input = self
                    .estimator
                    .encode_next(&frame.rgb, frame.width, frame.height)
                    .map_err(|e| fail(e.to_string()))?;
                let mut m = Vec::new();
                ls.estimate(&input, &mut m).map_err(fail)?;
                m
            }
        };
        self.raw.clear();
        self.raw.extend_from_slice(&metres);
        crate::to_planner_units(&mut metres, self.units);
        simrun_nets::input::resize_nearest(
            &metres,
            self.model.config.size,
            frame.width,
            frame.height,
            out,
        );
        Ok(())
    }
}
