//! The goal-directed clearance rule (of the vector-field-histogram family that reactive drones
//! use; it needs metric depth); see the crate doc for its corridor, its near distances and where
//! its constants come from.

use serde::{Deserialize, Serialize};

use super::{Frame, RuleInputs, SectionRule};
use crate::{Decision, Planner, PlannerConfig, View, straight_ahead};

/// The clearance rule's constants (see the crate doc for where they come from).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// A section's near distance is this quantile of its corridor's pixels (0 to 1; 0.05: the 5th
    /// percentile).
    pub percentile: f32,
    /// The largest braking deceleration the drone can hold (m/s^2).
    pub deceleration: f32,
    /// The velocity loop's gain (1/s): below `deceleration / velocity_gain` the drone brakes
    /// exponentially, with this rate.
    pub velocity_gain: f32,
    /// Time from the frame to braking (s).
    pub reaction: f32,
    /// The drone's radius (m).
    pub radius: f32,
    /// Clearance kept beyond the radius (m).
    pub margin: f32,
    /// The slowest speed worth flying (m/s): a section is open when it can be flown at this speed.
    pub min_speed: f32,
    /// How far ahead, in seconds at the cruise speed, a clear section is free beyond its stopping
    /// distance (s).
    pub lookahead: f32,
}

impl Clearance {
    /// Distance flown from the frame to a stop from speed `v` (m): `v t` during the reaction, then
    /// braking at the deceleration limit `a` down to `v_s = a / k` (the speed below which the
    /// velocity loop of gain `k` no longer saturates), then `v_s / k` of exponential braking:
    /// `v t + (v^2 - v_s^2) / (2 a) + v_s / k` above `v_s`, `v t + v / k` below.
    pub fn stopping_distance(&self, v: f32) -> f32 {
        let (a, k) = (self.deceleration, self.velocity_gain);
        let vs = a / k;
        let braking = if v > vs {
            (v * v - vs * vs) / (2.0 * a) + vs / k
        } else {
            v / k
        };
        v * self.reaction + braking
    }

    /// The near distance a section needs to be flown at speed `v`: stopping distance, radius and
    /// margin (m).
    pub fn required(&self, v: f32) -> f32 {
        self.stopping_distance(v) + self.radius + self.margin
    }

    /// The near distance of a *clear* section at cruise speed `v`: [`Clearance::required`] plus
    /// the lookahead's distance (m).
    pub fn clear(&self, v: f32) -> f32 {
        self.required(v) + v * self.lookahead
    }

    /// Whether a section with near distance `near` (m) is open.
    pub fn is_open(&self, near: f32) -> bool {
        near >= self.required(self.min_speed)
    }

    /// The fastest speed, at most `cruise`, whose [`Clearance::required`] distance is within `near`
    /// (0 when even standing still does not fit): [`Clearance::stopping_distance`] inverted.
    pub fn speed_for(&self, near: f32, cruise: f32) -> f32 {
        let room = near - self.radius - self.margin;
        if room.is_nan() || room <= 0.0 {
            return 0.0;
        }
        let (a, k, t) = (self.deceleration, self.velocity_gain, self.reaction);
        let vs = a / k;
        let v = if room <= vs * (t + 1.0 / k) {
            room / (t + 1.0 / k)
        } else {
            // v^2 / (2a) + v t + (v_s / k - v_s^2 / (2a)) = room
            let c0 = vs / k - vs * vs / (2.0 * a);
            a * (-t + (t * t + 2.0 * (room - c0) / a).sqrt())
        };
        v.min(cruise).max(0.0)
    }
}

impl SectionRule for Clearance {
    const NAME: &'static str = "clearance";
    const SUMMARY: &'static str =
        "the goal-directed clearance rule: the open section nearest the goal (needs metric depth)";
    const METRIC: bool = true;

    /// The caller's constants (the drone's physics and the method's latency).
    fn new(inputs: &RuleInputs) -> Self {
        inputs.clearance
    }

    /// The constants all follow from the physics and the latency.
    fn refreshed(self, inputs: &RuleInputs) -> Self {
        inputs.clearance
    }

    /// The sections in order of cost (ties to the one nearest the centre, then the upper, then
    /// the left), the first that is *clear* at the cruise speed (m/s: its near distance at least
    /// [`Clearance::clear`] at that speed); with none clear, the first that is open (at the
    /// slowest speed); with none open, hover, the decision the lowest-cost section. Without a
    /// view: a 90 degree pinhole camera, each section's direction its centre pixel's ray, the
    /// sections nearest the image centre preferred (straight ahead), cruise speed 0.
    ///
    /// # Panics
    /// If the view does not have one ray per pixel and one entry per section.
    fn decide(&self, planner: &mut Planner, f: &Frame) -> Decision {
        let c = *self;
        let cfg = planner.config;
        let (image, width, height) = (f.image, f.width, f.height);
        let Some((view, cruise)) = f.toward else {
            let rays = View::pinhole_rays(width, height);
            let sections = straight_ahead(&cfg, width, height, &rays);
            let view = View {
                rays: &rays,
                sections: &sections,
            };
            let frame = Frame {
                toward: Some((&view, 0.0)),
                ..*f
            };
            return self.decide(planner, &frame);
        };
        assert!(view.rays.len() == width * height && view.sections.len() == cfg.rows * cfg.cols);
        let (cr, cc) = (cfg.rows / 2, cfg.cols / 2);
        let mut order: Vec<(f32, usize, usize, usize)> = (0..cfg.rows)
            .flat_map(|row| (0..cfg.cols).map(move |col| (row, col)))
            .filter_map(|(row, col)| {
                let k = view.sections[row * cfg.cols + col].0;
                let d2 = row.abs_diff(cr).pow(2) + col.abs_diff(cc).pow(2);
                (k.is_finite()).then_some((k, d2, row, col))
            })
            .collect();
        order.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(a.1.cmp(&b.1))
                .then(a.2.cmp(&b.2))
                .then(a.3.cmp(&b.3))
        });
        let mut first: Option<(usize, usize, f32)> = None;
        let mut open: Option<(usize, usize, f32)> = None;
        let clear = c.clear(cruise);
        planner.points_of(image, view.rays);
        for &(_, _, row, col) in &order {
            let r = cfg.section(row, col, width, height);
            let dir = view.sections[row * cfg.cols + col].1;
            let near =
                planner.corridor_near_points(width, r, dir, (c.percentile, c.radius + c.margin));
            if first.is_none() {
                first = Some((row, col, near));
            }
            if near >= clear {
                return decision(cfg, row, col, near, false, width, height);
            }
            if open.is_none() && c.is_open(near) {
                open = Some((row, col, near));
            }
        }
        if let Some((row, col, near)) = open {
            return decision(cfg, row, col, near, false, width, height);
        }
        let (row, col, near) = first.unwrap_or((cr, cc, 0.0));
        decision(cfg, row, col, near, true, width, height)
    }

    fn clearance(&self) -> Option<Clearance> {
        Some(*self)
    }
}

/// The decision for section `(row, col)` of near distance `near` (its score).
fn decision(
    cfg: PlannerConfig,
    row: usize,
    col: usize,
    near: f32,
    hover: bool,
    width: usize,
    height: usize,
) -> Decision {
    Decision {
        near: Some(near),
        ..cfg.scored(row, col, width, height, near as f64, hover)
    }
}
