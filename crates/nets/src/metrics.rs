//! Depth error and accuracy metrics of the paper's eq. 7-9.
//!
//! Depth is in metres. A pixel counts when its ground truth is finite and within
//! `[EVAL_MIN_M, EVAL_MAX_M)`: sky and anything at or beyond 255 m (the paper's normalisation cap) are
//! left out, as are the rare pixels nearer than 0.1 m. Estimates are clamped to the same range before
//! the ratios of `Rel` and the `delta` thresholds are taken. Sums run over every valid pixel of every
//! image ("N is the number of data"), in f64.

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

#[derive(Clone, Debug, Default)]
pub struct MetricsAcc {
    sq: f64,
    rel: f64,
    d: [u64; 3],
    n: u64,
}

impl MetricsAcc {
    /// Whether a ground-truth depth counts.
    pub fn valid(gt: f32) -> bool {
        gt.is_finite() && (EVAL_MIN_M..EVAL_MAX_M).contains(&gt)
    }

    pub fn add(&mut self, estimate: &[f32], truth: &[f32]) {
        assert_eq!(estimate.len(), truth.len(), "estimate and truth sizes");
        for (&e, &g) in estimate.iter().zip(truth) {
            if !Self::valid(g) {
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

    pub fn merge(&mut self, other: &MetricsAcc) {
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
