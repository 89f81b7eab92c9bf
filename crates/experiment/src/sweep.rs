//! Grids of runs (`simrun sweep GRID.toml`): a suite's routes flown under every combination of
//! setting overrides (a *design*) by every method of a list, one result file and one journal per
//! cell, resumable cell by cell; then the paired report of the designs and, when the grid names
//! one, the design its selection rule chooses.
//!
//! A grid file ([`Grid`]) names the suite, the methods, the reference method the others are paired
//! with, the axes (each a list of labelled overrides: planner rule, threat distance, depth units,
//! cruise speed, altitude mode, canopy, latency) and the directory of the cells. Cell `design /
//! method` is `<out>/<design>/<method>.json`, the design's label being its axis labels joined by
//! `-`. A finished cell (its result file with no journal beside it) is not flown again; a cell with
//! a journal resumes from it. Every cell flies the same routes, so every method is paired flight by
//! flight with the reference.
//!
//! The statistics of the report ([`read`]: per design and method the rates, maps pooled and per
//! map, and McNemar's discordant pairs of each method against the reference, with its z
//! `(c - b) / sqrt(b + c)`, `c` the flights only the method fails) and the selection ([`select`])
//! are here; the report itself, its Markdown and plot, is `simrun_report::sweep`'s. The statistics
//! are [`simrun_harness::stats`]'s.
//!
//! A grid's `[select]` table ([`Select`]) is a selection rule fixed before any flight: a design is
//! admissible when the reference succeeds on at least `min_success` of each map's flights and the
//! floor method fails on at least `min_floor_failure` of all flights; among admissible designs the
//! one with the largest pooled z of the target method wins, ties broken by the tie method's z, then
//! by the grid's order; or, with `targets` and `alpha` instead of `target` and `tie`, the one that
//! detects the most of the targets (one-sided paired p below `alpha`), ties broken by their summed
//! z. With no admissible design the rule says so and chooses among the designs admissible at
//! `fallback_min_success`.
//!
//! Beside it a grid may say what it counts (`outcome`: failures, or collisions as the paper does),
//! pair each cell with the same method in a reference design instead of with the reference method
//! (`reference_design`: a latency sweep against 0 ms), state claims fixed before its flights
//! (`[acceptance]`, checked in the report with its `[ladder]`'s monotonicity and resolving power),
//! and carry a calibration rule (`[closest]`: the configuration nearest the paper's Table 6 rows,
//! with the paper's rates from the methods registry). The calibration study, both ladders, the
//! latency sweep and the measuring protocol's studies are all grid files in `scenarios/`.

use crate::results::read_results;
use crate::run::Progress;
use crate::spec::{PlannerChoice, RunSpec};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use simrun_harness::{AltitudeMode, MapRun, ResultFile, Stop, Stopped, Summary, stats};
use simrun_methods::DepthUnits;
use simrun_methods::estimator::Estimator;
use std::path::{Path, PathBuf};

/// The significance level of every detection in a sweep: a rung is detected, a ladder step
/// skipped (`stop_at_first`), a selection target met and the reports' verdicts given at one-sided
/// McNemar exact p below it (a `[select]` may set its own `alpha`). One constant, so that the
/// sweep's decision to skip a rung and the report's verdict cannot drift apart.
pub const DETECT_ALPHA: f64 = 0.05;

/// A grid file. Unknown keys are errors.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub name: String,
    /// What the grid is for, in a sentence (the report's first line).
    #[serde(default)]
    pub description: String,
    /// The suite whose routes every cell flies (a name in `scenarios/` or a file).
    pub suite: String,
    /// Flights per map (default: the suite's).
    pub flights: Option<usize>,
    /// Directory of the cells' result files.
    pub out: PathBuf,
    /// The report (Markdown), with its plot beside it (`.svg`, `.png`).
    pub report: PathBuf,
    /// The methods every design is flown with: method names, or estimators with their weights
    /// (`LABEL=METHOD@WEIGHTS`), whose label names the cell.
    pub methods: Vec<String>,
    /// The method every other is paired with (one of `methods`).
    pub reference: String,
    /// Overrides every design shares.
    #[serde(default)]
    pub fixed: Overrides,
    /// The axes: every combination of one value of each is a design.
    #[serde(default)]
    pub axis: Vec<Axis>,
    pub select: Option<Select>,
    /// Methods every other is also paired with, beside the reference (z and p columns of their own):
    /// each a `methods` entry or its label (`arm-A` for `arm-A=ours@FILE`).
    #[serde(default)]
    pub also_against: Vec<String>,
    /// A ladder of known noise (see [`Ladder`]): each other method's noise-equivalent sigma.
    pub ladder: Option<Ladder>,
    /// Error types, each a ladder of magnitudes (smallest first): the report gives, per design,
    /// the smallest magnitude the protocol detects.
    #[serde(default)]
    pub detection: Vec<Detection>,
    /// A table of every cell on every map (success, collision and timeout with intervals, and the
    /// paired test against the reference on that map).
    #[serde(default)]
    pub per_map: bool,
    /// What the rates, the paired tests, the ladder and the plot count: `failure` (a collision or a
    /// timeout; the default) or `collision` (the paper's measure).
    #[serde(default)]
    pub outcome: Measure,
    /// Claims fixed with the grid, checked in the report (see [`Acceptance`]).
    pub acceptance: Option<Acceptance>,
    /// A calibration rule: which design comes closest to the paper's Table 6 (see [`Closest`]).
    pub closest: Option<Closest>,
    /// Pair each cell with the same method's cell in this design (a design's label) instead of with
    /// the reference method in its own design: for grids whose question is the designs' effect (a
    /// latency sweep against 0 ms). `reference` then only names the method whose success per map
    /// the summary shows.
    pub reference_design: Option<String>,
    /// The latency (ms) of particular methods (by `methods` entry) where the design sets none: an
    /// ONNX model's fixed latency in every cell (its measured one would differ from run to run),
    /// while the reference keeps its own (the safe-speed envelope, [`crate::envelope`]).
    #[serde(default)]
    pub method_latency_ms: std::collections::BTreeMap<String, f32>,
}

/// The prefix of a Python callable's method name (`python:NAME`, as `simrun.evaluate` names it).
/// Its cells are flown from Python (the package's `simrun.envelope`), never by [`run`]; a finished
/// one is checked as the package flies it: the plan of `depth255` (what the callable replaces once
/// the plan is checked), at 0 ms latency unless the cell sets one.
pub const PYTHON_PREFIX: &str = "python:";

/// What a grid counts against its methods (see [`Grid::outcome`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Measure {
    /// Not reaching the goal: a collision or a timeout.
    #[default]
    Failure,
    /// A collision.
    Collision,
}

impl Measure {
    /// The rate it counts in a summary.
    pub fn rate(self, s: &Summary) -> f64 {
        match self {
            Measure::Failure => s.failure_rate(),
            Measure::Collision => s.collision_rate,
        }
    }
    /// Its 95 % Wilson interval.
    pub fn ci95(self, s: &Summary) -> [f64; 2] {
        match self {
            Measure::Failure => s.failure_ci95(),
            Measure::Collision => s.collision_rate_ci95,
        }
    }
    /// The flights only the first of a pair counts, and only the second.
    pub fn discordant(self, p: &simrun_harness::Paired) -> (usize, usize) {
        match self {
            Measure::Failure => (p.fail_only_a, p.fail_only_b),
            Measure::Collision => (p.only_a, p.only_b),
        }
    }
    /// `failure` / `collision`.
    pub fn noun(self) -> &'static str {
        match self {
            Measure::Failure => "failure",
            Measure::Collision => "collision",
        }
    }
    /// `fails` / `collides`.
    pub fn verb(self) -> &'static str {
        match self {
            Measure::Failure => "fails",
            Measure::Collision => "collides",
        }
    }
    /// The report's column word: `fail` / `collision`.
    pub fn short(self) -> &'static str {
        match self {
            Measure::Failure => "fail",
            Measure::Collision => "collision",
        }
    }
}

/// A calibration rule fixed before any flight: every design, with one method chosen for each row
/// (a row may offer alternatives, each scored as its own *configuration*), scored by its distance to
/// the paper's Table 6: the mean absolute difference of the grid's outcome rate, in percentage points,
/// over the rows' cells (every map of the suite). The smallest distance wins; ties go to the earlier
/// configuration (designs in grid order, then alternatives in row order). The paper's rates are the
/// methods registry's (`simrun_methods::registry`), not written in the grid.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Closest {
    pub rows: Vec<ClosestRow>,
}

/// One row of [`Closest`]: the paper's Table 6 row of method `paper`, matched by one of `methods`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosestRow {
    pub paper: String,
    pub methods: Vec<String>,
    /// Names of the alternatives in configuration labels (default: the methods' names).
    #[serde(default)]
    pub labels: Vec<String>,
}

/// The paper's Table 6 collision rates (%) of `method`, by map name.
pub fn paper_row(method: &str) -> Option<Vec<(&'static str, f64)>> {
    let rates = simrun_paper::table6(method)?;
    Some(
        simrun_paper::MAPS
            .into_iter()
            .map(|(map, _)| map)
            .zip(rates)
            .collect(),
    )
}

/// Claims a grid makes before its flights, each checked in the report per design (one-sided
/// McNemar exact test on the grid's outcome against the reference, p < 0.05). A `[ladder]` adds two
/// of its own: whether the pooled rate is monotone in sigma, and the smallest sigma whose rung
/// differs from the reference.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Acceptance {
    /// Methods that must fail (or collide) more than the reference, maps pooled.
    #[serde(default)]
    pub worse_pooled: Vec<String>,
    /// Methods that must do so on every map, except maps where the reference's own rate is at least
    /// `unless_reference_at_least`.
    #[serde(default)]
    pub worse_on_every_map: Vec<String>,
    #[serde(default = "one")]
    pub unless_reference_at_least: f64,
}

fn one() -> f64 {
    1.0
}

/// A ladder of rungs of known noise: `methods[i]` is the ideal camera with noise of sigma
/// `sigmas[i]` (the first usually the camera itself, sigma 0). Each other method's
/// *noise-equivalent sigma* is its pooled failure rate read off the ladder's curve of pooled failure
/// rates: linear in sigma between the first two rungs that bracket it, with the interval its failure
/// rate's 95 % Wilson interval gives. A rate at or below the first rung's reads as at most the first
/// sigma, one above every rung's as beyond the last.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ladder {
    pub sigmas: Vec<f64>,
    pub methods: Vec<String>,
}

/// One error type of the ladder at several magnitudes, `methods` ordered smallest magnitude first.
/// A rung is *detected* when it fails (or collides, by the grid's outcome) more than the
/// reference on the same flights, maps pooled: one-sided McNemar exact p < 0.05. The report gives,
/// per design, each rung's rate and p and the smallest magnitude detected, and says when a larger
/// one is not.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Detection {
    /// What the error is (`global scale, too far`).
    pub error: String,
    pub methods: Vec<String>,
    /// Fly no magnitude above the smallest detected ([`run`] skips a rung once a smaller one of
    /// its design is flown and detected): the smallest detected costs fewer cells, at the price
    /// of not knowing whether every larger one is detected too.
    #[serde(default)]
    pub stop_at_first: bool,
}

/// A noise-equivalent sigma read off a ladder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sigma {
    /// At or below the first rung's failure rate: at most its sigma.
    Below(f64),
    At(f64),
    /// Above every rung's failure rate: beyond the last sigma.
    Above(f64),
}

impl std::fmt::Display for Sigma {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sigma::Below(s) => write!(f, "<= {s}"),
            Sigma::At(s) => write!(f, "{s:.3}"),
            Sigma::Above(s) => write!(f, "> {s}"),
        }
    }
}

/// The sigma at which the curve `(sigma, failure rate)` (in ladder order) first reaches `rate`.
pub fn sigma_of(curve: &[(f64, f64)], rate: f64) -> Sigma {
    let Some(&(s0, f0)) = curve.first() else {
        return Sigma::Below(0.0);
    };
    if rate <= f0 {
        return Sigma::Below(s0);
    }
    let mut top = f0;
    for w in curve.windows(2) {
        let ((sa, _), (sb, fb)) = (w[0], w[1]);
        if rate <= fb && fb > top {
            return Sigma::At(sa + (sb - sa) * (rate - top).max(0.0) / (fb - top));
        }
        top = top.max(fb);
    }
    Sigma::Above(curve.last().map_or(s0, |c| c.0))
}

/// One axis of a grid.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    pub name: String,
    pub values: Vec<Overrides>,
}

/// Settings a design overrides in the suite and the run (each `None`: the suite's or the default).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Overrides {
    /// The value's name in design labels (required on axis values).
    pub label: Option<String>,
    pub planner: Option<PlannerChoice>,
    pub threat_distance: Option<f32>,
    pub depth_units: Option<DepthUnits>,
    pub cruise_speed: Option<f32>,
    pub altitude_mode: Option<AltitudeMode>,
    pub canopy: Option<bool>,
    pub latency_ms: Option<f32>,
    /// Route altitude range: `"world"` (each world file's own) or `[min, max]` (m) on every map.
    pub altitude: Option<crate::spec::AltitudeRange>,
}

impl Overrides {
    /// `self` with `o`'s settings on top.
    fn then(&self, o: &Overrides) -> Overrides {
        Overrides {
            label: None,
            planner: o.planner.or(self.planner),
            threat_distance: o.threat_distance.or(self.threat_distance),
            depth_units: o.depth_units.or(self.depth_units),
            cruise_speed: o.cruise_speed.or(self.cruise_speed),
            altitude_mode: o.altitude_mode.or(self.altitude_mode),
            canopy: o.canopy.or(self.canopy),
            latency_ms: o.latency_ms.or(self.latency_ms),
            altitude: o.altitude.or(self.altitude),
        }
    }
}

/// A grid's selection rule (see the module doc).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Select {
    /// The reference's least success rate on every map for a design to be admissible.
    pub min_success: f64,
    /// The same, used only when no design is admissible at `min_success`.
    pub fallback_min_success: f64,
    /// A method that must fail often: its least failure rate, maps pooled.
    pub floor: String,
    pub min_floor_failure: f64,
    /// The method whose pooled paired z against the reference is maximised...
    #[serde(default)]
    pub target: Option<String>,
    /// ... and the method whose z breaks ties.
    #[serde(default)]
    pub tie: Option<String>,
    /// Instead of one target: the methods a design should detect. The design that detects the
    /// most of them wins (a method is detected when McNemar's exact one-sided p that it fails
    /// more than the reference, maps pooled, is below `alpha`), ties broken by the sum of their
    /// z, then by the grid's order.
    #[serde(default)]
    pub targets: Vec<String>,
    #[serde(default)]
    pub alpha: Option<f64>,
}

impl Select {
    /// Every method the rule names.
    fn methods(&self) -> impl Iterator<Item = &String> {
        std::iter::once(&self.floor)
            .chain(self.target.iter())
            .chain(self.tie.iter())
            .chain(self.targets.iter())
    }

    /// Whether the rule is of one kind: `target` and `tie`, or `targets` and `alpha`.
    fn check(&self) -> Result<(), String> {
        match (&self.target, &self.tie, self.targets.is_empty(), self.alpha) {
            (Some(_), Some(_), true, None) => Ok(()),
            (None, None, false, Some(a)) if a > 0.0 && a < 1.0 => Ok(()),
            (None, None, false, Some(a)) => {
                Err(format!("[select] alpha must lie between 0 and 1, not {a}"))
            }
            _ => Err(
                "[select] takes either `target` and `tie`, or `targets` and `alpha`, not a mix"
                    .into(),
            ),
        }
    }
}

/// One design: its label and overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub label: String,
    pub overrides: Overrides,
}

impl Grid {
    /// The position in `methods` of `name`: an entry, or an entry's label.
    pub fn method_index(&self, name: &str) -> Option<usize> {
        self.methods
            .iter()
            .position(|m| m == name)
            .or_else(|| self.methods.iter().position(|m| label_of(m) == name))
    }

    /// Read and check a grid file (errors name the file).
    pub fn load(path: &Path) -> Result<Grid> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read grid file {}", path.display()))?;
        let g: Grid = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: malformed grid file: {e}", path.display()))?;
        g.check()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(g)
    }

    fn check(&self) -> Result<(), String> {
        if self.methods.is_empty() {
            return Err("`methods` is empty".into());
        }
        if !self.methods.contains(&self.reference) {
            return Err(format!(
                "the reference `{}` is not one of `methods`",
                self.reference
            ));
        }
        for a in &self.axis {
            if a.values.is_empty() {
                return Err(format!("axis `{}` has no values", a.name));
            }
            for v in &a.values {
                match v.label.as_deref() {
                    Some(l) if !l.is_empty() && l.chars().all(label_char) => {}
                    Some(l) => {
                        return Err(format!(
                            "axis `{}`: label `{l}` must be letters, digits, `.` and `_`",
                            a.name
                        ));
                    }
                    None => return Err(format!("axis `{}`: every value needs a `label`", a.name)),
                }
            }
        }
        for m in &self.also_against {
            if self.method_index(m).is_none() {
                return Err(format!(
                    "also_against names `{m}`, which is not one of `methods` (an entry or its label)"
                ));
            }
        }
        if let Some(l) = &self.ladder {
            if l.sigmas.len() != l.methods.len() || l.sigmas.is_empty() {
                return Err(
                    "[ladder]: `sigmas` and `methods` must be as long as each other, and not empty"
                        .into(),
                );
            }
            if l.sigmas.windows(2).any(|w| w[1] <= w[0]) {
                return Err("[ladder]: `sigmas` must increase".into());
            }
            for m in &l.methods {
                if !self.methods.contains(m) {
                    return Err(format!(
                        "[ladder] names `{m}`, which is not one of `methods`"
                    ));
                }
            }
        }
        for d in &self.detection {
            if d.stop_at_first && self.reference_design.is_some() {
                return Err(format!(
                    "[[detection]] `{}`: stop_at_first needs the reference in each design (no reference_design)",
                    d.error
                ));
            }
            if d.methods.is_empty() {
                return Err(format!("[[detection]] `{}` has no methods", d.error));
            }
            for m in &d.methods {
                if !self.methods.contains(m) {
                    return Err(format!(
                        "[[detection]] `{}` names `{m}`, which is not one of `methods`",
                        d.error
                    ));
                }
            }
        }
        if let Some(a) = &self.acceptance {
            for m in a.worse_pooled.iter().chain(&a.worse_on_every_map) {
                if !self.methods.contains(m) {
                    return Err(format!(
                        "[acceptance] names `{m}`, which is not one of `methods`"
                    ));
                }
            }
        }
        if let Some(c) = &self.closest {
            if c.rows.is_empty() {
                return Err("[closest]: `rows` is empty".into());
            }
            for r in &c.rows {
                if paper_row(&r.paper).is_none() {
                    return Err(format!(
                        "[closest]: `{}` has no paper row in Table 6",
                        r.paper
                    ));
                }
                if r.methods.is_empty() {
                    return Err(format!(
                        "[closest]: the row of `{}` has no methods",
                        r.paper
                    ));
                }
                if !r.labels.is_empty() && r.labels.len() != r.methods.len() {
                    return Err(format!(
                        "[closest]: the row of `{}` needs one label per method",
                        r.paper
                    ));
                }
                for m in &r.methods {
                    if !self.methods.contains(m) {
                        return Err(format!(
                            "[closest] names `{m}`, which is not one of `methods`"
                        ));
                    }
                }
            }
        }
        if let Some(s) = &self.select {
            s.check()?;
            for m in s.methods() {
                if !self.methods.contains(m) {
                    return Err(format!(
                        "[select] names `{m}`, which is not one of `methods`"
                    ));
                }
            }
        }
        let designs = self.designs();
        for (i, d) in designs.iter().enumerate() {
            if designs[..i].iter().any(|e| e.label == d.label) {
                return Err(format!("two designs are labelled `{}`", d.label));
            }
        }
        if let Some(r) = &self.reference_design
            && !designs.iter().any(|d| d.label == *r)
        {
            return Err(format!(
                "reference_design `{r}` is not a design of the grid ({})",
                designs
                    .iter()
                    .map(|d| d.label.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        Ok(())
    }

    /// Every design, in the grid's order (the last axis varying fastest).
    pub fn designs(&self) -> Vec<Design> {
        let mut out = vec![Design {
            label: String::new(),
            overrides: self.fixed.clone(),
        }];
        for a in &self.axis {
            out = out
                .iter()
                .flat_map(|d| {
                    a.values.iter().map(move |v| Design {
                        label: if d.label.is_empty() {
                            v.label.clone().unwrap_or_default()
                        } else {
                            format!("{}-{}", d.label, v.label.as_deref().unwrap_or_default())
                        },
                        overrides: d.overrides.then(v),
                    })
                })
                .collect();
        }
        if self.axis.is_empty() {
            out[0].label = "default".into();
        }
        out
    }

    /// The run of one cell. `method` is an entry of `methods`: a method, or an estimator with
    /// its weights (`LABEL=METHOD@WEIGHTS`, [`simrun_methods::estimator::Estimator`]; the label
    /// names the cell).
    pub fn spec(&self, design: &Design, method: &str, threads: Option<usize>) -> RunSpec {
        let o = &design.overrides;
        let entry = method;
        let (method, weights) = match method.parse::<Estimator>() {
            Ok(e) => (e.method, e.weights),
            Err(_) => (method.to_string(), None),
        };
        let latency_ms = o
            .latency_ms
            .or_else(|| self.method_latency_ms.get(entry).copied());
        RunSpec {
            map: "all".into(),
            method,
            weights,
            suite: self.suite.clone(),
            flights: self.flights,
            threads,
            latency_ms,
            planner: o.planner,
            threat_distance: o.threat_distance,
            depth_units: o.depth_units,
            cruise_speed: o.cruise_speed,
            altitude_mode: o.altitude_mode,
            canopy: o.canopy,
            altitude: o.altitude,
            ..Default::default()
        }
    }

    /// Whether cell `design / label` (a cell named by its entry's label) is what the others are
    /// paired with: the reference design's cells under `reference_design`, else the reference
    /// method's.
    pub fn is_reference(&self, design: &Design, label: &str) -> bool {
        match &self.reference_design {
            Some(r) => design.label == *r,
            None => label == label_of(&self.reference),
        }
    }

    /// The result file of a cell.
    pub fn cell_path(&self, design: &Design, method: &str) -> PathBuf {
        self.out
            .join(&design.label)
            .join(format!("{}.json", file_stem(&label_of(method))))
    }
}

/// The label of a `methods` entry: an estimator's label, else the entry itself.
pub fn label_of(entry: &str) -> String {
    entry
        .parse::<Estimator>()
        .map_or_else(|_| entry.to_string(), |e| e.label)
}

fn label_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '.' || c == '_'
}

/// A method name as a file name: every character other than letters, digits, `.` and `-` becomes `_`
/// (`depth255:noise=0.25` -> `depth255_noise_0.25`).
pub fn file_stem(method: &str) -> String {
    method
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A cell's result file if it is finished: it exists, no journal is beside it, and it holds a run of
/// every map of its suite with every flight (a run killed between maps leaves a file of the maps
/// flown so far, and a checkout without the journal must not take that for the whole cell).
pub fn finished(path: &Path) -> Result<Option<ResultFile>> {
    if !path.exists() || path.with_extension("jsonl").exists() {
        return Ok(None);
    }
    let f = read_results(path)?;
    let whole = f.suite.maps.len() == f.runs.len()
        && f.suite.maps.iter().all(|m| {
            f.runs
                .iter()
                .any(|r| r.map == *m && r.flights.len() == f.suite.flights)
        });
    Ok(whole.then_some(f))
}

/// A cell's result file when it is finished ([`finished`]) and was flown as the grid says: the same
/// suite, method, weights, settings and maps as the cell's plan (what a resumed run must share).
/// `None` when not finished. A finished file flown otherwise (the grid edited after its flights, a
/// file copied in) is an error naming the file and what differs, never reported as the cell.
pub fn finished_cell(grid: &Grid, d: &Design, method: &str) -> Result<Option<ResultFile>> {
    let path = grid.cell_path(d, method);
    let Some(f) = finished(&path)? else {
        return Ok(None);
    };
    let plan = cell_plan(grid, d, method, None)?;
    // The suite's name enters no flight (routes and worlds come from its seed and settings), and a
    // grid's cells may have been flown under a suite file of another name.
    let mut want = plan.identity();
    want["suite"]["name"] = serde_json::json!(f.suite.name);
    let got = crate::results::file_identity(&f);
    let differ: Vec<&str> = ["suite", "method", "weights", "settings", "maps"]
        .into_iter()
        .filter(|k| want[k] != got[k])
        .collect();
    if !differ.is_empty() {
        bail!(
            "{}: flown with another {} than grid `{}` gives cell `{}` / `{method}`; move the file away to fly the cell again",
            path.display(),
            differ.join(", "),
            grid.name,
            d.label
        );
    }
    Ok(Some(f))
}

/// The plan of a cell (a Python callable's: the plan its package flies, see [`PYTHON_PREFIX`]).
pub fn cell_plan(
    grid: &Grid,
    d: &Design,
    method: &str,
    threads: Option<usize>,
) -> Result<crate::run::Plan> {
    let spec = grid.spec(d, method, threads);
    let context = || format!("grid `{}`, design `{}`", grid.name, d.label);
    if spec.method.starts_with(PYTHON_PREFIX) {
        let name = spec.method.clone();
        let plan = RunSpec {
            method: "depth255".into(),
            latency_ms: spec.latency_ms.or(Some(0.0)),
            ..spec
        }
        .plan()
        .with_context(context)?;
        let factory = plan.factory.clone();
        return Ok(plan.with_method(&name, factory));
    }
    spec.plan().with_context(context)
}

/// Fly every cell not yet finished, in the grid's order (designs, then methods), resuming cells
/// with a journal; with `only` given, just those methods' cells (in the same order). Returns the
/// number of cells flown now. Once `stop` is asked the cell being flown launches no new flight
/// ([`crate::run::Plan::execute_until`]) and no further cell begins: the error is a
/// [`Stopped`] counting the cell's journalled flights and the finished cells.
pub fn run(
    grid: &Grid,
    only: &[String],
    threads: Option<usize>,
    progress: &dyn Progress,
    stop: &Stop,
) -> Result<usize> {
    // `--only` names a method entry or its label (`ours-2ep` for `ours-2ep=ours@...`).
    let picked = |e: &String| only.iter().any(|o| o == e || *o == label_of(e));
    if let Some(m) = only
        .iter()
        .find(|o| !grid.methods.iter().any(|e| e == *o || label_of(e) == **o))
    {
        bail!(
            "--only {m}: not a method of grid `{}` (its methods: {})",
            grid.name,
            grid.methods.join(", ")
        );
    }
    let designs = grid.designs();
    let total = designs.len() * grid.methods.len();
    // Check every cell's plan before flying any (a bad method or override fails at once).
    for d in &designs {
        for m in &grid.methods {
            grid.spec(d, m, threads)
                .suite_protocol()
                .with_context(|| format!("grid `{}`, design `{}`", grid.name, d.label))?;
        }
    }
    let (mut k, mut flown) = (0, 0);
    // The cells of this command that are finished, for a stop's message.
    let mine = designs.len()
        * grid
            .methods
            .iter()
            .filter(|m| only.is_empty() || picked(m))
            .count();
    let mut finished = 0;
    for d in &designs {
        for m in &grid.methods {
            k += 1;
            let out = grid.cell_path(d, m);
            if !(only.is_empty() || picked(m)) {
                continue;
            }
            if finished_cell(grid, d, m)?.is_some() {
                finished += 1;
                continue;
            }
            if stop.asked() {
                return Err(Stopped {
                    kept: format!("{finished} of {mine} cells finished"),
                    path: Some(grid.out.clone()),
                }
                .into());
            }
            if let Some(smaller) = detected_below(grid, d, m)? {
                progress.note(&format!(
                    "cell {k}/{total}: {} / {} not flown: the smaller magnitude `{smaller}` is detected (stop_at_first)",
                    d.label,
                    label_of(m)
                ));
                continue;
            }
            if grid.spec(d, m, threads).method.starts_with(PYTHON_PREFIX) {
                bail!(
                    "cell {} / {m} is not flown: a Python callable's cells are flown from Python (simrun.envelope), not by the command line; expected {}",
                    d.label,
                    out.display()
                );
            }
            progress.note(&format!("cell {k}/{total}: {} / {}", d.label, label_of(m)));
            let plan = cell_plan(grid, d, m, threads)?;
            let done = plan.execute_until(
                Some(&out),
                true,
                &crate::record::RecordOpts::default(),
                progress,
                stop,
            );
            if let Err(e) = &done
                && let Some(s) = e.downcast_ref::<Stopped>()
            {
                return Err(Stopped {
                    kept: format!(
                        "{} of cell {} / {} ({finished} of {mine} cells finished)",
                        s.kept,
                        d.label,
                        label_of(m)
                    ),
                    path: s.path.clone(),
                }
                .into());
            }
            done.with_context(|| format!("cell {} / {m}", d.label))?;
            flown += 1;
            finished += 1;
        }
    }
    Ok(flown)
}

/// With a `stop_at_first` detection ladder holding `method`, the smaller magnitude of it that is
/// flown in design `d` and detected (one-sided McNemar exact p < 0.05 against the reference, maps
/// pooled), if any: the cell need not be flown.
fn detected_below(grid: &Grid, d: &Design, method: &str) -> Result<Option<String>> {
    for e in grid.detection.iter().filter(|e| e.stop_at_first) {
        let Some(j) = e.methods.iter().position(|m| m == method) else {
            continue;
        };
        let Some(reference) = finished_cell(grid, d, &grid.reference)? else {
            continue;
        };
        for smaller in &e.methods[..j] {
            if let Some(f) = finished_cell(grid, d, smaller)? {
                let (b, c) = paired(&reference, &f, &d.label, grid.outcome)?;
                if stats::mcnemar_exact_one_sided(b, c) < DETECT_ALPHA {
                    return Ok(Some(smaller.clone()));
                }
            }
        }
    }
    Ok(None)
}

/// One method's outcomes in one design.
#[derive(Clone, Debug)]
pub struct CellStats {
    /// The grid entry's label (`LABEL` of `LABEL=METHOD@WEIGHTS`, else the entry itself): what the
    /// report names the cell by, so that two estimators of one method stay apart.
    pub label: String,
    pub maps: Vec<(String, Summary)>,
    pub pooled: Summary,
    /// Failures paired with the reference, maps pooled: flights only the reference fails, only
    /// this method fails.
    pub only_ref: usize,
    pub only_this: usize,
    /// The same per map (in `maps`' order; `(0, 0)` without a reference).
    pub map_pairs: Vec<(usize, usize)>,
    /// The same against each of the grid's `also_against` methods, in order (`None` where that
    /// cell is not finished).
    pub also: Vec<Option<(usize, usize)>>,
}

/// `(c - b) / sqrt(b + c)`: how far the second of a pair fails more than the first, in standard
/// errors (0 with no discordant flight).
pub fn z_of(b: usize, c: usize) -> f64 {
    let (b, c) = (b as f64, c as f64);
    if b + c == 0.0 {
        0.0
    } else {
        (c - b) / (b + c).sqrt()
    }
}

impl CellStats {
    /// [`z_of`] against the reference.
    pub fn z(&self) -> f64 {
        z_of(self.only_ref, self.only_this)
    }

    /// McNemar's exact two-sided p on the grid's outcome against the reference.
    pub fn p(&self) -> f64 {
        stats::mcnemar_exact(self.only_ref, self.only_this)
    }

    /// McNemar's exact one-sided p that this method fails more than the reference.
    pub fn p_one_sided(&self) -> f64 {
        stats::mcnemar_exact_one_sided(self.only_ref, self.only_this)
    }
}

/// A design's cells, read from their result files (`None`: not finished).
#[derive(Clone)]
pub struct DesignStats {
    pub design: Design,
    pub cells: Vec<Option<CellStats>>,
}

fn pooled(runs: &[MapRun]) -> Summary {
    let all: Vec<_> = runs
        .iter()
        .flat_map(|r| r.flights.iter().cloned())
        .collect();
    Summary::of(&all)
}

/// Flights only `a` counts and only `b` counts (by `measure`), per map of `b` in its order.
fn paired_per_map(
    a: &ResultFile,
    b: &ResultFile,
    design: &str,
    measure: Measure,
) -> Result<Vec<(usize, usize)>> {
    let mut out = vec![];
    for run in &b.runs {
        let Some(ra) = a.runs.iter().find(|r| r.map == run.map) else {
            bail!("design {design}: {} has no run of {}", a.method, run.map);
        };
        let p = simrun_harness::compare(ra, run).map_err(anyhow::Error::msg)?;
        out.push(measure.discordant(&p));
    }
    Ok(out)
}

/// [`paired_per_map`], maps pooled.
pub fn paired(
    a: &ResultFile,
    b: &ResultFile,
    design: &str,
    measure: Measure,
) -> Result<(usize, usize)> {
    Ok(paired_per_map(a, b, design, measure)?
        .into_iter()
        .fold((0, 0), |(x, y), (b, c)| (x + b, y + c)))
}

/// Read every finished cell of the grid and pair it with its design's reference (and the grid's
/// `also_against` methods).
pub fn read(grid: &Grid) -> Result<Vec<DesignStats>> {
    let mut out = vec![];
    let designs = grid.designs();
    let all: Vec<Vec<Option<ResultFile>>> = designs
        .iter()
        .map(|d| {
            grid.methods
                .iter()
                .map(|m| finished_cell(grid, d, m))
                .collect::<Result<_>>()
        })
        .collect::<Result<_>>()?;
    let ref_design = grid
        .reference_design
        .as_ref()
        .and_then(|l| designs.iter().position(|d| d.label == *l));
    for (di, d) in designs.into_iter().enumerate() {
        let files = &all[di];
        let at = |name: &str| grid.methods.iter().position(|m| m == name);
        let ri = at(&grid.reference);
        let also: Vec<Option<ResultFile>> = grid
            .also_against
            .iter()
            .map(|m| grid.method_index(m).and_then(|i| files[i].clone()))
            .collect();
        let mut cells = vec![];
        for (mi, f) in files.iter().enumerate() {
            let Some(f) = f else {
                cells.push(None);
                continue;
            };
            let reference = match ref_design {
                Some(rd) => all[rd][mi].as_ref(),
                None => ri.and_then(|i| files[i].as_ref()),
            };
            let map_pairs = match reference {
                Some(r) => paired_per_map(r, f, &d.label, grid.outcome)?,
                None => vec![(0, 0); f.runs.len()],
            };
            let (b, c) = map_pairs
                .iter()
                .fold((0, 0), |(x, y), (b, c)| (x + b, y + c));
            let also = also
                .iter()
                .map(|a| {
                    a.as_ref()
                        .map(|a| paired(a, f, &d.label, grid.outcome))
                        .transpose()
                })
                .collect::<Result<Vec<_>>>()?;
            cells.push(Some(CellStats {
                label: label_of(&grid.methods[mi]),
                maps: f
                    .runs
                    .iter()
                    .map(|r| (r.map.clone(), r.summary.clone()))
                    .collect(),
                pooled: pooled(&f.runs),
                only_ref: b,
                only_this: c,
                map_pairs,
                also,
            }));
        }
        out.push(DesignStats { design: d, cells });
    }
    Ok(out)
}

/// What a grid's selection rule found.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// Designs admissible at `min_success` (indices into the designs).
    pub admissible: Vec<usize>,
    /// Whether the choice fell back to `fallback_min_success`.
    pub fallback: bool,
    pub chosen: Option<usize>,
}

/// Apply a selection rule to complete designs (`None` while any cell is missing).
pub fn select(grid: &Grid, sel: &Select, designs: &[DesignStats]) -> Option<Selection> {
    let idx = |name: &str| grid.methods.iter().position(|m| m == name);
    let (ri, fi) = (idx(&grid.reference)?, idx(&sel.floor)?);
    let targets: Vec<usize> = sel.targets.iter().map(|t| idx(t)).collect::<Option<_>>()?;
    let single = match (&sel.target, &sel.tie) {
        (Some(t), Some(k)) => Some((idx(t)?, idx(k)?)),
        _ => None,
    };
    if designs.iter().any(|d| d.cells.iter().any(Option::is_none)) {
        return None;
    }
    let cell = |d: &DesignStats, i: usize| d.cells[i].clone().expect("complete");
    let ok = |d: &DesignStats, min: f64| {
        cell(d, ri)
            .maps
            .iter()
            .all(|(_, s)| s.success_rate() >= min)
            && grid.outcome.rate(&cell(d, fi).pooled) >= sel.min_floor_failure
    };
    let admissible: Vec<usize> = (0..designs.len())
        .filter(|&i| ok(&designs[i], sel.min_success))
        .collect();
    let (pool, fallback) = if admissible.is_empty() {
        (
            (0..designs.len())
                .filter(|&i| ok(&designs[i], sel.fallback_min_success))
                .collect(),
            true,
        )
    } else {
        (admissible.clone(), false)
    };
    let alpha = sel.alpha.unwrap_or(DETECT_ALPHA);
    // A design's key, larger better: the target's z and the tie's, or the number of targets
    // detected and their summed z.
    let key = |d: &DesignStats| match single {
        Some((ti, ki)) => (cell(d, ti).z(), cell(d, ki).z()),
        None => (
            targets
                .iter()
                .filter(|&&t| cell(d, t).p_one_sided() < alpha)
                .count() as f64,
            targets.iter().map(|&t| cell(d, t).z()).sum(),
        ),
    };
    let mut chosen: Option<usize> = None;
    for i in pool {
        let better = match chosen {
            None => true,
            Some(j) => {
                let ((a0, a1), (b0, b1)) = (key(&designs[i]), key(&designs[j]));
                a0 > b0 || (a0 == b0 && a1 > b1)
            }
        };
        if better {
            chosen = Some(i);
        }
    }
    Some(Selection {
        admissible,
        fallback,
        chosen,
    })
}

/// Fixtures for the tests of this module and of the sweep report (`simrun-report`, through the
/// `testing` feature): a grid of two axes and crafted per-design statistics.
#[cfg(any(test, feature = "testing"))]
pub mod testing {
    use super::*;

    pub const GRID: &str = r#"
name = "t"
suite = "ci"
flights = 2
out = "o"
report = "r.md"
methods = ["depth255", "depth255:noise=0.25", "constant"]
reference = "depth255"
[fixed]
depth_units = "metric"
[[axis]]
name = "rule"
values = [{ label = "clearance", planner = "clearance" }, { label = "maxsum", planner = "paper" }]
[[axis]]
name = "speed"
values = [{ label = "3", cruise_speed = 3.0 }, { label = "5", cruise_speed = 5.0 }]
[select]
min_success = 0.9
fallback_min_success = 0.8
floor = "constant"
min_floor_failure = 0.5
target = "depth255:noise=0.25"
tie = "depth255:noise=0.25"
"#;

    pub fn grid(text: &str) -> Result<Grid, String> {
        let g: Grid = toml::from_str(text).map_err(|e| e.to_string())?;
        g.check()?;
        Ok(g)
    }

    pub fn summary(flights: usize, reached: usize) -> Summary {
        Summary {
            flights,
            collisions: flights - reached,
            reached,
            timeouts: 0,
            collision_rate: (flights - reached) as f64 / flights as f64,
            collision_rate_ci95: [0.0, 1.0],
            mean_flight_time: 0.0,
            simulated_time: 0.0,
            collisions_by_kind: vec![],
        }
    }

    /// A design's cells: the reference's success per map (of 10 flights each), the target's
    /// discordant pairs, the floor's pooled success of 20.
    pub fn design(
        label: &str,
        reference: [usize; 2],
        (b, c): (usize, usize),
        floor: usize,
    ) -> DesignStats {
        let cell = |method: &str, maps: [usize; 2], b: usize, c: usize| {
            Some(CellStats {
                label: method.into(),
                maps: vec![
                    ("a".into(), summary(10, maps[0])),
                    ("b".into(), summary(10, maps[1])),
                ],
                pooled: summary(20, maps[0] + maps[1]),
                only_ref: b,
                only_this: c,
                map_pairs: vec![(b, 0), (0, c)],
                also: vec![],
            })
        };
        DesignStats {
            design: Design {
                label: label.into(),
                overrides: Overrides::default(),
            },
            cells: vec![
                cell("depth255", reference, 0, 0),
                cell("depth255:noise=0.25", reference, b, c),
                cell("constant", [floor / 2, floor - floor / 2], 0, 0),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;

    #[test]
    fn designs_are_every_combination_in_order_with_the_fixed_settings() {
        let g = grid(GRID).unwrap();
        let d = g.designs();
        let labels: Vec<&str> = d.iter().map(|d| d.label.as_str()).collect();
        assert_eq!(
            labels,
            ["clearance-3", "clearance-5", "maxsum-3", "maxsum-5"]
        );
        assert_eq!(
            d[1].overrides.planner,
            Some("clearance".parse::<PlannerChoice>().unwrap())
        );
        assert_eq!(d[1].overrides.cruise_speed, Some(5.0));
        assert!(
            d.iter()
                .all(|d| d.overrides.depth_units == Some(DepthUnits::Metric))
        );
        let spec = g.spec(&d[2], "constant", Some(1));
        assert_eq!(
            (
                spec.planner,
                spec.cruise_speed,
                spec.flights,
                spec.map.as_str()
            ),
            (
                Some("paper".parse::<PlannerChoice>().unwrap()),
                Some(3.0),
                Some(2),
                "all"
            )
        );
        assert_eq!(
            g.cell_path(&d[0], "depth255:noise=0.25"),
            Path::new("o/clearance-3/depth255_noise_0.25.json")
        );
        // An estimator with its weights: the cell flies the method with them, named by its label.
        let entry = "ours-2ep=ours@results/models/epoch2/ours.bin";
        let spec = g.spec(&d[0], entry, None);
        assert_eq!(spec.method, "ours");
        assert_eq!(
            spec.weights.as_deref(),
            Some(Path::new("results/models/epoch2/ours.bin"))
        );
        assert_eq!(
            g.cell_path(&d[0], entry),
            Path::new("o/clearance-3/ours-2ep.json")
        );
        assert_eq!(g.spec(&d[0], "ours", None).weights, None);
    }

    #[test]
    fn bad_grids_name_the_problem() {
        for (edit, needle) in [
            (
                GRID.replace("reference = \"depth255\"", "reference = \"ours\""),
                "reference",
            ),
            (GRID.replace("label = \"3\"", "label = \"3 m/s\""), "label"),
            (
                GRID.replace("label = \"5\"", "label = \"3\""),
                "two designs",
            ),
            (
                GRID.replace("floor = \"constant\"", "floor = \"straight\""),
                "straight",
            ),
            (
                GRID.replace("cruise_speed = 3.0", "cruise = 3.0"),
                "unknown field",
            ),
            (
                GRID.replace("planner = \"paper\"", "planner = \"vfh\""),
                "vfh",
            ),
            (
                format!("{GRID}\nreference_design = \"fast\"\n"),
                "reference_design",
            ),
            (
                format!("{GRID}\n[acceptance]\nworse_pooled = [\"ours\"]\n"),
                "[acceptance] names `ours`",
            ),
            (
                GRID.replace("[fixed]", "also_against = [\"flat\"]\n[fixed]"),
                "also_against names `flat`",
            ),
        ] {
            let e = grid(&edit).unwrap_err();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    /// `also_against` takes a method's entry or its label (`flat` for `flat=constant`).
    #[test]
    fn also_against_names_an_entry_or_its_label() {
        let text = GRID
            .replace("\"constant\"]", "\"constant\", \"flat=constant\"]")
            .replace(
                "[fixed]",
                "also_against = [\"flat\", \"constant\"]\n[fixed]",
            );
        let g = grid(&text).unwrap();
        assert_eq!(g.method_index("flat"), Some(3));
        assert_eq!(g.method_index("flat=constant"), Some(3));
        assert_eq!(g.method_index("constant"), Some(2));
        assert_eq!(g.method_index("ours"), None);
    }

    #[test]
    fn the_selection_rule_takes_the_largest_z_among_admissible_designs() {
        let g = grid(GRID).unwrap();
        let s = g.select.clone().unwrap();
        let designs = vec![
            design("a", [10, 9], (0, 9), 2),    // admissible, z = 3
            design("b", [10, 10], (1, 4), 4),   // admissible, z = 1.34
            design("c", [8, 10], (0, 16), 0),   // reference 80 % on one map: not admissible
            design("d", [10, 10], (0, 16), 12), // floor fails only 40 %: not admissible
        ];
        let sel = select(&g, &s, &designs).unwrap();
        assert_eq!(
            (sel.admissible.clone(), sel.chosen, sel.fallback),
            (vec![0, 1], Some(0), false)
        );
        // None admissible at 90 %: the fallback (80 %) admits c.
        let sel = select(&g, &s, &designs[2..3]).unwrap();
        assert_eq!(
            (sel.admissible.len(), sel.chosen, sel.fallback),
            (0, Some(0), true)
        );
        // A cell missing: no selection yet.
        let mut partial = designs.clone();
        partial[0].cells[2] = None;
        assert!(select(&g, &s, &partial).is_none());
        assert!((designs[0].cells[1].as_ref().unwrap().z() - 3.0).abs() < 1e-12);
    }

    /// The detection rule: most targets detected (one-sided p below alpha) wins, ties by their
    /// summed z; a rule mixing both kinds, or an alpha outside (0, 1), is refused.
    #[test]
    fn the_detection_rule_counts_the_targets_detected_then_sums_their_z() {
        let detect = GRID.replace(
            "target = \"depth255:noise=0.25\"\ntie = \"depth255:noise=0.25\"",
            "targets = [\"depth255:noise=0.25\", \"constant\"]\nalpha = 0.05",
        );
        let g = grid(&detect).unwrap();
        let s = g.select.clone().unwrap();
        let with_floor = |mut d: DesignStats, (b, c): (usize, usize)| {
            let f = d.cells[2].as_mut().unwrap();
            (f.only_ref, f.only_this) = (b, c);
            d
        };
        // a: noise detected (0 vs 9, p 0.002), constant not (2 vs 4); z sum 3 + 0.82.
        // b: both detected (0 vs 5, p 0.03; 0 vs 6), z sum 2.24 + 2.45 = 4.69.
        // c: both detected with a larger z sum (0 vs 7; 0 vs 7): wins.
        let designs = vec![
            with_floor(design("a", [10, 10], (0, 9), 2), (2, 4)),
            with_floor(design("b", [10, 10], (0, 5), 2), (0, 6)),
            with_floor(design("c", [10, 10], (0, 7), 2), (0, 7)),
        ];
        let sel = select(&g, &s, &designs).unwrap();
        assert_eq!(sel.chosen, Some(2));
        // Without c, b detects two where a detects one, though a's noise z is larger.
        let sel = select(&g, &s, &designs[..2]).unwrap();
        assert_eq!(sel.chosen, Some(1));
        for (edit, needle) in [
            (
                detect.replace("alpha = 0.05", "alpha = 1.5"),
                "alpha must lie between 0 and 1",
            ),
            (
                detect.replace("alpha = 0.05", "alpha = 0.05\ntie = \"constant\""),
                "not a mix",
            ),
            (
                detect.replace("\"constant\"]\nalpha", "\"ours\"]\nalpha"),
                "[select] names `ours`",
            ),
        ] {
            let e = grid(&edit).unwrap_err();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    #[test]
    fn noise_equivalent_sigma_reads_the_curve_at_its_first_crossing() {
        let curve = [
            (0.0, 0.02),
            (0.125, 0.04),
            (0.25, 0.10),
            (0.5, 0.08),
            (1.0, 0.30),
        ];
        assert_eq!(sigma_of(&curve, 0.01), Sigma::Below(0.0));
        assert_eq!(sigma_of(&curve, 0.02), Sigma::Below(0.0));
        let at = |r: f64| match sigma_of(&curve, r) {
            Sigma::At(s) => s,
            other => panic!("{r}: {other:?}"),
        };
        assert!((at(0.03) - 0.0625).abs() < 1e-12);
        assert!((at(0.07) - 0.1875).abs() < 1e-12);
        // The dip at 0.5 is skipped: from the highest rate so far (0.10) to 0.30.
        assert!((at(0.20) - 0.75).abs() < 1e-12);
        assert_eq!(sigma_of(&curve, 0.5), Sigma::Above(1.0));
        assert_eq!(Sigma::At(0.1875).to_string(), "0.188");
    }

    #[test]
    fn method_names_become_file_names() {
        assert_eq!(
            file_stem("depth255:noise=0.125,cell=8"),
            "depth255_noise_0.125_cell_8"
        );
        assert_eq!(file_stem("onnx:m/x.onnx"), "onnx_m_x.onnx");
    }
}
