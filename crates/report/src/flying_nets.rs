//! Issue 50's report, `results/flying-nets.md`: the training experiment of
//! `scenarios/nets-training.sh` read from what it left. Its stages (today's `ours`, the 2x2 arms A-D,
//! the DAgger rounds 1-3) with success, collision and timeout, paired McNemar against today's
//! `ours` and against the stage each started from, and each one's noise-equivalent sigma; the
//! pre-registered hypotheses H1-H3 checked; the checkpoint rule's scores and the best arm; each
//! arm's error by distance; the learning curves; the final weights on the measured grid's flights
//! and whether they replace `ours.bin`; and the figure of failure by round with the ideal camera
//! and the noise rungs drawn as references.
//!
//! Inputs, all written by other commands: the rounds' grid (`scenarios/nets-dagger-grid.toml`,
//! whose cells include the arms grid's), the final grid (`scenarios/nets-final-grid.toml`), and the
//! training folder (`results/flying-nets/training/`: `checkpoints.json` of `simrun openloop`, and
//! `<stage>.log.jsonl` of `simrun train`). What is not there yet reads "not flown" / "waits". It must
//! not fly, train or evaluate.

use crate::curves::{Epoch, read_log};
use crate::sweep::{equivalent, ladder_curve};
use anyhow::{Context, Result};
use simrun_experiment::sweep::{
    DesignStats, Grid, Measure, finished_cell, label_of, paired, read, z_of,
};
use simrun_harness::{ResultFile, Summary, stats};
use simrun_learning::openloop::Evaluated;
use simrun_record::{LineChart, Series};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where the report reads and writes (`simrun nets-report`'s defaults are the committed layout).
#[derive(Clone, Debug)]
pub struct Spec {
    /// The rounds' grid, whose methods are every stage and the noise ladder.
    pub grid: PathBuf,
    /// The final weights' grid (the measured grid's flights).
    pub final_grid: PathBuf,
    /// The training folder: checkpoints.json and the stages' logs.
    pub training: PathBuf,
    /// The report; its figures go beside it (`<stem>.svg`/`.png`, `<stem>-curves.svg`/`.png`).
    pub out: PathBuf,
}

/// The stages in order: label, data, encoding (as scenarios/nets-training.sh fixed them).
pub const STAGES: [(&str, &str, &str); 8] = [
    ("ours", "max-sum (today's weights, 14 epochs)", "linear"),
    ("arm-A", "max-sum", "linear"),
    ("arm-B", "protocol (expert)", "linear"),
    ("arm-C", "max-sum", "log"),
    ("arm-D", "protocol (expert)", "log"),
    (
        "round-1",
        "the best arm's + round 1's takeover frames",
        "the best arm's",
    ),
    ("round-2", "+ round 2's", "the best arm's"),
    ("round-3", "+ round 3's", "the best arm's"),
];

/// The checkpoint rule's epochs (of every arm).
pub const EPOCHS: [usize; 2] = [15, 16];

/// The final weights' label in the final grid.
pub const FINAL: &str = "ours-final";

/// The pre-registered one-sided tests: (hypothesis, better, worse): "better fails less than worse".
pub const HYPOTHESES: [(&str, &str, &str); 8] = [
    ("H1, data", "arm-B", "arm-A"),
    ("H1, data", "arm-D", "arm-C"),
    ("H2, encoding", "arm-C", "arm-A"),
    ("H2, encoding", "arm-D", "arm-B"),
    ("H3", "arm-A", "ours"),
    ("H3", "arm-B", "ours"),
    ("H3", "arm-C", "ours"),
    ("H3", "arm-D", "ours"),
];

/// The hypotheses' level (one-sided McNemar exact).
pub const ALPHA: f64 = 0.05;
/// The level at which the final weights replace today's (one-sided McNemar exact).
pub const REPLACE_ALPHA: f64 = 0.01;
/// The aim, a prediction: the final weights' failure rate at or below this.
pub const AIM: f64 = 0.15;

/// Discordant failures of a pair `(a, b)`: flights only `a` fails, only `b` fails.
pub type Pair = (usize, usize);

/// An estimator's error by distance: its label, and per bin (lo, hi, RMSE, AbsRel).
pub type Profile = (String, Vec<(f32, f32, Option<f64>, Option<f64>)>);

/// The final weights on the final grid: their pooled outcomes, today's `ours`' on the same flights
/// with the pair (only ours fails, only the final weights fail), and their noise-equivalent sigma.
pub type FinalStage = (Summary, Option<(Summary, Pair)>, Option<String>);

/// One stage's flights.
#[derive(Clone, Debug)]
pub struct Stage {
    pub label: String,
    pub data: String,
    pub encoding: String,
    /// Pooled outcomes (`None`: not flown).
    pub pooled: Option<Summary>,
    /// Against today's `ours` and against the stage it started from.
    pub vs_ours: Option<Pair>,
    pub before: Option<String>,
    pub vs_before: Option<Pair>,
    /// Noise-equivalent sigma with its interval's (`None`: the ladder or the cell not flown).
    pub sigma: Option<String>,
}

/// The checkpoint rule's scores of one arm: delta2 on the on-policy validation split per epoch.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub arm: String,
    pub delta2: [Option<f64>; 2],
}

impl Checkpoint {
    /// The chosen epoch: the higher delta2, a tie to the earlier (`None` until both are scored).
    pub fn chosen(&self) -> Option<usize> {
        match self.delta2 {
            [Some(a), Some(b)] => Some(if b > a { EPOCHS[1] } else { EPOCHS[0] }),
            _ => None,
        }
    }
    fn chosen_delta2(&self) -> Option<f64> {
        let e = self.chosen()?;
        self.delta2[EPOCHS.iter().position(|&x| x == e)?]
    }
}

/// Everything the report says.
#[derive(Clone, Debug)]
pub struct Model {
    pub grid_path: PathBuf,
    pub final_path: PathBuf,
    pub suite: String,
    pub stages: Vec<Stage>,
    /// The ideal camera and the noise rungs on the stages' flights: (label, pooled failure).
    pub references: Vec<(String, f64)>,
    /// [`HYPOTHESES`]' pairs, in order: (only the worse fails, only the better fails).
    pub hypotheses: Vec<Option<Pair>>,
    pub checkpoints: Vec<Checkpoint>,
    /// Error by distance on the checkpoint split: (estimator, per bin (lo, hi, rmse, abs_rel)).
    pub profiles: Vec<Profile>,
    pub curves: Vec<(String, Vec<Epoch>)>,
    /// The final weights on the measured grid: their pooled outcomes, today's `ours`' on the same
    /// flights, the pair (only ours fails, only final fails), and the final's sigma.
    pub final_stage: Option<FinalStage>,
}

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

fn rate_ci(s: &Summary) -> String {
    let [lo, hi] = s.failure_ci95();
    format!("{} [{}, {}]", pct(s.failure_rate()), pct(lo), pct(hi))
}

/// `only a / only b, z, p` where p is one-sided that `b` fails less than `a`.
fn pair_text((a, b): Pair) -> String {
    format!(
        "{a} / {b}, z {:+.2}, p {:.2e}",
        z_of(a, b),
        stats::mcnemar_exact_one_sided(b, a)
    )
}

/// The best arm by the rule: the lowest pooled failure, a tie to the higher delta2 of its chosen
/// checkpoint; `None` until every arm is flown and scored.
pub fn best_arm(m: &Model) -> Option<String> {
    let mut best: Option<(usize, f64, String)> = None;
    for c in &m.checkpoints {
        let s = m.stages.iter().find(|s| s.label == c.arm)?;
        let failed = s.pooled.as_ref()?.failures();
        let d2 = c.chosen_delta2()?;
        let better = match &best {
            None => true,
            Some((f, d, _)) => failed < *f || (failed == *f && d2 > *d),
        };
        if better {
            best = Some((failed, d2, c.arm.clone()));
        }
    }
    best.map(|b| b.2)
}

/// Read what the experiment left.
pub fn read_model(spec: &Spec) -> Result<Model> {
    let grid = Grid::load(&spec.grid)?;
    let designs = read(&grid)?;
    let d = &designs[0];
    let files = finished_by_label(&grid, d)?;
    let curve = grid.ladder.as_ref().and_then(|l| ladder_curve(&grid, l, d));
    let cell = |label: &str| {
        grid.methods
            .iter()
            .position(|m| label_of(m) == label)
            .and_then(|i| d.cells[i].as_ref())
    };
    let pair = |a: &str, b: &str| pair_of(&files, a, b, &d.design.label);
    let checkpoints = read_checkpoints(&spec.training)?;
    let mut stages = vec![];
    for (i, (label, data, encoding)) in STAGES.iter().enumerate() {
        // The arms start from today's weights; the rounds' starts are set below.
        let before = (1..=4).contains(&i).then(|| "ours".to_string());
        let vs_before = match &before {
            Some(b) => pair(b, label)?,
            None => None,
        };
        stages.push(Stage {
            label: label.to_string(),
            data: data.to_string(),
            encoding: encoding.to_string(),
            pooled: cell(label).map(|c| c.pooled.clone()),
            vs_ours: if i == 0 { None } else { pair("ours", label)? },
            before,
            vs_before,
            sigma: curve
                .as_ref()
                .and_then(|c| cell(label).map(|s| equivalent(&grid, c, Some(s)))),
        });
    }
    let mut model = Model {
        grid_path: spec.grid.clone(),
        final_path: spec.final_grid.clone(),
        suite: grid.suite.clone(),
        stages,
        references: grid
            .ladder
            .iter()
            .flat_map(|l| l.methods.iter())
            .filter_map(|m| cell(&label_of(m)).map(|c| (label_of(m), c.pooled.failure_rate())))
            .collect(),
        hypotheses: HYPOTHESES
            .iter()
            .map(|(_, better, worse)| pair(worse, better))
            .collect::<Result<_>>()?,
        checkpoints: checkpoints.0,
        profiles: checkpoints.1,
        curves: vec![],
        final_stage: None,
    };
    // The rounds start from the best arm, then from the round before.
    let best = best_arm(&model);
    for i in 5..STAGES.len() {
        let before = if i == 5 {
            best.clone()
        } else {
            Some(STAGES[i - 1].0.to_string())
        };
        if let Some(b) = &before {
            model.stages[i].vs_before = pair(b, STAGES[i].0)?;
        }
        model.stages[i].before = before;
    }
    for (label, _, _) in STAGES.iter().skip(1) {
        let log = spec.training.join(format!("{label}.log.jsonl"));
        if log.exists() {
            model.curves.push((label.to_string(), read_log(&log)?));
        }
    }
    model.final_stage = read_final(&spec.final_grid)?;
    Ok(model)
}

/// The final weights on the final grid: theirs, today's `ours`' and the pair, and the sigma.
fn read_final(path: &Path) -> Result<Option<FinalStage>> {
    let grid = Grid::load(path)?;
    let designs: Vec<DesignStats> = read(&grid)?;
    let d = &designs[0];
    let at = |label: &str| grid.methods.iter().position(|m| label_of(m) == label);
    let Some(fi) = at(FINAL) else {
        anyhow::bail!("{}: no method labelled {FINAL}", path.display());
    };
    let Some(fc) = d.cells[fi].as_ref() else {
        return Ok(None);
    };
    let files = finished_by_label(&grid, d)?;
    let ours = match (
        at("ours").and_then(|i| d.cells[i].as_ref()),
        pair_of(&files, "ours", FINAL, &d.design.label)?,
    ) {
        (Some(o), Some(p)) => Some((o.pooled.clone(), p)),
        _ => None,
    };
    let sigma = grid
        .ladder
        .as_ref()
        .and_then(|l| ladder_curve(&grid, l, d))
        .map(|c| equivalent(&grid, &c, Some(fc)));
    Ok(Some((fc.pooled.clone(), ours, sigma)))
}

/// The finished result files of design `d`'s cells, by label, each read once.
fn finished_by_label(grid: &Grid, d: &DesignStats) -> Result<BTreeMap<String, ResultFile>> {
    let mut out = BTreeMap::new();
    for m in &grid.methods {
        if let Some(f) = finished_cell(grid, &d.design, m)? {
            out.insert(label_of(m), f);
        }
    }
    Ok(out)
}

/// The failures of `a` and `b` paired on their flights (`None` while either is not flown).
fn pair_of(
    files: &BTreeMap<String, ResultFile>,
    a: &str,
    b: &str,
    design: &str,
) -> Result<Option<Pair>> {
    match (files.get(a), files.get(b)) {
        (Some(a), Some(b)) => Ok(Some(paired(a, b, design, Measure::Failure)?)),
        _ => Ok(None),
    }
}

/// The checkpoint rule's scores and the profiles, from `checkpoints.json` (absent: none yet).
fn read_checkpoints(training: &Path) -> Result<(Vec<Checkpoint>, Vec<Profile>)> {
    let path = training.join("checkpoints.json");
    let arms = ["A", "B", "C", "D"];
    let mut rows: BTreeMap<String, Evaluated> = BTreeMap::new();
    if path.exists() {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let list: Vec<Evaluated> = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a simrun openloop file", path.display()))?;
        rows = list
            .into_iter()
            .map(|e| (e.estimator.label.clone(), e))
            .collect();
    }
    let checkpoints: Vec<Checkpoint> = arms
        .iter()
        .map(|a| Checkpoint {
            arm: format!("arm-{a}"),
            delta2: EPOCHS.map(|e| rows.get(&format!("{a}-{e}")).map(|r| r.summary.all.delta2)),
        })
        .collect();
    let profile = |label: &str, row: &Evaluated| {
        (
            label.to_string(),
            row.summary
                .by_distance
                .iter()
                .flatten()
                .map(|b| (b.lo_m, b.hi_m, b.rmse, b.abs_rel))
                .collect::<Vec<_>>(),
        )
    };
    let mut profiles = vec![];
    if let Some(r) = rows.get("ours") {
        profiles.push(profile("ours", r));
    }
    for c in &checkpoints {
        if let Some(e) = c.chosen() {
            let key = format!("{}-{e}", &c.arm[4..]);
            if let Some(r) = rows.get(&key) {
                profiles.push(profile(&format!("{} (epoch {e})", c.arm), r));
            }
        }
    }
    Ok((checkpoints, profiles))
}

/// The report (Markdown); `figure` and `curves` are the figures' file names when drawn.
pub fn markdown(m: &Model, figure: Option<&str>, curves: Option<&str>) -> String {
    let flown = m.stages.iter().filter(|s| s.pooled.is_some()).count();
    let mut md = String::from("# Nets that fly: issue 50's training experiment\n\n");
    md += &format!(
        "Written by `simrun nets-report` from the cells of `{}` (the arms' and the rounds' \
         flights; {flown} of {} stages flown), `{}` (the final weights) and the training folder's \
         checkpoint scores and logs. The experiment, its rules and its hypotheses were fixed in \
         `scenarios/nets-training.sh` before its first training step. Protocol: the measuring \
         protocol (the primitives rule at 5 m/s, metric depth, `ceiling`), on suite `{}` (the \
         final weights on the measured grid's flights). Failure: a collision or a timeout; rates \
         in %, with 95 % Wilson intervals; pairs are McNemar's exact test on failures on the same \
         flights, maps pooled: `only a / only b`, z (> 0: b fails more) and the one-sided p that \
         b fails less.\n\n",
        m.grid_path.display(),
        m.stages.len(),
        m.final_path.display(),
        m.suite,
    );
    md += "## Stages\n\n| stage | data | encoding | flights | success % | collision % | timeout % | fail % [CI] | against today's `ours` | against the stage it started from | noise-equivalent sigma |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for s in &m.stages {
        let label = format!("`{}`", s.label);
        match &s.pooled {
            None => {
                md += &format!(
                    "| {label} | {} | {} | not flown | | | | | | | |\n",
                    s.data, s.encoding
                )
            }
            Some(p) => {
                let before = match (&s.before, s.vs_before) {
                    (Some(b), Some(x)) => format!("`{b}`: {}", pair_text(x)),
                    (Some(b), None) => format!("`{b}`: not flown"),
                    (None, _) => "-".into(),
                };
                md += &format!(
                    "| {label} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                    s.data,
                    s.encoding,
                    p.flights,
                    pct(p.success_rate()),
                    pct(p.collision_rate),
                    pct(p.timeout_rate()),
                    rate_ci(p),
                    s.vs_ours.map_or("-".into(), pair_text),
                    before,
                    s.sigma.clone().unwrap_or_else(|| "-".into()),
                );
            }
        }
    }
    md += "\n## Hypotheses\n\nPre-registered, each a one-sided McNemar exact test on failures, maps pooled, \
           p < 0.05; predictions, reported as they came out.\n\n";
    for ((h, better, worse), x) in HYPOTHESES.iter().zip(&m.hypotheses) {
        let verdict = match x {
            Some((a, c)) => {
                let p = stats::mcnemar_exact_one_sided(*c, *a);
                format!(
                    "{a} / {c}, p {p:.2e}: **{}**",
                    if p < ALPHA { "holds" } else { "does not hold" }
                )
            }
            None => "waits for its cells".into(),
        };
        md += &format!("- {h}: `{better}` fails less than `{worse}` ({verdict}).\n");
    }
    md += "\n## Checkpoints and the best arm\n\nThe rule, fixed before training: of each arm's epochs 15 and 16, the higher delta2 \
           (all valid pixels) on the on-policy validation split (`onpolicy-val`: today's `ours` \
           flying the protocol with takeover); a tie to the earlier. No flight chooses a checkpoint.\n\n\
           | arm | delta2, epoch 15 | delta2, epoch 16 | chosen |\n|---|---|---|---|\n";
    for c in &m.checkpoints {
        let d = |x: Option<f64>| x.map_or("not scored".into(), |v| format!("{v:.4}"));
        md += &format!(
            "| `{}` | {} | {} | {} |\n",
            c.arm,
            d(c.delta2[0]),
            d(c.delta2[1]),
            c.chosen().map_or("waits".into(), |e| format!("epoch {e}"))
        );
    }
    md += &format!(
        "\nThe best arm (the lowest pooled failure on `{}`, a tie to the higher delta2): {}.\n",
        m.suite,
        best_arm(m).map_or(
            "waits until every arm is flown and scored".into(),
            |b| format!("**`{b}`**, where the DAgger rounds start")
        )
    );
    md += "\n## Error by distance\n\nRMSE (m) / AbsRel of the metric estimate over the pixels whose true depth falls in \
           each bin, on the checkpoint split (`onpolicy-val`), for today's weights and each arm's \
           chosen checkpoint.\n\n";
    if m.profiles.is_empty() {
        md += "Waits for the checkpoint scores.\n";
    } else {
        let bins = &m.profiles[0].1;
        md += "| estimator |";
        for (lo, hi, _, _) in bins {
            md += &format!(" {lo}-{hi} m |");
        }
        md += "\n|---|";
        md += &"---|".repeat(bins.len());
        md += "\n";
        for (label, bins) in &m.profiles {
            md += &format!("| `{label}` |");
            for (_, _, r, a) in bins {
                md += &match (r, a) {
                    (Some(r), Some(a)) => format!(" {r:.2} / {a:.3} |"),
                    _ => " - |".into(),
                };
            }
            md += "\n";
        }
    }
    md += "\n## Learning curves\n\nValidation RMSE (m) and delta1 after each epoch, as each run's log has them (a warm \
           start's first line is its starting weights). Each run validates on its own `--data`'s \
           validation split (`simrun train`'s default 200 samples): max-sum for arms A and C, the \
           protocol's expert frames for B and D, the best arm's for the rounds; so the curves \
           compare epochs within a run, not runs with each other (the checkpoint scores above do \
           that, on one split).\n\n";
    if m.curves.is_empty() {
        md += "Waits for the first training log.\n";
    } else {
        md += "| stage | epoch | val RMSE | val delta1 | minutes |\n|---|---|---|---|---|\n";
        for (label, epochs) in &m.curves {
            for e in epochs {
                md += &format!(
                    "| `{label}` | {}{} | {:.3} | {:.4} | {:.1} |\n",
                    e.epoch,
                    if e.init { " (start)" } else { "" },
                    e.rmse,
                    e.delta1,
                    e.seconds / 60.0
                );
            }
        }
        if let Some(c) = curves {
            md += &format!("\n![Validation RMSE by epoch]({c})\n");
        }
    }
    md += &format!(
        "\n## The final weights\n\nOf the best arm and the three rounds, the lowest pooled failure on `{}` (a tie to the \
         later), flown on the measured grid's flights. They replace `results/models/ours.bin` only \
         if they fail less than today's `ours` there (one-sided McNemar exact, p < {REPLACE_ALPHA}). \
         The aim, a prediction and not a pass mark: at or below {} % failure.\n\n",
        m.suite,
        pct(AIM)
    );
    match &m.final_stage {
        None => md += "Not flown yet.\n",
        Some((f, ours, sigma)) => {
            md += &format!(
                "- `{FINAL}`: {} flights, failure % {} (collision {} %, timeout {} %), noise-equivalent sigma {}; the aim is {}.\n",
                f.flights,
                rate_ci(f),
                pct(f.collision_rate),
                pct(f.timeout_rate()),
                sigma.clone().unwrap_or_else(|| "-".into()),
                if f.failure_rate() <= AIM {
                    "**met**"
                } else {
                    "**not met**"
                }
            );
            match ours {
                Some((o, (a, b))) => {
                    let p = stats::mcnemar_exact_one_sided(*b, *a);
                    md += &format!(
                        "- today's `ours` on the same flights: failure % {}; {}; **{}**.\n",
                        rate_ci(o),
                        pair_text((*a, *b)),
                        if p < REPLACE_ALPHA {
                            "the final weights replace `ours.bin`"
                        } else {
                            "`ours.bin` stays"
                        }
                    );
                }
                None => md += "- today's `ours` on the same flights: not flown yet.\n",
            }
        }
    }
    md += "\n## Failure by round\n\n";
    md += &match figure {
        Some(f) => format!(
            "Each stage's pooled failure rate: the arms at round 0, the DAgger rounds after the best arm; the ideal \
             camera (dashed), today's `ours` and the noise rungs as flat references.\n\n![Failure by round]({f})\n"
        ),
        None => "The figure waits for the first flown stage.\n".into(),
    };
    md
}

/// The figure's series: each arm at round 0, the DAgger line (the best arm, rounds 1-3), and the
/// references flat across the rounds; the reference is the ideal camera.
fn figure(m: &Model) -> Option<(LineChart, Series)> {
    let rate = |l: &str| {
        m.stages
            .iter()
            .find(|s| s.label == l)
            .and_then(|s| s.pooled.as_ref())
            .map(|p| 100.0 * p.failure_rate())
    };
    let flat = |label: String, y: f64| Series {
        label,
        points: vec![(0.0, y), (3.0, y)],
    };
    let mut series = vec![];
    if let Some(y) = rate("ours") {
        series.push(flat("today's ours".into(), y));
    }
    for a in ["arm-A", "arm-B", "arm-C", "arm-D"] {
        if let Some(y) = rate(a) {
            series.push(Series {
                label: a.into(),
                points: vec![(0.0, y)],
            });
        }
    }
    if let Some(best) = best_arm(m) {
        let points: Vec<(f64, f64)> = [best.as_str(), "round-1", "round-2", "round-3"]
            .iter()
            .enumerate()
            .filter_map(|(i, l)| rate(l).map(|y| (i as f64, y)))
            .collect();
        series.push(Series {
            label: format!("DAgger from {best}"),
            points,
        });
    }
    for (l, f) in m.references.iter().skip(1) {
        series.push(flat(l.clone(), 100.0 * f));
    }
    let (l0, f0) = m.references.first()?;
    if m.stages.iter().all(|s| s.pooled.is_none()) {
        return None;
    }
    Some((
        LineChart {
            title: "Failure rate (collision or timeout) by DAgger round, maps pooled".into(),
            x: "DAgger round (0: the arms)".into(),
            y: "failure rate (%)".into(),
            min_extent: (3.2, 20.0),
            series,
        },
        flat(format!("{l0} (reference)"), 100.0 * f0),
    ))
}

/// Write the report and its figures; returns the report.
pub fn write(spec: &Spec) -> Result<String> {
    let m = read_model(spec)?;
    let stem = spec
        .out
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "flying-nets".into());
    let dir = spec.out.parent().unwrap_or(Path::new("")).to_path_buf();
    if !dir.as_os_str().is_empty() {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let fig = figure(&m);
    if let Some((chart, reference)) = &fig {
        simrun_record::line_plot_with_reference(
            &dir.join(format!("{stem}.svg")),
            &dir.join(format!("{stem}.png")),
            chart,
            reference,
        )?;
    }
    let curves = (!m.curves.is_empty()).then(|| LineChart {
        title: "Validation RMSE by epoch".into(),
        x: "epoch".into(),
        y: "validation RMSE (m)".into(),
        min_extent: (17.0, 12.0),
        series: m
            .curves
            .iter()
            .map(|(l, e)| Series {
                label: l.clone(),
                points: e.iter().map(|e| (e.epoch as f64, e.rmse)).collect(),
            })
            .collect(),
    });
    if let Some(c) = &curves {
        simrun_record::line_plot(
            &dir.join(format!("{stem}-curves.svg")),
            &dir.join(format!("{stem}-curves.png")),
            c,
        )?;
    }
    let md = markdown(
        &m,
        fig.as_ref().map(|_| format!("{stem}.svg")).as_deref(),
        curves
            .as_ref()
            .map(|_| format!("{stem}-curves.svg"))
            .as_deref(),
    );
    std::fs::write(&spec.out, &md)
        .with_context(|| format!("cannot write {}", spec.out.display()))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use simrun_experiment::sweep::testing::summary;

    fn stage(label: &str, flights: usize, reached: usize, vs_ours: Option<Pair>) -> Stage {
        Stage {
            label: label.into(),
            data: "d".into(),
            encoding: "e".into(),
            pooled: Some(summary(flights, reached)),
            vs_ours,
            before: Some("ours".into()),
            vs_before: vs_ours,
            sigma: None,
        }
    }

    fn model() -> Model {
        let mut stages = vec![stage("ours", 100, 50, None)];
        // arm-A fails 40, arm-B 20, arm-C 40, arm-D 20 of 100.
        for (l, reached, pair) in [
            ("arm-A", 60, (12, 2)),
            ("arm-B", 80, (31, 1)),
            ("arm-C", 60, (11, 1)),
            ("arm-D", 80, (30, 0)),
        ] {
            stages.push(stage(l, 100, reached, Some(pair)));
        }
        Model {
            grid_path: "g.toml".into(),
            final_path: "f.toml".into(),
            suite: "s".into(),
            stages,
            references: vec![("depth255".into(), 0.01), ("depth255:noise=1".into(), 0.2)],
            // H1 B < A: 20 / 0; D < C: 1 / 1; the rest unflown.
            hypotheses: vec![
                Some((20, 0)),
                Some((1, 1)),
                None,
                None,
                None,
                None,
                None,
                None,
            ],
            checkpoints: ["arm-A", "arm-B", "arm-C", "arm-D"]
                .iter()
                .enumerate()
                .map(|(i, a)| Checkpoint {
                    arm: a.to_string(),
                    delta2: [Some(0.9), Some(0.9 + 0.01 * i as f64)],
                })
                .collect(),
            profiles: vec![],
            curves: vec![],
            final_stage: Some((
                summary(1600, 1500),
                Some((summary(1600, 800), (720, 20))),
                None,
            )),
        }
    }

    #[test]
    fn the_hypotheses_hold_only_at_their_level() {
        let md = markdown(&model(), None, None);
        // 20 discordant flights all one way: p = 2^-20.
        assert!(
            md.contains("`arm-B` fails less than `arm-A` (20 / 0, p 9.54e-7: **holds**)"),
            "{md}"
        );
        assert!(
            md.contains("`arm-D` fails less than `arm-C` (1 / 1, p 7.50e-1: **does not hold**)"),
            "{md}"
        );
        assert!(md.contains("`arm-C` fails less than `arm-A` (waits for its cells)"));
    }

    #[test]
    fn the_best_arm_is_the_least_failing_and_a_tie_goes_to_the_higher_delta2() {
        let mut m = model();
        // arm-B and arm-D fail 20 each; arm-D's chosen delta2 (epoch 16, 0.93) beats arm-B's (0.91).
        assert_eq!(best_arm(&m).as_deref(), Some("arm-D"));
        assert_eq!(
            m.checkpoints[0].chosen(),
            Some(15),
            "a tie goes to the earlier epoch"
        );
        assert_eq!(m.checkpoints[1].chosen(), Some(16));
        m.stages[2].pooled = Some(summary(100, 81));
        assert_eq!(best_arm(&m).as_deref(), Some("arm-B"));
        // An arm not flown: no best arm yet.
        m.stages[4].pooled = None;
        assert_eq!(best_arm(&m), None);
        let md = markdown(&m, None, None);
        assert!(
            md.contains("waits until every arm is flown and scored"),
            "{md}"
        );
    }

    #[test]
    fn the_final_weights_replace_ours_only_at_p_below_a_hundredth() {
        let md = markdown(&model(), None, None);
        assert!(md.contains("failure % 6.2 [5.2, 7.5]"), "{md}");
        assert!(md.contains("the aim is **met**"), "{md}");
        assert!(
            md.contains("**the final weights replace `ours.bin`**"),
            "{md}"
        );
        let mut m = model();
        // 10 / 3 discordant: one-sided p 0.046, above 0.01: ours.bin stays.
        m.final_stage = Some((
            summary(1600, 1000),
            Some((summary(1600, 993), (3, 10))),
            None,
        ));
        let md = markdown(&m, None, None);
        assert!(md.contains("**`ours.bin` stays**"), "{md}");
        assert!(md.contains("the aim is **not met**"), "{md}");
    }

    #[test]
    fn the_figure_draws_the_arms_the_rounds_and_flat_references() {
        let mut m = model();
        m.stages.push(stage("round-1", 100, 90, None));
        m.stages[5].label = "round-1".into();
        let (chart, reference) = figure(&m).unwrap();
        assert_eq!(reference.label, "depth255 (reference)");
        assert_eq!(reference.points, vec![(0.0, 1.0), (3.0, 1.0)]);
        let dagger = chart
            .series
            .iter()
            .find(|s| s.label == "DAgger from arm-D")
            .unwrap();
        assert_eq!(dagger.points, vec![(0.0, 20.0), (1.0, 10.0)]);
        let rung = chart
            .series
            .iter()
            .find(|s| s.label == "depth255:noise=1")
            .unwrap();
        assert_eq!(rung.points, vec![(0.0, 20.0), (3.0, 20.0)]);
        assert!(chart.series.iter().any(|s| s.label == "today's ours"));
    }
}
