//! Result files: read and checked ([`read_results`], [`check_result`]), written atomically
//! ([`write_result`]), and what identifies them ([`fingerprint_of`], [`file_identity`], the weights
//! digest). Every command, the gate, shards, sweeps and tables read and write results through here.
//!
//! It knows nothing of flying: it depends on no other module of this crate, so that the modules that
//! fly (run, shard, slurm, sweep) and those that report (tables) meet here without importing each other.

use anyhow::{Context, Result, bail};
use simrun_harness::{ResultFile, Suite};
use std::path::{Path, PathBuf};

/// The most shards a run may be split into (a result file's `shard.count` is checked against it).
pub const MAX_SHARDS: usize = 100_000;

/// A result file's counterpart of [`crate::run::Plan::identity`]: the suite, method, weights and settings it was
/// flown with, and the maps it holds.
pub fn file_identity(f: &ResultFile) -> serde_json::Value {
    serde_json::json!({
        "suite": f.suite,
        "method": f.method,
        "weights": f.weights,
        "settings": f.settings,
        "maps": f.runs.iter().map(|r| &r.map).collect::<Vec<_>>(),
    })
}

/// The output-path check every command shares: no output is one of the inputs (the same file however
/// its path is written), and no two outputs are the same file. Errors name both paths.
pub fn check_outputs_distinct(outputs: &[PathBuf], inputs: &[&Path]) -> Result<()> {
    let key = |p: &Path| {
        std::fs::canonicalize(p)
            .or_else(|_| std::path::absolute(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    for (i, o) in outputs.iter().enumerate() {
        for input in inputs {
            if key(o) == key(input) {
                bail!(
                    "output {} is the input {}: writing it would destroy the input; give another output path",
                    o.display(),
                    input.display()
                );
            }
        }
        if let Some(other) = outputs[..i].iter().find(|p| key(p) == key(o)) {
            bail!(
                "outputs {} and {} are the same file",
                other.display(),
                o.display()
            );
        }
    }
    Ok(())
}

/// Whether `path` names a directory by its spelling alone, whether or not one exists there: it ends
/// in a path separator or in `.` or `..`, or it has no file name at all (`/`). A file stem spelled so
/// would put its derived files (`d/` becomes `d.npy`) beside the directory, outside the path given.
pub fn names_a_directory(path: &Path) -> bool {
    let bytes = path.as_os_str().as_encoded_bytes();
    let sep = |b: u8| b == b'/' || (cfg!(windows) && b == b'\\');
    let last = bytes.rsplit(|&b| sep(b)).next().unwrap_or_default();
    bytes.last().is_some_and(|&b| sep(b))
        || last == b"."
        || last == b".."
        || path.file_name().is_none()
}

/// The check on an output path that commands derive file names from (a stem such as `estimate
/// --out DEPTH`, or a file with derived files beside it such as `table --markdown F`): not an
/// existing directory, and not spelled as one ([`names_a_directory`]). `flag` names the argument,
/// `what` what to give instead and `example` a file name for the example inside the directory. The
/// error names the path: nothing is written outside the path the user gave.
pub fn check_not_directory(path: &Path, flag: &str, what: &str, example: &str) -> Result<()> {
    let inside = path.join(example);
    if path.is_dir() {
        bail!(
            "{flag} {}: is a directory; give {what} inside it (e.g. {})",
            path.display(),
            inside.display()
        );
    }
    if names_a_directory(path) {
        let bytes = path.as_os_str().as_encoded_bytes();
        let why = if bytes.is_empty() {
            bail!("{flag} is empty; give {what}");
        } else if bytes.ends_with(b".") {
            "it ends in `.` or `..`"
        } else {
            "it ends in a slash"
        };
        bail!(
            "{flag} {}: names a directory ({why}); give {what} inside it (e.g. {})",
            path.display(),
            inside.display()
        );
    }
    Ok(())
}

/// What defines a suite's flights: the world, scenario and physics sources this binary was built from,
/// and the suite.
pub fn fingerprint_of(suite: &Suite) -> String {
    let text = serde_json::to_string(suite).unwrap_or_default();
    format!(
        "{}-{:016x}",
        crate::SIM_FINGERPRINT,
        simrun_hash::fnv1a64(text.as_bytes())
    )
}

/// The digest part of a `path#digest` weights label.
pub fn digest_of(label: &str) -> Option<&str> {
    label.rsplit_once('#').map(|(_, d)| d)
}

/// Write `value` as pretty JSON to `path` atomically (beside, then renamed).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    write_text(path, &serde_json::to_string_pretty(value)?)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    // Write beside and rename, so that a crash never leaves a truncated result file.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Write a result file atomically, only if it reads back as written: JSON has no NaN or infinity
/// (serde writes them as `null`), so a non-finite number would give a file that `compare`, `rerun` and
/// `table` refuse. The check is a parse of the text about to be written.
pub fn write_result(path: &Path, file: &ResultFile) -> Result<()> {
    let text = serde_json::to_string_pretty(file)?;
    match serde_json::from_str::<ResultFile>(&text) {
        Ok(b) if b == *file => {}
        Ok(_) => bail!(
            "refusing to write {}: the result would not read back as it is (a non-finite number?)",
            path.display()
        ),
        Err(e) => bail!(
            "refusing to write {}: the result would not read back ({e}; a non-finite number?)",
            path.display()
        ),
    }
    write_text(path, &text)
}

/// Read a result file, checked ([`check_result`]): every command and the Python package read
/// results through here, so a file that parses but cannot be what simrun wrote is refused once,
/// naming the file and the problem.
pub fn read_results(path: &Path) -> Result<ResultFile> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let f: ResultFile = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a simrun result file", path.display()))?;
    check_result(&f).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(f)
}

/// What a result file must hold to be one simrun wrote: `flights` and a shard's `count` within the
/// limits a run takes; each run a map of the suite, once; its flights' indices unique, below
/// `flights`, and of the file's shard when it is one (all `flights` of them when it is not: a map
/// is written only when every flight of it is done); no empty run but a shard's with no flights;
/// and the stored summary's counts those of the flights.
pub fn check_result(f: &ResultFile) -> Result<(), String> {
    let n = f.suite.flights;
    if !(1..=simrun_harness::suite::MAX_FLIGHTS).contains(&n) {
        return Err(format!(
            "suite.flights {n} is outside 1 to {}",
            simrun_harness::suite::MAX_FLIGHTS
        ));
    }
    if let Some(s) = &f.shard
        && !(1..=MAX_SHARDS).contains(&s.count)
    {
        return Err(format!(
            "shard.count {} is outside 1 to {}",
            s.count, MAX_SHARDS
        ));
    }
    if let Some(s) = &f.shard
        && s.index >= s.count
    {
        return Err(format!(
            "shard.index {} is not below shard.count {}",
            s.index, s.count
        ));
    }
    for (i, run) in f.runs.iter().enumerate() {
        let map = &run.map;
        if !f.suite.maps.contains(map) && !f.suite.maps.is_empty() {
            return Err(format!("a run of map {map}, which the suite does not fly"));
        }
        if f.runs[..i].iter().any(|r| r.map == *map) {
            return Err(format!("two runs of map {map}"));
        }
        let expected = match &f.shard {
            Some(s) => (0..n).filter(|k| k % s.count == s.index).count(),
            None => n,
        };
        // (A shard of more shards than flights holds none, and says so: that run is empty.)
        if run.flights.is_empty() && expected > 0 {
            return Err(format!("the run of map {map} has no flights"));
        }
        let mut seen = vec![false; n];
        for fl in &run.flights {
            let k = fl.index;
            if k >= n {
                return Err(format!(
                    "{map}: flight index {k} is not below the suite's {n} flights"
                ));
            }
            if std::mem::replace(&mut seen[k], true) {
                return Err(format!("{map}: flight {k} appears twice"));
            }
            if let Some(s) = &f.shard
                && k % s.count != s.index
            {
                return Err(format!(
                    "{map}: flight {k} is not of shard {}/{} (its flights are those with index % {} == {})",
                    s.index, s.count, s.count, s.index
                ));
            }
        }
        if run.flights.len() != expected {
            return Err(format!(
                "{map}: {} flights where the {} holds {expected}",
                run.flights.len(),
                if f.shard.is_some() {
                    "shard"
                } else {
                    "suite (a file not marked as a shard)"
                }
            ));
        }
        let s = simrun_harness::Summary::of(&run.flights);
        let stored = &run.summary;
        if (s.flights, s.collisions, s.reached, s.timeouts)
            != (
                stored.flights,
                stored.collisions,
                stored.reached,
                stored.timeouts,
            )
        {
            return Err(format!(
                "{map}: the stored summary ({} flights, {} collisions, {} reached, {} timeouts) is not that of its flights ({}, {}, {}, {})",
                stored.flights,
                stored.collisions,
                stored.reached,
                stored.timeouts,
                s.flights,
                s.collisions,
                s.reached,
                s.timeouts
            ));
        }
    }
    Ok(())
}
