//! `simrun dataset`: record a training dataset (`simrun_experiment::dataset`), with a progress bar
//! and a summary of what was recorded.

use anyhow::Result;
use clap::Args;
use simrun_dataset::{Image, Manifest, Split};
use simrun_experiment::dataset::{DatasetProgress, Recipe};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

#[derive(Args, Debug, Clone)]
pub struct DatasetArgs {
    /// Dataset directory (created; must be empty unless --resume).
    #[arg(long)]
    out: PathBuf,
    /// Training samples (shared equally by the four maps).
    #[arg(long, default_value_t = 9000)]
    train: usize,
    /// Validation samples.
    #[arg(long, default_value_t = 1000)]
    val: usize,
    /// Test samples.
    #[arg(long, default_value_t = 1000)]
    test: usize,
    /// A sample every this many control ticks (10 Hz).
    #[arg(long, default_value_t = 5)]
    every: usize,
    /// At most this many samples from one flight.
    #[arg(long, default_value_t = 40)]
    max_per_flight: usize,
    /// Route and world seed (not the paper suite's 2023 or the ci suite's 7: training routes must not
    /// be the evaluation routes).
    #[arg(long, default_value_t = 4242)]
    seed: u64,
    /// Worker threads (default: all cores). The dataset does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Continue an interrupted dataset in --out.
    #[arg(long)]
    resume: bool,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
    /// Test knob: stop with an error after this many committed batches, as if killed.
    #[arg(long, hide = true)]
    stop_after_batches: Option<usize>,
}

/// The dataset's progress bar on stderr with rate and ETA, in samples; hidden with --quiet or when
/// stdout is not a terminal. Notes go to stderr unless --quiet.
struct Bar {
    quiet: bool,
    bar: Mutex<Option<indicatif::ProgressBar>>,
}

impl DatasetProgress for Bar {
    fn start(&self, total: usize, done: usize) {
        let bar = crate::progress::bar(
            Some(total),
            "dataset [{bar:30}] {pos}/{len} samples, {per_sec}, ETA {eta} ({msg})",
            self.quiet,
        );
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.reset_eta();
        *self.bar.lock().unwrap() = Some(bar);
    }
    fn message(&self, message: &str) {
        if let Some(b) = &*self.bar.lock().unwrap() {
            b.set_message(message.to_string());
        }
    }
    fn position(&self, done: usize) {
        if let Some(b) = &*self.bar.lock().unwrap() {
            b.set_position(done as u64);
        }
    }
    fn finish(&self, ok: bool) {
        if let Some(b) = self.bar.lock().unwrap().take() {
            if ok {
                b.finish_and_clear();
            } else {
                b.abandon();
            }
        }
    }
    fn note(&self, message: &str) {
        if message.starts_with("warning") || !self.quiet {
            eprintln!("simrun: {message}");
        }
    }
}

pub fn run(a: DatasetArgs) -> Result<()> {
    let t0 = Instant::now();
    let recipe = Recipe {
        out: a.out.clone(),
        train: a.train,
        val: a.val,
        test: a.test,
        every: a.every,
        max_per_flight: a.max_per_flight,
        seed: a.seed,
        threads: a.threads,
        resume: a.resume,
        stop_after_batches: a.stop_after_batches,
    };
    let bar = Bar {
        quiet: a.quiet,
        bar: Mutex::new(None),
    };
    let g = simrun_experiment::dataset::generate(&recipe, &bar)?;
    print_summary(&g.manifest, &a.out, g.flown, t0);
    Ok(())
}

fn print_summary(m: &Manifest, out: &std::path::Path, flown: usize, t0: Instant) {
    let mut flights: BTreeMap<(&str, Split), BTreeSet<usize>> = BTreeMap::new();
    for s in &m.samples {
        flights
            .entry((s.map.as_str(), s.split))
            .or_default()
            .insert(s.flight);
    }
    let counts = m.counts_by_map();
    println!("{:<13} {:<23}   flights", "", "samples");
    println!(
        "{:<13} {:>7} {:>7} {:>7}   {:>7} {:>7} {:>7}",
        "map", "train", "val", "test", "train", "val", "test"
    );
    let n = |map: &str, s: Split| flights.get(&(map, s)).map_or(0, |f| f.len());
    let mut total_flights = 0;
    for map in &m.maps {
        let c = counts.get(map).copied().unwrap_or_default();
        let f = Split::ALL.map(|s| n(map, s));
        total_flights += f.iter().sum::<usize>();
        println!(
            "{:<13} {:>7} {:>7} {:>7}   {:>7} {:>7} {:>7}",
            map, c.train, c.val, c.test, f[0], f[1], f[2]
        );
    }
    let c = m.counts();
    let f = Split::ALL.map(|s| {
        flights
            .iter()
            .filter(|(k, _)| k.1 == s)
            .map(|(_, v)| v.len())
            .sum::<usize>()
    });
    println!(
        "{:<13} {:>7} {:>7} {:>7}   {:>7} {:>7} {:>7}",
        "total", c.train, c.val, c.test, f[0], f[1], f[2]
    );
    let bytes: u64 = m
        .samples
        .iter()
        .flat_map(|s| Image::ALL.map(|i| s.path(out, i)))
        .chain([out.join(simrun_dataset::MANIFEST)])
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|md| md.len())
        .sum();
    let decided: usize = m.flights_decided.values().sum();
    println!(
        "{} samples from {total_flights} flights (flights decided: {decided}; flown by this run: {flown}), {:.1} MB, in {}",
        m.samples.len(),
        bytes as f64 / 1e6,
        out.display()
    );
    println!("wall time {:.1} s", t0.elapsed().as_secs_f64());
}
