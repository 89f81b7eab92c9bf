//! The analysis of the depth-vs-crashes study (issue 34), as `scenarios/depth-vs-crashes-grid.toml`
//! pre-registers it: for each protocol (the grid's designs) and each open-loop metric of
//! `simrun_learning::openloop`, Spearman's rho over the population of estimators between the
//! metric and the failure rate (and the collision rate), maps pooled, with a 95 % percentile
//! bootstrap interval: each of 2000 resamples (seed 34) draws flights with replacement, the same
//! flight indices for every estimator (so the pairing is kept), and test samples with replacement,
//! the same for every estimator. Every metric is entered as an error (larger is worse: `1 - delta`,
//! `1 - agreement`), so that a metric that predicts crashes has a positive rho and "the best
//! predictor" is the one of largest rho under the measuring protocol. Each learned estimator's
//! noise-equivalent sigma comes from the grid's ladder.
//!
//! Estimators are those with both a finished cell under the protocol and an open-loop row; the
//! report says how many cells are flown, and is written whatever the numbers are.

use anyhow::{Context, Result, bail};
use simrun_experiment::sweep::{Grid, finished_cell, label_of, sigma_of};
use simrun_harness::{FlightRecord, Outcome};
use simrun_learning::openloop::{Evaluated, Summary};
use std::collections::BTreeMap;
use std::path::Path;

/// Bootstrap resamples and their seed (pre-registered).
pub const RESAMPLES: usize = 2000;
pub const SEED: u64 = 34;

/// An open-loop metric: its name, and its value (as an error) in a summary.
pub type Metric = (&'static str, fn(&Summary) -> f64);

/// The open-loop metrics, each as an error (larger is worse), in the report's order.
pub const METRICS: [Metric; 19] = [
    ("RMSE", |s| s.all.rmse),
    ("Rel", |s| s.all.rel),
    ("1 - delta1", |s| 1.0 - s.all.delta1),
    ("1 - delta2", |s| 1.0 - s.all.delta2),
    ("1 - delta3", |s| 1.0 - s.all.delta3),
    ("RMSE < 10 m", |s| s.near10.rmse),
    ("Rel < 10 m", |s| s.near10.rel),
    ("1 - delta1 < 10 m", |s| 1.0 - s.near10.delta1),
    ("1 - delta2 < 10 m", |s| 1.0 - s.near10.delta2),
    ("1 - delta3 < 10 m", |s| 1.0 - s.near10.delta3),
    ("RMSE < 20 m", |s| s.near20.rmse),
    ("Rel < 20 m", |s| s.near20.rel),
    ("1 - delta1 < 20 m", |s| 1.0 - s.near20.delta1),
    ("1 - delta2 < 20 m", |s| 1.0 - s.near20.delta2),
    ("1 - delta3 < 20 m", |s| 1.0 - s.near20.delta3),
    ("1 - agreement, paper rule", |s| 1.0 - s.agree[0]),
    ("1 - agreement, Perez rule", |s| 1.0 - s.agree[1]),
    ("1 - agreement, clearance rule", |s| 1.0 - s.agree[2]),
    ("section near-distance error (m)", |s| s.section_error_m),
];

/// Ranks of `v` (1-based), ties given their mean rank.
pub fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rho of `x` and `y`: Pearson's correlation of their ranks (ties averaged). `None`
/// when either is constant or there are fewer than 3 pairs.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 3 {
        return None;
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// The 2.5th and 97.5th percentiles of `v` (sorted in place; NaN-free).
pub(crate) fn percentile_ci(v: &mut [f64]) -> Option<[f64; 2]> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Some([at(0.025), at(0.975)])
}

/// One estimator of a protocol: its flights (maps pooled, in a fixed order) and its open-loop
/// samples.
struct Member<'a> {
    label: String,
    /// Per pooled flight: (failed, collided).
    flights: Vec<(bool, bool)>,
    openloop: &'a Evaluated,
}

/// A rho and its interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rho {
    pub rho: Option<f64>,
    pub ci95: Option<[f64; 2]>,
}

impl Rho {
    pub(crate) fn cell(&self) -> String {
        match (self.rho, self.ci95) {
            (Some(r), Some([lo, hi])) => format!("{r:+.3} [{lo:+.3}, {hi:+.3}]"),
            (Some(r), None) => format!("{r:+.3}"),
            _ => "-".into(),
        }
    }

    /// Whether the interval lies above 0.
    pub fn above_zero(&self) -> bool {
        self.ci95.is_some_and(|[lo, _]| lo > 0.0)
    }
}

/// One protocol's analysis.
#[derive(Clone, Debug)]
pub struct Protocol {
    pub label: String,
    /// The estimators analysed (flown and measured open loop).
    pub estimators: Vec<String>,
    /// Per metric of [`METRICS`]: rho against the failure rate and against the collision rate.
    pub rho: Vec<(Rho, Rho)>,
    /// Per estimator: its cell's outcomes and each metric's value.
    pub points: Vec<Point>,
}

/// One estimator of a protocol: its label, its flown cell's outcomes (maps pooled) and each of
/// [`METRICS`]' values.
#[derive(Clone, Debug)]
pub struct Point {
    pub label: String,
    pub counts: Counts,
    pub metrics: Vec<f64>,
}

impl Point {
    /// The failure rate (a fraction).
    pub fn failure(&self) -> f64 {
        self.counts.failed as f64 / self.counts.flights.max(1) as f64
    }
}

/// A flown cell's outcomes, maps pooled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Counts {
    pub flights: usize,
    pub failed: usize,
    pub collided: usize,
}

impl Counts {
    fn of(flights: &[(bool, bool)]) -> Counts {
        Counts {
            flights: flights.len(),
            failed: flights.iter().filter(|f| f.0).count(),
            collided: flights.iter().filter(|f| f.1).count(),
        }
    }

    /// A rate in % with its 95 % Wilson interval, as a table cell.
    fn cell(k: usize, n: usize) -> String {
        let (lo, hi) = simrun_harness::stats::wilson(k, n);
        format!(
            "{:.1} [{:.1}, {:.1}]",
            100.0 * k as f64 / n.max(1) as f64,
            100.0 * lo,
            100.0 * hi
        )
    }
}

/// One estimator of the population: its open-loop summary (if measured) and, per protocol (in
/// [`Analysis::protocols`]' order), its flown cell's outcomes (if finished).
#[derive(Clone, Debug)]
pub struct Row {
    pub label: String,
    pub openloop: Option<Summary>,
    pub counts: Vec<Option<Counts>>,
}

/// The whole analysis.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub protocols: Vec<Protocol>,
    /// Every estimator of the grid, in its order.
    pub rows: Vec<Row>,
    /// The ladder's estimators (labels), in the order of their sigmas: drawn as a curve.
    pub ladder: Vec<String>,
    /// Cells finished, of all the grid's cells.
    pub cells: (usize, usize),
    /// Learned estimators' noise-equivalent sigma under the protocol that has a ladder curve
    /// (label, sigma in words).
    pub sigmas: Vec<(String, String, String)>,
    pub resamples: usize,
}

pub(crate) fn pooled(f: &simrun_harness::ResultFile) -> Vec<(bool, bool)> {
    let mut flights: Vec<(&str, &FlightRecord)> = f
        .runs
        .iter()
        .flat_map(|r| r.flights.iter().map(move |x| (r.map.as_str(), x)))
        .collect();
    flights.sort_by(|a, b| (a.0, a.1.index).cmp(&(b.0, b.1.index)));
    flights
        .iter()
        .map(|(_, x)| {
            (
                x.outcome != Outcome::Reached,
                x.outcome == Outcome::Collision,
            )
        })
        .collect()
}

/// Resample `r`'s draw of `n` indices with replacement on `stream` (1: flights, 2: test samples;
/// `simrun_report::splits` gives each further split a stream of its own, below 16).
pub(crate) fn resample(r: u64, n: usize, stream: u64) -> Vec<usize> {
    (0..n as u64)
        .map(|i| {
            let x = simrun_harness::suite::splitmix64(SEED ^ (r << 40) ^ (stream << 36) ^ i);
            (x % n as u64) as usize
        })
        .collect()
}

/// The share of the flights `pick` draws for which `which` holds.
pub(crate) fn rate(
    flights: &[(bool, bool)],
    pick: &[usize],
    which: fn(&(bool, bool)) -> bool,
) -> f64 {
    let n = pick.len().max(1) as f64;
    pick.iter().filter(|&&i| which(&flights[i])).count() as f64 / n
}

/// The analysis of `grid`'s finished cells against the open-loop rows `openloop`, with
/// `resamples` bootstrap resamples.
pub fn analyse(grid: &Grid, openloop: &[Evaluated], resamples: usize) -> Result<Analysis> {
    let by_label: BTreeMap<&str, &Evaluated> = openloop
        .iter()
        .map(|e| (e.estimator.label.as_str(), e))
        .collect();
    let designs = grid.designs();
    let (mut done, mut total) = (0, 0);
    let mut protocols = Vec::new();
    let mut sigmas = Vec::new();
    let mut rows: Vec<Row> = grid
        .methods
        .iter()
        .map(|m| {
            let label = label_of(m);
            Row {
                openloop: by_label.get(label.as_str()).map(|e| e.summary.clone()),
                label,
                counts: vec![None; designs.len()],
            }
        })
        .collect();
    for (di, d) in designs.iter().enumerate() {
        let mut members = Vec::new();
        let mut rates = BTreeMap::new();
        for (mi, m) in grid.methods.iter().enumerate() {
            total += 1;
            let Some(f) = finished_cell(grid, d, m)? else {
                continue;
            };
            done += 1;
            let label = label_of(m);
            let flights = pooled(&f);
            rows[mi].counts[di] = Some(Counts::of(&flights));
            let all: Vec<usize> = (0..flights.len()).collect();
            rates.insert(label.clone(), rate(&flights, &all, |f| f.0));
            if let Some(e) = by_label.get(label.as_str()) {
                members.push(Member {
                    label,
                    flights,
                    openloop: e,
                });
            }
        }
        if let Some(first) = members.first() {
            let (nf, ns) = (first.flights.len(), first.openloop.scores.len());
            if let Some(m) = members
                .iter()
                .find(|m| m.flights.len() != nf || m.openloop.scores.len() != ns)
            {
                bail!(
                    "design `{}`: `{}` has {} flights and {} open-loop samples, `{}` {nf} and {ns}: they are not paired",
                    d.label,
                    m.label,
                    m.flights.len(),
                    m.openloop.scores.len(),
                    first.label
                );
            }
        }
        protocols.push(protocol(&d.label, &members, resamples));
        // Noise-equivalent sigmas of the learned estimators, from the ladder's failure rates.
        if let Some(ladder) = &grid.ladder {
            let curve: Option<Vec<(f64, f64)>> = ladder
                .sigmas
                .iter()
                .zip(&ladder.methods)
                .map(|(s, m)| rates.get(&label_of(m)).map(|r| (*s, *r)))
                .collect();
            if let Some(curve) = curve {
                for m in &grid.methods {
                    let label = label_of(m);
                    let spec = m.parse::<simrun_methods::estimator::Estimator>().ok();
                    let learned = spec.is_some_and(|e| simrun_methods::is_learned(&e.method));
                    if let (true, Some(r)) = (learned, rates.get(&label)) {
                        sigmas.push((d.label.clone(), label, sigma_of(&curve, *r).to_string()));
                    }
                }
            }
        }
    }
    let ladder = grid
        .ladder
        .as_ref()
        .map(|l| l.methods.iter().map(|m| label_of(m)).collect())
        .unwrap_or_default();
    Ok(Analysis {
        protocols,
        rows,
        ladder,
        cells: (done, total),
        sigmas,
        resamples,
    })
}

fn protocol(label: &str, members: &[Member], resamples: usize) -> Protocol {
    let values = |flights: Option<&[usize]>, samples: Option<&[usize]>| {
        let mut fail = Vec::new();
        let mut coll = Vec::new();
        let mut metrics = vec![Vec::new(); METRICS.len()];
        for m in members {
            let all: Vec<usize>;
            let pick = match flights {
                Some(p) => p,
                None => {
                    all = (0..m.flights.len()).collect();
                    &all
                }
            };
            fail.push(rate(&m.flights, pick, |f| f.0));
            coll.push(rate(&m.flights, pick, |f| f.1));
            let s = Summary::of(&m.openloop.scores, samples);
            for (k, (_, f)) in METRICS.iter().enumerate() {
                metrics[k].push(f(&s));
            }
        }
        (fail, coll, metrics)
    };
    let (fail, coll, metrics) = values(None, None);
    let mut boot: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); METRICS.len()];
    if let Some(first) = members.first() {
        let (nf, ns) = (first.flights.len(), first.openloop.scores.len());
        for r in 0..resamples as u64 {
            let (fp, sp) = (resample(r, nf, 1), resample(r, ns, 2));
            let (f, c, m) = values(Some(&fp), Some(&sp));
            for (k, xs) in m.iter().enumerate() {
                if let Some(v) = spearman(xs, &f) {
                    boot[k].0.push(v);
                }
                if let Some(v) = spearman(xs, &c) {
                    boot[k].1.push(v);
                }
            }
        }
    }
    let rho = metrics
        .iter()
        .zip(boot.iter_mut())
        .map(|(xs, (bf, bc))| {
            (
                Rho {
                    rho: spearman(xs, &fail),
                    ci95: percentile_ci(bf),
                },
                Rho {
                    rho: spearman(xs, &coll),
                    ci95: percentile_ci(bc),
                },
            )
        })
        .collect();
    let points = members
        .iter()
        .enumerate()
        .map(|(i, m)| Point {
            label: m.label.clone(),
            counts: Counts::of(&m.flights),
            metrics: metrics.iter().map(|v| v[i]).collect(),
        })
        .collect();
    Protocol {
        label: label.into(),
        estimators: members.iter().map(|m| m.label.clone()).collect(),
        rho,
        points,
    }
}

/// The index in [`METRICS`] of the best-predicting metric for `p`'s plot, and whether it is the
/// pre-registered one (largest rho against the failure rate under the `measuring` protocol) or,
/// while that protocol has no rho yet, `p`'s own largest.
pub fn best_metric(a: &Analysis, p: &Protocol) -> Option<(usize, bool)> {
    let measuring = a.protocols.iter().find(|p| p.label == "measuring");
    match measuring.and_then(largest_rho) {
        Some((k, _)) => Some((k, true)),
        None => largest_rho(p).map(|(k, _)| (k, false)),
    }
}

/// The index in [`METRICS`] and the value of `p`'s largest rho against the failure rate.
pub fn largest_rho(p: &Protocol) -> Option<(usize, f64)> {
    p.rho
        .iter()
        .enumerate()
        .filter_map(|(k, (f, _))| f.rho.map(|r| (k, r)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// A label as the plots print it: the ladder's `depth255:` prefix dropped.
fn short(label: &str) -> &str {
    label.strip_prefix("depth255:").unwrap_or(label)
}

/// The scatter plots: per protocol with rho, failure rate against the best-predicting metric and
/// against RMSE, each point with its 95 % Wilson interval, the ladder joined as a curve. Written
/// beside `out` as `<stem>-<protocol>.svg` and `.png`; returns (protocol, SVG file name, PNG file
/// name) of each.
pub fn plots(a: &Analysis, out: &Path) -> Result<Vec<(String, String, String)>> {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "depth-vs-crashes".into());
    let dir = out.parent().unwrap_or(Path::new(""));
    let mut written = Vec::new();
    for p in a.protocols.iter().filter(|p| p.points.len() >= 3) {
        let Some((best, _)) = best_metric(a, p) else {
            continue;
        };
        let n = p.points.first().map_or(0, |q| q.counts.flights);
        let panel = |k: usize| {
            // The curve in the ladder's order, then the rest in the grid's.
            let rung = |label: &str| a.ladder.iter().position(|l| l == label);
            let mut order: Vec<&Point> = p.points.iter().collect();
            order.sort_by_key(|q| rung(&q.label).unwrap_or(usize::MAX));
            let points: Vec<simrun_record::ScatterPoint> = order
                .into_iter()
                .map(|q| {
                    let (lo, hi) = simrun_harness::stats::wilson(q.counts.failed, q.counts.flights);
                    simrun_record::ScatterPoint {
                        label: short(&q.label).into(),
                        x: q.metrics[k],
                        rate: q.failure(),
                        lo,
                        hi,
                        curve: rung(&q.label).is_some(),
                    }
                })
                .collect();
            simrun_record::Panel {
                x: METRICS[k].0.to_string(),
                points,
            }
        };
        let mut panels = vec![panel(best)];
        if best != 0 {
            panels.push(panel(0));
        }
        let svg = format!("{stem}-{}.svg", p.label);
        let png = format!("{stem}-{}.png", p.label);
        simrun_record::scatter_plot(
            &dir.join(&svg),
            &dir.join(&png),
            &format!(
                "Protocol `{}`: failure rate against open-loop error ({} estimators, {n} flights each)",
                p.label,
                p.points.len()
            ),
            "failure rate, % (95 % Wilson interval)",
            "noise ladder (sigma 0 to 2)",
            &panels,
        )?;
        written.push((p.label.clone(), svg, png));
    }
    Ok(written)
}

/// The population's tables: each estimator's open-loop metrics, then its rates under each
/// protocol with 95 % Wilson intervals.
fn population(s: &mut String, a: &Analysis) {
    s.push_str("## The population: open-loop metrics\n\nOn the test split (each metric as an error, as in the rho tables; `-`: not measured).\n\n| estimator |");
    for (n, _) in METRICS {
        s.push_str(&format!(" {n} |"));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(METRICS.len()));
    s.push('\n');
    for r in &a.rows {
        s.push_str(&format!("| {} |", r.label));
        for (_, f) in METRICS {
            match &r.openloop {
                Some(sm) => s.push_str(&format!(" {:.4} |", f(sm))),
                None => s.push_str(" - |"),
            }
        }
        s.push('\n');
    }
    s.push_str("\n## The population: flights\n\nFailure (collision or timeout) and collision rates in %, maps pooled, with 95 % Wilson intervals (`-`: cell not flown yet).\n\n| estimator |");
    for p in &a.protocols {
        s.push_str(&format!(" `{0}` failure | `{0}` collision |", p.label));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|---|".repeat(a.protocols.len()));
    s.push('\n');
    for r in &a.rows {
        s.push_str(&format!("| {} |", r.label));
        for c in &r.counts {
            match c {
                Some(c) => s.push_str(&format!(
                    " {} | {} |",
                    Counts::cell(c.failed, c.flights),
                    Counts::cell(c.collided, c.flights)
                )),
                None => s.push_str(" - | - |"),
            }
        }
        s.push('\n');
    }
    s.push('\n');
}

/// The pre-registered primary hypothesis, as the grid's header words it.
pub const HYPOTHESIS: &str = "under the measuring protocol rho(RMSE, failure) > 0 with the CI excluding 0; under the paper protocol it does not";

/// The primary hypothesis judged on `a`: whether it holds, and rho(RMSE, failure) under the
/// measuring and the paper protocol; `None` while either protocol lacks it.
pub fn hypothesis(a: &Analysis) -> Option<(bool, Rho, Rho)> {
    let rmse = |label: &str| {
        a.protocols
            .iter()
            .find(|p| p.label == label)
            .filter(|p| p.estimators.len() >= 3)
            .map(|p| p.rho[0].0)
    };
    let (m, p) = (rmse("measuring")?, rmse("paper")?);
    let holds = m.rho.is_some_and(|r| r > 0.0) && m.above_zero() && !p.above_zero();
    Some((holds, m, p))
}

fn verdict(holds: bool) -> &'static str {
    if holds { "supported" } else { "not supported" }
}

/// The README's block of the study: while cells remain, how many are flown; once every cell is,
/// what the study found in three sentences (which open-loop number to look at before flying, the
/// paper's protocol and the hypothesis, what the intervals cover) and one plot (the measuring
/// protocol's). `plots` are [`plots`]' files and `report` the report's file name, both in `dir` as
/// the README links it.
pub fn readme_block(
    a: &Analysis,
    plots: &[(String, String, String)],
    dir: &str,
    report: &str,
) -> String {
    let (done, total) = a.cells;
    let find = |label: &str| a.protocols.iter().find(|p| p.label == label);
    let measuring = find("measuring").filter(|p| p.estimators.len() >= 3);
    let best = measuring.and_then(|m| best_metric(a, m).map(|(k, _)| (m, k)));
    let plot = |label: &str| {
        plots
            .iter()
            .find(|(l, _, _)| l == label)
            .map(|(_, _, png)| {
                format!("![failure rate against open-loop error, protocol {label}]({dir}/{png})\n")
            })
    };
    let (Some((m, k)), Some((holds, _, rmse_paper)), true) = (best, hypothesis(a), done == total)
    else {
        let mut s = format!(
            "The study is being flown: {done} of {total} cells so far. `simrun study` writes its answer here, in three sentences and the measuring protocol's plot, once every cell is flown; until then [`{report}`]({dir}/{report}) has the interim numbers, which cover only the estimators flown so far.\n"
        );
        if let Some(p) = plot("measuring").or_else(|| plot("paper")) {
            s.push('\n');
            s.push_str(&p);
        }
        return s;
    };
    let n = m.points.first().map_or(0, |q| q.counts.flights);
    let (b, rmse) = (m.rho[k].0, m.rho[0].0);
    let name = METRICS[k].0;
    let against = if k == 0 {
        "; RMSE itself is the best of them".to_string()
    } else {
        let overlap = match (b.ci95, rmse.ci95) {
            (Some([lo, _]), Some([_, hi])) => lo <= hi,
            _ => true,
        };
        format!(
            ", against {} for RMSE{}",
            rmse.cell(),
            if overlap {
                " (the two intervals overlap)"
            } else {
                " (RMSE's interval lies wholly below it)"
            }
        )
    };
    let first = if b.above_zero() {
        format!(
            "**Before flying, look at {name}.** Under the measuring protocol ({} estimators, the same {n} flights each), it has the largest Spearman's rho against the failure rate of the {} open-loop metrics, {}{against}.",
            m.estimators.len(),
            METRICS.len(),
            b.cell()
        )
    } else {
        format!(
            "**No open-loop number predicted the failure rate.** Under the measuring protocol ({} estimators, the same {n} flights each), the largest rho of the {} open-loop metrics, {name}'s, is {}, an interval that reaches 0{against}: fly the estimator.",
            m.estimators.len(),
            METRICS.len(),
            b.cell()
        )
    };
    let paper_best = find("paper")
        .and_then(largest_rho)
        .map_or(String::new(), |(j, r)| {
            format!(" (its largest: {}, {r:+.3})", METRICS[j].0)
        });
    let second = format!(
        "Under the paper's protocol rho(RMSE, failure) is {}{paper_best}, so the pre-registered hypothesis ({HYPOTHESIS}) is **{}**.",
        rmse_paper.cell(),
        verdict(holds)
    );
    let third = format!(
        "The intervals resample flights and test samples, not estimators: they say how precisely this population of {} estimators (the learned networks and their ablations, the ladder's degradations) is ranked, not how far the ranking carries to other estimators; every table is in [`{report}`]({dir}/{report}).",
        a.rows.len()
    );
    let mut s = format!("{first} {second} {third}\n");
    if let Some(p) = plot("measuring") {
        s.push('\n');
        s.push_str(&p);
    }
    s
}

/// The report's Markdown; `plots` are [`plots`]' files.
pub fn markdown(
    a: &Analysis,
    grid_path: &Path,
    openloop_path: &Path,
    plots: &[(String, String, String)],
) -> String {
    let mut s = String::from("# Does better depth mean fewer crashes? (issue 34)\n\n");
    s.push_str(&format!(
        "Made by `simrun study {} --openloop {}` from the grid's finished cells and the open-loop file; the analysis is the one pre-registered in the grid file's header. Spearman's rho over the estimators between each open-loop metric (entered as an error: larger is worse) and the failure rate (collision or timeout, maps pooled) or the collision rate, with a 95 % percentile bootstrap interval over {} resamples (seed {SEED}) that draw flights (paired across estimators) and test samples (the same for every estimator).\n\n",
        grid_path.display(),
        openloop_path.display(),
        a.resamples
    ));
    let (done, total) = a.cells;
    s.push_str(&format!("**Cells flown: {done} of {total}.**"));
    if done < total {
        s.push_str(" The study is not finished: every number below covers only the estimators flown so far, and the hypothesis is not judged until every cell is flown.");
    }
    s.push_str("\n\n");
    for p in &a.protocols {
        s.push_str(&format!(
            "## Protocol `{}`: {} estimators\n\n",
            p.label,
            p.estimators.len()
        ));
        if p.estimators.len() < 3 {
            s.push_str("Fewer than 3 estimators flown and measured: no correlation yet.\n\n");
            continue;
        }
        s.push_str("| open-loop metric (as an error) | rho vs failure [95 % CI] | rho vs collision [95 % CI] |\n|---|---|---|\n");
        for ((name, _), (f, c)) in METRICS.iter().zip(&p.rho) {
            s.push_str(&format!("| {name} | {} | {} |\n", f.cell(), c.cell()));
        }
        if let Some((k, r)) = largest_rho(p) {
            s.push_str(&format!(
                "\nLargest rho against the failure rate: {} ({r:+.3}).\n\n",
                METRICS[k].0
            ));
        }
    }
    if done == total
        && let Some((holds, m, p)) = hypothesis(a)
    {
        s.push_str(&format!(
            "**Primary hypothesis** ({HYPOTHESIS}): **{}** (measuring {}, paper {}).\n\n",
            verdict(holds),
            m.cell(),
            p.cell()
        ));
    }
    for (label, svg, png) in plots {
        let Some(p) = a.protocols.iter().find(|p| &p.label == label) else {
            continue;
        };
        let which = match best_metric(a, p) {
            Some((k, true)) => format!(
                "{} (the best predictor: largest rho against failure under `measuring`)",
                METRICS[k].0
            ),
            Some((k, false)) => format!(
                "{} (this protocol's largest rho; the pre-registered best predictor, `measuring`'s, is not known yet)",
                METRICS[k].0
            ),
            None => "-".into(),
        };
        s.push_str(&format!(
            "## Protocol `{label}`: the scatter plot\n\nFailure rate against {which}, and against RMSE; each point labelled, the noise ladder joined as a curve, x logarithmic (0 drawn at the left end). [PNG]({png})\n\n![failure rate against open-loop error, protocol {label}]({svg})\n\n"
        ));
    }
    if !a.sigmas.is_empty() {
        s.push_str("## Noise-equivalent sigma of the learned estimators\n\n| protocol | estimator | sigma |\n|---|---|---|\n");
        for (p, l, sg) in &a.sigmas {
            s.push_str(&format!("| {p} | {l} | {sg} |\n"));
        }
        s.push('\n');
    }
    population(&mut s, a);
    s
}

/// The README block's name and the command that writes it.
pub const README_BLOCK: &str = "depth-vs-crashes";
pub const README_BY: &str = "simrun study";

/// Analyse and write the report to `out`, and the study's block of each document of `docs` (the
/// README, the guide's chapters; one without the block's markers is left alone), its links
/// relative to the document's folder.
pub fn write(
    grid_path: &Path,
    openloop_path: &Path,
    out: &Path,
    docs: &[std::path::PathBuf],
) -> Result<String> {
    let grid = Grid::load(grid_path)?;
    let text = std::fs::read_to_string(openloop_path)
        .with_context(|| format!("cannot read {}", openloop_path.display()))?;
    let rows: Vec<Evaluated> = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not an open-loop file of `simrun openloop --out`",
            openloop_path.display()
        )
    })?;
    let a = analyse(&grid, &rows, RESAMPLES)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let plots = plots(&a, out)?;
    let md = markdown(&a, grid_path, openloop_path, &plots);
    std::fs::write(out, &md).with_context(|| format!("cannot write {}", out.display()))?;
    for doc in docs {
        // Links relative to the document's folder.
        let dir = out.parent().unwrap_or(Path::new(""));
        let base = doc.parent().unwrap_or(Path::new(""));
        let rel = crate::readme::relative(base, dir);
        let report = out
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let block = readme_block(&a, &plots, &rel, &report);
        crate::readme::update(doc, README_BLOCK, README_BY, &block)?;
    }
    Ok(md)
}

/// Test fixtures shared with the split comparison's tests (`crate::splits`).
#[cfg(test)]
pub(crate) mod fixtures {
    use simrun_learning::openloop::Score;
    use simrun_nets::metrics::MetricsAcc;

    /// One open-loop sample whose estimate is the truth plus `err` m at four depths (5, 8, 12,
    /// 30 m), its section error `err` m.
    pub fn score(err: f32) -> Score {
        let mut s = Score {
            near: [MetricsAcc::near(10.0), MetricsAcc::near(20.0)],
            ..Default::default()
        };
        let truth = [5.0f32, 8.0, 12.0, 30.0];
        let est: Vec<f32> = truth.iter().map(|t| t + err).collect();
        s.all.add(&est, &truth);
        s.near[0].add(&est, &truth);
        s.near[1].add(&est, &truth);
        s.section_error_m = err as f64;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_is_one_for_a_monotone_relation_and_averages_ties() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [1.0, 4.0, 9.0, 16.0, 100.0];
        assert_eq!(spearman(&x, &y), Some(1.0));
        let rev: Vec<f64> = y.iter().rev().copied().collect();
        assert_eq!(spearman(&x, &rev), Some(-1.0));
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
        // By hand: ranks x 1 2 3 4, y 1 3.5 3.5 2 (y = 1, 4, 4, 2); means 2.5 and 2.5;
        // deviations x -1.5 -0.5 0.5 1.5, y -1.5 1 1 -0.5; sum of products 2.25 - 0.5 + 0.5 - 0.75
        // = 1.5, sxx 5, syy 4.5.
        let r = spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 4.0, 4.0, 2.0]).unwrap();
        assert!((r - 1.5 / (5.0f64 * 4.5).sqrt()).abs() < 1e-12, "{r}");
        assert_eq!(spearman(&x, &[2.0; 5]), None);
        assert_eq!(spearman(&x[..2], &y[..2]), None);
    }

    #[test]
    fn the_bootstrap_interval_holds_the_estimate_and_tightens_with_a_clear_relation() {
        // Three estimators whose errors order their failures, one flight outcome list each.
        let score = fixtures::score;
        let evals: Vec<Evaluated> = (0..4)
            .map(|k| Evaluated {
                estimator: format!("e{k}=depth255").parse().unwrap(),
                model: None,
                summary: Summary::of(&[score(k as f32)], None),
                scores: (0..20).map(|i| score(k as f32 + 0.01 * i as f32)).collect(),
                conditions: None,
                before_takeover: Default::default(),
            })
            .collect();
        let members: Vec<Member> = evals
            .iter()
            .enumerate()
            .map(|(k, e)| Member {
                label: e.estimator.label.clone(),
                // Estimator k fails on the first 10 * k of 50 flights.
                flights: (0..50).map(|i| (i < 10 * k, i < 5 * k)).collect(),
                openloop: e,
            })
            .collect();
        let p = protocol("measuring", &members, 200);
        let (f, c) = p.rho[0];
        assert_eq!(f.rho, Some(1.0));
        assert_eq!(c.rho, Some(1.0));
        let [lo, hi] = f.ci95.unwrap();
        assert!(lo > 0.0 && hi <= 1.0 + 1e-12, "{lo} {hi}");
        assert!(f.above_zero());
        assert_eq!(p.points.len(), 4);
        assert!((p.points[2].failure() - 0.4).abs() < 1e-12);
        assert_eq!(
            p.points[2].counts,
            Counts {
                flights: 50,
                failed: 20,
                collided: 10
            }
        );

        // The report of that protocol: both population tables, with each cell's rates and
        // Wilson intervals, and the scatter plot beside the report, the ladder as its curve.
        let rows: Vec<Row> = members
            .iter()
            .map(|m| Row {
                label: m.label.clone(),
                openloop: Some(m.openloop.summary.clone()),
                counts: vec![Some(Counts::of(&m.flights))],
            })
            .collect();
        let a = Analysis {
            protocols: vec![p],
            rows,
            ladder: vec!["e0".into(), "e1".into()],
            cells: (4, 4),
            sigmas: vec![],
            resamples: 200,
        };
        let dir = std::env::temp_dir().join(format!("simrun-dvc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("study.md");
        let plots = plots(&a, &out).unwrap();
        assert_eq!(
            plots,
            vec![(
                "measuring".to_string(),
                "study-measuring.svg".to_string(),
                "study-measuring.png".to_string()
            )]
        );
        let svg = std::fs::read_to_string(dir.join("study-measuring.svg")).unwrap();
        assert!(svg.contains("e3") && svg.contains("noise ladder"));
        assert!(dir.join("study-measuring.png").is_file());
        let md = markdown(&a, Path::new("g.toml"), Path::new("o.json"), &plots);
        // e2 fails on 20 of 50 flights (40 %, Wilson [27.6, 53.8]) and collides on 10.
        let (lo, hi) = simrun_harness::stats::wilson(20, 50);
        let cell = format!(
            "| e2 | 40.0 [{:.1}, {:.1}] | 20.0 [",
            100.0 * lo,
            100.0 * hi
        );
        assert!(md.contains(&cell), "{cell} not in\n{md}");
        assert!(md.contains("## The population: open-loop metrics"));
        assert!(md.contains(
            "![failure rate against open-loop error, protocol measuring](study-measuring.svg)"
        ));
        assert!(md.contains("largest rho against failure under `measuring`"));

        // The README's block: once every cell is flown, three sentences and the measuring
        // protocol's plot. Under this paper protocol the better estimators fail more (rho -1),
        // so the hypothesis holds.
        let paper_members: Vec<Member> = evals
            .iter()
            .enumerate()
            .map(|(k, e)| Member {
                label: e.estimator.label.clone(),
                flights: (0..50).map(|i| (i < 10 * (3 - k), false)).collect(),
                openloop: e,
            })
            .collect();
        let paper = protocol("paper", &paper_members, 200);
        assert!(!paper.rho[0].0.above_zero());
        let mut both = Analysis {
            protocols: vec![a.protocols[0].clone(), paper],
            rows: a.rows.clone(),
            ladder: a.ladder.clone(),
            cells: (8, 8),
            sigmas: vec![],
            resamples: 200,
        };
        let block = readme_block(&both, &plots, "results", "study.md");
        assert!(block.starts_with("**Before flying, look at "), "{block}");
        assert!(
            block.contains("(4 estimators, the same 50 flights each)"),
            "{block}"
        );
        assert!(block.contains("is **supported**"), "{block}");
        assert!(block.contains("population of 4 estimators"), "{block}");
        assert!(block.ends_with(
            "![failure rate against open-loop error, protocol measuring](results/study-measuring.png)\n"
        ));
        assert_eq!(hypothesis(&both).map(|h| h.0), Some(true));
        // While cells remain, only how many are flown, and the plot so far.
        both.cells = (7, 8);
        let block = readme_block(&both, &plots, "results", "study.md");
        assert!(
            block.starts_with("The study is being flown: 7 of 8 cells so far."),
            "{block}"
        );
        assert!(!block.contains("look at"), "{block}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
