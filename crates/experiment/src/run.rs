//! Runs: a [`Plan`] (suite, settings, method, maps) flown with [`Plan::execute`] into a
//! [`ResultFile`], journalled flight by flight so that an interrupted run resumes (a run stopped on
//! request, [`Plan::execute_until`], ends at a point it resumes from); [`rerun`] flies a
//! result file again and reports every flight that differs. Result files themselves (reading,
//! checking, writing) are [`crate::results`]'.

use crate::results::{file_identity, fingerprint_of, read_results, write_result};
use anyhow::{Context, Result, bail};
use simrun_camera::{CpuRenderer, Renderer};
use simrun_harness::{FlightRecord, Hooks, ResultFile, Runner, Settings, Stop, Stopped, Suite};
use std::path::{Path, PathBuf};

/// The most flights per map a run may have (each flight's record is kept in memory until its map is
/// done).
pub use simrun_harness::suite::MAX_FLIGHTS;

/// The highest physics rate a run may use (20 kHz: 100x the default, still minutes per flight).
pub const MAX_PHYSICS_HZ: f32 = 20_000.0;

/// How a run shows its progress (the command line draws a bar; a library caller may ignore it).
pub trait Progress: Sync {
    /// A map's flights start (`label`: "map / method").
    fn start(&self, _label: &str) {}
    /// `done` of `total` flights of the current map have finished.
    fn update(&self, _done: usize, _total: usize) {}
    /// The current map is done.
    fn finish(&self) {}
    /// Something the user should read (resuming, a journal that cannot be written, a warning).
    fn note(&self, _message: &str) {}
}

/// Shows nothing.
pub struct Silent;

impl Progress for Silent {}

/// The most worker threads a run takes.
pub const MAX_THREADS: usize = 1024;

/// What to fly: everything a result file records about how it was produced.
pub struct Plan {
    pub suite: Suite,
    pub settings: Settings,
    pub method: String,
    /// Makes the method of each flight (a learned method's weights are loaded once, here).
    pub factory: simrun_methods::Factory,
    /// `path#digest` of a learned method's weights file.
    pub weights: Option<String>,
    pub maps: Vec<(String, simrun_world::WorldConfig)>,
    pub threads: usize,
    /// Fly only one shard of the run (see [`Plan::sharded`]).
    pub shard: Option<simrun_harness::ShardInfo>,
    /// An ONNX model's median inference time, measured when it loaded (ms): the latency a caller
    /// uses unless told one (`settings.latency`, stamped into the result file).
    pub measured_latency_ms: Option<f32>,
    /// A batched run's lockstep ([`Plan::batched`]); `None`: unbatched.
    pub batch: Option<std::sync::Arc<dyn simrun_methods::batch::Slots>>,
    /// The batch the method asks for unless told otherwise (an ONNX sidecar's `batch`).
    pub default_batch: Option<usize>,
    /// Something the user should read before the flights (a model that cannot batch).
    pub note: Option<String>,
}

impl Plan {
    /// `(method, weights)`: the method's name and, for a learned one, its weights file (`None`: the
    /// default, `results/models/<method>.bin`).
    pub fn new(
        suite: Suite,
        settings: Settings,
        (method, weights): (&str, Option<&Path>),
        maps: &[String],
        worlds_dir: Option<&Path>,
        threads: Option<usize>,
    ) -> Result<Plan> {
        // Limits that keep a run inside memory and time, checked before any work.
        if suite.flights == 0 {
            bail!("flights must be at least 1 (a run of no flights would write an empty result)");
        }
        if suite.flights > MAX_FLIGHTS {
            bail!(
                "flights {} exceeds the limit of {MAX_FLIGHTS} per map (split a larger run by seed)",
                suite.flights
            );
        }
        if !(settings.physics_hz.is_finite() && settings.physics_hz <= MAX_PHYSICS_HZ) {
            bail!(
                "physics rate {} Hz exceeds the limit of {MAX_PHYSICS_HZ} Hz",
                settings.physics_hz
            );
        }
        // Values the suite parser lets through but a result file cannot hold (JSON has no NaN or
        // infinity, so such a file could not be read back).
        if !suite.start_clearance.is_finite() || suite.start_clearance < 0.0 {
            bail!(
                "suite `{}`: start_clearance must be a finite number >= 0, got {}",
                suite.name,
                suite.start_clearance
            );
        }
        for (i, r) in suite.routes.iter().enumerate() {
            if r.start.iter().chain(&r.goal).any(|v| !v.is_finite()) {
                bail!(
                    "suite `{}`: route {i} has a non-finite coordinate (start {:?}, goal {:?})",
                    suite.name,
                    r.start,
                    r.goal
                );
            }
        }
        if weights.is_some() && !simrun_methods::is_learned(method) {
            bail!("--weights applies to learned methods only, and `{method}` is not one");
        }
        // Fail on an unknown method or map, or on missing or corrupt weights, before any work.
        let (factory, model) = simrun_methods::factory_in(method, weights, settings.depth_units)?;
        // The method's own name: a ladder spec in its canonical form.
        let method = factory()?.name().to_string();
        let method = method.as_str();
        let measured_latency_ms = model.as_ref().and_then(|m| m.measured_latency_ms);
        let default_batch = model.as_ref().and_then(|m| m.batch);
        let weights = model.map(|m| format!("{}#{:016x}", m.path.display(), m.digest));
        let maps = maps
            .iter()
            .map(|m| Ok((m.clone(), simrun_maps::load(m, worlds_dir)?)))
            .collect::<Result<Vec<_>>>()?;
        for (map, cfg) in &maps {
            check_geometry(&suite, map, cfg)?;
        }
        let threads =
            threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        if !(1..=MAX_THREADS).contains(&threads) {
            bail!("threads {threads}: give 1 to {MAX_THREADS} worker threads");
        }
        Ok(Plan {
            suite,
            settings,
            method: method.into(),
            factory,
            weights,
            maps,
            threads,
            shard: None,
            measured_latency_ms,
            batch: None,
            default_batch,
            note: None,
        })
    }

    /// This plan batched at `asked` (`--batch`; `None`: the method's default, if it has one): up to
    /// that many flights fly in lockstep, their frames estimated in one batch a tick, with the same
    /// flights and outcomes as unbatched. A method that cannot run batched is an error; an ONNX
    /// model whose input has a batch of 1 runs unbatched, with a note saying so.
    pub fn batched(mut self, asked: Option<usize>, weights: Option<&Path>) -> Result<Plan> {
        let asked = asked.or(self.default_batch);
        if asked.is_none() {
            return Ok(self);
        }
        let b = simrun_methods::batched_in(
            &self.method,
            weights,
            self.settings.depth_units,
            asked,
            self.threads,
        )?;
        self.note = b.note;
        if let Some(batched) = b.batched {
            self.factory = batched.factory;
            self.batch = Some(batched.slots);
        }
        Ok(self)
    }

    /// This plan with another method: an estimator built outside simrun (a Python callable; see
    /// [`simrun_methods::external`]), named `name` in the result file and the journal. The latency
    /// stays the plan's settings'.
    pub fn with_method(mut self, name: &str, factory: simrun_methods::Factory) -> Plan {
        self.method = name.into();
        self.factory = factory;
        self.weights = None;
        self.measured_latency_ms = None;
        self.batch = None;
        self.default_batch = None;
        self.note = None;
        self
    }

    /// [`Plan::with_method`] for a batched estimator (a Python callable of
    /// `simrun.evaluate(f, batch=B)`): its per-flight methods and their lockstep.
    pub fn with_batched(self, name: &str, batched: simrun_methods::batch::Batched) -> Plan {
        let mut plan = self.with_method(name, batched.factory);
        plan.batch = Some(batched.slots);
        plan
    }

    /// The plan of shard `index` of `count`: flights `i` with `i % count == index` of every map. Its
    /// flights are identical to the same flights of the whole run, and [`crate::shard::merge`] puts
    /// the shards' files back together into the whole run's file.
    pub fn sharded(mut self, index: usize, count: usize) -> Result<Plan> {
        if count == 0 || index >= count {
            bail!(
                "shard {index}/{count}: the index must be below the count (0/4 to 3/4 for 4 shards)"
            );
        }
        if count > crate::results::MAX_SHARDS {
            bail!(
                "shard count {count} exceeds the limit of {}",
                crate::results::MAX_SHARDS
            );
        }
        self.shard = Some(simrun_harness::ShardInfo {
            index,
            count,
            maps: self.maps.iter().map(|(m, _)| m.clone()).collect(),
        });
        Ok(self)
    }

    /// The flights of each map this plan flies, in order.
    pub fn flight_indices(&self) -> Vec<usize> {
        match &self.shard {
            Some(s) => s.flights(self.suite.flights),
            None => (0..self.suite.flights).collect(),
        }
    }

    /// What defines the flights: the world, scenario and physics sources the binary was built from and
    /// the suite.
    pub fn fingerprint(&self) -> String {
        fingerprint_of(&self.suite)
    }

    /// The part of a run that a resumed run must share with the interrupted one.
    pub fn identity(&self) -> serde_json::Value {
        let mut id = serde_json::json!({
            "suite": self.suite,
            "method": self.method,
            "weights": self.weights,
            "settings": self.settings,
            "maps": self.maps.iter().map(|(m, _)| m).collect::<Vec<_>>(),
        });
        if let Some(s) = &self.shard {
            id["shard"] = serde_json::json!([s.index, s.count]);
        }
        id
    }

    /// The checks on a run's output path, made before any flight: not a directory; not a path the
    /// run derives from it (its journal `<out>.jsonl`, its rate plot `<out>.svg` and `.png`); and
    /// with `resume`, a finished result file already there must be this
    /// same run's (suite, method, weights, settings, maps), or resuming would replace another run's
    /// results.
    pub fn check_output(&self, out: &Path, resume: bool) -> Result<()> {
        check_output_path(out)?;
        self.check_resume_onto(out, resume)
    }

    /// With `resume`, a finished result file already at `out` must be this same run's.
    fn check_resume_onto(&self, out: &Path, resume: bool) -> Result<()> {
        let shown = out.display();
        if resume && out.is_file() && !out.with_extension("jsonl").exists() {
            let f = read_results(out).with_context(|| {
                format!("--resume onto {shown}, which is not this run's result")
            })?;
            // A run killed between maps leaves the maps flown so far: any of this run's maps.
            let mut got = file_identity(&f);
            let mut want = self.identity();
            for id in [&mut got, &mut want] {
                if let Some(o) = id.as_object_mut() {
                    o.remove("shard");
                    o.remove("maps");
                }
            }
            let foreign_map = f
                .runs
                .iter()
                .any(|r| !self.maps.iter().any(|(m, _)| *m == r.map));
            let shard =
                |s: &Option<simrun_harness::ShardInfo>| s.as_ref().map(|s| (s.index, s.count));
            if got != want || foreign_map || shard(&f.shard) != shard(&self.shard) {
                bail!(
                    "output path {shown} holds the finished result of another run ({} on {}); resuming would replace it: remove it or give another output path",
                    f.method,
                    f.runs
                        .iter()
                        .map(|r| r.map.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        Ok(())
    }

    /// Fly every map. With `out`, finished flights are journalled to `<out>.jsonl` as they end and the
    /// result file is rewritten after each map; `resume` continues an interrupted journal.
    pub fn execute(
        &self,
        out: Option<&Path>,
        resume: bool,
        rec: &crate::record::RecordOpts,
        progress: &dyn Progress,
    ) -> Result<ResultFile> {
        self.execute_until(out, resume, rec, progress, &Stop::never())
    }

    /// [`Plan::execute`] until `stop` is asked: from then on no flight is launched, the flights in
    /// the air finish and are journalled, and the run ends with a [`Stopped`] error counting the
    /// flights the journal keeps. The map being flown is not written to the result file (its
    /// flights are in the journal, and `resume` flies the rest); a stop asked after the last flight
    /// was launched leaves a whole run.
    pub fn execute_until(
        &self,
        out: Option<&Path>,
        resume: bool,
        rec: &crate::record::RecordOpts,
        progress: &dyn Progress,
        stop: &Stop,
    ) -> Result<ResultFile> {
        // One writer per run: the run's lock is taken before its journal is read and held until
        // the run ends (dropped on return, after the journal is removed).
        let _lock = match out {
            Some(out) => {
                check_output_path(out)?;
                let lock = crate::journal::RunLock::take(&out.with_extension("jsonl"))?;
                if let Some(why) = &lock.unguarded {
                    progress.note(why);
                }
                self.check_resume_onto(out, resume)?;
                Some(lock)
            }
            None => None,
        };
        let mut file = ResultFile {
            simrun_version: env!("CARGO_PKG_VERSION").into(),
            git_revision: crate::GIT_REVISION.into(),
            suite: self.suite.clone(),
            method: self.method.clone(),
            weights: self.weights.clone(),
            settings: self.settings.clone(),
            fingerprint: self.fingerprint(),
            shard: self.shard.clone(),
            runs: vec![],
        };
        let indices = self.flight_indices();
        let (journal, done) = match out {
            Some(out) => {
                let (j, d) = crate::journal::Journal::open(
                    &out.with_extension("jsonl"),
                    &self.identity(),
                    resume,
                )?;
                (Some(j), d)
            }
            None => (None, crate::journal::Done::new()),
        };
        let failed_append = std::sync::atomic::AtomicBool::new(false);
        let factory = self.factory.clone();
        let make_method = move || factory();
        let use_wgpu = self.settings.renderer == simrun_harness::RendererKind::Wgpu;
        let make_renderer = || -> Result<Box<dyn Renderer>, simrun_camera::RenderError> {
            #[cfg(feature = "wgpu")]
            if use_wgpu {
                let opts = simrun_camera_wgpu::WgpuOptions::allow_software();
                return Ok(Box::new(simrun_camera_wgpu::WgpuRenderer::new(opts)?));
            }
            // Without the feature, RendererChoice::resolve never picks wgpu.
            #[cfg(not(feature = "wgpu"))]
            let _ = use_wgpu;
            Ok(Box::new(CpuRenderer::new()))
        };
        let empty = std::collections::BTreeMap::new();
        if let Some(note) = &self.note {
            progress.note(note);
        }
        let asked = || stop.asked();
        let total = indices.len() * self.maps.len();
        let stopped = |journal: Option<&crate::journal::Journal>| Stopped {
            kept: format!(
                "{} of {total} flights",
                journal.map_or(0, crate::journal::Journal::flights)
            ),
            path: journal.map(|j| j.path.clone()),
        };
        for (map, cfg) in &self.maps {
            let label = format!("{map} / {}", self.method);
            progress.start(&label);
            let report = |done: usize, total: usize| progress.update(done, total);
            let append = |f: &simrun_harness::FlightRecord| {
                // A process ended at once (a second Ctrl-C) waits for the line being written.
                let _whole = stop.writing();
                if let Some(j) = &journal
                    && let Err(e) = j.append(map, f)
                    && !failed_append.swap(true, std::sync::atomic::Ordering::Relaxed)
                {
                    progress.note(&format!("cannot append to {}: {e:#}", j.path.display()));
                }
            };
            let done_here = done.get(map).unwrap_or(&empty);
            let resumed = indices.iter().filter(|i| done_here.contains_key(i)).count();
            if resumed > 0 {
                progress.note(&format!(
                    "{label}: resuming with {resumed} flights already flown"
                ));
            }
            let observe = |all: bool| {
                let method = self.method.clone();
                let (map, planner, seed) = (map.clone(), self.settings.planner, self.suite.seed);
                let settings = self.settings.clone();
                let rec = rec.clone();
                move |world: &simrun_world::World, route: &simrun_harness::Route| {
                    if !(all || (rec.active() && rec.flights.contains(&route.index))) {
                        return None;
                    }
                    let meta = serde_json::json!({
                        "map": map, "method": method, "index": route.index, "suite_seed": seed,
                        "settings": settings,
                    });
                    Some(Box::new(crate::record::FlightObserver::new(
                        &rec, &map, &method, planner, world, route, meta,
                    )) as Box<dyn simrun_harness::Observer>)
                }
            };
            let chosen = observe(false);
            let runner = Runner {
                suite: &self.suite,
                settings: &self.settings,
                threads: self.threads,
                make_method: &make_method,
                make_renderer: &make_renderer,
                hooks: Hooks {
                    progress: &report,
                    on_flight: &append,
                    done: done_here,
                    observer: &chosen,
                    stop: &asked,
                },
                batch: self.batch.clone(),
            };
            let result = runner.run_flights(map, cfg, &indices);
            progress.finish();
            match result {
                Ok(r) if rec.collisions => {
                    // Fly the collided flights again with the recorder attached; flights are
                    // deterministic, so they must come out the same.
                    let others: std::collections::BTreeMap<usize, simrun_harness::FlightRecord> = r
                        .flights
                        .iter()
                        .filter(|f| f.outcome != simrun_harness::Outcome::Collision)
                        .map(|f| (f.index, f.clone()))
                        .collect();
                    let all = observe(true);
                    let again = Runner {
                        hooks: Hooks {
                            done: &others,
                            observer: &all,
                            stop: &asked,
                            ..Hooks::none()
                        },
                        ..runner
                    };
                    let r2 = match again.run_flights(map, cfg, &indices) {
                        Err((simrun_harness::RunError::Stopped, _)) => {
                            return Err(stopped(journal.as_ref()).into());
                        }
                        r => r.map_err(|(e, _)| e)?,
                    };
                    if r2.flights != r.flights {
                        progress.note(&format!(
                            "warning: recorded flights of {map} differ from the first run"
                        ));
                    }
                    file.runs.push(r);
                    if let Some(out) = out {
                        write_result(out, &file)?;
                    }
                }
                Ok(r) => {
                    file.runs.push(r);
                    if let Some(out) = out {
                        write_result(out, &file)?;
                    }
                }
                Err((simrun_harness::RunError::Stopped, _)) => {
                    return Err(stopped(journal.as_ref()).into());
                }
                Err((e, partial)) => {
                    let kept = match &journal {
                        Some(j) => format!(
                            "; {} finished flights of {map} are kept in {} (rerun with --resume to continue)",
                            partial.len(),
                            j.path.display()
                        ),
                        None => String::new(),
                    };
                    return Err(anyhow::Error::new(e).context(format!("run stopped{kept}")));
                }
            }
        }
        if failed_append.into_inner() {
            bail!(
                "the flight journal could not be written; the results above are complete but were not journalled"
            );
        }
        if let Some(j) = journal {
            j.remove()?;
        }
        Ok(file)
    }
}

/// The checks on a run's output path alone: not a directory (one that exists, or a path ending in a
/// slash), and not a path the run derives from it (its journal `<out>.jsonl`, its rate plot
/// `<out>.svg` and `.png`).
fn check_output_path(out: &Path) -> Result<()> {
    let shown = out.display();
    let example = out.join("run.json");
    if out.is_dir() {
        bail!(
            "output path {shown} is a directory; give the result file's path (e.g. {})",
            example.display()
        );
    }
    if crate::results::names_a_directory(out) {
        bail!(
            "output path {shown} names a directory, not a file; give the result file's path (e.g. {})",
            example.display()
        );
    }
    if let Some(ext @ ("jsonl" | "svg" | "png")) = out.extension().and_then(|e| e.to_str()) {
        bail!(
            "output path {shown}: the run writes its journal (.jsonl) and its rate plot (.svg, .png) beside the result file, so the result cannot be a .{ext}; give a .json path"
        );
    }
    Ok(())
}

/// Whether the suite's routes can be flown in a world at all (the world file's own limits, its size
/// and altitudes among them, were checked when it was parsed: [`simrun_world::limits`]): its region
/// long enough for the suite's shortest route (starts and goals lie within 5 m of the region's edge;
/// a route longer than the region's side fits only near a diagonal, and the route search would give
/// up).
fn check_geometry(suite: &Suite, map: &str, cfg: &simrun_world::WorldConfig) -> Result<()> {
    if suite.routes.is_empty() {
        let side = 2.0 * (cfg.half_extent - 5.0);
        if suite.distance[0] > side {
            bail!(
                "world `{map}` (half_extent {} m) cannot hold suite `{}`'s routes: starts and goals lie in a {side} m square, shorter than the shortest route distance {} m (raise half_extent to at least {} m, or lower the suite's distance)",
                cfg.half_extent,
                suite.name,
                suite.distance[0],
                suite.distance[0] / 2.0 + 5.0
            );
        }
    }
    Ok(())
}

/// Where a run writes its result file unless told: `out/<suite>_<map>_<method>_s<seed>.json`.
pub fn default_out(suite: &Suite, map: &str, method: &str) -> PathBuf {
    // An ONNX method names a path (`onnx:models/m.onnx`): its separators must not make folders.
    let method = method.replace(['/', '\\'], "_");
    PathBuf::from("out").join(format!(
        "{}_{map}_{method}_s{}.json",
        suite.name, suite.seed
    ))
}

/// A flight that came out differently when flown again.
#[derive(Clone, Debug)]
pub struct Difference {
    pub map: String,
    pub was: FlightRecord,
    pub now: FlightRecord,
}

/// What [`rerun`] found.
#[derive(Clone, Debug)]
pub struct Rerun {
    /// The runs flown again.
    pub new: ResultFile,
    pub flights: usize,
    pub differences: Vec<Difference>,
}

impl Rerun {
    /// The verdict on the file at `path` this rerun flew: `reproduced: ...`, or an error listing
    /// the first ten flights that differ.
    pub fn verdict(&self, path: &Path) -> Result<String> {
        if self.differences.is_empty() {
            return Ok(format!(
                "reproduced: all {} flights identical to {}",
                self.flights,
                path.display()
            ));
        }
        let first: Vec<String> = self
            .differences
            .iter()
            .take(10)
            .map(|d| {
                format!(
                    "{} flight {}: was {:?} at {:.2} s, now {:?} at {:.2} s",
                    d.map, d.was.index, d.was.outcome, d.was.time, d.now.outcome, d.now.time
                )
            })
            .collect();
        bail!(
            "{} of {} flights differ from {}:\n{}",
            self.differences.len(),
            self.flights,
            path.display(),
            first.join("\n")
        )
    }
}

/// Fly a result file's runs again (all maps, or `map`) and compare every flight with the file's.
pub fn rerun(
    path: &Path,
    map: Option<&str>,
    threads: Option<usize>,
    worlds_dir: Option<&Path>,
    progress: &dyn Progress,
) -> Result<Rerun> {
    let mut old = read_results(path)?;
    if let Some(m) = map {
        if !old.runs.iter().any(|r| r.map == m) {
            bail!(
                "{}: no run of map `{m}` (it has: {})",
                path.display(),
                old.runs
                    .iter()
                    .map(|r| r.map.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        old.runs.retain(|r| r.map == m);
    }
    let maps: Vec<String> = old.runs.iter().map(|r| r.map.clone()).collect();
    if maps.is_empty() {
        bail!("{}: the result file has no runs", path.display());
    }
    // A learned run is flown again with the weights it recorded, and they must be the same file.
    // (An ONNX model's path is in its method name; its digest is checked below all the same.)
    let weights = old
        .weights
        .as_deref()
        .filter(|_| simrun_methods::is_learned(&old.method))
        .map(|w| PathBuf::from(w.rsplit_once('#').map_or(w, |(p, _)| p)))
        // Recorded relative to the repository: found from another directory as defaults are.
        .map(|p| simrun_methods::learned::locate(&p).unwrap_or(p));
    let plan = Plan::new(
        old.suite.clone(),
        old.settings.clone(),
        (&old.method, weights.as_deref()),
        &maps,
        worlds_dir,
        threads,
    )?;
    // A shard file is flown again as that shard.
    let plan = match &old.shard {
        Some(s) => plan.sharded(s.index, s.count)?,
        None => plan,
    };
    let digest = |w: &Option<String>| {
        w.as_deref()
            .and_then(crate::results::digest_of)
            .map(String::from)
    };
    if old.weights.is_some() && digest(&plan.weights) != digest(&old.weights) {
        bail!(
            "{}: made with weights {}, but {} now holds other weights (digest differs)",
            path.display(),
            old.weights.as_deref().unwrap_or("-"),
            plan.weights.as_deref().unwrap_or("-")
        );
    }
    if old.git_revision != crate::GIT_REVISION {
        progress.note(&format!(
            "{} was made by revision {}, this binary is {}",
            path.display(),
            old.git_revision,
            crate::GIT_REVISION
        ));
    }
    let new = plan.execute(None, false, &crate::record::RecordOpts::default(), progress)?;
    let mut differences = Vec::new();
    for (o, n) in old.runs.iter().zip(&new.runs) {
        if o.world_file != n.world_file {
            progress.note(&format!(
                "{}: the world file differs from the one the result was made with",
                o.map
            ));
        }
        for (a, b) in o.flights.iter().zip(&n.flights) {
            // A file written before route completion was recorded has none to compare.
            let mut b_cmp = b.clone();
            if a.completion.is_none() {
                b_cmp.completion = None;
            }
            if *a != b_cmp {
                differences.push(Difference {
                    map: o.map.clone(),
                    was: a.clone(),
                    now: b.clone(),
                });
            }
        }
    }
    let flights = new.runs.iter().map(|r| r.flights.len()).sum();
    Ok(Rerun {
        new,
        flights,
        differences,
    })
}
