//! A toy rule, made as any rule is (this file and one line in the list of `rules/mod.rs`), to show
//! that adding one edits nothing else: always the leftmost section of the middle row.

use serde::{Deserialize, Serialize};

use super::{Frame, RuleInputs, SectionRule};
use crate::{Decision, Planner};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Leftmost {
    /// Which row it keeps to (the middle one).
    pub row: usize,
}

impl SectionRule for Leftmost {
    const NAME: &'static str = "leftmost";
    const SUMMARY: &'static str = "a test's toy: the leftmost section of the middle row";

    fn new(_: &RuleInputs) -> Self {
        Leftmost { row: 8 }
    }

    fn decide(&self, planner: &mut Planner, f: &Frame) -> Decision {
        planner
            .config
            .scored(self.row, 0, f.width, f.height, 0.0, false)
    }
}
