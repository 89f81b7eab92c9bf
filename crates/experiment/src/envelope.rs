//! The safe-speed envelope (`simrun envelope`): how fast a depth method may fly before it fails
//! more than the ideal camera.
//!
//! An [`Envelope`] is a grid ([`crate::sweep::Grid`]) with one axis, the cruise speed: at every
//! speed the suite (its protocol, its routes) is flown with the ideal camera `depth255`, the
//! reference, always flown, and with each method, on the same flights. Cell `speed / method` is
//! `<out>/v<speed>/<method>.json` ([`speed_label`], [`crate::sweep::file_stem`]), flown, resumed
//! and checked as a sweep's cells are ([`crate::sweep::run`], [`crate::sweep::finished_cell`]).
//!
//! What it finds per method ([`Envelope::read`]): at each speed the paired test of its failures
//! against the reference's on the same flights (McNemar's exact one-sided p that the method fails
//! more, [`simrun_harness::stats::mcnemar_exact_one_sided`]); a speed *passes* when p >= 0.05. Its
//! **safe speed** ([`safe_speed`]) is the largest flown speed `s` such that it passes at every
//! flown speed <= `s`: a slower speed that fails ends the envelope there even where a faster one
//! passes (the per-speed verdicts show such a case). Its **10 % speed** ([`speed_reaching`]) is the
//! speed at which its pooled failure rate first reaches 10 %, linear between flown speeds (as a
//! ladder's noise-equivalent sigma is read, [`crate::sweep::sigma_of`]). The report and its figure
//! are `simrun-report`'s (`simrun_report::envelope`).

use crate::run::Progress;
use crate::spec::PlannerChoice;
use crate::sweep::{self, Axis, CellStats, Grid, Measure, Overrides, Sigma};
use anyhow::{Result, bail};
use std::path::PathBuf;

/// The reference: the ideal 255 m depth camera.
pub const REFERENCE: &str = "depth255";
/// The suite flown unless told: the measuring protocol on the ci routes.
pub const DEFAULT_SUITE: &str = "measuring-ci";
/// The speeds flown unless told (m/s).
pub const DEFAULT_SPEEDS: [f32; 4] = [3.0, 5.0, 8.0, 10.0];
/// A speed passes when the one-sided paired p is at least this.
pub const ALPHA: f64 = 0.05;
/// The failure rate whose speed the envelope reports.
pub const FAILURE_LEVEL: f64 = 0.10;

/// The fastest cruise speed the velocity controller flies (m/s): what an envelope may ask for.
pub fn max_speed() -> f32 {
    simrun_physics::ControllerGains::default().max_speed
}

/// An envelope as its caller states it.
#[derive(Clone, Debug)]
pub struct Envelope {
    /// The suite (a name in `scenarios/` or a file); its protocol unless `planner` is given.
    pub suite: String,
    /// Flights per map (default: the suite's).
    pub flights: Option<usize>,
    pub planner: Option<PlannerChoice>,
    /// The methods, beside the reference (as the command line's `--method` takes them, or
    /// `LABEL=METHOD@WEIGHTS`, or `python:NAME` for a callable flown from Python).
    pub methods: Vec<String>,
    /// Cruise speeds (m/s), flown in increasing order.
    pub speeds: Vec<f32>,
    /// Directory of the cells.
    pub out: PathBuf,
    /// The report (Markdown), its figure beside it (`.svg`, `.png`).
    pub report: PathBuf,
    /// The methods' latency (ms; the reference keeps its 0 ms). Needed for an ONNX model, whose
    /// measured inference time would differ from cell to cell.
    pub latency_ms: Option<f32>,
}

/// `v` and the speed, to two decimals without trailing zeros (`v3`, `v2.5`): a cell's folder.
pub fn speed_label(speed: f32) -> String {
    let s = format!("{speed:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("v{s}")
}

impl Envelope {
    /// The envelope with its speeds sorted and checked, the reference left out of `methods`
    /// (it is always flown), and its methods unique. Errors name the bad value.
    pub fn checked(mut self) -> Result<Envelope> {
        self.methods.retain(|m| m != REFERENCE);
        if self.methods.is_empty() {
            bail!("give at least one --method to fly beside the reference `{REFERENCE}`");
        }
        for (i, m) in self.methods.iter().enumerate() {
            if m.trim().is_empty() {
                bail!("--method: an empty method name");
            }
            if self.methods[..i]
                .iter()
                .any(|e| sweep::label_of(e) == sweep::label_of(m))
            {
                bail!("--method {m} is given twice");
            }
        }
        if self.speeds.is_empty() {
            bail!("--speeds: give at least one cruise speed (m/s)");
        }
        let max = max_speed();
        for &s in &self.speeds {
            if !(s.is_finite() && s > 0.0) {
                bail!("--speeds: {s} m/s is not a cruise speed; every speed must be above 0");
            }
            if s > max {
                bail!(
                    "--speeds: {s} m/s exceeds the velocity controller's {max} m/s (ControllerGains::max_speed)"
                );
            }
        }
        self.speeds.sort_by(f32::total_cmp);
        if let Some(w) = self
            .speeds
            .windows(2)
            .find(|w| speed_label(w[0]) == speed_label(w[1]))
        {
            bail!(
                "--speeds: {} and {} m/s are the same speed to 0.01 m/s (cell folder {})",
                w[0],
                w[1],
                speed_label(w[0])
            );
        }
        if let Some(l) = self.latency_ms
            && !(l.is_finite() && l >= 0.0)
        {
            bail!("--latency-ms must be >= 0, got {l}");
        }
        Ok(self)
    }

    /// The grid of the envelope: the speeds as its one axis, the reference first among its
    /// methods.
    pub fn grid(&self) -> Grid {
        Grid {
            name: "safe-speed envelope".into(),
            description: String::new(),
            suite: self.suite.clone(),
            flights: self.flights,
            out: self.out.clone(),
            report: self.report.clone(),
            methods: std::iter::once(REFERENCE.to_string())
                .chain(self.methods.iter().cloned())
                .collect(),
            reference: REFERENCE.into(),
            fixed: Overrides {
                planner: self.planner,
                ..Default::default()
            },
            axis: vec![Axis {
                name: "speed".into(),
                values: self
                    .speeds
                    .iter()
                    .map(|&s| Overrides {
                        label: Some(speed_label(s)),
                        cruise_speed: Some(s),
                        ..Default::default()
                    })
                    .collect(),
            }],
            select: None,
            also_against: vec![],
            ladder: None,
            detection: vec![],
            per_map: false,
            outcome: Measure::Failure,
            acceptance: None,
            closest: None,
            reference_design: None,
            method_latency_ms: self
                .latency_ms
                .map(|l| self.methods.iter().map(|m| (m.clone(), l)).collect())
                .unwrap_or_default(),
        }
    }

    /// The result file of a cell (`method`: an entry of `methods`, or the reference).
    pub fn cell_path(&self, speed: f32, method: &str) -> PathBuf {
        let grid = self.grid();
        let d = grid
            .designs()
            .into_iter()
            .find(|d| d.overrides.cruise_speed == Some(speed))
            .expect("a speed of the envelope");
        grid.cell_path(&d, method)
    }

    /// Check every method and setting before any flight: the suite and protocol at every speed,
    /// each method's plan (an unknown method, a bad ladder spec, a missing model or weights file),
    /// an ONNX model's latency given. Python callables are checked by the package that flies them.
    pub fn check(&self) -> Result<()> {
        let grid = self.grid();
        let designs = grid.designs();
        for d in &designs {
            grid.spec(d, REFERENCE, None)
                .suite_protocol()
                .map_err(|e| {
                    anyhow::anyhow!("at {} m/s: {e:#}", d.overrides.cruise_speed.unwrap_or(0.0))
                })?;
        }
        for m in &grid.methods {
            if grid
                .spec(&designs[0], m, None)
                .method
                .starts_with(sweep::PYTHON_PREFIX)
            {
                continue;
            }
            let plan = sweep::cell_plan(&grid, &designs[0], m, None)
                .map_err(|e| anyhow::anyhow!("--method {m}: {}", crate::error_line(&e)))?;
            if plan.measured_latency_ms.is_some() && self.latency_ms.is_none() {
                bail!(
                    "--method {m}: an ONNX model needs --latency-ms in an envelope (its measured inference time differs from run to run, and every speed's cell, resumed or reported again, must fly with the same; the reference keeps its 0 ms)"
                );
            }
        }
        Ok(())
    }

    /// Cells already begun or finished (a result file or a journal): what a run without
    /// `resume` refuses to write over.
    pub fn existing_cells(&self) -> Vec<PathBuf> {
        let grid = self.grid();
        let mut out = vec![];
        for d in grid.designs() {
            for m in &grid.methods {
                let p = grid.cell_path(&d, m);
                if p.exists() || p.with_extension("jsonl").exists() {
                    out.push(p);
                }
            }
        }
        out
    }

    /// Fly every cell not yet finished (speeds slowest first, the reference first at each),
    /// after [`Envelope::check`]. Without `resume`, cells already begun or finished are an error
    /// naming the first. A Python callable's cells (`python:NAME`) are not flown here: a note
    /// names each one missing (the package's `simrun.envelope` flies them). Returns the number of
    /// cells flown now. A `stop` ends it as it ends a sweep ([`sweep::run`]).
    pub fn run(
        &self,
        threads: Option<usize>,
        resume: bool,
        progress: &dyn Progress,
        stop: &simrun_harness::Stop,
    ) -> Result<usize> {
        self.check()?;
        if !resume && let Some(p) = self.existing_cells().first() {
            bail!(
                "{} exists: the envelope under {} is begun; pass --resume to continue it (finished cells are not flown again), or --report-only",
                p.display(),
                self.out.display()
            );
        }
        let grid = self.grid();
        let (python, flown): (Vec<String>, Vec<String>) =
            grid.methods.iter().cloned().partition(|m| is_python(m));
        let n = sweep::run(&grid, &flown, threads, progress, stop)?;
        for d in grid.designs() {
            for m in &python {
                if sweep::finished_cell(&grid, &d, m)?.is_none() {
                    progress.note(&format!(
                        "{} is not flown: a Python callable's cells are flown from Python (simrun.envelope)",
                        grid.cell_path(&d, m).display()
                    ));
                }
            }
        }
        Ok(n)
    }

    /// The cells not yet finished (a Python callable's left out) as their runs and result files,
    /// in flying order: what a scheduler flies (`simrun envelope --slurm-shards`, one job array
    /// per cell through [`crate::slurm`], each merged into its cell's file).
    pub fn pending(&self) -> Result<Vec<(crate::spec::RunSpec, PathBuf)>> {
        self.check()?;
        let grid = self.grid();
        let mut out = vec![];
        for d in grid.designs() {
            for m in grid.methods.iter().filter(|m| !is_python(m)) {
                if sweep::finished_cell(&grid, &d, m)?.is_none() {
                    out.push((grid.spec(&d, m, None), grid.cell_path(&d, m)));
                }
            }
        }
        Ok(out)
    }

    /// Every finished cell, paired with the reference at its speed, and each method's verdicts.
    pub fn read(&self) -> Result<Stats> {
        let grid = self.grid();
        let designs = sweep::read(&grid)?;
        let curves = grid
            .methods
            .iter()
            .enumerate()
            .map(|(i, m)| Curve {
                label: sweep::label_of(m),
                reference: i == 0,
                points: self
                    .speeds
                    .iter()
                    .zip(&designs)
                    .map(|(&s, d)| (s, d.cells[i].clone()))
                    .collect(),
            })
            .collect();
        Ok(Stats { curves })
    }
}

/// Whether a method entry names a Python callable's cells (`python:NAME`).
pub fn is_python(entry: &str) -> bool {
    entry.starts_with(sweep::PYTHON_PREFIX)
}

/// What an envelope found.
#[derive(Clone)]
pub struct Stats {
    /// The reference's curve first, then each method's.
    pub curves: Vec<Curve>,
}

/// One method's cells, speed by speed (`None`: not finished).
#[derive(Clone)]
pub struct Curve {
    pub label: String,
    /// The reference's own curve (its cells are not tested against themselves).
    pub reference: bool,
    pub points: Vec<(f32, Option<CellStats>)>,
}

/// Whether a method's cell passes: it does not fail more than the reference on the same flights
/// (one-sided McNemar exact p >= [`ALPHA`]).
pub fn passes(c: &CellStats) -> bool {
    one_sided_p(c) >= ALPHA
}

/// The one-sided McNemar exact p that the cell fails more than the reference.
pub fn one_sided_p(c: &CellStats) -> f64 {
    simrun_harness::stats::mcnemar_exact_one_sided(c.only_ref, c.only_this)
}

/// A method's safe speed (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SafeSpeed {
    /// Every flown speed up to this one passes, and the next flown speed fails.
    Up(f32),
    /// Every flown speed passes: safe up to the fastest flown, perhaps beyond.
    All(f32),
    /// The slowest flown speed already fails.
    NoSpeed(f32),
    /// A cell is not finished at this speed, every slower one passing (the fastest of them, if
    /// any).
    Waits { at: f32, passed: Option<f32> },
}

impl std::fmt::Display for SafeSpeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SafeSpeed::Up(s) => write!(f, "**{s} m/s**"),
            SafeSpeed::All(s) => write!(f, "**{s} m/s** (every speed flown passes)"),
            SafeSpeed::NoSpeed(s) => write!(f, "**none** (fails more already at {s} m/s)"),
            SafeSpeed::Waits {
                at,
                passed: Some(p),
            } => {
                write!(f, "at least {p} m/s (waits for the cell at {at} m/s)")
            }
            SafeSpeed::Waits { at, passed: None } => write!(f, "waits for the cell at {at} m/s"),
        }
    }
}

/// The safe speed of per-speed verdicts (`(speed, passes)`, slowest first; `None`: not flown):
/// the largest speed `s` such that every speed <= `s` passes.
pub fn safe_speed(verdicts: &[(f32, Option<bool>)]) -> SafeSpeed {
    let mut passed = None;
    for &(s, v) in verdicts {
        match v {
            Some(true) => passed = Some(s),
            Some(false) => return passed.map_or(SafeSpeed::NoSpeed(s), SafeSpeed::Up),
            None => return SafeSpeed::Waits { at: s, passed },
        }
    }
    match passed {
        Some(s) => SafeSpeed::All(s),
        // No speeds at all: nothing is known.
        None => SafeSpeed::Waits {
            at: 0.0,
            passed: None,
        },
    }
}

/// The speed at which a curve of pooled failure rates (`(speed, rate)`, slowest first) first
/// reaches `level`: linear between the flown speeds around the crossing (the rate at the slower
/// taken as the highest at any speed up to it, so that a dip is not crossed twice); at or below
/// the slowest speed when its rate already reaches `level` ([`Sigma::Below`]), beyond the fastest
/// when no rate does ([`Sigma::Above`]). [`crate::sweep::sigma_of`], read in m/s.
pub fn speed_reaching(curve: &[(f32, f64)], level: f64) -> Sigma {
    let c: Vec<(f64, f64)> = curve.iter().map(|&(s, r)| (s as f64, r)).collect();
    sweep::sigma_of(&c, level)
}

/// A [`speed_reaching`] result in words: `<= 3 m/s`, `6.40 m/s`, `> 10 m/s`.
pub fn speed_words(s: Sigma) -> String {
    match s {
        Sigma::Below(v) => format!("<= {v} m/s"),
        Sigma::At(v) => format!("{v:.2} m/s"),
        Sigma::Above(v) => format!("> {v} m/s"),
    }
}

impl Curve {
    /// The verdict at each speed (`None`: not flown; the reference's always `None`).
    pub fn verdicts(&self) -> Vec<(f32, Option<bool>)> {
        self.points
            .iter()
            .map(|(s, c)| (*s, c.as_ref().filter(|_| !self.reference).map(passes)))
            .collect()
    }

    /// The safe speed (`None` for the reference).
    pub fn safe_speed(&self) -> Option<SafeSpeed> {
        (!self.reference).then(|| safe_speed(&self.verdicts()))
    }

    /// The speed at which the pooled failure rate first reaches [`FAILURE_LEVEL`] (`None` while
    /// a cell is not finished).
    pub fn level_speed(&self) -> Option<Sigma> {
        let curve: Option<Vec<(f32, f64)>> = self
            .points
            .iter()
            .map(|(s, c)| c.as_ref().map(|c| (*s, c.pooled.failure_rate())))
            .collect();
        curve.map(|c| speed_reaching(&c, FAILURE_LEVEL))
    }
}

/// Parse `--speeds 3,5,8` values (the command line's value parser).
pub fn parse_speed(s: &str) -> Result<f32, String> {
    s.trim()
        .parse::<f32>()
        .map_err(|_| format!("`{s}` is not a speed in m/s"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn the_safe_speed_ends_at_the_first_speed_that_fails() {
        let v = |x: &[(f32, Option<bool>)]| safe_speed(x);
        let t = Some(true);
        let f = Some(false);
        assert_eq!(
            v(&[(3.0, t), (5.0, t), (8.0, f), (10.0, f)]),
            SafeSpeed::Up(5.0)
        );
        // A slower speed fails and a faster one passes: the envelope ends below the failure.
        assert_eq!(
            v(&[(3.0, t), (5.0, f), (8.0, t), (10.0, t)]),
            SafeSpeed::Up(3.0)
        );
        assert_eq!(v(&[(3.0, f), (5.0, t)]), SafeSpeed::NoSpeed(3.0));
        assert_eq!(v(&[(3.0, t), (5.0, t)]), SafeSpeed::All(5.0));
        assert_eq!(
            v(&[(3.0, t), (5.0, None), (8.0, f)]),
            SafeSpeed::Waits {
                at: 5.0,
                passed: Some(3.0)
            }
        );
        assert_eq!(
            v(&[(3.0, None)]),
            SafeSpeed::Waits {
                at: 3.0,
                passed: None
            }
        );
        assert_eq!(SafeSpeed::Up(5.0).to_string(), "**5 m/s**");
        assert_eq!(
            SafeSpeed::NoSpeed(3.0).to_string(),
            "**none** (fails more already at 3 m/s)"
        );
    }

    #[test]
    fn a_speed_passes_unless_the_method_fails_more_at_five_percent() {
        let cell = |b: usize, c: usize| CellStats {
            label: "m".into(),
            maps: vec![],
            pooled: simrun_harness::Summary::of(&[]),
            only_ref: b,
            only_this: c,
            map_pairs: vec![],
            also: vec![],
        };
        // 5 of 5 discordant flights the method's: p = 2^-5 = 0.031 < 0.05.
        assert!(!passes(&cell(0, 5)));
        // 4 of 4: p = 0.0625, not significant at this size.
        assert!(passes(&cell(0, 4)));
        // Failing less is never failing more.
        assert!(passes(&cell(9, 0)));
        assert!(passes(&cell(0, 0)));
    }

    #[test]
    fn the_ten_percent_speed_is_interpolated_between_flown_speeds() {
        let at = |c: &[(f32, f64)]| speed_reaching(c, FAILURE_LEVEL);
        // 4 % at 5 m/s, 16 % at 8 m/s: 10 % half way, at 6.5 m/s.
        match at(&[(3.0, 0.0), (5.0, 0.04), (8.0, 0.16), (10.0, 0.5)]) {
            Sigma::At(s) => assert!((s - 6.5).abs() < 1e-9, "{s}"),
            other => panic!("{other:?}"),
        }
        // Reached already at the slowest speed; never reached.
        assert_eq!(at(&[(3.0, 0.12), (5.0, 0.3)]), Sigma::Below(3.0));
        assert_eq!(at(&[(3.0, 0.0), (10.0, 0.09)]), Sigma::Above(10.0));
        // A dip is not crossed twice: from the highest rate so far (8 % at 5 m/s) to 20 % at 10.
        match at(&[(3.0, 0.0), (5.0, 0.08), (8.0, 0.02), (10.0, 0.20)]) {
            Sigma::At(s) => assert!((s - (8.0 + 2.0 * 2.0 / 12.0)).abs() < 1e-9, "{s}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(speed_words(Sigma::Below(3.0)), "<= 3 m/s");
        assert_eq!(speed_words(Sigma::At(6.5)), "6.50 m/s");
        assert_eq!(speed_words(Sigma::Above(10.0)), "> 10 m/s");
    }

    fn envelope(methods: &[&str], speeds: &[f32]) -> Result<Envelope> {
        Envelope {
            suite: "ci".into(),
            flights: Some(1),
            planner: None,
            methods: methods.iter().map(|s| s.to_string()).collect(),
            speeds: speeds.to_vec(),
            out: "o".into(),
            report: "o/envelope.md".into(),
            latency_ms: None,
        }
        .checked()
    }

    #[test]
    fn speeds_and_methods_are_checked_and_cells_named() {
        let e = envelope(
            &["depth255", "constant", "depth255:noise=0.25"],
            &[8.0, 3.0, 2.5],
        )
        .unwrap();
        assert_eq!(e.speeds, [2.5, 3.0, 8.0]);
        assert_eq!(e.methods, ["constant", "depth255:noise=0.25"]);
        assert_eq!(
            e.cell_path(2.5, "depth255:noise=0.25"),
            Path::new("o/v2.5/depth255_noise_0.25.json")
        );
        assert_eq!(e.cell_path(8.0, REFERENCE), Path::new("o/v8/depth255.json"));
        let g = e.grid();
        assert_eq!(g.methods[0], REFERENCE);
        let d = g.designs();
        assert_eq!(g.spec(&d[2], "constant", None).cruise_speed, Some(8.0));
        for (m, s, needle) in [
            (vec!["constant"], vec![0.0], "above 0"),
            (vec!["constant"], vec![-3.0], "above 0"),
            (
                vec!["constant"],
                vec![10.5],
                "exceeds the velocity controller's 10 m/s",
            ),
            (vec!["constant"], vec![], "at least one cruise speed"),
            (vec![], vec![3.0], "at least one --method"),
            (vec!["depth255"], vec![3.0], "at least one --method"),
            (vec!["constant", "constant"], vec![3.0], "twice"),
            (vec!["constant"], vec![3.0, 3.001], "same speed"),
        ] {
            let e = envelope(&m, &s).unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
        assert_eq!(speed_label(10.0), "v10");
        assert_eq!(speed_label(0.5), "v0.5");
        assert_eq!(speed_label(3.25), "v3.25");
    }
}
