//! The flight journal: every finished flight is appended (and flushed) to `<out>.jsonl` as it ends, so a
//! killed run loses only the flights that were in the air; `--resume` continues from it.
//!
//! Format (JSON Lines): a header line `{"journal": "simrun-flights/1", "run": {...}}` naming the suite,
//! method and settings, then one line per flight `{"map": "...", "flight": {...}}` in the order flights
//! finished.
//!
//! One writer per run: [`RunLock`] holds an advisory lock (`flock`) on `<out>.jsonl.lock` for the
//! whole run, so that a second process on the same run (a second terminal, a Slurm requeue of a node
//! presumed dead) is refused before it flies, instead of appending to the same journal at once.

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use simrun_harness::FlightRecord;
use std::collections::{BTreeMap, HashMap};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

const TAG: &str = "simrun-flights/1";

/// Flights already flown, by map and index.
pub type Done = HashMap<String, BTreeMap<usize, FlightRecord>>;

pub struct Journal {
    pub path: PathBuf,
    file: Mutex<BufWriter<File>>,
    /// Flights it holds: those read back when it was opened and those appended since.
    flights: AtomicUsize,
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
            let flights = done.values().map(BTreeMap::len).sum();
            return Ok((
                Journal {
                    path: path.to_owned(),
                    file: Mutex::new(BufWriter::new(f)),
                    flights: AtomicUsize::new(flights),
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
                flights: AtomicUsize::new(0),
            },
            done,
        ))
    }

    /// Append one finished flight and flush it to the operating system.
    pub fn append(&self, map: &str, flight: &FlightRecord) -> Result<()> {
        let mut f = self.file.lock().unwrap();
        writeln!(f, "{}", json!({ "map": map, "flight": flight }))?;
        f.flush()?;
        self.flights.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// The flights it holds now: those it was opened with and those appended since.
    pub fn flights(&self) -> usize {
        self.flights.load(Ordering::Relaxed)
    }

    /// The run finished and its result file is written: the journal is no longer needed.
    pub fn remove(self) -> Result<()> {
        drop(self.file);
        std::fs::remove_file(&self.path)
            .with_context(|| format!("cannot remove {}", self.path.display()))
    }
}

/// The lock of one run's journal, held from before the journal is opened until the run ends: an
/// exclusive `flock` on `<journal>.lock` (`c.jsonl.lock` for `--out c.json`), which holds the
/// holder's `pid@host` for the message a second process prints. The kernel releases it when the
/// holder dies, however it dies (`kill -9` included), so a lock file left behind is no obstacle; a
/// finished or failed run removes it. On Linux, `flock` on NFS is a lock over the network (since
/// 2.6.12), so shard tasks on other nodes see it too.
pub struct RunLock {
    path: PathBuf,
    /// `None`: the file system cannot lock files, and the run goes on unguarded.
    file: Option<File>,
    /// Why the run is unguarded, for the caller to show.
    pub unguarded: Option<String>,
}

impl RunLock {
    /// The lock file of the journal at `journal`.
    pub fn path_of(journal: &Path) -> PathBuf {
        let mut p = journal.as_os_str().to_owned();
        p.push(".lock");
        PathBuf::from(p)
    }

    /// Take the lock of the run journalled at `journal`, or refuse at once: the error names the
    /// journal and the holder's `pid@host` where the lock file says it. Where the file system cannot
    /// lock files the lock is taken unguarded, with [`RunLock::unguarded`] saying so.
    pub fn take(journal: &Path) -> Result<RunLock> {
        let path = RunLock::path_of(journal);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        // A holder that finishes removes the file and then lets go of it: a lock taken on a file
        // that is no longer the one at `path` is let go and taken again on the new file.
        for _ in 0..100 {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .with_context(|| format!("cannot open the run's lock file {}", path.display()))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    let holder = holder.trim();
                    let by = if holder.is_empty() {
                        "another process".to_string()
                    } else {
                        format!("another process ({holder})")
                    };
                    bail!(
                        "{} is being written by {by}, which holds the run's lock {}: a run has one writer at a time; wait for it to finish, or stop it and then --resume",
                        journal.display(),
                        path.display()
                    );
                }
                Err(std::fs::TryLockError::Error(e)) => {
                    drop(file);
                    let _ = std::fs::remove_file(&path);
                    return Ok(RunLock {
                        path,
                        file: None,
                        unguarded: Some(format!(
                            "cannot lock {} ({e}): a second process on this run would not be refused",
                            journal.display()
                        )),
                    });
                }
            }
            if !same_file(&file, &path) {
                continue;
            }
            let me = format!("pid {}@{}\n", std::process::id(), host());
            file.set_len(0)
                .and_then(|()| file.write_all(me.as_bytes()))
                .and_then(|()| file.flush())
                .with_context(|| format!("cannot write {}", path.display()))?;
            return Ok(RunLock {
                path,
                file: Some(file),
                unguarded: None,
            });
        }
        bail!(
            "cannot lock {}: it was removed and made again each time it was locked",
            path.display()
        )
    }
}

impl Drop for RunLock {
    /// Remove the lock file, then let go of the lock (in that order: a process that opened the old
    /// file and locks it after finds it gone, and locks a new one).
    fn drop(&mut self) {
        if let Some(f) = self.file.take() {
            let _ = std::fs::remove_file(&self.path);
            let _ = f.unlock();
        }
    }
}

/// Whether `file` is the file now at `path`.
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

/// This machine's name, for the lock's `pid@host` (`?` where it cannot be read).
fn host() -> String {
    ["/proc/sys/kernel/hostname", "/etc/hostname"]
        .iter()
        .find_map(|p| {
            std::fs::read_to_string(p)
                .ok()
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
        })
        .or_else(|| std::env::var("HOSTNAME").ok().filter(|s| !s.is_empty()))
        .unwrap_or_else(|| "?".into())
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

/// What a journal holds, read without checking it against a run (`simrun merge --missing`).
#[derive(Clone, Debug, PartialEq)]
pub struct Held {
    /// The run's shard `(index, count)`, when it is a shard's journal.
    pub shard: Option<(usize, usize)>,
    /// The suite's flights per map.
    pub per_map: Option<usize>,
    /// Whole flight lines after the header (a torn last line is not counted).
    pub flights: usize,
}

/// What the journal at `path` holds; `None` when there is none or it is not a simrun journal.
pub fn held(path: &Path) -> Option<Held> {
    let text = std::fs::read(path).ok()?;
    let mut lines = text.split_inclusive(|&b| b == b'\n');
    let header: Value = serde_json::from_slice(lines.next()?).ok()?;
    if header.get("journal").and_then(Value::as_str) != Some(TAG) {
        return None;
    }
    let run = &header["run"];
    let shard = run["shard"]
        .as_array()
        .and_then(|v| Some((v.first()?.as_u64()? as usize, v.get(1)?.as_u64()? as usize)));
    let per_map = run["suite"]["flights"].as_u64().map(|n| n as usize);
    let flights = lines
        .filter(|l| l.ends_with(b"\n") && serde_json::from_slice::<Value>(l).is_ok())
        .count();
    Some(Held {
        shard,
        per_map,
        flights,
    })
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

    #[test]
    fn a_run_lock_has_one_holder_and_is_removed_when_let_go() {
        let dir = std::env::temp_dir().join(format!("simrun-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let journal = dir.join("sub/run.jsonl");
        let lock = RunLock::take(&journal).unwrap();
        assert!(lock.unguarded.is_none());
        let file = dir.join("sub/run.jsonl.lock");
        let me = format!("pid {}@", std::process::id());
        assert!(std::fs::read_to_string(&file).unwrap().starts_with(&me));
        // A second holder, even in the same process (another open file), is refused by name.
        let e = format!("{:#}", RunLock::take(&journal).err().unwrap());
        assert!(
            e.contains("run.jsonl is being written by another process (pid ") && e.contains(&me),
            "{e}"
        );
        drop(lock);
        assert!(!file.exists());
        // A lock file left behind (its holder killed) is taken over.
        std::fs::write(&file, "pid 1@elsewhere\n").unwrap();
        let again = RunLock::take(&journal).unwrap();
        assert!(std::fs::read_to_string(&file).unwrap().starts_with(&me));
        drop(again);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
