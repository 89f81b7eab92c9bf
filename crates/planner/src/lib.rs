//! # simrun-planner
//!
//! The overlapped-section planner of Perez et al. (2018), as used by Shimada et al. (2023): the depth
//! image is split into 17 x 17 overlapping sections, each 49.0625 % of the image wide and 35 % high
//! (628 x 252 px of Perez's 1280 x 720 images), with centres evenly spaced from `(w/2, h/2)` to
//! `(W - w/2, H - h/2)`. Section sums come from one integral image per frame.
//!
//! Four rules pick a section ([`Rule`]), one file each in [`rules`] (which says how to add one):
//! - [`Rule::MaxSum`] (the paper's, the default): the section with the largest total pixel value, i.e. the
//!   farthest free direction;
//! - [`Rule::Threat`] (Perez's): the section with the smallest share of "threat" pixels (nearer than a
//!   threshold); when even the best section has at least `max_share` (15 %) threat pixels the drone
//!   hovers and yaws;
//! - [`Rule::Clearance`] (goal-directed, of the vector-field-histogram family that reactive drones
//!   use; it needs metric depth): the drone would fly along each section's direction (given by the
//!   caller, [`View`]) inside a *corridor*, a cylinder of the drone's radius plus a margin around
//!   that direction. A section's *near distance* is a low percentile ([`Clearance::percentile`],
//!   the 5th) of the along-the-direction distances of its pixels whose points lie inside the
//!   corridor (255 m when none does): what the drone would meet flying that way. Pixels outside the
//!   corridor pass beside it, so a thin pole in the corridor closes a section however few pixels it
//!   has, and the ground below a level flight does not. A section is *open* when its near distance
//!   is at least [`Clearance::required`] at the slowest speed worth flying (the stopping distance
//!   plus the radius and the margin), and *clear* when it is free at the cruise speed for a
//!   lookahead beyond that ([`Clearance::clear`]). Among clear
//!   sections (else among open ones) the one of least cost wins (the caller's cost: the angle
//!   between the section's direction and the goal); the caller flies it at the fastest speed whose
//!   stopping distance fits its near distance ([`Clearance::speed_for`]), so the drone slows down as
//!   the chosen section's near distance shrinks. When no section is open it hovers (and yaws).
//!
//! - [`Rule::Primitives`] (for speed; it needs metric depth and the flight's [`Motion`]): short
//!   motion primitives, each a velocity held for a moment and then a full stop, predicted with the
//!   drone's velocity response and checked against the depth image and a memory of recent frames
//!   and voxels; the free one of most progress to the goal is flown, so a stop known free is
//!   always kept (the module [`rules::primitives`] says how).
//!
//! The clearance rule's constants ([`Clearance`]) come from the drone's physics; the harness fills
//! them from the physics crate's parameters (`clearance_constants` in `simrun_harness::step`). With
//! the defaults there (AirSim's generic quadrotor, 35 degrees of tilt, a 10 Hz control loop):
//! - deceleration: `g tan(35 deg)` = 6.87 m/s^2, the most the attitude limit allows horizontally;
//! - velocity gain: the velocity loop's proportional gain, 2.5 /s (so the brake saturates above
//!   6.87 / 2.5 = 2.75 m/s and decays exponentially below);
//! - reaction time: one control period (0.1 s) + the method's latency + 0.15 s to tilt into the
//!   brake (35 degrees at the 4 rad/s body-rate limit);
//! - radius: half the collider's diagonal, 0.354 m; margin 1 m (the corridor's radius is their sum,
//!   1.35 m); slowest speed 0.5 m/s;
//! - lookahead: the time to turn 90 degrees at the yaw-rate limit (1.5 rad/s), 1.05 s.
//!
//! The stopping distance at speed `v` is then 2.0 m at 3 m/s, 3.6 m at 5 m/s and 7.2 m at 8 m/s
//! with no latency; a section is open from 1.7 m, and clear at 5 m/s from 10.2 m.
//!
//! Ties go to the section nearest the image centre (then the upper, then the left one), so decisions are
//! deterministic. The planner reads a depth-like image (larger = farther, in whatever unit the depth
//! method produces: metres or the learned methods' relative 0-255; the clearance rule needs metres)
//! and knows nothing about cameras, physics, depth methods or the harness: it returns the chosen
//! section and its centre pixel.

use serde::{Deserialize, Serialize};

pub mod rules;
pub use rules::{
    Clearance, Frame, MaxSum, Primitives, Rule, RuleEntry, RuleInputs, SectionRule, Threat,
};

/// A section's entry in a [`View`]: its cost and the unit direction the drone would fly along it.
pub type SectionEntry = (f32, [f32; 3]);

/// What the clearance rule needs to know of the camera and the flight, in the camera frame (x
/// forward, y left, z up): it knows no camera model itself.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// Per pixel (row-major), the camera-frame point at planar depth 1: a pixel of planar depth `z`
    /// is at `z * rays[i]`.
    pub rays: &'a [[f32; 3]],
    /// Per section (`row * cols + col`): its cost (lower is preferred; a non-finite cost rules it
    /// out) and the unit direction the drone would fly along it.
    pub sections: &'a [SectionEntry],
}

impl View<'_> {
    /// The rays of a pinhole camera with a 90 degree horizontal field of view and square pixels.
    pub fn pinhole_rays(width: usize, height: usize) -> Vec<[f32; 3]> {
        let (f, cx, cy) = (width as f32 / 2.0, width as f32 / 2.0, height as f32 / 2.0);
        (0..width * height)
            .map(|i| {
                let (u, v) = ((i % width) as f32 + 0.5, (i / width) as f32 + 0.5);
                [1.0, -(u - cx) / f, -(v - cy) / f]
            })
            .collect()
    }
}

/// What a rule that plans motion (the primitives rule) needs of the flight at a frame, in the
/// world frame (`z` up): where the camera is and how it is turned, how the drone moves, where it
/// wants to go and the altitude it may use. The planner knows no physics or camera types: the
/// caller fills it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// The camera's position (m).
    pub position: [f32; 3],
    /// The camera's axes in the world: `rotation[0]` its `x` (forward), `[1]` its `y` (left),
    /// `[2]` its `z` (up), each a unit vector.
    pub rotation: [[f32; 3]; 3],
    /// The drone's velocity (m/s).
    pub velocity: [f32; 3],
    /// The unit direction the drone prefers to fly (towards the goal, or along an obstacle).
    pub preferred: [f32; 3],
    /// The goal, where the flight has one: the primitives rule then prefers the way its guide
    /// finds to it ([`rules::guide`]) over `preferred`.
    pub goal: Option<[f32; 3]>,
    /// Whether the drone may climb and descend (`false`: it holds `hold_altitude`).
    pub vertical: bool,
    /// The route's altitude (m): held when it may not climb, returned to by the level
    /// primitives when it may.
    pub hold_altitude: f32,
    /// No point of a path may be above this height (m; infinite for none)...
    pub ceiling: f32,
    /// ... or below this one (m), unless it is descending no lower than the camera is now.
    pub floor: f32,
    /// The pinhole projection of the image: focal length (px) and principal point `(cx, cy)`; a
    /// camera-frame point `p` is at pixel `(cx - f p.y / p.x, cy - f p.z / p.x)`.
    pub pinhole: [f32; 3],
}

impl Motion {
    /// A drone at rest at the origin, its camera level and looking along `x`, no altitude limits,
    /// straight ahead preferred, a 90 degree pinhole camera of `width x height` pixels.
    pub fn resting(width: usize, height: usize) -> Motion {
        Motion {
            position: [0.0; 3],
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            velocity: [0.0; 3],
            preferred: [1.0, 0.0, 0.0],
            goal: None,
            vertical: true,
            hold_altitude: 0.0,
            ceiling: f32::INFINITY,
            floor: f32::NEG_INFINITY,
            pinhole: [width as f32 / 2.0, width as f32 / 2.0, height as f32 / 2.0],
        }
    }
}

/// The near distance of nothing in the corridor (m).
pub const FAR: f32 = 255.0;

/// Planner geometry and rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    pub rows: usize,
    pub cols: usize,
    /// Section width and height as fractions of the image.
    pub section_width: f32,
    pub section_height: f32,
    pub rule: Rule,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            rows: 17,
            cols: 17,
            section_width: 628.0 / 1280.0,
            section_height: 252.0 / 720.0,
            rule: Rule::MaxSum(MaxSum {}),
        }
    }
}

/// The planner's choice for one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub row: usize,
    pub col: usize,
    /// Centre of the chosen section in continuous pixel coordinates (the primitives rule: the
    /// pixel its velocity points at, clamped to the image).
    pub u: f32,
    pub v: f32,
    /// The chosen section's score: its pixel sum (MaxSum) or its threat share (Threat).
    pub score: f64,
    /// The chosen section is the centre one: keep flying towards the goal.
    pub centre: bool,
    /// Perez's rule found no safe section, or the clearance rule no open one: hover and yaw.
    pub hover: bool,
    /// The clearance rule: the chosen section's near distance (m). The primitives rule: the
    /// length of the chosen primitive's free path (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near: Option<f32>,
    /// The primitives rule: the velocity command to fly (world frame, m/s; zero when it stops).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f32; 3]>,
}

/// A planner with its reusable integral-image and percentile buffers.
#[derive(Clone, Debug, Default)]
pub struct Planner {
    pub config: PlannerConfig,
    integral: Vec<f64>,
    scratch: Vec<f32>,
    /// The clearance rule's points of one image: each pixel's point in the camera frame and its
    /// squared distance (see [`Planner::points_of`]).
    points: Vec<[f32; 4]>,
    /// The primitives rule's memory of the flight's recent frames, newest first.
    memory: Vec<rules::primitives::Snapshot>,
    /// The primitives rule's occupied voxels of the flight's recent frames.
    voxels: rules::primitives::Voxels,
    /// The primitives rule's map of the flight and its way to the goal.
    guide: rules::guide::Guide,
    /// The heading the primitives rule flew at its last decision (rad), if it flew.
    kept: Option<f32>,
}

/// Markers in a point's fourth value (a squared distance, never negative otherwise).
const NAN_PIXEL: f32 = -1.0;
const NO_RETURN: f32 = -2.0;

/// Rectangle of one section in pixels: `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SectionRect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl PlannerConfig {
    /// Pixel rectangle of section `(row, col)` in a `width` x `height` image.
    pub fn section(&self, row: usize, col: usize, width: usize, height: usize) -> SectionRect {
        let sw = ((self.section_width * width as f32).round() as usize).clamp(1, width);
        let sh = ((self.section_height * height as f32).round() as usize).clamp(1, height);
        let x0 = offset(col, self.cols, width - sw);
        let y0 = offset(row, self.rows, height - sh);
        SectionRect {
            x0,
            y0,
            x1: x0 + sw,
            y1: y0 + sh,
        }
    }
}

impl PlannerConfig {
    /// The decision for section `(row, col)` chosen by someone other than the planner (an agent
    /// that picks sections itself): its centre pixel, whether it is the centre section, no score and
    /// no hover. `None` if the section is outside the grid.
    pub fn decision(
        &self,
        row: usize,
        col: usize,
        width: usize,
        height: usize,
    ) -> Option<Decision> {
        if row >= self.rows || col >= self.cols || width == 0 || height == 0 {
            return None;
        }
        Some(self.scored(row, col, width, height, 0.0, false))
    }
}

impl PlannerConfig {
    /// The decision for section `(row, col)` chosen by a rule with `score` (and `hover`): its
    /// centre pixel, whether it is the centre section, no near distance.
    pub fn scored(
        &self,
        row: usize,
        col: usize,
        width: usize,
        height: usize,
        score: f64,
        hover: bool,
    ) -> Decision {
        let r = self.section(row, col, width, height);
        Decision {
            row,
            col,
            u: (r.x0 + r.x1) as f32 * 0.5,
            v: (r.y0 + r.y1) as f32 * 0.5,
            score,
            centre: row == self.rows / 2 && col == self.cols / 2,
            hover,
            near: None,
            velocity: None,
        }
    }
}

/// Each section's entry of a [`View`] for flying straight ahead: cost the squared grid distance from
/// the centre section, direction the ray of its centre pixel.
pub fn straight_ahead(
    cfg: &PlannerConfig,
    width: usize,
    height: usize,
    rays: &[[f32; 3]],
) -> Vec<SectionEntry> {
    let (cr, cc) = (cfg.rows / 2, cfg.cols / 2);
    let mut out = Vec::with_capacity(cfg.rows * cfg.cols);
    for row in 0..cfg.rows {
        for col in 0..cfg.cols {
            let r = cfg.section(row, col, width, height);
            let (x, y) = ((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2);
            let [a, b, c] = rays[y.min(height - 1) * width + x.min(width - 1)];
            let n = (a * a + b * b + c * c).sqrt();
            let cost = (row.abs_diff(cr).pow(2) + col.abs_diff(cc).pow(2)) as f32;
            out.push((cost, [a / n, b / n, c / n]));
        }
    }
    out
}

fn offset(i: usize, n: usize, span: usize) -> usize {
    if n <= 1 {
        span / 2
    } else {
        ((i * span) as f64 / (n - 1) as f64).round() as usize
    }
}

impl Planner {
    pub fn new(config: PlannerConfig) -> Self {
        Planner {
            config,
            integral: Vec::new(),
            scratch: Vec::new(),
            points: Vec::new(),
            memory: Vec::new(),
            voxels: Default::default(),
            guide: Default::default(),
            kept: None,
        }
    }

    /// A new flight starts: forget the frames of the last one (the primitives rule's memory), so
    /// that a flight never depends on the flight flown before it.
    pub fn begin_flight(&mut self) {
        self.memory.clear();
        self.voxels.clear();
        self.guide.clear();
        self.kept = None;
    }

    /// The direction the primitives rule's guide preferred at its last decision (a unit
    /// horizontal vector), if it knew a way to the goal ([`rules::guide`]).
    pub fn guided(&self) -> Option<[f32; 3]> {
        self.guide.last()
    }

    /// Put `image` (seen with `motion`) first in the memory, keeping at most `keep` frames (the
    /// oldest frame's buffers are reused).
    fn remember(
        &mut self,
        image: &[f32],
        width: usize,
        height: usize,
        motion: &Motion,
        keep: usize,
    ) {
        let mut s = if self.memory.len() >= keep {
            self.memory.pop().unwrap_or_default()
        } else {
            Default::default()
        };
        self.memory.truncate(keep.saturating_sub(1));
        s.fill(image, width, height, motion);
        self.memory.insert(0, s);
        self.voxels.insert(image, width, height, motion);
    }

    /// The near distance of section `r` along unit direction `dir`: the `q` quantile of the
    /// along-`dir` distances of the section's pixels whose points lie within `radius` of the line
    /// through the camera along `dir` and ahead of it; [`FAR`] when none does. NaN pixels read as
    /// 0 m (nearest); non-finite depths (the sky) lie outside every corridor.
    pub fn corridor_near(
        &mut self,
        image: &[f32],
        width: usize,
        r: SectionRect,
        rays: &[[f32; 3]],
        dir: [f32; 3],
        (q, radius): (f32, f32),
    ) -> f32 {
        self.points_of(image, rays);
        self.corridor_near_points(width, r, dir, (q, radius))
    }

    /// Every pixel's point (`z` times its ray) and squared distance, computed once per image for
    /// all the sections [`Planner::decide_toward`] looks at; a NaN pixel and a pixel with no return
    /// are marked in the fourth value.
    fn points_of(&mut self, image: &[f32], rays: &[[f32; 3]]) {
        self.points.clear();
        self.points.extend(image.iter().zip(rays).map(|(&z, ray)| {
            if z.is_nan() {
                [0.0, 0.0, 0.0, NAN_PIXEL]
            } else if !z.is_finite() {
                [0.0, 0.0, 0.0, NO_RETURN]
            } else {
                let p = [z * ray[0], z * ray[1], z * ray[2]];
                [p[0], p[1], p[2], p[0] * p[0] + p[1] * p[1] + p[2] * p[2]]
            }
        }));
    }

    /// [`Planner::corridor_near`] over the points of [`Planner::points_of`] (the same arithmetic,
    /// term for term, so the same distances to the last bit).
    fn corridor_near_points(
        &mut self,
        width: usize,
        r: SectionRect,
        dir: [f32; 3],
        (q, radius): (f32, f32),
    ) -> f32 {
        self.scratch.clear();
        let r2 = radius * radius;
        for y in r.y0..r.y1 {
            for p in &self.points[y * width + r.x0..y * width + r.x1] {
                if p[3] < 0.0 {
                    if p[3] == NAN_PIXEL {
                        self.scratch.push(0.0);
                    }
                    continue;
                }
                let along = p[0] * dir[0] + p[1] * dir[1] + p[2] * dir[2];
                let lateral2 = p[3] - along * along;
                if along > 0.0 && lateral2 < r2 {
                    self.scratch.push(along);
                }
            }
        }
        if self.scratch.is_empty() {
            return FAR;
        }
        let k = ((q.clamp(0.0, 1.0) * (self.scratch.len() - 1) as f32) as usize)
            .min(self.scratch.len() - 1);
        self.scratch
            .select_nth_unstable_by(k, f32::total_cmp)
            .1
            .min(FAR)
    }

    /// Every section's near distance in `image` (row-major sections) along the ray through the
    /// section's centre, with the clearance rule's percentile and corridor radius (`c`): what the
    /// rule reads of a frame, without a flight's state. The input of [`section_near_error`].
    ///
    /// # Panics
    /// If `image` or `rays` do not have `width * height` entries.
    pub fn section_nears(
        &mut self,
        image: &[f32],
        width: usize,
        height: usize,
        rays: &[[f32; 3]],
        c: &Clearance,
    ) -> Vec<f32> {
        assert!(image.len() == width * height && rays.len() == width * height);
        let cfg = self.config;
        self.points_of(image, rays);
        let mut out = Vec::with_capacity(cfg.rows * cfg.cols);
        for row in 0..cfg.rows {
            for col in 0..cfg.cols {
                let r = cfg.section(row, col, width, height);
                let ray = rays[(r.y0 + r.y1) / 2 * width + (r.x0 + r.x1) / 2];
                let n = (ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]).sqrt();
                let dir = [ray[0] / n, ray[1] / n, ray[2] / n];
                out.push(self.corridor_near_points(
                    width,
                    r,
                    dir,
                    (c.percentile, c.radius + c.margin),
                ));
            }
        }
        out
    }

    /// Build the integral image of `f(pixel)`; non-finite pixels count as 0 (nearest).
    fn integrate(&mut self, image: &[f32], width: usize, height: usize, f: impl Fn(f32) -> f64) {
        let stride = width + 1;
        self.integral.clear();
        self.integral.resize(stride * (height + 1), 0.0);
        for y in 0..height {
            let mut row_sum = 0.0;
            for x in 0..width {
                let p = image[y * width + x];
                row_sum += if p.is_finite() { f(p) } else { f(0.0) };
                self.integral[(y + 1) * stride + x + 1] =
                    self.integral[y * stride + x + 1] + row_sum;
            }
        }
    }

    fn rect_sum(&self, r: SectionRect, width: usize) -> f64 {
        let s = width + 1;
        let i = &self.integral;
        i[r.y1 * s + r.x1] - i[r.y0 * s + r.x1] - i[r.y1 * s + r.x0] + i[r.y0 * s + r.x0]
    }

    /// The section with the best score of the current integral image: each section's score is
    /// `score(sum, rect)` of its pixel sum, the highest wins (the lowest when `lower`), ties to
    /// the section nearest the centre, then the upper, then the left one. `(score, row, col)`.
    fn best_section(
        &self,
        width: usize,
        height: usize,
        score: impl Fn(f64, SectionRect) -> f64,
        lower: bool,
    ) -> (f64, usize, usize) {
        let cfg = self.config;
        let (cr, cc) = (cfg.rows / 2, cfg.cols / 2);
        let mut best: Option<(f64, usize, usize, usize)> = None; // (score, dist2, row, col)
        for row in 0..cfg.rows {
            for col in 0..cfg.cols {
                let r = cfg.section(row, col, width, height);
                let s = score(self.rect_sum(r, width), r);
                let d2 = row.abs_diff(cr).pow(2) + col.abs_diff(cc).pow(2);
                let better = match best {
                    None => true,
                    Some((bs, bd, _, _)) => {
                        let strictly = if lower { s < bs } else { s > bs };
                        strictly || (s == bs && d2 < bd)
                    }
                };
                if better {
                    best = Some((s, d2, row, col));
                }
            }
        }
        let (s, _, row, col) = best.expect("at least one section");
        (s, row, col)
    }

    /// Choose a section of a `width` x `height` image (row-major) with the configured rule.
    ///
    /// # Panics
    /// If `image.len() != width * height` or the image is empty.
    ///
    /// The clearance rule, asked without a [`View`], takes a 90 degree pinhole camera, each
    /// section's direction its centre pixel's ray, and prefers the sections nearest the image
    /// centre (straight ahead).
    pub fn decide(&mut self, image: &[f32], width: usize, height: usize) -> Decision {
        self.decide_frame(&Frame {
            image,
            width,
            height,
            toward: None,
            motion: None,
        })
    }

    /// Choose a section with the configured rule, giving a goal-directed rule (the clearance
    /// rule) the camera's `view` of the sections and the `cruise` speed (m/s); the other rules
    /// ignore both and decide as [`Planner::decide`].
    ///
    /// # Panics
    /// If `image.len() != width * height`, the image is empty, or (for the clearance rule) `view`
    /// does not have one ray per pixel and one entry per section.
    pub fn decide_toward(
        &mut self,
        image: &[f32],
        width: usize,
        height: usize,
        view: &View,
        cruise: f32,
    ) -> Decision {
        self.decide_frame(&Frame {
            image,
            width,
            height,
            toward: Some((view, cruise)),
            motion: None,
        })
    }

    /// [`Planner::decide_toward`] with the flight's [`Motion`] as well, which a rule that plans
    /// motion (the primitives rule) needs; the other rules ignore it.
    ///
    /// # Panics
    /// As [`Planner::decide_toward`].
    pub fn decide_moving(
        &mut self,
        image: &[f32],
        width: usize,
        height: usize,
        (view, cruise): (&View, f32),
        motion: &Motion,
    ) -> Decision {
        self.decide_frame(&Frame {
            image,
            width,
            height,
            toward: Some((view, cruise)),
            motion: Some(motion),
        })
    }

    fn decide_frame(&mut self, frame: &Frame) -> Decision {
        assert!(
            frame.width > 0 && frame.height > 0 && frame.image.len() == frame.width * frame.height
        );
        let rule = self.config.rule;
        rule.decide(self, frame)
    }
}

/// The section-level error of a depth estimate (m): the mean absolute difference, over every
/// section, between its near distance in `estimate` and in `truth` ([`Planner::section_nears`]),
/// both metric. The open-loop number nearest to what the clearance rule reads.
pub fn section_near_error(
    planner: &mut Planner,
    (estimate, truth): (&[f32], &[f32]),
    width: usize,
    height: usize,
    rays: &[[f32; 3]],
    c: &Clearance,
) -> f64 {
    let e = planner.section_nears(estimate, width, height, rays, c);
    let t = planner.section_nears(truth, width, height, rays, c);
    let sum: f64 = e.iter().zip(&t).map(|(a, b)| (a - b).abs() as f64).sum();
    sum / e.len() as f64
}

/// The planner-level agreement of a depth estimate on one frame: whether the planner's rule,
/// deciding on `estimate`, picks the section it picks on `truth` (both in the rule's units), as
/// [`Planner::decide_toward`] with `view` and `cruise` (m/s) decides (only the clearance rule
/// reads them; for a test frame, [`View::pinhole_rays`] and [`straight_ahead`] with the suite's
/// cruise speed). Over a test split, the share of frames that agree is the open-loop number
/// nearest to what a flight's planner does with the estimate.
pub fn same_section(
    planner: &mut Planner,
    (estimate, truth): (&[f32], &[f32]),
    width: usize,
    height: usize,
    (view, cruise): (&View, f32),
) -> bool {
    let e = planner.decide_toward(estimate, width, height, view, cruise);
    let t = planner.decide_toward(truth, width, height, view, cruise);
    (e.row, e.col) == (t.row, t.col)
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 256;
    const H: usize = 256;

    fn image(f: impl Fn(usize, usize) -> f32) -> Vec<f32> {
        (0..W * H).map(|i| f(i % W, i / W)).collect()
    }

    #[test]
    fn a_chosen_section_gives_the_decision_the_planner_would_give() {
        let c = PlannerConfig::default();
        let mut p = Planner::new(c);
        // Far only in section (3, 12)'s own pixels beyond its neighbours: the planner picks it.
        let r = c.section(3, 12, W, H);
        let img = image(|x, y| {
            if x >= r.x0 && x < r.x1 && y >= r.y0 && y < r.y1 {
                10.0
            } else {
                1.0
            }
        });
        let d = p.decide(&img, W, H);
        let mine = c.decision(d.row, d.col, W, H).unwrap();
        assert_eq!((mine.u, mine.v, mine.centre), (d.u, d.v, d.centre));
        assert!(c.decision(8, 8, W, H).unwrap().centre);
        assert!(c.decision(17, 0, W, H).is_none());
    }

    #[test]
    fn sections_span_the_image_and_overlap() {
        let c = PlannerConfig::default();
        let first = c.section(0, 0, W, H);
        let last = c.section(16, 16, W, H);
        assert_eq!((first.x0, first.y0), (0, 0));
        assert_eq!((last.x1, last.y1), (W, H));
        assert_eq!(first.x1 - first.x0, 126); // 49.06 % of 256
        assert_eq!(first.y1 - first.y0, 90); // 35 % of 256
        let next = c.section(0, 1, W, H);
        assert!(next.x0 < first.x1, "neighbouring sections overlap");
        let centre = c.section(8, 8, W, H);
        assert_eq!((centre.x0 + centre.x1) / 2, W / 2);
    }

    #[test]
    fn integral_sums_match_brute_force() {
        let img = image(|x, y| ((x * 7 + y * 13) % 23) as f32 * 0.5);
        let mut p = Planner::new(PlannerConfig::default());
        p.integrate(&img, W, H, |v| v as f64);
        for (row, col) in [(0, 0), (3, 11), (16, 16), (8, 8)] {
            let r = p.config.section(row, col, W, H);
            let mut brute = 0.0;
            for y in r.y0..r.y1 {
                for x in r.x0..r.x1 {
                    brute += img[y * W + x] as f64;
                }
            }
            assert_eq!(p.rect_sum(r, W), brute);
        }
    }

    #[test]
    fn uniform_image_keeps_flying_to_the_goal() {
        let mut p = Planner::new(PlannerConfig::default());
        let d = p.decide(&vec![255.0; W * H], W, H);
        assert!(d.centre && !d.hover);
        assert_eq!((d.u, d.v), (128.0, 128.0));
    }

    #[test]
    fn obstacle_on_the_left_sends_the_drone_right() {
        let img = image(|x, _| if x < 150 { 3.0 } else { 200.0 });
        let d = Planner::new(PlannerConfig::default()).decide(&img, W, H);
        assert_eq!(d.col, 16, "{d:?}");
        assert_eq!(d.row, 8, "vertical tie goes to the centre row");
        assert!(d.u > 128.0);
    }

    #[test]
    fn wall_ahead_with_a_gap_above_right_picks_the_gap() {
        // Near wall everywhere except a far window in the upper right.
        let img = image(|x, y| if x > 180 && y < 60 { 255.0 } else { 4.0 });
        let d = Planner::new(PlannerConfig::default()).decide(&img, W, H);
        assert_eq!((d.row, d.col), (0, 16), "{d:?}");
    }

    #[test]
    fn thin_pole_in_the_centre_is_avoided() {
        // A 6 px pole 3 m away, just left of centre, in front of an open 255 m background.
        let img = image(|x, _| if (118..124).contains(&x) { 3.0 } else { 255.0 });
        let d = Planner::new(PlannerConfig::default()).decide(&img, W, H);
        assert!(!d.centre, "{d:?}");
        let r = PlannerConfig::default().section(d.row, d.col, W, H);
        assert!(
            r.x1 <= 118 || r.x0 >= 124,
            "chosen section still contains the pole: {r:?}"
        );
    }

    #[test]
    fn threat_rule_picks_least_threat_and_hovers_when_blocked() {
        let cfg = PlannerConfig {
            rule: Rule::Threat(Threat {
                threshold: 5.0,
                max_share: 0.15,
            }),
            ..Default::default()
        };
        let img = image(|x, _| if x < 100 { 2.0 } else { 50.0 });
        let d = Planner::new(cfg).decide(&img, W, H);
        assert!(!d.hover && d.score == 0.0 && d.u > 128.0, "{d:?}");
        let blocked = vec![1.0; W * H];
        let d = Planner::new(cfg).decide(&blocked, W, H);
        assert!(d.hover && d.score == 1.0);
    }

    /// The constants of the crate doc (no latency).
    fn clearance() -> Clearance {
        Clearance {
            percentile: 0.05,
            deceleration: 9.81 * 35f32.to_radians().tan(),
            velocity_gain: 2.5,
            reaction: 0.1 + 35f32.to_radians() / 4.0,
            radius: 0.5f32.hypot(0.5) / 2.0,
            margin: 1.0,
            min_speed: 0.5,
            lookahead: std::f32::consts::FRAC_PI_2 / 1.5,
        }
    }

    fn clearance_planner() -> Planner {
        Planner::new(PlannerConfig {
            rule: Rule::Clearance(clearance()),
            ..Default::default()
        })
    }

    #[test]
    fn clearance_constants_give_the_documented_distances() {
        let c = clearance();
        assert!((c.deceleration - 6.869).abs() < 1e-3);
        // Below v_s = 2.748 m/s: v t + v / k; above: v t + (v^2 - v_s^2) / (2a) + v_s / k.
        let t = c.reaction;
        assert!((c.stopping_distance(1.0) - (t + 0.4)).abs() < 1e-5);
        for (v, d) in [(3.0, 1.963), (5.0, 3.633), (8.0, 7.230)] {
            assert!(
                (c.stopping_distance(v) - d).abs() < 2e-3,
                "{v}: {}",
                c.stopping_distance(v)
            );
        }
        // Continuous at v_s.
        let vs = c.deceleration / c.velocity_gain;
        assert!((c.stopping_distance(vs - 1e-4) - c.stopping_distance(vs + 1e-4)).abs() < 1e-3);
        // speed_for inverts required(), capped at the cruise speed, 0 when nothing fits.
        for v in [0.5, 2.0, 2.7, 2.8, 4.5, 7.9] {
            assert!((c.speed_for(c.required(v), 10.0) - v).abs() < 1e-3, "{v}");
        }
        assert_eq!(c.speed_for(100.0, 5.0), 5.0);
        assert_eq!(c.speed_for(c.radius + c.margin, 5.0), 0.0);
        assert_eq!(c.speed_for(f32::NAN, 5.0), 0.0);
        assert!(c.is_open(1.7) && !c.is_open(1.65), "{}", c.required(0.5));
        assert!((c.clear(5.0) - 10.2).abs() < 0.05, "{}", c.clear(5.0));
    }

    /// A 90 degree pinhole view: each section's direction its centre ray, its cost `cost(r, c)`.
    fn view_with(cost: impl Fn(usize, usize) -> f32) -> (Vec<[f32; 3]>, Vec<SectionEntry>) {
        let cfg = PlannerConfig::default();
        let rays = View::pinhole_rays(W, H);
        let mut sections = straight_ahead(&cfg, W, H, &rays);
        for (i, s) in sections.iter_mut().enumerate() {
            s.0 = cost(i / cfg.cols, i % cfg.cols);
        }
        (rays, sections)
    }

    fn decide(
        p: &mut Planner,
        img: &[f32],
        cost: impl Fn(usize, usize) -> f32,
        cruise: f32,
    ) -> Decision {
        let (rays, sections) = view_with(cost);
        let view = View {
            rays: &rays,
            sections: &sections,
        };
        p.decide_toward(img, W, H, &view, cruise)
    }

    fn ahead(r: usize, c: usize) -> f32 {
        (r.abs_diff(8).pow(2) + c.abs_diff(8).pow(2)) as f32
    }

    #[test]
    fn the_corridor_holds_what_the_drone_would_meet_and_nothing_beside_it() {
        let mut p = clearance_planner();
        let rays = View::pinhole_rays(W, H);
        let whole = SectionRect {
            x0: 0,
            y0: 0,
            x1: W,
            y1: H,
        };
        let (q, radius) = (0.05, 1.35);
        let straight = [1.0, 0.0, 0.0];
        // A wall 5 m ahead filling the view: the corridor's points are 5 m along.
        let wall = vec![5.0; W * H];
        assert_eq!(
            p.corridor_near(&wall, W, whole, &rays, straight, (q, radius)),
            5.0
        );
        // A pole 6 px wide, 3 m ahead, in open sky: a handful of pixels, and still the near
        // distance (the fx = 128 px pole is 0.14 m wide at 3 m, well inside the corridor).
        let pole = image(|x, _| {
            if (126..132).contains(&x) {
                3.0
            } else {
                f32::INFINITY
            }
        });
        assert_eq!(
            p.corridor_near(&pole, W, whole, &rays, straight, (q, radius)),
            3.0
        );
        // The same pole 2 m to the side (u = 128 - 128 * 2 / 3 = 43): outside the 1.35 m corridor.
        let beside = image(|x, _| {
            if (40..46).contains(&x) {
                3.0
            } else {
                f32::INFINITY
            }
        });
        assert_eq!(
            p.corridor_near(&beside, W, whole, &rays, straight, (q, radius)),
            FAR
        );
        // ... but inside the corridor of a direction towards it.
        let n = (1.0f32 + (2.0 / 3.0) * (2.0 / 3.0)).sqrt();
        let towards = [1.0 / n, (2.0 / 3.0) / n, 0.0];
        let near = p.corridor_near(&beside, W, whole, &rays, towards, (q, radius));
        assert!((near - 3.0 * n).abs() < 0.2, "{near}");
        // Level flight 3 m above flat ground: the ground (lateral 3 m) never enters the corridor.
        let ground = image(|_, y| {
            let down = (y as f32 + 0.5 - 128.0) / 128.0;
            if down > 0.0 {
                3.0 / down
            } else {
                f32::INFINITY
            }
        });
        assert_eq!(
            p.corridor_near(&ground, W, whole, &rays, straight, (q, radius)),
            FAR
        );
        // NaN reads as nearest.
        let nan = vec![f32::NAN; W * H];
        assert_eq!(
            p.corridor_near(&nan, W, whole, &rays, straight, (q, radius)),
            0.0
        );
    }

    #[test]
    fn clearance_flies_at_the_goal_when_its_sections_are_open() {
        let mut p = clearance_planner();
        // Open sky ahead: the goal's section (here left of centre, col 4) wins.
        let goal_col = 4usize;
        let d = decide(
            &mut p,
            &vec![255.0; W * H],
            |r, c| (r.abs_diff(8) + c.abs_diff(goal_col)) as f32,
            5.0,
        );
        assert_eq!((d.row, d.col, d.hover), (8, goal_col, false), "{d:?}");
        assert_eq!(d.near, Some(FAR));
    }

    #[test]
    fn clearance_steps_around_a_wall_towards_the_goal_side_and_hovers_when_boxed_in() {
        let mut p = clearance_planner();
        // A wall 3 m away covers the left half; the right half is open at 40 m. Straight ahead is
        // not clear at 5 m/s (10.2 m needed): the chosen direction's corridor misses the wall.
        let img = image(|x, _| if x < 128 { 3.0 } else { 40.0 });
        let d = decide(&mut p, &img, ahead, 5.0);
        assert!(!d.hover && d.col > 8, "{d:?}");
        assert!(d.near.unwrap() >= 10.2, "{d:?}");
        // At 0.5 m/s (2.2 m needed) straight ahead is clear.
        let d = decide(&mut p, &img, ahead, 0.5);
        assert_eq!((d.row, d.col), (8, 8));
        assert!((d.near.unwrap() - 3.0).abs() < 0.01, "{d:?}");
        // Boxed in: a wall at 1 m everywhere. Hover, the decision the cheapest section.
        let d = decide(&mut p, &vec![1.0; W * H], ahead, 5.0);
        assert!(
            d.hover && d.centre && (d.near.unwrap() - 1.0).abs() < 0.01,
            "{d:?}"
        );
        // Ruled-out sections (infinite cost) are never chosen, even when clear.
        let d = decide(
            &mut p,
            &vec![255.0; W * H],
            |r, c| if c < 16 { f32::INFINITY } else { r as f32 },
            5.0,
        );
        assert_eq!((d.row, d.col), (0, 16));
        // A thin pole 4 m ahead: straight ahead is open but not clear; the rule steps aside to a
        // direction whose corridor misses it (more than asin(1.35 / 4) = 20 degrees off).
        let pole = image(|x, _| {
            if (126..130).contains(&x) {
                4.0
            } else {
                f32::INFINITY
            }
        });
        let d = decide(&mut p, &pole, ahead, 5.0);
        assert!(!d.hover && d.col != 8 && d.near.unwrap() >= 10.2, "{d:?}");
        // Without a view, `decide` flies straight ahead when it can.
        let d = p.decide(&vec![255.0; W * H], W, H);
        assert!(d.centre && !d.hover);
    }

    #[test]
    fn nan_pixels_count_as_near() {
        let img = image(|x, _| if x < 128 { f32::NAN } else { 10.0 });
        let d = Planner::new(PlannerConfig::default()).decide(&img, W, H);
        assert!(d.u > 128.0);
    }

    /// Agreement on crafted images, per rule. Under max-sum an estimate that keeps the far side
    /// where it is agrees however wrong its values, and one that moves it does not. A pole 6 m
    /// ahead of an open 60 m background is no threat at Perez's 5 m (agrees with the open view)
    /// but closes the clearance rule's central corridors at 5 m/s (disagrees); at 2 m it is a
    /// threat too.
    #[test]
    fn planner_agreement_counts_the_same_chosen_section() {
        let rays = View::pinhole_rays(W, H);
        let sections = straight_ahead(&PlannerConfig::default(), W, H, &rays);
        let view = View {
            rays: &rays,
            sections: &sections,
        };
        let v = (&view, 5.0);
        let truth = image(|x, _| if x < 100 { 3.0 } else { 60.0 });
        let scaled: Vec<f32> = truth.iter().map(|v| v * 0.5 + 1.0).collect();
        let flipped = image(|x, _| if x >= W - 100 { 3.0 } else { 60.0 });
        let mut max_sum = Planner::new(PlannerConfig::default());
        assert!(same_section(&mut max_sum, (&truth, &truth), W, H, v));
        assert!(same_section(&mut max_sum, (&scaled, &truth), W, H, v));
        assert!(!same_section(&mut max_sum, (&flipped, &truth), W, H, v));
        let pole_at = |d: f32| {
            image(|x, _| {
                if (W / 2 - 3..W / 2 + 3).contains(&x) {
                    d
                } else {
                    60.0
                }
            })
        };
        let open = vec![60.0f32; W * H];
        let mut threat = Planner::new(PlannerConfig {
            rule: Rule::Threat(Threat {
                threshold: 5.0,
                max_share: 0.15,
            }),
            ..Default::default()
        });
        let mut clearance = clearance_planner();
        assert!(same_section(&mut threat, (&open, &pole_at(6.0)), W, H, v));
        assert!(!same_section(
            &mut clearance,
            (&open, &pole_at(6.0)),
            W,
            H,
            v
        ));
        assert!(same_section(
            &mut clearance,
            (&pole_at(6.0), &pole_at(6.0)),
            W,
            H,
            v
        ));
        assert!(!same_section(&mut threat, (&open, &pole_at(2.0)), W, H, v));
    }

    /// The section error on crafted images: zero for the truth itself, symmetric, and for a
    /// fronto-parallel wall seen as sky every section is off by its near distance to FAR. The
    /// central section of a wall at planar depth 10 m is 10 m away along its (forward) ray.
    #[test]
    fn the_section_error_measures_what_the_clearance_rule_reads() {
        let rays = View::pinhole_rays(W, H);
        let c = clearance();
        let mut p = clearance_planner();
        let wall = vec![10.0f32; W * H];
        let sky = vec![f32::INFINITY; W * H];
        let nears = p.section_nears(&wall, W, H, &rays, &c);
        assert_eq!(nears.len(), 17 * 17);
        let centre = nears[8 * 17 + 8];
        assert!((9.9..=10.1).contains(&centre), "{centre}");
        // Off-centre sections look at the wall obliquely: farther along their rays.
        assert!(nears[0] > centre);
        let e =
            |a: &[f32], b: &[f32], p: &mut Planner| section_near_error(p, (a, b), W, H, &rays, &c);
        assert_eq!(e(&wall, &wall, &mut p), 0.0);
        let mean_gap: f64 =
            nears.iter().map(|n| (FAR - n) as f64).sum::<f64>() / nears.len() as f64;
        assert!((e(&sky, &wall, &mut p) - mean_gap).abs() < 1e-9);
        assert_eq!(e(&sky, &wall, &mut p), e(&wall, &sky, &mut p));
        // A pole of 3 m in the middle closes the central sections only.
        let mut pole = wall.clone();
        for y in 0..H {
            for x in W / 2 - 2..W / 2 + 2 {
                pole[y * W + x] = 3.0;
            }
        }
        let with_pole = p.section_nears(&pole, W, H, &rays, &c);
        assert!(with_pole[8 * 17 + 8] < 3.1, "{}", with_pole[8 * 17 + 8]);
        assert_eq!(with_pole[8 * 17], nears[8 * 17]);
        assert!(e(&pole, &wall, &mut p) > 0.0);
    }
}
