//! Giving a result file a new fingerprint once its flights are shown to be the same.
//!
//! A result file's fingerprint names the code that defines its flights: the world generator, the
//! physics and the suites (see [`crate::SIM_FINGERPRINT`]). Any edit there, even one that only adds a
//! check, changes the fingerprint and marks every committed result stale. Two ways show that the
//! flights did not change, and only then is the file stamped with this binary's fingerprint:
//!
//! - flying every flight again and finding each identical (`simrun rerun --restamp`; see
//!   [`crate::run::rerun`]);
//! - comparing [`definition`]s: a digest, computed by a binary's own code, of everything the
//!   fingerprint stands for, for the file's flights. That is each flight's world (its content
//!   digest), its route, the physics sources and the suite. An older binary, whose fingerprint the
//!   file carries, writes the digests (`simrun restamp --print`); this binary computes them again, and
//!   [`restamp`] accepts a file only when the two agree. Generating worlds and routes takes seconds
//!   where flying takes hours.
//!
//! It must not fly anything, and it never changes a file's flights: only its `fingerprint` field.

use crate::results::{fingerprint_of, read_results, write_result};
use anyhow::{Context, Result, bail};
use simrun_harness::ResultFile;
use simrun_harness::suite::{route, world_seed};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A result file's definition as one binary computes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Definition {
    pub path: PathBuf,
    /// The fingerprint the file carries.
    pub recorded: String,
    /// The fingerprint the computing binary gives the file's suite.
    pub binary: String,
    /// FNV-1a over the physics sources, the suite and every flight's world digest and route.
    pub digest: String,
    pub flights: usize,
}

impl Definition {
    /// One tab-separated line: digest, binary's fingerprint, recorded fingerprint, flights, path.
    pub fn line(&self) -> String {
        format!(
            "{}\t{}\t{}\t{}\t{}",
            self.digest,
            self.binary,
            self.recorded,
            self.flights,
            self.path.display()
        )
    }

    /// Read the lines [`Definition::line`] writes (`source` names the file in errors).
    pub fn parse_lines(text: &str, source: &Path) -> Result<Vec<Definition>> {
        let mut out = vec![];
        for (n, l) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let f: Vec<&str> = l.splitn(5, '\t').collect();
            let [digest, binary, recorded, flights, path] = f[..] else {
                bail!(
                    "{} line {}: expected 5 tab-separated fields (digest, fingerprint, recorded fingerprint, flights, path), found {}",
                    source.display(),
                    n + 1,
                    f.len()
                );
            };
            out.push(Definition {
                path: PathBuf::from(path),
                recorded: recorded.into(),
                binary: binary.into(),
                digest: digest.into(),
                flights: flights.parse().with_context(|| {
                    format!(
                        "{} line {}: flights `{flights}` is not a number",
                        source.display(),
                        n + 1
                    )
                })?,
            });
        }
        Ok(out)
    }
}

/// Worlds and routes already generated, shared by the files of one call (the files of Table 6 fly the
/// same flights).
#[derive(Default)]
pub struct Cache(HashMap<(String, String, usize), String>);

/// The definition of `path`'s flights as this binary's code computes it. `worlds_dir` is the folder
/// of world files the run was flown with (`None`: the embedded ones).
pub fn definition(path: &Path, worlds_dir: Option<&Path>, cache: &mut Cache) -> Result<Definition> {
    let file = read_results(path)?;
    let suite_text = serde_json::to_string(&file.suite)?;
    let mut h = Fnv::new();
    h.eat(crate::PHYSICS_FINGERPRINT.as_bytes());
    h.eat(suite_text.as_bytes());
    let mut flights = 0;
    for run in &file.runs {
        let cfg = simrun_maps::load(&run.map, worlds_dir)
            .with_context(|| format!("{}: map `{}`", path.display(), run.map))?;
        h.eat(run.map.as_bytes());
        for f in &run.flights {
            let key = (suite_text.clone(), run.map.clone(), f.index);
            let one = match cache.0.get(&key) {
                Some(s) => s.clone(),
                None => {
                    let ws = world_seed(&file.suite, &run.map, f.index);
                    let world = simrun_world::generate(&cfg, ws);
                    let r = route(&file.suite, &run.map, f.index, &world).with_context(|| {
                        format!("{}: flight {} of {}", path.display(), f.index, run.map)
                    })?;
                    let s = format!("{} {ws} {:016x} {r:?}", f.index, world.digest());
                    cache.0.insert(key, s.clone());
                    s
                }
            };
            h.eat(one.as_bytes());
            flights += 1;
        }
    }
    Ok(Definition {
        path: path.to_path_buf(),
        recorded: file.fingerprint.clone(),
        binary: fingerprint_of(&file.suite),
        digest: format!("{:016x}", h.0.finish()),
        flights,
    })
}

/// What [`restamp`] did to a file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Restamped {
    /// The file already carries this binary's fingerprint.
    AlreadyCurrent,
    /// The fingerprint was `from` and is now this binary's.
    Changed { from: String, to: String },
}

/// [`restamp`] each of `results` with its line of the definitions file `proof` (as `--print`
/// wrote it with the older binary); `changed` hears each file restamped. Returns how many were
/// restamped and how many already carried this binary's fingerprint. A file without a line is an
/// error.
pub fn restamp_files(
    results: &[PathBuf],
    proof: &Path,
    worlds_dir: Option<&Path>,
    changed: &mut dyn FnMut(&Path, &str, &str),
) -> Result<(usize, usize)> {
    let text = std::fs::read_to_string(proof)
        .with_context(|| format!("cannot read {}", proof.display()))?;
    let proofs = Definition::parse_lines(&text, proof)?;
    let mut cache = Cache::default();
    let (mut restamped, mut current) = (0, 0);
    for p in results {
        let Some(d) = proofs.iter().find(|d| d.path == *p) else {
            bail!("{}: {} has no line for it", p.display(), proof.display());
        };
        match restamp(p, d, worlds_dir, &mut cache)? {
            Restamped::AlreadyCurrent => current += 1,
            Restamped::Changed { from, to } => {
                restamped += 1;
                changed(p, &from, &to);
            }
        }
    }
    Ok((restamped, current))
}

/// Give `path` this binary's fingerprint if `proof` (its definition as an older binary computed it)
/// shows its flights unchanged: the older binary's fingerprint is the one the file carries, and this
/// binary computes the same digest. Otherwise an error says which check failed and the file is left
/// as it is.
pub fn restamp(
    path: &Path,
    proof: &Definition,
    worlds_dir: Option<&Path>,
    cache: &mut Cache,
) -> Result<Restamped> {
    let now = definition(path, worlds_dir, cache)?;
    if now.recorded == now.binary {
        return Ok(Restamped::AlreadyCurrent);
    }
    if proof.binary != now.recorded {
        bail!(
            "{}: the proof was computed by a binary with fingerprint {}, but the file was flown with {}; compute it with a binary whose fingerprint the file carries",
            path.display(),
            proof.binary,
            now.recorded
        );
    }
    if proof.digest != now.digest || proof.flights != now.flights {
        bail!(
            "{}: its flights are defined differently now (digest {} over {} flights, was {} over {}): fly it again instead",
            path.display(),
            now.digest,
            now.flights,
            proof.digest,
            proof.flights
        );
    }
    let mut file: ResultFile = read_results(path)?;
    let from = std::mem::replace(&mut file.fingerprint, now.binary.clone());
    write_result(path, &file)?;
    Ok(Restamped::Changed {
        from,
        to: now.binary,
    })
}

/// Give `path` this binary's fingerprint after `rerun` flew every one of its flights again and found
/// each identical (see [`crate::run::rerun`]).
pub fn after_rerun(path: &Path, rerun: &crate::run::Rerun) -> Result<Restamped> {
    let mut file: ResultFile = read_results(path)?;
    let total: usize = file.runs.iter().map(|r| r.flights.len()).sum();
    if !rerun.differences.is_empty() || rerun.flights != total {
        bail!(
            "{}: not restamped: {} of its {total} flights were flown again and {} differ",
            path.display(),
            rerun.flights,
            rerun.differences.len()
        );
    }
    if file.fingerprint == rerun.new.fingerprint {
        return Ok(Restamped::AlreadyCurrent);
    }
    let from = std::mem::replace(&mut file.fingerprint, rerun.new.fingerprint.clone());
    write_result(path, &file)?;
    Ok(Restamped::Changed {
        from,
        to: rerun.new.fingerprint.clone(),
    })
}

/// FNV-1a with a separator after each piece, so that pieces cannot run into each other.
struct Fnv(simrun_hash::Fnv1a);

impl Fnv {
    fn new() -> Self {
        Fnv(simrun_hash::Fnv1a::new())
    }
    fn eat(&mut self, bytes: &[u8]) {
        self.0.write(bytes);
        self.0.write(&[0]);
    }
}
