//! # simrun-planner
//!
//! The overlapped-section planner of Perez et al. (2018), as used by Shimada et al. (2023): the depth
//! image is split into 17 x 17 overlapping sections, each 49.0625 % of the image wide and 35 % high
//! (628 x 252 px of Perez's 1280 x 720 images), with centres evenly spaced from `(w/2, h/2)` to
//! `(W - w/2, H - h/2)`. Section sums come from one integral image per frame.
//!
//! Two rules pick a section ([`Rule`]):
//! - [`Rule::MaxSum`] (the paper's, the default): the section with the largest total pixel value, i.e. the
//!   farthest free direction;
//! - [`Rule::Threat`] (Perez's): the section with the smallest share of "threat" pixels (nearer than a
//!   threshold); when even the best section has at least `max_share` (15 %) threat pixels the drone
//!   hovers and yaws.
//!
//! Ties go to the section nearest the image centre (then the upper, then the left one), so decisions are
//! deterministic. The planner reads a depth-like image (larger = farther, in whatever unit the depth
//! method produces: metres or the learned methods' relative 0-255) and knows nothing about cameras,
//! physics, depth methods or the harness: it returns the chosen section and its centre pixel.

use serde::{Deserialize, Serialize};

/// How a section is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "rule")]
pub enum Rule {
    /// Largest total pixel value (Shimada et al.).
    MaxSum,
    /// Smallest share of pixels below `threshold`; hover when the best share is `>= max_share` (Perez).
    Threat { threshold: f32, max_share: f32 },
}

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
            rule: Rule::MaxSum,
        }
    }
}

/// The planner's choice for one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub row: usize,
    pub col: usize,
    /// Centre of the chosen section in continuous pixel coordinates.
    pub u: f32,
    pub v: f32,
    /// The chosen section's score: its pixel sum (MaxSum) or its threat share (Threat).
    pub score: f64,
    /// The chosen section is the centre one: keep flying towards the goal.
    pub centre: bool,
    /// Perez's rule found no safe section: hover and yaw.
    pub hover: bool,
}

/// A planner with its reusable integral-image buffer.
#[derive(Clone, Debug, Default)]
pub struct Planner {
    pub config: PlannerConfig,
    integral: Vec<f64>,
}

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
        let r = self.section(row, col, width, height);
        Some(Decision {
            row,
            col,
            u: (r.x0 + r.x1) as f32 * 0.5,
            v: (r.y0 + r.y1) as f32 * 0.5,
            score: 0.0,
            centre: row == self.rows / 2 && col == self.cols / 2,
            hover: false,
        })
    }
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
        }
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

    /// Choose a section of a `width` x `height` image (row-major).
    ///
    /// # Panics
    /// If `image.len() != width * height` or the image is empty.
    pub fn decide(&mut self, image: &[f32], width: usize, height: usize) -> Decision {
        assert!(width > 0 && height > 0 && image.len() == width * height);
        let cfg = self.config;
        match cfg.rule {
            Rule::MaxSum => self.integrate(image, width, height, |p| p as f64),
            Rule::Threat { threshold, .. } => {
                self.integrate(
                    image,
                    width,
                    height,
                    |p| if p < threshold { 1.0 } else { 0.0 },
                )
            }
        }
        let (cr, cc) = (cfg.rows / 2, cfg.cols / 2);
        let mut best: Option<(f64, usize, usize, usize)> = None; // (score, dist2, row, col)
        for row in 0..cfg.rows {
            for col in 0..cfg.cols {
                let r = cfg.section(row, col, width, height);
                let sum = self.rect_sum(r, width);
                let score = match cfg.rule {
                    Rule::MaxSum => sum,
                    Rule::Threat { .. } => sum / ((r.x1 - r.x0) * (r.y1 - r.y0)) as f64,
                };
                let d2 = row.abs_diff(cr).pow(2) + col.abs_diff(cc).pow(2);
                let better = match best {
                    None => true,
                    Some((bs, bd, _, _)) => {
                        let strictly = match cfg.rule {
                            Rule::MaxSum => score > bs,
                            Rule::Threat { .. } => score < bs,
                        };
                        strictly || (score == bs && d2 < bd)
                    }
                };
                if better {
                    best = Some((score, d2, row, col));
                }
            }
        }
        let (score, _, row, col) = best.expect("at least one section");
        let r = cfg.section(row, col, width, height);
        let hover = matches!(cfg.rule, Rule::Threat { max_share, .. } if score >= max_share as f64);
        Decision {
            row,
            col,
            u: (r.x0 + r.x1) as f32 * 0.5,
            v: (r.y0 + r.y1) as f32 * 0.5,
            score,
            centre: row == cr && col == cc,
            hover,
        }
    }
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
            rule: Rule::Threat {
                threshold: 5.0,
                max_share: 0.15,
            },
            ..Default::default()
        };
        let img = image(|x, _| if x < 100 { 2.0 } else { 50.0 });
        let d = Planner::new(cfg).decide(&img, W, H);
        assert!(!d.hover && d.score == 0.0 && d.u > 128.0, "{d:?}");
        let blocked = vec![1.0; W * H];
        let d = Planner::new(cfg).decide(&blocked, W, H);
        assert!(d.hover && d.score == 1.0);
    }

    #[test]
    fn nan_pixels_count_as_near() {
        let img = image(|x, _| if x < 128 { f32::NAN } else { 10.0 });
        let d = Planner::new(PlannerConfig::default()).decide(&img, W, H);
        assert!(d.u > 128.0);
    }
}
