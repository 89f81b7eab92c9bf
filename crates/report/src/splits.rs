//! Which test split predicts closed-loop failure better (issue 50's diagnosis): the depth-vs-crashes
//! study's rho ([`crate::depth_vs_crashes`]), computed from the open-loop metrics of the same
//! estimators on several dataset splits, against the same flights, with each split's difference from
//! the first (the baseline split) and its paired bootstrap interval.
//!
//! Each of the resamples draws flights with replacement (the same indices for every estimator and
//! every split, as the study draws them, so a split's rho and the baseline's see the same flights)
//! and, per split, that split's test samples with replacement (the same for every estimator). The
//! baseline split's draws are the study's own (same seed and streams), so its intervals are the
//! study's. The difference's interval is the percentiles of the per-resample differences.
//!
//! Estimators are those with a finished cell under the protocol and a row in every split's file.
//! It must not fly or compute open-loop metrics: it reads what `simrun sweep` and `simrun openloop`
//! wrote.

use crate::depth_vs_crashes::{
    METRICS, RESAMPLES, Rho, SEED, percentile_ci, pooled, rate, resample, spearman,
};
use anyhow::{Context, Result, bail};
use simrun_experiment::sweep::{Grid, finished_cell, label_of};
use simrun_learning::openloop::{Evaluated, Summary};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One protocol's comparison of the splits.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// The grid design (protocol) whose failure rates are predicted.
    pub protocol: String,
    /// The estimators in the comparison.
    pub estimators: Vec<String>,
    /// Per metric of [`METRICS`], per split: rho against the failure rate.
    pub rho: Vec<Vec<Rho>>,
    /// Per metric, per split after the first: its rho minus the first split's.
    pub diff: Vec<Vec<Rho>>,
}

/// An estimator of the comparison: its label, its pooled flights (failed, collided), and its row
/// in each split's file.
type Member<'a> = (String, Vec<(bool, bool)>, Vec<&'a Evaluated>);

/// The comparison of `splits` (name, open-loop rows; the first is the baseline) under each of
/// `grid`'s designs, with `resamples` bootstrap resamples.
pub fn compare(
    grid: &Grid,
    splits: &[(String, Vec<Evaluated>)],
    resamples: usize,
) -> Result<Vec<Comparison>> {
    if splits.len() < 2 || splits.len() > 14 {
        bail!("a comparison takes 2 to 14 splits, not {}", splits.len());
    }
    let by_label: Vec<BTreeMap<&str, &Evaluated>> = splits
        .iter()
        .map(|(_, rows)| {
            rows.iter()
                .map(|e| (e.estimator.label.as_str(), e))
                .collect()
        })
        .collect();
    let splits_names: Vec<String> = splits.iter().map(|(n, _)| n.clone()).collect();
    let mut out = Vec::new();
    for d in grid.designs() {
        let mut members: Vec<Member> = Vec::new();
        for m in &grid.methods {
            let label = label_of(m);
            let rows: Option<Vec<&Evaluated>> = by_label
                .iter()
                .map(|b| b.get(label.as_str()).copied())
                .collect();
            let (Some(rows), Some(f)) = (rows, finished_cell(grid, &d, m)?) else {
                continue;
            };
            members.push((label, pooled(&f), rows));
        }
        if let Some(c) = compare_members(&d.label, &splits_names, &members, resamples)? {
            out.push(c);
        }
    }
    Ok(out)
}

/// One protocol's comparison of its `members` over the splits named `names` (the first the
/// baseline); `None` without members.
fn compare_members(
    protocol: &str,
    names: &[String],
    members: &[Member],
    resamples: usize,
) -> Result<Option<Comparison>> {
    let Some(first) = members.first() else {
        return Ok(None);
    };
    let nf = first.1.len();
    let ns: Vec<usize> = first.2.iter().map(|e| e.scores.len()).collect();
    for (label, flights, rows) in members {
        if flights.len() != nf {
            bail!(
                "design `{}`: `{label}` has {} flights, `{}` {nf}: they are not paired",
                protocol,
                flights.len(),
                first.0
            );
        }
        for (j, e) in rows.iter().enumerate() {
            if e.scores.len() != ns[j] {
                bail!(
                    "split `{}`: `{label}` has {} samples, `{}` {}: not the same samples",
                    names[j],
                    e.scores.len(),
                    first.0,
                    ns[j]
                );
            }
        }
    }
    // Per split and metric, the estimators' values; and the failure rates.
    let values = |fpick: Option<&[usize]>, spicks: &[Option<Vec<usize>>]| {
        let fail: Vec<f64> = members
            .iter()
            .map(|(_, f, _)| match fpick {
                Some(p) => rate(f, p, |x| x.0),
                None => rate(f, &(0..f.len()).collect::<Vec<_>>(), |x| x.0),
            })
            .collect();
        let rho: Vec<Vec<Option<f64>>> = (0..names.len())
            .map(|j| {
                let sums: Vec<Summary> = members
                    .iter()
                    .map(|(_, _, rows)| Summary::of(&rows[j].scores, spicks[j].as_deref()))
                    .collect();
                METRICS
                    .iter()
                    .map(|(_, f)| {
                        let xs: Vec<f64> = sums.iter().map(f).collect();
                        spearman(&xs, &fail)
                    })
                    .collect()
            })
            .collect();
        rho
    };
    let none = vec![None; names.len()];
    let point = values(None, &none);
    // boot[split][metric] and diffs[split - 1][metric]
    let mut boot = vec![vec![Vec::new(); METRICS.len()]; names.len()];
    let mut diffs = vec![vec![Vec::new(); METRICS.len()]; names.len() - 1];
    for r in 0..resamples as u64 {
        let fp = resample(r, nf, 1);
        // The baseline's samples on the study's stream 2; the others on their own.
        let sp: Vec<Option<Vec<usize>>> = ns
            .iter()
            .enumerate()
            .map(|(j, &n)| Some(resample(r, n, 2 + j as u64)))
            .collect();
        let v = values(Some(&fp), &sp);
        for k in 0..METRICS.len() {
            for j in 0..names.len() {
                if let Some(x) = v[j][k] {
                    boot[j][k].push(x);
                }
                if j > 0
                    && let (Some(a), Some(b)) = (v[j][k], v[0][k])
                {
                    diffs[j - 1][k].push(a - b);
                }
            }
        }
    }
    let rho = (0..METRICS.len())
        .map(|k| {
            (0..names.len())
                .map(|j| Rho {
                    rho: point[j][k],
                    ci95: percentile_ci(&mut boot[j][k]),
                })
                .collect()
        })
        .collect();
    let diff = (0..METRICS.len())
        .map(|k| {
            (1..names.len())
                .map(|j| Rho {
                    rho: point[j][k].zip(point[0][k]).map(|(a, b)| a - b),
                    ci95: percentile_ci(&mut diffs[j - 1][k]),
                })
                .collect()
        })
        .collect();
    Ok(Some(Comparison {
        protocol: protocol.into(),
        estimators: members.iter().map(|m| m.0.clone()).collect(),
        rho,
        diff,
    }))
}

/// The comparison's Markdown: one table per protocol, a row per metric.
pub fn markdown(
    grid_path: &Path,
    splits: &[(String, PathBuf)],
    comparisons: &[Comparison],
    resamples: usize,
) -> String {
    let names: Vec<&str> = splits.iter().map(|(n, _)| n.as_str()).collect();
    let mut md = format!(
        "# Which test split predicts closed-loop failure? (issue 50's diagnosis)\n\nMade by `simrun study {} --compare {}` from the grid's finished cells and the open-loop files. Spearman's rho over the estimators between each open-loop metric (as an error) and the failure rate (maps pooled), per split, with 95 % percentile bootstrap intervals over {resamples} resamples (seed {SEED}; flights drawn once per resample for every split, each split's samples drawn on their own); Δ is a split's rho minus `{}`'s, with the interval of the per-resample differences.\n\n",
        grid_path.display(),
        splits
            .iter()
            .map(|(n, p)| format!("{n}={}", p.display()))
            .collect::<Vec<_>>()
            .join(" "),
        names[0],
    );
    for c in comparisons {
        md += &format!(
            "## Protocol `{}`: {} estimators\n\n| open-loop metric (as an error) |",
            c.protocol,
            c.estimators.len()
        );
        for (j, n) in names.iter().enumerate() {
            md += &format!(" `{n}` rho [95 % CI] |");
            if j > 0 {
                md += &format!(" Δ vs `{}` |", names[0]);
            }
        }
        md += "\n|---|";
        md += &"---|".repeat(2 * names.len() - 1);
        md += "\n";
        for (k, (name, _)) in METRICS.iter().enumerate() {
            md += &format!("| {name} |");
            for j in 0..names.len() {
                md += &format!(" {} |", c.rho[k][j].cell());
                if j > 0 {
                    md += &format!(" {} |", c.diff[k][j - 1].cell());
                }
            }
            md += "\n";
        }
        md += "\n";
    }
    md
}

/// Read the splits' open-loop files, compare them under `grid`'s designs, write the report to `out`
/// and return it.
pub fn write(grid_path: &Path, splits: &[(String, PathBuf)], out: &Path) -> Result<String> {
    let grid = Grid::load(grid_path)?;
    let mut rows = Vec::new();
    for (name, path) in splits {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("split `{name}`: cannot read {}", path.display()))?;
        let r: Vec<Evaluated> = serde_json::from_str(&text).with_context(|| {
            format!(
                "split `{name}`: {} is not an open-loop file of `simrun openloop --out`",
                path.display()
            )
        })?;
        rows.push((name.clone(), r));
    }
    let c = compare(&grid, &rows, RESAMPLES)?;
    let md = markdown(grid_path, splits, &c, RESAMPLES);
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(out, &md).with_context(|| format!("cannot write {}", out.display()))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    /// A split whose errors order the estimators as their failure rates do predicts better than one
    /// whose errors are shuffled: its rho is 1, the difference is negative with an interval below
    /// 0; a split compared with itself differs by exactly 0.
    #[test]
    fn a_split_that_orders_the_failures_beats_a_shuffled_one_and_equals_itself() {
        let score = crate::depth_vs_crashes::fixtures::score;
        let row = |k: usize, err: f32| Evaluated {
            estimator: format!("e{k}=depth255").parse().unwrap(),
            model: None,
            summary: Summary::of(&[score(err)], None),
            scores: (0..30).map(|i| score(err + 0.01 * i as f32)).collect(),
            conditions: None,
            before_takeover: Default::default(),
        };
        // Six estimators failing 0, 2, 4, ... of 20 flights; the good split's error grows with
        // the failures, the shuffled one's does not.
        let n = 6;
        let good: Vec<Evaluated> = (0..n).map(|k| row(k, k as f32)).collect();
        let order = [3.0, 0.0, 5.0, 1.0, 4.0, 2.0];
        let shuffled: Vec<Evaluated> = (0..n).map(|k| row(k, order[k])).collect();
        let members: Vec<Member> = (0..n)
            .map(|k| {
                let flights = (0..20).map(|i| (i < 2 * k, false)).collect();
                (
                    format!("e{k}"),
                    flights,
                    vec![&good[k], &shuffled[k], &good[k]],
                )
            })
            .collect();
        let names = ["good", "shuffled", "again"].map(String::from);
        let c = compare_members("measuring", &names, &members, 300)
            .unwrap()
            .unwrap();
        let rmse = METRICS.iter().position(|(n, _)| *n == "RMSE").unwrap();
        assert_eq!(c.rho[rmse][0].rho, Some(1.0));
        let d = c.diff[rmse][0];
        assert!(d.rho.unwrap() < -0.5, "{d:?}");
        assert!(d.ci95.unwrap()[1] < 0.0, "{d:?}");
        assert_eq!(c.diff[rmse][1].rho, Some(0.0));
        assert_eq!(c.estimators.len(), n);
        // Unpaired flights are an error naming the estimator.
        let mut bad = members.clone();
        bad[2].1.pop();
        let e = compare_members("measuring", &names, &bad, 10).unwrap_err();
        assert!(e.to_string().contains("`e2`"), "{e}");
    }
}
