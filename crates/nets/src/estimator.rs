//! Inference: a loaded network turning camera frames into depth in metres, one frame at a time. The
//! output is decoded by the network's own target encoding ([`NetConfig::encoding`], from its weights
//! file's header).

use std::path::Path;
use std::sync::Arc;

use burn::prelude::*;

use crate::NetError;
use crate::config::NetConfig;
use crate::fast::{FastNet, Workspace};
use crate::input::{Encoder, NetInput, resize_rgb, stack, to_metres};
use crate::model::{Generator, load_generator};

/// A network ready for inference (batch norm in inference mode, no autodiff). Frames run through
/// the network compiled by [`FastNet`]; the burn module stays as the reference
/// ([`Estimator::run_reference`]).
pub struct Estimator {
    cfg: NetConfig,
    net: Generator,
    fast: Arc<FastNet>,
    workspace: Workspace,
    raw: Vec<f32>,
    encoder: Encoder,
    device: Device,
    prev: Option<Vec<u8>>,
}

impl Estimator {
    pub fn new(cfg: NetConfig, net: Generator, device: Device) -> Estimator {
        let net = net.valid();
        let fast = Arc::new(FastNet::new(&net));
        Estimator::with_fast(cfg, net, fast, device)
    }

    /// An estimator sharing an already compiled network (one per flight worker, one compilation per
    /// run).
    pub fn with_fast(
        cfg: NetConfig,
        net: Generator,
        fast: Arc<FastNet>,
        device: Device,
    ) -> Estimator {
        Estimator {
            encoder: Encoder::new(&cfg),
            net: net.valid(),
            fast,
            workspace: Workspace::default(),
            raw: Vec::new(),
            cfg,
            device,
            prev: None,
        }
    }

    /// Load a weights file on `device`.
    pub fn load(path: &Path, device: Device) -> Result<Estimator, NetError> {
        let (cfg, net, _) = load_generator(path, &device)?;
        Ok(Estimator::new(cfg, net, device))
    }

    pub fn config(&self) -> &NetConfig {
        &self.cfg
    }

    /// The optical flow the network saw on the last frame (flow networks only).
    pub fn last_flow(&self) -> Option<&simrun_flow::FlowField> {
        self.encoder.last_flow()
    }

    /// Forget the previous frame (a new flight starts).
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// Run the network on one encoded input; depth in metres, `size x size`.
    pub fn run(&mut self, input: &NetInput) -> Vec<f32> {
        let mut out = Vec::new();
        metres(
            &self.fast,
            &mut self.workspace,
            &self.cfg,
            input,
            &mut self.raw,
            &mut out,
        );
        out
    }

    /// The compiled network (shared with a batched run's network pass).
    pub fn fast(&self) -> &Arc<FastNet> {
        &self.fast
    }

    /// [`Estimator::run`] through the burn module (the reference the fast path is tested against).
    pub fn run_reference(&self, input: &NetInput) -> Vec<f32> {
        let s = self.cfg.size;
        let image = stack(&[&input.image], 3, s, &self.device);
        let flow = (!input.flow.is_empty()).then(|| stack(&[&input.flow], 2, s, &self.device));
        let out = self.net.forward(image, flow);
        out.into_data()
            .try_into_vec::<f32>()
            .expect("f32 output")
            .into_iter()
            .map(|v| to_metres(v, self.cfg.encoding))
            .collect()
    }

    /// Make `rgb` (`w x h`) the previous frame of the next [`Estimator::estimate`] without running
    /// the network on it (a sequence that starts mid-way, as a KITTI test frame does). The next
    /// estimate is the one it would be after an `estimate` of this frame: the flow reads only the
    /// two frames. Networks without flow ignore it.
    pub fn set_previous(&mut self, rgb: &[u8], w: usize, h: usize) {
        if self.encoder.needs_flow() {
            self.prev = Some(resize_rgb(rgb, w, h, self.cfg.size));
        }
    }

    /// Depth in metres (`size x size`) for the next frame of a sequence (`w x h` RGB). The previous
    /// frame given to the flow is the one of the last call (none after [`Estimator::reset`]).
    pub fn estimate(&mut self, rgb: &[u8], w: usize, h: usize) -> Result<Vec<f32>, NetError> {
        let input = self.encode_next(rgb, w, h)?;
        Ok(self.run(&input))
    }

    /// [`Estimator::estimate`] through the burn module.
    pub fn estimate_reference(
        &mut self,
        rgb: &[u8],
        w: usize,
        h: usize,
    ) -> Result<Vec<f32>, NetError> {
        let input = self.encode_next(rgb, w, h)?;
        Ok(self.run_reference(&input))
    }

    /// The network input for the next frame of a sequence (`w x h` RGB), as [`Estimator::estimate`]
    /// makes it (the flow from the previous frame), without running the network: a batched run
    /// runs it on many flights' inputs at once ([`metres`]).
    pub fn encode_next(&mut self, rgb: &[u8], w: usize, h: usize) -> Result<NetInput, NetError> {
        let small = resize_rgb(rgb, w, h, self.cfg.size);
        let input = self.encoder.encode(self.prev.as_deref(), &small)?;
        if self.encoder.needs_flow() {
            self.prev = Some(small);
        }
        Ok(input)
    }
}

/// Depth in metres (`size x size`, into `out`) of one encoded input through the compiled network
/// of configuration `cfg` (its size, and the encoding its output decodes by), with `ws` and `raw`
/// as scratch: what [`Estimator::run`] computes, for callers that keep their own workspaces (a
/// batched run, one per place of the batch).
pub fn metres(
    fast: &FastNet,
    ws: &mut Workspace,
    cfg: &NetConfig,
    input: &NetInput,
    raw: &mut Vec<f32>,
    out: &mut Vec<f32>,
) {
    fast.forward(ws, cfg.size, &input.image, &input.flow, raw);
    out.clear();
    let encoding = cfg.encoding;
    out.extend(raw.iter().map(|&v| to_metres(v, encoding)));
}
