//! # simrun-harness
//!
//! Wires the pieces into the experiment: for flight `i` of a suite on a map it generates the world
//! instance, picks the route ([`suite`], the `simrun-scenario` crate re-exported), and flies it
//! closed-loop ([`flight::fly`], the loop of the step API in [`step`]: a [`Flight`] environment and
//! the paper's [`Pilot`]): each control tick the camera renders, the depth method estimates, the
//! planner decides, the command (after the method's latency) drives the controller, and physics runs
//! until the next tick. It runs many flights in parallel with rayon ([`run::Runner::run_map`], or
//! any set of flights with [`run::Runner::run_flights`]) with results independent of the thread
//! count, summarises them (collision rate with Wilson intervals), compares methods flight by flight
//! (McNemar's exact test, [`compare`]) and defines the JSON result files.
//!
//! Nothing below this crate knows it exists. It must not know about command lines or terminals: the
//! `simrun` binary does the talking.

pub mod flight;
pub mod run;
pub mod stats;
pub mod step;
pub use simrun_scenario as suite;

pub use flight::{FlightRecord, Observer, ObserverError, Outcome, RendererKind, Settings};
pub use run::{
    Hooks, MapRun, Perf, ResultFile, RunError, Runner, ShardInfo, Summary, bench_table,
    summary_table,
};
pub use step::{Event, Flight, Observation, Pilot, Steering};
pub use suite::{AltitudeMode, MAPS, Route, Suite};

use serde::{Deserialize, Serialize};

/// Flight-by-flight comparison of two methods on the same flights of one map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    pub map: String,
    pub a: String,
    pub b: String,
    pub flights: usize,
    pub both_collided: usize,
    /// Only `a` collided.
    pub only_a: usize,
    /// Only `b` collided.
    pub only_b: usize,
    pub neither: usize,
    /// Two-sided McNemar exact p-value.
    pub p_two_sided: f64,
    /// One-sided p-value for "b collides more than a".
    pub p_b_worse: f64,
}

/// Pair two runs of the same map flight by flight. Errors if they did not fly the same flights.
pub fn compare(a: &MapRun, b: &MapRun) -> Result<Paired, String> {
    if a.map != b.map || a.flights.len() != b.flights.len() {
        return Err(format!(
            "runs are not paired: {} ({} flights) vs {} ({} flights)",
            a.map,
            a.flights.len(),
            b.map,
            b.flights.len()
        ));
    }
    let (mut both, mut oa, mut ob, mut neither) = (0, 0, 0, 0);
    for (x, y) in a.flights.iter().zip(&b.flights) {
        if x.index != y.index
            || x.world_seed != y.world_seed
            || x.start != y.start
            || x.goal != y.goal
        {
            return Err(format!(
                "{}: flight {} differs between the runs (different suite, seed or worlds)",
                a.map, x.index
            ));
        }
        match (
            x.outcome == Outcome::Collision,
            y.outcome == Outcome::Collision,
        ) {
            (true, true) => both += 1,
            (true, false) => oa += 1,
            (false, true) => ob += 1,
            (false, false) => neither += 1,
        }
    }
    Ok(Paired {
        map: a.map.clone(),
        a: a.method.clone(),
        b: b.method.clone(),
        flights: a.flights.len(),
        both_collided: both,
        only_a: oa,
        only_b: ob,
        neither,
        p_two_sided: stats::mcnemar_exact(oa, ob),
        p_b_worse: stats::mcnemar_exact_one_sided(oa, ob),
    })
}

/// `simrun compare`'s table: every map that both `a` and `b` flew, paired flight by flight with
/// McNemar's exact test. Errors if the runs share no map or a shared map's flights differ.
pub fn compare_table(a: &[MapRun], b: &[MapRun]) -> Result<String, String> {
    let mut s = format!(
        "{:<13} {:<17} {:<17} {:>7} {:>8} {:>8} {:>6} {:>6} {:>12} {:>12}\n",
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
    for ra in a {
        let Some(rb) = b.iter().find(|r| r.map == ra.map) else {
            continue;
        };
        let p = compare(ra, rb)?;
        paired += 1;
        s += &format!(
            "{:<13} {:<17} {:<17} {:>7} {:>8.2} {:>8.2} {:>6} {:>6} {:>12.3e} {:>12.3e}\n",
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
        return Err("the two files share no map".into());
    }
    Ok(s)
}
