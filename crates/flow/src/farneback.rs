//! Farnebäck dense optical flow (Farnebäck 2003, "Two-Frame Motion
//! Estimation Based on Polynomial Expansion"), following the structure of
//! OpenCV's `calcOpticalFlowFarneback` so that both give the same field for
//! the same parameters:
//!
//! 1. For each pyramid level, coarsest first, both frames are blurred at full
//!    resolution with a Gaussian of sigma `(1/scale - 1) / 2` and resampled
//!    bilinearly to the level's size.
//! 2. Each level image is expanded, per pixel, into a quadratic polynomial
//!    fitted with Gaussian applicability over a `(2 poly_n + 1)^2` window
//!    (separable correlation, replicated borders).
//! 3. From the two expansions and the current displacement, per-pixel
//!    normal-equation terms `(A^T A, A^T b)` are formed (with the second
//!    frame's coefficients sampled bilinearly at the displaced position, and
//!    a confidence ramp at the five outermost rows and columns); these are
//!    averaged over a `winsize` window (box, or Gaussian with
//!    `sigma = 0.3 * (winsize / 2)` when [`FarnebackParams::gaussian`] is set)
//!    and solved for the displacement, `iterations` times.
//! 4. The displacement is upsampled bilinearly to the next finer level.
//!
//! All work buffers live in [`Farneback`] and are reused: after the first
//! call at an image size, [`Farneback::calc`] allocates nothing.

use crate::error::{FlowError, check_len};
use crate::field::FlowField;
use crate::image::GrayImage;

/// Parameters of the estimator; the defaults are the paper's (and OpenCV's
/// customary) `0.5, 3, 15, 3, 5, 1.2`, box window, no initial flow.
///
/// With the `cli` feature they are also `simrun flow`'s options, each doc comment its `--help`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct FarnebackParams {
    /// Scale between successive pyramid levels, in `(0, 1)`; 0.5 is the
    /// classical pyramid.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Self::default().pyr_scale))]
    pub pyr_scale: f64,
    /// Number of pyramid levels above the full-resolution one (0: only the
    /// original image). Levels whose smaller side would drop below 32 pixels
    /// are not used, as in OpenCV.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Self::default().levels))]
    pub levels: usize,
    /// Averaging window size (pixels); larger is more robust and smoother.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Self::default().winsize))]
    pub winsize: usize,
    /// Iterations per pyramid level.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Self::default().iterations))]
    pub iterations: usize,
    /// Polynomial expansion neighbourhood, 5 or 7: the fit uses a
    /// `(2 poly_n + 1)` square window (OpenCV's semantics).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Self::default().poly_n))]
    pub poly_n: usize,
    /// Standard deviation of the polynomial expansion's Gaussian
    /// applicability; OpenCV suggests 1.1 for `poly_n = 5` and 1.5 for 7.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Self::default().poly_sigma))]
    pub poly_sigma: f64,
    /// Average with a Gaussian window instead of a box (OpenCV's
    /// `OPTFLOW_FARNEBACK_GAUSSIAN`): more accurate, slower.
    #[cfg_attr(feature = "cli", arg(long))]
    pub gaussian: bool,
    /// Use the contents of the output field as the initial estimate
    /// (OpenCV's `OPTFLOW_USE_INITIAL_FLOW`); it must have the images' size.
    #[cfg_attr(feature = "cli", arg(skip))]
    pub use_initial_flow: bool,
}

impl Default for FarnebackParams {
    fn default() -> Self {
        Self {
            pyr_scale: 0.5,
            levels: 3,
            winsize: 15,
            iterations: 3,
            poly_n: 5,
            poly_sigma: 1.2,
            gaussian: false,
            use_initial_flow: false,
        }
    }
}

impl FarnebackParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), FlowError> {
        let bad = |m: String| Err(FlowError::InvalidParam(m));
        if !(self.pyr_scale > 0.0 && self.pyr_scale < 1.0) {
            return bad(format!(
                "pyr_scale must be in (0, 1), got {}",
                self.pyr_scale
            ));
        }
        if self.winsize == 0 || self.winsize > 255 {
            return bad(format!("winsize must be in 1..=255, got {}", self.winsize));
        }
        if self.poly_n != 5 && self.poly_n != 7 {
            return bad(format!("poly_n must be 5 or 7, got {}", self.poly_n));
        }
        if !(self.poly_sigma.is_finite() && self.poly_sigma >= 0.0) {
            return bad(format!("poly_sigma must be >= 0, got {}", self.poly_sigma));
        }
        if self.levels > 32 {
            return bad(format!("levels must be <= 32, got {}", self.levels));
        }
        if self.iterations > 1000 {
            return bad(format!(
                "iterations must be <= 1000, got {}",
                self.iterations
            ));
        }
        Ok(())
    }
}

/// A sample type the estimator accepts.
pub trait Pixel: Copy {
    /// The sample as `f32`; non-finite values must map to something finite.
    fn to_f32(self) -> f32;
}

impl Pixel for u8 {
    #[inline]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}

impl Pixel for f32 {
    #[inline]
    fn to_f32(self) -> f32 {
        if self.is_finite() { self } else { 0.0 }
    }
}

/// Farnebäck estimator: parameters plus reusable work buffers.
///
/// ```
/// use simrun_flow::{Farneback, FarnebackParams, FlowField, GrayImage};
/// let (w, h) = (64, 48);
/// let pattern = |x: f32, y: f32| 128.0 + 60.0 * ((x * 0.3).sin() + (y * 0.25).cos());
/// let prev = GrayImage::from_f32(w, h,
///     (0..w * h).map(|i| pattern((i % w) as f32, (i / w) as f32)).collect()).unwrap();
/// let next = GrayImage::from_f32(w, h,
///     (0..w * h).map(|i| pattern((i % w) as f32 - 1.0, (i / w) as f32)).collect()).unwrap();
/// let mut fb = Farneback::new(FarnebackParams::default()).unwrap();
/// let mut flow = FlowField::default();
/// fb.calc(&prev, &next, &mut flow).unwrap();
/// let (u, v) = flow.get(32, 24);
/// assert!((u - 1.0).abs() < 0.1 && v.abs() < 0.1);
/// ```
#[derive(Clone, Debug)]
pub struct Farneback {
    params: FarnebackParams,
    poly: PolyConsts,
    bufs: Buffers,
}

#[derive(Clone, Debug, Default)]
struct PolyConsts {
    n: usize,
    g: Vec<f32>,
    xg: Vec<f32>,
    xxg: Vec<f32>,
    ig11: f32,
    ig03: f32,
    ig33: f32,
    ig55: f32,
}

#[derive(Clone, Debug, Default)]
struct Buffers {
    /// Full-resolution inputs as f32.
    src: [Vec<f32>; 2],
    /// Level image.
    level_img: Vec<f32>,
    /// Polynomial coefficients of both frames, 5 planes each.
    r: [Vec<f32>; 2],
    /// Second frame's coefficients interleaved per pixel (for gathers).
    r1i: Vec<f32>,
    /// Gather scratch, 5 rows.
    gbuf: Vec<f32>,
    /// Normal-equation terms, 5 planes.
    m: Vec<f32>,
    /// Flow of the current and the previous level, planar u then v.
    flow: Vec<f32>,
    flow_prev: Vec<f32>,
    // Pyramid (blur + resize) scratch.
    kernel: Vec<f32>,
    need_row: Vec<usize>,
    need_col: Vec<usize>,
    mark: Vec<usize>,
    tap_x: Vec<Tap>,
    tap_y: Vec<Tap>,
    vrows: Vec<f32>,
    pad_row: Vec<f32>,
    blurred: Vec<f32>,
    // Polynomial expansion scratch.
    prow: Vec<f32>,
    pacc: Vec<f32>,
    // Window averaging scratch.
    vsum64: Vec<f64>,
    hsum64: Vec<f64>,
    vsum32: Vec<f32>,
    wkernel: Vec<f32>,
    border_x: Vec<f32>,
    border_y: Vec<f32>,
}

#[derive(Clone, Copy, Debug, Default)]
struct Tap {
    i0: usize,
    i1: usize,
    f: f32,
}

impl Farneback {
    /// A new estimator; fails on invalid parameters.
    pub fn new(params: FarnebackParams) -> Result<Self, FlowError> {
        params.validate()?;
        Ok(Self {
            params,
            poly: PolyConsts::new(params.poly_n, params.poly_sigma),
            bufs: Buffers::default(),
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &FarnebackParams {
        &self.params
    }

    /// Changes the parameters (buffers are kept).
    pub fn set_params(&mut self, params: FarnebackParams) -> Result<(), FlowError> {
        params.validate()?;
        if params.poly_n != self.params.poly_n || params.poly_sigma != self.params.poly_sigma {
            self.poly = PolyConsts::new(params.poly_n, params.poly_sigma);
        }
        self.params = params;
        Ok(())
    }

    /// Flow from `prev` to `next` into `out` (resized to the images' size
    /// unless [`FarnebackParams::use_initial_flow`] is set, in which case its
    /// size must already match and its contents are the initial estimate).
    pub fn calc(
        &mut self,
        prev: &GrayImage,
        next: &GrayImage,
        out: &mut FlowField,
    ) -> Result<(), FlowError> {
        check_len(prev.data.len(), prev.width, prev.height, 1)?;
        check_len(next.data.len(), next.width, next.height, 1)?;
        if (prev.width, prev.height) != (next.width, next.height) {
            return Err(FlowError::SizeMismatch {
                what: "next image",
                got_w: next.width,
                got_h: next.height,
                want_w: prev.width,
                want_h: prev.height,
            });
        }
        self.calc_slices(prev.width, prev.height, &prev.data, &next.data, out)
    }

    /// [`Farneback::calc`] on raw row-major slices of `u8` or `f32` samples
    /// (non-finite `f32` samples are read as 0).
    pub fn calc_slices<T: Pixel>(
        &mut self,
        width: usize,
        height: usize,
        prev: &[T],
        next: &[T],
        out: &mut FlowField,
    ) -> Result<(), FlowError> {
        check_len(prev.len(), width, height, 1)?;
        if next.len() != prev.len() {
            return Err(FlowError::BadBufferLength {
                len: next.len(),
                width,
                height,
                channels: 1,
            });
        }
        if self.params.use_initial_flow {
            if (out.width, out.height) != (width, height) {
                return Err(FlowError::SizeMismatch {
                    what: "initial flow",
                    got_w: out.width,
                    got_h: out.height,
                    want_w: width,
                    want_h: height,
                });
            }
            check_len(out.data.len(), width, height, 2)?;
        } else {
            out.resize(width, height);
        }
        let b = &mut self.bufs;
        for (dst, src) in b.src.iter_mut().zip([prev, next]) {
            dst.clear();
            dst.extend(src.iter().map(|p| p.to_f32()));
        }
        run(&self.params, &self.poly, b, width, height, out);
        Ok(())
    }
}

/// OpenCV's `cvRound` (round half to even).
fn cv_round(v: f64) -> usize {
    v.round_ties_even().max(0.0) as usize
}

/// Floor of an f32 as i32 without a libm call.
#[inline(always)]
fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    t - i32::from((t as f32) > v)
}

fn run(
    p: &FarnebackParams,
    poly: &PolyConsts,
    b: &mut Buffers,
    cols: usize,
    rows: usize,
    out: &mut FlowField,
) {
    const MIN_SIZE: f64 = 32.0;
    let mut levels = 0;
    let mut scale = 1.0f64;
    while levels < p.levels {
        scale *= p.pyr_scale;
        if (cols as f64) * scale < MIN_SIZE || (rows as f64) * scale < MIN_SIZE {
            break;
        }
        levels += 1;
    }

    let full = cols * rows;
    b.level_img.resize(full, 0.0);
    for r in &mut b.r {
        r.resize(5 * full, 0.0);
    }
    b.m.resize(5 * full, 0.0);
    b.r1i.resize(5 * full, 0.0);
    b.gbuf.resize(5 * cols, 0.0);
    b.flow.resize(2 * full, 0.0);
    b.flow_prev.resize(2 * full, 0.0);

    let mut prev_size: Option<(usize, usize)> = None;
    for k in (0..=levels).rev() {
        let mut scale = 1.0f64;
        for _ in 0..k {
            scale *= p.pyr_scale;
        }
        let sigma = (1.0 / scale - 1.0) * 0.5;
        let ksize = ((sigma * 5.0).round_ties_even() as usize | 1).max(3);
        let w = cv_round(cols as f64 * scale).max(1);
        let h = cv_round(rows as f64 * scale).max(1);
        let n = w * h;

        // Initial flow of this level.
        std::mem::swap(&mut b.flow, &mut b.flow_prev);
        match prev_size {
            None => {
                let (fu, fv) = b.flow[..2 * n].split_at_mut(n);
                if p.use_initial_flow {
                    resize_area_flow(&out.data, cols, rows, fu, fv, w, h, scale as f32);
                } else {
                    fu.fill(0.0);
                    fv.fill(0.0);
                }
            }
            Some((pw, ph)) => {
                let pn = pw * ph;
                let (pu, pv) = b.flow_prev[..2 * pn].split_at_mut(pn);
                let (fu, fv) = b.flow[..2 * n].split_at_mut(n);
                let s = (1.0 / p.pyr_scale) as f32;
                resize_linear(pu, pw, ph, fu, w, h, s, &mut b.tap_x, &mut b.tap_y);
                resize_linear(pv, pw, ph, fv, w, h, s, &mut b.tap_x, &mut b.tap_y);
            }
        }

        // Pyramid images and their polynomial expansions.
        gaussian_kernel(ksize, if k == 0 { 0.0 } else { sigma }, &mut b.kernel);
        for i in 0..2 {
            pyramid_image(b, i, cols, rows, w, h);
            let mut r = std::mem::take(&mut b.r[i]);
            poly_exp(
                &b.level_img[..n],
                w,
                h,
                poly,
                &mut b.prow,
                &mut b.pacc,
                &mut r[..5 * n],
            );
            b.r[i] = r;
        }

        // The second frame's coefficients, interleaved for the gathers.
        {
            let r1 = &b.r[1][..5 * n];
            for (i, d) in b.r1i[..5 * n].chunks_exact_mut(5).enumerate() {
                for (c, v) in d.iter_mut().enumerate() {
                    *v = r1[c * n + i];
                }
            }
        }

        // Border confidence ramps.
        border_ramp(w, &mut b.border_x);
        border_ramp(h, &mut b.border_y);

        let (fu, fv) = b.flow[..2 * n].split_at_mut(n);
        let lv = Level {
            w,
            h,
            r0: &b.r[0][..5 * n],
            r1i: &b.r1i[..5 * n],
            bx: &b.border_x,
            by: &b.border_y,
        };
        lv.update_matrices(fu, fv, &mut b.m[..5 * n], 0, h, &mut b.gbuf);
        if p.gaussian {
            window_kernel(p.winsize, &mut b.wkernel);
        }
        for it in 0..p.iterations {
            let update = it + 1 < p.iterations;
            if p.gaussian {
                lv.flow_gaussian(
                    fu,
                    fv,
                    &mut b.m[..5 * n],
                    &b.wkernel,
                    &mut b.vsum32,
                    &mut b.hsum64,
                    &mut b.gbuf,
                    update,
                );
            } else {
                lv.flow_box(
                    fu,
                    fv,
                    &mut b.m[..5 * n],
                    p.winsize,
                    &mut b.vsum64,
                    &mut b.hsum64,
                    &mut b.gbuf,
                    update,
                );
            }
        }
        prev_size = Some((w, h));
    }

    // Level 0 has the full size: interleave into the output.
    let (fu, fv) = b.flow[..2 * full].split_at(full);
    for ((o, &u), &v) in out.data.chunks_exact_mut(2).zip(fu).zip(fv) {
        o[0] = u;
        o[1] = v;
    }
}

fn border_ramp(len: usize, out: &mut Vec<f32>) {
    const BORDER: [f32; 5] = [0.14, 0.14, 0.4472, 0.4472, 0.4472];
    out.clear();
    out.extend((0..len).map(|i| {
        let a = if i < 5 { BORDER[i] } else { 1.0 };
        let b = if i + 5 >= len {
            BORDER[len - i - 1]
        } else {
            1.0
        };
        a * b
    }));
}

/// OpenCV's `getGaussianKernel(ksize, sigma, CV_32F)`.
fn gaussian_kernel(ksize: usize, sigma: f64, out: &mut Vec<f32>) {
    const SMALL: [&[f32]; 4] = [
        &[1.0],
        &[0.25, 0.5, 0.25],
        &[0.0625, 0.25, 0.375, 0.25, 0.0625],
        &[
            0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
        ],
    ];
    out.clear();
    if sigma <= 0.0 && ksize % 2 == 1 && ksize <= 7 {
        out.extend_from_slice(SMALL[ksize / 2]);
        return;
    }
    let sigma = if sigma > 0.0 {
        sigma
    } else {
        ((ksize as f64 - 1.0) * 0.5 - 1.0) * 0.3 + 0.8
    };
    let scale2 = -0.5 / (sigma * sigma);
    let mut sum = 0.0f64;
    for i in 0..ksize {
        let x = i as f64 - (ksize as f64 - 1.0) * 0.5;
        let t = (scale2 * x * x).exp() as f32;
        out.push(t);
        sum += f64::from(t);
    }
    let inv = 1.0 / sum;
    for v in out.iter_mut() {
        *v = (f64::from(*v) * inv) as f32;
    }
}

/// OpenCV's BORDER_REFLECT_101 index.
#[inline]
fn reflect101(i: isize, len: usize) -> usize {
    if len == 1 {
        return 0;
    }
    let len = len as isize;
    let mut i = i;
    while i < 0 || i >= len {
        if i < 0 {
            i = -i;
        }
        if i >= len {
            i = 2 * (len - 1) - i;
        }
    }
    i as usize
}

/// Bilinear taps of OpenCV's `resize(INTER_LINEAR)` from `src_len` to
/// `dst_len` (half-pixel centres, clamped at the borders).
fn linear_taps(src_len: usize, dst_len: usize, taps: &mut Vec<Tap>) {
    taps.clear();
    let scale = 1.0 / (dst_len as f64 / src_len as f64);
    for d in 0..dst_len {
        let mut f = ((d as f64 + 0.5) * scale - 0.5) as f32;
        let mut s = floor_i32(f);
        f -= s as f32;
        if s < 0 {
            s = 0;
            f = 0.0;
        }
        if s as usize >= src_len - 1 {
            s = (src_len - 1) as i32;
            f = 0.0;
        }
        let s = s as usize;
        taps.push(Tap {
            i0: s,
            i1: (s + 1).min(src_len - 1),
            f,
        });
    }
    if src_len == dst_len {
        for (d, t) in taps.iter_mut().enumerate() {
            *t = Tap {
                i0: d,
                i1: d,
                f: 0.0,
            };
        }
    }
}

/// Bilinear resize of one plane, multiplied by `mul`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn resize_linear(
    src: &[f32],
    sw: usize,
    sh: usize,
    dst: &mut [f32],
    dw: usize,
    dh: usize,
    mul: f32,
    tx: &mut Vec<Tap>,
    ty: &mut Vec<Tap>,
) {
    linear_taps(sw, dw, tx);
    linear_taps(sh, dh, ty);
    for (drow, t) in dst.chunks_exact_mut(dw).zip(ty.iter()) {
        let r0 = &src[t.i0 * sw..(t.i0 + 1) * sw];
        let r1 = &src[t.i1 * sw..(t.i1 + 1) * sw];
        let (b0, b1) = (1.0 - t.f, t.f);
        for (d, x) in drow.iter_mut().zip(tx.iter()) {
            let a = r0[x.i0] * (1.0 - x.f) + r0[x.i1] * x.f;
            let c = r1[x.i0] * (1.0 - x.f) + r1[x.i1] * x.f;
            *d = (a * b0 + c * b1) * mul;
        }
    }
}

/// Area-average resize of the interleaved initial flow into planar `u`, `v`
/// (OpenCV's `INTER_AREA` for downscaling), times `mul`.
#[allow(clippy::too_many_arguments)]
fn resize_area_flow(
    src: &[f32],
    sw: usize,
    sh: usize,
    du: &mut [f32],
    dv: &mut [f32],
    dw: usize,
    dh: usize,
    mul: f32,
) {
    // Overlap weights of destination cell d with source cells, per axis.
    fn weights(src_len: usize, dst_len: usize, d: usize) -> impl Iterator<Item = (usize, f64)> {
        let s = src_len as f64 / dst_len as f64;
        let a = d as f64 * s;
        let e = ((d + 1) as f64 * s).min(src_len as f64);
        let first = a.floor() as usize;
        let last = (e.ceil() as usize).min(src_len);
        (first..last).filter_map(move |i| {
            let lo = (i as f64).max(a);
            let hi = ((i + 1) as f64).min(e);
            (hi > lo).then(|| (i, (hi - lo) / s))
        })
    }
    for dy in 0..dh {
        for dx in 0..dw {
            let (mut su, mut sv, mut sw_) = (0.0f64, 0.0f64, 0.0f64);
            for (y, wy) in weights(sh, dh, dy) {
                for (x, wx) in weights(sw, dw, dx) {
                    let i = 2 * (y * sw + x);
                    let wgt = wx * wy;
                    su += wgt * f64::from(src[i]);
                    sv += wgt * f64::from(src[i + 1]);
                    sw_ += wgt;
                }
            }
            let inv = if sw_ > 0.0 { 1.0 / sw_ } else { 0.0 };
            let (u, v) = ((su * inv) as f32 * mul, (sv * inv) as f32 * mul);
            du[dy * dw + dx] = if u.is_finite() { u } else { 0.0 };
            dv[dy * dw + dx] = if v.is_finite() { v } else { 0.0 };
        }
    }
}

/// Blur full-resolution image `i` with `b.kernel` (reflect-101 borders) and
/// resample it bilinearly to `w x h` into `b.level_img`. Only the rows and
/// columns the resampling reads are blurred.
#[inline(always)]
fn pyramid_image(b: &mut Buffers, i: usize, cols: usize, rows: usize, w: usize, h: usize) {
    let src = &b.src[i];
    let half = b.kernel.len() / 2;
    linear_taps(cols, w, &mut b.tap_x);
    linear_taps(rows, h, &mut b.tap_y);

    // Needed source rows / columns and their compact indices.
    fn needed(taps: &[Tap], len: usize, mark: &mut Vec<usize>, list: &mut Vec<usize>) {
        mark.clear();
        mark.resize(len, usize::MAX);
        for t in taps {
            mark[t.i0] = 0;
            mark[t.i1] = 0;
        }
        list.clear();
        for (s, m) in mark.iter_mut().enumerate() {
            if *m == 0 {
                *m = list.len();
                list.push(s);
            }
        }
    }
    needed(&b.tap_y, rows, &mut b.mark, &mut b.need_row);
    for t in b.tap_y.iter_mut() {
        t.i0 = b.mark[t.i0];
        t.i1 = b.mark[t.i1];
    }
    needed(&b.tap_x, cols, &mut b.mark, &mut b.need_col);
    for t in b.tap_x.iter_mut() {
        t.i0 = b.mark[t.i0];
        t.i1 = b.mark[t.i1];
    }
    let nr = b.need_row.len();
    let nc = b.need_col.len();

    // Vertical pass on the needed rows (all columns).
    b.vrows.clear();
    b.vrows.resize(nr * cols, 0.0);
    for (vrow, &r) in b.vrows.chunks_exact_mut(cols).zip(&b.need_row) {
        for (k, &g) in b.kernel.iter().enumerate() {
            let sr = reflect101(r as isize + k as isize - half as isize, rows);
            let srow = &src[sr * cols..(sr + 1) * cols];
            for (d, &s) in vrow.iter_mut().zip(srow) {
                *d += g * s;
            }
        }
    }

    // Horizontal pass at the needed columns.
    b.blurred.clear();
    b.blurred.resize(nr * nc, 0.0);
    b.pad_row.resize(cols + 2 * half, 0.0);
    let dense = nc == cols;
    for (vrow, brow) in b
        .vrows
        .chunks_exact(cols)
        .zip(b.blurred.chunks_exact_mut(nc))
    {
        for (j, d) in b.pad_row.iter_mut().enumerate() {
            *d = vrow[reflect101(j as isize - half as isize, cols)];
        }
        if dense {
            for (k, &g) in b.kernel.iter().enumerate() {
                for (d, &s) in brow.iter_mut().zip(&b.pad_row[k..k + cols]) {
                    *d += g * s;
                }
            }
        } else {
            for (d, &c) in brow.iter_mut().zip(&b.need_col) {
                let win = &b.pad_row[c..c + b.kernel.len()];
                *d = win.iter().zip(&b.kernel).map(|(&s, &g)| s * g).sum();
            }
        }
    }

    // Bilinear resampling (horizontal, then vertical, as OpenCV).
    let out = &mut b.level_img[..w * h];
    for (drow, t) in out.chunks_exact_mut(w).zip(&b.tap_y) {
        let r0 = &b.blurred[t.i0 * nc..(t.i0 + 1) * nc];
        let r1 = &b.blurred[t.i1 * nc..(t.i1 + 1) * nc];
        let (b0, b1) = (1.0 - t.f, t.f);
        for (d, x) in drow.iter_mut().zip(&b.tap_x) {
            let a = r0[x.i0] * (1.0 - x.f) + r0[x.i1] * x.f;
            let c = r1[x.i0] * (1.0 - x.f) + r1[x.i1] * x.f;
            *d = a * b0 + c * b1;
        }
    }
}

impl PolyConsts {
    /// Applicability and the needed entries of the inverse Gram matrix
    /// (OpenCV's `FarnebackPrepareGaussian`).
    fn new(n: usize, sigma: f64) -> Self {
        let sigma = if sigma < f64::from(f32::EPSILON) {
            n as f64 * 0.3
        } else {
            sigma
        };
        let ni = n as i64;
        let mut g: Vec<f32> = (-ni..=ni)
            .map(|x| (-((x * x) as f64) / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let s: f64 = 1.0 / g.iter().map(|&v| f64::from(v)).sum::<f64>();
        for v in &mut g {
            *v = (f64::from(*v) * s) as f32;
        }
        let xg: Vec<f32> = (-ni..=ni).zip(&g).map(|(x, &v)| x as f32 * v).collect();
        let xxg: Vec<f32> = (-ni..=ni)
            .zip(&g)
            .map(|(x, &v)| (x * x) as f32 * v)
            .collect();

        // Gram matrix of the basis {1, x, y, x^2, y^2, xy} under the
        // applicability; only these moments are non-zero.
        let (mut g00, mut g11, mut g33, mut g55) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (y, &gy) in (-ni..=ni).zip(&g) {
            for (x, &gx) in (-ni..=ni).zip(&g) {
                let w = f64::from(gy) * f64::from(gx);
                let (xf, yf) = (x as f64, y as f64);
                g00 += w;
                g11 += w * xf * xf;
                g33 += w * xf * xf * xf * xf;
                g55 += w * xf * xf * yf * yf;
            }
        }
        // The matrix is block structured: {1, x^2, y^2} couple, the rest are
        // diagonal. Invert the 3x3 block [[g00, g11, g11], [g11, g33, g55],
        // [g11, g55, g33]] in closed form.
        let a = g00;
        let b = g11;
        let c = g33;
        let d = g55;
        // det of [[a,b,b],[b,c,d],[b,d,c]] = a(c^2-d^2) - 2b^2(c-d)
        let det = a * (c * c - d * d) - 2.0 * b * b * (c - d);
        let inv03 = (b * d - b * c) / det; // cofactor(0,1) of the block
        let inv33 = (a * c - b * b) / det;
        Self {
            n,
            xg: xg[n..].to_vec(),
            xxg: xxg[n..].to_vec(),
            g: g[n..].to_vec(),
            ig11: (1.0 / g11) as f32,
            ig03: inv03 as f32,
            ig33: inv33 as f32,
            ig55: (1.0 / g55) as f32,
        }
    }
}

/// Polynomial expansion of `img` into 5 planes of `r`:
/// `[r_y, r_x, r_yy, r_xx, r_xy]` (the constant term is not needed).
#[inline(always)]
fn poly_exp(
    img: &[f32],
    w: usize,
    h: usize,
    pc: &PolyConsts,
    prow: &mut Vec<f32>,
    pacc: &mut Vec<f32>,
    r: &mut [f32],
) {
    let n = pc.n;
    let pw = w + 2 * n;
    prow.clear();
    prow.resize(3 * pw, 0.0);
    pacc.clear();
    pacc.resize(6 * w, 0.0);
    let (g, xg, xxg) = (&pc.g, &pc.xg, &pc.xxg);
    let plane = w * h;
    for y in 0..h {
        // Vertical part: t0 = sum g I, t1 = sum y g I, t2 = sum y^2 g I.
        let (t0, rest) = prow.split_at_mut(pw);
        let (t1, t2) = rest.split_at_mut(pw);
        {
            let (t0, t1, t2) = (&mut t0[n..n + w], &mut t1[n..n + w], &mut t2[n..n + w]);
            let row = &img[y * w..(y + 1) * w];
            for ((a, b), (c, &s)) in t0.iter_mut().zip(t1.iter_mut()).zip(t2.iter_mut().zip(row)) {
                *a = s * g[0];
                *b = 0.0;
                *c = 0.0;
            }
            for k in 1..=n {
                let ym = y.saturating_sub(k);
                let yp = (y + k).min(h - 1);
                let sm = &img[ym * w..(ym + 1) * w];
                let sp = &img[yp * w..(yp + 1) * w];
                let (gk, xgk, xxgk) = (g[k], xg[k], xxg[k]);
                for x in 0..w {
                    let p = sm[x] + sp[x];
                    t0[x] += gk * p;
                    t1[x] += xgk * (sp[x] - sm[x]);
                    t2[x] += xxgk * p;
                }
            }
        }
        // Replicated borders.
        for t in [&mut *t0, &mut *t1, &mut *t2] {
            let (l, r_) = (t[n], t[n + w - 1]);
            t[..n].fill(l);
            t[n + w..].fill(r_);
        }
        // Horizontal part.
        let (b1, rest) = pacc.split_at_mut(w);
        let (b2, rest) = rest.split_at_mut(w);
        let (b3, rest) = rest.split_at_mut(w);
        let (b4, rest) = rest.split_at_mut(w);
        let (b5, b6) = rest.split_at_mut(w);
        let g0 = g[0];
        for x in 0..w {
            b1[x] = t0[n + x] * g0;
            b2[x] = 0.0;
            b3[x] = t1[n + x] * g0;
            b4[x] = 0.0;
            b5[x] = t2[n + x] * g0;
            b6[x] = 0.0;
        }
        for k in 1..=n {
            let (gk, xgk, xxgk) = (g[k], xg[k], xxg[k]);
            let (t0p, t0m) = (&t0[n + k..n + k + w], &t0[n - k..n - k + w]);
            let (t1p, t1m) = (&t1[n + k..n + k + w], &t1[n - k..n - k + w]);
            let (t2p, t2m) = (&t2[n + k..n + k + w], &t2[n - k..n - k + w]);
            for x in 0..w {
                let tg = t0p[x] + t0m[x];
                b1[x] += tg * gk;
                b4[x] += tg * xxgk;
                b2[x] += (t0p[x] - t0m[x]) * xgk;
                b3[x] += (t1p[x] + t1m[x]) * gk;
                b6[x] += (t1p[x] - t1m[x]) * xgk;
                b5[x] += (t2p[x] + t2m[x]) * gk;
            }
        }
        let o = y * w;
        let (ry, rest) = r.split_at_mut(plane);
        let (rx, rest) = rest.split_at_mut(plane);
        let (ryy, rest) = rest.split_at_mut(plane);
        let (rxx, rxy) = rest.split_at_mut(plane);
        let (ig11, ig03, ig33, ig55) = (pc.ig11, pc.ig03, pc.ig33, pc.ig55);
        for x in 0..w {
            ry[o + x] = b3[x] * ig11;
            rx[o + x] = b2[x] * ig11;
            ryy[o + x] = b1[x] * ig03 + b5[x] * ig33;
            rxx[o + x] = b1[x] * ig03 + b4[x] * ig33;
            rxy[o + x] = b6[x] * ig55;
        }
    }
}

/// Sigma `0.3 * (winsize / 2)` Gaussian window, half kernel `[k0, k1, ..]`.
fn window_kernel(winsize: usize, out: &mut Vec<f32>) {
    let m = winsize / 2;
    let sigma = m as f64 * 0.3;
    out.clear();
    out.push(1.0);
    let mut s = 1.0f64;
    for i in 1..=m {
        let t = (-((i * i) as f64) / (2.0 * sigma * sigma)).exp() as f32;
        out.push(t);
        s += f64::from(t) * 2.0;
    }
    let s = 1.0 / s;
    for v in out.iter_mut() {
        *v = (f64::from(*v) * s) as f32;
    }
}

struct Level<'a> {
    w: usize,
    h: usize,
    r0: &'a [f32],
    r1i: &'a [f32],
    bx: &'a [f32],
    by: &'a [f32],
}

impl Level<'_> {
    /// Normal-equation terms `[G11, G12, G22, h1, h2]` for rows `y0..y1`
    /// from the current flow (OpenCV's `FarnebackUpdateMatrices`).
    /// `gbuf` is scratch of at least `5 * w` values.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn update_matrices(
        &self,
        fu: &[f32],
        fv: &[f32],
        m: &mut [f32],
        y0: usize,
        y1: usize,
        gbuf: &mut [f32],
    ) {
        let (w, h) = (self.w, self.h);
        let n = w * h;
        let r0 = self.r0;
        let r1i = self.r1i;
        let (r0y, r0x, r0yy, r0xx, r0xy) = (
            &r0[..n],
            &r0[n..2 * n],
            &r0[2 * n..3 * n],
            &r0[3 * n..4 * n],
            &r0[4 * n..5 * n],
        );
        let (g0, rest) = gbuf[..5 * w].split_at_mut(w);
        let (g1, rest) = rest.split_at_mut(w);
        let (g2, rest) = rest.split_at_mut(w);
        let (g3, g4) = rest.split_at_mut(w);
        let (m0, rest) = m.split_at_mut(n);
        let (m1, rest) = rest.split_at_mut(n);
        let (m2, rest) = rest.split_at_mut(n);
        let (m3, m4) = rest.split_at_mut(n);
        let wl = (w - 1) as u32;
        let hl = (h - 1) as u32;
        let bx = &self.bx[..w];
        for y in y0..y1 {
            let o = y * w;
            let (u, v) = (&fu[o..o + w], &fv[o..o + w]);
            let (a0, a1, a2, a3, a4) = (
                &r0y[o..o + w],
                &r0x[o..o + w],
                &r0yy[o..o + w],
                &r0xx[o..o + w],
                &r0xy[o..o + w],
            );
            // Gather: the second frame's coefficients at the displaced
            // position, bilinearly; outside, stand-ins that reproduce
            // OpenCV's one-frame formula below.
            for x in 0..w {
                let fx = x as f32 + u[x];
                let fy = y as f32 + v[x];
                let x1 = floor_i32(fx);
                let y1 = floor_i32(fy);
                if (x1 as u32) < wl && (y1 as u32) < hl {
                    let ax = fx - x1 as f32;
                    let ay = fy - y1 as f32;
                    let a00 = (1.0 - ax) * (1.0 - ay);
                    let a01 = ax * (1.0 - ay);
                    let a10 = (1.0 - ax) * ay;
                    let a11 = ax * ay;
                    let j = 5 * (y1 as usize * w + x1 as usize);
                    let p: &[f32; 10] = r1i[j..j + 10].try_into().expect("10 values");
                    let q: &[f32; 10] = r1i[j + 5 * w..j + 5 * w + 10]
                        .try_into()
                        .expect("10 values");
                    let bil = |c: usize| a00 * p[c] + a01 * p[c + 5] + a10 * q[c] + a11 * q[c + 5];
                    g0[x] = bil(0);
                    g1[x] = bil(1);
                    g2[x] = bil(2);
                    g3[x] = bil(3);
                    g4[x] = bil(4);
                } else {
                    // (a + a) * 0.5 == a and (a + a) * 0.25 == a * 0.5 exactly.
                    g0[x] = 0.0;
                    g1[x] = 0.0;
                    g2[x] = a2[x];
                    g3[x] = a3[x];
                    g4[x] = a4[x];
                }
            }
            let by = self.by[y];
            let (o0, o1, o2, o3, o4) = (
                &mut m0[o..o + w],
                &mut m1[o..o + w],
                &mut m2[o..o + w],
                &mut m3[o..o + w],
                &mut m4[o..o + w],
            );
            for x in 0..w {
                let (dx, dy) = (u[x], v[x]);
                let r4 = (a2[x] + g2[x]) * 0.5;
                let r5 = (a3[x] + g3[x]) * 0.5;
                let r6 = (a4[x] + g4[x]) * 0.25;
                let r2 = (a0[x] - g0[x]) * 0.5 + (r4 * dy + r6 * dx);
                let r3 = (a1[x] - g1[x]) * 0.5 + (r6 * dy + r5 * dx);
                let s = bx[x] * by;
                let (r2, r3, r4, r5, r6) = (r2 * s, r3 * s, r4 * s, r5 * s, r6 * s);
                o0[x] = r4 * r4 + r6 * r6;
                o1[x] = (r4 + r5) * r6;
                o2[x] = r5 * r5 + r6 * r6;
                o3[x] = r4 * r2 + r6 * r3;
                o4[x] = r6 * r2 + r5 * r3;
            }
        }
    }

    /// Solves one row of flow from the averaged terms.
    #[inline(always)]
    fn solve_row(&self, hs: [&[f64]; 5], scale: f64, fu: &mut [f32], fv: &mut [f32]) {
        let [a, b, c, d, e] = hs;
        for x in 0..self.w {
            let g11 = a[x] * scale;
            let g12 = b[x] * scale;
            let g22 = c[x] * scale;
            let h1 = d[x] * scale;
            let h2 = e[x] * scale;
            let idet = 1.0 / (g11 * g22 - g12 * g12 + 1e-3);
            let u = ((g11 * h2 - g12 * h1) * idet) as f32;
            let v = ((g22 * h1 - g12 * h2) * idet) as f32;
            fu[x] = if u.is_finite() { u } else { 0.0 };
            fv[x] = if v.is_finite() { v } else { 0.0 };
        }
    }

    /// One iteration with the box window (OpenCV's
    /// `FarnebackUpdateFlow_Blur`); running sums in f64.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn flow_box(
        &self,
        fu: &mut [f32],
        fv: &mut [f32],
        m: &mut [f32],
        winsize: usize,
        vsum: &mut Vec<f64>,
        hsum: &mut Vec<f64>,
        gbuf: &mut [f32],
        update: bool,
    ) {
        let (w, h) = (self.w, self.h);
        let n = w * h;
        let r = winsize / 2;
        let pad = r + 1;
        let pw = w + 2 * pad;
        let scale = 1.0 / (winsize * winsize) as f64;
        vsum.clear();
        vsum.resize(5 * pw, 0.0);
        hsum.clear();
        hsum.resize(5 * w, 0.0);
        // Window of row -1: rows -1-r ..= -1+r, clamped.
        for c in 0..5 {
            let vs = &mut vsum[c * pw + pad..c * pw + pad + w];
            for j in -(r as isize) - 1..r as isize {
                let row = j.clamp(0, h as isize - 1) as usize;
                let src = &m[c * n + row * w..c * n + (row + 1) * w];
                for (d, &s) in vs.iter_mut().zip(src) {
                    *d += f64::from(s);
                }
            }
        }
        for y in 0..h {
            let add = (y + r).min(h - 1);
            let sub = (y as isize - r as isize - 1).max(0) as usize;
            for c in 0..5 {
                let vs = &mut vsum[c * pw..(c + 1) * pw];
                let sa = &m[c * n + add * w..c * n + (add + 1) * w];
                let ss = &m[c * n + sub * w..c * n + (sub + 1) * w];
                for ((d, &a), &s) in vs[pad..pad + w].iter_mut().zip(sa).zip(ss) {
                    *d += f64::from(a) - f64::from(s);
                }
                let (l, rr) = (vs[pad], vs[pad + w - 1]);
                vs[..pad].fill(l);
                vs[pad + w..].fill(rr);
            }
            // Horizontal running sums, five independent chains.
            let vs: [&[f64]; 5] = std::array::from_fn(|c| &vsum[c * pw..(c + 1) * pw]);
            let mut s = [0.0f64; 5];
            for c in 0..5 {
                // Window of column -1: columns -1-r ..= -1+r (padded).
                let base = pad as isize - 1;
                for j in -(r as isize)..=(r as isize) {
                    s[c] += vs[c][(base + j) as usize];
                }
            }
            {
                let (h0, rest) = hsum.split_at_mut(w);
                let (h1, rest) = rest.split_at_mut(w);
                let (h2, rest) = rest.split_at_mut(w);
                let (h3, h4) = rest.split_at_mut(w);
                for x in 0..w {
                    let ia = pad + x + r;
                    let is = pad + x - r - 1;
                    s[0] += vs[0][ia] - vs[0][is];
                    s[1] += vs[1][ia] - vs[1][is];
                    s[2] += vs[2][ia] - vs[2][is];
                    s[3] += vs[3][ia] - vs[3][is];
                    s[4] += vs[4][ia] - vs[4][is];
                    h0[x] = s[0];
                    h1[x] = s[1];
                    h2[x] = s[2];
                    h3[x] = s[3];
                    h4[x] = s[4];
                }
            }
            let hs: [&[f64]; 5] = std::array::from_fn(|c| &hsum[c * w..(c + 1) * w]);
            let o = y * w;
            self.solve_row(hs, scale, &mut fu[o..o + w], &mut fv[o..o + w]);
            // Row y-r-1 has been subtracted for the last time: refresh it.
            if update && y > r {
                let ry = y - r - 1;
                self.update_matrices(fu, fv, m, ry, ry + 1, gbuf);
            }
        }
        if update {
            let from = h.saturating_sub(r + 1);
            self.update_matrices(fu, fv, m, from, h, gbuf);
        }
    }

    /// One iteration with the Gaussian window (OpenCV's
    /// `FarnebackUpdateFlow_GaussianBlur`).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn flow_gaussian(
        &self,
        fu: &mut [f32],
        fv: &mut [f32],
        m: &mut [f32],
        kernel: &[f32],
        vsum: &mut Vec<f32>,
        hsum: &mut Vec<f64>,
        gbuf: &mut [f32],
        update: bool,
    ) {
        let (w, h) = (self.w, self.h);
        let n = w * h;
        let r = kernel.len() - 1;
        let pw = w + 2 * r;
        vsum.clear();
        vsum.resize(5 * pw, 0.0);
        hsum.clear();
        hsum.resize(5 * w, 0.0);
        for y in 0..h {
            for c in 0..5 {
                let vs = &mut vsum[c * pw..(c + 1) * pw];
                let plane = &m[c * n..(c + 1) * n];
                {
                    let d = &mut vs[r..r + w];
                    let src = &plane[y * w..(y + 1) * w];
                    for (d, &s) in d.iter_mut().zip(src) {
                        *d = s * kernel[0];
                    }
                    for (i, &k) in kernel.iter().enumerate().skip(1) {
                        let yp = (y + i).min(h - 1);
                        let ym = y.saturating_sub(i);
                        let sp = &plane[yp * w..(yp + 1) * w];
                        let sm = &plane[ym * w..(ym + 1) * w];
                        for ((d, &a), &b) in d.iter_mut().zip(sp).zip(sm) {
                            *d += (a + b) * k;
                        }
                    }
                }
                let (l, rr) = (vs[r], vs[r + w - 1]);
                vs[..r].fill(l);
                vs[r + w..].fill(rr);
                let hs = &mut hsum[c * w..(c + 1) * w];
                horizontal_gauss(vs, r, w, kernel, hs);
            }
            let hs: [&[f64]; 5] = std::array::from_fn(|c| &hsum[c * w..(c + 1) * w]);
            let o = y * w;
            self.solve_row(hs, 1.0, &mut fu[o..o + w], &mut fv[o..o + w]);
            if update && y > r {
                let ry = y - r - 1;
                self.update_matrices(fu, fv, m, ry, ry + 1, gbuf);
            }
        }
        if update {
            let from = h.saturating_sub(r + 1);
            self.update_matrices(fu, fv, m, from, h, gbuf);
        }
    }
}

/// Horizontal Gaussian of one padded row `vs` (padding `r` each side) into
/// `out` (f64).
#[inline(always)]
fn horizontal_gauss(vs: &[f32], r: usize, w: usize, kernel: &[f32], out: &mut [f64]) {
    // f32 accumulation in chunks so the compiler can vectorise.
    const CH: usize = 64;
    let mut acc = [0.0f32; CH];
    let mut x0 = 0;
    while x0 < w {
        let len = CH.min(w - x0);
        let acc = &mut acc[..len];
        let c = &vs[r + x0..r + x0 + len];
        for (a, &v) in acc.iter_mut().zip(c) {
            *a = v * kernel[0];
        }
        for (i, &k) in kernel.iter().enumerate().skip(1) {
            let p = &vs[r + x0 + i..r + x0 + i + len];
            let q = &vs[r + x0 - i..r + x0 - i + len];
            for ((a, &pv), &qv) in acc.iter_mut().zip(p).zip(q) {
                *a += k * (qv + pv);
            }
        }
        for (o, &a) in out[x0..x0 + len].iter_mut().zip(acc.iter()) {
            *o = f64::from(a);
        }
        x0 += len;
    }
}
