//! Shards: one run split into parts that are flown apart (on a cluster's nodes) and merged back into
//! the file the whole run would have written.
//!
//! Shard `K` of `N` flies the flights `i` with `i % N == K` of every map ([`crate::run::Plan::sharded`]).
//! Each flight is a pure function of (suite seed, map, index), so a shard's flights are the same
//! flights of the whole run. [`merge`] checks that the files are shards of one run and together hold
//! every flight once, then writes the whole run's file: identical to an unsharded run's apart from
//! `perf`, which is summed over the shards. It owns no scheduling; that is [`crate::slurm`]'s.

use simrun_harness::{FlightRecord, MapRun, Perf, ResultFile, Summary};
use std::path::PathBuf;

/// The most shards a run may be split into.
pub use crate::results::MAX_SHARDS;

/// `K/N` (shard K of N, K counted from 0).
pub fn parse_spec(spec: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard `{spec}`: expected K/N with 0 <= K < N, e.g. 0/4");
    let (k, n) = spec.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k >= n {
        return Err(bad());
    }
    if n > MAX_SHARDS {
        return Err(format!(
            "--shard `{spec}`: {n} shards exceeds the limit of {MAX_SHARDS}"
        ));
    }
    Ok((k, n))
}

/// Why shard files cannot be merged. Each lists every offending file or flight it found.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("no shard files given")]
    Empty,
    #[error("cannot read shard file: {0:#}")]
    Read(anyhow::Error),
    #[error("not shard files (written without --shard): {}", list(.0))]
    NotShards(Vec<PathBuf>),
    #[error(
        "shards of another simulator fingerprint than {first} ({}): {}; fly them again with one build",
        .first_fingerprint, list(.files)
    )]
    OtherFingerprint {
        first: String,
        first_fingerprint: String,
        files: Vec<PathBuf>,
    },
    #[error("shards of another run than {first}: {}", .files.iter().map(|(f, why)| format!("{} ({why})", f.display())).collect::<Vec<_>>().join(", "))]
    Foreign {
        first: String,
        files: Vec<(PathBuf, String)>,
    },
    #[error("shard {index} given more than once: {}", list(.files))]
    Duplicate { index: usize, files: Vec<PathBuf> },
    #[error("missing shards {} of {count} (flights {} of each map)", join(.missing), flights_hint(.missing, *.count, *.flights))]
    Missing {
        missing: Vec<usize>,
        count: usize,
        flights: usize,
    },
    #[error("incomplete shards (still running, or interrupted: finish them with --resume): {}", .files.iter().map(|(f, why)| format!("{} ({why})", f.display())).collect::<Vec<_>>().join(", "))]
    Incomplete { files: Vec<(PathBuf, String)> },
}

fn list(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|f| f.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn join(v: &[usize]) -> String {
    v.iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The first flight indices the missing shards would have held.
fn flights_hint(missing: &[usize], count: usize, flights: usize) -> String {
    let mut idx: Vec<usize> = (0..flights)
        .filter(|i| missing.contains(&(i % count)))
        .collect();
    let more = idx.len() > 8;
    idx.truncate(8);
    let mut s = join(&idx);
    if more {
        s.push_str(", ...");
    }
    if s.is_empty() {
        s.push_str("none");
    }
    s
}

/// Read shard files and [`merge_files`] them.
pub fn merge(paths: &[PathBuf]) -> Result<ResultFile, MergeError> {
    let files = paths
        .iter()
        .map(|p| Ok((p.clone(), crate::results::read_results(p)?)))
        .collect::<anyhow::Result<Vec<_>>>()
        .map_err(MergeError::Read)?;
    merge_files(files)
}

/// What a set of shard files lacks before [`merge`] can join them (`simrun merge --missing`): one
/// line per file that is not written yet (with what its journal holds), unreadable, not a shard's,
/// of another shard count or incomplete, and one per shard index none of the files holds. Empty:
/// nothing is missing (the files may still be of different runs; [`merge`] checks that).
pub fn gaps(paths: &[PathBuf]) -> Vec<String> {
    let mut lines = Vec::new();
    let mut count: Option<usize> = None;
    let mut per_map = 0;
    let mut seen = std::collections::BTreeSet::new();
    for p in paths {
        let journal = p.with_extension("jsonl");
        let held = crate::journal::held(&journal);
        let holds = |h: &crate::journal::Held| {
            format!(
                "its journal {} holds {} flights (--resume continues it)",
                journal.display(),
                h.flights
            )
        };
        let mut note_shard = |index: usize, n: usize, lines: &mut Vec<String>| {
            match count {
                None => count = Some(n),
                Some(c) if c != n => lines.push(format!(
                    "{}: shard {index} of {n}, but the files before it are of {c} shards",
                    p.display()
                )),
                _ => {}
            }
            seen.insert(index);
        };
        if !p.exists() {
            let line = match &held {
                Some(h) => {
                    if let Some((k, n)) = h.shard {
                        note_shard(k, n, &mut lines);
                        per_map = per_map.max(h.per_map.unwrap_or(0));
                    }
                    let which = h
                        .shard
                        .map_or(String::new(), |(k, n)| format!(" (shard {k} of {n})"));
                    format!("{}{which}: not written yet; {}", p.display(), holds(h))
                }
                None => format!(
                    "{}: not written yet, and no journal beside it: the shard has not started",
                    p.display()
                ),
            };
            lines.push(line);
            continue;
        }
        match crate::results::read_results(p) {
            Err(e) => lines.push(format!("{}: {e:#}", p.display())),
            Ok(f) => match &f.shard {
                None => lines.push(format!(
                    "{}: not a shard file (written without --shard)",
                    p.display()
                )),
                Some(s) => {
                    note_shard(s.index, s.count, &mut lines);
                    per_map = per_map.max(f.suite.flights);
                    if let Some(why) = incomplete(&f) {
                        let more = held
                            .as_ref()
                            .map_or(String::new(), |h| format!("; {}", holds(h)));
                        lines.push(format!(
                            "{} (shard {} of {}): {why}{more}",
                            p.display(),
                            s.index,
                            s.count
                        ));
                    }
                }
            },
        }
    }
    if let Some(n) = count {
        for k in (0..n).filter(|k| !seen.contains(k)) {
            lines.push(format!(
                "shard {k} of {n}: in none of the files given (its flights: {} of each map)",
                flights_hint(&[k], n, per_map)
            ));
        }
    }
    lines
}

/// Why `f` is not complete, or `None` when it holds every flight of its shard on every map.
pub fn incomplete(f: &ResultFile) -> Option<String> {
    let s = f.shard.as_ref()?;
    let want = s.flights(f.suite.flights);
    for (i, map) in s.maps.iter().enumerate() {
        let Some(run) = f.runs.get(i).filter(|r| &r.map == map) else {
            return Some(format!("no run of map {map} yet"));
        };
        if run.flights.len() != want.len()
            || run.flights.iter().zip(&want).any(|(r, &w)| r.index != w)
        {
            return Some(format!(
                "map {map} holds {} of its {} flights",
                run.flights.len(),
                want.len()
            ));
        }
    }
    if f.runs.len() != s.maps.len() {
        return Some(format!("{} runs for {} maps", f.runs.len(), s.maps.len()));
    }
    None
}

/// What makes `b` a shard of another run than `a`, if anything (the fingerprint is checked apart).
fn differs(a: &ResultFile, b: &ResultFile) -> Option<String> {
    let (sa, sb) = (a.shard.as_ref()?, b.shard.as_ref()?);
    let field = if a.suite != b.suite {
        "suite"
    } else if a.method != b.method {
        "method"
    } else if a.weights != b.weights {
        "weights"
    } else if a.settings != b.settings {
        "settings"
    } else if a.fingerprint != b.fingerprint {
        "fingerprint"
    } else if sa.count != sb.count {
        return Some(format!("{} shards, not {}", sb.count, sa.count));
    } else if sa.maps != sb.maps {
        "maps"
    } else if a.git_revision != b.git_revision || a.simrun_version != b.simrun_version {
        return Some(format!(
            "flown by revision {}, not {}",
            b.git_revision, a.git_revision
        ));
    } else {
        let worlds = a
            .runs
            .iter()
            .zip(&b.runs)
            .find(|(x, y)| x.world_file != y.world_file || x.method != y.method);
        return worlds.map(|(x, _)| format!("world file or method of map {}", x.map));
    };
    Some(format!("its {field} differs"))
}

/// Merge the files of every shard of one run into the whole run's file. The order of `files` does
/// not matter, and merging the same shards again gives the same result.
pub fn merge_files(mut files: Vec<(PathBuf, ResultFile)>) -> Result<ResultFile, MergeError> {
    if files.is_empty() {
        return Err(MergeError::Empty);
    }
    let not: Vec<PathBuf> = files
        .iter()
        .filter(|(_, f)| f.shard.is_none())
        .map(|(p, _)| p.clone())
        .collect();
    if !not.is_empty() {
        return Err(MergeError::NotShards(not));
    }
    let key = |f: &ResultFile| f.shard.as_ref().map_or(0, |s| s.index);
    files.sort_by(|(pa, a), (pb, b)| key(a).cmp(&key(b)).then(pa.cmp(pb)));
    let (first_path, first) = &files[0];
    let first_name = first_path.display().to_string();
    // A fingerprint is `<simulator>-<suite>`: the simulator's part says which build flew the shard
    // (a differing suite is a foreign run, reported below).
    let sim = |f: &ResultFile| f.fingerprint.split('-').next().unwrap_or("").to_string();
    let other_fp: Vec<PathBuf> = files
        .iter()
        .filter(|(_, f)| sim(f) != sim(first))
        .map(|(p, _)| p.clone())
        .collect();
    if !other_fp.is_empty() {
        return Err(MergeError::OtherFingerprint {
            first: first_name,
            first_fingerprint: sim(first),
            files: other_fp,
        });
    }
    let foreign: Vec<(PathBuf, String)> = files
        .iter()
        .filter_map(|(p, f)| differs(first, f).map(|why| (p.clone(), why)))
        .collect();
    if !foreign.is_empty() {
        return Err(MergeError::Foreign {
            first: first_name,
            files: foreign,
        });
    }
    let count = first.shard.as_ref().map_or(1, |s| s.count);
    let out_of_range: Vec<(PathBuf, String)> = files
        .iter()
        .filter(|(_, f)| key(f) >= count)
        .map(|(p, f)| {
            (
                p.clone(),
                format!("shard index {} of {count} shards", key(f)),
            )
        })
        .collect();
    if !out_of_range.is_empty() {
        return Err(MergeError::Foreign {
            first: first_name,
            files: out_of_range,
        });
    }
    let mut by_index: Vec<Vec<PathBuf>> = vec![vec![]; count];
    for (p, f) in &files {
        by_index[key(f)].push(p.clone());
    }
    if let Some((index, dup)) = by_index.iter().enumerate().find(|(_, v)| v.len() > 1) {
        return Err(MergeError::Duplicate {
            index,
            files: dup.clone(),
        });
    }
    let missing: Vec<usize> = (0..count).filter(|&i| by_index[i].is_empty()).collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing {
            missing,
            count,
            flights: first.suite.flights,
        });
    }
    let unfinished: Vec<(PathBuf, String)> = files
        .iter()
        .filter_map(|(p, f)| incomplete(f).map(|why| (p.clone(), why)))
        .collect();
    if !unfinished.is_empty() {
        return Err(MergeError::Incomplete { files: unfinished });
    }
    let maps = first.shard.as_ref().map_or(vec![], |s| s.maps.clone());
    let mut runs = Vec::with_capacity(maps.len());
    for (m, map) in maps.iter().enumerate() {
        let parts: Vec<&MapRun> = files.iter().map(|(_, f)| &f.runs[m]).collect();
        let mut flights: Vec<FlightRecord> = parts
            .iter()
            .flat_map(|r| r.flights.iter().cloned())
            .collect();
        flights.sort_by_key(|f| f.index);
        let summary = Summary::of(&flights);
        let perfs: Vec<(&Perf, usize)> = parts.iter().map(|r| (&r.perf, r.flights.len())).collect();
        runs.push(MapRun {
            map: map.clone(),
            method: parts[0].method.clone(),
            world_file: parts[0].world_file.clone(),
            perf: Perf::sum(&perfs, summary.simulated_time),
            flights,
            summary,
        });
    }
    Ok(ResultFile {
        shard: None,
        runs,
        ..first.clone()
    })
}
