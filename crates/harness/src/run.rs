//! Runs of many flights in parallel, their summaries and their result files.

use crate::flight::{FlightError, FlightRecord, Outcome, Settings, Timing, Tools, fly};
use crate::stats::wilson;
use crate::suite::{Suite, SuiteError, route, world_seed};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use simrun_camera::{Renderer, Scene};
use simrun_methods::{DepthMethod, MethodError};
use simrun_world::{WorldConfig, generate};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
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
    pub settings: Settings,
    pub runs: Vec<MapRun>,
}

/// A run failed: which flight and why. Flights finished before the failure are kept in `partial`.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("map `{map}`, flight {index} (world seed {world_seed}): {source}")]
    Flight {
        map: String,
        index: usize,
        world_seed: u64,
        #[source]
        source: FlightError,
    },
    #[error(transparent)]
    Suite(#[from] SuiteError),
    #[error(transparent)]
    Method(#[from] MethodError),
    #[error("cannot build a thread pool: {0}")]
    Threads(String),
}

/// Progress reports: `(flights done, flights total)`.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Fly flights `0..suite.flights` of one map in parallel on `threads` threads. The result does not
/// depend on `threads` or on the order flights finish: each flight is a pure function of its index.
#[allow(clippy::too_many_arguments)]
pub fn run_map(
    map: &str,
    config: &WorldConfig,
    suite: &Suite,
    settings: &Settings,
    threads: usize,
    make_method: &(dyn Fn() -> Result<Box<dyn DepthMethod>, MethodError> + Sync),
    make_renderer: &(dyn Fn() -> Box<dyn Renderer> + Sync),
    progress: Progress,
) -> Result<MapRun, (RunError, Vec<FlightRecord>)> {
    let method_name = make_method()
        .map_err(|e| (e.into(), vec![]))?
        .name()
        .to_string();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| (RunError::Threads(e.to_string()), vec![]))?;
    let done = AtomicUsize::new(0);
    let perf = Mutex::new((Timing::default(), 0.0f64));
    let t0 = Instant::now();
    let n = suite.flights;
    let results: Vec<Result<FlightRecord, RunError>> = pool.install(|| {
        (0..n)
            .into_par_iter()
            .map_init(
                || make_method().map(|m| Tools::new(make_renderer(), m, settings.planner)),
                |tools, i| {
                    let tools = tools.as_mut().map_err(|e| RunError::Method(e.clone()))?;
                    let ts = Instant::now();
                    let ws = world_seed(suite, map, i);
                    let world = generate(config, ws);
                    let scene = Scene::from_world(&world);
                    let r = route(suite, map, i, &world)?;
                    let setup = ts.elapsed().as_secs_f64();
                    let (rec, timing) = fly(&world, &scene, &r, settings, suite, tools, None)
                        .map_err(|source| RunError::Flight {
                            map: map.into(),
                            index: i,
                            world_seed: ws,
                            source,
                        })?;
                    {
                        let mut p = perf.lock().unwrap();
                        p.0.add(&timing);
                        p.1 += setup;
                    }
                    let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                    progress(k, n);
                    Ok(rec)
                },
            )
            .collect()
    });
    let wall = t0.elapsed().as_secs_f64();
    let mut flights = Vec::with_capacity(n);
    let mut first_err = None;
    for r in results {
        match r {
            Ok(f) => flights.push(f),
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
    let summary = Summary::of(&flights);
    let (stages, setup) = perf.into_inner().unwrap();
    let ticks = stages.ticks.max(1) as f64;
    let perf = Perf {
        wall_s: wall,
        threads: threads.max(1),
        real_time_factor: summary.simulated_time / wall.max(1e-9),
        stages,
        render_ms_per_tick: stages.render_s * 1e3 / ticks,
        method_ms_per_tick: stages.method_s * 1e3 / ticks,
        planner_ms_per_tick: stages.planner_s * 1e3 / ticks,
        physics_ms_per_tick: stages.physics_s * 1e3 / ticks,
        physics_us_per_step: stages.physics_s * 1e6 / stages.physics_steps.max(1) as f64,
        world_setup_ms_per_flight: setup * 1e3 / n.max(1) as f64,
    };
    Ok(MapRun {
        map: map.into(),
        method: method_name,
        world_file: format!("{:016x}", config_digest(config)),
        flights,
        summary,
        perf,
    })
}

/// Digest of a world config: the world generated from seed 0 stands for the file's content.
fn config_digest(config: &WorldConfig) -> u64 {
    generate(config, 0).digest()
}

/// The summary table printed after a run.
pub fn summary_table(runs: &[MapRun]) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<13} {:<17} {:>7} {:>10} {:>8} {:>17} {:>8} {:>8} {:>10}\n",
        "map",
        "method",
        "flights",
        "collisions",
        "rate %",
        "95% CI %",
        "reached",
        "timeouts",
        "mean t s"
    ));
    for r in runs {
        let m = &r.summary;
        s.push_str(&format!(
            "{:<13} {:<17} {:>7} {:>10} {:>8.2} {:>17} {:>8} {:>8} {:>10.1}\n",
            r.map,
            r.method,
            m.flights,
            m.collisions,
            100.0 * m.collision_rate,
            format!(
                "[{:.2}, {:.2}]",
                100.0 * m.collision_rate_ci95[0],
                100.0 * m.collision_rate_ci95[1]
            ),
            m.reached,
            m.timeouts,
            m.mean_flight_time
        ));
    }
    s
}
