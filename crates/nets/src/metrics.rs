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
//!
//! [`ByDistanceAcc`] profiles the error by distance: RMSE and AbsRel (`Rel`) over the valid pixels
//! whose ground truth falls in each bin of [`DISTANCE_BINS_M`] (0-3, 3-6, 6-10, 10-20, 20-50 and
//! 50-255 m, lower ends included), with the same arithmetic; a bin without pixels has no values
//! (`None`), not 0.

use serde::{Deserialize, Serialize};

pub const EVAL_MIN_M: f32 = 0.1;
pub const EVAL_MAX_M: f32 = 255.0;

/// The bounds of the error-by-distance bins (m): bin `k` holds the valid pixels of truth in
/// `[DISTANCE_BINS_M[k], DISTANCE_BINS_M[k + 1])` (so the first starts at [`EVAL_MIN_M`] in effect).
pub const DISTANCE_BINS_M: [f32; 7] = [0.0, 3.0, 6.0, 10.0, 20.0, 50.0, 255.0];

const BINS: usize = DISTANCE_BINS_M.len() - 1;

/// An estimate as the metrics read it: non-finite reads [`EVAL_MAX_M`], then clamped to the valid
/// range.
fn clamped_estimate(e: f32) -> f64 {
    let e = if e.is_finite() { e } else { EVAL_MAX_M };
    e.clamp(EVAL_MIN_M, EVAL_MAX_M) as f64
}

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
            let e = clamped_estimate(e);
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

/// Sums of the error-by-distance profile: squared and relative error and pixel counts per bin of
/// [`DISTANCE_BINS_M`] (serializable, so that per-sample sums can be kept and merged).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ByDistanceAcc {
    sq: [f64; BINS],
    rel: [f64; BINS],
    n: [u64; BINS],
}

/// One bin of the error-by-distance profile: its truth range (m), its valid pixels and, when it has
/// any, the RMSE (m) and AbsRel over them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DistanceBin {
    pub lo_m: f32,
    pub hi_m: f32,
    pub pixels: u64,
    pub rmse: Option<f64>,
    pub abs_rel: Option<f64>,
}

impl ByDistanceAcc {
    /// The bin of a valid ground truth.
    fn bin(gt: f32) -> Option<usize> {
        DISTANCE_BINS_M
            .windows(2)
            .position(|w| (w[0]..w[1]).contains(&gt))
    }

    pub fn add(&mut self, estimate: &[f32], truth: &[f32]) {
        assert_eq!(estimate.len(), truth.len(), "estimate and truth sizes");
        for (&e, &g) in estimate.iter().zip(truth) {
            if !MetricsAcc::valid(g) {
                continue;
            }
            let Some(k) = Self::bin(g) else { continue };
            let e = clamped_estimate(e);
            let g = g as f64;
            self.sq[k] += (g - e) * (g - e);
            self.rel[k] += (g - e).abs() / g;
            self.n[k] += 1;
        }
    }

    pub fn merge(&mut self, other: &ByDistanceAcc) {
        for k in 0..BINS {
            self.sq[k] += other.sq[k];
            self.rel[k] += other.rel[k];
            self.n[k] += other.n[k];
        }
    }

    /// The bins in order, nearest first.
    pub fn finish(&self) -> Vec<DistanceBin> {
        (0..BINS)
            .map(|k| {
                let n = self.n[k];
                let mean = |s: f64| (n > 0).then(|| s / n as f64);
                DistanceBin {
                    lo_m: DISTANCE_BINS_M[k],
                    hi_m: DISTANCE_BINS_M[k + 1],
                    pixels: n,
                    rmse: mean(self.sq[k]).map(f64::sqrt),
                    abs_rel: mean(self.rel[k]),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each bin counts the pixels of its truth range with its own errors; a bin without pixels
    /// has no values; the bins together are the whole image's metrics.
    #[test]
    fn the_distance_profile_bins_pixels_by_their_truth() {
        // Bin 0-3: 1 m and 2 m off by 0.5 m; 3-6 (none); 6-10: 8 m off by 2; 10-20: 10 m (the
        // lower end) off by 3 and 19.9 m exact; 20-50: 40 m off by 4; 50-255: 100 m off by 10 and
        // 254 m exact. Left out: sky, 255 m (not valid) and 0.05 m (below EVAL_MIN_M).
        let truth = [
            1.0,
            2.0,
            8.0,
            10.0,
            19.9,
            40.0,
            100.0,
            254.0,
            f32::INFINITY,
            255.0,
            0.05,
        ];
        let estimate = [1.5, 2.5, 10.0, 7.0, 19.9, 44.0, 90.0, 254.0, 3.0, 3.0, 3.0];
        let mut acc = ByDistanceAcc::default();
        acc.add(&estimate, &truth);
        let bins = acc.finish();
        let bounds: Vec<(f32, f32)> = bins.iter().map(|b| (b.lo_m, b.hi_m)).collect();
        assert_eq!(
            bounds,
            [
                (0.0, 3.0),
                (3.0, 6.0),
                (6.0, 10.0),
                (10.0, 20.0),
                (20.0, 50.0),
                (50.0, 255.0)
            ]
        );
        let pixels: Vec<u64> = bins.iter().map(|b| b.pixels).collect();
        assert_eq!(pixels, [2, 0, 1, 2, 1, 2]);
        let close = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() < 1e-9);
        assert!(close(bins[0].rmse, 0.5) && close(bins[0].abs_rel, (0.5 + 0.25) / 2.0));
        assert_eq!(
            (bins[1].rmse, bins[1].abs_rel),
            (None, None),
            "an empty bin is empty"
        );
        assert!(close(bins[2].rmse, 2.0) && close(bins[2].abs_rel, 0.25));
        assert!(close(bins[3].rmse, (9.0f64 / 2.0).sqrt()) && close(bins[3].abs_rel, 0.15));
        assert!(close(bins[4].rmse, 4.0) && close(bins[4].abs_rel, 0.1));
        assert!(close(bins[5].rmse, (100.0f64 / 2.0).sqrt()) && close(bins[5].abs_rel, 0.05));
        // Empty bins serialise as null, never 0 or NaN.
        let json = serde_json::to_value(&bins[1]).unwrap();
        assert!(
            json["rmse"].is_null() && json["abs_rel"].is_null(),
            "{json}"
        );
        // Together, the bins are the image's pixels and squared error.
        let mut all = MetricsAcc::default();
        all.add(&estimate, &truth);
        let all = all.finish();
        assert_eq!(pixels.iter().sum::<u64>(), all.pixels);
        let sq: f64 = bins
            .iter()
            .map(|b| b.rmse.map_or(0.0, |r| r * r * b.pixels as f64))
            .sum();
        assert!((sq / all.pixels as f64 - all.rmse * all.rmse).abs() < 1e-9);
        // Merging is adding the images' sums.
        let mut twice = acc.clone();
        twice.merge(&acc);
        let t = twice.finish();
        assert_eq!(t[0].pixels, 4);
        assert_eq!((t[0].rmse, t[1].rmse), (bins[0].rmse, None));
    }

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
