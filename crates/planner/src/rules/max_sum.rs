//! The paper's rule (Shimada et al. 2023): the section with the largest total pixel value, i.e.
//! the farthest free direction.

use serde::{Deserialize, Serialize};

use super::{Frame, RuleInputs, SectionRule};
use crate::{Decision, Planner};

/// The max-sum rule. It has no parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MaxSum {}

impl SectionRule for MaxSum {
    const NAME: &'static str = "paper";
    const SUMMARY: &'static str = "the paper's rule: the section with the largest total depth";

    fn new(_: &RuleInputs) -> Self {
        MaxSum {}
    }

    fn decide(&self, planner: &mut Planner, f: &Frame) -> Decision {
        planner.integrate(f.image, f.width, f.height, |p| p as f64);
        let (score, row, col) = planner.best_section(f.width, f.height, |sum, _| sum, false);
        planner
            .config
            .scored(row, col, f.width, f.height, score, false)
    }
}
