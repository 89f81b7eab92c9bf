//! `simrun compare A.json B.json`: the two result files paired flight by flight, McNemar's exact test
//! per map.

use anyhow::{Result, bail};
use simrun_experiment::run::read_results;
use simrun_harness::compare;
use std::path::Path;

pub fn compare_files(a: &Path, b: &Path) -> Result<()> {
    let (fa, fb) = (read_results(a)?, read_results(b)?);
    println!(
        "{:<13} {:<17} {:<17} {:>7} {:>8} {:>8} {:>6} {:>6} {:>12} {:>12}",
        "map",
        "a",
        "b",
        "flights",
        "a rate%",
        "b rate%",
        "only a",
        "only b",
        "McNemar p",
        "p(b worse)"
    );
    let mut paired = 0;
    for ra in &fa.runs {
        let Some(rb) = fb.runs.iter().find(|r| r.map == ra.map) else {
            continue;
        };
        let p = compare(ra, rb).map_err(anyhow::Error::msg)?;
        paired += 1;
        println!(
            "{:<13} {:<17} {:<17} {:>7} {:>8.2} {:>8.2} {:>6} {:>6} {:>12.3e} {:>12.3e}",
            p.map,
            p.a,
            p.b,
            p.flights,
            100.0 * ra.summary.collision_rate,
            100.0 * rb.summary.collision_rate,
            p.only_a,
            p.only_b,
            p.p_two_sided,
            p.p_b_worse
        );
    }
    if paired == 0 {
        bail!("{} and {} share no map", a.display(), b.display());
    }
    Ok(())
}
