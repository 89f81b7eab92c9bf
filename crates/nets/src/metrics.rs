//! Depth error and accuracy metrics of the paper's eq. 7-9.
//!
//! Depth is in metres. A pixel counts when its ground truth is finite and within
//! `[EVAL_MIN_M, EVAL_MAX_M)`: sky and anything at or beyond 255 m (the paper's normalisation cap) are
//! left out, as are the rare pixels nearer than 0.1 m. Estimates are clamped to the same range before
//! the ratios of `Rel` and the `delta` thresholds are taken. Sums run over every valid pixel of every
//! image ("N is the number of data"), in f64.
//!
//! [`MetricsAcc::near`] computes the same metrics over the near pixels only (ground truth under a
//! cap: 10 m and 20 m in the depth-versus-crashes study), where an obstacle the drone must avoid
//! is.

use serde::{Deserialize, Serialize};

pub const EVAL_MIN_M: f32 = 0.1;
pub const EVAL_MAX_M: f32 = 255.0;

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DepthMetrics {
    pub rmse: f64,
    pub rel: f64,
    pub delta1: f64,
    pub delta2: f64,
    pub delta3: f64,
    /// Valid pixels counted.
    pub pixels: u64,
}

/// Sums of the metrics over pixels (serializable, so that per-sample sums can be kept and merged
/// in any resample).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsAcc {
    sq: f64,
    rel: f64,
    d: [u64; 3],
    n: u64,
    /// Only pixels whose ground truth is nearer than this (m) count; `None`: every valid pixel.
    near: Option<f32>,
}

impl MetricsAcc {
    /// Whether a ground-truth depth counts.
    pub fn valid(gt: f32) -> bool {
        gt.is_finite() && (EVAL_MIN_M..EVAL_MAX_M).contains(&gt)
    }

    /// An accumulator over the pixels whose ground truth is nearer than `max_truth_m` (and valid).
    pub fn near(max_truth_m: f32) -> MetricsAcc {
        MetricsAcc {
            near: Some(max_truth_m),
            ..Default::default()
        }
    }

    pub fn add(&mut self, estimate: &[f32], truth: &[f32]) {
        assert_eq!(estimate.len(), truth.len(), "estimate and truth sizes");
        let cap = self.near.unwrap_or(f32::INFINITY);
        for (&e, &g) in estimate.iter().zip(truth) {
            if !(Self::valid(g) && g < cap) {
                continue;
            }
            let e = if e.is_finite() { e } else { EVAL_MAX_M };
            let e = e.clamp(EVAL_MIN_M, EVAL_MAX_M) as f64;
            let g = g as f64;
            self.sq += (g - e) * (g - e);
            self.rel += (g - e).abs() / g;
            let ratio = (e / g).max(g / e);
            for (k, t) in [1.25f64, 1.25 * 1.25, 1.25 * 1.25 * 1.25]
                .iter()
                .enumerate()
            {
                if ratio < *t {
                    self.d[k] += 1;
                }
            }
            self.n += 1;
        }
    }

    /// Add another accumulator's sums (over the same pixel selection).
    pub fn merge(&mut self, other: &MetricsAcc) {
        assert_eq!(self.near, other.near, "merging sums over different pixels");
        self.sq += other.sq;
        self.rel += other.rel;
        for k in 0..3 {
            self.d[k] += other.d[k];
        }
        self.n += other.n;
    }

    pub fn finish(&self) -> DepthMetrics {
        let n = self.n.max(1) as f64;
        DepthMetrics {
            rmse: (self.sq / n).sqrt(),
            rel: self.rel / n,
            delta1: self.d[0] as f64 / n,
            delta2: self.d[1] as f64 / n,
            delta3: self.d[2] as f64 / n,
            pixels: self.n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The near metrics count only the near pixels, with the same arithmetic: a crafted image
    /// whose near half is off by 2 m and whose far half is exact.
    #[test]
    fn near_metrics_count_only_the_pixels_nearer_than_the_cap() {
        let truth = [5.0, 8.0, 30.0, 100.0, f32::INFINITY];
        let estimate = [7.0, 10.0, 30.0, 100.0, 1.0];
        let mut all = MetricsAcc::default();
        let mut near = MetricsAcc::near(10.0);
        all.add(&estimate, &truth);
        near.add(&estimate, &truth);
        let (a, n) = (all.finish(), near.finish());
        assert_eq!((a.pixels, n.pixels), (4, 2));
        assert!((n.rmse - 2.0).abs() < 1e-12, "{n:?}");
        assert!((a.rmse - (8.0f64 / 4.0).sqrt()).abs() < 1e-12, "{a:?}");
        assert!((n.rel - (2.0 / 5.0 + 2.0 / 8.0) / 2.0).abs() < 1e-12);
        // 7/5 = 1.4 fails delta1 (1.25), 10/8 = 1.25 fails it too (strict); both pass delta2.
        assert_eq!((n.delta1, n.delta2), (0.0, 1.0));
        assert_eq!(a.delta1, 0.5);
        // A cap below every pixel counts none.
        let mut none = MetricsAcc::near(1.0);
        none.add(&estimate, &truth);
        assert_eq!(none.finish().pixels, 0);
    }
}
