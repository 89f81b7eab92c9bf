//! From camera frames to network tensors and back: resizing, normalisation, optical flow, and the
//! flow-pixel embedding of `pix2pix-flow`. Training and the closed loop share these functions, so a
//! network sees exactly the same encoding in both.
//!
//! - RGB: resized to `size x size` with a box filter (the mean of each block when the frame is an
//!   integer multiple of it, of the pixels each output pixel covers otherwise), then `v / 127.5 - 1`
//!   into `[-1, 1]`, planar `CHW`.
//! - Flow (`ours`): Farnebäck with OpenCV's usual parameters (`FarnebackParams::default()`) between the
//!   previous and the current resized frame (grey), each component divided by
//!   [`NetConfig::flow_max_px`] and clamped to `[-1, 1]`, planar `[u, v]`. With no previous frame
//!   (the first tick) the flow is zero.
//! - `pix2pix-flow`: every `flow_grid`-th pixel in x and y (starting at 0, 0) has all three channels
//!   replaced by the flow magnitude, `min(|f| / flow_max_px, 1)` mapped to `[-1, 1]`.
//! - Depth targets: by the configuration's [`DepthEncoding`]: `linear` (the paper's) clamps metres
//!   to `[0, 255]` (sky and no return read 255), divides by 255 and maps to `[-1, 1]`; `log` maps
//!   the log of metres in `[0.5, 255]` to `[-1, 1]` (formulas at [`DepthEncoding`]).
//!   [`to_metres`] inverts either. Depth is resized with the minimum of each block, so thin near
//!   obstacles survive.

use burn::prelude::*;
use simrun_flow::{Farneback, FarnebackParams, FlowField};

use crate::NetError;
use crate::config::{DepthEncoding, ModelKind, NetConfig};

/// Resize interleaved RGB `w x h` to `size x size`.
pub fn resize_rgb(rgb: &[u8], w: usize, h: usize, size: usize) -> Vec<u8> {
    resize_rgb_to(rgb, w, h, size, size)
}

/// Resize interleaved RGB `w x h` to `ow x oh` with a box filter: output pixel `x` is the mean
/// (rounded) of source columns `x * w / ow .. (x + 1) * w / ow`, and likewise for rows, so when the
/// sizes divide it is the mean of each `w / ow x h / oh` block. Enlarging a side takes the source pixel
/// `x * w / ow` (nearest, rounding down).
pub fn resize_rgb_to(rgb: &[u8], w: usize, h: usize, ow: usize, oh: usize) -> Vec<u8> {
    assert_eq!(rgb.len(), w * h * 3, "rgb buffer size");
    if (w, h) == (ow, oh) {
        return rgb.to_vec();
    }
    // The source span of output index `i` of `n` over a side of `len`; never empty.
    let span = |i: usize, n: usize, len: usize| {
        let a = i * len / n;
        a..((i + 1) * len / n).max(a + 1)
    };
    let mut out = vec![0u8; ow * oh * 3];
    for y in 0..oh {
        let rows = span(y, oh, h);
        for x in 0..ow {
            let cols = span(x, ow, w);
            let area = (rows.len() * cols.len()) as u32;
            let mut acc = [0u32; 3];
            for yy in rows.clone() {
                for xx in cols.clone() {
                    let p = (yy * w + xx) * 3;
                    for c in 0..3 {
                        acc[c] += rgb[p + c] as u32;
                    }
                }
            }
            for c in 0..3 {
                out[(y * ow + x) * 3 + c] = ((acc[c] + area / 2) / area) as u8;
            }
        }
    }
    out
}

/// Resize planar depth `w x h` to `size x size` with the minimum of each source block.
pub fn resize_depth_min(depth: &[f32], w: usize, h: usize, size: usize) -> Vec<f32> {
    assert_eq!(depth.len(), w * h, "depth buffer size");
    if w == size && h == size {
        return depth.to_vec();
    }
    let mut out = vec![f32::INFINITY; size * size];
    for y in 0..size {
        let (y0, y1) = (y * h / size, ((y + 1) * h / size).max(y * h / size + 1));
        for x in 0..size {
            let (x0, x1) = (x * w / size, ((x + 1) * w / size).max(x * w / size + 1));
            let mut m = f32::INFINITY;
            for yy in y0..y1.min(h) {
                for xx in x0..x1.min(w) {
                    m = m.min(depth[yy * w + xx]);
                }
            }
            out[y * size + x] = m;
        }
    }
    out
}

/// Nearest-neighbour upsampling of a `size x size` map to `w x h`.
pub fn resize_nearest(src: &[f32], size: usize, w: usize, h: usize, out: &mut Vec<f32>) {
    resize_nearest_from(src, size, size, w, h, out)
}

/// Nearest-neighbour resampling of a `sw x sh` map to `w x h`.
pub fn resize_nearest_from(
    src: &[f32],
    sw: usize,
    sh: usize,
    w: usize,
    h: usize,
    out: &mut Vec<f32>,
) {
    out.clear();
    out.reserve(w * h);
    for y in 0..h {
        let sy = y * sh / h;
        for x in 0..w {
            out.push(src[sy * sw + x * sw / w]);
        }
    }
}

/// Depth in metres to the network's targets in `encoding`.
pub fn depth_target(depth_m: &[f32], encoding: DepthEncoding) -> Vec<f32> {
    depth_m.iter().map(|&d| encoding.encode(d)).collect()
}

/// A network output in `encoding` back to metres (within the encoding's range, 0..=255 m).
pub fn to_metres(v: f32, encoding: DepthEncoding) -> f32 {
    encoding.decode(v)
}

fn rgb_planar(rgb: &[u8], out: &mut Vec<f32>) {
    let n = rgb.len() / 3;
    out.clear();
    out.resize(3 * n, 0.0);
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * n + i] = p[c] as f32 / 127.5 - 1.0;
        }
    }
}

/// One network input, as flat planar buffers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NetInput {
    /// `[3, size, size]`.
    pub image: Vec<f32>,
    /// `[2, size, size]` for networks with flow attention, empty otherwise.
    pub flow: Vec<f32>,
}

/// Builds [`NetInput`]s for one configuration (it owns the flow solver's buffers).
pub struct Encoder {
    cfg: NetConfig,
    farneback: Farneback,
    field: FlowField,
}

impl Encoder {
    pub fn new(cfg: &NetConfig) -> Encoder {
        Encoder {
            cfg: cfg.clone(),
            farneback: Farneback::new(FarnebackParams::default()).expect("default flow parameters"),
            field: FlowField::new(cfg.size, cfg.size),
        }
    }

    /// The flow of the last [`Encoder::encode`] (pixels at the network's size), for flow networks.
    pub fn last_flow(&self) -> Option<&FlowField> {
        self.needs_flow().then_some(&self.field)
    }

    /// Whether inputs need the previous frame.
    pub fn needs_flow(&self) -> bool {
        needs_flow(&self.cfg)
    }

    /// Encode already-resized (`size x size`) frames.
    pub fn encode(&mut self, prev_rgb: Option<&[u8]>, rgb: &[u8]) -> Result<NetInput, NetError> {
        let s = self.cfg.size;
        if rgb.len() != s * s * 3 || prev_rgb.is_some_and(|p| p.len() != rgb.len()) {
            return Err(NetError::Input(format!(
                "frames must be {s}x{s} RGB ({} bytes), got {} bytes",
                s * s * 3,
                rgb.len()
            )));
        }
        let mut input = NetInput::default();
        rgb_planar(rgb, &mut input.image);
        if !self.needs_flow() {
            return Ok(input);
        }
        match prev_rgb {
            Some(prev) => {
                let gray = |img: &[u8]| -> Vec<u8> {
                    img.chunks_exact(3)
                        .map(|p| simrun_flow::rgb_to_gray_u8(p[0], p[1], p[2]))
                        .collect()
                };
                self.farneback
                    .calc_slices(s, s, &gray(prev), &gray(rgb), &mut self.field)
                    .map_err(|e| NetError::Input(format!("optical flow: {e}")))?;
            }
            None => {
                self.field.resize(s, s);
                self.field.fill_zero();
            }
        }
        let max = self.cfg.flow_max_px;
        if self.cfg.kind == ModelKind::Pix2pixFlow {
            let n = s * s;
            let k = self.cfg.flow_grid;
            for y in (0..s).step_by(k) {
                for x in (0..s).step_by(k) {
                    let (u, v) = self.field.get(x, y);
                    let m = u.hypot(v);
                    let m = if m.is_finite() {
                        (m / max).min(1.0)
                    } else {
                        0.0
                    };
                    for c in 0..3 {
                        input.image[c * n + y * s + x] = 2.0 * m - 1.0;
                    }
                }
            }
        } else {
            self.field.normalized_planar_into(max, &mut input.flow);
        }
        Ok(input)
    }
}

/// Whether a configuration's input uses optical flow.
pub fn needs_flow(cfg: &NetConfig) -> bool {
    cfg.kind == ModelKind::Pix2pixFlow || has_flow_map(cfg)
}

/// Whether the network takes the flow as a separate two-channel map (`ours` with attention), rather
/// than embedded in the image (`pix2pix-flow`).
pub fn has_flow_map(cfg: &NetConfig) -> bool {
    cfg.kind == ModelKind::Ours && cfg.attention
}

/// Stack `n` planar `[c, s, s]` buffers into a `[n, c, s, s]` tensor.
pub fn stack(parts: &[&[f32]], c: usize, s: usize, device: &Device) -> Tensor<4> {
    let mut data = Vec::with_capacity(parts.len() * c * s * s);
    for p in parts {
        assert_eq!(p.len(), c * s * s, "planar buffer size");
        data.extend_from_slice(p);
    }
    Tensor::from_data(
        burn::tensor::TensorData::new(data, [parts.len(), c, s, s]),
        device,
    )
}
