//! The flight journal: every finished flight is appended (and flushed) to `<out>.jsonl` as it ends, so a
//! killed run loses only the flights that were in the air; `--resume` continues from it.
//!
//! Format (JSON Lines): a header line `{"journal": "simrun-flights/1", "run": {...}}` naming the suite,
//! method and settings, then one line per flight `{"map": "...", "flight": {...}}` in the order flights
//! finished.

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use simrun_harness::FlightRecord;
use std::collections::{BTreeMap, HashMap};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

const TAG: &str = "simrun-flights/1";

/// Flights already flown, by map and index.
pub type Done = HashMap<String, BTreeMap<usize, FlightRecord>>;

pub struct Journal {
    pub path: PathBuf,
    file: Mutex<BufWriter<File>>,
}

impl Journal {
    /// Open the journal for a run described by `run` (suite, method, settings). Without `resume` an
    /// existing journal is an error (an interrupted run is in the way); with it, its flights are
    /// returned and new ones are appended after them.
    pub fn open(path: &Path, run: &Value, resume: bool) -> Result<(Journal, Done)> {
        let mut done = Done::new();
        let header = format!("{}\n", json!({ "journal": TAG, "run": run }));
        if path.exists() && resume && torn_header(path, &header)? {
            // Killed while writing the header: nothing was journalled yet; start it again.
            eprintln!(
                "simrun: {}: the journal holds only part of its header (the run was killed as it started); starting it again",
                path.display()
            );
        } else if path.exists() {
            if !resume {
                bail!(
                    "{} exists: an interrupted run's journal. Pass --resume to continue it, or delete it",
                    path.display()
                );
            }
            let keep = read(path, run, &mut done)?;
            // Drop a torn last line (the process was killed mid-write) before appending.
            let f = OpenOptions::new()
                .write(true)
                .open(path)
                .with_context(|| format!("cannot open {}", path.display()))?;
            f.set_len(keep)?;
            let mut f = OpenOptions::new().append(true).open(path)?;
            f.flush()?;
            return Ok((
                Journal {
                    path: path.to_owned(),
                    file: Mutex::new(BufWriter::new(f)),
                },
                done,
            ));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let mut f = BufWriter::new(
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
        );
        f.write_all(header.as_bytes())?;
        f.flush()?;
        Ok((
            Journal {
                path: path.to_owned(),
                file: Mutex::new(f),
            },
            done,
        ))
    }

    /// Append one finished flight and flush it to the operating system.
    pub fn append(&self, map: &str, flight: &FlightRecord) -> Result<()> {
        let mut f = self.file.lock().unwrap();
        writeln!(f, "{}", json!({ "map": map, "flight": flight }))?;
        f.flush()?;
        Ok(())
    }

    /// The run finished and its result file is written: the journal is no longer needed.
    pub fn remove(self) -> Result<()> {
        drop(self.file);
        std::fs::remove_file(&self.path)
            .with_context(|| format!("cannot remove {}", self.path.display()))
    }
}

/// Whether the file holds a beginning of `header` and nothing else (empty included): a journal whose
/// run was killed before its header was written out.
fn torn_header(path: &Path, header: &str) -> Result<bool> {
    let len = std::fs::metadata(path)
        .with_context(|| format!("cannot read {}", path.display()))?
        .len();
    if len >= header.len() as u64 {
        return Ok(false);
    }
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(header.as_bytes().starts_with(&bytes))
}

/// Read a journal into `done`; returns the byte length of its complete lines.
fn read(path: &Path, run: &Value, done: &mut Done) -> Result<u64> {
    let f = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut r = BufReader::new(f);
    // Lines are read as bytes: a line torn inside a multi-byte character is still recognised as
    // torn (and dropped), not refused as invalid UTF-8.
    let mut bytes = Vec::new();
    let mut offset = 0u64;
    let mut n = 0usize;
    loop {
        bytes.clear();
        let len = r
            .read_until(b'\n', &mut bytes)
            .with_context(|| format!("cannot read {}", path.display()))?;
        if len == 0 {
            break;
        }
        n += 1;
        if bytes.last() != Some(&b'\n') {
            // A torn final line: the flight it held is flown again.
            eprintln!(
                "simrun: {}: ignoring an incomplete last line (the run was killed while writing it)",
                path.display()
            );
            break;
        }
        let v: Value = serde_json::from_slice(&bytes).with_context(|| {
            format!(
                "{}: line {n} is not JSON: not a simrun journal, or damaged",
                path.display()
            )
        })?;
        if n == 1 {
            if v.get("journal").and_then(Value::as_str) != Some(TAG) {
                bail!(
                    "{}: not a simrun flight journal (no `{TAG}` header)",
                    path.display()
                );
            }
            if v.get("run") != Some(run) {
                bail!(
                    "{} belongs to a different run (suite, method or settings differ); delete it or choose another --out",
                    path.display()
                );
            }
        } else {
            let map = v
                .get("map")
                .and_then(Value::as_str)
                .with_context(|| format!("{}: line {n} has no map", path.display()))?
                .to_owned();
            let flight: FlightRecord = serde_json::from_value(v["flight"].clone())
                .with_context(|| format!("{}: line {n} is not a flight record", path.display()))?;
            done.entry(map).or_default().insert(flight.index, flight);
        }
        offset += len as u64;
    }
    if n == 0 {
        bail!("{}: empty journal; delete it", path.display());
    }
    Ok(offset)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_last_line_torn_inside_a_multibyte_character_is_dropped() {
        let dir = std::env::temp_dir().join(format!("simrun-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("torn.jsonl");
        let run = json!({"suite": "x", "world": "Zürich"});
        let header = format!("{}\n", json!({"journal": TAG, "run": run}));
        let mut bytes = header.clone().into_bytes();
        // A flight line about a world named with a non-ASCII letter, cut inside its two bytes.
        bytes.extend_from_slice("{\"map\":\"Z\u{fc}".as_bytes());
        bytes.pop();
        std::fs::write(&path, &bytes).unwrap();
        let mut done = Done::new();
        let keep = read(&path, &run, &mut done).unwrap();
        assert_eq!(keep, header.len() as u64);
        assert!(done.is_empty());
        // Opening it to resume truncates the torn line and appends after the header.
        let (j, done) = Journal::open(&path, &run, true).unwrap();
        assert!(done.is_empty());
        drop(j);
        assert_eq!(std::fs::read(&path).unwrap(), header.as_bytes());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
