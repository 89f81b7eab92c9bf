//! A ladder of known-bad depth: ground truth degraded in controlled steps, so that the harness's
//! resolving power (how much worse depth must be before the collision rate shows it) can be measured.
//!
//! - `depth255-rel`: the ideal 255 m camera passed through the same per-frame relative 0-255
//!   normalisation as the learned methods' output ([`crate::learned::relative_0_255`]): the fair oracle
//!   for a learned method.
//! - `depth255-rel:KEY=VALUE,...`: the same with degradations, applied in this order to the true depth
//!   in metres (clipped to 255 m; sky reads 255):
//!   1. `lowres=N` (integer >= 1): each `N x N` block of pixels reads its mean (down-sampling, then
//!      nearest-neighbour up-sampling).
//!   2. `blur=R` (integer pixels >= 0): a box blur of radius `R` (window `2R+1`), edges clamped.
//!   3. `noise=S` (>= 0): multiplicative log-normal noise, depth times `exp(S z)` with `z` standard
//!      normal. Estimator errors are spatially correlated, and independent pixel noise would average
//!      out in the planner's 11,000-pixel sections, so one `z` covers a `cell x cell` block.
//!   4. `holes=F` (0 to 1): each `cell x cell` block is a hole with probability `F`, and in a hole every
//!      pixel that is not sky reads far (255 m): near obstacles put far away, the failure the paper
//!      names.
//!   5. the per-frame relative 0-255 normalisation;
//!   6. `scale=K` (> 0): the relative map times `K`, capped at 255 (`K > 1` saturates the far part of
//!      the frame; a global scale before the normalisation would have no effect).
//!
//!   `cell=C` (integer pixels >= 1, default 16: a 16 x 16 grid on the 256 x 256 camera) sets the block
//!   of `noise` and `holes`; `cell=1` makes them independent per pixel. Noise and holes are drawn
//!   afresh every control tick from a stream seeded by the flight ([`crate::DepthMethod::begin_flight`]),
//!   so they are deterministic and every method sees the same flights.
//! - `depth255:KEY=VALUE,...`: the metric ladder, the same degradations of the ideal camera (steps
//!   1-4 as above, then `scale=K` multiplies the metres, clipped to 255 m) without the normalisation:
//!   what a planner that reads metres gets from an estimator with errors of known size. Noise of
//!   sigma `S` multiplies each block's depth by `exp(S z)`, so a typical error is a factor `exp(S)`
//!   either way (`noise=0.25`: +-28 %).
//! - `constant`: every pixel equal, so the planner sees no obstacle (with max-sum it picks the centre
//!   section: straight at the goal).
//! - `straight`: ignores the image and flies at the goal ([`crate::DepthMethod::flies_straight`]).
//!
//! A method's name is its canonical spec: keys in the order above, defaults left out, numbers in
//! their shortest form (`depth255-rel:noise=0.5,holes=0.3`).

use crate::{DepthMethod, MethodError, learned::relative_0_255};
use simrun_camera::Frame;

/// The base name of the ladder's oracle.
pub const REL: &str = "depth255-rel";

/// The base name of the metric ladder (the ideal camera's own name).
pub const METRIC: &str = "depth255";

/// Degradations of `depth255-rel` (all off by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Degrade {
    pub lowres: usize,
    pub blur: usize,
    pub noise: f32,
    pub holes: f32,
    pub scale: f32,
    pub cell: usize,
}

impl Default for Degrade {
    fn default() -> Self {
        Degrade {
            lowres: 1,
            blur: 0,
            noise: 0.0,
            holes: 0.0,
            scale: 1.0,
            cell: 16,
        }
    }
}

const KEYS: &str = "noise, blur, scale, lowres, holes, cell";

impl Degrade {
    /// Parse the part after `depth255-rel:` (`noise=0.5,blur=2`). Errors name the key or value.
    pub fn parse(spec: &str) -> Result<Degrade, String> {
        let mut d = Degrade::default();
        let mut seen: Vec<&str> = Vec::new();
        for part in spec.split(',') {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}` is not KEY=VALUE (keys: {KEYS})"))?;
            let (key, value) = (key.trim(), value.trim());
            if seen.contains(&key) {
                return Err(format!("key `{key}` given twice"));
            }
            seen.push(key);
            let num = || -> Result<f64, String> {
                value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("`{key}={value}`: not a finite number"))
            };
            let int = |lo: usize, hi: usize| -> Result<usize, String> {
                match value.parse::<usize>() {
                    Ok(v) if (lo..=hi).contains(&v) => Ok(v),
                    _ => Err(format!(
                        "`{key}={value}`: must be a whole number from {lo} to {hi}"
                    )),
                }
            };
            match key {
                "noise" => {
                    let v = num()?;
                    if !(0.0..=10.0).contains(&v) {
                        return Err(format!("`noise={value}`: must be from 0 to 10"));
                    }
                    d.noise = v as f32;
                }
                "holes" => {
                    let v = num()?;
                    if !(0.0..=1.0).contains(&v) {
                        return Err(format!("`holes={value}`: must be a fraction from 0 to 1"));
                    }
                    d.holes = v as f32;
                }
                "scale" => {
                    let v = num()?;
                    if !(v > 0.0 && v <= 1e6) {
                        return Err(format!("`scale={value}`: must be positive"));
                    }
                    d.scale = v as f32;
                }
                "blur" => d.blur = int(0, 256)?,
                "lowres" => d.lowres = int(1, 256)?,
                "cell" => d.cell = int(1, 256)?,
                _ => return Err(format!("unknown key `{key}` (keys: {KEYS})")),
            }
        }
        Ok(d)
    }

    /// The canonical method name.
    pub fn name(&self) -> String {
        self.name_of(REL)
    }

    /// The canonical method name of the metric ladder (`depth255:...`).
    pub fn metric_name(&self) -> String {
        self.name_of(METRIC)
    }

    fn name_of(&self, base: &str) -> String {
        let def = Degrade::default();
        let mut parts = Vec::new();
        if self.noise != def.noise {
            parts.push(format!("noise={}", self.noise));
        }
        if self.blur != def.blur {
            parts.push(format!("blur={}", self.blur));
        }
        if self.scale != def.scale {
            parts.push(format!("scale={}", self.scale));
        }
        if self.lowres != def.lowres {
            parts.push(format!("lowres={}", self.lowres));
        }
        if self.holes != def.holes {
            parts.push(format!("holes={}", self.holes));
        }
        if self.cell != def.cell && (self.noise > 0.0 || self.holes > 0.0) {
            parts.push(format!("cell={}", self.cell));
        }
        if parts.is_empty() {
            base.to_string()
        } else {
            format!("{base}:{}", parts.join(","))
        }
    }
}

/// Parse a ladder method name: `Some(Ok(..))` for `depth255-rel[:spec]`, `None` for other names.
pub fn parse(name: &str) -> Option<Result<Degrade, MethodError>> {
    let rest = name.strip_prefix(REL)?;
    if rest.is_empty() {
        return Some(Ok(Degrade::default()));
    }
    let spec = rest.strip_prefix(':')?;
    Some(Degrade::parse(spec).map_err(|message| MethodError::Failed {
        method: name.into(),
        message: format!(
            "{message}; the grammar is depth255-rel:noise=S,blur=R,scale=K,lowres=N,holes=F[,cell=C]"
        ),
    }))
}

/// Parse a metric ladder name: `Some(..)` for `depth255:spec`, `None` for other names (`depth255`
/// alone is the camera).
pub fn parse_metric(name: &str) -> Option<Result<Degrade, MethodError>> {
    let spec = name.strip_prefix(METRIC)?.strip_prefix(':')?;
    Some(Degrade::parse(spec).map_err(|message| MethodError::Failed {
        method: name.into(),
        message: format!(
            "{message}; the grammar is depth255:noise=S,blur=R,scale=K,lowres=N,holes=F[,cell=C]"
        ),
    }))
}

/// The `depth255-rel[:spec]` entry's per-flight constructor (its metric form is another entry).
pub fn relative(name: &str, units: crate::DepthUnits) -> Result<Box<dyn DepthMethod>, MethodError> {
    let d = parse(name).ok_or_else(|| MethodError::Unknown(name.into()))??;
    if units == crate::DepthUnits::Metric {
        return Err(crate::relative_only(
            name,
            "`depth255-rel` is the ideal camera through the relative 0-255 normalisation; its metric form is `depth255:KEY=VALUE,...`",
        ));
    }
    Ok(Box::new(RelCamera::new(d)))
}

/// The `depth255:spec` entry's per-flight constructor: the same degradations, left in metres.
pub fn metric(name: &str, _units: crate::DepthUnits) -> Result<Box<dyn DepthMethod>, MethodError> {
    let d = parse_metric(name).ok_or_else(|| MethodError::Unknown(name.into()))??;
    Ok(Box::new(RelCamera::metric(d)))
}

/// SplitMix64 stream of uniform and normal numbers.
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in (0, 1].
    fn unit(&mut self) -> f64 {
        ((self.next() >> 11) + 1) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box-Muller, one value per call).
    fn normal(&mut self) -> f64 {
        let (a, b) = (self.unit(), self.unit());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// `depth255-rel` with its degradations, or the metric ladder `depth255:...` (no normalisation).
pub struct RelCamera {
    name: String,
    d: Degrade,
    metric: bool,
    stream: Stream,
    scratch: Vec<f32>,
}

impl RelCamera {
    pub fn new(d: Degrade) -> Self {
        RelCamera {
            name: d.name(),
            d,
            metric: false,
            stream: Stream(0),
            scratch: Vec::new(),
        }
    }

    /// The metric ladder's camera: the degradations in metres, no normalisation.
    pub fn metric(d: Degrade) -> Self {
        RelCamera {
            name: d.metric_name(),
            d,
            metric: true,
            stream: Stream(0),
            scratch: Vec::new(),
        }
    }
}

impl DepthMethod for RelCamera {
    fn name(&self) -> &str {
        &self.name
    }
    fn needs_rgb(&self) -> bool {
        false
    }
    fn range(&self) -> Option<f32> {
        Some(255.0)
    }
    fn begin_flight(&mut self, seed: u64) {
        self.stream = Stream(seed);
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        let (w, h) = (frame.width, frame.height);
        let d = self.d;
        out.clear();
        out.extend(
            frame
                .depth
                .iter()
                .map(|&z| if z.is_nan() { 0.0 } else { z.clamp(0.0, 255.0) }),
        );
        if d.lowres > 1 {
            block_mean(out, w, h, d.lowres);
        }
        if d.blur > 0 {
            box_blur(out, w, h, d.blur, &mut self.scratch);
        }
        if d.noise > 0.0 || d.holes > 0.0 {
            let c = d.cell;
            let (cw, ch) = (w.div_ceil(c), h.div_ceil(c));
            // One draw per block, in a fixed order: first the noise field, then the holes.
            let gain: Vec<f32> = (0..cw * ch)
                .map(|_| {
                    if d.noise > 0.0 {
                        (d.noise as f64 * self.stream.normal()).exp() as f32
                    } else {
                        1.0
                    }
                })
                .collect();
            let hole: Vec<bool> = (0..cw * ch)
                .map(|_| d.holes > 0.0 && self.stream.unit() <= d.holes as f64)
                .collect();
            for y in 0..h {
                for x in 0..w {
                    let b = (y / c) * cw + x / c;
                    let i = y * w + x;
                    let sky = frame.depth[i] >= 255.0;
                    out[i] = if hole[b] && !sky {
                        255.0
                    } else {
                        out[i] * gain[b]
                    };
                }
            }
        }
        if !self.metric {
            relative_0_255(out);
        }
        if d.scale != 1.0 {
            for v in out.iter_mut() {
                *v = (*v * d.scale).min(255.0);
            }
        }
        if self.metric {
            for v in out.iter_mut() {
                *v = v.min(255.0);
            }
        }
        Ok(())
    }
}

/// Every `n x n` block (edge blocks partial) reads its mean.
fn block_mean(img: &mut [f32], w: usize, h: usize, n: usize) {
    for by in (0..h).step_by(n) {
        for bx in (0..w).step_by(n) {
            let (y1, x1) = ((by + n).min(h), (bx + n).min(w));
            let mut sum = 0.0f64;
            for y in by..y1 {
                sum += img[y * w + bx..y * w + x1]
                    .iter()
                    .map(|&v| v as f64)
                    .sum::<f64>();
            }
            let mean = (sum / ((y1 - by) * (x1 - bx)) as f64) as f32;
            for y in by..y1 {
                img[y * w + bx..y * w + x1].fill(mean);
            }
        }
    }
}

/// Separable box blur of radius `r`, edges clamped (running sums in f64).
fn box_blur(img: &mut [f32], w: usize, h: usize, r: usize, scratch: &mut Vec<f32>) {
    let pass = |src: &[f32],
                dst: &mut [f32],
                n: usize,
                lines: usize,
                at: &dyn Fn(usize, usize) -> usize| {
        let win = (2 * r + 1) as f64;
        for l in 0..lines {
            let get = |k: isize| src[at(l, k.clamp(0, n as isize - 1) as usize)] as f64;
            let mut sum: f64 = (-(r as isize)..=r as isize).map(get).sum();
            for k in 0..n {
                dst[at(l, k)] = (sum / win) as f32;
                sum += get(k as isize + r as isize + 1) - get(k as isize - r as isize);
            }
        }
    };
    scratch.clear();
    scratch.resize(img.len(), 0.0);
    pass(img, scratch, w, h, &|l, k| l * w + k);
    pass(scratch, img, h, w, &|l, k| k * w + l);
}

/// `constant` (every pixel 255) or `straight` (the same image, and the planner is bypassed).
pub struct Floor {
    straight: bool,
}

impl Floor {
    pub fn constant() -> Self {
        Floor { straight: false }
    }
    pub fn straight() -> Self {
        Floor { straight: true }
    }
}

impl DepthMethod for Floor {
    fn name(&self) -> &str {
        if self.straight {
            "straight"
        } else {
            "constant"
        }
    }
    fn needs_rgb(&self) -> bool {
        false
    }
    fn flies_straight(&self) -> bool {
        self.straight
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        out.clear();
        out.resize(frame.width * frame.height, 255.0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Frame {
        Frame {
            width: w,
            height: h,
            rgb: vec![],
            depth: (0..w * h).map(|i| f(i % w, i / w)).collect(),
            has_rgb: false,
        }
    }

    fn run(spec: &str, fr: &Frame, seed: u64) -> Vec<f32> {
        let d = parse(spec).expect("ladder name").expect("valid spec");
        let mut m = RelCamera::new(d);
        m.begin_flight(seed);
        let mut out = Vec::new();
        m.estimate(fr, &mut out).unwrap();
        out
    }

    #[test]
    fn rel_spans_0_to_255_and_sky_is_far() {
        let fr = frame(4, 1, |x, _| [2.0, 6.0, 10.0, f32::INFINITY][x]);
        let out = run("depth255-rel", &fr, 1);
        let want = [0.0, 4.0 / 253.0 * 255.0, 8.0 / 253.0 * 255.0, 255.0];
        for (a, b) in out.iter().zip(want) {
            assert!((a - b).abs() < 1e-3, "{out:?}");
        }
    }

    #[test]
    fn specs_are_canonical_and_bad_specs_name_the_problem() {
        let d = parse("depth255-rel:holes=0.30,noise=0.5").unwrap().unwrap();
        assert_eq!(d.name(), "depth255-rel:noise=0.5,holes=0.3");
        assert_eq!(parse("depth255-rel:noise=0").unwrap().unwrap().name(), REL);
        assert!(parse("depth255").is_none() && parse("depth255-relx").is_none());
        for (spec, needle) in [
            ("depth255-rel:nois=1", "unknown key `nois`"),
            ("depth255-rel:noise=-1", "noise=-1"),
            ("depth255-rel:noise=NaN", "not a finite number"),
            ("depth255-rel:holes=2", "fraction"),
            ("depth255-rel:blur=1.5", "whole number"),
            ("depth255-rel:lowres=0", "whole number"),
            ("depth255-rel:noise=1,noise=2", "twice"),
            ("depth255-rel:noise", "KEY=VALUE"),
            ("depth255-rel:scale=0", "positive"),
        ] {
            let e = parse(spec).unwrap().unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains(spec), "{spec}: {e}");
        }
    }

    #[test]
    fn lowres_and_blur_average_and_keep_the_mean() {
        let fr = frame(8, 8, |x, y| (x * 8 + y) as f32);
        let mut img = fr.depth.clone();
        block_mean(&mut img, 8, 8, 4);
        // The top-left 4x4 block: x 0..4, y 0..4 -> mean of x*8+y = 12 + 1.5.
        assert_eq!(img[0], 13.5);
        assert_eq!(img[3 * 8 + 3], 13.5);
        let mut img = vec![0.0; 64];
        img[3 * 8 + 3] = 9.0;
        let mut scratch = Vec::new();
        box_blur(&mut img, 8, 8, 1, &mut scratch);
        assert!((img[2 * 8 + 2] - 1.0).abs() < 1e-6 && (img[3 * 8 + 3] - 1.0).abs() < 1e-6);
        assert_eq!(img[5 * 8 + 5], 0.0);
        assert!((img.iter().sum::<f32>() - 9.0).abs() < 1e-4);
    }

    #[test]
    fn noise_is_log_normal_per_block_and_seeded_by_the_flight() {
        // A flat 20 m wall with a far corner so the normalisation keeps a fixed span.
        let fr = frame(256, 256, |x, y| if x == 0 && y == 0 { 255.0 } else { 20.0 });
        let d = Degrade::parse("noise=0.5").unwrap();
        let mut m = RelCamera::new(d);
        m.begin_flight(7);
        let mut out = Vec::new();
        m.estimate(&fr, &mut out).unwrap();
        // Same block, same value; the log-gains of the 256 blocks have sd near 0.5.
        assert_eq!(out[1], out[15 * 256 + 15]);
        let again = run("depth255-rel:noise=0.5", &fr, 7);
        assert_eq!(out, again, "same flight seed, same noise");
        assert_ne!(out, run("depth255-rel:noise=0.5", &fr, 8));
        let mut s = Stream(3);
        let z: Vec<f64> = (0..20000).map(|_| s.normal()).collect();
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / z.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn holes_put_obstacles_far_and_leave_sky_alone() {
        let fr = frame(64, 64, |x, _| if x < 32 { 3.0 } else { f32::INFINITY });
        let all = run("depth255-rel:holes=1,cell=1", &fr, 1);
        // Every obstacle pixel reads far: a constant frame, which the normalisation reads as 255.
        assert!(all.iter().all(|&v| v == 255.0));
        let half = run("depth255-rel:holes=0.5,cell=1", &fr, 1);
        let far = half[..]
            .iter()
            .enumerate()
            .filter(|(i, v)| i % 64 < 32 && **v == 255.0)
            .count();
        let n = 32 * 64;
        assert!((far as f64 / n as f64 - 0.5).abs() < 0.05, "{far} of {n}");
    }

    #[test]
    fn scale_saturates_the_relative_map() {
        let fr = frame(3, 1, |x, _| [0.0, 100.0, 200.0][x]);
        let out = run("depth255-rel:scale=2", &fr, 1);
        assert_eq!(out, vec![0.0, 255.0, 255.0]);
    }

    #[test]
    fn the_metric_ladder_degrades_metres_without_normalising() {
        let fr = frame(64, 64, |x, _| if x < 32 { 4.0 } else { f32::INFINITY });
        let run_metric = |spec: &str, seed: u64| {
            let mut m = RelCamera::metric(parse_metric(spec).unwrap().unwrap());
            m.begin_flight(seed);
            let mut out = Vec::new();
            m.estimate(&fr, &mut out).unwrap();
            (m.name().to_string(), out)
        };
        // No degradation: the ideal camera's metres (sky 255 m).
        let (name, out) = run_metric("depth255:noise=0", 1);
        assert_eq!(name, "depth255");
        assert!(out[0] == 4.0 && out[63] == 255.0);
        // Scale multiplies metres and clips at 255.
        let (name, out) = run_metric("depth255:scale=0.5", 1);
        assert_eq!(name, "depth255:scale=0.5");
        assert!(out[0] == 2.0 && out[63] == 127.5);
        // Noise: per-block factors exp(S z), the same draws as the relative ladder's.
        let (_, out) = run_metric("depth255:noise=0.25,cell=8", 3);
        let logs: Vec<f64> = (0..8)
            .map(|by| ((out[by * 8 * 64] / 4.0) as f64).ln())
            .collect();
        assert!(logs.iter().any(|l| l.abs() > 1e-3), "{logs:?}");
        assert!(logs.iter().all(|l| l.abs() < 0.25 * 5.0), "{logs:?}");
        // Holes put obstacles at 255 m.
        let (_, out) = run_metric("depth255:holes=1,cell=1", 1);
        assert!(out.iter().all(|&v| v == 255.0));
        assert!(
            parse_metric("depth255").is_none() && parse_metric("depth255-rel:noise=1").is_none()
        );
        let e = parse_metric("depth255:nois=1")
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(e.contains("nois") && e.contains("depth255:noise=S"), "{e}");
    }

    #[test]
    fn floors_are_constant() {
        let fr = frame(4, 4, |x, _| x as f32);
        let mut out = Vec::new();
        Floor::constant().estimate(&fr, &mut out).unwrap();
        assert!(out.iter().all(|&v| v == 255.0) && out.len() == 16);
        assert!(Floor::straight().flies_straight() && !Floor::constant().flies_straight());
    }
}
