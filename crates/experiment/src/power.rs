//! The power of a paired gate (`simrun power`): what McNemar's one-sided exact test on failures
//! catches with a given number of paired flights, either for a generic regression (a fraction of
//! flights newly failing, with chance churn) or for a named one measured on two paired result files
//! (each map's rates of flights only the reference fails and only the new method fails). The
//! statistics are `simrun_harness::stats`; this module only reads the files and lays out the tables.

use anyhow::{Result, bail};
use simrun_harness::stats::{self, PairedGroup};
use simrun_harness::{ResultFile, compare};

/// The gate's level.
pub const ALPHA: f64 = 0.05;
/// The power a gate is sized for.
pub const TARGET: f64 = 0.8;

/// Markdown table: the smallest regression caught with 80 % power, for each number of paired flights
/// and each chance churn (the fraction of flights that flips each way although nothing got worse).
pub fn generic_table(flights: &[usize], churns: &[f64]) -> String {
    let mut md = String::from(
        "| paired flights | churn % | smallest regression caught with 80 % power (points of failure %) |\n|---|---|---|\n",
    );
    for &n in flights {
        for &churn in churns {
            let d = stats::smallest_regression(n, churn, ALPHA, TARGET)
                .map_or("> 50".to_string(), |d| format!("{:.2}", 100.0 * d));
            md += &format!("| {n} | {:.1} | {d} |\n", 100.0 * churn);
        }
    }
    md
}

/// One map's paired outcomes of two result files: flight index, and whether each failed.
struct MapPairs {
    map: String,
    failed: Vec<(usize, bool, bool)>,
}

/// Markdown: for each count of flights per map, the modelled power of the gate to catch `new` failing
/// more than `reference` on `maps` (each map's discordance rates as the files measure them on all
/// their paired flights), and the test as the files' first flights of each map give it.
pub fn paired_table(
    reference: &ResultFile,
    new: &ResultFile,
    maps: &[String],
    flights: &[usize],
) -> Result<String> {
    let mut pairs = Vec::new();
    let wanted: Vec<&str> = if maps.is_empty() {
        reference.runs.iter().map(|r| r.map.as_str()).collect()
    } else {
        maps.iter().map(String::as_str).collect()
    };
    for map in &wanted {
        let find = |f: &ResultFile| f.runs.iter().find(|r| r.map == *map).cloned();
        let (Some(a), Some(b)) = (find(reference), find(new)) else {
            bail!(
                "map {map}: not in both files (reference has {}; new has {})",
                names(reference),
                names(new)
            );
        };
        compare(&a, &b).map_err(anyhow::Error::msg)?;
        let failed = a
            .flights
            .iter()
            .zip(&b.flights)
            .map(|(x, y)| (x.index, !x.succeeded(), !y.succeeded()))
            .collect();
        pairs.push(MapPairs {
            map: map.to_string(),
            failed,
        });
    }
    let rate = |p: &MapPairs, which: fn(&(usize, bool, bool)) -> bool| {
        p.failed.iter().filter(|f| which(f)).count() as f64 / p.failed.len().max(1) as f64
    };
    let ref_only = |f: &(usize, bool, bool)| f.1 && !f.2;
    let new_only = |f: &(usize, bool, bool)| f.2 && !f.1;
    let mut md = format!(
        "`{}` against `{}` on {} (suite `{}`): paired one-sided McNemar exact test on failures, p < {ALPHA}.\n\n",
        new.method,
        reference.method,
        wanted.join(", "),
        reference.suite.name
    );
    md +=
        "| map | paired flights | only reference fails % | only new fails % |\n|---|---|---|---|\n";
    for p in &pairs {
        md += &format!(
            "| {} | {} | {:.2} | {:.2} |\n",
            p.map,
            p.failed.len(),
            100.0 * rate(p, ref_only),
            100.0 * rate(p, new_only)
        );
    }
    md += "\n| flights per map | paired flights | power (model) | first flights of each map: only ref. / only new fail, p |\n|---|---|---|---|\n";
    for &n in flights {
        let groups: Vec<PairedGroup> = pairs
            .iter()
            .map(|p| PairedGroup {
                flights: n,
                p_ref_only: rate(p, ref_only),
                p_new_only: rate(p, new_only),
            })
            .collect();
        let power = stats::mcnemar_power(&groups, ALPHA);
        let observed = if pairs
            .iter()
            .all(|p| p.failed.iter().filter(|f| f.0 < n).count() == n)
        {
            let count = |which: fn(&(usize, bool, bool)) -> bool| {
                pairs
                    .iter()
                    .flat_map(|p| p.failed.iter().filter(|f| f.0 < n))
                    .filter(|f| which(f))
                    .count()
            };
            let (b, c) = (count(ref_only), count(new_only));
            format!("{b} / {c}, p {:.3}", stats::mcnemar_exact_one_sided(b, c))
        } else {
            "(the files hold fewer)".into()
        };
        md += &format!(
            "| {n} | {} | {:.0} % | {observed} |\n",
            n * pairs.len(),
            100.0 * power
        );
    }
    Ok(md)
}

fn names(f: &ResultFile) -> String {
    f.runs
        .iter()
        .map(|r| r.map.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}
