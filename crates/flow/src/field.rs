//! The two-channel flow field and what is computed from it.

use crate::error::{FlowError, check_len};

/// A dense flow field in pixels: `data` holds `(u, v)` interleaved per pixel,
/// row-major, `2 * width * height` values. The flow at pixel `(x, y)` of the
/// previous frame points to `(x + u, y + v)` in the next frame (OpenCV's and
/// Middlebury's convention).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FlowField {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `(u, v)` per pixel, row-major.
    pub data: Vec<f32>,
}

/// Endpoint-error statistics between an estimate and a reference field.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EpeStats {
    /// Mean endpoint error over the pixels counted, in pixels.
    pub mean: f64,
    /// Root-mean-square endpoint error, in pixels.
    pub rms: f64,
    /// Largest endpoint error, in pixels.
    pub max: f64,
    /// Pixels counted (those whose reference and estimate are both finite).
    pub count: usize,
}

impl FlowField {
    /// A zero field.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; 2 * width * height],
        }
    }

    /// Wraps interleaved `(u, v)` data; fails when the length is not
    /// `2 * width * height`.
    pub fn from_data(width: usize, height: usize, data: Vec<f32>) -> Result<Self, FlowError> {
        check_len(data.len(), width, height, 2)?;
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Resizes to `width x height` reusing the allocation; the contents are
    /// unspecified afterwards unless the size was already right.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(2 * width * height, 0.0);
    }

    /// Sets every vector to zero.
    pub fn fill_zero(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
    }

    /// The flow `(u, v)` at (col, row).
    #[inline]
    pub fn get(&self, col: usize, row: usize) -> (f32, f32) {
        let i = 2 * (row * self.width + col);
        (self.data[i], self.data[i + 1])
    }

    /// Sets the flow at (col, row).
    #[inline]
    pub fn set(&mut self, col: usize, row: usize, u: f32, v: f32) {
        let i = 2 * (row * self.width + col);
        self.data[i] = u;
        self.data[i + 1] = v;
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.data.iter().all(|v| v.is_finite())
    }

    /// Length of each vector, row-major, `width * height` values: the map the
    /// paper shows as "simplified depth" (under camera translation, nearer
    /// surfaces move more).
    pub fn magnitude(&self) -> Vec<f32> {
        let mut out = Vec::new();
        self.magnitude_into(&mut out);
        out
    }

    /// [`FlowField::magnitude`] into a reused buffer.
    pub fn magnitude_into(&self, out: &mut Vec<f32>) {
        out.clear();
        out.extend(self.data.chunks_exact(2).map(|p| p[0].hypot(p[1])));
    }

    /// Largest finite vector length (0 for an empty or all-NaN field).
    pub fn max_magnitude(&self) -> f32 {
        self.data
            .chunks_exact(2)
            .map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt())
            .filter(|m| m.is_finite())
            .fold(0.0, f32::max)
    }

    /// Network input: each component divided by `max_displacement` (pixels)
    /// and clamped to `[-1, 1]`, written planar (channel-major, `CHW`): first
    /// all `u`, then all `v`, `2 * width * height` values. Non-finite values
    /// become 0. With the simulator's 256x256 camera a `max_displacement` of
    /// 16 px keeps typical inter-frame motion inside the range.
    pub fn normalized_planar_into(&self, max_displacement: f32, out: &mut Vec<f32>) {
        let n = self.width * self.height;
        out.clear();
        out.resize(2 * n, 0.0);
        let inv = 1.0 / max_displacement;
        let (us, vs) = out.split_at_mut(n);
        for ((p, u), v) in self.data.chunks_exact(2).zip(us).zip(vs) {
            *u = scale_unit(p[0], inv);
            *v = scale_unit(p[1], inv);
        }
    }

    /// Like [`FlowField::normalized_planar_into`] but interleaved (`HWC`),
    /// the layout of `data`.
    pub fn normalized_interleaved_into(&self, max_displacement: f32, out: &mut Vec<f32>) {
        let inv = 1.0 / max_displacement;
        out.clear();
        out.extend(self.data.iter().map(|&v| scale_unit(v, inv)));
    }

    /// Endpoint error against `reference` (e.g. ground truth). Pixels where
    /// either field is non-finite are skipped (ground truth marks pixels with
    /// no defined flow as NaN).
    pub fn endpoint_error(&self, reference: &FlowField) -> Result<EpeStats, FlowError> {
        if self.width != reference.width || self.height != reference.height {
            return Err(FlowError::SizeMismatch {
                what: "reference flow",
                got_w: reference.width,
                got_h: reference.height,
                want_w: self.width,
                want_h: self.height,
            });
        }
        Ok(epe_stats(&self.data, &reference.data, |_| true))
    }

    /// Endpoint error over pixels at least `margin` pixels from every border.
    pub fn endpoint_error_inner(
        &self,
        reference: &FlowField,
        margin: usize,
    ) -> Result<EpeStats, FlowError> {
        self.endpoint_error(reference)?; // size check
        let (w, h) = (self.width, self.height);
        Ok(epe_stats(&self.data, &reference.data, |i| {
            let (x, y) = (i % w, i / w);
            x >= margin && y >= margin && x + margin < w && y + margin < h
        }))
    }
}

#[inline]
fn scale_unit(v: f32, inv: f32) -> f32 {
    if v.is_finite() {
        (v * inv).clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

fn epe_stats(a: &[f32], b: &[f32], keep: impl Fn(usize) -> bool) -> EpeStats {
    let mut sum = 0.0f64;
    let mut sum2 = 0.0f64;
    let mut max = 0.0f64;
    let mut count = 0usize;
    for (i, (p, q)) in a.chunks_exact(2).zip(b.chunks_exact(2)).enumerate() {
        if !keep(i) {
            continue;
        }
        let du = f64::from(p[0]) - f64::from(q[0]);
        let dv = f64::from(p[1]) - f64::from(q[1]);
        let e = du.hypot(dv);
        if !e.is_finite() {
            continue;
        }
        sum += e;
        sum2 += e * e;
        max = max.max(e);
        count += 1;
    }
    if count == 0 {
        return EpeStats::default();
    }
    EpeStats {
        mean: sum / count as f64,
        rms: (sum2 / count as f64).sqrt(),
        max,
        count,
    }
}
