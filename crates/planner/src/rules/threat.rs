//! Perez et al.'s rule (2018): the section with the smallest share of *threat* pixels (nearer
//! than a threshold); when even the best section has at least `max_share` threat pixels the drone
//! hovers and yaws.

use serde::{Deserialize, Serialize};

use super::{Frame, RuleInputs, SectionRule};
use crate::{Decision, Planner};

/// The threat rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Threat {
    /// Pixels below this (in the image's units) are threats.
    pub threshold: f32,
    /// Hover when the best section's share of threats is at least this.
    pub max_share: f32,
}

impl SectionRule for Threat {
    const NAME: &'static str = "perez";
    const SUMMARY: &'static str =
        "Perez's rule: the least share of threat pixels; hover when none is safe";

    /// Perez's 15 % share at the user's threat distance.
    fn new(inputs: &RuleInputs) -> Self {
        Threat {
            threshold: inputs.threat_distance,
            max_share: 0.15,
        }
    }

    fn decide(&self, planner: &mut Planner, f: &Frame) -> Decision {
        let threshold = self.threshold;
        planner.integrate(f.image, f.width, f.height, |p| {
            if p < threshold { 1.0 } else { 0.0 }
        });
        let (score, row, col) = planner.best_section(
            f.width,
            f.height,
            |sum, r| sum / ((r.x1 - r.x0) * (r.y1 - r.y0)) as f64,
            true,
        );
        let hover = score >= self.max_share as f64;
        planner
            .config
            .scored(row, col, f.width, f.height, score, hover)
    }
}
