//! A ladder of known-bad depth: ground truth degraded in controlled steps, so that the harness's
//! resolving power (how much worse depth must be before the collision rate shows it) can be measured.
//!
//! - `depth255-rel`: the ideal 255 m camera passed through the same per-frame relative 0-255
//!   normalisation as the learned methods' output ([`crate::learned::relative_0_255`]): the fair oracle
//!   for a learned method.
//! - `depth255-rel:KEY=VALUE,...`: the same with degradations, applied in this order to the true depth
//!   in metres (clipped to 255 m; sky reads 255):
//!   1. `lag=T` (integer ticks >= 0): the true frame of `T` control ticks ago (a per-flight ring
//!      buffer; until `T` frames have passed, the flight's first frame): an estimator that answers
//!      late. Every later step works on this frame, its sky included.
//!   2. `erase=D` (metres, 0 to 255): obstacles erased. Every pixel nearer than `D` m (the frame has
//!      no object ids, so the near ground is an obstacle too) reads `erase_fill`: `far` (the
//!      default) 255 m, or `behind` what lies behind it, approximated by the larger depth of the
//!      nearest kept pixel to its left and to its right on its row (the background beside an upright
//!      obstacle), failing that of the nearest above and below on its column, failing that 255 m.
//!      `erase_frac=F` (0 to 1, default 1) erases only a fraction of the obstacles: each 4-connected
//!      region of pixels nearer than `D` m is erased with probability `F`. The coin is held across
//!      ticks: a region that overlaps a region of the previous tick (pixel for pixel, the most
//!      overlapping one, ties to the earlier in raster order) inherits its coin, and only a region
//!      that overlaps none flips a new one. So an obstacle stays missed, or seen, tick after tick, as
//!      a real network misreads the same obstacle; the tracking is by image overlap alone, so an
//!      obstacle that jumps by more than its own width in one tick (a fast turn, a far thin pole)
//!      flips again, and regions that merge keep the coin of the larger share.
//!   3. `fatten=R` (integer pixels >= 0): a min filter over a `(2R+1) x (2R+1)` square: near objects
//!      grow by `R` pixels on every side (an estimator's edges bleeding outwards). Then `thin=R`:
//!      the max filter, near objects shrink by `R` pixels a side and ones narrower than `2R+1`
//!      vanish. Both are separable and O(pixels) whatever `R` (van Herk/Gil-Werman); the window is
//!      clipped at the image edges.
//!   4. `lowres=N` (integer >= 1): each `N x N` block of pixels reads its mean (down-sampling, then
//!      nearest-neighbour up-sampling).
//!   5. `blur=R` (integer pixels >= 0): a box blur of radius `R` (window `2R+1`), edges clamped.
//!   6. `pnoise=S` (>= 0): persistent multiplicative log-normal noise, depth times `exp(S z)` with
//!      one `z` per `cell x cell` block as for `noise`, but `z` lasts: held for the whole flight
//!      (the default), held for `hold=K` ticks (integer >= 1) and then drawn afresh, or evolving as
//!      an AR(1) process over ticks with `ar=RHO` (0 <= RHO < 1), `z_t = RHO z_(t-1) + sqrt(1 -
//!      RHO^2) e_t` from a standard normal `z_0`, so every tick's `z` is standard normal (marginal
//!      sigma `S`) and the lag-1 correlation is `RHO`. I.i.d. per-tick noise averages out over the
//!      ticks an approach takes; this does not. `hold` and `ar` exclude each other.
//!   7. `noise=S` (>= 0): multiplicative log-normal noise, depth times `exp(S z)` with `z` standard
//!      normal. Estimator errors are spatially correlated, and independent pixel noise would average
//!      out in the planner's 11,000-pixel sections, so one `z` covers a `cell x cell` block.
//!   8. `holes=F` (0 to 1): each `cell x cell` block is a hole with probability `F`, and in a hole every
//!      pixel that is not sky reads far (255 m): near obstacles put far away, the failure the paper
//!      names.
//!   9. the per-frame relative 0-255 normalisation;
//!   10. `scale=K` (> 0): the relative map times `K`, capped at 255 (`K > 1` saturates the far part
//!       of the frame; a global scale before the normalisation would have no effect).
//!
//!   `cell=C` (integer pixels >= 1, default 16: a 16 x 16 grid on the 256 x 256 camera) sets the block
//!   of `noise`, `holes` and `pnoise`; `cell=1` makes them independent per pixel. Noise and holes are
//!   drawn afresh every control tick from a stream seeded by the flight
//!   ([`crate::DepthMethod::begin_flight`]), so they are deterministic and every method sees the same
//!   flights. `pnoise` and the `erase_frac` coins draw from streams of their own, also seeded by the
//!   flight, so adding them leaves the `noise` and `holes` draws of a spec as they were. Every
//!   per-flight state (the lag buffer, the held field, the coins) starts afresh at `begin_flight`: a
//!   flight never depends on the flight before it. A modifier (`erase_frac`, `erase_fill`, `hold`,
//!   `ar`) without its key in the spec is an error.
//! - `depth255:KEY=VALUE,...`: the metric ladder, the same degradations of the ideal camera (steps
//!   1-8 as above, then `scale=K` multiplies the metres, clipped to 255 m) without the normalisation:
//!   what a planner that reads metres gets from an estimator with errors of known size. Noise of
//!   sigma `S` multiplies each block's depth by `exp(S z)`, so a typical error is a factor `exp(S)`
//!   either way (`noise=0.25`: +-28 %). Here `scale=K` is the global scale bias of a monocular
//!   estimator: `K < 1` reads everything too near (sky included: `scale=0.5` puts it at 127.5 m),
//!   `K > 1` too far (anything beyond `255/K` m reads 255 m).
//! - `constant`: every pixel equal, so the planner sees no obstacle (with max-sum it picks the centre
//!   section: straight at the goal).
//! - `straight`: ignores the image and flies at the goal ([`crate::DepthMethod::flies_straight`]).
//!
//! A method's name is its canonical spec: keys in the order `noise, blur, scale, lowres, holes, cell,
//! lag, erase, erase_frac, erase_fill, fatten, thin, pnoise, hold, ar` (the first six in the order
//! they had before the others existed, so that no existing name changes), defaults left out,
//! modifiers left out where their key is off, numbers in their shortest form
//! (`depth255-rel:noise=0.5,holes=0.3`, `depth255:cell=8,lag=2,pnoise=0.3,ar=0.9`).

use crate::{DepthMethod, MethodError, learned::relative_0_255};
use simrun_camera::Frame;
use std::collections::VecDeque;

/// The base name of the ladder's oracle.
pub const REL: &str = "depth255-rel";

/// The base name of the metric ladder (the ideal camera's own name).
pub const METRIC: &str = "depth255";

/// What `erase` puts where an obstacle was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fill {
    /// 255 m.
    Far,
    /// The depth beside it (the nearest kept pixels on its row, else its column).
    Behind,
}

/// Degradations of `depth255-rel` (all off by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Degrade {
    pub lowres: usize,
    pub blur: usize,
    pub noise: f32,
    pub holes: f32,
    pub scale: f32,
    pub cell: usize,
    /// The true frame of `lag` ticks ago.
    pub lag: usize,
    /// Obstacles nearer than `erase` m are erased (0: off).
    pub erase: f32,
    /// The fraction of near regions erased (1: all).
    pub erase_frac: f32,
    pub erase_fill: Fill,
    /// Min filter radius (pixels).
    pub fatten: usize,
    /// Max filter radius (pixels).
    pub thin: usize,
    /// Sigma of the persistent log-normal noise.
    pub pnoise: f32,
    /// Ticks the persistent field is held (0: the whole flight).
    pub hold: usize,
    /// The AR(1) coefficient of the persistent field over ticks (`None`: held).
    pub ar: Option<f32>,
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
            lag: 0,
            erase: 0.0,
            erase_frac: 1.0,
            erase_fill: Fill::Far,
            fatten: 0,
            thin: 0,
            pnoise: 0.0,
            hold: 0,
            ar: None,
        }
    }
}

const KEYS: &str = "noise, blur, scale, lowres, holes, cell, lag, erase, erase_frac, erase_fill, fatten, thin, pnoise, hold, ar";

/// A comma-separated list of methods, as `--only` and `--methods` take it, split into its methods:
/// a ladder spec's own `key=value` pieces (`depth255:erase=5,erase_frac=0.25`) stay with it, so
/// only a comma before something that is not one of the spec's keys starts a new method.
pub fn split_methods(list: &str) -> Vec<String> {
    let keys: Vec<&str> = KEYS.split(", ").collect();
    let mut out: Vec<String> = Vec::new();
    for piece in list.split(',') {
        let continues = out.last().is_some_and(|m| m.contains(':'))
            && piece
                .split_once('=')
                .is_some_and(|(k, v)| keys.contains(&k) && !v.contains(['@', ':']));
        match out.last_mut() {
            Some(m) if continues => {
                m.push(',');
                m.push_str(piece);
            }
            _ => out.push(piece.to_string()),
        }
    }
    out.retain(|m| !m.is_empty());
    out
}

/// The keys after `depth255[-rel]:` as the parse errors show them.
const GRAMMAR: &str = "noise=S,blur=R,scale=K,lowres=N,holes=F[,cell=C],lag=T,erase=D[,erase_frac=F,erase_fill=far|behind],fatten=R,thin=R,pnoise=S[,hold=K|ar=RHO]";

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
                "noise" | "pnoise" => {
                    let v = num()?;
                    if !(0.0..=10.0).contains(&v) {
                        return Err(format!("`{key}={value}`: must be from 0 to 10"));
                    }
                    if key == "noise" {
                        d.noise = v as f32;
                    } else {
                        d.pnoise = v as f32;
                    }
                }
                "holes" | "erase_frac" => {
                    let v = num()?;
                    if !(0.0..=1.0).contains(&v) {
                        return Err(format!("`{key}={value}`: must be a fraction from 0 to 1"));
                    }
                    if key == "holes" {
                        d.holes = v as f32;
                    } else {
                        d.erase_frac = v as f32;
                    }
                }
                "scale" => {
                    let v = num()?;
                    if !(v > 0.0 && v <= 1e6) {
                        return Err(format!("`scale={value}`: must be positive"));
                    }
                    d.scale = v as f32;
                }
                "erase" => {
                    let v = num()?;
                    if !(0.0..=255.0).contains(&v) {
                        return Err(format!(
                            "`erase={value}`: must be a distance from 0 to 255 m"
                        ));
                    }
                    d.erase = v as f32;
                }
                "erase_fill" => {
                    d.erase_fill = match value {
                        "far" => Fill::Far,
                        "behind" => Fill::Behind,
                        _ => {
                            return Err(format!("`erase_fill={value}`: must be `far` or `behind`"));
                        }
                    }
                }
                "ar" => {
                    let v = num()?;
                    if !(0.0..1.0).contains(&v) {
                        return Err(format!(
                            "`ar={value}`: must be from 0 to below 1 (an AR(1) coefficient)"
                        ));
                    }
                    d.ar = Some(v as f32);
                }
                "blur" => d.blur = int(0, 256)?,
                "lowres" => d.lowres = int(1, 256)?,
                "cell" => d.cell = int(1, 256)?,
                "lag" => d.lag = int(0, 1000)?,
                "fatten" => d.fatten = int(0, 256)?,
                "thin" => d.thin = int(0, 256)?,
                "hold" => d.hold = int(1, 1_000_000)?,
                _ => return Err(format!("unknown key `{key}` (keys: {KEYS})")),
            }
        }
        for (modifier, of) in [
            ("erase_frac", "erase"),
            ("erase_fill", "erase"),
            ("hold", "pnoise"),
            ("ar", "pnoise"),
        ] {
            if seen.contains(&modifier) && !seen.contains(&of) {
                return Err(format!("`{modifier}` needs `{of}` in the same spec"));
            }
        }
        if seen.contains(&"hold") && seen.contains(&"ar") {
            return Err(
                "`hold` and `ar` exclude each other: a persistent field is held or evolves".into(),
            );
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
        if self.cell != def.cell && (self.noise > 0.0 || self.holes > 0.0 || self.pnoise > 0.0) {
            parts.push(format!("cell={}", self.cell));
        }
        if self.lag != def.lag {
            parts.push(format!("lag={}", self.lag));
        }
        if self.erase > 0.0 {
            parts.push(format!("erase={}", self.erase));
            if self.erase_frac != def.erase_frac {
                parts.push(format!("erase_frac={}", self.erase_frac));
            }
            if self.erase_fill == Fill::Behind {
                parts.push("erase_fill=behind".into());
            }
        }
        if self.fatten != def.fatten {
            parts.push(format!("fatten={}", self.fatten));
        }
        if self.thin != def.thin {
            parts.push(format!("thin={}", self.thin));
        }
        if self.pnoise > 0.0 {
            parts.push(format!("pnoise={}", self.pnoise));
            if self.hold != def.hold {
                parts.push(format!("hold={}", self.hold));
            }
            if let Some(rho) = self.ar {
                parts.push(format!("ar={rho}"));
            }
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
        message: format!("{message}; the grammar is {REL}:{GRAMMAR}"),
    }))
}

/// Parse a metric ladder name: `Some(..)` for `depth255:spec`, `None` for other names (`depth255`
/// alone is the camera).
pub fn parse_metric(name: &str) -> Option<Result<Degrade, MethodError>> {
    let spec = name.strip_prefix(METRIC)?.strip_prefix(':')?;
    Some(Degrade::parse(spec).map_err(|message| MethodError::Failed {
        method: name.into(),
        message: format!("{message}; the grammar is {METRIC}:{GRAMMAR}"),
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
#[derive(Default)]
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

impl Stream {
    /// A stream of its own for flight `seed`: `tag` 1 the persistent noise, 2 the erase coins (the
    /// flight's first stream, `Stream(seed)`, is the noise and holes one).
    fn derived(seed: u64, tag: u64) -> Stream {
        Stream(Stream(seed ^ tag.wrapping_mul(0xd1b5_4a32_d192_ed03)).next())
    }
}

/// The persistent noise field: one standard normal `z` per block, kept across ticks.
#[derive(Default)]
struct Persist {
    stream: Stream,
    z: Vec<f64>,
    /// Ticks of this flight so far.
    tick: u64,
    gain: Vec<f32>,
}

impl Persist {
    /// This tick's gains `exp(S z)` for `blocks` blocks.
    fn advance(&mut self, blocks: usize, d: &Degrade) -> &[f32] {
        if self.z.len() != blocks {
            let s = &mut self.stream;
            self.z = (0..blocks).map(|_| s.normal()).collect();
        } else if let Some(rho) = d.ar {
            let (rho, e) = (rho as f64, (1.0 - (rho as f64).powi(2)).sqrt());
            for z in self.z.iter_mut() {
                *z = rho * *z + e * self.stream.normal();
            }
        } else if d.hold > 0 && self.tick.is_multiple_of(d.hold as u64) {
            for z in self.z.iter_mut() {
                *z = self.stream.normal();
            }
        }
        self.tick += 1;
        self.gain.clear();
        let s = d.pnoise as f64;
        self.gain
            .extend(self.z.iter().map(|&z| (s * z).exp() as f32));
        &self.gain
    }
}

/// The state of `erase`: the previous tick's near regions and their coins, and buffers.
#[derive(Default)]
struct Eraser {
    stream: Stream,
    /// Per pixel, its region's label (0: not near), and per label - 1 whether it is erased.
    labels: Vec<u32>,
    erased: Vec<bool>,
    prev_labels: Vec<u32>,
    prev_erased: Vec<bool>,
    gone: Vec<bool>,
    stack: Vec<usize>,
    members: Vec<usize>,
    counts: Vec<u32>,
    touched: Vec<u32>,
    fill: Vec<f32>,
    col: Vec<f32>,
}

impl Eraser {
    fn apply(&mut self, img: &mut [f32], w: usize, h: usize, d: &Degrade) {
        let n = w * h;
        let near = |v: f32| v < d.erase;
        self.gone.clear();
        if d.erase_frac >= 1.0 {
            self.gone.extend(img.iter().map(|&v| near(v)));
        } else {
            self.label(img, w, h, d);
            let erased = &self.erased;
            self.gone.extend(
                self.labels
                    .iter()
                    .map(|&l| l != 0 && erased[l as usize - 1]),
            );
            std::mem::swap(&mut self.labels, &mut self.prev_labels);
            std::mem::swap(&mut self.erased, &mut self.prev_erased);
        }
        match d.erase_fill {
            Fill::Far => {
                for (v, &g) in img.iter_mut().zip(&self.gone) {
                    if g {
                        *v = 255.0;
                    }
                }
            }
            Fill::Behind => {
                let (gone, row, col) = (&self.gone, &mut self.fill, &mut self.col);
                row.clear();
                row.resize(n, f32::NEG_INFINITY);
                col.clear();
                col.resize(n, f32::NEG_INFINITY);
                // The nearest kept pixel to the left and to the right on the row, the larger;
                // where the row has none, the nearest above and below on the column.
                nearest_kept(img, gone, row, w, h, |l, k| l * w + k);
                nearest_kept(img, gone, col, h, w, |l, k| k * w + l);
                for i in 0..n {
                    if gone[i] {
                        let v = if row[i] > f32::NEG_INFINITY {
                            row[i]
                        } else {
                            col[i]
                        };
                        img[i] = if v > f32::NEG_INFINITY { v } else { 255.0 };
                    }
                }
            }
        }
    }

    /// Label the 4-connected near regions in raster order and give each its coin: the coin of
    /// the previous tick's region it overlaps most, or a new one.
    fn label(&mut self, img: &[f32], w: usize, h: usize, d: &Degrade) {
        let n = w * h;
        let near = |i: usize| img[i] < d.erase;
        self.labels.clear();
        self.labels.resize(n, 0);
        self.erased.clear();
        let tracked = self.prev_labels.len() == n;
        self.counts.clear();
        self.counts.resize(self.prev_erased.len() + 1, 0);
        for start in 0..n {
            if !near(start) || self.labels[start] != 0 {
                continue;
            }
            let label = self.erased.len() as u32 + 1;
            self.labels[start] = label;
            self.stack.push(start);
            self.members.clear();
            while let Some(i) = self.stack.pop() {
                self.members.push(i);
                let (x, y) = (i % w, i / w);
                let mut visit = |j: usize| {
                    if near(j) && self.labels[j] == 0 {
                        self.labels[j] = label;
                        self.stack.push(j);
                    }
                };
                if x > 0 {
                    visit(i - 1);
                }
                if x + 1 < w {
                    visit(i + 1);
                }
                if y > 0 {
                    visit(i - w);
                }
                if y + 1 < h {
                    visit(i + w);
                }
            }
            let mut best = (0u32, 0u32);
            if tracked {
                for &i in &self.members {
                    let p = self.prev_labels[i];
                    if p != 0 {
                        let c = &mut self.counts[p as usize];
                        if *c == 0 {
                            self.touched.push(p);
                        }
                        *c += 1;
                    }
                }
                for &p in &self.touched {
                    let c = self.counts[p as usize];
                    if c > best.0 || (c == best.0 && p < best.1) {
                        best = (c, p);
                    }
                    self.counts[p as usize] = 0;
                }
                self.touched.clear();
            }
            let erased = if best.0 > 0 {
                self.prev_erased[best.1 as usize - 1]
            } else {
                self.stream.unit() <= d.erase_frac as f64
            };
            self.erased.push(erased);
        }
    }
}

/// Along each of `lines` lines of `n` pixels (`at(line, k)` the index), for every pixel that is
/// `gone`, the larger of the values of the nearest kept pixels before and after it (none: -inf).
fn nearest_kept(
    img: &[f32],
    gone: &[bool],
    out: &mut [f32],
    n: usize,
    lines: usize,
    at: impl Fn(usize, usize) -> usize,
) {
    for l in 0..lines {
        let mut last = f32::NEG_INFINITY;
        for k in 0..n {
            let i = at(l, k);
            if gone[i] {
                out[i] = last;
            } else {
                last = img[i];
            }
        }
        let mut last = f32::NEG_INFINITY;
        for k in (0..n).rev() {
            let i = at(l, k);
            if gone[i] {
                out[i] = out[i].max(last);
            } else {
                last = img[i];
            }
        }
    }
}

/// Buffers of the separable min and max filters.
#[derive(Default)]
struct Morph {
    line: Vec<f32>,
    g: Vec<f32>,
    h: Vec<f32>,
}

impl Morph {
    /// A `(2r+1) x (2r+1)` min (`max == false`) or max filter, the window clipped at the edges.
    fn filter(&mut self, img: &mut [f32], w: usize, h: usize, r: usize, max: bool) {
        let (op, id): (fn(f32, f32) -> f32, f32) = if max {
            (f32::max, f32::NEG_INFINITY)
        } else {
            (f32::min, f32::INFINITY)
        };
        self.pass(img, w, h, r, op, id, |l, k| l * w + k);
        self.pass(img, h, w, r, op, id, |l, k| k * w + l);
    }

    /// The 1-D running `op` over windows of `2r+1` along each line (van Herk/Gil-Werman: per
    /// pixel, three `op`s whatever `r`).
    #[allow(clippy::too_many_arguments)]
    fn pass(
        &mut self,
        img: &mut [f32],
        n: usize,
        lines: usize,
        r: usize,
        op: fn(f32, f32) -> f32,
        id: f32,
        at: impl Fn(usize, usize) -> usize,
    ) {
        let k = 2 * r + 1;
        let len = n + 2 * r;
        for l in 0..lines {
            // The line padded with the identity `r` each side.
            self.line.clear();
            self.line.resize(len, id);
            for j in 0..n {
                self.line[r + j] = img[at(l, j)];
            }
            let (p, g, hh) = (&self.line, &mut self.g, &mut self.h);
            g.clear();
            g.resize(len, id);
            hh.clear();
            hh.resize(len, id);
            for i in 0..len {
                g[i] = if i.is_multiple_of(k) {
                    p[i]
                } else {
                    op(g[i - 1], p[i])
                };
            }
            for i in (0..len).rev() {
                hh[i] = if (i + 1).is_multiple_of(k) || i + 1 == len {
                    p[i]
                } else {
                    op(hh[i + 1], p[i])
                };
            }
            // The window of pixel j is padded positions j..=j+2r.
            for j in 0..n {
                img[at(l, j)] = op(hh[j], g[j + 2 * r]);
            }
        }
    }
}

/// `depth255-rel` with its degradations, or the metric ladder `depth255:...` (no normalisation).
pub struct RelCamera {
    name: String,
    d: Degrade,
    metric: bool,
    stream: Stream,
    scratch: Vec<f32>,
    /// The last `lag + 1` true frames, oldest first.
    history: VecDeque<Vec<f32>>,
    persist: Persist,
    eraser: Eraser,
    morph: Morph,
}

impl RelCamera {
    pub fn new(d: Degrade) -> Self {
        Self::with(d, d.name(), false)
    }

    /// The metric ladder's camera: the degradations in metres, no normalisation.
    pub fn metric(d: Degrade) -> Self {
        Self::with(d, d.metric_name(), true)
    }

    fn with(d: Degrade, name: String, metric: bool) -> Self {
        RelCamera {
            name,
            d,
            metric,
            stream: Stream(0),
            scratch: Vec::new(),
            history: VecDeque::new(),
            persist: Persist::default(),
            eraser: Eraser::default(),
            morph: Morph::default(),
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
        self.history.clear();
        self.persist = Persist {
            stream: Stream::derived(seed, 1),
            ..Persist::default()
        };
        self.eraser = Eraser {
            stream: Stream::derived(seed, 2),
            ..Eraser::default()
        };
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        let (w, h) = (frame.width, frame.height);
        let d = self.d;
        // The true frame this tick reads: this one, or the one of `lag` ticks ago.
        let truth: &[f32] = if d.lag > 0 {
            let mut buf = if self.history.len() > d.lag {
                self.history.pop_front().unwrap_or_default()
            } else {
                Vec::new()
            };
            buf.clear();
            buf.extend_from_slice(&frame.depth);
            self.history.push_back(buf);
            &self.history[0]
        } else {
            &frame.depth
        };
        out.clear();
        out.extend(
            truth
                .iter()
                .map(|&z| if z.is_nan() { 0.0 } else { z.clamp(0.0, 255.0) }),
        );
        if d.erase > 0.0 {
            self.eraser.apply(out, w, h, &d);
        }
        if d.fatten > 0 {
            self.morph.filter(out, w, h, d.fatten, false);
        }
        if d.thin > 0 {
            self.morph.filter(out, w, h, d.thin, true);
        }
        if d.lowres > 1 {
            block_mean(out, w, h, d.lowres);
        }
        if d.blur > 0 {
            box_blur(out, w, h, d.blur, &mut self.scratch);
        }
        let c = d.cell;
        let (cw, ch) = (w.div_ceil(c), h.div_ceil(c));
        if d.pnoise > 0.0 {
            let gain = self.persist.advance(cw * ch, &d);
            for y in 0..h {
                let row = &gain[(y / c) * cw..];
                for (x, v) in out[y * w..(y + 1) * w].iter_mut().enumerate() {
                    *v *= row[x / c];
                }
            }
        }
        if d.noise > 0.0 || d.holes > 0.0 {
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
                    let sky = truth[i] >= 255.0;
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

    #[test]
    fn a_method_list_keeps_a_ladder_specs_own_keys_together() {
        assert_eq!(
            split_methods("depth255,depth255:erase=5,erase_frac=0.25,ours"),
            ["depth255", "depth255:erase=5,erase_frac=0.25", "ours"]
        );
        assert_eq!(
            split_methods("depth255:pnoise=0.25,ar=0.9,depth255-rel:noise=0.5,blur=4"),
            [
                "depth255:pnoise=0.25,ar=0.9",
                "depth255-rel:noise=0.5,blur=4"
            ]
        );
        // A label or a method after a spec starts a new one, keys or not.
        assert_eq!(
            split_methods("depth255:noise=1,ours-2ep=ours@results/models/epoch2/ours.bin,constant"),
            [
                "depth255:noise=1",
                "ours-2ep=ours@results/models/epoch2/ours.bin",
                "constant"
            ]
        );
        assert_eq!(
            split_methods("noise=1,depth10"),
            ["noise=1", "depth10"],
            "a key with no spec before it is a method of its own (and an error later)"
        );
        assert_eq!(split_methods(""), Vec::<String>::new());
    }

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

    /// A metric ladder camera on `spec` (after `depth255:`) for flight `seed`, run on `frames`.
    fn ticks(spec: &str, seed: u64, frames: impl IntoIterator<Item = Frame>) -> Vec<Vec<f32>> {
        let mut m = RelCamera::metric(Degrade::parse(spec).unwrap());
        m.begin_flight(seed);
        frames
            .into_iter()
            .map(|fr| {
                let mut out = Vec::new();
                m.estimate(&fr, &mut out).unwrap();
                out
            })
            .collect()
    }

    #[test]
    fn scale_biases_metres_both_ways() {
        let fr = frame(3, 1, |x, _| [4.0, 100.0, f32::INFINITY][x]);
        // Too near: everything, sky included, reads nearer.
        assert_eq!(
            ticks("scale=0.5", 1, [fr.clone()])[0],
            vec![2.0, 50.0, 127.5]
        );
        // Too far: beyond 255/K m everything reads 255 m.
        assert_eq!(
            ticks("scale=2", 1, [fr.clone()])[0],
            vec![8.0, 200.0, 255.0]
        );
        assert_eq!(ticks("scale=3", 1, [fr])[0], vec![12.0, 255.0, 255.0]);
    }

    #[test]
    fn lag_returns_the_frame_lag_ticks_ago_and_restarts_with_the_flight() {
        let flat = |t: usize| frame(8, 4, move |x, _| 1.0 + t as f32 + 0.01 * x as f32);
        let mut m = RelCamera::metric(Degrade::parse("lag=3").unwrap());
        assert_eq!(m.name(), "depth255:lag=3");
        for flight in 0..2 {
            m.begin_flight(flight);
            let mut out = Vec::new();
            for t in 0..10 {
                // A new flight's frames are 100 m further, so a leftover frame would show.
                let fr = flat(t + 100 * flight as usize);
                m.estimate(&fr, &mut out).unwrap();
                let want = flat(t.saturating_sub(3) + 100 * flight as usize);
                assert_eq!(out, want.depth, "flight {flight} tick {t}");
            }
        }
        // The sky a later step sees is the lagged frame's: a hole reads exactly 255 m, a sky pixel
        // 255 m times its noise.
        let wall = frame(16, 1, |_, _| 5.0);
        let sky = frame(16, 1, |_, _| f32::INFINITY);
        let out = ticks("noise=1,holes=1,cell=1,lag=1", 1, [wall, sky.clone()]);
        assert_eq!(out[1], vec![255.0; 16], "tick 1 reads the wall: all holes");
        let out = ticks("noise=1,holes=1,cell=1,lag=1", 1, [sky.clone(), sky]);
        assert!(
            out[1].iter().any(|&v| v < 255.0),
            "tick 1 reads the sky: noise"
        );
    }

    /// A 64 x 64 frame: a 20 m wall, a 3 m box at x 10..20, y 10..30, and an 8 m post at x 40..44.
    fn boxes() -> Frame {
        frame(64, 64, |x, y| {
            if (10..20).contains(&x) && (10..30).contains(&y) {
                3.0
            } else if (40..44).contains(&x) {
                8.0
            } else {
                20.0
            }
        })
    }

    #[test]
    fn erase_leaves_nothing_nearer_than_its_distance() {
        let fr = boxes();
        let far = &ticks("erase=5", 1, [fr.clone()])[0];
        assert!(far.iter().all(|&v| v >= 5.0));
        assert_eq!(far[15 * 64 + 15], 255.0);
        assert_eq!(far[15 * 64 + 41], 8.0, "the 8 m post is kept");
        assert_eq!(far[40 * 64 + 15], 20.0);
        // Behind: the wall beside the box.
        let behind = &ticks("erase=5,erase_fill=behind", 1, [fr.clone()])[0];
        assert!(behind.iter().all(|&v| v >= 5.0));
        assert_eq!(behind[15 * 64 + 15], 20.0);
        // Erasing the post too: the box's row neighbours are the wall and the erased post's fill.
        let both = &ticks("erase=10,erase_fill=behind", 1, [fr])[0];
        assert!(both.iter().all(|&v| v == 20.0), "{both:?}");
        // A row all erased falls back to the column; a frame all erased reads far.
        let strip = frame(8, 8, |_, y| if y < 4 { 2.0 } else { 30.0 });
        let out = &ticks("erase=5,erase_fill=behind", 1, [strip])[0];
        assert!(out.iter().all(|&v| v == 30.0), "{out:?}");
        let near = frame(8, 8, |_, _| 1.0);
        let out = &ticks("erase=5,erase_fill=behind", 1, [near])[0];
        assert!(out.iter().all(|&v| v == 255.0));
    }

    /// 8 x 8 = 64 separate 2 x 2 obstacles at 3 m on a 20 m wall, shifted `dx` pixels right.
    fn posts(dx: usize) -> Frame {
        frame(64, 32, move |x, y| {
            if x >= dx && (x - dx) % 8 < 2 && y % 4 < 2 {
                3.0
            } else {
                20.0
            }
        })
    }

    #[test]
    fn erase_frac_erases_a_fraction_of_regions_and_keeps_its_coin_over_ticks() {
        // Region by region: each 2 x 2 obstacle is all erased or all kept.
        let erased = |img: &[f32], dx: usize| -> Vec<bool> {
            (0..64)
                .map(|k| {
                    let (x, y) = (dx + (k % 8) * 8, (k / 8) * 4);
                    let px = [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .map(|(a, b)| img[(y + b) * 64 + x + a] == 255.0);
                    assert!(px.iter().all(|&p| p == px[0]), "a region split");
                    px[0]
                })
                .collect()
        };
        let mut total = 0;
        let flights = 20;
        for seed in 0..flights {
            let out = ticks("erase=5,erase_frac=0.3", seed, (0..6).map(posts));
            let first = erased(&out[0], 0);
            for (t, img) in out.iter().enumerate() {
                assert_eq!(
                    erased(img, t),
                    first,
                    "seed {seed} tick {t}: the coins flickered"
                );
            }
            total += first.iter().filter(|&&e| e).count();
        }
        let frac = total as f64 / (64 * flights) as f64;
        assert!((frac - 0.3).abs() < 0.05, "{frac}");
        // A region that overlaps none of the last tick's flips a new coin: posts that jump.
        let dx = |t: usize| 4 * (t % 2);
        let jumps = ticks("erase=5,erase_frac=0.5", 3, (0..6).map(|t| posts(dx(t))));
        let coins: Vec<Vec<bool>> = (0..6).map(|t| erased(&jumps[t], dx(t))).collect();
        assert!(
            coins.windows(2).all(|p| p[0] != p[1]),
            "new coins every tick"
        );
        // The same seed, the same flight.
        assert_eq!(
            ticks("erase=5,erase_frac=0.3", 9, (0..4).map(posts)),
            ticks("erase=5,erase_frac=0.3", 9, (0..4).map(posts))
        );
    }

    /// The bounding box of pixels nearer than 15 m: (x0, x1, y0, y1), ends exclusive.
    fn near_box(img: &[f32], w: usize) -> (usize, usize, usize, usize) {
        let near: Vec<usize> = (0..img.len()).filter(|&i| img[i] < 15.0).collect();
        let xs = near.iter().map(|i| i % w);
        let ys = near.iter().map(|i| i / w);
        (
            xs.clone().min().unwrap(),
            xs.max().unwrap() + 1,
            ys.clone().min().unwrap(),
            ys.max().unwrap() + 1,
        )
    }

    #[test]
    fn fatten_grows_and_thin_shrinks_a_square_by_r_pixels() {
        let fr = frame(64, 64, |x, y| {
            if (20..32).contains(&x) && (24..36).contains(&y) {
                10.0
            } else {
                50.0
            }
        });
        for r in [1, 2, 5] {
            let fat = &ticks(&format!("fatten={r}"), 1, [fr.clone()])[0];
            assert_eq!(near_box(fat, 64), (20 - r, 32 + r, 24 - r, 36 + r));
            // A square: every pixel in the box is near.
            assert_eq!(
                fat.iter().filter(|&&v| v == 10.0).count(),
                (12 + 2 * r) * (12 + 2 * r)
            );
            let thin = &ticks(&format!("thin={r}"), 1, [fr.clone()])[0];
            assert_eq!(near_box(thin, 64), (20 + r, 32 - r, 24 + r, 36 - r));
            assert_eq!(
                thin.iter().filter(|&&v| v == 10.0).count(),
                (12 - 2 * r) * (12 - 2 * r)
            );
        }
        // Thinner than 2R+1: gone.
        let gone = &ticks("thin=6", 1, [fr])[0];
        assert!(gone.iter().all(|&v| v == 50.0));
    }

    #[test]
    fn min_and_max_filters_match_brute_force() {
        let mut s = Stream(5);
        let (w, h) = (23, 17);
        let img: Vec<f32> = (0..w * h).map(|_| (s.unit() * 100.0) as f32).collect();
        let img = &img[..];
        let mut morph = Morph::default();
        for r in [1, 2, 3, 7, 30] {
            for max in [false, true] {
                let mut fast = img.to_vec();
                morph.filter(&mut fast, w, h, r, max);
                for y in 0..h {
                    for x in 0..w {
                        let win = (y.saturating_sub(r)..(y + r + 1).min(h)).flat_map(|yy| {
                            (x.saturating_sub(r)..(x + r + 1).min(w))
                                .map(move |xx| img[yy * w + xx])
                        });
                        let want = if max {
                            win.fold(f32::NEG_INFINITY, f32::max)
                        } else {
                            win.fold(f32::INFINITY, f32::min)
                        };
                        assert_eq!(fast[y * w + x], want, "r {r} max {max} at {x},{y}");
                    }
                }
            }
        }
    }

    /// The per-pixel log-gains of a persistent-noise spec on a flat 20 m wall, tick by tick.
    fn log_fields(spec: &str, seed: u64, n: usize, size: usize) -> Vec<Vec<f64>> {
        let wall = frame(size, size, |_, _| 20.0);
        ticks(spec, seed, (0..n).map(|_| wall.clone()))
            .into_iter()
            .map(|img| img.iter().map(|&v| (v as f64 / 20.0).ln()).collect())
            .collect()
    }

    #[test]
    fn pnoise_holds_its_field_for_hold_ticks_then_draws_a_new_one() {
        let f = log_fields("pnoise=0.3,hold=3", 4, 9, 64);
        for t in 0..9 {
            if t % 3 == 0 {
                if t > 0 {
                    assert_ne!(f[t], f[t - 1], "tick {t}: a new field");
                }
            } else {
                assert_eq!(f[t], f[t - 1], "tick {t}: the same field");
            }
        }
        // One value per 16 x 16 block, by default.
        assert_eq!(f[0][0], f[0][15 * 64 + 15]);
        assert_ne!(f[0][0], f[0][16]);
        // Without hold or ar: one field for the whole flight; each flight its own.
        let whole = log_fields("pnoise=0.3", 4, 12, 64);
        assert!(whole.iter().all(|g| *g == whole[0]));
        assert_ne!(whole[0], log_fields("pnoise=0.3", 5, 1, 64)[0]);
        // The same seed, the same fields.
        assert_eq!(f, log_fields("pnoise=0.3,hold=3", 4, 9, 64));
    }

    #[test]
    fn pnoise_ar_has_lag_one_correlation_rho_and_marginal_sigma_s() {
        let (s, rho) = (0.3, 0.8);
        let f = log_fields("pnoise=0.3,ar=0.8,cell=1", 11, 200, 32);
        let all: Vec<f64> = f.iter().flatten().copied().collect();
        let n = all.len() as f64;
        let mean = all.iter().sum::<f64>() / n;
        let var = all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let cov = f
            .windows(2)
            .flat_map(|p| p[0].iter().zip(&p[1]).map(|(a, b)| (a - mean) * (b - mean)))
            .sum::<f64>()
            / (n - f[0].len() as f64);
        let (sd, r1) = (var.sqrt(), cov / var);
        assert!((sd - s).abs() < 0.01, "sigma {sd}");
        assert!((r1 - rho).abs() < 0.02, "lag-1 correlation {r1}");
        assert!(mean.abs() < 0.02, "mean {mean}");
        // ar=0: a fresh field every tick.
        let f = log_fields("pnoise=0.3,ar=0", 11, 3, 32);
        assert!(f[0] != f[1] && f[1] != f[2]);
    }

    #[test]
    fn a_flight_does_not_depend_on_the_one_before() {
        let spec = "noise=0.2,lag=2,erase=5,erase_frac=0.5,fatten=1,pnoise=0.2,ar=0.9,cell=8";
        let frames = |k: usize| (0..6).map(move |t| posts((t + k) % 3));
        let mut m = RelCamera::metric(Degrade::parse(spec).unwrap());
        let mut out = Vec::new();
        m.begin_flight(1);
        for fr in frames(1) {
            m.estimate(&fr, &mut out).unwrap();
        }
        m.begin_flight(2);
        let after: Vec<Vec<f32>> = frames(0)
            .map(|fr| {
                m.estimate(&fr, &mut out).unwrap();
                out.clone()
            })
            .collect();
        assert_eq!(after, ticks(spec, 2, frames(0)));
    }

    #[test]
    fn new_keys_are_canonical_and_bad_values_name_the_problem() {
        for (spec, name) in [
            (
                "ar=0.90,pnoise=0.30,cell=8,lag=2",
                "depth255:cell=8,lag=2,pnoise=0.3,ar=0.9",
            ),
            ("pnoise=0.5,hold=4", "depth255:pnoise=0.5,hold=4"),
            ("pnoise=0,hold=4", "depth255"),
            (
                "erase_fill=behind,erase_frac=0.50,erase=5",
                "depth255:erase=5,erase_frac=0.5,erase_fill=behind",
            ),
            ("erase=5,erase_frac=1,erase_fill=far", "depth255:erase=5"),
            ("erase=0,erase_frac=0.5", "depth255"),
            (
                "thin=2,fatten=1,noise=0.25",
                "depth255:noise=0.25,fatten=1,thin=2",
            ),
            ("lag=0,fatten=0,cell=4", "depth255"),
            ("scale=0.8", "depth255:scale=0.8"),
        ] {
            let d = Degrade::parse(spec).unwrap();
            assert_eq!(d.metric_name(), name, "{spec}");
            // The name parses back to itself.
            let again = parse_metric(name).map_or(Degrade::default(), |r| r.unwrap());
            assert_eq!(again.metric_name(), name);
        }
        assert_eq!(
            Degrade::parse("lag=1,erase=3").unwrap().name(),
            "depth255-rel:lag=1,erase=3"
        );
        for (spec, needle) in [
            ("depth255:lag=-1", "`lag=-1`: must be a whole number"),
            ("depth255:lag=1.5", "`lag=1.5`: must be a whole number"),
            ("depth255:erase=-2", "`erase=-2`: must be a distance"),
            ("depth255:erase=NaN", "`erase=NaN`: not a finite number"),
            ("depth255:erase=300", "`erase=300`"),
            (
                "depth255:erase=5,erase_frac=1.5",
                "`erase_frac=1.5`: must be a fraction",
            ),
            (
                "depth255:erase=5,erase_fill=under",
                "`erase_fill=under`: must be `far` or `behind`",
            ),
            ("depth255:erase_frac=0.5", "`erase_frac` needs `erase`"),
            ("depth255:erase_fill=behind", "`erase_fill` needs `erase`"),
            ("depth255:fatten=-1", "`fatten=-1`: must be a whole number"),
            ("depth255:thin=x", "`thin=x`: must be a whole number"),
            (
                "depth255:pnoise=-0.1",
                "`pnoise=-0.1`: must be from 0 to 10",
            ),
            ("depth255:pnoise=inf", "`pnoise=inf`: not a finite number"),
            (
                "depth255:pnoise=0.3,hold=0",
                "`hold=0`: must be a whole number from 1",
            ),
            ("depth255:pnoise=0.3,hold=2.5", "`hold=2.5`"),
            (
                "depth255:pnoise=0.3,ar=1",
                "`ar=1`: must be from 0 to below 1",
            ),
            ("depth255:pnoise=0.3,ar=-0.2", "`ar=-0.2`"),
            (
                "depth255:pnoise=0.3,ar=NaN",
                "`ar=NaN`: not a finite number",
            ),
            ("depth255:hold=3", "`hold` needs `pnoise`"),
            ("depth255:ar=0.5", "`ar` needs `pnoise`"),
            ("depth255:pnoise=0.3,hold=3,ar=0.5", "exclude each other"),
            ("depth255:lag=1,lag=2", "twice"),
        ] {
            let e = parse_metric(spec).unwrap().unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains(spec), "{spec}: {e}");
            assert!(e.contains("pnoise=S[,hold=K|ar=RHO]"), "{e}");
        }
        let e = parse("depth255-rel:lag=x")
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`lag=x`") && e.contains("depth255-rel:noise=S"),
            "{e}"
        );
    }

    #[test]
    fn every_new_key_also_degrades_the_relative_ladder() {
        let fr = boxes();
        let plain = run("depth255-rel", &fr, 1);
        for spec in [
            "depth255-rel:erase=5",
            "depth255-rel:fatten=2",
            "depth255-rel:thin=1",
            "depth255-rel:pnoise=0.3",
        ] {
            assert_ne!(run(spec, &fr, 1), plain, "{spec}");
        }
    }
}
