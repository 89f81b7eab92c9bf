//! The Eigen-split evaluation protocol as the literature runs it (Eigen et al. 2014; Garg et al.
//! 2016's crop; the 80 m cap):
//! - the prediction is resized to the ground truth's size (bilinear, pixel centres aligned:
//!   [`resize_bilinear`]);
//! - a pixel counts when its ground truth is in `(MIN_DEPTH, cap)` and it lies inside Garg's crop
//!   (rows `0.40810811 h .. 0.99189189 h`, columns `0.03594771 w .. 0.96405229 w`, truncated);
//! - with median scaling, the prediction is multiplied by `median(truth) / median(prediction)` over
//!   the counted pixels (for estimators without metric scale);
//! - the prediction is clamped to `[MIN_DEPTH, cap]` (a non-finite one counts as `cap`);
//! - each image's metrics are taken over its counted pixels, and the table reports their mean over
//!   images.

/// Ground truth at or below this is no ground truth; predictions are clamped up to it.
pub const MIN_DEPTH: f32 = 1e-3;

use crate::DepthMap;

/// The protocol's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Protocol {
    /// Depth cap, metres (the literature's 80).
    pub cap: f32,
    pub garg_crop: bool,
    pub median_scaling: bool,
}

impl Default for Protocol {
    fn default() -> Protocol {
        Protocol {
            cap: 80.0,
            garg_crop: true,
            median_scaling: false,
        }
    }
}

/// Error and accuracy of one image, or their mean over images.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    pub rmse: f64,
    pub abs_rel: f64,
    pub sq_rel: f64,
    pub rmse_log: f64,
    pub delta1: f64,
    pub delta2: f64,
    pub delta3: f64,
}

/// One image's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageResult {
    pub metrics: Metrics,
    /// Pixels counted.
    pub pixels: usize,
    /// The median-scaling ratio, when used.
    pub ratio: Option<f64>,
}

/// Garg's crop of a `w x h` image: rows `y0..y1`, columns `x0..x1`.
pub fn garg_crop(w: usize, h: usize) -> (usize, usize, usize, usize) {
    let f = |a: f64, n: usize| (a * n as f64) as usize;
    (
        f(0.40810811, h),
        f(0.99189189, h),
        f(0.03594771, w),
        f(0.96405229, w),
    )
}

/// Bilinear resize of a `sw x sh` map to `dw x dh`, sampling at pixel centres
/// (`x_src = (x + 0.5) sw / dw - 0.5`, clamped to the edge), as OpenCV's `INTER_LINEAR` does.
pub fn resize_bilinear(src: &[f32], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<f32> {
    assert_eq!(src.len(), sw * sh, "source size");
    let axis = |d: usize, s: usize| -> Vec<(usize, usize, f32)> {
        (0..d)
            .map(|i| {
                let x = ((i as f64 + 0.5) * s as f64 / d as f64 - 0.5).clamp(0.0, (s - 1) as f64);
                let x0 = x.floor() as usize;
                let x1 = (x0 + 1).min(s - 1);
                (x0, x1, (x - x0 as f64) as f32)
            })
            .collect()
    };
    let xs = axis(dw, sw);
    let ys = axis(dh, sh);
    let mut out = Vec::with_capacity(dw * dh);
    for &(y0, y1, fy) in &ys {
        for &(x0, x1, fx) in &xs {
            let a = src[y0 * sw + x0] * (1.0 - fx) + src[y0 * sw + x1] * fx;
            let b = src[y1 * sw + x0] * (1.0 - fx) + src[y1 * sw + x1] * fx;
            out.push(a * (1.0 - fy) + b * fy);
        }
    }
    out
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One image: `prediction` (metres, the ground truth's size) against `truth`. An error when no pixel
/// counts.
pub fn evaluate(
    prediction: &DepthMap,
    truth: &DepthMap,
    p: &Protocol,
) -> Result<ImageResult, String> {
    if (prediction.width, prediction.height) != (truth.width, truth.height) {
        return Err(format!(
            "prediction {}x{} and ground truth {}x{} differ in size",
            prediction.width, prediction.height, truth.width, truth.height
        ));
    }
    let (w, h) = (truth.width, truth.height);
    let (y0, y1, x0, x1) = if p.garg_crop {
        garg_crop(w, h)
    } else {
        (0, h, 0, w)
    };
    let mut gt = Vec::new();
    let mut est = Vec::new();
    for y in y0..y1 {
        for x in x0..x1 {
            let g = truth.at(x, y);
            if g > MIN_DEPTH && g < p.cap {
                gt.push(g as f64);
                est.push(prediction.at(x, y) as f64);
            }
        }
    }
    if gt.is_empty() {
        return Err(format!(
            "no ground-truth pixel in ({MIN_DEPTH}, {}) m{}",
            p.cap,
            if p.garg_crop {
                " inside Garg's crop"
            } else {
                ""
            }
        ));
    }
    let cap = p.cap as f64;
    let lo = MIN_DEPTH as f64;
    for e in &mut est {
        if !e.is_finite() {
            *e = cap;
        }
    }
    let ratio = if p.median_scaling {
        let mg = median(&mut gt.clone());
        let me = median(&mut est.clone());
        let r = if me > 0.0 { mg / me } else { 1.0 };
        for e in &mut est {
            *e *= r;
        }
        Some(r)
    } else {
        None
    };
    let n = gt.len() as f64;
    let mut m = Metrics::default();
    let (mut sq, mut sq_log) = (0.0, 0.0);
    for (&g, e) in gt.iter().zip(&mut est) {
        let e = e.clamp(lo, cap);
        sq += (g - e) * (g - e);
        sq_log += (g.ln() - e.ln()).powi(2);
        m.abs_rel += (g - e).abs() / g;
        m.sq_rel += (g - e) * (g - e) / g;
        let t = (g / e).max(e / g);
        m.delta1 += f64::from(u8::from(t < 1.25));
        m.delta2 += f64::from(u8::from(t < 1.25f64.powi(2)));
        m.delta3 += f64::from(u8::from(t < 1.25f64.powi(3)));
    }
    m.rmse = (sq / n).sqrt();
    m.rmse_log = (sq_log / n).sqrt();
    m.abs_rel /= n;
    m.sq_rel /= n;
    m.delta1 /= n;
    m.delta2 /= n;
    m.delta3 /= n;
    Ok(ImageResult {
        metrics: m,
        pixels: gt.len(),
        ratio,
    })
}

/// The mean over images, and the median-scaling ratios' median and spread (std of ratio / median).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    pub images: usize,
    pub mean: Metrics,
    pub ratio: Option<(f64, f64)>,
}

pub fn summarize(results: &[ImageResult]) -> Summary {
    let n = results.len().max(1) as f64;
    let mut m = Metrics::default();
    for r in results {
        let x = &r.metrics;
        m.rmse += x.rmse / n;
        m.abs_rel += x.abs_rel / n;
        m.sq_rel += x.sq_rel / n;
        m.rmse_log += x.rmse_log / n;
        m.delta1 += x.delta1 / n;
        m.delta2 += x.delta2 / n;
        m.delta3 += x.delta3 / n;
    }
    let mut ratios: Vec<f64> = results.iter().filter_map(|r| r.ratio).collect();
    let ratio = (!ratios.is_empty()).then(|| {
        let med = median(&mut ratios);
        let k = ratios.len() as f64;
        let mean = ratios.iter().map(|r| r / med).sum::<f64>() / k;
        let var = ratios.iter().map(|r| (r / med - mean).powi(2)).sum::<f64>() / k;
        (med, var.sqrt())
    });
    Summary {
        images: results.len(),
        mean: m,
        ratio,
    }
}
