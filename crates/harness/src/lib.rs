//! # simrun-harness
//!
//! Wires the pieces into the experiment: for flight `i` of a suite on a map it generates the world
//! instance, picks the route ([`suite`], the `simrun-scenario` crate re-exported), and flies it
//! closed-loop ([`flight::fly`], the loop of the step API in [`step`]: a [`Flight`] environment and
//! the paper's [`Pilot`]): each control tick the camera renders, the depth method estimates, the
//! planner decides, the command (after the method's latency) drives the controller, and physics runs
//! until the next tick. It runs many flights in parallel with rayon ([`run::Runner::run_map`], or
//! any set of flights with [`run::Runner::run_flights`]) with results independent of the thread
//! count, or in lockstep for a batched method (up to `B` flights at once, one slot thread each,
//! their estimates made in one batch a tick through the method's `simrun_methods::batch::Lockstep`,
//! a finished flight's slot taking the next flight; the same flights and outcomes at any `B`), summarises them (every flight a success, a collision or a timeout, with Wilson intervals,
//! and its route completion), compares methods flight by flight (McNemar's exact test on collisions
//! and on failures, [`compare`]) and defines the JSON result files. A [`Stop`] asked while a run
//! goes ([`stop`]) launches no new flight and lets those in the air finish.
//!
//! The paper's pilot steers with the max-sum or Perez rule; under the clearance rule (the measuring
//! protocol's) it flies the open section nearest the goal at the speed its clearance allows, and
//! follows an obstacle's boundary once the obstacle has stopped it ([`step::Pilot`],
//! [`step::clearance_constants`]).
//!
//! Nothing below this crate knows it exists. It must not know about command lines or terminals: the
//! `simrun` binary does the talking.

pub mod flight;
pub mod run;
pub mod stats;
pub mod step;
pub mod stop;
pub mod types;
pub use simrun_scenario as suite;

pub use flight::Observer;
pub use run::{
    Hooks, MapRun, Perf, ResultFile, RunError, Runner, ShardInfo, Summary, bench_table,
    mean_completion, summary_table,
};
pub use step::{Event, Flight, Observation, Pilot, Steering};
pub use stop::{Stop, Stopped};
pub use suite::{AltitudeMode, MAPS, Route, Suite};
pub use types::{FlightRecord, ObserverError, Outcome, RendererKind, Settings};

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
    /// The same for failures (collisions and timeouts: not reaching the goal): flights where only
    /// `a` failed, only `b` failed, and McNemar's exact p-values.
    #[serde(default)]
    pub fail_only_a: usize,
    #[serde(default)]
    pub fail_only_b: usize,
    #[serde(default = "one")]
    pub p_fail_two_sided: f64,
    #[serde(default = "one")]
    pub p_fail_b_worse: f64,
}

fn one() -> f64 {
    1.0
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
    let (mut fa, mut fb) = (0, 0);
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
        match (x.succeeded(), y.succeeded()) {
            (false, true) => fa += 1,
            (true, false) => fb += 1,
            _ => {}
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
        fail_only_a: fa,
        fail_only_b: fb,
        p_fail_two_sided: stats::mcnemar_exact(fa, fb),
        p_fail_b_worse: stats::mcnemar_exact_one_sided(fa, fb),
    })
}

/// `simrun compare`'s tables: every map that both `a` and `b` flew, paired flight by flight with
/// McNemar's exact test, on collisions and on failures (collisions and timeouts: not reaching the
/// goal), with each side's success, collision and timeout rates. Errors if the runs share no map or
/// a shared map's flights differ.
pub fn compare_table(a: &[MapRun], b: &[MapRun]) -> Result<String, String> {
    let mut rates = format!(
        "{:<13} {:<17} {:>7} {:>9} {:>9} {:>9}   {:<17} {:>9} {:>9} {:>9}\n",
        "map",
        "a",
        "flights",
        "success%",
        "collide%",
        "timeout%",
        "b",
        "success%",
        "collide%",
        "timeout%"
    );
    let mut tests = format!(
        "{:<13} {:<10} {:>6} {:>6} {:>12} {:>12}\n",
        "map", "paired on", "only a", "only b", "McNemar p", "p(b worse)"
    );
    let pct = |m: &Summary| {
        format!(
            "{:>9.2} {:>9.2} {:>9.2}",
            100.0 * m.success_rate(),
            100.0 * m.collision_rate,
            100.0 * m.timeout_rate()
        )
    };
    let mut paired = 0;
    for ra in a {
        let Some(rb) = b.iter().find(|r| r.map == ra.map) else {
            continue;
        };
        let p = compare(ra, rb)?;
        paired += 1;
        rates += &format!(
            "{:<13} {:<17} {:>7} {}   {:<17} {}\n",
            p.map,
            p.a,
            p.flights,
            pct(&ra.summary),
            p.b,
            pct(&rb.summary)
        );
        tests += &format!(
            "{:<13} {:<10} {:>6} {:>6} {:>12.3e} {:>12.3e}\n{:<13} {:<10} {:>6} {:>6} {:>12.3e} {:>12.3e}\n",
            p.map,
            "collision",
            p.only_a,
            p.only_b,
            p.p_two_sided,
            p.p_b_worse,
            "",
            "failure",
            p.fail_only_a,
            p.fail_only_b,
            p.p_fail_two_sided,
            p.p_fail_b_worse
        );
    }
    if paired == 0 {
        return Err("the two files share no map".into());
    }
    Ok(format!("{rates}\n{tests}"))
}
