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
//! The report ([`report`]) gives, per design and method, success, collision and timeout with 95 %
//! Wilson intervals (maps pooled, and success per map), and McNemar's exact test on failures (not
//! reaching the goal) of each method against the reference, pooled over maps, with its z
//! (`(c - b) / sqrt(b + c)`, `c` the flights only the method fails). The statistics are
//! [`simrun_harness::stats`]'s, the plot [`simrun_record::rate_plot_with`]'s.
//!
//! A grid's `[select]` table ([`Select`]) is a selection rule fixed before any flight: a design is
//! admissible when the reference succeeds on at least `min_success` of each map's flights and the
//! floor method fails on at least `min_floor_failure` of all flights; among admissible designs the
//! one with the largest pooled z of the target method wins, ties broken by the tie method's z, then
//! by the grid's order. With no admissible design the rule says so and chooses among the designs
//! admissible at `fallback_min_success`.

use crate::run::{Progress, read_results};
use crate::spec::{PlannerChoice, RunSpec};
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use simrun_harness::{AltitudeMode, MapRun, ResultFile, Summary, stats};
use simrun_methods::DepthUnits;
use std::path::{Path, PathBuf};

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
    /// The methods every design is flown with.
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
    /// Methods every other is also paired with, beside the reference (z and p columns of their own).
    #[serde(default)]
    pub also_against: Vec<String>,
    /// A ladder of known noise (see [`Ladder`]): each other method's noise-equivalent sigma.
    pub ladder: Option<Ladder>,
    /// A table of every cell on every map (success, collision and timeout with intervals).
    #[serde(default)]
    pub per_map: bool,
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
    /// The method whose pooled paired z against the reference is maximised.
    pub target: String,
    /// The method whose z breaks ties.
    pub tie: String,
}

/// One design: its label and overrides.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub label: String,
    pub overrides: Overrides,
}

impl Grid {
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
            if !self.methods.contains(m) {
                return Err(format!(
                    "also_against names `{m}`, which is not one of `methods`"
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
        if let Some(s) = &self.select {
            for m in [&s.floor, &s.target, &s.tie] {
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

    /// The run of one cell.
    pub fn spec(&self, design: &Design, method: &str, threads: Option<usize>) -> RunSpec {
        let o = &design.overrides;
        RunSpec {
            map: "all".into(),
            method: method.into(),
            suite: self.suite.clone(),
            flights: self.flights,
            threads,
            latency_ms: o.latency_ms,
            planner: o.planner,
            threat_distance: o.threat_distance,
            depth_units: o.depth_units,
            cruise_speed: o.cruise_speed,
            altitude_mode: o.altitude_mode,
            canopy: o.canopy,
            ..Default::default()
        }
    }

    /// The result file of a cell.
    pub fn cell_path(&self, design: &Design, method: &str) -> PathBuf {
        self.out
            .join(&design.label)
            .join(format!("{}.json", file_stem(method)))
    }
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
    let plan = grid
        .spec(d, method, None)
        .plan()
        .with_context(|| format!("grid `{}`, design `{}`", grid.name, d.label))?;
    let want = plan.identity();
    let got = serde_json::json!({
        "suite": f.suite,
        "method": f.method,
        "weights": f.weights,
        "settings": f.settings,
        "maps": f.runs.iter().map(|r| &r.map).collect::<Vec<_>>(),
    });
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

/// Fly every cell not yet finished, in the grid's order (designs, then methods), resuming cells
/// with a journal. Returns the number of cells flown now.
pub fn run(grid: &Grid, threads: Option<usize>, progress: &dyn Progress) -> Result<usize> {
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
    for d in &designs {
        for m in &grid.methods {
            k += 1;
            let out = grid.cell_path(d, m);
            if finished_cell(grid, d, m)?.is_some() {
                continue;
            }
            progress.note(&format!("cell {k}/{total}: {} / {m}", d.label));
            let plan = grid
                .spec(d, m, threads)
                .plan()
                .with_context(|| format!("grid `{}`, design `{}`", grid.name, d.label))?;
            plan.execute(
                Some(&out),
                true,
                &crate::record::RecordOpts::default(),
                progress,
            )
            .with_context(|| format!("cell {} / {m}", d.label))?;
            flown += 1;
        }
    }
    Ok(flown)
}

/// One method's outcomes in one design.
#[derive(Clone, Debug)]
pub struct CellStats {
    pub method: String,
    pub maps: Vec<(String, Summary)>,
    pub pooled: Summary,
    /// Failures paired with the reference, maps pooled: flights only the reference fails, only
    /// this method fails.
    pub only_ref: usize,
    pub only_this: usize,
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

    /// McNemar's exact two-sided p on failures against the reference.
    pub fn p(&self) -> f64 {
        stats::mcnemar_exact(self.only_ref, self.only_this)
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

/// Flights only `a` fails and only `b` fails, maps pooled.
fn paired_failures(a: &ResultFile, b: &ResultFile, design: &str) -> Result<(usize, usize)> {
    let (mut x, mut y) = (0, 0);
    for run in &b.runs {
        let Some(ra) = a.runs.iter().find(|r| r.map == run.map) else {
            bail!("design {design}: {} has no run of {}", a.method, run.map);
        };
        let p = simrun_harness::compare(ra, run).map_err(anyhow::Error::msg)?;
        x += p.fail_only_a;
        y += p.fail_only_b;
    }
    Ok((x, y))
}

/// Read every finished cell of the grid and pair it with its design's reference (and the grid's
/// `also_against` methods).
pub fn read(grid: &Grid) -> Result<Vec<DesignStats>> {
    let mut out = vec![];
    for d in grid.designs() {
        let files: Vec<Option<ResultFile>> = grid
            .methods
            .iter()
            .map(|m| finished_cell(grid, &d, m))
            .collect::<Result<_>>()?;
        let at = |name: &str| grid.methods.iter().position(|m| m == name);
        let reference = at(&grid.reference).and_then(|i| files[i].clone());
        let also: Vec<Option<ResultFile>> = grid
            .also_against
            .iter()
            .map(|m| at(m).and_then(|i| files[i].clone()))
            .collect();
        let mut cells = vec![];
        for f in &files {
            let Some(f) = f else {
                cells.push(None);
                continue;
            };
            let (b, c) = match &reference {
                Some(r) => paired_failures(r, f, &d.label)?,
                None => (0, 0),
            };
            let also = also
                .iter()
                .map(|a| {
                    a.as_ref()
                        .map(|a| paired_failures(a, f, &d.label))
                        .transpose()
                })
                .collect::<Result<Vec<_>>>()?;
            cells.push(Some(CellStats {
                method: f.method.clone(),
                maps: f
                    .runs
                    .iter()
                    .map(|r| (r.map.clone(), r.summary.clone()))
                    .collect(),
                pooled: pooled(&f.runs),
                only_ref: b,
                only_this: c,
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
    let (ri, fi, ti, ki) = (
        idx(&grid.reference)?,
        idx(&sel.floor)?,
        idx(&sel.target)?,
        idx(&sel.tie)?,
    );
    if designs.iter().any(|d| d.cells.iter().any(Option::is_none)) {
        return None;
    }
    let cell = |d: &DesignStats, i: usize| d.cells[i].clone().expect("complete");
    let ok = |d: &DesignStats, min: f64| {
        cell(d, ri)
            .maps
            .iter()
            .all(|(_, s)| s.success_rate() >= min)
            && cell(d, fi).pooled.failure_rate() >= sel.min_floor_failure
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
    let mut chosen: Option<usize> = None;
    for i in pool {
        let better = match chosen {
            None => true,
            Some(j) => {
                let (a, b) = (&designs[i], &designs[j]);
                let (za, zb) = (cell(a, ti).z(), cell(b, ti).z());
                za > zb || (za == zb && cell(a, ki).z() > cell(b, ki).z())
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

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

fn pct_ci(k: f64, ci: [f64; 2]) -> String {
    format!("{} [{}, {}]", pct(k), pct(ci[0]), pct(ci[1]))
}

/// The grid's report (Markdown) and the rows of its plot (pooled failure rate per design and
/// method).
pub fn report(grid: &Grid, grid_path: &Path) -> Result<(String, Vec<simrun_record::RateRow>)> {
    let designs = read(grid)?;
    let total = designs.len() * grid.methods.len();
    let done = designs
        .iter()
        .map(|d| d.cells.iter().flatten().count())
        .sum::<usize>();
    let mut md = format!("# {}\n\n", grid.name);
    if !grid.description.is_empty() {
        md += &format!("{}\n\n", grid.description);
    }
    md += &format!(
        "Written by `simrun sweep {}` from the result files under `{}/` ({done} of {total} cells \
         finished); suite `{}`{}. Success: reached the goal; failure: a collision or a timeout. \
         Rates in %, with 95 % Wilson intervals. z and p: McNemar's exact test on failures \
         against `{}` on the same flights, maps pooled (z > 0: fails more).\n\n",
        grid_path.display(),
        grid.out.display(),
        grid.suite,
        grid.flights
            .map_or(String::new(), |n| format!(", {n} flights per map")),
        grid.reference,
    );
    let selection = grid.select.as_ref().map(|s| (s, select(grid, s, &designs)));
    if let Some((s, sel)) = &selection {
        md += &format!(
            "Selection rule (fixed in the grid file before any flight): a design is admissible when \
             `{}` succeeds on at least {} % of each map's flights and `{}` fails on at least {} % \
             of all flights; among admissible designs the largest z of `{}` wins, ties broken by \
             the z of `{}`. With none admissible, the same among designs where `{}` succeeds on at \
             least {} % of each map's flights.\n\n",
            grid.reference,
            pct(s.min_success),
            s.floor,
            pct(s.min_floor_failure),
            s.target,
            s.tie,
            grid.reference,
            pct(s.fallback_min_success),
        );
        match sel {
            None => md += "**Selection:** waits until every cell is finished.\n\n",
            Some(sel) => {
                let names = |v: &[usize]| {
                    v.iter()
                        .map(|&i| format!("`{}`", designs[i].design.label))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                md += &format!(
                    "**Admissible designs:** {}.\n\n",
                    if sel.admissible.is_empty() {
                        "none".into()
                    } else {
                        names(&sel.admissible)
                    }
                );
                md += &match (sel.chosen, sel.fallback) {
                    (Some(i), false) => {
                        format!("**Chosen:** `{}`.\n\n", designs[i].design.label)
                    }
                    (Some(i), true) => format!(
                        "**No design is admissible.** Chosen among those admissible at {} %: `{}`.\n\n",
                        pct(s.fallback_min_success),
                        designs[i].design.label
                    ),
                    (None, _) => "**No design is admissible, even at the fallback.**\n\n".into(),
                };
            }
        }
    }
    // The summary: one row per design.
    let short = |m: &str| format!("`{m}`");
    md += "| design | ";
    md += &grid
        .methods
        .iter()
        .map(|m| format!("{} fail % [CI]", short(m)))
        .collect::<Vec<_>>()
        .join(" | ");
    md += &format!(" | `{}` success % per map (min) |", grid.reference);
    let others: Vec<&String> = grid
        .methods
        .iter()
        .filter(|m| **m != grid.reference)
        .collect();
    for m in &others {
        md += &format!(" z {} |", short(m));
    }
    md += "\n|---|";
    md += &"---|".repeat(grid.methods.len() + 1 + others.len());
    md += "\n";
    let ri = grid
        .methods
        .iter()
        .position(|m| *m == grid.reference)
        .unwrap_or(0);
    for (i, d) in designs.iter().enumerate() {
        let mark = match &selection {
            Some((_, Some(sel))) if sel.chosen == Some(i) => " **(chosen)**",
            Some((_, Some(sel))) if sel.admissible.contains(&i) => " (admissible)",
            _ => "",
        };
        md += &format!("| {}{mark} |", d.design.label);
        for c in &d.cells {
            md += &match c {
                Some(c) => format!(
                    " {} |",
                    pct_ci(c.pooled.failure_rate(), c.pooled.failure_ci95())
                ),
                None => " not flown |".into(),
            };
        }
        md += &match &d.cells[ri] {
            Some(c) => {
                let per: Vec<f64> = c.maps.iter().map(|(_, s)| s.success_rate()).collect();
                let min = per.iter().cloned().fold(1.0, f64::min);
                format!(
                    " {} ({}) |",
                    per.iter().map(|v| pct(*v)).collect::<Vec<_>>().join(" / "),
                    pct(min)
                )
            }
            None => " - |".into(),
        };
        for (j, c) in d.cells.iter().enumerate() {
            if j == ri {
                continue;
            }
            md += &match c {
                Some(c) => format!(" {:+.2} (p {:.2e}) |", c.z(), c.p()),
                None => " - |".into(),
            };
        }
        md += "\n";
    }
    // Pairs against the grid's other comparison methods.
    for (k, against) in grid.also_against.iter().enumerate() {
        md += &format!(
            "\nPaired with `{against}` (McNemar's exact test on failures, maps pooled; z > 0: fails more than `{against}`):\n\n| design |"
        );
        let rest: Vec<(usize, &String)> = grid
            .methods
            .iter()
            .enumerate()
            .filter(|(_, m)| *m != against)
            .collect();
        for (_, m) in &rest {
            md += &format!(" {} |", short(m));
        }
        md += "\n|---|";
        md += &"---|".repeat(rest.len());
        md += "\n";
        for d in &designs {
            md += &format!("| {} |", d.design.label);
            for (j, _) in &rest {
                md += &match d.cells[*j].as_ref().and_then(|c| c.also[k]) {
                    Some((b, c)) => format!(
                        " {:+.2} (p {:.2e}; {b} / {c}) |",
                        z_of(b, c),
                        stats::mcnemar_exact(b, c)
                    ),
                    None => " - |".into(),
                };
            }
            md += "\n";
        }
    }
    if let Some(l) = &grid.ladder {
        md += &ladder_section(grid, l, &designs);
    }
    // The detail: one row per design and method.
    md += "\n## Every cell\n\nSuccess, collision and timeout, maps pooled, and success per map (in the suite's map order).\n\n";
    md += "| design | method | flights | success % | collision % | timeout % | success % per map | only ref. fails | only this fails |\n";
    md += "|---|---|---|---|---|---|---|---|---|\n";
    let mut rows = vec![];
    for d in &designs {
        for (m, c) in grid.methods.iter().zip(&d.cells) {
            let Some(c) = c else {
                md += &format!("| {} | `{m}` | not flown | | | | | | |\n", d.design.label);
                continue;
            };
            let p = &c.pooled;
            md += &format!(
                "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} |\n",
                d.design.label,
                c.method,
                p.flights,
                pct_ci(p.success_rate(), p.success_ci95()),
                pct_ci(p.collision_rate, p.collision_rate_ci95),
                pct_ci(p.timeout_rate(), p.timeout_ci95()),
                c.maps
                    .iter()
                    .map(|(_, s)| pct(s.success_rate()))
                    .collect::<Vec<_>>()
                    .join(" / "),
                c.only_ref,
                c.only_this
            );
            let ci = p.failure_ci95();
            rows.push(simrun_record::RateRow {
                map: d.design.label.clone(),
                method: m.clone(),
                rate: p.failure_rate(),
                lo: ci[0],
                hi: ci[1],
            });
        }
    }
    if grid.per_map {
        md += "\n## Every cell on every map\n\nSuccess, collision and timeout in %, with 95 % Wilson intervals.\n\n";
        md += "| design | method | map | flights | success % | collision % | timeout % |\n";
        md += "|---|---|---|---|---|---|---|\n";
        for d in &designs {
            for c in d.cells.iter().flatten() {
                for (map, s) in &c.maps {
                    md += &format!(
                        "| {} | `{}` | {} | {} | {} | {} | {} |\n",
                        d.design.label,
                        c.method,
                        map,
                        s.flights,
                        pct_ci(s.success_rate(), s.success_ci95()),
                        pct_ci(s.collision_rate, s.collision_rate_ci95),
                        pct_ci(s.timeout_rate(), s.timeout_ci95())
                    );
                }
            }
        }
    }
    if !rows.is_empty() {
        let stem = grid
            .report
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        md += &format!("\n![Failure rate per design and method]({stem}.svg)\n");
    }
    Ok((md, rows))
}

/// The ladder's section of a report: per design, the ladder's curve (pooled failure rate against
/// sigma) and each other method's noise-equivalent sigma with its interval.
fn ladder_section(grid: &Grid, l: &Ladder, designs: &[DesignStats]) -> String {
    let at = |name: &str| grid.methods.iter().position(|m| m == name);
    let mut md = format!(
        "\n## Noise-equivalent sigma\n\nEach method's pooled failure rate read off the ladder's curve \
         ({}; the rung of sigma `s` multiplies each 16 x 16 block's metres by `exp(s z)`), linear in \
         sigma between the first two rungs that bracket it; in brackets the same for the ends of its \
         95 % interval. `<= s`: at or below the first rung's rate; `> s`: above every rung's.\n\n",
        l.methods
            .iter()
            .zip(&l.sigmas)
            .map(|(m, s)| format!("`{m}` {s}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let others: Vec<&String> = grid
        .methods
        .iter()
        .filter(|m| !l.methods.contains(m))
        .collect();
    md += "| design | ladder fail % (by sigma) |";
    for m in &others {
        md += &format!(" `{m}` |");
    }
    md += "\n|---|---|";
    md += &"---|".repeat(others.len());
    md += "\n";
    for d in designs {
        let curve: Option<Vec<(f64, f64)>> = l
            .methods
            .iter()
            .zip(&l.sigmas)
            .map(|(m, s)| {
                at(m)
                    .and_then(|i| d.cells[i].as_ref())
                    .map(|c| (*s, c.pooled.failure_rate()))
            })
            .collect();
        let Some(curve) = curve else {
            md += &format!(
                "| {} | not flown |{}\n",
                d.design.label,
                " - |".repeat(others.len())
            );
            continue;
        };
        md += &format!(
            "| {} | {} |",
            d.design.label,
            curve
                .iter()
                .map(|(_, f)| pct(*f))
                .collect::<Vec<_>>()
                .join(" / ")
        );
        for m in &others {
            md += &match at(m).and_then(|i| d.cells[i].as_ref()) {
                Some(c) => {
                    let [lo, hi] = c.pooled.failure_ci95();
                    format!(
                        " {} [{}, {}] |",
                        sigma_of(&curve, c.pooled.failure_rate()),
                        sigma_of(&curve, lo),
                        sigma_of(&curve, hi)
                    )
                }
                None => " - |".into(),
            };
        }
        md += "\n";
    }
    md
}

/// Write the grid's report and its plot.
pub fn write_report(grid: &Grid, grid_path: &Path) -> Result<PathBuf> {
    let (md, rows) = report(grid, grid_path)?;
    if let Some(dir) = grid.report.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&grid.report, md)
        .with_context(|| format!("cannot write {}", grid.report.display()))?;
    if !rows.is_empty() {
        simrun_record::rate_plot_with(
            &grid.report.with_extension("svg"),
            &grid.report.with_extension("png"),
            &rows,
            &simrun_record::PlotText {
                title: "Failure rate (collision or timeout) per design and method, maps pooled (95 % interval)",
                x: "design",
                y: "failure rate (%)",
            },
        )?;
    }
    Ok(grid.report.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRID: &str = r#"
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

    fn grid(text: &str) -> Result<Grid, String> {
        let g: Grid = toml::from_str(text).map_err(|e| e.to_string())?;
        g.check()?;
        Ok(g)
    }

    #[test]
    fn designs_are_every_combination_in_order_with_the_fixed_settings() {
        let g = grid(GRID).unwrap();
        let d = g.designs();
        let labels: Vec<&str> = d.iter().map(|d| d.label.as_str()).collect();
        assert_eq!(
            labels,
            ["clearance-3", "clearance-5", "maxsum-3", "maxsum-5"]
        );
        assert_eq!(d[1].overrides.planner, Some(PlannerChoice::Clearance));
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
            (Some(PlannerChoice::Paper), Some(3.0), Some(2), "all")
        );
        assert_eq!(
            g.cell_path(&d[0], "depth255:noise=0.25"),
            Path::new("o/clearance-3/depth255_noise_0.25.json")
        );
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
        ] {
            let e = grid(&edit).unwrap_err();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    fn summary(flights: usize, reached: usize) -> Summary {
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
    fn design(
        label: &str,
        reference: [usize; 2],
        (b, c): (usize, usize),
        floor: usize,
    ) -> DesignStats {
        let cell = |method: &str, maps: [usize; 2], b: usize, c: usize| {
            Some(CellStats {
                method: method.into(),
                maps: vec![
                    ("a".into(), summary(10, maps[0])),
                    ("b".into(), summary(10, maps[1])),
                ],
                pooled: summary(20, maps[0] + maps[1]),
                only_ref: b,
                only_this: c,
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
