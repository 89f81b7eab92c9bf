//! The fast inference path: a trained generator compiled into plain `f32` layers for batch-1 CPU
//! inference in the closed loop.
//!
//! What it does differently from running the burn module (which stays the reference, and what
//! training uses):
//! - **Batch norm is folded** into the convolution before it (inference mode: running statistics),
//!   so a normalised layer is one convolution with a bias.
//! - **Activations are fused** into the im2col gather of the next convolution (`relu` / leaky ReLU of
//!   the layer input), so no activated copy of a tensor is written.
//! - **Buffers are reused** across frames ([`Workspace`]); a frame allocates nothing once warm.
//! - Convolutions are im2col + one GEMM (the `gemm` crate, which burn's Flex backend also uses), and
//!   transposed convolutions one GEMM + col2im, always on the calling thread
//!   (`Parallelism::None`), so the result never depends on how many threads a run has.
//!
//! The arithmetic is the same up to the order of float additions (and batch norm's folding), so the
//! output equals the burn module's to about 1e-6; `tests` and the harness's equality test hold it to
//! 1e-4 relative. The same weights give the same result on every run and at any thread count.
//!
//! Supports the four generators: the U-Nets (`pix2pix`, `pix2pix-flow`, `ours` with or without
//! attention and skips) and CycleGAN's ResNet generator.

use burn::module::Param;
use burn::nn::conv::{Conv2d, ConvTranspose2d};
use burn::nn::{BatchNorm, InstanceNorm, PaddingConfig2d};
use burn::prelude::*;

use crate::model::Generator;
use crate::unet::ATTENTION_LEVEL;

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 tensor data")
}

fn param<const D: usize>(p: &Param<Tensor<D>>) -> Vec<f32> {
    values(p.val())
}

/// What a layer applies to its input before using it (fused into the gather).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Act {
    None,
    Relu,
    Leaky(f32),
}

impl Act {
    #[inline(always)]
    fn apply(self, v: f32) -> f32 {
        match self {
            Act::None => v,
            Act::Relu => v.max(0.0),
            Act::Leaky(s) => {
                if v >= 0.0 {
                    v
                } else {
                    v * s
                }
            }
        }
    }
}

/// A feature map, planar `[c, h, w]`.
#[derive(Clone, Debug, Default)]
pub struct Map {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub data: Vec<f32>,
}

impl Map {
    fn shape(&mut self, c: usize, h: usize, w: usize) {
        self.c = c;
        self.h = h;
        self.w = w;
        self.data.resize(c * h * w, 0.0);
    }
}

/// Per-channel `scale * x + shift` (a batch norm in inference mode).
fn bn_affine(bn: &BatchNorm) -> (Vec<f32>, Vec<f32>) {
    let gamma = param(&bn.gamma);
    let beta = param(&bn.beta);
    let mean = values(bn.running_mean.value());
    let var = values(bn.running_var.value());
    let eps = bn.epsilon as f32;
    let scale: Vec<f32> = gamma
        .iter()
        .zip(&var)
        .map(|(g, v)| g / (v + eps).sqrt())
        .collect();
    let shift = beta
        .iter()
        .zip(&mean)
        .zip(&scale)
        .map(|((b, m), s)| b - m * s)
        .collect();
    (scale, shift)
}

/// Refuse layer shapes the fast path does not implement: non-square kernels, groups, dilation,
/// unequal strides.
fn check_layer(kh: usize, kw: usize, groups: usize, dilation: [usize; 2], stride: [usize; 2]) {
    assert_eq!(kh, kw, "square kernels only");
    assert_eq!(groups, 1, "grouped convolutions are not supported");
    assert_eq!(dilation, [1, 1], "dilated convolutions are not supported");
    assert_eq!(stride[0], stride[1], "equal strides only");
}

/// A layer's bias (zero without one), with the batch norm that follows it, if any, folded in; and
/// that norm's per-output-channel scale, which the caller multiplies into the weights.
fn fold_bias(
    bias: Option<&Param<Tensor<1>>>,
    cout: usize,
    norm: Option<&BatchNorm>,
) -> (Vec<f32>, Option<Vec<f32>>) {
    let mut b = bias.map(param).unwrap_or_else(|| vec![0.0; cout]);
    let scale = norm.map(|bn| {
        let (scale, shift) = bn_affine(bn);
        for co in 0..cout {
            b[co] = b[co] * scale[co] + shift[co];
        }
        scale
    });
    (b, scale)
}

/// A 2-D convolution, weights `[cout][cin * k * k]`.
#[derive(Clone, Debug)]
struct Conv {
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    pad: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Conv {
    fn from_burn(conv: &Conv2d, norm: Option<&BatchNorm>) -> Conv {
        let [cout, cin, kh, kw] = conv.weight.val().dims();
        check_layer(kh, kw, conv.groups, conv.dilation, conv.stride);
        let pad = match &conv.padding {
            PaddingConfig2d::Explicit(a, b, c, d) if a == b && b == c && c == d => *a,
            PaddingConfig2d::Valid => 0,
            other => panic!("unsupported padding {other:?}"),
        };
        let mut w = param(&conv.weight);
        let (b, scale) = fold_bias(conv.bias.as_ref(), cout, norm);
        if let Some(scale) = scale {
            let kk = cin * kh * kw;
            for (row, s) in w.chunks_exact_mut(kk).zip(&scale) {
                for v in row {
                    *v *= s;
                }
            }
        }
        Conv {
            cin,
            cout,
            k: kh,
            stride: conv.stride[0],
            pad,
            w,
            b,
        }
    }

    /// Gather `act(x)` into `col` (`[cin * k * k][oh * ow]`, zero where the window leaves the input).
    #[inline(always)]
    fn im2col(&self, x: &Map, oh: usize, ow: usize, col: &mut [f32], act: impl Fn(f32) -> f32) {
        let (k, s, p) = (self.k, self.stride, self.pad);
        let np = oh * ow;
        for ci in 0..self.cin {
            let plane = &x.data[ci * x.h * x.w..(ci + 1) * x.h * x.w];
            for ky in 0..k {
                for kx in 0..k {
                    let row = &mut col[((ci * k + ky) * k + kx) * np..][..np];
                    // Output columns whose input column `ox * s + kx - p` lies inside the input.
                    let lo = (p.saturating_sub(kx)).div_ceil(s).min(ow);
                    let hi = if x.w + p > kx {
                        ((x.w + p - kx - 1) / s + 1).min(ow)
                    } else {
                        0
                    }
                    .max(lo);
                    for oy in 0..oh {
                        let iy = (oy * s + ky) as isize - p as isize;
                        let dst = &mut row[oy * ow..(oy + 1) * ow];
                        if iy < 0 || iy >= x.h as isize {
                            dst.fill(0.0);
                            continue;
                        }
                        let src = &plane[iy as usize * x.w..(iy as usize + 1) * x.w];
                        dst[..lo].fill(0.0);
                        dst[hi..].fill(0.0);
                        let first = lo * s + kx - p;
                        if s == 1 {
                            // Contiguous: vectorises.
                            for (d, &v) in dst[lo..hi].iter_mut().zip(&src[first..first + hi - lo])
                            {
                                *d = act(v);
                            }
                        } else {
                            for (j, d) in dst[lo..hi].iter_mut().enumerate() {
                                *d = act(src[first + j * s]);
                            }
                        }
                    }
                }
            }
        }
    }

    /// `out = conv(act(x))`.
    fn forward(&self, x: &Map, act: Act, col: &mut Vec<f32>, out: &mut Map) {
        assert_eq!(x.c, self.cin, "convolution input channels");
        let (k, s, p) = (self.k, self.stride, self.pad);
        let oh = (x.h + 2 * p - k) / s + 1;
        let ow = (x.w + 2 * p - k) / s + 1;
        let np = oh * ow;
        let kk = self.cin * k * k;
        // Every element is written by the gather: no need to clear the buffer.
        if col.len() < kk * np {
            col.resize(kk * np, 0.0);
        }
        let cols = &mut col[..kk * np];
        match act {
            Act::None => self.im2col(x, oh, ow, cols, |v| v),
            Act::Relu => self.im2col(x, oh, ow, cols, |v| v.max(0.0)),
            Act::Leaky(sl) => self.im2col(x, oh, ow, cols, |v| if v >= 0.0 { v } else { v * sl }),
        }
        out.shape(self.cout, oh, ow);
        for (co, row) in out.data.chunks_exact_mut(np).enumerate() {
            row.fill(self.b[co]);
        }
        // SAFETY: the three buffers are row-major with the strides given and hold m*k, k*n and m*n
        // values; they do not overlap.
        unsafe {
            gemm_fixed_depth(
                [self.cout, np, kk],
                (out.data.as_mut_ptr(), np, true),
                (self.w.as_ptr(), kk),
                (col.as_ptr(), np),
                1.0,
            );
        }
    }
}

/// The longest stretch of the reduction (depth) dimension one `gemm` call is given.
///
/// `gemm` splits a large product's depth into blocks whose size it derives from the L1 cache it
/// reads with cpuid (at least 512, more on a core with a larger or more associative L1), and the
/// partial sums of the blocks are added in turn: the same product rounds differently on another
/// CPU, and a learned method's flights with it. Handing `gemm` at most this much depth at a time,
/// in the balanced stretches it would cut itself on a core whose blocks are 512 deep (AVX2 EPYCs,
/// where the committed runs were flown), makes every block the whole call on any CPU, so the
/// arithmetic no longer depends on the cache. Products `gemm` does not block by the cache (both
/// sides at most 64, or a matrix-vector product) are passed through whole.
pub const GEMM_DEPTH: usize = 512;

/// How much depth [`gemm_fixed_depth`] hands `gemm` at a time: the whole of it unless `gemm` would
/// block it by the cache (a product with a side over 64 that is not a matrix-vector product, deeper
/// than [`GEMM_DEPTH`]), and then the balanced stretches of at most [`GEMM_DEPTH`] that `gemm` cuts
/// on a core whose blocks are 512 deep.
fn depth_stretch(m: usize, n: usize, k: usize) -> usize {
    let by_cache = (m > 64 || n > 64) && m > 1 && n > 1;
    if by_cache && k > GEMM_DEPTH {
        k.div_ceil(k.div_ceil(GEMM_DEPTH))
    } else {
        k.max(1)
    }
}

/// `dst = alpha * dst + lhs * rhs` for row-major `m x k` `lhs`, `k x n` `rhs` and `m x n` `dst`
/// (each given with its row stride; `read_dst` false: `dst` is not read), the depth cut into
/// stretches of at most [`GEMM_DEPTH`] where `gemm` would cut it by the cache.
///
/// # Safety
/// The three buffers hold `m * k`, `k * n` and `m * n` values at the strides given and do not
/// overlap.
unsafe fn gemm_fixed_depth(
    [m, n, k]: [usize; 3],
    (dst, dst_rs, read_dst): (*mut f32, usize, bool),
    (lhs, lhs_rs): (*const f32, usize),
    (rhs, rhs_rs): (*const f32, usize),
    alpha: f32,
) {
    let stretch = depth_stretch(m, n, k);
    let mut depth = 0;
    while depth < k {
        let kb = stretch.min(k - depth);
        let first = depth == 0;
        // SAFETY: the caller's buffers; the stretch's columns of `lhs` start `depth` values into
        // each row, its rows of `rhs` `depth` rows down.
        unsafe {
            gemm::gemm(
                m,
                n,
                kb,
                dst,
                1,
                dst_rs as isize,
                read_dst || !first,
                lhs.add(depth),
                1,
                lhs_rs as isize,
                rhs.add(depth * rhs_rs),
                1,
                rhs_rs as isize,
                if first { alpha } else { 1.0 },
                1.0,
                false,
                false,
                false,
                gemm::Parallelism::None,
            );
        }
        depth += kb;
    }
}

/// A 2-D transposed convolution, weights `[cout * k * k][cin]`.
#[derive(Clone, Debug)]
struct ConvT {
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    pad: usize,
    pad_out: usize,
    wt: Vec<f32>,
    b: Vec<f32>,
}

impl ConvT {
    fn from_burn(conv: &ConvTranspose2d, norm: Option<&BatchNorm>) -> ConvT {
        let [cin, cout, kh, kw] = conv.weight.val().dims();
        check_layer(kh, kw, conv.groups, conv.dilation, conv.stride);
        assert_eq!(conv.padding[0], conv.padding[1], "equal padding only");
        assert_eq!(
            conv.padding_out[0], conv.padding_out[1],
            "equal padding only"
        );
        let w = param(&conv.weight);
        let kk = kh * kw;
        let (b, scale) = fold_bias(conv.bias.as_ref(), cout, norm);
        let scale = scale.unwrap_or_else(|| vec![1.0; cout]);
        let mut wt = vec![0.0; cout * kk * cin];
        for ci in 0..cin {
            for co in 0..cout {
                for q in 0..kk {
                    wt[(co * kk + q) * cin + ci] = w[(ci * cout + co) * kk + q] * scale[co];
                }
            }
        }
        ConvT {
            cin,
            cout,
            k: kh,
            stride: conv.stride[0],
            pad: conv.padding[0],
            pad_out: conv.padding_out[0],
            wt,
            b,
        }
    }

    /// `out = conv_transpose(act(x))`; `xa` and `cols` are scratch.
    fn forward(&self, x: &Map, act: Act, xa: &mut Vec<f32>, cols: &mut Vec<f32>, out: &mut Map) {
        assert_eq!(x.c, self.cin, "transposed convolution input channels");
        let (k, s, p) = (self.k, self.stride, self.pad);
        let oh = (x.h - 1) * s + k + self.pad_out - 2 * p;
        let ow = (x.w - 1) * s + k + self.pad_out - 2 * p;
        let hw = x.h * x.w;
        let input = if act == Act::None {
            &x.data
        } else {
            xa.clear();
            xa.extend(x.data.iter().map(|&v| act.apply(v)));
            &*xa
        };
        let m = self.cout * k * k;
        // The GEMM overwrites every element (it does not read `cols`).
        if cols.len() < m * hw {
            cols.resize(m * hw, 0.0);
        }
        // SAFETY: as in `Conv::forward`.
        unsafe {
            gemm_fixed_depth(
                [m, hw, self.cin],
                (cols.as_mut_ptr(), hw, false),
                (self.wt.as_ptr(), self.cin),
                (input.as_ptr(), hw),
                0.0,
            );
        }
        out.shape(self.cout, oh, ow);
        for co in 0..self.cout {
            let plane = &mut out.data[co * oh * ow..(co + 1) * oh * ow];
            plane.fill(self.b[co]);
            for ky in 0..k {
                for kx in 0..k {
                    let src = &cols[((co * k + ky) * k + kx) * hw..][..hw];
                    // Input columns whose output column `ix * s + kx - p` lies inside the output.
                    let lo = p.saturating_sub(kx).div_ceil(s).min(x.w);
                    let hi = if ow + p > kx {
                        ((ow + p - kx - 1) / s + 1).min(x.w)
                    } else {
                        0
                    }
                    .max(lo);
                    for iy in 0..x.h {
                        let oy = (iy * s + ky) as isize - p as isize;
                        if oy < 0 || oy >= oh as isize {
                            continue;
                        }
                        let dst = &mut plane[oy as usize * ow..(oy as usize + 1) * ow];
                        let srow = &src[iy * x.w..(iy + 1) * x.w];
                        let first = lo * s + kx - p;
                        for (j, &v) in srow[lo..hi].iter().enumerate() {
                            dst[first + j * s] += v;
                        }
                    }
                }
            }
        }
    }
}

/// Instance norm (statistics of each channel of this input), then optionally ReLU, in place.
#[derive(Clone, Debug)]
struct INorm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
    eps: f32,
}

impl INorm {
    fn from_burn(n: &InstanceNorm) -> INorm {
        let c = n.num_channels;
        INorm {
            gamma: n.gamma.as_ref().map(param).unwrap_or_else(|| vec![1.0; c]),
            beta: n.beta.as_ref().map(param).unwrap_or_else(|| vec![0.0; c]),
            eps: n.epsilon as f32,
        }
    }

    fn apply(&self, x: &mut Map, relu: bool) {
        let hw = x.h * x.w;
        for (c, plane) in x.data.chunks_exact_mut(hw).enumerate() {
            let mean = plane.iter().sum::<f32>() / hw as f32;
            let var = plane.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / hw as f32;
            let scale = self.gamma[c] / (var + self.eps).sqrt();
            let shift = self.beta[c];
            for v in plane.iter_mut() {
                let y = (*v - mean) * scale + shift;
                *v = if relu { y.max(0.0) } else { y };
            }
        }
    }
}

#[derive(Clone, Debug)]
struct FastUNet {
    downs: Vec<Conv>,
    ups: Vec<ConvT>,
    /// Attention: conv1 (+ folded batch norm), conv2.
    attention: Option<(Conv, Conv)>,
    skips: bool,
    slope: f32,
}

#[derive(Clone, Debug)]
struct FastResnet {
    head: (Conv, INorm),
    downs: Vec<(Conv, INorm)>,
    blocks: Vec<(Conv, INorm, Conv, INorm)>,
    ups: Vec<(ConvT, INorm)>,
    out: Conv,
}

#[derive(Clone, Debug)]
enum Net {
    UNet(FastUNet),
    Resnet(FastResnet),
}

/// A generator compiled for fast batch-1 inference (immutable; share it between flights).
#[derive(Clone, Debug)]
pub struct FastNet {
    net: Net,
}

/// Reusable buffers of one inference stream (one per flight worker).
#[derive(Debug, Default)]
pub struct Workspace {
    col: Vec<f32>,
    xa: Vec<f32>,
    enc: Vec<Map>,
    a: Map,
    b: Map,
    t: Map,
}

impl FastNet {
    /// Compile a generator (its batch norms in inference mode).
    pub fn new(generator: &Generator) -> FastNet {
        let net = match generator {
            Generator::UNet(u) => {
                let parts = u.parts();
                Net::UNet(FastUNet {
                    downs: parts
                        .downs
                        .iter()
                        .map(|(c, n)| Conv::from_burn(c, *n))
                        .collect(),
                    ups: parts
                        .ups
                        .iter()
                        .map(|(c, n)| ConvT::from_burn(c, *n))
                        .collect(),
                    attention: parts.attention.map(|(c1, n1, c2)| {
                        (Conv::from_burn(c1, Some(n1)), Conv::from_burn(c2, None))
                    }),
                    skips: parts.skips,
                    slope: parts.slope as f32,
                })
            }
            Generator::Resnet(r) => {
                let parts = r.parts();
                let cn = |(c, n): (&Conv2d, &InstanceNorm)| {
                    (Conv::from_burn(c, None), INorm::from_burn(n))
                };
                Net::Resnet(FastResnet {
                    head: cn(parts.head),
                    downs: parts.downs.into_iter().map(cn).collect(),
                    blocks: parts
                        .blocks
                        .into_iter()
                        .map(|(c1, n1, c2, n2)| {
                            (
                                Conv::from_burn(c1, None),
                                INorm::from_burn(n1),
                                Conv::from_burn(c2, None),
                                INorm::from_burn(n2),
                            )
                        })
                        .collect(),
                    ups: parts
                        .ups
                        .into_iter()
                        .map(|(c, n)| (ConvT::from_burn(c, None), INorm::from_burn(n)))
                        .collect(),
                    out: Conv::from_burn(parts.out, None),
                })
            }
        };
        FastNet { net }
    }

    /// Depth in `[-1, 1]` (`size * size`, written to `out`) from the planar image `[3, size, size]`
    /// and, for `ours` with attention, the planar flow map `[2, size, size]` (ignored otherwise).
    pub fn forward(
        &self,
        ws: &mut Workspace,
        size: usize,
        image: &[f32],
        flow: &[f32],
        out: &mut Vec<f32>,
    ) {
        assert_eq!(image.len(), 3 * size * size, "image buffer size");
        ws.t.c = 3;
        ws.t.h = size;
        ws.t.w = size;
        ws.t.data.clear();
        ws.t.data.extend_from_slice(image);
        match &self.net {
            Net::UNet(u) => u.forward(ws, size, flow, out),
            Net::Resnet(r) => r.forward(ws, out),
        }
    }
}

impl FastUNet {
    fn forward(&self, ws: &mut Workspace, size: usize, flow: &[f32], out: &mut Vec<f32>) {
        let n = self.downs.len();
        let act = if self.slope > 0.0 {
            Act::Leaky(self.slope)
        } else {
            Act::Relu
        };
        ws.enc.resize_with(n, Map::default);
        // Encoder: enc[k] is level k+1's output (the skip); `ws.a` holds the attention-weighted
        // features of the attention level, which feed the next level instead of its skip.
        let mut weighted = false;
        for k in 0..n {
            let (before, rest) = ws.enc.split_at_mut(k);
            let input = if k == 0 {
                &ws.t
            } else if weighted {
                &ws.a
            } else {
                &before[k - 1]
            };
            self.downs[k].forward(
                input,
                if k == 0 { Act::None } else { act },
                &mut ws.col,
                &mut rest[0],
            );
            weighted = false;
            if k + 1 == ATTENTION_LEVEL
                && let Some((c1, c2)) = &self.attention
                && !flow.is_empty()
            {
                assert_eq!(flow.len(), 2 * size * size, "flow buffer size");
                ws.b.c = 2;
                ws.b.h = size;
                ws.b.w = size;
                ws.b.data.clear();
                ws.b.data.extend_from_slice(flow);
                c1.forward(&ws.b, Act::None, &mut ws.col, &mut ws.t);
                c2.forward(&ws.t, Act::Relu, &mut ws.col, &mut ws.b);
                let feat = &rest[0];
                ws.a.shape(feat.c, feat.h, feat.w);
                for ((o, &f), &g) in ws.a.data.iter_mut().zip(&feat.data).zip(&ws.b.data) {
                    *o = f * (1.0 / (1.0 + (-g).exp()));
                }
                weighted = true;
            }
        }
        // Decoder: ups[j] decodes level n - j; its input is the previous output concatenated with
        // the encoder's skip of that level.
        let mut cur = std::mem::take(&mut ws.t);
        let bottleneck = &ws.enc[n - 1];
        cur.shape(bottleneck.c, bottleneck.h, bottleneck.w);
        cur.data.copy_from_slice(&bottleneck.data);
        for (j, up) in self.ups.iter().enumerate() {
            if j > 0 && self.skips {
                let skip = &ws.enc[n - 1 - j];
                assert_eq!((skip.h, skip.w), (cur.h, cur.w), "skip shape");
                cur.c += skip.c;
                cur.data.extend_from_slice(&skip.data);
            }
            up.forward(&cur, Act::Relu, &mut ws.xa, &mut ws.col, &mut ws.b);
            std::mem::swap(&mut cur, &mut ws.b);
        }
        out.clear();
        out.extend(cur.data.iter().map(|v| v.tanh()));
        ws.t = cur;
    }
}

impl FastResnet {
    fn forward(&self, ws: &mut Workspace, out: &mut Vec<f32>) {
        let (a, b, t, col, xa) = (&mut ws.a, &mut ws.b, &mut ws.t, &mut ws.col, &mut ws.xa);
        self.head.0.forward(t, Act::None, col, a);
        self.head.1.apply(a, true);
        for (c, n) in &self.downs {
            c.forward(a, Act::None, col, b);
            n.apply(b, true);
            std::mem::swap(a, b);
        }
        for (c1, n1, c2, n2) in &self.blocks {
            c1.forward(a, Act::None, col, b);
            n1.apply(b, true);
            c2.forward(b, Act::None, col, t);
            n2.apply(t, false);
            for (x, y) in a.data.iter_mut().zip(&t.data) {
                *x += y;
            }
        }
        for (c, n) in &self.ups {
            c.forward(a, Act::None, xa, col, b);
            n.apply(b, true);
            std::mem::swap(a, b);
        }
        self.out.forward(a, Act::None, col, b);
        out.clear();
        out.extend(b.data.iter().map(|v| v.tanh()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ModelKind, NetConfig};
    use crate::input::stack;

    /// Randomise batch-norm statistics so that folding them is really tested.
    fn perturbed(cfg: &NetConfig, seed: u64) -> Generator {
        let device = crate::cpu();
        device.seed(seed);
        let g = Generator::new(cfg, &device);
        // One training-mode forward pass per batch of noise would move the running statistics; it is
        // simpler to map every parameter through a deterministic perturbation.
        struct Perturb(u64);
        impl burn::module::ModuleMapper for Perturb {
            fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
                self.0 += 1;
                let k = self.0;
                param.map(|t| {
                    let shape = t.shape();
                    let n = shape.num_elements();
                    let data: Vec<f32> = values(t.clone())
                        .iter()
                        .enumerate()
                        .map(|(i, v)| {
                            let h = ((i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k)
                                .wrapping_mul(0xBF58_476D_1CE4_E5B9);
                            let u = (h >> 40) as f32 / (1u64 << 24) as f32; // [0, 1)
                            v + 0.05 * (u - 0.5) + if n < 1024 { 0.5 * u } else { 0.0 }
                        })
                        .collect();
                    Tensor::from_data(burn::tensor::TensorData::new(data, shape), &t.device())
                })
            }
        }
        g.map(&mut Perturb(seed)).valid()
    }

    fn check(cfg: &NetConfig) {
        let s = cfg.size;
        let net = perturbed(cfg, 7);
        let fast = FastNet::new(&net);
        let device = crate::cpu();
        let image: Vec<f32> = (0..3 * s * s)
            .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
            .collect();
        let flow: Vec<f32> = if crate::input::has_flow_map(cfg) {
            (0..2 * s * s)
                .map(|i| ((i * 13 % 29) as f32 / 14.0) - 1.0)
                .collect()
        } else {
            Vec::new()
        };
        let x = stack(&[&image], 3, s, &device);
        let f = (!flow.is_empty()).then(|| stack(&[&flow], 2, s, &device));
        let want = values(net.forward(x, f));
        let mut ws = Workspace::default();
        let mut got = Vec::new();
        for _ in 0..2 {
            // Twice: a warm workspace must give the same answer.
            fast.forward(&mut ws, s, &image, &flow, &mut got);
            assert_eq!(got.len(), want.len());
            let worst = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 2e-5, "{:?}: worst difference {worst}", cfg.kind);
            let spread = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            assert!(
                spread > 0.05,
                "{:?}: a near-constant output tests nothing",
                cfg.kind
            );
        }
    }

    #[test]
    fn depth_is_cut_only_where_gemm_would_cut_it_by_the_cache() {
        // Blocked by the cache: balanced stretches of at most 512.
        assert_eq!(depth_stretch(70, 100, 1300), 434);
        assert_eq!(depth_stretch(16, 4096, 1024), 512);
        assert_eq!(depth_stretch(128, 65, 513), 257);
        assert_eq!(depth_stretch(70, 100, 512), 512);
        assert_eq!(depth_stretch(70, 100, 300), 300);
        // Not blocked by the cache: whole.
        assert_eq!(depth_stretch(64, 64, 4096), 4096);
        assert_eq!(depth_stretch(256, 1, 4096), 4096);
        assert_eq!(depth_stretch(1, 256, 4096), 4096);
        assert_eq!(depth_stretch(70, 100, 0), 1);
    }

    #[test]
    fn fixed_depth_gemm_is_the_product() {
        for (m, n, k) in [
            (70, 100, 1300),
            (32, 40, 1300),
            (70, 1, 1300),
            (1, 90, 700),
            (80, 70, 9),
        ] {
            let lhs: Vec<f32> = (0..m * k)
                .map(|i| ((i * 31 % 97) as f32 / 48.0) - 1.0)
                .collect();
            let rhs: Vec<f32> = (0..k * n)
                .map(|i| ((i * 17 % 89) as f32 / 44.0) - 1.0)
                .collect();
            let start: Vec<f32> = (0..m * n).map(|i| (i % 7) as f32 - 3.0).collect();
            for read in [true, false] {
                // Without read_dst the destination must not be read: NaN there would show.
                let mut dst = if read {
                    start.clone()
                } else {
                    vec![f32::NAN; m * n]
                };
                // SAFETY: the buffers hold m*k, k*n and m*n values, row-major, and are distinct.
                unsafe {
                    gemm_fixed_depth(
                        [m, n, k],
                        (dst.as_mut_ptr(), n, read),
                        (lhs.as_ptr(), k),
                        (rhs.as_ptr(), n),
                        if read { 1.0 } else { 0.0 },
                    );
                }
                for i in 0..m {
                    for j in 0..n {
                        let mut want = if read { start[i * n + j] as f64 } else { 0.0 };
                        for p in 0..k {
                            want += lhs[i * k + p] as f64 * rhs[p * n + j] as f64;
                        }
                        let got = dst[i * n + j] as f64;
                        assert!(
                            (got - want).abs() <= 1e-4 * (1.0 + want.abs()),
                            "{m}x{n}x{k} read_dst {read}: [{i}][{j}] {got} against {want}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn every_generator_matches_the_burn_module() {
        for kind in ModelKind::ALL {
            check(&NetConfig::new(kind, 32, 8));
        }
        let mut no_skips = NetConfig::new(ModelKind::Ours, 32, 8);
        no_skips.skips = false;
        check(&no_skips);
        let mut no_attention = NetConfig::new(ModelKind::Ours, 32, 8);
        no_attention.attention = false;
        check(&no_attention);
    }
}
