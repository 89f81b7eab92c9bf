//! Dataset generation (`simrun dataset`): fly the drone through all four maps with the ideal camera (`depth255`) and record
//! training samples (previous RGB, RGB, planar depth) into a dataset directory (format: the
//! `simrun-dataset` crate).
//!
//! What is recorded: flight `i` of a map belongs to split `val` when `i % 10 == 8`, `test` when
//! `i % 10 == 9`, else `train`, so no flight has frames in two splits. Each split's count is shared
//! equally by the maps (`count / 4`; the remainder goes to the maps at positions `(m + s) % 4 <
//! count % 4` for split number `s`: train 0, val 1, test 2). A flight gives a sample every `--every`
//! control ticks (ticks `every, 2 every, ...`; tick 0 has no previous frame), at most
//! `--max-per-flight`. Flights are taken in index order until the map's quotas are full (the last
//! flight of a split may give only some of its samples, its first ones; flights of a full split are
//! passed over), so the dataset is a function of the recipe alone. To use the threads, the flights a
//! map is expected to need are flown ahead in parallel batches (at least one flight per thread, at most
//! four), and only what the in-order rule takes is kept: the dataset does not depend on the thread
//! count or the batches. The manifest is committed after every batch, which makes `--resume` continue
//! where a killed run stopped and end with the same bytes; a stop asked (Ctrl-C) ends the recording
//! after the batch in flight is committed.

use anyhow::{Context, Result, bail};
use simrun_camera::{CameraPose, CpuRenderer, Frame, Renderer};
use simrun_dataset::{EncodedSample, Manifest, Pose, SampleInfo, Split, SplitCounts, Writer};
use simrun_harness::{
    FlightRecord, Hooks, MAPS, Observer, ObserverError, Route, Runner, Settings, Stop, Stopped,
    Suite,
};
use simrun_physics::DroneState;
use simrun_planner::Decision;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The method that flies the drone while recording.
const METHOD: &str = "depth255";
/// Give up on a map after this many flights (a recipe that yields no samples).
const MAX_FLIGHTS: usize = 100_000;

/// What to record: the dataset's recipe (the manifest stores it) and how to run. With the `cli`
/// feature it is also `simrun dataset`'s arguments (the doc comments are their help).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct Recipe {
    /// Dataset directory (created; must be empty unless --resume).
    #[cfg_attr(feature = "cli", arg(long))]
    pub out: PathBuf,
    /// Training samples (shared equally by the four maps).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 9000))]
    pub train: usize,
    /// Validation samples.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1000))]
    pub val: usize,
    /// Test samples.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1000))]
    pub test: usize,
    /// A sample every this many control ticks (10 Hz).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 5))]
    pub every: usize,
    /// At most this many samples from one flight. The default, 80 (40 s at --every 5), takes whole
    /// flights (the longest last about 38 s); the committed 2-epoch weights were trained on 40 (the
    /// first 20 s of each flight).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 80))]
    pub max_per_flight: usize,
    /// Route and world seed (not the paper suite's 2023 or the ci suite's 7: training routes must
    /// not be the evaluation routes).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 4242))]
    pub seed: u64,
    /// Worker threads (default: all cores). The dataset does not depend on it.
    #[cfg_attr(feature = "cli", arg(long))]
    pub threads: Option<usize>,
    /// Continue an interrupted dataset in --out.
    #[cfg_attr(feature = "cli", arg(long))]
    pub resume: bool,
}

/// How dataset generation shows its progress (the command line draws a bar).
pub trait DatasetProgress: Sync {
    /// Generation starts with `done` of `total` samples present.
    fn start(&self, _total: usize, _done: usize) {}
    /// What is being flown now.
    fn message(&self, _message: &str) {}
    /// `done` samples are in the dataset.
    fn position(&self, _done: usize) {}
    /// Generation has ended (`ok`: complete).
    fn finish(&self, _ok: bool) {}
    /// Something the user should read (a warning, resuming).
    fn note(&self, _message: &str) {}
}

/// What [`generate`] made.
#[derive(Clone, Debug)]
pub struct Generated {
    pub manifest: Manifest,
    /// Flights this call flew.
    pub flown: usize,
    /// The dataset was complete already: nothing was flown.
    pub already_complete: bool,
}

/// The split of flight `i` (of any map).
pub fn split_of(i: usize) -> Split {
    match i % 10 {
        8 => Split::Val,
        9 => Split::Test,
        _ => Split::Train,
    }
}

/// Samples map number `m` of `maps` contributes to each split.
fn quotas(requested: &SplitCounts, m: usize, maps: usize) -> SplitCounts {
    let mut q = SplitCounts::default();
    for (s, split) in Split::ALL.into_iter().enumerate() {
        let n = requested.get(split);
        *q.get_mut(split) = n / maps + usize::from((m + s) % maps < n % maps);
    }
    q
}

fn pose_of(p: &CameraPose) -> Pose {
    Pose {
        position: p.position.to_array(),
        rotation: p.rotation.to_array(),
    }
}

/// One recorded sample, encoded, before it is accepted.
struct Captured {
    tick: usize,
    time: f64,
    pose: Pose,
    prev_pose: Pose,
    files: EncodedSample,
}

/// Samples of each finished flight of a batch, by flight index.
type Sink = Arc<Mutex<BTreeMap<usize, Result<Vec<Captured>, String>>>>;

/// Observer that keeps the frames of every `every`-th control tick with the frame before it, PNG-encoded
/// (in the worker thread).
struct Collector {
    index: usize,
    every: usize,
    max: usize,
    tick: usize,
    prev: Vec<u8>,
    prev_pose: Pose,
    prev_tick: Option<usize>,
    samples: Vec<Captured>,
    error: Option<String>,
    sink: Sink,
}

impl Observer for Collector {
    fn tick(
        &mut self,
        state: &DroneState,
        pose: &CameraPose,
        frame: &Frame,
        _estimate: &[f32],
        _decision: &Decision,
    ) -> Result<(), ObserverError> {
        let t = self.tick;
        self.tick += 1;
        if self.error.is_some() || self.samples.len() >= self.max {
            return Ok(());
        }
        if !frame.has_rgb {
            self.error = Some("the renderer gave no colour frame".into());
            return Ok(());
        }
        let p = pose_of(pose);
        if t > 0 && t.is_multiple_of(self.every) && self.prev_tick == Some(t - 1) {
            match EncodedSample::encode(
                frame.width,
                frame.height,
                &self.prev,
                &frame.rgb,
                &frame.depth,
            ) {
                Ok(files) => self.samples.push(Captured {
                    tick: t,
                    time: state.time,
                    pose: p,
                    prev_pose: self.prev_pose,
                    files,
                }),
                Err(e) => {
                    self.error = Some(e.to_string());
                    return Ok(());
                }
            }
        }
        // Keep this frame only when the next tick is a sample tick.
        if (t + 1).is_multiple_of(self.every) {
            self.prev.clear();
            self.prev.extend_from_slice(&frame.rgb);
            self.prev_pose = p;
            self.prev_tick = Some(t);
        }
        Ok(())
    }

    fn finish(&mut self, _record: &FlightRecord) -> Result<(), ObserverError> {
        let result = match self.error.take() {
            Some(e) => Err(e),
            None => Ok(std::mem::take(&mut self.samples)),
        };
        self.sink.lock().unwrap().insert(self.index, result);
        Ok(())
    }

    fn wants_rgb(&self) -> bool {
        true
    }

    /// A flight ends once it has given its samples: the rest would be flown for nothing.
    fn done(&self) -> bool {
        self.samples.len() >= self.max || self.error.is_some()
    }
}

/// The flights to fly next, in index order from `next`: those the splits' remaining quotas `left` are
/// expected to need (`per_flight` samples each; `flown(i)` gives the samples of a flight flown
/// already, which is not flown again), passing over full splits; then, while the batch has fewer than
/// `threads` flights, more of unfinished splits; at most `4 * threads`.
fn plan_batch(
    next: usize,
    left: &SplitCounts,
    per_flight: f64,
    threads: usize,
    flown: impl Fn(usize) -> Option<usize>,
) -> Vec<usize> {
    let pos = |s: Split| Split::ALL.iter().position(|&x| x == s).unwrap_or(0);
    let mut expect = Split::ALL.map(|s| left.get(s) as f64);
    let mut batch = Vec::new();
    for i in next..next.saturating_add(10 * MAX_FLIGHTS) {
        let split = split_of(i);
        if left.get(split) == 0 {
            continue;
        }
        let met = expect.iter().all(|&e| e <= 0.0);
        if met && batch.len() >= threads {
            break;
        }
        if expect[pos(split)] > 0.0 || batch.len() < threads {
            match flown(i) {
                Some(n) => expect[pos(split)] -= n as f64,
                None => {
                    batch.push(i);
                    expect[pos(split)] -= per_flight;
                }
            }
        }
        if batch.len() >= 4 * threads {
            break;
        }
    }
    batch
}

/// Record the dataset of `a` (or continue it with `resume`). Once `stop` is asked, the batch being
/// flown finishes and is committed, and no other begins: the error is a [`Stopped`] counting the
/// committed samples, which `resume` continues from.
pub fn generate(a: &Recipe, progress: &dyn DatasetProgress, stop: &Stop) -> Result<Generated> {
    if a.every == 0 {
        bail!("--every must be at least 1");
    }
    if a.max_per_flight == 0 {
        bail!("--max-per-flight must be at least 1");
    }
    if [2023, 7].contains(&a.seed) {
        progress.note(&format!(
            "warning: seed {} is an evaluation suite's (paper 2023, ci 7): the training flights \
             are then the flights the methods are evaluated on",
            a.seed
        ));
    }
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    // The suite fixes routes and worlds by (seed, map, index); its flight count is not used: flights
    // are flown in batches until the quotas are full.
    // The flying settings stay those the committed weights' dataset was recorded with (the drone
    // under a 3 m ceiling, crowns colliding, each world's altitude range), whatever the paper suite's
    // settings are: the samples are the same as before those settings existed.
    let suite = Suite {
        name: "dataset".into(),
        seed: a.seed,
        flights: 0,
        altitude_mode: simrun_harness::AltitudeMode::Ceiling,
        canopy: true,
        altitude: None,
        ..Suite::paper()
    };
    let settings = Settings::default();
    let maps = MAPS
        .iter()
        .map(|m| Ok((m.to_string(), simrun_maps::load(m, None)?)))
        .collect::<Result<Vec<_>>>()?;
    let requested = SplitCounts {
        train: a.train,
        val: a.val,
        test: a.test,
    };
    let provenance = serde_json::json!({
        "suite": suite,
        "settings": settings,
        "splits": "flight index % 10: 8 val, 9 test, else train",
        "quotas": "per map count / 4; remainder to map m of split s (train 0, val 1, test 2) when (m + s) % 4 < count % 4",
    });
    let recipe = Manifest::new(
        settings.camera_width,
        settings.camera_height,
        settings.camera_hfov_deg,
        a.seed,
        a.every,
        a.max_per_flight,
        requested,
        maps.iter().map(|(m, _)| m.clone()).collect(),
        METHOD,
        simrun_revision::GIT_REVISION,
        &format!("simrun {}", env!("CARGO_PKG_VERSION")),
        provenance,
    );
    let mut writer = if a.resume {
        Writer::resume(&a.out, recipe)?
    } else {
        Writer::create(&a.out, recipe)?
    };
    let had = writer.manifest().samples.len();
    if a.resume && writer.manifest().git_revision != simrun_revision::GIT_REVISION {
        progress.note(&format!(
            "warning: {} was begun by revision {}, this binary is {}",
            a.out.display(),
            writer.manifest().git_revision,
            simrun_revision::GIT_REVISION
        ));
    }
    if writer.manifest().complete {
        progress.note(&format!("{} is already complete", a.out.display()));
        return Ok(Generated {
            manifest: writer.manifest().clone(),
            flown: 0,
            already_complete: true,
        });
    }
    if had > 0 {
        progress.note(&format!("resuming {} with {had} samples", a.out.display()));
    }
    progress.start(requested.total(), had);
    let make_method = simrun_methods::factory(METHOD, None)?.0;
    let make_renderer = || -> Result<Box<dyn Renderer>, simrun_camera::RenderError> {
        Ok(Box::new(CpuRenderer::new()))
    };
    let mut flown = 0usize;
    for (mi, (map, cfg)) in maps.iter().enumerate() {
        let present = writer
            .manifest()
            .counts_by_map()
            .remove(map)
            .unwrap_or_default();
        let want = quotas(&requested, mi, maps.len());
        let mut left = SplitCounts::default();
        for s in Split::ALL {
            *left.get_mut(s) = want.get(s).saturating_sub(present.get(s));
        }
        let mut next = writer
            .manifest()
            .flights_decided
            .get(map)
            .copied()
            .unwrap_or(0);
        let (mut seen_flights, mut seen_samples) = (0usize, 0usize);
        // Flights flown but not decided yet (they come after a flight still to be flown).
        let mut flown_ahead: BTreeMap<usize, Vec<Captured>> = BTreeMap::new();
        while left.total() > 0 {
            // Every batch so far is committed: a stop ends here, and --resume goes on from here.
            if stop.asked() {
                progress.finish(false);
                return Err(Stopped {
                    kept: format!(
                        "{} of {} samples",
                        writer.manifest().samples.len(),
                        requested.total()
                    ),
                    path: Some(a.out.clone()),
                }
                .into());
            }
            if seen_flights >= 200 && seen_samples == 0 {
                bail!(
                    "map `{map}`: {seen_flights} flights gave no sample (--every {} too long for the flights?)",
                    a.every
                );
            }
            let per_flight = if seen_flights > 0 {
                seen_samples as f64 / seen_flights as f64
            } else {
                a.max_per_flight as f64 / 2.0
            }
            .clamp(1.0, a.max_per_flight as f64);
            let batch = plan_batch(next, &left, per_flight, threads, |i| {
                flown_ahead.get(&i).map(|c| c.len())
            });
            let (Some(&first), Some(&last)) = (batch.first(), batch.last()) else {
                bail!("map `{map}`: no flight to fly next (flight {next}; a bug)");
            };
            if last >= MAX_FLIGHTS {
                bail!("map `{map}`: the quotas are still not full after {MAX_FLIGHTS} flights");
            }

            let sink: Sink = Arc::default();
            let (every, max, to_sink) = (a.every, a.max_per_flight, sink.clone());
            let observer = move |_: &simrun_world::World, r: &Route| {
                Some(Box::new(Collector {
                    index: r.index,
                    every,
                    max,
                    tick: 0,
                    prev: Vec::new(),
                    prev_pose: Pose::default(),
                    prev_tick: None,
                    samples: Vec::new(),
                    error: None,
                    sink: to_sink.clone(),
                }) as Box<dyn Observer>)
            };
            let report = |done: usize, total: usize| {
                progress.message(&format!(
                    "{map}: flights from {first}, {done}/{total} of this batch"
                ));
            };
            let runner = Runner {
                suite: &suite,
                settings: &settings,
                threads,
                make_method: &*make_method,
                make_renderer: &make_renderer,
                hooks: Hooks {
                    progress: &report,
                    observer: &observer,
                    ..Hooks::none()
                },
                batch: None,
            };
            runner
                .run_flights(map, cfg, &batch)
                .map_err(|(e, _)| anyhow::Error::new(e))
                .with_context(|| {
                    format!(
                        "dataset stopped; {} keeps what was finished (rerun with --resume to continue)",
                        a.out.display()
                    )
                })?;
            flown += batch.len();
            let got = std::mem::take(&mut *sink.lock().unwrap());
            for &i in &batch {
                let caps = got
                    .get(&i)
                    .with_context(|| format!("map `{map}`, flight {i}: no samples came back"))?;
                if let Err(e) = caps {
                    bail!("map `{map}`, flight {i}: {e}");
                }
            }
            for (i, caps) in got {
                let caps = caps.unwrap_or_default();
                seen_flights += 1;
                seen_samples += caps.len();
                flown_ahead.insert(i, caps);
            }

            // Take flights in index order as far as they have been flown; flights of full splits are
            // passed over.
            let mut decided = next;
            while left.total() > 0 {
                let split = split_of(decided);
                if left.get(split) > 0 {
                    let Some(caps) = flown_ahead.remove(&decided) else {
                        break;
                    };
                    let take = left.get(split).min(caps.len());
                    for c in caps.into_iter().take(take) {
                        let info = SampleInfo {
                            index: 0,
                            split,
                            map: map.clone(),
                            flight: decided,
                            tick: c.tick,
                            time: c.time,
                            stem: SampleInfo::stem_for(map, decided, c.tick),
                            pose: c.pose,
                            prev_pose: c.prev_pose,
                        };
                        writer.add(info, &c.files)?;
                    }
                    *left.get_mut(split) -= take;
                }
                decided += 1;
            }
            writer.set_flights_decided(map, decided);
            writer.commit()?;
            next = decided;
            progress.position(writer.manifest().samples.len());
        }
        writer.set_flights_decided(map, next);
    }
    progress.finish(true);
    let manifest = writer.finish()?;
    Ok(Generated {
        manifest,
        flown,
        already_complete: false,
    })
}

/// What a dataset holds, as a table: samples and flights per map and split, and its size on disk.
pub fn summary(m: &Manifest, out: &std::path::Path, flown: usize) -> String {
    use simrun_dataset::Image;
    use std::collections::BTreeSet;
    use std::fmt::Write as _;
    let mut t = String::new();
    let mut flights: BTreeMap<(&str, Split), BTreeSet<usize>> = BTreeMap::new();
    for s in &m.samples {
        flights
            .entry((s.map.as_str(), s.split))
            .or_default()
            .insert(s.flight);
    }
    let counts = m.counts_by_map();
    let _ = writeln!(t, "{:<13} {:<23}   flights", "", "samples");
    let _ = writeln!(
        t,
        "{:<13} {:>7} {:>7} {:>7}   {:>7} {:>7} {:>7}",
        "map", "train", "val", "test", "train", "val", "test"
    );
    let n = |map: &str, s: Split| flights.get(&(map, s)).map_or(0, |f| f.len());
    let mut total_flights = 0;
    for map in &m.maps {
        let c = counts.get(map).copied().unwrap_or_default();
        let f = Split::ALL.map(|s| n(map, s));
        total_flights += f.iter().sum::<usize>();
        let _ = writeln!(
            t,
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
    let _ = writeln!(
        t,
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
    let _ = writeln!(
        t,
        "{} samples from {total_flights} flights (flights decided: {decided}; flown by this run: {flown}), {:.1} MB, in {}",
        m.samples.len(),
        bytes as f64 / 1e6,
        out.display()
    );
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotas_share_every_split_among_the_maps() {
        for (train, val, test) in [(9000, 1000, 1000), (8, 4, 4), (7, 3, 1), (0, 0, 2)] {
            let req = SplitCounts { train, val, test };
            let q: Vec<SplitCounts> = (0..4).map(|m| quotas(&req, m, 4)).collect();
            for s in Split::ALL {
                let per: Vec<usize> = q.iter().map(|c| c.get(s)).collect();
                assert_eq!(per.iter().sum::<usize>(), req.get(s), "{s} {per:?}");
                assert!(per.iter().max().unwrap() - per.iter().min().unwrap() <= 1);
            }
        }
    }

    #[test]
    fn batches_start_at_the_first_open_flight_and_pass_over_full_splits() {
        let left = SplitCounts {
            train: 0,
            val: 30,
            test: 0,
        };
        let b = plan_batch(3, &left, 10.0, 2, |_| None);
        assert_eq!(b, vec![8, 18, 28]);
        // Flown flights count with their samples and are not flown again.
        let b = plan_batch(3, &left, 10.0, 2, |i| (i == 8).then_some(25));
        assert_eq!(b, vec![18, 28]);
        let left = SplitCounts {
            train: 5,
            val: 0,
            test: 1,
        };
        let b = plan_batch(0, &left, 20.0, 4, |_| None);
        assert_eq!(b, vec![0, 1, 2, 3, 9]);
        assert_eq!(plan_batch(0, &left, 20.0, 1, |_| None), vec![0, 9]);
    }
}
