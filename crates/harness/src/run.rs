//! Runs of many flights in parallel, their summaries and their result files.

use crate::flight::{FlightError, FlightRecord, Observer, Outcome, Settings, Timing, Tools, fly};
use crate::stats::wilson;
use crate::suite::{Route, Suite, SuiteError, route, world_seed};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use simrun_camera::{RenderError, Renderer, Scene};
use simrun_methods::batch::Slots;
use simrun_methods::{DepthMethod, MethodError};
use simrun_world::{World, WorldConfig, generate};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Summary of one map x method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub flights: usize,
    pub collisions: usize,
    pub reached: usize,
    pub timeouts: usize,
    pub collision_rate: f64,
    /// 95 % Wilson interval of the collision rate.
    pub collision_rate_ci95: [f64; 2],
    /// Mean flight time over all flights (s).
    pub mean_flight_time: f64,
    /// Total simulated time (s).
    pub simulated_time: f64,
    /// Collisions by obstacle kind.
    pub collisions_by_kind: Vec<(String, usize)>,
}

impl Summary {
    pub fn of(flights: &[FlightRecord]) -> Self {
        let n = flights.len();
        let count = |o: Outcome| flights.iter().filter(|f| f.outcome == o).count();
        let collisions = count(Outcome::Collision);
        let (lo, hi) = wilson(collisions, n);
        let total: f64 = flights.iter().map(|f| f.time).sum();
        let mut kinds: Vec<(String, usize)> = Vec::new();
        for f in flights {
            if let Some(c) = &f.collision {
                match kinds.iter_mut().find(|(k, _)| *k == c.kind) {
                    Some((_, n)) => *n += 1,
                    None => kinds.push((c.kind.clone(), 1)),
                }
            }
        }
        kinds.sort();
        Summary {
            flights: n,
            collisions,
            reached: count(Outcome::Reached),
            timeouts: count(Outcome::Timeout),
            collision_rate: if n > 0 {
                collisions as f64 / n as f64
            } else {
                0.0
            },
            collision_rate_ci95: [lo, hi],
            mean_flight_time: if n > 0 { total / n as f64 } else { 0.0 },
            simulated_time: total,
            collisions_by_kind: kinds,
        }
    }
}

impl Summary {
    /// Flights that did not reach the goal (collisions and timeouts).
    pub fn failures(&self) -> usize {
        self.flights - self.reached.min(self.flights)
    }

    fn rate(&self, k: usize) -> f64 {
        if self.flights > 0 {
            k as f64 / self.flights as f64
        } else {
            0.0
        }
    }

    /// Share of flights that reached the goal.
    pub fn success_rate(&self) -> f64 {
        self.rate(self.reached)
    }

    /// Share of flights that failed: collided or timed out.
    pub fn failure_rate(&self) -> f64 {
        self.rate(self.failures())
    }

    pub fn timeout_rate(&self) -> f64 {
        self.rate(self.timeouts)
    }

    /// 95 % Wilson interval of the success rate.
    pub fn success_ci95(&self) -> [f64; 2] {
        let (lo, hi) = wilson(self.reached, self.flights);
        [lo, hi]
    }

    /// 95 % Wilson interval of the failure rate.
    pub fn failure_ci95(&self) -> [f64; 2] {
        let (lo, hi) = wilson(self.failures(), self.flights);
        [lo, hi]
    }

    /// 95 % Wilson interval of the timeout rate.
    pub fn timeout_ci95(&self) -> [f64; 2] {
        let (lo, hi) = wilson(self.timeouts, self.flights);
        [lo, hi]
    }
}

/// Mean route completion of the flights that record it (`None` when none does: files written before
/// it existed).
pub fn mean_completion(flights: &[FlightRecord]) -> Option<f64> {
    let c: Vec<f64> = flights
        .iter()
        .filter_map(|f| f.completion.map(f64::from))
        .collect();
    (!c.is_empty()).then(|| c.iter().sum::<f64>() / c.len() as f64)
}

/// Wall-clock performance of a run (machine-dependent; not compared between runs).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Perf {
    pub wall_s: f64,
    pub threads: usize,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    pub stages: Timing,
    /// Mean per-tick cost of each stage (ms, summed over threads).
    pub render_ms_per_tick: f64,
    pub method_ms_per_tick: f64,
    pub planner_ms_per_tick: f64,
    /// Physics cost per control tick (ms) and per physics step (us).
    pub physics_ms_per_tick: f64,
    pub physics_us_per_step: f64,
    pub world_setup_ms_per_flight: f64,
    /// A batched run's batch size (`--batch`; 0: unbatched) and the mean number of flights in its
    /// batches.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub batch: usize,
    #[serde(default, skip_serializing_if = "is_zero_f")]
    pub mean_batch: f64,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

fn is_zero_f(v: &f64) -> bool {
    *v == 0.0
}

impl Perf {
    /// Per-tick and per-flight figures from the summed stage times: `simulated_s` flown in `wall_s`,
    /// `setup_ms` of world setup in all over `flights` flights.
    pub fn from_stages(
        stages: Timing,
        wall_s: f64,
        threads: usize,
        simulated_s: f64,
        setup_ms: f64,
        flights: usize,
    ) -> Perf {
        let ticks = stages.ticks.max(1) as f64;
        Perf {
            wall_s,
            threads,
            real_time_factor: simulated_s / wall_s.max(1e-9),
            stages,
            render_ms_per_tick: stages.render_s * 1e3 / ticks,
            method_ms_per_tick: stages.method_s * 1e3 / ticks,
            planner_ms_per_tick: stages.planner_s * 1e3 / ticks,
            physics_ms_per_tick: stages.physics_s * 1e3 / ticks,
            physics_us_per_step: stages.physics_s * 1e6 / stages.physics_steps.max(1) as f64,
            world_setup_ms_per_flight: setup_ms / flights.max(1) as f64,
            batch: 0,
            mean_batch: 0.0,
        }
    }

    /// The performance of several runs together (the shards of one run): wall time and stage costs
    /// summed, per-tick and per-flight figures recomputed from the sums. `parts` are `(perf, flights
    /// flown)`; `simulated_s` is the simulated time of all flights.
    pub fn sum(parts: &[(&Perf, usize)], simulated_s: f64) -> Perf {
        let mut stages = Timing::default();
        let (mut wall, mut setup_ms, mut flights, mut threads) = (0.0, 0.0, 0usize, 0usize);
        for (p, n) in parts {
            stages.add(&p.stages);
            wall += p.wall_s;
            setup_ms += p.world_setup_ms_per_flight * *n as f64;
            flights += n;
            threads = threads.max(p.threads);
        }
        Perf::from_stages(stages, wall, threads, simulated_s, setup_ms, flights)
    }
}

/// One map flown by one method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapRun {
    pub map: String,
    pub method: String,
    /// Digest of the world file's parsed content and generator (stamps which worlds were flown).
    pub world_file: String,
    pub flights: Vec<FlightRecord>,
    pub summary: Summary,
    pub perf: Perf,
}

/// A result file: the runs of one invocation, with what is needed to reproduce them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultFile {
    pub simrun_version: String,
    pub git_revision: String,
    pub suite: Suite,
    pub method: String,
    /// A learned method's weights: `path#digest` (FNV-1a of the file, hex); absent for depth cameras.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<String>,
    pub settings: Settings,
    /// Digest of what defines the flights: the world, scenario and physics code and data the binary was
    /// built from, plus the suite. Equal fingerprints and settings mean outcomes must be identical.
    #[serde(default)]
    pub fingerprint: String,
    /// Set on the file of one shard of a run (`--shard K/N`); absent on a whole run, and on the file
    /// that merging the shards writes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardInfo>,
    pub runs: Vec<MapRun>,
}

/// Which part of a run a shard file holds: flights `i` with `i % count == index` of every map in
/// `maps`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    pub index: usize,
    pub count: usize,
    /// Every map of the run, in order: a shard file is complete when it holds a run of each.
    pub maps: Vec<String>,
}

impl ShardInfo {
    /// Whether flight `i` belongs to this shard.
    pub fn holds(&self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// The flights of `0..flights` this shard flies, in order.
    pub fn flights(&self, flights: usize) -> Vec<usize> {
        (self.index..flights).step_by(self.count.max(1)).collect()
    }
}

/// A run failed: which flight and why. Flights finished before the failure are kept in `partial`.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The message carries the flight error's own (not chained as a source, so that it is printed
    /// once).
    #[error("map `{map}`, flight {index} (world seed {world_seed}): {error}")]
    Flight {
        map: String,
        index: usize,
        world_seed: u64,
        error: FlightError,
    },
    #[error(transparent)]
    Suite(#[from] SuiteError),
    #[error(transparent)]
    Method(#[from] MethodError),
    #[error("{0}")]
    Setup(String),
    #[error("cannot build a thread pool: {0}")]
    Threads(String),
    /// A stop was asked ([`Hooks::stop`]): the flights in the air finished, the others were not
    /// launched.
    #[error("stopped on request before every flight was launched")]
    Stopped,
}

/// Makes the observer of a flight, or `None` not to observe it.
pub type ObserverFactory = dyn Fn(&World, &Route) -> Option<Box<dyn Observer>> + Sync;

/// What a caller may plug into a run.
pub struct Hooks<'a> {
    /// Progress reports: `(flights done, flights total)`.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
    /// Called once per newly flown flight as it finishes (completion order), e.g. to append it to a
    /// journal so that a killed run loses only the flights in flight.
    pub on_flight: &'a (dyn Fn(&FlightRecord) + Sync),
    /// Flights already flown by an interrupted run (`--resume`): taken as they are, not flown again.
    pub done: &'a BTreeMap<usize, FlightRecord>,
    /// Observer for a flight (recording, pictures), or `None` not to observe it.
    pub observer: &'a ObserverFactory,
    /// Asked before each flight is launched: `true` launches no more (a stop was asked, e.g. by
    /// Ctrl-C). The flights in the air finish and reach `on_flight`; the run then ends with
    /// [`RunError::Stopped`] unless every flight had already been launched.
    pub stop: &'a (dyn Fn() -> bool + Sync),
}

fn no_progress(_: usize, _: usize) {}
fn no_flight(_: &FlightRecord) {}
fn never_stop() -> bool {
    false
}
fn no_observer(_: &World, _: &Route) -> Option<Box<dyn Observer>> {
    None
}
static NOTHING_DONE: BTreeMap<usize, FlightRecord> = BTreeMap::new();

impl Hooks<'static> {
    /// No progress, no journal, nothing resumed, nothing observed, never stopped.
    pub fn none() -> Self {
        Hooks {
            progress: &no_progress,
            on_flight: &no_flight,
            done: &NOTHING_DONE,
            observer: &no_observer,
            stop: &never_stop,
        }
    }
}

/// Everything a run needs besides the map.
pub struct Runner<'a> {
    pub suite: &'a Suite,
    pub settings: &'a Settings,
    pub threads: usize,
    pub make_method: &'a (dyn Fn() -> Result<Box<dyn DepthMethod>, MethodError> + Sync),
    pub make_renderer: &'a (dyn Fn() -> Result<Box<dyn Renderer>, RenderError> + Sync),
    pub hooks: Hooks<'a>,
    /// A batched run: the method's lockstep (`make_method`'s methods share it). Up to its size of
    /// flights fly at once, one per slot thread, their estimates made in one batch a tick; the
    /// flights and their outcomes are those of the unbatched run.
    pub batch: Option<Arc<dyn Slots>>,
}

impl Runner<'_> {
    /// Fly flights `0..suite.flights` of one map in parallel on `threads` threads. The result does not
    /// depend on `threads`, on the order flights finish or on how often the run was resumed: each flight
    /// is a pure function of its index. A failure ends the run: flights not yet begun are not flown, and
    /// the flights finished so far come with the error. So does a stop ([`Hooks::stop`]), whose
    /// error is [`RunError::Stopped`].
    pub fn run_map(
        &self,
        map: &str,
        config: &WorldConfig,
    ) -> Result<MapRun, (RunError, Vec<FlightRecord>)> {
        let all: Vec<usize> = (0..self.suite.flights).collect();
        self.run_flights(map, config, &all)
    }

    /// Fly the flights with the given indices of one map (any subset, e.g. one batch of a longer
    /// sequence), in parallel like [`Runner::run_map`]; the records come in the order of `indices`.
    /// Progress reports count these flights only.
    pub fn run_flights(
        &self,
        map: &str,
        config: &WorldConfig,
        indices: &[usize],
    ) -> Result<MapRun, (RunError, Vec<FlightRecord>)> {
        let (suite, settings, hooks) = (self.suite, self.settings, &self.hooks);
        let method_name = (self.make_method)()
            .map_err(|e| (e.into(), vec![]))?
            .name()
            .to_string();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.threads.max(1))
            .build()
            .map_err(|e| (RunError::Threads(e.to_string()), vec![]))?;
        let n = indices.len();
        let resumed = indices
            .iter()
            .filter(|i| hooks.done.contains_key(i))
            .count();
        let done = AtomicUsize::new(resumed);
        let perf = Mutex::new((Timing::default(), 0.0f64, 0.0f64));
        // Set by the first flight that fails: flights not yet started are then skipped, so that an
        // error (or an interrupted method) ends the run at once rather than after every flight.
        let failed = AtomicBool::new(false);
        // Set when a flight is not launched because a stop was asked.
        let stopped = AtomicBool::new(false);
        let t0 = Instant::now();
        let make_tools = || {
            let method = (self.make_method)().map_err(|e| e.to_string())?;
            let renderer =
                (self.make_renderer)().map_err(|e| format!("cannot start the renderer: {e}"))?;
            Ok::<_, String>(Tools::new(renderer, method, settings.planner))
        };
        let fly_one = |tools: &mut Result<Tools, String>, i: usize| {
            if let Some(f) = hooks.done.get(&i) {
                return Ok(Some(f.clone()));
            }
            if failed.load(Ordering::Relaxed) {
                return Ok(None);
            }
            if (hooks.stop)() {
                stopped.store(true, Ordering::Relaxed);
                return Ok(None);
            }
            let tools = tools.as_mut().map_err(|e| RunError::Setup(e.clone()))?;
            let ts = Instant::now();
            let ws = world_seed(suite, map, i);
            let world = generate(config, ws);
            let scene = Scene::from_world(&world);
            let r = route(suite, map, i, &world)?;
            let setup = ts.elapsed().as_secs_f64();
            let mut observer = (hooks.observer)(&world, &r);
            let (rec, timing) = fly(
                &world,
                &scene,
                &r,
                settings,
                suite,
                tools,
                observer.as_mut().map(|o| &mut **o as &mut dyn Observer),
            )
            .map_err(|error| RunError::Flight {
                map: map.into(),
                index: i,
                world_seed: ws,
                error,
            })?;
            if let Some(o) = observer.as_mut() {
                o.finish(&rec).map_err(|e| RunError::Flight {
                    map: map.into(),
                    index: i,
                    world_seed: ws,
                    error: e.into(),
                })?;
            }
            (hooks.on_flight)(&rec);
            {
                let mut p = perf.lock().unwrap();
                p.0.add(&timing);
                p.1 += setup;
                p.2 += rec.time;
            }
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            (hooks.progress)(k, n);
            Ok(Some(rec))
        };
        let results: Vec<Result<Option<FlightRecord>, RunError>> = match &self.batch {
            None => pool.install(|| {
                indices
                    .par_iter()
                    .copied()
                    .map_init(make_tools, |tools, i| fly_one(tools, i))
                    .inspect(|r| {
                        if r.is_err() {
                            failed.store(true, Ordering::Relaxed);
                        }
                    })
                    .collect()
            }),
            Some(slots) => lockstep(
                &**slots,
                self.threads,
                indices,
                n - resumed,
                |tools, i| {
                    let r = fly_one(tools, i);
                    if r.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    r
                },
                make_tools,
            ),
        };
        let threads = self.threads;
        let wall = t0.elapsed().as_secs_f64();
        let mut flights = Vec::with_capacity(n);
        let mut first_err = None;
        for r in results {
            match r {
                Ok(Some(f)) => flights.push(f),
                Ok(None) => {}
                Err(e) => {
                    if first_err.is_none() {
                        first_err = Some(e);
                    }
                }
            }
        }
        if let Some(e) = first_err {
            return Err((e, flights));
        }
        if stopped.into_inner() {
            return Err((RunError::Stopped, flights));
        }
        let summary = Summary::of(&flights);
        let (stages, setup, flown_time) = perf.into_inner().unwrap();
        let flown = flights.len() - resumed;
        let mut perf =
            Perf::from_stages(stages, wall, threads.max(1), flown_time, setup * 1e3, flown);
        if let Some(slots) = &self.batch {
            let (batches, items) = slots.counts();
            perf.batch = slots.size();
            perf.mean_batch = if batches > 0 {
                items as f64 / batches as f64
            } else {
                0.0
            };
        }
        Ok(MapRun {
            map: map.into(),
            method: method_name,
            world_file: format!("{:016x}", config_digest(config)),
            flights,
            summary,
            perf,
        })
    }
}

/// The lockstep scheduler of a batched run: up to `slots.size()` slot threads, each flying the
/// next flight not yet flown (a finished flight's slot takes the next one, so the batch stays
/// full), with `threads` of them computing at once ([`Slots`]); `fly` flies flight `i` with the
/// slot's tools. Results come in the order of `indices`, as the unbatched runner's.
fn lockstep<T, R: Send>(
    slots: &dyn Slots,
    threads: usize,
    indices: &[usize],
    to_fly: usize,
    fly: impl Fn(&mut T, usize) -> R + Sync,
    make_tools: impl Fn() -> T + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::with_capacity(indices.len()));
    // A resumed flight is taken as it is, at once, by the slot that draws it.
    let n_slots = slots.size().min(to_fly).max(1);
    slots.begin(n_slots, threads);
    /// Leaves the lockstep when the slot ends, however it ends (a panic included), so that the
    /// other slots' batches never wait for it.
    struct Leave<'s>(&'s dyn Slots);
    impl Drop for Leave<'_> {
        fn drop(&mut self) {
            self.0.leave();
        }
    }
    std::thread::scope(|sc| {
        for _ in 0..n_slots {
            sc.spawn(|| {
                let _leave = Leave(slots);
                slots.enter();
                let mut tools = make_tools();
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = indices.get(k) else { break };
                    let r = fly(&mut tools, i);
                    out.lock().unwrap_or_else(|p| p.into_inner()).push((k, r));
                }
            });
        }
    });
    let mut out = out.into_inner().unwrap_or_else(|p| p.into_inner());
    out.sort_by_key(|(k, _)| *k);
    out.into_iter().map(|(_, r)| r).collect()
}

/// Digest of a world config: the world generated from seed 0 stands for the file's content.
fn config_digest(config: &WorldConfig) -> u64 {
    generate(config, 0).digest()
}

/// The costs of a run, as `simrun bench` prints them: wall time, real-time factor and per-tick costs.
pub fn bench_table(runs: &[MapRun]) -> String {
    let mut s = format!(
        "{:<13} {:>7} {:>8} {:>10} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "map",
        "threads",
        "wall s",
        "sim s",
        "RTF",
        "render ms",
        "method ms",
        "plan ms",
        "phys ms",
        "step us",
        "setup ms"
    );
    for r in runs {
        let p = &r.perf;
        s.push_str(&format!(
            "{:<13} {:>7} {:>8.1} {:>10.1} {:>8.1} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.2} {:>9.1}\n",
            r.map,
            p.threads,
            p.wall_s,
            r.summary.simulated_time,
            p.real_time_factor,
            p.render_ms_per_tick,
            p.method_ms_per_tick,
            p.planner_ms_per_tick,
            p.physics_ms_per_tick,
            p.physics_us_per_step,
            p.world_setup_ms_per_flight
        ));
    }
    s.push_str("(per-tick costs are CPU time per control tick, summed over threads; physics covers one control period)\n");
    for r in runs.iter().filter(|r| r.perf.batch > 0) {
        s.push_str(&format!(
            "{}: batched, batch {}, {:.2} flights a batch on average; its method ms is the wall time a flight waits for its batch (the batch's run and the other flights' rendering and physics)\n",
            r.map, r.perf.batch, r.perf.mean_batch
        ));
    }
    s
}

/// `[lo, hi]` as percentages.
fn ci(c: [f64; 2]) -> String {
    format!("[{:.2}, {:.2}]", 100.0 * c[0], 100.0 * c[1])
}

/// The summary table printed after a run: every flight counted as a success (reached the goal), a
/// collision or a timeout, with 95 % Wilson intervals, and the mean route completion.
pub fn summary_table(runs: &[MapRun]) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<13} {:<17} {:>7} {:>8} {:>8} {:>17} {:>10} {:>8} {:>17} {:>8} {:>8} {:>6} {:>8}\n",
        "map",
        "method",
        "flights",
        "reached",
        "success%",
        "95% CI %",
        "collisions",
        "rate %",
        "95% CI %",
        "timeouts",
        "timeout%",
        "compl.",
        "mean t s"
    ));
    for r in runs {
        let m = &r.summary;
        let completion = mean_completion(&r.flights).map_or("-".into(), |c| format!("{c:.3}"));
        s.push_str(&format!(
            "{:<13} {:<17} {:>7} {:>8} {:>8.2} {:>17} {:>10} {:>8.2} {:>17} {:>8} {:>8.2} {:>6} {:>8.1}\n",
            r.map,
            r.method,
            m.flights,
            m.reached,
            100.0 * m.success_rate(),
            ci(m.success_ci95()),
            m.collisions,
            100.0 * m.collision_rate,
            ci(m.collision_rate_ci95),
            m.timeouts,
            100.0 * m.timeout_rate(),
            completion,
            m.mean_flight_time
        ));
    }
    s
}
