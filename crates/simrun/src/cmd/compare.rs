//! `simrun compare A.json B.json`: the two result files paired flight by flight, McNemar's exact test
//! per map.

use anyhow::Result;
use simrun_experiment::results::read_results;
use std::path::Path;

pub fn compare_files(a: &Path, b: &Path) -> Result<()> {
    let (fa, fb) = (read_results(a)?, read_results(b)?);
    let table = simrun_harness::compare_table(&fa.runs, &fb.runs)
        .map_err(|e| anyhow::anyhow!("{} and {}: {e}", a.display(), b.display()))?;
    print!("{table}");
    Ok(())
}
