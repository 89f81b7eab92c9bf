//! Open-loop metrics of any depth method on a split of a dataset: the numbers the depth-vs-crashes
//! study correlates with the flights' failure rates. Every method goes through the same path it
//! flies through (the methods crate's constructors and `estimate`), so a learned network, a rung of
//! the ladder (`depth255:noise=0.5`) and an ONNX model are measured alike, at the camera's full
//! resolution.
//!
//! The list is fixed ([`Score`], [`Summary`]), before any correlation is computed:
//! - RMSE, Rel and delta1-3 of the metric estimate over every valid pixel (Table 1's);
//! - the same over the pixels whose truth is nearer than 10 m and than 20 m ([`NEAR_M`]);
//! - the planner-level agreement, per rule: the share of frames on which the rule picks the same
//!   section on the estimate as on the ideal camera's image. The paper's max-sum rule and Perez's
//!   (threat distance 5) read each method's native units, as under the paper's protocol; the
//!   clearance rule reads metres, straight ahead at the cruise speed, as under the measuring
//!   protocol;
//! - the section-level error: the mean absolute difference of each section's corridor near
//!   distance between the metric estimate and the ideal camera's (m).
//!
//! Beside the list, a profile of the error by distance ([`Summary::by_distance`]): RMSE (m) and
//! AbsRel of the metric estimate over the valid pixels whose truth falls in each of the bins
//! 0-3, 3-6, 6-10, 10-20, 20-50 and 50-255 m ([`DISTANCE_BINS_M`], lower ends included), so that
//! an encoding's or a method's error can be read where the obstacles are. A bin with no pixel is
//! empty (`null` in the JSON, `-` in the Markdown), never 0.
//!
//! Beside the list too, the primitives rule's agreement ([`PrimitivesScore`]): the measuring
//! protocol's planner since issue 51 decides on the estimate and on the truth, and the share of
//! frames on which it decides alike, stops for a phantom obstacle, or flies into a missed one.
//!
//! Per-sample values are kept ([`Score`]), so that a caller can bootstrap over test samples.
//!
//! What it must not know: result files, suites, flights. The clearance rule's constants come from
//! the caller.

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use simrun_camera::Frame;
use simrun_dataset::{Dataset, Split};
use simrun_methods::{DepthMethod, DepthUnits};
pub use simrun_nets::metrics::DISTANCE_BINS_M;
use simrun_nets::metrics::{ByDistanceAcc, DepthMetrics, DistanceBin, MetricsAcc};
use simrun_planner::{
    Clearance, Decision, Motion, Planner, PlannerConfig, Rule, RuleInputs, SectionEntry, View,
    same_section, section_near_error, straight_ahead,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::learn::TrainProgress;
use simrun_harness::{Stop, Stopped};

/// The truth caps of the near-pixel metrics (m).
pub const NEAR_M: [f32; 2] = [10.0, 20.0];

/// The rules of the agreement metric, in [`Score::agree`]'s order.
pub const RULES: [&str; 3] = ["paper", "perez", "clearance"];

/// The method every estimate is compared with in the planner-level metrics: the ideal camera.
pub const IDEAL: &str = "depth255";

pub use simrun_methods::estimator::Estimator;

/// An open-loop evaluation: the estimators, the split, the planner settings of the agreement
/// metric, and where to write. With the `cli` feature it is also `simrun openloop`'s arguments.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct Spec {
    /// Estimators: METHOD, METHOD@WEIGHTS or LABEL=METHOD[@WEIGHTS] (e.g. depth255:noise=0.5,
    /// ours@results/models/epoch2/ours.bin, onnx:model.onnx).
    #[cfg_attr(feature = "cli", arg(long, required = true, num_args = 1..))]
    pub estimators: Vec<Estimator>,
    /// Dataset directory written by `simrun dataset`.
    #[cfg_attr(feature = "cli", arg(long))]
    pub data: PathBuf,
    /// Split to evaluate.
    #[cfg_attr(feature = "cli", arg(long, default_value = "test"))]
    pub split: Split,
    /// Use only N samples, spread evenly over the split (all maps).
    #[cfg_attr(feature = "cli", arg(long))]
    pub limit: Option<usize>,
    /// The clearance rule's cruise speed (m/s); the measuring protocol's by default. Its other
    /// constants are the default drone's, with no latency.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 3.0))]
    pub cruise_speed: f32,
    /// Perez's threat distance, in each method's native units.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 5.0))]
    pub threat_distance: f32,
    /// Write every estimator's summary and per-sample values here (JSON). Each estimator is
    /// journalled to OUT.jsonl as it finishes, so that an interrupted run resumes (`--resume`).
    #[cfg_attr(feature = "cli", arg(long))]
    pub out: Option<PathBuf>,
    /// Continue an interrupted run, or extend a finished one: estimators journalled in OUT.jsonl
    /// or written in OUT with the same data, split, limit, planner settings and model file are
    /// taken from there, not estimated again.
    #[cfg_attr(feature = "cli", arg(long, requires = "out"))]
    pub resume: bool,
    /// Write the summary table here (Markdown).
    #[cfg_attr(feature = "cli", arg(long))]
    pub markdown: Option<PathBuf>,
}

impl Spec {
    /// The clearance rule's constants: the default drone's, with no latency.
    pub fn clearance(&self) -> Clearance {
        simrun_harness::step::clearance_constants(&simrun_harness::Settings::default())
    }
}

/// Evaluate, write `spec.out` and `spec.markdown` when given, and return the table. A `stop`
/// ends it as [`evaluate`] says, writing neither file.
pub fn run(spec: &Spec, progress: &dyn TrainProgress, stop: &Stop) -> Result<String> {
    if let (Some(o), Some(m)) = (&spec.out, &spec.markdown)
        && o == m
    {
        bail!("--out and --markdown are the same file {}", o.display());
    }
    let rows = evaluate(spec, progress, stop)?;
    let md = markdown(&rows, spec.split, &spec.data);
    if let Some(path) = &spec.out {
        std::fs::write(path, serde_json::to_string(&rows)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        // The journal's work is in the file now.
        let _ = std::fs::remove_file(journal_path(path));
    }
    if let Some(path) = &spec.markdown {
        std::fs::write(path, &md).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(md)
}

/// The journal of an open-loop run writing `out`: `OUT.jsonl`, one finished estimator a line.
pub fn journal_path(out: &Path) -> PathBuf {
    let mut p = out.as_os_str().to_owned();
    p.push(".jsonl");
    PathBuf::from(p)
}

/// What an estimator's scores depend on besides the estimator and its model file: a journalled or
/// written estimator is reused only under the same.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conditions {
    data: PathBuf,
    /// FNV-1a of the stems of the samples scored, in order.
    samples: u64,
    split: Split,
    limit: Option<usize>,
    cruise_speed: f32,
    threat_distance: f32,
}

/// The journal's lines that parse, one finished estimator each (a line torn by a kill is dropped,
/// and counted).
fn read_journal(path: &Path) -> Result<(Vec<Evaluated>, usize)> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((vec![], 0)),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let (mut lines, mut torn) = (Vec::new(), 0);
    for l in text.lines().filter(|l| !l.trim().is_empty()) {
        match serde_json::from_str::<Evaluated>(l) {
            Ok(line) => lines.push(line),
            Err(_) => torn += 1,
        }
    }
    Ok((lines, torn))
}

/// The rows of a finished run's OUT; none when it does not exist yet.
fn read_out(path: &Path) -> Result<Vec<Evaluated>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not an open-loop result file", path.display()))
}

/// One sample's values of the fixed list (see the module doc).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Score {
    /// Every valid pixel.
    pub all: MetricsAcc,
    /// The pixels of truth under [`NEAR_M`]'s caps.
    pub near: [MetricsAcc; 2],
    /// Per rule of [`RULES`]: the same section as on the ideal camera's image.
    pub agree: [bool; 3],
    /// The section-level error (m).
    pub section_error_m: f64,
    /// The error-by-distance profile's sums (absent in files written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub by_distance: Option<ByDistanceAcc>,
    /// The primitives rule's decisions on the estimate and on the truth ([`PrimitivesScore`];
    /// absent in files written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub primitives: Option<PrimitivesScore>,
}

/// The primitives rule (the measuring protocol's planner since issue 51) on one sample, decided
/// once on the metric estimate and once on the ideal camera's image, each from an empty memory,
/// with the sample's camera pose, the velocity of its two frames, straight ahead (level)
/// preferred, no goal and no altitude limits but the floor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PrimitivesScore {
    /// The same decision: both stop, or both fly the same primitive (the same velocity command).
    pub same: bool,
    /// It stops on the estimate where it flies on the truth (a phantom obstacle: the failure of
    /// a net that hovers).
    pub false_stop: bool,
    /// It flies on the estimate where it stops on the truth (a missed obstacle).
    pub false_go: bool,
}

/// The shares of [`PrimitivesScore`] over a set of samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrimitivesSummary {
    pub agree: f64,
    pub false_stop: f64,
    pub false_go: f64,
}

/// The fixed list over a set of samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub samples: usize,
    pub all: DepthMetrics,
    pub near10: DepthMetrics,
    pub near20: DepthMetrics,
    /// Share of frames in agreement, per rule of [`RULES`].
    pub agree: [f64; 3],
    pub section_error_m: f64,
    /// RMSE and AbsRel per bin of [`DISTANCE_BINS_M`]; `None` when a sample was scored before the
    /// profile was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub by_distance: Option<Vec<DistanceBin>>,
    /// The primitives rule's agreement; `None` when a sample was scored before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub primitives: Option<PrimitivesSummary>,
}

impl Summary {
    /// The fixed list over `scores` (all of them, each once per occurrence in `pick`; `None`:
    /// every score once), so a bootstrap resample is a `pick`.
    pub fn of(scores: &[Score], pick: Option<&[usize]>) -> Summary {
        let all_indices: Vec<usize>;
        let pick = match pick {
            Some(p) => p,
            None => {
                all_indices = (0..scores.len()).collect();
                &all_indices
            }
        };
        let (mut all, mut n10, mut n20) = (
            MetricsAcc::default(),
            MetricsAcc::near(NEAR_M[0]),
            MetricsAcc::near(NEAR_M[1]),
        );
        let (mut agree, mut section) = ([0usize; 3], 0.0);
        let mut profile = Some(ByDistanceAcc::default());
        let mut prims = Some([0usize; 3]);
        for &i in pick {
            let s = &scores[i];
            prims = match (prims, s.primitives) {
                (Some([a, b, c]), Some(p)) => Some([
                    a + p.same as usize,
                    b + p.false_stop as usize,
                    c + p.false_go as usize,
                ]),
                _ => None,
            };
            profile = match (profile, &s.by_distance) {
                (Some(mut p), Some(b)) => {
                    p.merge(b);
                    Some(p)
                }
                _ => None,
            };
            all.merge(&s.all);
            n10.merge(&s.near[0]);
            n20.merge(&s.near[1]);
            for (a, &b) in agree.iter_mut().zip(&s.agree) {
                *a += b as usize;
            }
            section += s.section_error_m;
        }
        let n = pick.len().max(1) as f64;
        Summary {
            samples: pick.len(),
            all: all.finish(),
            near10: n10.finish(),
            near20: n20.finish(),
            agree: agree.map(|a| a as f64 / n),
            section_error_m: section / n,
            by_distance: profile.map(|p| p.finish()),
            primitives: prims
                .filter(|_| !pick.is_empty())
                .map(|[a, b, c]| PrimitivesSummary {
                    agree: a as f64 / n,
                    false_stop: b as f64 / n,
                    false_go: c as f64 / n,
                }),
        }
    }
}

/// The window before each takeover whose frames [`Evaluated::before_takeover`] covers (s).
pub const BEFORE_TAKEOVER_S: f64 = 2.0;

/// Per takeover cause (`near`, `stall`), the positions in `infos` of the samples the method flew
/// itself in the [`BEFORE_TAKEOVER_S`] before a takeover of that cause began (a dataset recorded
/// with `simrun dataset --takeover`; none otherwise): the frames on which the method went wrong.
pub fn before_takeover(
    manifest: &simrun_dataset::Manifest,
    infos: &[&simrun_dataset::SampleInfo],
) -> BTreeMap<String, Vec<usize>> {
    let mut out: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (i, s) in infos.iter().enumerate() {
        if s.taken_over {
            continue;
        }
        let Some(end) = manifest
            .flight_ends
            .get(&s.map)
            .and_then(|f| f.get(&s.flight))
        else {
            continue;
        };
        let mut causes: Vec<&str> = end
            .takeovers
            .iter()
            .filter(|t| s.time < t.time && t.time - s.time <= BEFORE_TAKEOVER_S + 1e-6)
            .map(|t| t.cause.as_str())
            .collect();
        causes.dedup();
        for c in causes {
            out.entry(c.to_string()).or_default().push(i);
        }
    }
    out
}

/// One estimator's scores on the split.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Evaluated {
    pub estimator: Estimator,
    /// The weights or model file loaded, as `path#digest`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    pub summary: Summary,
    /// Per sample, in the split's order.
    pub scores: Vec<Score>,
    /// Per takeover cause, the summary over the samples of [`before_takeover`] (empty for a
    /// dataset recorded without takeover).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub before_takeover: BTreeMap<String, Summary>,
    /// What the scores were computed under, so that `--resume` can reuse the row (absent in files
    /// written before it was recorded: such rows are computed again).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditions: Option<Conditions>,
}

/// A method's two instances: its native units (the paper's protocol) and metres.
struct Pair {
    native: Box<dyn DepthMethod>,
    metric: Box<dyn DepthMethod>,
    model: Option<String>,
}

fn instances(e: &Estimator) -> Result<Pair> {
    let make = |units| -> Result<_> {
        let (factory, model) = simrun_methods::factory_in(&e.method, e.weights.as_deref(), units)
            .with_context(|| format!("estimator `{}`", e.label))?;
        let one = factory().with_context(|| format!("estimator `{}`", e.label))?;
        Ok((one, model))
    };
    let (native, model) = make(DepthUnits::Native)?;
    let (metric, _) = make(DepthUnits::Metric)?;
    Ok(Pair {
        native,
        metric,
        model: model.map(|m| format!("{}#{:016x}", m.path.display(), m.digest)),
    })
}

/// `method`'s estimate of the current frame, after it has seen the previous one when it wants it
/// (the dataset has no depth of the previous frame: methods that want one read only its colour).
fn estimate(
    method: &mut dyn DepthMethod,
    seed: u64,
    (prev, cur): (&Frame, &Frame),
    out: &mut Vec<f32>,
) -> Result<()> {
    method.begin_flight(seed);
    if method.needs_previous() {
        method.estimate(prev, out)?;
    }
    method.estimate(cur, out)?;
    if out.len() != cur.width * cur.height {
        bail!(
            "{} gave {} values for a {}x{} frame",
            method.name(),
            out.len(),
            cur.width,
            cur.height
        );
    }
    Ok(())
}

/// The planners of the agreement metric, in [`RULES`]' order, built as a flight's are: from the
/// planner's registry with the user's threat distance and the clearance constants.
fn planners(spec: &Spec, clearance: Clearance) -> Result<[Planner; 3]> {
    let inputs = RuleInputs {
        threat_distance: spec.threat_distance,
        clearance,
        primitives: simrun_harness::step::primitives_constants(&simrun_harness::Settings::default()),
    };
    let mut out = Vec::with_capacity(RULES.len());
    for name in RULES {
        let entry = Rule::entry(name).map_err(anyhow::Error::msg)?;
        out.push(Planner::new(PlannerConfig {
            rule: (entry.make)(&inputs),
            ..Default::default()
        }));
    }
    Ok(out.try_into().expect("one planner per rule"))
}

/// The primitives rule as a flight builds it, with the default drone's constants.
fn primitives_planner() -> Result<Planner> {
    let settings = simrun_harness::Settings::default();
    let inputs = RuleInputs {
        threat_distance: 5.0,
        clearance: simrun_harness::step::clearance_constants(&settings),
        primitives: simrun_harness::step::primitives_constants(&settings),
    };
    let entry = Rule::entry("primitives").map_err(anyhow::Error::msg)?;
    Ok(Planner::new(PlannerConfig {
        rule: (entry.make)(&inputs),
        ..Default::default()
    }))
}

/// The flight state of a sample as the primitives rule reads it ([`PrimitivesScore`]): the
/// camera's pose, the velocity between its two frames (`tick_s` apart), straight ahead (level)
/// preferred, no goal, no ceiling, the flights' floor.
fn motion_of(info: &simrun_dataset::SampleInfo, pinhole: [f32; 3], tick_s: f32) -> Motion {
    let q = glam::Quat::from_array(info.pose.rotation);
    let (p, before) = (
        glam::Vec3::from_array(info.pose.position),
        glam::Vec3::from_array(info.prev_pose.position),
    );
    let forward = (q * glam::Vec3::X)
        .with_z(0.0)
        .try_normalize()
        .unwrap_or(glam::Vec3::X);
    Motion {
        position: p.to_array(),
        rotation: [
            (q * glam::Vec3::X).to_array(),
            (q * glam::Vec3::Y).to_array(),
            (q * glam::Vec3::Z).to_array(),
        ],
        velocity: ((p - before) / tick_s).to_array(),
        preferred: forward.to_array(),
        goal: None,
        vertical: true,
        hold_altitude: p.z,
        ceiling: f32::INFINITY,
        floor: simrun_harness::step::FLOOR_M,
        pinhole,
    }
}

/// The primitives rule's decision on the estimate against its decision on the truth, each from
/// an empty memory.
fn primitives_score(
    planner: &mut Planner,
    (estimate, truth): (&[f32], &[f32]),
    (w, h): (usize, usize),
    toward: (&View, f32),
    motion: &Motion,
) -> PrimitivesScore {
    let mut decide = |image: &[f32]| {
        planner.begin_flight();
        planner.decide_moving(image, w, h, toward, motion)
    };
    let (e, t) = (decide(estimate), decide(truth));
    let stops = |d: &Decision| d.hover || d.velocity.is_none_or(|v| v == [0.0; 3]);
    let (es, ts) = (stops(&e), stops(&t));
    let same = match (es, ts) {
        (true, true) => true,
        (false, false) => e
            .velocity
            .zip(t.velocity)
            .is_some_and(|(a, b)| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-4)),
        _ => false,
    };
    PrimitivesScore {
        same,
        false_stop: es && !ts,
        false_go: !es && ts,
    }
}

/// Evaluate the spec's estimators on its split (one progress unit a sample). Once `stop` is asked
/// no estimator's evaluation begins (those journalled are still taken), and the error is a
/// [`Stopped`]: with a journal (`spec.out`), the estimator
/// being evaluated finishes and is journalled first, since an estimator is what `--resume` takes
/// up; without one nothing is kept, and the evaluation ends at the next sample.
pub fn evaluate(spec: &Spec, progress: &dyn TrainProgress, stop: &Stop) -> Result<Vec<Evaluated>> {
    let estimators = &spec.estimators;
    let constants = spec.clearance();
    if estimators.is_empty() {
        bail!("no estimators to evaluate");
    }
    let data = Dataset::open(&spec.data)?;
    let infos = crate::learn::take(&data, spec.split, spec.limit);
    if infos.is_empty() {
        bail!("{}: the {} split is empty", spec.data.display(), spec.split);
    }
    let (w, h) = (data.manifest.width, data.manifest.height);
    let picks = before_takeover(&data.manifest, &infos);
    let summaries = |scores: &[Score]| -> BTreeMap<String, Summary> {
        picks
            .iter()
            .map(|(c, p)| (c.clone(), Summary::of(scores, Some(p))))
            .collect()
    };
    let context = Conditions {
        data: spec.data.clone(),
        samples: simrun_hash::fnv1a64(
            infos
                .iter()
                .map(|i| i.stem.as_str())
                .collect::<Vec<_>>()
                .join("\n")
                .as_bytes(),
        ),
        split: spec.split,
        limit: spec.limit,
        cruise_speed: spec.cruise_speed,
        threat_distance: spec.threat_distance,
    };
    // A missing file is an error before any work (a corrupt one when its estimator's turn comes,
    // with the estimators before it kept in the journal).
    for e in estimators {
        for file in e.weights.as_deref().into_iter().chain(
            e.method
                .strip_prefix(simrun_methods::onnx::PREFIX)
                .map(Path::new)
                .filter(|_| !e.method.contains(",config=")),
        ) {
            if !file.exists() {
                bail!("estimator `{}`: {} does not exist", e.label, file.display());
            }
        }
    }
    let journal = spec.out.as_deref().map(journal_path);
    let mut kept = Vec::new();
    if let Some(j) = &journal {
        if spec.resume {
            let (lines, torn) = read_journal(j)?;
            if torn > 0 {
                progress.note(&format!(
                    "{}: {torn} torn line(s) dropped (an interrupted write); those estimators run again",
                    j.display()
                ));
            }
            kept = lines;
            // A finished run's rows are in OUT, not in the journal: an added estimator extends it.
            if let Some(out) = spec.out.as_deref() {
                match read_out(out) {
                    Ok(rows) => kept.extend(rows),
                    Err(e) => progress.note(&format!("{e:#}; its rows are computed again")),
                }
            }
        } else {
            std::fs::write(j, "").with_context(|| format!("cannot write {}", j.display()))?;
        }
    }
    let mut ideal = {
        let p = instances(&Estimator {
            label: IDEAL.into(),
            method: IDEAL.into(),
            weights: None,
        })?;
        (p.native, p.metric)
    };
    let mut planners = planners(spec, constants)?;
    let mut primitives = primitives_planner()?;
    let pinhole = [
        (w as f32 / 2.0) / (data.manifest.hfov_deg.to_radians() / 2.0).tan(),
        w as f32 / 2.0,
        h as f32 / 2.0,
    ];
    let tick_s = 1.0 / simrun_harness::Settings::default().control_hz;
    let rays = View::pinhole_rays(w, h);
    let sections: Vec<SectionEntry> = straight_ahead(&PlannerConfig::default(), w, h, &rays);
    let view = View {
        rays: &rays,
        sections: &sections,
    };
    let (mut truth_n, mut truth_m, mut est_n, mut est_m) = (vec![], vec![], vec![], vec![]);
    progress.phase(
        &format!("open-loop, {} estimators", estimators.len()),
        infos.len() * estimators.len(),
        "samples",
    );
    let mut rows = Vec::with_capacity(estimators.len());
    let stopped = |rows: &[Evaluated]| -> anyhow::Error {
        progress.end_phase();
        Stopped {
            kept: match &journal {
                Some(_) => format!("{} of {} estimators", rows.len(), estimators.len()),
                None => "nothing (without --out no estimator is journalled)".into(),
            },
            path: journal.clone(),
        }
        .into()
    };
    for e in estimators {
        let mut pair = instances(e)?;
        // A row scored before the error-by-distance profile existed is scored again.
        if let Some(k) = kept.iter().position(|l| {
            l.conditions.as_ref() == Some(&context)
                && l.estimator == *e
                && l.model == pair.model
                && l.summary.by_distance.is_some()
        }) {
            progress.note(&format!(
                "{}: taken from the journal or the output file, not estimated again",
                e.label
            ));
            for _ in &infos {
                progress.advance(None);
            }
            let mut row = kept.swap_remove(k);
            row.before_takeover = summaries(&row.scores);
            rows.push(row);
            continue;
        }
        if stop.asked() {
            return Err(stopped(&rows));
        }
        let mut scores = Vec::with_capacity(infos.len());
        for info in &infos {
            if journal.is_none() && stop.asked() {
                return Err(stopped(&rows));
            }
            let sample = data.load(info)?;
            let frame = |rgb: &[u8]| Frame {
                width: w,
                height: h,
                rgb: rgb.to_vec(),
                depth: sample.depth.clone(),
                has_rgb: true,
            };
            let (prev, cur) = (frame(&sample.prev_rgb), frame(&sample.rgb));
            let seed = simrun_hash::fnv1a64(info.stem.as_bytes());
            let frames = (&prev, &cur);
            estimate(ideal.0.as_mut(), seed, frames, &mut truth_n)?;
            estimate(ideal.1.as_mut(), seed, frames, &mut truth_m)?;
            estimate(pair.native.as_mut(), seed, frames, &mut est_n)?;
            estimate(pair.metric.as_mut(), seed, frames, &mut est_m)?;
            let mut s = Score {
                near: [MetricsAcc::near(NEAR_M[0]), MetricsAcc::near(NEAR_M[1])],
                by_distance: Some(ByDistanceAcc::default()),
                ..Default::default()
            };
            s.all.add(&est_m, &sample.depth);
            if let Some(p) = &mut s.by_distance {
                p.add(&est_m, &sample.depth);
            }
            for acc in &mut s.near {
                acc.add(&est_m, &sample.depth);
            }
            let [paper, perez, clearance] = &mut planners;
            s.agree = [
                same_section(paper, (&est_n, &truth_n), w, h, (&view, spec.cruise_speed)),
                same_section(perez, (&est_n, &truth_n), w, h, (&view, spec.cruise_speed)),
                same_section(
                    clearance,
                    (&est_m, &truth_m),
                    w,
                    h,
                    (&view, spec.cruise_speed),
                ),
            ];
            s.section_error_m =
                section_near_error(clearance, (&est_m, &truth_m), w, h, &rays, &constants);
            s.primitives = Some(primitives_score(
                &mut primitives,
                (&est_m, &truth_m),
                (w, h),
                (&view, spec.cruise_speed),
                &motion_of(info, pinhole, tick_s),
            ));
            scores.push(s);
            progress.advance(None);
        }
        let evaluated = Evaluated {
            estimator: e.clone(),
            model: pair.model.take(),
            summary: Summary::of(&scores, None),
            before_takeover: summaries(&scores),
            scores,
            conditions: Some(context.clone()),
        };
        if let Some(j) = &journal {
            use std::io::Write;
            let line = serde_json::to_string(&evaluated)?;
            // A process ended at once (a second Ctrl-C) waits for the line being written.
            let _whole = stop.writing();
            std::fs::OpenOptions::new()
                .append(true)
                .create(true)
                .open(j)
                .and_then(|mut f| writeln!(f, "{line}"))
                .with_context(|| format!("cannot append to {}", j.display()))?;
            let back: Evaluated = serde_json::from_str(&line)?;
            rows.push(back);
        } else {
            rows.push(evaluated);
        }
    }
    progress.end_phase();
    Ok(rows)
}

/// The Markdown table of `rows`' summaries.
pub fn markdown(rows: &[Evaluated], split: Split, data: &Path) -> String {
    let mut md = format!(
        "Open-loop metrics on the {split} split of `{}` ({} samples): RMSE (m), Rel and delta1 of the metric estimate over every valid pixel and over the pixels of truth under 10 m and 20 m; the share of frames on which each planner rule picks the ideal camera's section (paper and perez on native units, clearance on metres); the mean section-level near-distance error (m).\n\n",
        data.display(),
        rows.first().map_or(0, |r| r.summary.samples)
    );
    md += "| estimator | RMSE | Rel | δ1 | RMSE <10 m | Rel <10 m | δ1 <10 m | RMSE <20 m | δ1 <20 m | agree paper | agree perez | agree clearance | section error m |\n";
    md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for r in rows {
        let s = &r.summary;
        md += &format!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            r.estimator.label,
            s.all.rmse,
            s.all.rel,
            s.all.delta1,
            s.near10.rmse,
            s.near10.rel,
            s.near10.delta1,
            s.near20.rmse,
            s.near20.delta1,
            s.agree[0],
            s.agree[1],
            s.agree[2],
            s.section_error_m
        );
    }
    md += &by_distance_markdown(rows);
    md += &primitives_markdown(rows);
    md += &before_takeover_markdown(rows);
    md
}

/// The primitives rule's table (rows scored before it was recorded: `-`).
fn primitives_markdown(rows: &[Evaluated]) -> String {
    let mut md = String::from(
        "\nThe primitives rule (the measuring protocol's planner), decided on the estimate and on the truth from an empty memory with the sample's pose and velocity, straight ahead preferred: the share of frames with the same decision (both stop, or the same primitive), the share where it stops on the estimate but flies on the truth (a phantom obstacle), and the reverse (a missed one).\n\n| estimator | agree primitives | false stop | false go |\n|---|---|---|---|\n",
    );
    for r in rows {
        match r.summary.primitives {
            Some(p) => {
                md += &format!(
                    "| {} | {:.3} | {:.3} | {:.3} |\n",
                    r.estimator.label, p.agree, p.false_stop, p.false_go
                )
            }
            None => md += &format!("| {} | - | - | - |\n", r.estimator.label),
        }
    }
    md
}

/// The third table, for a dataset recorded with takeover: each estimator's metrics on the frames
/// of the [`BEFORE_TAKEOVER_S`] before each takeover, per cause.
fn before_takeover_markdown(rows: &[Evaluated]) -> String {
    let causes: Vec<(&String, usize)> = rows
        .first()
        .map(|r| {
            r.before_takeover
                .iter()
                .map(|(c, s)| (c, s.samples))
                .collect()
        })
        .unwrap_or_default();
    if causes.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\nOn the frames the recorded method flew itself in the {BEFORE_TAKEOVER_S} s before a takeover began ({}): RMSE (m), Rel, RMSE under 10 m, the clearance rule's agreement, the section error (m).\n\n",
        causes
            .iter()
            .map(|(c, n)| format!("{c}: {n} samples"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    md += "| estimator |";
    for (c, _) in &causes {
        md += &format!(" {c}: RMSE | Rel | RMSE <10 m | agree clearance | section error m |");
    }
    md += "\n|---|";
    md += &"---|".repeat(5 * causes.len());
    md += "\n";
    for r in rows {
        md += &format!("| {} |", r.estimator.label);
        for (c, _) in &causes {
            match r.before_takeover.get(*c) {
                Some(s) => {
                    md += &format!(
                        " {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
                        s.all.rmse, s.all.rel, s.near10.rmse, s.agree[2], s.section_error_m
                    )
                }
                None => md += &" - |".repeat(5),
            }
        }
        md += "\n";
    }
    md
}

/// The second table: each estimator's error-by-distance profile, RMSE then AbsRel per bin, `-`
/// for a bin without pixels (or a row scored before the profile was recorded).
fn by_distance_markdown(rows: &[Evaluated]) -> String {
    let labels: Vec<String> = DISTANCE_BINS_M
        .windows(2)
        .map(|w| format!("{}-{}", w[0], w[1]))
        .collect();
    let mut md = String::from(
        "\nError by true depth: RMSE (m) and AbsRel of the metric estimate over the valid pixels whose truth is in each bin (m, lower end included); - where no pixel of the split is in the bin.\n\n",
    );
    md += "| estimator |";
    for what in ["RMSE", "AbsRel"] {
        for l in &labels {
            md += &format!(" {what} {l} m |");
        }
    }
    md += "\n|---|";
    md += &"---|".repeat(2 * labels.len());
    md += "\n";
    for r in rows {
        md += &format!("| {} |", r.estimator.label);
        let bins = r.summary.by_distance.as_deref();
        let picks: [fn(&DistanceBin) -> Option<f64>; 2] = [|b| b.rmse, |b| b.abs_rel];
        for pick in picks {
            for k in 0..labels.len() {
                match bins.and_then(|b| b.get(k)).and_then(pick) {
                    Some(v) => md += &format!(" {v:.3} |"),
                    None => md += " - |",
                }
            }
        }
        md += "\n";
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The primitives rule agrees with itself on the truth, and stops for an image of everything
    /// at 1 m where open space lets it fly: a phantom obstacle, not a missed one.
    #[test]
    fn the_primitives_rule_agrees_on_the_truth_and_stops_for_a_phantom_wall() {
        let (w, h) = (64, 64);
        let mut p = primitives_planner().unwrap();
        let rays = View::pinhole_rays(w, h);
        let sections = straight_ahead(&PlannerConfig::default(), w, h, &rays);
        let view = View {
            rays: &rays,
            sections: &sections,
        };
        let info = simrun_dataset::SampleInfo {
            index: 0,
            split: Split::Test,
            map: "city".into(),
            flight: 0,
            tick: 10,
            time: 1.0,
            stem: String::new(),
            pose: simrun_dataset::Pose {
                position: [0.0, 0.0, 3.0],
                rotation: [0.0, 0.0, 0.0, 1.0],
            },
            prev_pose: simrun_dataset::Pose {
                position: [-0.3, 0.0, 3.0],
                rotation: [0.0, 0.0, 0.0, 1.0],
            },
            taken_over: false,
        };
        let motion = motion_of(&info, [w as f32 / 2.0, w as f32 / 2.0, h as f32 / 2.0], 0.1);
        assert!((motion.velocity[0] - 3.0).abs() < 1e-4);
        let open = vec![255.0f32; w * h];
        let wall = vec![1.0f32; w * h];
        let same = primitives_score(&mut p, (&open, &open), (w, h), (&view, 5.0), &motion);
        assert_eq!(
            same,
            PrimitivesScore {
                same: true,
                false_stop: false,
                false_go: false
            }
        );
        let phantom = primitives_score(&mut p, (&wall, &open), (w, h), (&view, 5.0), &motion);
        assert_eq!(
            phantom,
            PrimitivesScore {
                same: false,
                false_stop: true,
                false_go: false
            }
        );
        let missed = primitives_score(&mut p, (&open, &wall), (w, h), (&view, 5.0), &motion);
        assert!(missed.false_go && !missed.same && !missed.false_stop);
        let score = |primitives| Score {
            near: [MetricsAcc::near(NEAR_M[0]), MetricsAcc::near(NEAR_M[1])],
            primitives,
            ..Default::default()
        };
        let scores = [score(Some(same)), score(Some(phantom))];
        let sum = Summary::of(&scores, None).primitives.unwrap();
        assert_eq!((sum.agree, sum.false_stop, sum.false_go), (0.5, 0.5, 0.0));
        // A sample scored before the rule was recorded leaves the share unknown.
        assert!(
            Summary::of(&[score(Some(same)), score(None)], None)
                .primitives
                .is_none()
        );
    }

    /// The frames before a takeover are those the method flew itself in the 2 s before it began,
    /// per cause, and a frame the ideal camera flew is never among them.
    #[test]
    fn the_frames_before_a_takeover_are_the_methods_own_in_the_window() {
        use simrun_dataset::{FlightEnd, Manifest, Pose, SampleInfo, SplitCounts, TakeoverStart};
        let mut m = Manifest::new(
            8,
            8,
            90.0,
            1,
            5,
            80,
            SplitCounts::default(),
            vec!["city".into()],
            "ours",
            "-",
            "-",
            serde_json::Value::Null,
        );
        let start = |time: f64, cause: &str| TakeoverStart {
            time,
            cause: cause.into(),
        };
        m.flight_ends.entry("city".into()).or_default().insert(
            0,
            FlightEnd {
                outcome: "timeout".into(),
                time: 20.0,
                taken_over_ticks: 40,
                takeovers: vec![start(5.0, "near"), start(12.0, "stall")],
            },
        );
        let sample = |flight: usize, time: f64, taken_over: bool| SampleInfo {
            index: 0,
            split: Split::Test,
            map: "city".into(),
            flight,
            tick: (time * 10.0) as usize,
            time,
            stem: String::new(),
            pose: Pose::default(),
            prev_pose: Pose::default(),
            taken_over,
        };
        let infos = [
            sample(0, 2.5, false),  // 2.5 s before: outside
            sample(0, 3.0, false),  // exactly 2 s before: inside
            sample(0, 4.5, false),  // inside
            sample(0, 5.0, true),   // the takeover's own tick
            sample(0, 10.5, true),  // flown by the ideal camera, before the stall
            sample(0, 11.5, false), // before the stall
            sample(1, 4.5, false),  // another flight, no takeover
        ];
        let refs: Vec<&SampleInfo> = infos.iter().collect();
        let picks = before_takeover(&m, &refs);
        assert_eq!(picks["near"], vec![1, 2]);
        assert_eq!(picks["stall"], vec![5]);
        assert_eq!(picks.len(), 2);
    }

    /// A summary merges the per-sample sums (so RMSE is over pixels, not a mean of per-sample
    /// RMSEs), counts agreement per rule, and a resample counts a sample as often as it is picked.
    #[test]
    fn a_summary_merges_samples_and_a_resample_repeats_them() {
        let score = |e: f32, agree: [bool; 3], section: f64| {
            let mut s = Score {
                near: [MetricsAcc::near(NEAR_M[0]), MetricsAcc::near(NEAR_M[1])],
                agree,
                section_error_m: section,
                ..Default::default()
            };
            let (est, truth) = (vec![5.0 + e, 30.0 + e], vec![5.0, 30.0]);
            s.all.add(&est, &truth);
            for acc in &mut s.near {
                acc.add(&est, &truth);
            }
            s
        };
        let scores = [
            score(0.0, [true, true, false], 0.0),
            score(2.0, [false, true, true], 4.0),
        ];
        let all = Summary::of(&scores, None);
        assert_eq!(all.samples, 2);
        // Errors 0, 0, 2, 2 over four pixels: RMSE sqrt(8 / 4).
        assert!((all.all.rmse - 2f64.sqrt()).abs() < 1e-9, "{all:?}");
        // Under 10 m only the 5 m pixels: errors 0 and 2.
        assert!((all.near10.rmse - 2f64.sqrt()).abs() < 1e-9);
        assert_eq!(all.near10.pixels, 2);
        assert_eq!(all.near20.pixels, 2);
        assert_eq!(all.agree, [0.5, 1.0, 0.5]);
        assert_eq!(all.section_error_m, 2.0);
        let twice_second = Summary::of(&scores, Some(&[1, 1]));
        assert_eq!(twice_second.samples, 2);
        assert!((twice_second.all.rmse - 2.0).abs() < 1e-9);
        assert_eq!(twice_second.agree, [0.0, 1.0, 1.0]);
        assert_eq!(twice_second.section_error_m, 4.0);
    }

    /// The error-by-distance profile of crafted samples: known errors per bin, merged over samples
    /// and resamples, an empty bin empty (null in the JSON, `-` in the Markdown), the first table's
    /// columns as they were, and rows scored before the profile existed shown without one.
    #[test]
    fn the_distance_profile_has_known_errors_per_bin_and_empty_bins_stay_empty() {
        // Truth 1 m (bin 0-3), 8 m (6-10), 15 m (10-20), 30 m (20-50), 100 m (50-255); nothing in
        // 3-6 m. Sample k is off by k + 1 metres at 1 m and by 10 (k + 1) % at the others.
        let truth = [1.0f32, 8.0, 15.0, 30.0, 100.0, f32::INFINITY];
        let score = |k: usize| {
            let f = (k + 1) as f32;
            let est = [
                1.0 + f,
                8.0 * (1.0 + 0.1 * f),
                15.0 * (1.0 - 0.1 * f),
                30.0 * (1.0 + 0.1 * f),
                100.0 * (1.0 - 0.1 * f),
                7.0,
            ];
            let mut s = Score {
                near: [MetricsAcc::near(NEAR_M[0]), MetricsAcc::near(NEAR_M[1])],
                by_distance: Some(ByDistanceAcc::default()),
                ..Default::default()
            };
            s.all.add(&est, &truth);
            for acc in &mut s.near {
                acc.add(&est, &truth);
            }
            s.by_distance.as_mut().unwrap().add(&est, &truth);
            s
        };
        let scores = [score(0), score(1)];
        let sum = Summary::of(&scores, None);
        let bins = sum.by_distance.as_ref().expect("recorded");
        assert_eq!(bins.len(), DISTANCE_BINS_M.len() - 1);
        let pixels: Vec<u64> = bins.iter().map(|b| b.pixels).collect();
        assert_eq!(pixels, [2, 0, 2, 2, 2, 2]);
        let close = |a: Option<f64>, b: f64| a.is_some_and(|a| (a - b).abs() < 1e-5);
        // 0-3 m: errors 1 and 2 m at 1 m: RMSE sqrt(5 / 2), AbsRel 1.5.
        assert!(
            close(bins[0].rmse, 2.5f64.sqrt()) && close(bins[0].abs_rel, 1.5),
            "{bins:?}"
        );
        assert_eq!((bins[1].rmse, bins[1].abs_rel), (None, None));
        // 6-10 m: 0.8 and 1.6 m at 8 m; AbsRel 0.15 in every bin beyond 3 m.
        assert!(close(bins[2].rmse, ((0.64f64 + 2.56) / 2.0).sqrt()));
        assert!(close(bins[5].rmse, ((100.0f64 + 400.0) / 2.0).sqrt()));
        for b in &bins[2..] {
            assert!(close(b.abs_rel, 0.15), "{b:?}");
        }
        // A resample of the second sample twice is that sample's profile.
        let again = Summary::of(&scores, Some(&[1, 1]));
        assert!(close(again.by_distance.as_ref().unwrap()[0].rmse, 2.0));
        // JSON: the empty bin is null, not 0 or NaN.
        let json = serde_json::to_value(&sum).unwrap();
        assert!(json["by_distance"][1]["rmse"].is_null(), "{json}");
        assert!(json["by_distance"][1]["abs_rel"].is_null(), "{json}");
        assert_eq!(json["by_distance"][1]["pixels"], 0);
        // Markdown: the first table unchanged, the profile a second one, "-" where it is empty.
        let row = |label: &str, summary: Summary, scores: Vec<Score>| Evaluated {
            estimator: format!("{label}=depth255").parse().unwrap(),
            model: None,
            summary,
            scores,
            conditions: None,
            before_takeover: BTreeMap::new(),
        };
        let mut old = scores[0].clone();
        old.by_distance = None;
        let old_sum = Summary::of(std::slice::from_ref(&old), None);
        assert!(old_sum.by_distance.is_none());
        // A summary mixing old and new samples has no profile either.
        assert!(
            Summary::of(&[old.clone(), scores[1].clone()], None)
                .by_distance
                .is_none()
        );
        let rows = [
            row("crafted", sum.clone(), scores.to_vec()),
            row("old", old_sum, vec![old]),
        ];
        let md = markdown(&rows, Split::Test, Path::new("data"));
        let first = format!(
            "| crafted | {:.3} | {:.3} | {:.3} |",
            sum.all.rmse, sum.all.rel, sum.all.delta1
        );
        assert!(md.contains(&first), "{md}");
        assert!(
            md.contains("| estimator | RMSE | Rel | δ1 | RMSE <10 m |"),
            "{md}"
        );
        assert!(md.contains("| RMSE 0-3 m | RMSE 3-6 m | RMSE 6-10 m | RMSE 10-20 m | RMSE 20-50 m | RMSE 50-255 m | AbsRel 0-3 m |"), "{md}");
        let profile = md
            .lines()
            .find(|l| l.starts_with("| crafted |") && l.contains(" - |"))
            .unwrap();
        let cells: Vec<&str> = profile.split('|').map(str::trim).collect();
        // | crafted | 6 RMSE | 6 AbsRel |: the 3-6 m bin is "-" in both halves, the others numbers.
        assert_eq!(cells.len(), 15, "{profile}");
        assert_eq!((cells[3], cells[9]), ("-", "-"), "{profile}");
        assert_eq!(cells[2], format!("{:.3}", 2.5f64.sqrt()));
        assert_eq!(cells[8], "1.500");
        assert!(
            !profile.contains("NaN") && !profile.contains(" 0.000 "),
            "{profile}"
        );
        let old_line = md
            .lines()
            .filter(|l| l.starts_with("| old |"))
            .nth(1)
            .unwrap();
        assert_eq!(old_line.matches(" - |").count(), 12, "{old_line}");
        // Rows read back from a file written before the profile: no profile, no error.
        let mut legacy = serde_json::to_value(&rows[0]).unwrap();
        legacy["summary"]
            .as_object_mut()
            .unwrap()
            .remove("by_distance");
        for s in legacy["scores"].as_array_mut().unwrap() {
            s.as_object_mut().unwrap().remove("by_distance");
        }
        let back: Evaluated = serde_json::from_value(legacy).unwrap();
        assert!(back.summary.by_distance.is_none() && back.scores[0].by_distance.is_none());
    }
}
