//! The motion-primitives rule: a planner for speed on metric depth, of the family of Lopez and How
//! (ICRA 2017, "Aggressive 3-D collision avoidance for high-speed navigation"), with the short
//! memory of past frames of NanoMap (Florence et al. 2018).
//!
//! Every frame it samples *primitives*: a velocity command (a heading within the camera's view,
//! a climb rate, a speed up to the cruise speed) held for [`Primitives::horizon`] seconds and then
//! a full stop. Each primitive's path is predicted with the drone's own velocity response (the
//! velocity loop's gains and the tilt limit's deceleration, from the physics crate through the
//! caller, as the clearance rule's constants are): first the reaction time at the present
//! velocity, then the exponential-with-saturation approach to the command, then the brake. So
//! every primitive ends at rest, and a primitive is only flown when its stop is known free: the
//! drone always keeps a feasible stopping primitive.
//!
//! The headings sampled are the goal's (when in view) and nine within 40 degrees of the camera's;
//! the climb rates 0, +-1 and +-2 times [`Primitives::climb`] on top of a return to the route's
//! altitude (level only under `hold`); the speeds the cruise speed times 1, 0.7, 0.45 and 0.25.
//!
//! A path is checked at points [`STEP_M`] apart. Each point is a box of the drone's half-extent
//! plus a margin (horizontally [`Primitives::radius`] + [`Primitives::margin`], vertically
//! [`Primitives::half_height`] + [`Primitives::vertical_margin`]) seen in a depth image. Within
//! the window of the box's far face, a pixel nearer than that face is in the box or hides it:
//! blocked. In the rest of its near face's window, a pixel blocks when its point lies in the box.
//! Nothing nearer than the far face in the near face's window: free. Windows are read from a
//! min-pyramid of the image, opened down to the pixels only where a cell reads near.
//!
//! A point is checked in the newest remembered frame whose view holds its near face's window
//! whole. The memory holds the last [`Primitives::memory`] frames with their camera poses, so that
//! what left the view when the drone turned still counts. A box near the drone (within
//! [`NEAR_M`] beyond its half-extent) that no frame sees whole, as every box reaching behind the
//! camera, is checked against [`Voxels`] instead: the occupied space of the last
//! [`VOXEL_FRAMES`] frames, which keeps the obstacles beside the drone (a wall it flies along is
//! seen edge-on, if at all). Farther, a point is checked in the newest frame whose view holds its
//! centre (the window clipped), else it is unknown, and blocked. Points above the ceiling are
//! blocked, and so are points below the floor that are lower than the camera is now.
//!
//! A hard change of the horizontal velocity costs the drone height (its attitude flips, the
//! rotors' mix saturates and lift is lost), so each path's boxes reach [`SINK_PER_MS`] lower per
//! m/s of the change its command makes (to the command, then to the stop).
//!
//! Among the free primitives the one that makes the most progress along the preferred direction
//! (horizontally: the goal is reached horizontally, and climbing is a way round) wins: the
//! predicted displacement at the end of the hold, dotted with it (within the lookahead of the
//! goal: how much nearer the goal the hold ends, so that it does not overshoot and circle it),
//! and weighed by the share of a lookahead ([`LOOK_M`]) that its heading is free (level), so
//! that it steers early towards open ways. (So it climbs over an obstacle below the ceiling only
//! when nothing level is better.) The heading flown at the last frame scores [`KEEP`] more, so
//! that the drone does not switch between two headings of about the same score frame after
//! frame. With a goal ([`Motion::goal`]) the preferred direction is the way to it that the
//! [`guide`](super::guide) finds on its map of the flight, round the obstacles seen so far.
//! With none free (or none making progress) and the stop where it is free, the rule stops
//! (hover), and the caller turns the drone (towards the guide's way). Where even the stop breaks the margins (the drone
//! is already inside them), it looks for a way out creeping ([`CREEP`] speeds) with half, then
//! 30 %, of the margins ([`MARGIN_SHARES`]), so that it does not stay there for ever.
//!
//! The rule needs metric depth and the flight's [`Motion`] (camera pose, velocity, preferred
//! direction, altitude limits, the pinhole projection). Without one it takes a resting drone at
//! the origin looking along `x`, a 90 degree pinhole camera, no limits and straight ahead
//! preferred. It keeps its memory in the [`Planner`], which a flight clears
//! ([`Planner::begin_flight`]).

use serde::{Deserialize, Serialize};

use super::{Frame, RuleInputs, SectionRule};
use crate::{Decision, Motion, Planner, PlannerConfig};

/// Spacing of the checked points along a path (m).
pub const STEP_M: f32 = 0.3;

/// A point whose box no remembered frame sees whole, within this distance (m) beyond the box's
/// horizontal half-extent from the camera, is checked against the voxels of recent obstacles
/// instead ([`Voxels`]).
pub const NEAR_M: f32 = 1.0;

/// The least lookahead of the foresight (m): a candidate's progress is weighed by the share of the
/// lookahead (this, or the path of a primitive at the cruise speed if longer) that its heading is
/// free, level from the drone, checked every [`LOOK_STEP_M`].
pub const LOOK_M: f32 = 8.0;

/// The spacing of the foresight's checks (m).
pub const LOOK_STEP_M: f32 = 0.5;

/// How far the drone may sink below its path (m) per m/s of change of its horizontal velocity:
/// a hard stop or turn flips its attitude, the rotors' mix saturates and lift is lost (about
/// 1.1 m for a stop from 7 m/s in the physics crate's quadrotor).
pub const SINK_PER_MS: f32 = 0.15;

/// The candidates of the heading flown at the last frame score this share more: the drone keeps
/// its heading unless another is clearly better, rather than switching between two of about the
/// same score frame after frame (each switch flips its attitude, which costs lift).
pub const KEEP: f32 = 0.15;

/// The voxels' edge (m).
pub const VOXEL_M: f32 = 0.4;

/// Pixels nearer than this (m) mark voxels.
pub const VOXEL_RANGE_M: f32 = 12.0;

/// A voxel counts for this many frames after it was last seen occupied.
pub const VOXEL_FRAMES: u32 = 50;

/// The occupied space of recent frames: voxels of [`VOXEL_M`] holding a pixel's point (every
/// second pixel of every second row, nearer than [`VOXEL_RANGE_M`]), each valid for
/// [`VOXEL_FRAMES`] frames after it was last seen. It remembers the obstacles beside the drone
/// that left the view (a wall it flies along is seen edge-on, if at all); only lookups read it,
/// so its hashing order never shows.
#[derive(Clone, Debug, Default)]
pub struct Voxels {
    cells: std::collections::HashMap<(i32, i32, i32), u32, BuildVoxelHasher>,
    frame: u32,
    /// The voxels this frame marked, direct-mapped by their hash (each slot the last one that
    /// fell in it): a pixel whose voxel is there needs no lookup of the map, as marking it again
    /// changes nothing.
    marked: Vec<((i32, i32, i32), u32)>,
}

/// [`Voxels::marked`]'s slots (a power of 2).
const MARKED: usize = 1024;

/// The voxel map's hasher: FxHash's rotate-xor-multiply over the three coordinates, about 8x
/// cheaper than the standard library's SipHash on these keys (a frame inserts some 5,000). The
/// map is only looked up, never iterated for a result, so the hash shows in no decision.
#[derive(Clone, Copy, Debug, Default)]
pub struct VoxelHasher(u64);

type BuildVoxelHasher = std::hash::BuildHasherDefault<VoxelHasher>;

impl VoxelHasher {
    fn add(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl std::hash::Hasher for VoxelHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.add(u64::from(b));
        }
    }
    fn write_i32(&mut self, i: i32) {
        self.add(u64::from(i as u32));
    }
}

impl Voxels {
    /// Forget everything (a new flight).
    pub fn clear(&mut self) {
        self.cells.clear();
        self.marked.clear();
        self.frame = 0;
    }

    /// Mark the voxels of `image`'s near pixels, seen with `m`.
    pub(crate) fn insert(&mut self, image: &[f32], width: usize, height: usize, m: &Motion) {
        self.frame += 1;
        let [f, cx, cy] = m.pinhole;
        let r = m.rotation;
        // Neighbouring pixels mostly fall in one voxel: marking it again changes nothing.
        if self.marked.len() != MARKED {
            self.marked = vec![((0, 0, 0), 0); MARKED];
        }
        let mut last = None;
        for y in (0..height).step_by(2) {
            for x in (0..width).step_by(2) {
                let d = image[y * width + x];
                if !(d > 0.0 && d < VOXEL_RANGE_M) {
                    continue;
                }
                let (a, b) = (
                    -(x as f32 + 0.5 - cx) / f * d,
                    -(y as f32 + 0.5 - cy) / f * d,
                );
                let w: [f32; 3] = std::array::from_fn(|k| {
                    m.position[k] + d * r[0][k] + a * r[1][k] + b * r[2][k]
                });
                let key = voxel(w);
                if last != Some(key) {
                    last = Some(key);
                    // The map's own hash of the key; its top bits pick the slot.
                    let h = std::hash::BuildHasher::hash_one(&BuildVoxelHasher::default(), key);
                    let slot = &mut self.marked[(h >> 54) as usize & (MARKED - 1)];
                    if *slot != (key, self.frame) {
                        *slot = (key, self.frame);
                        self.cells.insert(key, self.frame);
                    }
                }
            }
        }
        if self.frame.is_multiple_of(VOXEL_FRAMES) {
            let now = self.frame;
            self.cells.retain(|_, &mut seen| now - seen <= VOXEL_FRAMES);
        }
    }

    /// Whether a valid voxel meets the box `[lo, hi]`.
    pub(crate) fn any_in(&self, lo: [f32; 3], hi: [f32; 3]) -> bool {
        let (a, b) = (voxel(lo), voxel(hi));
        for i in a.0..=b.0 {
            for j in a.1..=b.1 {
                for k in a.2..=b.2 {
                    if self
                        .cells
                        .get(&(i, j, k))
                        .is_some_and(|&seen| self.frame - seen <= VOXEL_FRAMES)
                    {
                        return true;
                    }
                }
            }
        }
        false
    }
}

fn voxel(p: [f32; 3]) -> (i32, i32, i32) {
    let c = |x: f32| floor_i32(x / VOXEL_M);
    (c(p[0]), c(p[1]), c(p[2]))
}

/// `x.floor() as i32`, to the bit for every `f32` (NaN 0, saturating at the ends), without the
/// call to libm's `floorf` (about 3 % of a grid cell's time in the voxels): truncation toward 0,
/// one less where that rounded a negative value up.
pub(crate) fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    if t as f32 > x { t.saturating_sub(1) } else { t }
}

/// Time step of the path prediction (s).
const DT: f32 = 0.05;

/// The headings sampled, relative to the camera's horizontal heading (degrees).
const HEADINGS_DEG: [f32; 9] = [0.0, -10.0, 10.0, -20.0, 20.0, -30.0, 30.0, -40.0, 40.0];

/// The speeds sampled, as fractions of the cruise speed...
const SPEEDS: [f32; 4] = [1.0, 0.7, 0.45, 0.25];

/// ... and in m/s (those below the cruise speed's slowest fraction), to creep along obstacles.
const CREEP: [f32; 2] = [1.0, 0.5];

/// The shares of the margins tried in turn when stopping where the drone is would not keep the
/// whole margins (see [`Primitives::decide`](SectionRule::decide)).
const MARGIN_SHARES: [f32; 3] = [1.0, 0.5, 0.3];

/// The climb rates sampled, as multiples of [`Primitives::climb`].
const CLIMBS: [f32; 5] = [0.0, 1.0, -1.0, 2.0, -2.0];

/// The primitives rule's constants (see the module doc; the caller fills them from the physics).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Primitives {
    /// The largest horizontal acceleration the attitude limit allows (m/s^2).
    pub deceleration: f32,
    /// The horizontal velocity loop's gain (1/s).
    pub velocity_gain: f32,
    /// The vertical velocity loop's gain (1/s).
    pub vertical_gain: f32,
    /// The largest vertical acceleration assumed (m/s^2).
    pub vertical_acceleration: f32,
    /// The climb and descent rate of the climbing primitives (m/s).
    pub climb: f32,
    /// The velocity controller's speed limit (m/s): no primitive is faster.
    pub max_speed: f32,
    /// Time from the frame to the command taking effect (s).
    pub reaction: f32,
    /// The drone's horizontal radius (m).
    pub radius: f32,
    /// The drone's vertical half-extent (m).
    pub half_height: f32,
    /// Clearance kept beyond the radius, horizontally (m).
    pub margin: f32,
    /// Clearance kept beyond the half-extent, vertically (m).
    pub vertical_margin: f32,
    /// How long a primitive holds its command before it stops (s).
    pub horizon: f32,
    /// How many frames the memory keeps (the current one included).
    pub memory: usize,
}

/// One remembered frame: its camera pose and its depth's min-pyramid.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    position: [f32; 3],
    /// The camera's x, y, z axes in the world ([`Motion::rotation`]).
    rotation: [[f32; 3]; 3],
    pinhole: [f32; 3],
    /// Level `l` is `widths[l] x heights[l]`, each cell the minimum of its 2 x 2 cells below.
    levels: Vec<Vec<f32>>,
    widths: Vec<usize>,
    heights: Vec<usize>,
}

impl Snapshot {
    /// Fill from an image: NaN reads as 0 m, the nearest; no return (a non-finite depth, and 0 or
    /// less, what a range-limited camera reports beyond its range) as infinitely far, as the
    /// clearance rule and the voxels read them.
    pub(crate) fn fill(&mut self, image: &[f32], width: usize, height: usize, m: &Motion) {
        self.position = m.position;
        self.rotation = m.rotation;
        self.pinhole = m.pinhole;
        self.levels.resize_with(1, Vec::new);
        self.widths.clear();
        self.heights.clear();
        let base = &mut self.levels[0];
        base.clear();
        base.extend(image.iter().map(|&z| {
            if z.is_nan() {
                0.0
            } else if z <= 0.0 {
                f32::INFINITY
            } else {
                z
            }
        }));
        self.widths.push(width);
        self.heights.push(height);
        while self.widths.last().is_some_and(|&w| w > 1)
            || self.heights.last().is_some_and(|&h| h > 1)
        {
            let (w, h) = (*self.widths.last().unwrap(), *self.heights.last().unwrap());
            let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
            let below = self.levels.last().unwrap();
            let mut next = Vec::with_capacity(nw * nh);
            for y in 0..nh {
                for x in 0..nw {
                    let (x0, y0) = (2 * x, 2 * y);
                    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
                    let m = below[y0 * w + x0]
                        .min(below[y0 * w + x1])
                        .min(below[y1 * w + x0])
                        .min(below[y1 * w + x1]);
                    next.push(m);
                }
            }
            self.levels.push(next);
            self.widths.push(nw);
            self.heights.push(nh);
        }
    }

    /// The world point `p` in this frame's camera frame.
    fn to_camera(&self, p: [f32; 3]) -> [f32; 3] {
        let d = [
            p[0] - self.position[0],
            p[1] - self.position[1],
            p[2] - self.position[2],
        ];
        let r = &self.rotation;
        [dot(d, r[0]), dot(d, r[1]), dot(d, r[2])]
    }

    /// Whether the box of half-extents `(hx, hx, hz)` around world point `p` (axes of the
    /// camera) is free in this frame: `Some(true)` free, `Some(false)` blocked, `None` not seen
    /// (`whole`: unless its near face's window lies wholly in the image; otherwise unless its
    /// centre does, the window clipped).
    ///
    /// Within the window of its far face, any pixel nearer than the far face is in the box or
    /// hides it: blocked. In the rest of its near face's window, a pixel blocks only when its
    /// point lies in the box. Nothing nearer than the far face in the near face's window: free.
    fn check(&self, p: [f32; 3], (hx, hz): (f32, f32), whole: bool) -> Option<bool> {
        let q = self.to_camera(p);
        let [f, cx, cy] = self.pinhole;
        let (w, h) = (self.widths[0] as f32, self.heights[0] as f32);
        let near = q[0] - hx;
        if q[0] <= 0.05 || (whole && near <= 0.05) {
            return None;
        }
        let (u, v) = (cx - f * q[1] / q[0], cy - f * q[2] / q[0]);
        let window = |depth: f32| {
            let (du, dv) = (f * hx / depth, f * hz / depth);
            (u - du, u + du, v - dv, v + dv)
        };
        let wn = window(near.max(0.05));
        if whole {
            if wn.0 < 0.0 || wn.2 < 0.0 || wn.1 > w || wn.3 > h {
                return None;
            }
        } else if !(u >= 0.0 && u < w && v >= 0.0 && v < h) {
            return None;
        }
        let far = q[0] + hx;
        if self.window_min(wn, false) > far {
            return Some(true);
        }
        if self.window_min(window(far), true) <= far {
            return Some(false);
        }
        Some(!self.any_inside(wn, q, (hx, hz)))
    }

    /// Whether a pixel of the window `[u0, u1] x [v0, v1]` has its point in the box of
    /// half-extents `(hx, hx, hz)` around camera-frame point `q`: the pyramid's cells that read
    /// nearer than the box's far face are opened down to their pixels.
    fn any_inside(
        &self,
        (u0, u1, v0, v1): (f32, f32, f32, f32),
        q: [f32; 3],
        (hx, hz): (f32, f32),
    ) -> bool {
        let (w, h) = (self.widths[0], self.heights[0]);
        let x0 = (u0.max(0.0) as usize).min(w - 1);
        let x1 = (u1.max(0.0) as usize).min(w - 1);
        let y0 = (v0.max(0.0) as usize).min(h - 1);
        let y1 = (v1.max(0.0) as usize).min(h - 1);
        let far = q[0] + hx;
        let [f, cx, cy] = self.pinhole;
        let mut level = 0;
        while level + 1 < self.levels.len() && ((x1 - x0) >> level) * ((y1 - y0) >> level) > 64 {
            level += 1;
        }
        let mut stack: Vec<(usize, usize, usize)> = Vec::new();
        for y in (y0 >> level)..=(y1 >> level) {
            for x in (x0 >> level)..=(x1 >> level) {
                stack.push((level, x, y));
            }
        }
        while let Some((l, x, y)) = stack.pop() {
            if self.levels[l][y * self.widths[l] + x] > far {
                continue;
            }
            if l == 0 {
                let d = self.levels[0][y * w + x];
                let (pu, pv) = (x as f32 + 0.5, y as f32 + 0.5);
                let pt = [d, -d * (pu - cx) / f, -d * (pv - cy) / f];
                if (pt[0] - q[0]).abs() <= hx
                    && (pt[1] - q[1]).abs() <= hx
                    && (pt[2] - q[2]).abs() <= hz
                {
                    return true;
                }
                continue;
            }
            for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                let (cx2, cy2) = (2 * x + dx, 2 * y + dy);
                let (lw, lh) = (self.widths[l - 1], self.heights[l - 1]);
                if cx2 >= lw || cy2 >= lh {
                    continue;
                }
                // Only the children that overlap the window.
                let (px0, px1) = (cx2 << (l - 1), ((cx2 + 1) << (l - 1)) - 1);
                let (py0, py1) = (cy2 << (l - 1), ((cy2 + 1) << (l - 1)) - 1);
                if px1 < x0 || px0 > x1 || py1 < y0 || py0 > y1 {
                    continue;
                }
                stack.push((l - 1, cx2, cy2));
            }
        }
        false
    }

    /// The minimum over the pixel window `[u0, u1] x [v0, v1]` (clipped to the image), read at a
    /// level whose cells are at most a quarter of the window's smaller side: over the cells that
    /// meet the window (`inner` false: never more than the window's minimum) or over those that
    /// lie wholly in it (`inner`: never less; infinite when none does).
    fn window_min(&self, (u0, u1, v0, v1): (f32, f32, f32, f32), inner: bool) -> f32 {
        let (w, h) = (self.widths[0], self.heights[0]);
        let x0 = (u0.max(0.0) as usize).min(w - 1);
        let x1 = (u1.max(0.0) as usize).min(w - 1);
        let y0 = (v0.max(0.0) as usize).min(h - 1);
        let y1 = (v1.max(0.0) as usize).min(h - 1);
        let side = (x1 - x0 + 1).min(y1 - y0 + 1);
        let mut level = 0;
        while level + 1 < self.levels.len() && (1usize << (level + 1)) * 4 <= side {
            level += 1;
        }
        let (lw, lh) = (self.widths[level], self.heights[level]);
        let cells = &self.levels[level];
        let ((cx0, cx1), (cy0, cy1)) = if inner {
            // Cell `x` covers pixels [x 2^l, (x + 1) 2^l): wholly in [a, b] from ceil(a / 2^l) to
            // floor(b / 2^l) - 1, and the last cell of a level may be cut by the image's edge.
            let c = (1usize << level) as f32;
            let span = |a: f32, b: f32, n: usize, px: usize| {
                let lo = (a.max(0.0) / c).ceil() as usize;
                let b = b.min(px as f32);
                let hi = if b >= px as f32 { n } else { (b / c) as usize };
                (lo, hi)
            };
            let (a, b) = span(u0, u1, lw, w);
            let (c0, d) = span(v0, v1, lh, h);
            if a >= b || c0 >= d {
                return f32::INFINITY;
            }
            ((a, b - 1), (c0, d - 1))
        } else {
            ((x0 >> level, x1 >> level), (y0 >> level, y1 >> level))
        };
        let mut m = f32::INFINITY;
        for y in cy0..=cy1 {
            for x in cx0..=cx1 {
                m = m.min(cells[y * lw + x]);
            }
        }
        m
    }
}

/// A candidate: its command (world frame), its score and its tie order.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    velocity: [f32; 3],
    progress: f32,
    /// The progress times the share of the lookahead its heading is free ([`LOOK_M`]).
    score: f32,
    order: usize,
    straight: bool,
    /// Slower than the cruise speed's slowest fraction ([`CREEP`]).
    creep: bool,
}

impl Primitives {
    /// The predicted path of holding `command` (world, m/s) for the horizon and then stopping,
    /// from velocity `v0`, as points relative to the drone, [`STEP_M`] apart (the last point
    /// always included); and the displacement at the end of the hold. During the reaction time
    /// the drone keeps `v0`; then each velocity component approaches its target as the velocity
    /// loop makes it (exactly `1 - exp(-k t)` while the acceleration is within its limits, the
    /// limit otherwise), positions integrated by the trapezoid rule.
    pub fn path(&self, v0: [f32; 3], command: [f32; 3]) -> (Vec<[f32; 3]>, [f32; 3]) {
        let mut out = Vec::new();
        let mut p = [0.0f32; 3];
        // The reaction: straight on at v0.
        let s0 = norm(v0);
        let reach = s0 * self.reaction;
        let n = (reach / STEP_M) as usize;
        for i in 1..=n {
            out.push(scale(v0, i as f32 * STEP_M / s0));
        }
        p = add(p, scale(v0, self.reaction));
        let mut since = reach - n as f32 * STEP_M;
        let gains = self.gains();
        let mut v = v0;
        let hold = (self.horizon / DT).round() as usize;
        let mut held = p;
        let stop_by = hold + (10.0 / DT) as usize;
        for i in 0..stop_by {
            let c = if i < hold { command } else { [0.0; 3] };
            let step;
            (v, step) = self.advance(v, c, gains);
            p = add(p, step);
            if i + 1 == hold {
                held = p;
            }
            let last = i >= hold && norm(v) < 0.05 || i + 1 == stop_by;
            since += norm(step);
            if since >= STEP_M || last {
                out.push(p);
                since = 0.0;
            }
            if last {
                break;
            }
        }
        (out, held)
    }

    /// The displacement at the end of the hold of [`Primitives::path`], the same to the bit,
    /// without the path's points or its stop: what the candidates are scored by.
    fn held(&self, v0: [f32; 3], command: [f32; 3]) -> [f32; 3] {
        let mut p = add([0.0; 3], scale(v0, self.reaction));
        let gains = self.gains();
        let mut v = v0;
        for _ in 0..(self.horizon / DT).round() as usize {
            let step;
            (v, step) = self.advance(v, command, gains);
            p = add(p, step);
        }
        p
    }

    /// The velocity loop's share of the gap closed in one step [`DT`], horizontally and
    /// vertically.
    fn gains(&self) -> (f32, f32) {
        (
            1.0 - (-self.velocity_gain * DT).exp(),
            1.0 - (-self.vertical_gain * DT).exp(),
        )
    }

    /// One step [`DT`] of the velocity loop from `v` towards `c`: the new velocity and the
    /// displacement (trapezoid rule).
    #[inline]
    fn advance(&self, v: [f32; 3], c: [f32; 3], (eh, ez): (f32, f32)) -> ([f32; 3], [f32; 3]) {
        let (mut dx, mut dy) = ((c[0] - v[0]) * eh, (c[1] - v[1]) * eh);
        let dh = dx.hypot(dy);
        let cap = self.deceleration * DT;
        if dh > cap {
            (dx, dy) = (dx * cap / dh, dy * cap / dh);
        }
        let cz = self.vertical_acceleration * DT;
        let dz = ((c[2] - v[2]) * ez).clamp(-cz, cz);
        let nv = [v[0] + dx, v[1] + dy, v[2] + dz];
        (nv, scale(add(v, nv), 0.5 * DT))
    }

    /// The distance to stop from speed `v` once braking (m): the saturated part at the
    /// deceleration limit, then the velocity loop's exponential tail.
    fn stop_distance(&self, v: f32) -> f32 {
        let (a, k) = (self.deceleration, self.velocity_gain);
        let vs = a / k;
        if v > vs {
            (v * v - vs * vs) / (2.0 * a) + vs / k
        } else {
            v / k
        }
    }

    /// The candidates of a frame, best first: headings within the view, level and climbing, at
    /// each speed (the creeping ones marked), by horizontal progress along the preferred direction
    /// (ties: the goal's heading, then straighter, then level, then faster, in the lists' order).
    /// `kept`: the heading flown at the last frame, whose candidates win ties by [`KEEP`].
    fn candidates(
        &self,
        seen: (&[Snapshot], &Voxels),
        m: &Motion,
        cruise: f32,
        kept: Option<f32>,
    ) -> Vec<Candidate> {
        let fwd = [m.rotation[0][0], m.rotation[0][1]];
        let heading = fwd[1].atan2(fwd[0]);
        // Progress is horizontal: the goal is reached horizontally, and climbing is a way round.
        let ph = m.preferred[0].hypot(m.preferred[1]);
        let pref = if ph > 1e-6 {
            [m.preferred[0] / ph, m.preferred[1] / ph, 0.0]
        } else {
            fwd_unit(fwd)
        };
        let goal_heading = pref[1].atan2(pref[0]);
        let mut headings: Vec<(f32, bool, bool)> = Vec::new();
        if ph > 1e-6 && wrap(goal_heading - heading).abs() <= 40f32.to_radians() {
            headings.push((goal_heading, true, false));
        }
        headings.extend(
            HEADINGS_DEG
                .iter()
                .map(|d| (heading + d.to_radians(), false, false)),
        );
        if let Some(k) = kept
            && wrap(k - heading).abs() <= 40f32.to_radians()
        {
            headings.push((k, false, true));
        }
        let climbs: &[f32] = if m.vertical { &CLIMBS } else { &[0.0] };
        let top = cruise.min(self.max_speed).max(0.0);
        let slowest = top * SPEEDS[SPEEDS.len() - 1];
        let speeds: Vec<f32> = SPEEDS
            .iter()
            .map(|f| top * f)
            .chain(CREEP.iter().copied().filter(|&c| c < slowest))
            .filter(|&s| s > 0.0)
            .collect();
        // Foresight: how far each heading is free, level from here, up to the lookahead.
        let look = (top * (self.reaction + self.horizon) + self.stop_distance(top)).max(LOOK_M);
        // The goal (relative, horizontal) and its distance, when it is within the lookahead.
        let near_goal = m.goal.and_then(|g| {
            let d = [g[0] - m.position[0], g[1] - m.position[1]];
            let d0 = d[0].hypot(d[1]);
            (d0 < look).then_some((d, d0))
        });
        let mut out = Vec::new();
        for (hi, &(psi, at_goal, keep)) in headings.iter().enumerate() {
            let dir = [psi.cos(), psi.sin(), 0.0];
            let mut ahead = look;
            let mut d = LOOK_STEP_M;
            while d <= look {
                if !self.free(seen, m, add(m.position, scale(dir, d)), 0.0) {
                    ahead = d - LOOK_STEP_M;
                    break;
                }
                d += LOOK_STEP_M;
            }
            let foresight = (ahead / look).clamp(0.0, 1.0);
            for (ci, &climb) in climbs.iter().enumerate() {
                for (si, &s) in speeds.iter().enumerate() {
                    // Level is back towards the route's altitude, as under `hold`.
                    let hold = (0.5 * (m.hold_altitude - m.position[2])).clamp(-1.0, 1.0);
                    let vz = if m.vertical {
                        (hold + climb * self.climb).clamp(-2.0 * self.climb, 2.0 * self.climb)
                    } else {
                        (0.5 * (m.hold_altitude - m.position[2])).clamp(-2.0, 2.0)
                    };
                    let velocity = [s * psi.cos(), s * psi.sin(), vz];
                    let held = self.held(m.velocity, velocity);
                    let progress = match near_goal {
                        // Near the goal, how much nearer it the hold ends: no overshooting it
                        // (at speed the drone would circle it).
                        Some((g, d0)) => d0 - (g[0] - held[0]).hypot(g[1] - held[1]),
                        None => held[0] * pref[0] + held[1] * pref[1] + held[2] * pref[2],
                    };
                    out.push(Candidate {
                        velocity,
                        progress,
                        score: progress
                            * foresight
                            * if keep && progress > 0.0 {
                                1.0 + KEEP
                            } else {
                                1.0
                            },
                        order: (hi * climbs.len() + ci) * speeds.len() + si,
                        straight: at_goal && climb == 0.0 && si == 0,
                        creep: si >= SPEEDS.len(),
                    });
                }
            }
        }
        out.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.order.cmp(&b.order)));
        out
    }

    /// Whether world point `p` is free in the planner's memory (newest frame first).
    /// `sink`: the box reaches that much lower (the drone may sink so far below its path).
    fn free(
        &self,
        (memory, voxels): (&[Snapshot], &Voxels),
        m: &Motion,
        p: [f32; 3],
        sink: f32,
    ) -> bool {
        // Below the floor only where it descends (a drone that sank below it may climb back).
        if p[2] > m.ceiling || (p[2] < m.floor && p[2] < m.position[2] - 0.05) {
            return false;
        }
        let (hx, hz) = (
            self.radius + self.margin,
            self.half_height + self.vertical_margin + 0.5 * sink,
        );
        let p = [p[0], p[1], p[2] - 0.5 * sink];
        for s in memory {
            if let Some(free) = s.check(p, (hx, hz), true) {
                return free;
            }
        }
        let d = sub(p, m.position);
        if norm(d) <= hx + NEAR_M {
            // Seen whole by no frame, as every box that reaches behind the camera: free unless
            // an obstacle seen recently lies in it.
            let lo = [p[0] - hx, p[1] - hx, p[2] - hz];
            let hi = [p[0] + hx, p[1] + hx, p[2] + hz];
            return !voxels.any_in(lo, hi);
        }
        for s in memory {
            if let Some(free) = s.check(p, (hx, hz), false) {
                return free;
            }
        }
        false
    }

    /// Whether the path of `command` from the present state is free, and its length (m).
    fn feasible(&self, seen: (&[Snapshot], &Voxels), m: &Motion, command: [f32; 3]) -> Option<f32> {
        let (path, _) = self.path(m.velocity, command);
        // A hard change of the horizontal velocity (to the command, then to the stop) costs
        // height: the attitude's flip saturates the rotors.
        let h = |v: [f32; 3]| v[0].hypot(v[1]);
        let change = h(sub(command, m.velocity)).max(h(command));
        let sink = SINK_PER_MS * change;
        let mut length = 0.0;
        let mut last = [0.0f32; 3];
        for d in &path {
            let p = [
                m.position[0] + d[0],
                m.position[1] + d[1],
                m.position[2] + d[2],
            ];
            if !self.free(seen, m, p, sink) {
                return None;
            }
            length +=
                ((d[0] - last[0]).powi(2) + (d[1] - last[1]).powi(2) + (d[2] - last[2]).powi(2))
                    .sqrt();
            last = *d;
        }
        Some(length)
    }
}

impl SectionRule for Primitives {
    const NAME: &'static str = "primitives";
    const SUMMARY: &'static str = "motion primitives checked against the depth and a memory of recent frames, the one of most progress to the goal (needs metric depth)";
    const METRIC: bool = true;
    const MOTION: bool = true;

    fn new(inputs: &RuleInputs) -> Self {
        inputs.primitives
    }

    /// The constants all follow from the physics and the latency.
    fn refreshed(self, inputs: &RuleInputs) -> Self {
        inputs.primitives
    }

    /// Remember the frame, then fly the free primitive of most progress (see the module doc).
    fn decide(&self, planner: &mut Planner, f: &Frame) -> Decision {
        let default_motion;
        let m = match f.motion {
            Some(m) => m,
            None => {
                default_motion = Motion::resting(f.width, f.height);
                &default_motion
            }
        };
        let cruise = f.toward.map_or(self.max_speed, |(_, c)| c);
        planner.remember(f.image, f.width, f.height, m, self.memory.max(1));
        // With a goal, the way the guide knows to it is preferred.
        let guided;
        let m = match m.goal {
            Some(goal) => {
                planner.guide.insert(f.image, f.width, f.height, m, goal);
                guided = Motion {
                    preferred: planner.guide.direction(m).unwrap_or(m.preferred),
                    ..*m
                };
                &guided
            }
            None => m,
        };
        let seen = (&planner.memory[..], &planner.voxels);
        let cfg = planner.config;
        let candidates = self.candidates(seen, m, cruise, planner.kept);
        planner.kept = None;
        let stop = [0.0, 0.0, 0.0];
        // The margins are kept whole while stopping here keeps them; a drone already inside
        // them (it stops only inside them) looks for a way out with less, else it would never
        // move again.
        for (i, &share) in MARGIN_SHARES.iter().enumerate() {
            let r = Primitives {
                margin: self.margin * share,
                vertical_margin: self.vertical_margin * share,
                ..*self
            };
            // With the whole margins, no creeping: with nothing faster free it stops (and the
            // pilot turns it along the obstacle). With less, only creeping.
            let slow = |c: &&Candidate| (i == 0) != c.creep;
            for c in candidates
                .iter()
                .take_while(|c| c.progress > 0.0)
                .filter(slow)
            {
                if let Some(length) = r.feasible(seen, m, c.velocity) {
                    if !c.creep {
                        planner.kept = Some(c.velocity[1].atan2(c.velocity[0]));
                    }
                    return primitive_decision(cfg, m, f, c.velocity, length, c.straight, false);
                }
            }
            if let Some(length) = r.feasible(seen, m, stop) {
                return primitive_decision(cfg, m, f, stop, length, false, true);
            }
            if i + 1 == MARGIN_SHARES.len() {
                break;
            }
        }
        primitive_decision(cfg, m, f, stop, 0.0, false, true)
    }
}

/// The decision flying `velocity` (world): the section whose centre is nearest its direction's
/// pixel (the image centre when it points out of the view or stands still), `near` the free
/// path's length.
fn primitive_decision(
    cfg: PlannerConfig,
    m: &Motion,
    f: &Frame,
    velocity: [f32; 3],
    length: f32,
    straight: bool,
    hover: bool,
) -> Decision {
    let (w, h) = (f.width, f.height);
    let r = &m.rotation;
    let q = [
        dot(velocity, r[0]),
        dot(velocity, r[1]),
        dot(velocity, r[2]),
    ];
    let [fl, cx, cy] = m.pinhole;
    let (u, v) = if q[0] > 1e-3 {
        (
            (cx - fl * q[1] / q[0]).clamp(0.0, w as f32),
            (cy - fl * q[2] / q[0]).clamp(0.0, h as f32),
        )
    } else {
        (cx, cy)
    };
    let mut best = (f32::INFINITY, cfg.rows / 2, cfg.cols / 2);
    for row in 0..cfg.rows {
        for col in 0..cfg.cols {
            let s = cfg.section(row, col, w, h);
            let (su, sv) = ((s.x0 + s.x1) as f32 * 0.5, (s.y0 + s.y1) as f32 * 0.5);
            let d = (su - u).powi(2) + (sv - v).powi(2);
            if d < best.0 {
                best = (d, row, col);
            }
        }
    }
    let (_, row, col) = best;
    Decision {
        u,
        v,
        near: Some(length),
        velocity: Some(velocity),
        centre: straight,
        ..cfg.scored(row, col, w, h, length as f64, hover)
    }
}

/// An angle wrapped to (-pi, pi].
fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f32::consts::PI { r - t } else { r }
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn fwd_unit(f: [f32; 2]) -> [f32; 3] {
    let n = f[0].hypot(f[1]);
    if n > 1e-6 {
        [f[0] / n, f[1] / n, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

fn add(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: [f32; 3], k: f32) -> [f32; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::{Motion, Planner, PlannerConfig, Rule, View, straight_ahead};

    /// The casts that replaced `floor` give its answers to the bit: `floor_i32` for every 97th
    /// `f32` bit pattern (all signs, magnitudes, NaNs and infinities among them) and the edges;
    /// `max(0) as usize` for the pixel windows' non-negative floors.
    #[test]
    fn the_floor_casts_are_floors_to_the_bit() {
        let edges = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            -1.0,
            1.0 - f32::EPSILON,
            -1e-45,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            i32::MAX as f32,
            i32::MIN as f32,
            -2147483904.0,
            16777217.0,
            -8388608.5,
        ];
        let patterns = (0..=u32::MAX).step_by(97).map(f32::from_bits);
        for x in patterns.chain(edges) {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x:e} ({:#x})", x.to_bits());
            assert_eq!(x.max(0.0) as usize, x.floor().max(0.0) as usize, "{x:e}");
            assert_eq!(x as usize, x.floor() as usize, "{x:e}");
        }
    }

    /// The constants the harness derives from the physics crate's defaults at 10 Hz and no
    /// latency (`simrun_harness::step::primitives_constants`).
    pub(crate) fn constants() -> Primitives {
        Primitives {
            deceleration: 6.869036,
            velocity_gain: 2.5,
            vertical_gain: 4.0,
            vertical_acceleration: 5.0,
            climb: 1.0,
            max_speed: 10.0,
            reaction: 0.2527163,
            radius: 0.35355338,
            half_height: 0.06,
            margin: 1.0,
            vertical_margin: 0.5,
            horizon: std::f32::consts::FRAC_PI_3,
            memory: 20,
        }
    }

    const W: usize = 128;
    const H: usize = 128;

    /// An axis-aligned box `[min, max]` (world, m).
    type Aabb = ([f32; 3], [f32; 3]);

    /// A camera at `position` turned by `yaw` (level), as a [`Motion`] at rest preferring `pref`.
    fn motion(position: [f32; 3], yaw: f32, velocity: [f32; 3], pref: f32) -> Motion {
        let (c, s) = (yaw.cos(), yaw.sin());
        Motion {
            position,
            rotation: [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]],
            velocity,
            preferred: [pref.cos(), pref.sin(), 0.0],
            hold_altitude: position[2],
            ..Motion::resting(W, H)
        }
    }

    /// The planar depth image of `boxes` seen from `m`'s camera, by ray casting (sky infinite).
    fn render(m: &Motion, boxes: &[Aabb]) -> Vec<f32> {
        let [f, cx, cy] = m.pinhole;
        let r = m.rotation;
        (0..W * H)
            .map(|i| {
                let (u, v) = ((i % W) as f32 + 0.5, (i / W) as f32 + 0.5);
                let ray = [1.0, -(u - cx) / f, -(v - cy) / f];
                let d: [f32; 3] =
                    std::array::from_fn(|k| ray[0] * r[0][k] + ray[1] * r[1][k] + ray[2] * r[2][k]);
                boxes
                    .iter()
                    .filter_map(|(lo, hi)| {
                        let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
                        for k in 0..3 {
                            let (a, b) = (
                                (lo[k] - m.position[k]) / d[k],
                                (hi[k] - m.position[k]) / d[k],
                            );
                            t0 = t0.max(a.min(b));
                            t1 = t1.min(a.max(b));
                        }
                        (t0 <= t1).then_some(t0)
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    fn planner(memory: usize) -> Planner {
        Planner::new(PlannerConfig {
            rule: Rule::Primitives(Primitives {
                memory,
                ..constants()
            }),
            ..Default::default()
        })
    }

    fn decide(p: &mut Planner, m: &Motion, image: &[f32], cruise: f32) -> Decision {
        let rays = View::pinhole_rays(W, H);
        let sections = straight_ahead(&p.config, W, H, &rays);
        let view = View {
            rays: &rays,
            sections: &sections,
        };
        p.decide_moving(image, W, H, (&view, cruise), m)
    }

    /// From rest, below the tilt limit's saturation, the velocity approaches the command as
    /// `1 - exp(-k t)` after the reaction time: the path's displacement at the end of the hold
    /// is the integral of that; from cruise, the stop takes the clearance rule's stopping
    /// distance beyond the hold.
    /// The candidates' score reads the hold's end without the path: the same bits.
    #[test]
    fn the_held_displacement_is_the_paths_to_the_bit() {
        let r = constants();
        let vs = [-9.5f32, -3.0, -0.25, 0.0, 0.7, 4.9, 10.0];
        for &a in &vs {
            for &b in &vs {
                for &c in &[-2.0f32, -0.0, 0.0, 1.3] {
                    let v0 = [a, b, c * 0.5];
                    let command = [b, -a * 0.7, c];
                    let (_, held) = r.path(v0, command);
                    assert_eq!(
                        r.held(v0, command).map(f32::to_bits),
                        held.map(f32::to_bits),
                        "{v0:?} -> {command:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_primitive_path_follows_the_velocity_loop_and_ends_at_rest() {
        let c = constants();
        let v = 2.0;
        let (path, held) = c.path([0.0; 3], [v, 0.0, 0.0]);
        let (k, t) = (c.velocity_gain, c.horizon);
        let analytic = v * (t - (1.0 - (-k * t).exp()) / k);
        assert!(
            (held[0] - analytic).abs() < 0.05 * analytic,
            "{held:?} vs {analytic}"
        );
        assert!(held[1].abs() < 1e-6 && held[2].abs() < 1e-6);
        let last = path.last().unwrap();
        assert!(
            last[0] > held[0] + 0.5,
            "the stop comes after the hold: {last:?}"
        );
        // Points are at most STEP_M apart, plus one prediction step.
        let mut prev = [0.0f32; 3];
        for p in &path {
            let d = ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2)).sqrt();
            assert!(d <= STEP_M + v * DT + 1e-4, "{d}");
            prev = *p;
        }
        // At cruise already: hold at speed, then the stopping distance of the clearance rule.
        let clearance = crate::Clearance {
            percentile: 0.05,
            deceleration: c.deceleration,
            velocity_gain: c.velocity_gain,
            reaction: c.reaction,
            radius: c.radius,
            margin: c.margin,
            min_speed: 0.5,
            lookahead: c.horizon,
        };
        for v in [3.0f32, 8.0] {
            let (path, _) = c.path([v, 0.0, 0.0], [v, 0.0, 0.0]);
            let total = path.last().unwrap()[0];
            let expected = v * c.horizon + clearance.stopping_distance(v);
            assert!(
                (total - expected).abs() < 0.06 * expected,
                "{v} m/s: {total} vs {expected}"
            );
        }
    }

    #[test]
    fn with_nothing_in_view_it_flies_at_the_goal_at_cruise_speed() {
        let mut p = planner(20);
        let m = motion([0.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let d = decide(&mut p, &m, &render(&m, &[]), 8.0);
        let v = d.velocity.unwrap();
        assert!(!d.hover && d.centre, "{d:?}");
        assert!(
            (v[0] - 8.0).abs() < 1e-4 && v[1].abs() < 1e-4 && v[2].abs() < 1e-4,
            "{v:?}"
        );
        assert_eq!((d.row, d.col), (8, 8));
    }

    /// A wall across the view: near, every primitive (its stop included) would reach it, and the
    /// rule stops; farther, it flies, slower when the wall is nearer.
    #[test]
    fn a_wall_ahead_stops_it_near_and_slows_it_farther() {
        let wall = |x: f32| ([x, -50.0, -50.0], [x + 1.0, 50.0, 50.0]);
        let mut p = planner(20);
        let m = motion([0.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let d = decide(&mut p, &m, &render(&m, &[wall(1.6)]), 8.0);
        assert!(d.hover && !d.centre, "{d:?}");
        assert_eq!(d.velocity, Some([0.0; 3]));
        // The speed towards the goal: lower when the wall is nearer (it may turn along the wall
        // at speed rather than fly at it slowly: more progress), full with the wall far.
        let mut speeds = Vec::new();
        for x in [8.0, 40.0] {
            p.begin_flight();
            let d = decide(&mut p, &m, &render(&m, &[wall(x)]), 8.0);
            assert!(!d.hover, "wall at {x}: {d:?}");
            speeds.push(d.velocity.unwrap()[0]);
        }
        assert!(speeds[0] < 7.0, "{speeds:?}");
        assert!((speeds[1] - 8.0).abs() < 1e-4, "{speeds:?}");
    }

    /// A range-limited camera (the 10 m one) reports 0 where it has no return: the rule reads
    /// that as nothing there, as it reads the sky, not as an obstacle at 0 m. A wall beyond the
    /// range, and one within it with no return around it, give the decisions the same frames
    /// with infinite depth in place of the zeros give; NaN still reads as the nearest.
    #[test]
    fn no_return_reads_as_far_not_as_an_obstacle() {
        let m = motion([0.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let wall = |x: f32| ([x, -3.0, -50.0], [x + 1.0, 50.0, 50.0]);
        for x in [30.0, 8.0] {
            let truth = render(&m, &[wall(x)]);
            let clip = |none: f32| -> Vec<f32> {
                truth
                    .iter()
                    .map(|&z| if z <= 10.0 { z } else { none })
                    .collect()
            };
            let (mut p, mut q) = (planner(20), planner(20));
            let far = decide(&mut p, &m, &clip(f32::INFINITY), 8.0);
            let zero = decide(&mut q, &m, &clip(0.0), 8.0);
            assert!(!zero.hover, "wall at {x}: {zero:?}");
            assert_eq!(format!("{zero:?}"), format!("{far:?}"), "wall at {x}");
        }
        let mut p = planner(20);
        let d = decide(&mut p, &m, &vec![f32::NAN; W * H], 8.0);
        let speed = d
            .velocity
            .unwrap()
            .iter()
            .map(|v| v * v)
            .sum::<f32>()
            .sqrt();
        assert!(
            d.hover || speed < 0.5 * 8.0,
            "NaN everywhere is an obstacle at 0 m: at most a creep out of it, {d:?}"
        );
    }

    /// The left half of the view blocked near: it turns right (negative `y`), away from it.
    #[test]
    fn it_turns_away_from_an_obstacle_on_one_side() {
        let mut p = planner(20);
        let m = motion([0.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let block = ([6.0, -0.5, -50.0], [8.0, 50.0, 50.0]);
        let d = decide(&mut p, &m, &render(&m, &[block]), 5.0);
        let v = d.velocity.unwrap();
        assert!(!d.hover && v[1] < -0.5, "{d:?}");
        assert!(d.col > 8, "the chosen section is right of centre: {d:?}");
    }

    /// Moving sideways (right) with the camera ahead, the first part of every path lies outside
    /// the view. Remembered from a frame seen before, farther back, it is known: free when that
    /// frame showed nothing there, blocked when it showed a box, even once that frame has left
    /// the memory of frames (the voxels keep the box). Faster sideways, the path reaches where no
    /// frame looked, far from the drone: unknown, so blocked.
    #[test]
    fn what_left_the_view_still_counts() {
        let now = motion([0.0, 0.0, 3.0], 0.0, [0.0, -3.0, 0.0], 0.0);
        let before = motion([-6.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let beside: Aabb = ([-1.5, -4.0, -50.0], [1.5, -2.5, 50.0]);
        // The box is out of the present view and in the earlier one.
        assert!(render(&now, &[beside]).iter().all(|z| z.is_infinite()));
        assert!(render(&before, &[beside]).iter().any(|z| z.is_finite()));

        let fly = |memory: usize, before: &Motion, now: &Motion, boxes: &[Aabb]| {
            let mut p = planner(memory);
            decide(&mut p, before, &render(before, boxes), 5.0);
            decide(&mut p, now, &render(now, boxes), 5.0)
        };
        let d = fly(20, &before, &now, &[]);
        assert!(!d.hover, "remembered free: {d:?}");
        // Blocked: with its margins kept no path clears the box (the reaction carries it
        // towards it), so it stops or creeps away with less margin, to the left; never on.
        let away = |d: &Decision| d.hover || d.velocity.unwrap()[1] > 0.0;
        let d = fly(20, &before, &now, &[beside]);
        assert!(away(&d), "remembered blocked: {d:?}");
        let d = fly(1, &before, &now, &[beside]);
        assert!(away(&d), "one frame kept, the voxels still block: {d:?}");
        let fast = motion([0.0, 0.0, 3.0], 0.0, [0.0, -8.0, 0.0], 0.0);
        let close = motion([-3.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let d = fly(20, &close, &fast, &[]);
        assert!(d.hover, "unseen far to the side: {d:?}");
    }

    /// A ceiling just above rules out the climbing primitives, a floor just below the descending
    /// ones; with a wall ahead that only climbing clears, it then stops.
    #[test]
    fn the_ceiling_and_floor_bound_the_paths() {
        let mut p = planner(20);
        let low_wall: Aabb = ([4.0, -50.0, -50.0], [5.0, 50.0, 3.2]);
        let free = motion([0.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let d = decide(&mut p, &free, &render(&free, &[low_wall]), 3.0);
        assert!(
            !d.hover && d.velocity.unwrap()[2] > 0.0,
            "climbs over: {d:?}"
        );
        p.begin_flight();
        let capped = Motion {
            ceiling: 3.3,
            ..free
        };
        let d = decide(&mut p, &capped, &render(&capped, &[low_wall]), 3.0);
        assert!(d.velocity.unwrap()[2] <= 0.0, "{d:?}");
        p.begin_flight();
        let level = Motion {
            vertical: false,
            hold_altitude: 3.0,
            ..free
        };
        let d = decide(&mut p, &level, &render(&level, &[low_wall]), 3.0);
        assert!(d.velocity.unwrap()[2].abs() < 1e-6, "{d:?}");
    }

    /// A new flight forgets the last one's frames and voxels: its decisions are those of a fresh
    /// planner, where the same frames flown on would differ.
    #[test]
    fn a_new_flight_starts_with_an_empty_memory() {
        let before = motion([-6.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0);
        let now = motion([0.0, 0.0, 3.0], 0.0, [0.0, -3.0, 0.0], 0.0);
        let beside: Aabb = ([-1.5, -4.0, -50.0], [1.5, -2.5, 50.0]);
        let mut p = planner(20);
        decide(&mut p, &before, &render(&before, &[beside]), 5.0);
        let kept = decide(&mut p.clone(), &now, &render(&now, &[]), 5.0);
        p.begin_flight();
        let d = decide(&mut p, &now, &render(&now, &[]), 5.0);
        let mut fresh = planner(20);
        assert_eq!(d, decide(&mut fresh, &now, &render(&now, &[]), 5.0));
        assert!(
            (kept.hover || kept.velocity.unwrap()[1] > 0.0) && !d.hover,
            "{kept:?} {d:?}"
        );
        assert_ne!(kept, d);
    }

    /// The guide's direction after the frames `views` (each a camera yaw, seen from `position`)
    /// of `boxes`, on a flight to `goal`.
    fn guided(position: [f32; 3], views: &[f32], boxes: &[Aabb], goal: [f32; 3]) -> [f32; 3] {
        let mut p = planner(20);
        let mut d = None;
        for &yaw in views {
            let m = Motion {
                goal: Some(goal),
                ..motion(position, yaw, [0.0; 3], 0.0)
            };
            decide(&mut p, &m, &render(&m, boxes), 3.0);
            d = p.guided();
        }
        d.expect("a way is known")
    }

    /// Whether `d` is the direction along `x`, but for the grid's cells (the way runs through
    /// cell centres, up to half a cell's diagonal off the drone's line at the pursuit point).
    fn straight(d: [f32; 3]) -> bool {
        use super::super::guide::{CELL_M, PURSUIT_M};
        d[0] > 0.0 && d[1].abs() < 0.75 * CELL_M / PURSUIT_M
    }

    /// With nothing seen, the guide's way is the straight line: its direction is the goal's.
    #[test]
    fn the_guide_flies_straight_at_the_goal_in_the_open() {
        let d = guided([0.0, 0.0, 3.0], &[0.0], &[], [30.0, 0.0, 3.0]);
        assert!(straight(d), "{d:?}");
    }

    /// A wall across the way, reaching far to the left out of the view and ending 3 m to the
    /// right: the way goes round its right end, so the guide prefers the right before the
    /// primitives meet the wall.
    #[test]
    fn the_guide_goes_round_the_seen_end_of_a_wall() {
        let wall = ([8.0, -3.0, 0.0], [8.5, 40.0, 10.0]);
        let d = guided([0.0, 0.0, 3.0], &[0.0], &[wall], [30.0, 0.0, 3.0]);
        assert!(d[1] < -0.3, "round the right end: {d:?}");
        // Mirrored, it goes round the left end.
        let wall = ([8.0, -40.0, 0.0], [8.5, 3.0, 10.0]);
        let d = guided([0.0, 0.0, 3.0], &[0.0], &[wall], [30.0, 0.0, 3.0]);
        assert!(d[1] > 0.3, "round the left end: {d:?}");
    }

    /// In a dead end (walls ahead, left and right, each seen once as the drone looked round),
    /// the way to a goal beyond its end wall leads back out of its open side: what left the view
    /// still counts.
    #[test]
    fn the_guide_leads_out_of_a_dead_end() {
        let end = ([6.0, -6.0, 0.0], [6.5, 6.0, 10.0]);
        let left = ([-30.0, 6.0, 0.0], [6.5, 6.5, 10.0]);
        let right = ([-30.0, -6.5, 0.0], [6.5, -6.0, 10.0]);
        let half = std::f32::consts::FRAC_PI_2;
        let d = guided(
            [0.0, 0.0, 3.0],
            &[0.0, half, -half, 0.0],
            &[end, left, right],
            [30.0, 0.0, 3.0],
        );
        assert!(d[0] < -0.5, "back out: {d:?}");
    }

    /// A stray obstacle of one frame (a noisy estimate's) is forgotten once later frames see
    /// through where it was: the way planned next is straight again.
    #[test]
    fn the_guide_forgets_what_later_frames_see_through() {
        let mut p = planner(20);
        let m = Motion {
            goal: Some([30.0, 0.0, 3.0]),
            ..motion([0.0, 0.0, 3.0], 0.0, [0.0; 3], 0.0)
        };
        let blob = ([5.0, -1.0, 2.0], [5.5, 1.0, 4.0]);
        decide(&mut p, &m, &render(&m, &[blob]), 3.0);
        let dodged = p.guided().unwrap();
        assert!(!straight(dodged), "the blob is avoided: {dodged:?}");
        for _ in 0..super::super::guide::REPLAN_TICKS {
            decide(&mut p, &m, &render(&m, &[]), 3.0);
        }
        let d = p.guided().unwrap();
        assert!(straight(d), "straight again: {d:?}");
    }
}
