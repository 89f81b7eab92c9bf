//! Dataset generation (`simrun dataset`): fly the drone through the maps and record training samples
//! (previous RGB, RGB, planar depth) into a dataset directory (format: the `simrun-dataset` crate).
//!
//! Who flies: by default the ideal camera (`depth255`) under the paper's max-sum planner on the
//! dataset suite ([`dataset_suite`]), the recording the committed weights were trained on. A caller
//! may hand [`generate`] any other run as a [`Flying`]: suite and protocol, settings, and the method
//! that flies, resolved from its own run description (the `simrun` command line resolves a
//! `RunSpec`: this crate knows no suites of runs, so the description stays opaque here and is only
//! stored in the manifest and compared on resume). Whatever flies, the label of a sample is the
//! ideal camera's true depth of that tick.
//!
//! Takeover ([`Flying::takeover`], see [`TakeoverRule`]): while a method other than the ideal camera
//! flies, the ideal camera flies in its place whenever the true clearance ahead falls below the
//! protocol's stopping distance, and hands back once it is clear again, so a bad method's flight
//! goes on past where it would have crashed and records the views it would never have reached.
//! It also takes over for [`STALL_SECONDS`] when the method has flown the drone nowhere for that
//! long (a method reading everything too near hovers rather than crashes). Each sample says
//! whether its tick was taken over.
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
use glam::Vec3;
use simrun_camera::{CameraPose, CpuRenderer, Frame, Intrinsics, Renderer};
use simrun_dataset::{
    EncodedSample, FlightEnd, Manifest, Pose, SampleInfo, Split, SplitCounts, TakeoverStart, Writer,
};
use simrun_harness::{
    FlightRecord, Hooks, MAPS, Observer, ObserverError, Route, Runner, Settings, Stop, Stopped,
    Suite,
};
use simrun_methods::{DepthMethod, FlowField, MethodError, RawOutput};
use simrun_physics::DroneState;
use simrun_planner::Decision;
use std::cell::Cell;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The ideal camera: what flies the default recording, and what takes over.
pub const IDEAL: &str = "depth255";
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
    /// Route and world seed (not an evaluation suite's: training routes must not be the evaluation
    /// routes). The command line takes it as its run's `--seed` (default 4242).
    #[cfg_attr(feature = "cli", arg(skip = DEFAULT_SEED))]
    pub seed: u64,
    /// Worker threads (default: all cores). The dataset does not depend on it.
    #[cfg_attr(feature = "cli", arg(long))]
    pub threads: Option<usize>,
    /// Continue an interrupted dataset in --out.
    #[cfg_attr(feature = "cli", arg(long))]
    pub resume: bool,
}

/// The routes' seed of a dataset unless told another: no evaluation suite's.
pub const DEFAULT_SEED: u64 = 4242;

/// The suite the default recording flies (the seed is the recipe's; its flight count is not used:
/// flights are flown until the quotas are full). Its settings stay those the committed weights'
/// dataset was recorded with (the drone under a 3 m ceiling, crowns colliding, each world's altitude
/// range), whatever the paper suite's settings are, so the samples are the same as before those
/// settings existed.
pub fn dataset_suite() -> Suite {
    Suite {
        name: "dataset".into(),
        seed: DEFAULT_SEED,
        flights: 0,
        altitude_mode: simrun_harness::AltitudeMode::Ceiling,
        canopy: true,
        altitude: None,
        ..Suite::paper()
    }
}

/// Who flies a dataset's flights, resolved by the caller from its run description: the suite (its
/// routes use the recipe's seed), the flight settings (planner rule, depth units, latency), the
/// maps, and the method.
#[derive(Clone)]
pub struct Flying {
    pub suite: Suite,
    pub settings: Settings,
    pub maps: Vec<String>,
    /// The method's name (the manifest's `method`).
    pub method: String,
    /// Makes the method of each worker (a learned method's weights loaded once).
    pub factory: simrun_methods::Factory,
    /// The run description as the caller states it, stored in the manifest (`run`) and compared on
    /// resume; `None` for the default recording (manifests without one read as it).
    pub run: Option<serde_json::Value>,
    /// The ideal camera takes over near obstacles ([`TakeoverRule`]).
    pub takeover: bool,
}

impl Flying {
    /// The default recording: the ideal camera under the paper's max-sum planner on
    /// [`dataset_suite`], every map, default settings.
    pub fn ideal() -> Result<Flying> {
        Ok(Flying {
            suite: dataset_suite(),
            settings: Settings::default(),
            maps: MAPS.iter().map(|m| m.to_string()).collect(),
            method: IDEAL.into(),
            factory: simrun_methods::factory(IDEAL, None)?.0,
            run: None,
            takeover: false,
        })
    }
}

/// When the ideal camera takes over from the method that flies (with [`Flying::takeover`]).
///
/// The true clearance ahead, `ahead`, is measured each control tick before the method sees the
/// frame, on the rendered true planar depth and the camera's pose: the nearest forward distance
/// (along the camera's heading made level) of any pixel whose point lies in the corridor the drone
/// sweeps flying straight ahead, a box `radius + margin` to either side and `half_height +
/// vertical_margin` above and below the camera (the clearance and primitives rules' constants,
/// `simrun_harness::step::{clearance_constants, primitives_constants}`; the ground is below it at
/// the routes' altitudes). Nothing in it: infinitely far.
///
/// The ideal camera takes over when `ahead < engage`, with `engage` the distance the clearance rule
/// requires to fly at the suite's cruise speed: the stopping distance at that speed (reaction time,
/// then braking at the attitude limit) plus the radius and margin (`Clearance::required`). It hands
/// back once `ahead >= RELEASE * engage` (hysteresis: twice the distance, so it does not hand back
/// while the obstacle that made it take over is still in the corridor at the edge of the threshold).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TakeoverRule {
    /// Take over below this true clearance ahead (m).
    pub engage: f32,
    /// Hand back at or beyond this true clearance ahead (m).
    pub release: f32,
    /// The corridor's half-width (m).
    pub half_width: f32,
    /// The corridor's half-height (m).
    pub half_height: f32,
}

/// A method that reads everything too near flies nowhere: under the primitives rule it hovers at
/// the start until the flight times out, never nearing an obstacle, so the clearance alone would
/// never take over and its dataset would hold nothing but the first view. So the ideal camera also
/// takes over when the drone, flown by the method, has moved less than [`STALL_METRES`] in the
/// last [`STALL_SECONDS`], and flies for [`STALL_SECONDS`] before handing back (the method then
/// meets the next view of the route, not the first one again).
pub const STALL_SECONDS: f64 = 2.0;
/// See [`STALL_SECONDS`].
pub const STALL_METRES: f32 = 0.5;

/// The stall half of the takeover ([`STALL_SECONDS`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stall {
    /// Where and when the drone last was while the method flew, and has not moved away from since.
    anchor: Option<(f64, Vec3)>,
    /// The ideal camera flies until this sim time.
    until: f64,
}

impl Stall {
    /// Whether the ideal camera flies the tick at `time` with the drone at `position` because the
    /// method stalled.
    pub fn next(&mut self, time: f64, position: Vec3) -> bool {
        if time < self.until {
            return true;
        }
        match self.anchor {
            Some((t0, p0)) if position.distance(p0) < STALL_METRES => {
                if time - t0 >= STALL_SECONDS {
                    self.until = time + STALL_SECONDS;
                    self.anchor = None;
                    return true;
                }
                false
            }
            _ => {
                self.anchor = Some((time, position));
                false
            }
        }
    }

    /// The method did not fly this tick for another reason (the clearance): the stall clock starts
    /// again once it flies.
    pub fn reset(&mut self) {
        *self = Stall::default();
    }
}

/// [`TakeoverRule::release`] as a multiple of [`TakeoverRule::engage`].
pub const RELEASE: f32 = 2.0;

impl TakeoverRule {
    /// The rule of a flight with `settings` at `suite`'s cruise speed.
    pub fn new(settings: &Settings, suite: &Suite) -> TakeoverRule {
        let c = simrun_harness::step::clearance_constants(settings);
        let p = simrun_harness::step::primitives_constants(settings);
        let engage = c.required(suite.cruise_speed);
        TakeoverRule {
            engage,
            release: RELEASE * engage,
            half_width: c.radius + c.margin,
            half_height: p.half_height + p.vertical_margin,
        }
    }

    /// Whether the ideal camera flies next, `taken` being whether it flew the last tick.
    pub fn next(&self, taken: bool, ahead: f32) -> bool {
        if taken {
            ahead < self.release
        } else {
            ahead < self.engage
        }
    }

    /// The true clearance ahead of the camera at `pose` in the true planar depth `depth` (see the
    /// type's doc), in metres; infinite when the corridor is empty.
    pub fn ahead(&self, k: &Intrinsics, pose: &CameraPose, depth: &[f32]) -> f32 {
        let fwd = (pose.rotation * Vec3::X)
            .truncate()
            .normalize_or(glam::Vec2::X);
        let left = glam::Vec2::new(-fwd.y, fwd.x);
        let mut best = f32::INFINITY;
        for (i, &z) in depth.iter().enumerate() {
            if !z.is_finite() || z <= 0.0 {
                continue;
            }
            let (u, v) = ((i % k.width) as f32 + 0.5, (i / k.width) as f32 + 0.5);
            let p = pose.rotation * (k.ray(u, v) * z);
            let f = p.truncate().dot(fwd);
            if f > 0.0
                && f < best
                && p.truncate().dot(left).abs() <= self.half_width
                && p.z.abs() <= self.half_height
            {
                best = f;
            }
        }
        best
    }
}

thread_local! {
    /// Whether the ideal camera flies this tick: set by the flight's [`Collector`] (an observer,
    /// which sees the pose and the true depth before the pilot acts) and read by the [`Takeover`]
    /// method of the same worker thread (a flight runs on one thread, its observer and method with
    /// it).
    static TAKEN: Cell<bool> = const { Cell::new(false) };
}

/// The method that flies under takeover: the run's method, replaced by the ideal camera on the ticks
/// its flight's [`Collector`] says are taken over. The method estimates every tick all the same, so
/// its per-flight state (a flow method's previous frame) goes on as if it had flown throughout.
pub struct Takeover {
    method: Box<dyn DepthMethod>,
    ideal: Box<dyn DepthMethod>,
    /// The ideal camera made the last estimate.
    flew_ideal: bool,
}

impl Takeover {
    pub fn new(method: Box<dyn DepthMethod>, ideal: Box<dyn DepthMethod>) -> Takeover {
        Takeover {
            method,
            ideal,
            flew_ideal: false,
        }
    }
}

impl DepthMethod for Takeover {
    fn name(&self) -> &str {
        self.method.name()
    }
    fn needs_rgb(&self) -> bool {
        self.method.needs_rgb() || self.ideal.needs_rgb()
    }
    fn needs_previous(&self) -> bool {
        self.method.needs_previous()
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        self.method.estimate(frame, out)?;
        self.flew_ideal = TAKEN.with(Cell::get);
        if self.flew_ideal {
            self.ideal.estimate(frame, out)?;
        }
        Ok(())
    }
    fn flow(&self) -> Option<&FlowField> {
        self.method.flow()
    }
    fn begin_flight(&mut self, seed: u64) {
        self.method.begin_flight(seed);
        self.ideal.begin_flight(seed);
        self.flew_ideal = false;
    }
    fn flies_straight(&self) -> bool {
        if self.flew_ideal {
            self.ideal.flies_straight()
        } else {
            self.method.flies_straight()
        }
    }
    fn raw_output(&self) -> Option<RawOutput<'_>> {
        self.method.raw_output()
    }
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
    taken_over: bool,
    files: EncodedSample,
}

/// Samples of each finished flight of a batch, and how it ended, by flight index.
type Sink = Arc<Mutex<BTreeMap<usize, Result<(Vec<Captured>, FlightEnd), String>>>>;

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
    /// With takeover: its rule, the camera, and whether the ideal camera flies this tick.
    takeover: Option<(TakeoverRule, Intrinsics)>,
    taken: bool,
    /// The clearance took over the last tick (its hysteresis).
    near: bool,
    stall: Stall,
    taken_ticks: usize,
    /// Each takeover's start.
    starts: Vec<TakeoverStart>,
}

impl Observer for Collector {
    fn before(&mut self, state: &DroneState, pose: &CameraPose, frame: &Frame) {
        if let Some((rule, k)) = &self.takeover {
            self.near = rule.next(self.near, rule.ahead(k, pose, &frame.depth));
            let stalled = if self.near {
                self.stall.reset();
                false
            } else {
                self.stall.next(state.time, state.position)
            };
            let taken = self.near || stalled;
            if taken && !self.taken {
                self.starts.push(TakeoverStart {
                    time: state.time,
                    cause: if self.near { "near" } else { "stall" }.into(),
                });
            }
            self.taken = taken;
            self.taken_ticks += usize::from(self.taken);
            TAKEN.with(|t| t.set(self.taken));
        }
    }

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
                    taken_over: self.taken,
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

    fn finish(&mut self, record: &FlightRecord) -> Result<(), ObserverError> {
        TAKEN.with(|t| t.set(false));
        let end = FlightEnd {
            outcome: serde_json::to_value(record.outcome)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_else(|| format!("{:?}", record.outcome)),
            time: record.time,
            taken_over_ticks: self.taken_ticks,
            takeovers: std::mem::take(&mut self.starts),
        };
        let result = match self.error.take() {
            Some(e) => Err(e),
            None => Ok((std::mem::take(&mut self.samples), end)),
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

/// Record the dataset of `a` flown as `flying` says (or continue it with `resume`; a dataset begun
/// under another run is refused, naming the difference). Once `stop` is asked, the batch being
/// flown finishes and is committed, and no other begins: the error is a [`Stopped`] counting the
/// committed samples, which `resume` continues from.
pub fn generate(
    a: &Recipe,
    flying: &Flying,
    progress: &dyn DatasetProgress,
    stop: &Stop,
) -> Result<Generated> {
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
    if flying.takeover && flying.method == IDEAL {
        bail!("--takeover: the method that flies is the ideal camera ({IDEAL}) already");
    }
    // The suite fixes routes and worlds by (seed, map, index); its flight count is not used: flights
    // are flown in batches until the quotas are full.
    let suite = Suite {
        seed: a.seed,
        flights: 0,
        ..flying.suite.clone()
    };
    let settings = flying.settings.clone();
    let maps = flying
        .maps
        .iter()
        .map(|m| {
            Ok((
                m.to_string(),
                simrun_maps::load(m, None).with_context(|| format!("map `{m}`"))?,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    if maps.is_empty() {
        bail!("no map to fly");
    }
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
    let mut recipe = Manifest::new(
        settings.camera_width,
        settings.camera_height,
        settings.camera_hfov_deg,
        a.seed,
        a.every,
        a.max_per_flight,
        requested,
        maps.iter().map(|(m, _)| m.clone()).collect(),
        &flying.method,
        simrun_revision::GIT_REVISION,
        &format!("simrun {}", env!("CARGO_PKG_VERSION")),
        provenance,
    );
    recipe.run = flying.run.clone();
    recipe.takeover = flying.takeover;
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
    let make_method: simrun_methods::Factory = if flying.takeover {
        let (method, ideal) = (
            flying.factory.clone(),
            simrun_methods::factory_in(IDEAL, None, settings.depth_units)?.0,
        );
        Arc::new(move || Ok(Box::new(Takeover::new(method()?, ideal()?)) as Box<dyn DepthMethod>))
    } else {
        flying.factory.clone()
    };
    let rule = flying
        .takeover
        .then(|| TakeoverRule::new(&settings, &suite));
    let k = Intrinsics::from_hfov(
        settings.camera_width,
        settings.camera_height,
        settings.camera_hfov_deg,
    );
    // The flights' ends are recorded for runs other than the default recording (whose manifest
    // stays as it was before they were).
    let record_ends = flying.run.is_some();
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
        let mut flown_ahead: BTreeMap<usize, (Vec<Captured>, FlightEnd)> = BTreeMap::new();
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
                flown_ahead.get(&i).map(|c| c.0.len())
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
                    takeover: rule.map(|r| (r, k)),
                    taken: false,
                    near: false,
                    stall: Stall::default(),
                    taken_ticks: 0,
                    starts: Vec::new(),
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
                let Ok(caps) = caps else { continue };
                seen_flights += 1;
                seen_samples += caps.0.len();
                flown_ahead.insert(i, caps);
            }

            // Take flights in index order as far as they have been flown; flights of full splits are
            // passed over.
            let mut decided = next;
            while left.total() > 0 {
                let split = split_of(decided);
                if left.get(split) > 0 {
                    let Some((caps, end)) = flown_ahead.remove(&decided) else {
                        break;
                    };
                    let take = left.get(split).min(caps.len());
                    if record_ends && take > 0 {
                        writer.set_flight_end(map, decided, end);
                    }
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
                            taken_over: c.taken_over,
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
    if m.takeover || m.run.is_some() {
        let taken = m.samples.iter().filter(|s| s.taken_over).count();
        let mut ends: BTreeMap<&str, usize> = BTreeMap::new();
        for e in m.flight_ends.values().flat_map(|f| f.values()) {
            *ends.entry(e.outcome.as_str()).or_default() += 1;
        }
        let ends: Vec<String> = ends.iter().map(|(o, n)| format!("{n} {o}")).collect();
        let taken = if m.takeover {
            format!(" with takeover ({taken} samples taken over by {IDEAL})")
        } else {
            String::new()
        };
        let _ = writeln!(
            t,
            "flown by {}{taken}; flights ended: {}",
            m.method,
            if ends.is_empty() {
                "-".into()
            } else {
                ends.join(", ")
            }
        );
    }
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

    /// The corridor ahead sees a wall straight ahead, not the ground below nor a wall beside it, and
    /// the ideal camera holds on until the clearance is twice the threshold.
    #[test]
    fn takeover_measures_the_corridor_ahead_and_hands_back_with_hysteresis() {
        let settings = Settings::default();
        let rule = TakeoverRule::new(&settings, &dataset_suite());
        assert!(rule.engage > rule.half_width && rule.release == RELEASE * rule.engage);
        let k = Intrinsics::from_hfov(64, 64, 90.0);
        let pose = CameraPose {
            position: Vec3::new(0.0, 0.0, 3.0),
            rotation: glam::Quat::IDENTITY,
        };
        // Planar depth of a wall x = d, of the ground 3 m below, of a wall y = 5 m to the left.
        let frame = |f: &dyn Fn(Vec3) -> f32| -> Vec<f32> {
            (0..64 * 64)
                .map(|i| f(k.ray((i % 64) as f32 + 0.5, (i / 64) as f32 + 0.5)))
                .collect()
        };
        let wall = frame(&|_| 4.0);
        assert!((rule.ahead(&k, &pose, &wall) - 4.0).abs() < 1e-4);
        let ground = frame(&|r| if r.z < 0.0 { 3.0 / -r.z } else { f32::INFINITY });
        assert_eq!(rule.ahead(&k, &pose, &ground), f32::INFINITY);
        let beside = frame(&|r| if r.y > 0.0 { 5.0 / r.y } else { f32::INFINITY });
        assert_eq!(rule.ahead(&k, &pose, &beside), f32::INFINITY);
        // Turned 90 degrees left, the wall beside is ahead.
        let turned = CameraPose {
            rotation: glam::Quat::from_rotation_z(std::f32::consts::FRAC_PI_2),
            ..pose
        };
        let ahead = rule.ahead(&k, &turned, &frame(&|_| 5.0));
        assert!((ahead - 5.0).abs() < 1e-3, "{ahead}");
        let (e, r) = (rule.engage, rule.release);
        assert!(!rule.next(false, e + 0.01) && rule.next(false, e - 0.01));
        assert!(rule.next(true, e + 0.01) && rule.next(true, r - 0.01));
        assert!(!rule.next(true, r));
    }

    /// A hovering drone is taken over after STALL_SECONDS for STALL_SECONDS, then the method flies
    /// again; a drone that moves is never taken over; a reset restarts the clock.
    #[test]
    fn a_stalled_method_is_taken_over_for_a_while_and_a_moving_one_never() {
        let tick = 0.1;
        let mut s = Stall::default();
        let hover: Vec<bool> = (0..60)
            .map(|i| s.next(i as f64 * tick, Vec3::new(0.01 * (i % 2) as f32, 0.0, 2.0)))
            .collect();
        let first = hover.iter().position(|&t| t).unwrap();
        assert!(
            (first as f64 * tick - STALL_SECONDS).abs() < 1e-9,
            "{first}"
        );
        let held = hover[first..].iter().take_while(|&&t| t).count();
        assert_eq!(held as f64 * tick, STALL_SECONDS);
        assert!(!hover[first + held]);
        let mut s = Stall::default();
        assert!((0..100).all(|i| !s.next(i as f64 * tick, Vec3::new(0.5 * i as f32, 0.0, 2.0))));
        let mut s = Stall::default();
        for i in 0..19 {
            assert!(!s.next(i as f64 * tick, Vec3::ZERO));
        }
        s.reset();
        assert!(!s.next(1.9, Vec3::ZERO) && !s.next(2.0, Vec3::ZERO));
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
