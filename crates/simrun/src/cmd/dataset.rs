//! `simrun dataset`: record a training dataset (`simrun_learning::dataset`), with a progress bar
//! and a summary of what was recorded.
//!
//! The flights are described by the run description every other command takes (`RunSpec`: suite
//! and its protocol, planner, units, cruise speed, altitude mode, the method that flies), resolved
//! here into the learning crate's `Flying` (which knows no suites of runs). Differences from a run:
//! the suite defaults to `dataset` (the default recording's, [`dataset_suite`]), `--map` to `all`
//! (the suite's maps), `--seed` to 4242 whatever the suite's (an evaluation suite's seed is refused),
//! and `--flights` and `--batch` do not apply (flights are flown until the quotas are full, one at a
//! time per thread). Without any run option the flights are exactly the default recording's, and
//! the manifest stores no run, as before run options existed.

use anyhow::{Result, bail};
use clap::Args;
use simrun_experiment::spec::{Protocol, RunSpec, evaluation_seeds, load_suite_protocol};
use simrun_learning::dataset::{DEFAULT_SEED, Flying, Recipe, dataset_suite};
use std::time::Instant;

/// The suite name of the default recording's suite ([`dataset_suite`]).
const DATASET_SUITE: &str = "dataset";

#[derive(Args, Debug, Clone)]
#[command(
    mut_arg("seed", |a| a
        .help("Route and world seed (default 4242, whatever the suite's; an evaluation suite's seed is refused: training routes must not be evaluation routes)")
        .long_help(None::<&str>)),
    mut_arg("map", |a| a
        .default_value("all")
        .help("Map to fly: blocks, city, coastline, neighborhood, or `all` (the suite's maps; the quotas are shared by them)")
        .long_help(None::<&str>)),
    mut_arg("suite", |a| a
        .default_value(DATASET_SUITE)
        .help("Suite: `dataset` (built in: the default recording's, the paper's routes under a 3 m ceiling, crowns colliding, each world's altitude range), `paper`, or a suite TOML file (see scenarios/) whose [protocol] sets the planner and units")
        .long_help(None::<&str>)),
    mut_arg("method", |a| a
        .help("The method that flies (any of `simrun run`'s); the samples' label is always the ideal camera's true depth")
        .long_help(None::<&str>)),
)]
pub struct DatasetArgs {
    #[command(flatten)]
    recipe: Recipe,
    /// The run that flies the flights (declared once, on the library's `RunSpec`).
    #[command(flatten)]
    run: RunSpec,
    /// While a method other than the ideal camera flies, the ideal camera (depth255) flies instead
    /// whenever the true clearance ahead falls below the protocol's stopping distance at the cruise
    /// speed, and hands back once it is twice that; each sample records whether its tick was taken
    /// over.
    #[arg(long)]
    takeover: bool,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
}

/// The dataset's seed and who flies it, from the arguments' run: the default recording when no run
/// option differs from the defaults, else the run as resolved (stored in the manifest).
pub fn flying(run: &RunSpec, takeover: bool) -> Result<(u64, Flying)> {
    let seed = run.seed.unwrap_or(DEFAULT_SEED);
    let clashes: Vec<String> = evaluation_seeds()
        .into_iter()
        .filter(|(s, _)| *s == seed)
        .map(|(_, w)| w)
        .collect();
    if !clashes.is_empty() {
        bail!(
            "--seed {seed} is an evaluation suite's seed ({}): training routes must not be evaluation routes; pick another (default {DEFAULT_SEED})",
            clashes.join(", ")
        );
    }
    if run.flights.is_some() {
        bail!(
            "--flights does not apply to simrun dataset: flights are flown until the quotas (--train, --val, --test) are full"
        );
    }
    if run.batch.is_some() {
        bail!("--batch does not apply to simrun dataset: its flights are flown unbatched");
    }
    let spec = RunSpec {
        seed: Some(seed),
        threads: None,
        ..run.clone()
    };
    let default = RunSpec {
        seed: Some(seed),
        suite: DATASET_SUITE.into(),
        map: "all".into(),
        ..Default::default()
    };
    if !takeover && spec.to_json() == default.to_json() {
        return Ok((seed, Flying::ideal()?));
    }
    let base = if spec.suite == DATASET_SUITE {
        (dataset_suite(), Protocol::default())
    } else {
        load_suite_protocol(&spec.suite)?
    };
    let (suite, protocol) = spec.suite_protocol_from(base)?;
    let settings = spec.settings_for(&protocol)?;
    let maps = spec.maps(&suite);
    let factory =
        simrun_methods::factory_in(&spec.method, spec.weights.as_deref(), settings.depth_units)?.0;
    Ok((
        seed,
        Flying {
            suite,
            settings,
            maps,
            method: spec.method.clone(),
            factory,
            run: Some(serde_json::to_value(&spec)?),
            takeover,
        },
    ))
}

pub fn run(a: DatasetArgs) -> Result<()> {
    let t0 = Instant::now();
    let (seed, flying) = flying(&a.run, a.takeover)?;
    let recipe = Recipe { seed, ..a.recipe };
    let bar = std::sync::Arc::new(simrun_progress::Bar::new(a.quiet));
    let r = &recipe;
    let stop = crate::interrupt::install(
        crate::interrupt::GoOn::Resume,
        "the batch of flights in the air finishes and is committed",
        bar.clone(),
        crate::interrupt::dataset_kept(r.out.clone(), r.train + r.val + r.test),
    );
    let g = simrun_learning::dataset::generate(r, &flying, &*bar, &stop)?;
    print!(
        "{}",
        simrun_learning::dataset::summary(&g.manifest, &r.out, g.flown)
    );
    println!("wall time {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
