//! [`FlightRecorder`]: one MCAP file per flight, Foxglove well-known schemas in protobuf encoding.

use crate::RecordError;
use crate::colormap::depth_to_rgb_into;
use crate::schemas;
use foxglove::Encode;
use foxglove::messages::{
    ArrowPrimitive, CameraCalibration, Color, CubePrimitive, CylinderPrimitive, FrameTransform,
    ImageAnnotations, KeyValuePair, LinePrimitive, Point2, Point3, PointsAnnotation, Pose,
    PoseInFrame, Quaternion, RawImage, SceneEntity, SceneUpdate, SpherePrimitive, TextAnnotation,
    TextPrimitive, Timestamp, TriangleListPrimitive, Vector3, line_primitive, points_annotation,
};
use glam::{Mat3, Quat, Vec3};
use serde::Serialize;
use simrun_camera::{CameraPose, Frame, Intrinsics};
use simrun_physics::DroneState;
use simrun_planner::{Decision, SectionRect};
use simrun_world::{Kind, Shape, World};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Topic names written by [`FlightRecorder`]. The crate's README documents each one.
pub mod topics {
    /// `foxglove.RawImage` `rgb8`, frame `camera`: the camera's colour image (ticks where it was rendered).
    pub const RGB: &str = "/camera/rgb";
    /// `foxglove.RawImage` `rgb8`: ground-truth planar depth, turbo on a log scale (see [`crate::depth_to_rgb`]).
    pub const DEPTH: &str = "/camera/depth";
    /// `foxglove.RawImage` `32FC1`: ground-truth planar depth in metres (`inf` = sky); only with
    /// [`crate::RecordOptions::raw_depth`].
    pub const DEPTH_RAW: &str = "/camera/depth/raw";
    /// `foxglove.RawImage` `rgb8`: the depth method's estimate, same colour scale as [`DEPTH`].
    pub const ESTIMATE: &str = "/estimate/depth";
    /// `foxglove.RawImage` `32FC1`: the estimate's values (method units); only with `raw_depth`.
    pub const ESTIMATE_RAW: &str = "/estimate/depth/raw";
    /// `foxglove.RawImage` `rgb8`: optical flow as a colour wheel, when the method uses flow.
    pub const FLOW: &str = "/estimate/flow";
    /// `foxglove.ImageAnnotations`: the chosen section (rectangle), its centre and score.
    pub const ANNOTATIONS: &str = "/camera/annotations";
    /// `foxglove.CameraCalibration`: pinhole intrinsics of frame `camera` (first tick).
    pub const CALIBRATION: &str = "/camera/calibration";
    /// `foxglove.FrameTransform`: `world -> drone` and `drone -> camera`, every tick.
    pub const TF: &str = "/tf";
    /// `foxglove.PoseInFrame`: the drone's pose in `world`.
    pub const POSE: &str = "/drone/pose";
    /// `simrun.DroneState` (JSON): position, velocity, speed, yaw, body rates, rotor thrust.
    pub const STATE: &str = "/drone/state";
    /// `simrun.PlannerDecision` (JSON): row, col, u, v, score, centre, hover, section.
    pub const DECISION: &str = "/planner/decision";
    /// `foxglove.SceneUpdate`: the world's obstacles and the ground, once at the start.
    pub const SCENE_WORLD: &str = "/scene/world";
    /// `foxglove.SceneUpdate`: start and goal (at the start), the collision point (at the end).
    pub const SCENE_MARKERS: &str = "/scene/markers";
    /// `foxglove.SceneUpdate`: the path flown so far, a line strip.
    pub const SCENE_PATH: &str = "/scene/path";
    /// `foxglove.SceneUpdate`: the planner's chosen direction, an arrow in frame `drone`.
    pub const SCENE_DECISION: &str = "/scene/decision";
    /// `simrun.Outcome` (JSON): the flight's record, once at the end.
    pub const OUTCOME: &str = "/outcome";
}

/// Chunk compression.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Compression {
    Zstd,
    Lz4,
    None,
}

impl Compression {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "none",
        }
    }
}

/// How a recording is written. [`Default`] is what `simrun --record` uses.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordOptions {
    /// Chunk compression (default zstd).
    pub compression: Compression,
    /// Compression level (default 1: fast; zstd 1..=19, lz4 0..=16).
    pub compression_level: u32,
    /// Target uncompressed chunk size (bytes, default 4 MiB).
    pub chunk_size: u64,
    /// Horizontal field of view (degrees) for `/camera/calibration` and the decision arrow (default 90,
    /// the simulator's camera).
    pub hfov_deg: f32,
    /// Also write depth and estimate as `32FC1` (exact values; default off: colour-mapped only).
    pub raw_depth: bool,
    /// Write the path line every this many ticks (and at the end; default 1).
    pub path_every: usize,
    /// Encode, compress and write on a background thread so `tick` only copies the frame (default on).
    pub background: bool,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            compression: Compression::Zstd,
            compression_level: 1,
            chunk_size: 4 << 20,
            hfov_deg: 90.0,
            raw_depth: false,
            path_every: 1,
            background: true,
        }
    }
}

/// Everything one tick records, owned (buffers are recycled between ticks).
#[derive(Default)]
struct TickData {
    state: Option<DroneState>,
    pose: Option<CameraPose>,
    width: usize,
    height: usize,
    has_rgb: bool,
    rgb: Vec<u8>,
    depth: Vec<f32>,
    estimate: Vec<f32>,
    has_flow: bool,
    flow_width: usize,
    flow_height: usize,
    flow: Vec<u8>,
    decision: Option<Decision>,
    section: Option<SectionRect>,
}

enum Job {
    Tick(Box<TickData>),
    Finish(serde_json::Value),
}

type Pool = Arc<Mutex<Vec<Box<TickData>>>>;

/// Ticks the background writer may lag behind before `tick` waits (about 0.7 MB each at 256x256).
const QUEUE: usize = 16;

enum Mode {
    Direct(Box<Sink>),
    Background {
        tx: Option<SyncSender<Job>>,
        handle: Option<JoinHandle<Result<(), RecordError>>>,
        pool: Pool,
    },
    Done,
}

/// A flow picture (colour wheel, RGB8) at its own size, for [`FlightRecorder::tick`].
#[derive(Clone, Copy, Debug)]
pub struct FlowImage<'a> {
    pub width: usize,
    pub height: usize,
    pub rgb: &'a [u8],
}

/// Writes one flight to an MCAP file. Create it before the first tick, call [`FlightRecorder::tick`]
/// every control tick and [`FlightRecorder::finish`] with the outcome. Dropped without `finish`, the file
/// is still closed properly (no `/outcome` message).
pub struct FlightRecorder {
    path: PathBuf,
    mode: Mode,
    /// Largest tick time so far (ns), to check that time runs forward.
    last_ns: Option<u64>,
    /// Size of the first frame; later frames must match.
    size: Option<(usize, usize)>,
}

fn ns(time: f64) -> u64 {
    (time.max(0.0) * 1e9).round() as u64
}

fn stamp(t_ns: u64) -> Option<Timestamp> {
    Some(Timestamp::new(
        (t_ns / 1_000_000_000) as u32,
        (t_ns % 1_000_000_000) as u32,
    ))
}

fn v3(v: Vec3) -> Option<Vector3> {
    Some(Vector3 {
        x: v.x as f64,
        y: v.y as f64,
        z: v.z as f64,
    })
}

fn quat(q: Quat) -> Option<Quaternion> {
    Some(Quaternion {
        x: q.x as f64,
        y: q.y as f64,
        z: q.z as f64,
        w: q.w as f64,
    })
}

fn pose(p: Vec3, q: Quat) -> Option<Pose> {
    Some(Pose {
        position: v3(p),
        orientation: quat(q),
    })
}

fn rgba(c: [u8; 3], a: f64) -> Option<Color> {
    Some(Color {
        r: c[0] as f64 / 255.0,
        g: c[1] as f64 / 255.0,
        b: c[2] as f64 / 255.0,
        a,
    })
}

/// Rotation from Foxglove's optical frame (x right, y down, z forward) to our camera/body axes
/// (x forward, y left, z up).
fn optical_to_body() -> Quat {
    Quat::from_mat3(&Mat3::from_cols(
        Vec3::new(0.0, -1.0, 0.0),
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, 0.0),
    ))
}

/// Colour of a decision: centre green, avoidance orange, hover red.
fn decision_colour(d: &Decision) -> [u8; 3] {
    if d.hover {
        [230, 40, 40]
    } else if d.centre {
        [40, 210, 80]
    } else {
        [255, 150, 20]
    }
}

impl FlightRecorder {
    /// Create `path` and write the static scene (obstacles, ground, start and goal) and `meta` (written
    /// as the MCAP metadata record `simrun`, one entry per top-level key) with default options.
    pub fn create(
        path: &Path,
        world: &World,
        start: Vec3,
        goal: Vec3,
        meta: serde_json::Value,
    ) -> Result<Self, RecordError> {
        Self::create_with(path, world, start, goal, meta, RecordOptions::default())
    }

    /// [`FlightRecorder::create`] with explicit options.
    pub fn create_with(
        path: &Path,
        world: &World,
        start: Vec3,
        goal: Vec3,
        meta: serde_json::Value,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let background = options.background;
        let mut sink = Sink::create(path, options)?;
        sink.write_static(world, start, goal, &meta)?;
        let mode = if background {
            let (tx, rx) = sync_channel::<Job>(QUEUE);
            let pool: Pool = Arc::new(Mutex::new(Vec::new()));
            let pool2 = pool.clone();
            let handle = std::thread::Builder::new()
                .name("simrun-record".into())
                .spawn(move || worker(sink, rx, pool2))
                .map_err(|e| RecordError::io(path, e))?;
            Mode::Background {
                tx: Some(tx),
                handle: Some(handle),
                pool,
            }
        } else {
            Mode::Direct(Box::new(sink))
        };
        Ok(FlightRecorder {
            path: path.to_owned(),
            mode,
            last_ns: None,
            size: None,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Record one control tick: images (RGB when `frame.has_rgb`, depth, estimate, flow when given),
    /// transforms, pose, state, the planner's decision and chosen `section`, and the path so far.
    /// `estimate` must have the frame's size; the flow picture keeps its own (the method's) size, as
    /// resizing it to the frame would only add bytes. Time must not run backwards.
    #[allow(clippy::too_many_arguments)]
    pub fn tick(
        &mut self,
        state: &DroneState,
        pose: &CameraPose,
        frame: &Frame,
        estimate: &[f32],
        decision: &Decision,
        section: SectionRect,
        flow: Option<FlowImage<'_>>,
    ) -> Result<(), RecordError> {
        let (w, h) = (frame.width, frame.height);
        let n = w * h;
        let bad = |m: String| Err(RecordError::invalid(&self.path, m));
        if n == 0 || frame.depth.len() != n || (frame.has_rgb && frame.rgb.len() != 3 * n) {
            return bad(format!(
                "frame {w}x{h} has {} depth and {} rgb values",
                frame.depth.len(),
                frame.rgb.len()
            ));
        }
        if estimate.len() != n {
            return bad(format!(
                "estimate has {} values for a {w}x{h} frame",
                estimate.len()
            ));
        }
        if let Some(f) = &flow
            && (f.width * f.height == 0 || f.rgb.len() != 3 * f.width * f.height)
        {
            return bad(format!(
                "flow image has {} bytes for {}x{} RGB pixels",
                f.rgb.len(),
                f.width,
                f.height
            ));
        }
        if let Some(s) = self.size
            && s != (w, h)
        {
            return bad(format!(
                "frame size changed from {}x{} to {w}x{h}",
                s.0, s.1
            ));
        }
        if !state.time.is_finite() {
            return bad(format!("tick time {} is not finite", state.time));
        }
        let t = ns(state.time);
        if let Some(last) = self.last_ns
            && t < last
        {
            return bad(format!(
                "tick time {} s runs backwards (last {} s)",
                state.time,
                last as f64 * 1e-9
            ));
        }
        self.size = Some((w, h));
        self.last_ns = Some(t);
        let fill = |d: &mut TickData| {
            d.state = Some(*state);
            d.pose = Some(*pose);
            d.width = w;
            d.height = h;
            d.has_rgb = frame.has_rgb;
            d.rgb.clear();
            if frame.has_rgb {
                d.rgb.extend_from_slice(&frame.rgb);
            }
            d.depth.clear();
            d.depth.extend_from_slice(&frame.depth);
            d.estimate.clear();
            d.estimate.extend_from_slice(estimate);
            d.has_flow = flow.is_some();
            d.flow.clear();
            if let Some(f) = &flow {
                d.flow_width = f.width;
                d.flow_height = f.height;
                d.flow.extend_from_slice(f.rgb);
            }
            d.decision = Some(*decision);
            d.section = Some(section);
        };
        match &mut self.mode {
            Mode::Direct(sink) => {
                let mut d = std::mem::take(&mut sink.scratch);
                fill(&mut d);
                let r = sink.write_tick(&d);
                sink.scratch = d;
                r
            }
            Mode::Background { tx, pool, .. } => {
                let mut d = pool
                    .lock()
                    .ok()
                    .and_then(|mut p| p.pop())
                    .unwrap_or_default();
                fill(&mut d);
                let sent = tx.as_ref().map(|tx| tx.send(Job::Tick(d)).is_ok());
                if sent == Some(true) {
                    Ok(())
                } else {
                    // The writer stopped: report its error.
                    Err(self.join().err().unwrap_or_else(|| RecordError::Thread {
                        path: self.path.clone(),
                        message: "writer stopped early".into(),
                    }))
                }
            }
            Mode::Done => Err(RecordError::Thread {
                path: self.path.clone(),
                message: "recorder already failed".into(),
            }),
        }
    }

    /// Write the `/outcome` message (an object with at least an `outcome` string, e.g. the harness's
    /// serialised flight record; a `collision.position` adds a collision marker to the scene) and close
    /// the file.
    pub fn finish(mut self, outcome: &serde_json::Value) -> Result<(), RecordError> {
        if !outcome.get("outcome").is_some_and(|o| o.is_string()) {
            return Err(RecordError::invalid(
                &self.path,
                "outcome must be a JSON object with an \"outcome\" string",
            ));
        }
        match std::mem::replace(&mut self.mode, Mode::Done) {
            Mode::Direct(mut sink) => sink.finish(outcome),
            Mode::Background {
                tx,
                mut handle,
                pool,
            } => {
                if let Some(tx) = &tx {
                    // A failed send means the writer already stopped; join reports why.
                    let _ = tx.send(Job::Finish(outcome.clone()));
                }
                drop(tx);
                self.mode = Mode::Background {
                    tx: None,
                    handle: handle.take(),
                    pool,
                };
                self.join()
            }
            Mode::Done => Err(RecordError::Thread {
                path: self.path.clone(),
                message: "recorder already failed".into(),
            }),
        }
    }

    /// Stop the background writer (closing the channel) and return its result.
    fn join(&mut self) -> Result<(), RecordError> {
        let Mode::Background { tx, handle, .. } = &mut self.mode else {
            return Ok(());
        };
        drop(tx.take());
        let result = match handle.take() {
            Some(h) => h.join().unwrap_or_else(|_| {
                Err(RecordError::Thread {
                    path: self.path.clone(),
                    message: "writer thread panicked".into(),
                })
            }),
            None => Ok(()),
        };
        self.mode = Mode::Done;
        result
    }
}

impl Drop for FlightRecorder {
    fn drop(&mut self) {
        // Close the file (summary, footer) even without `finish`.
        let _ = self.join();
    }
}

fn worker(mut sink: Sink, rx: Receiver<Job>, pool: Pool) -> Result<(), RecordError> {
    while let Ok(job) = rx.recv() {
        match job {
            Job::Tick(d) => {
                sink.write_tick(&d)?;
                if let Ok(mut p) = pool.lock()
                    && p.len() < QUEUE + 2
                {
                    p.push(d);
                }
            }
            Job::Finish(outcome) => return sink.finish(&outcome),
        }
    }
    // Dropped without finish: close the file without an outcome.
    sink.close()
}

/// The writing side: owns the MCAP writer (on the caller's or the background thread).
struct Sink {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    options: RecordOptions,
    channels: HashMap<&'static str, u16>,
    sequence: u32,
    buf: Vec<u8>,
    points: Vec<Point3>,
    ticks: usize,
    last_ns: u64,
    last_path_tick: usize,
    calibrated: bool,
    scratch: Box<TickData>,
}

impl Sink {
    fn create(path: &Path, options: RecordOptions) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|e| RecordError::io(path, e))?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let writer = mcap::WriteOptions::new()
            .compression(compression)
            .compression_level(options.compression_level)
            // Single-threaded zstd: the recorder already has its own thread, flights run in parallel.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size))
            .profile("")
            .library(format!("simrun-record {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| write_err(path, e))?;
        Ok(Sink {
            path: path.to_owned(),
            writer: Some(writer),
            options,
            channels: HashMap::new(),
            sequence: 0,
            buf: Vec::with_capacity(1 << 18),
            points: Vec::new(),
            ticks: 0,
            last_ns: 0,
            last_path_tick: 0,
            calibrated: false,
            scratch: Box::default(),
        })
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordError> {
        let path = &self.path;
        self.writer.as_mut().ok_or_else(|| RecordError::Thread {
            path: path.clone(),
            message: "recording already closed".into(),
        })
    }

    /// Channel id of `topic`, adding the schema and channel on first use.
    fn channel(
        &mut self,
        topic: &'static str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let path = self.path.clone();
        let w = self.writer()?;
        let sid = w
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(|e| write_err(&path, e))?;
        let id = w
            .add_channel(sid, topic, message_encoding, &BTreeMap::new())
            .map_err(|e| write_err(&path, e))?;
        self.channels.insert(topic, id);
        Ok(id)
    }

    fn emit(&mut self, id: u16, t_ns: u64) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        let path = self.path.clone();
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| write_err(&path, "recording already closed"))?;
        w.write_to_known_channel(&header, &self.buf)
            .map_err(|e| write_err(&path, e))
    }

    /// Write a Foxglove well-known message (protobuf).
    fn put<T: Encode>(
        &mut self,
        topic: &'static str,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let schema = T::get_schema().ok_or_else(|| write_err(&self.path, "no schema"))?;
                let enc = T::get_message_encoding();
                self.channel(topic, &schema.name, &schema.encoding, &schema.data, &enc)?
            }
        };
        self.buf.clear();
        msg.encode(&mut self.buf)
            .map_err(|e| write_err(&self.path, e))?;
        self.emit(id, t_ns)
    }

    /// Write a `foxglove.RawImage` in frame `camera` whose `bytes_per_pixel * w * h` data bytes
    /// `fill` writes in place: the header fields are encoded by prost, the data field (tag 6) appended
    /// by hand (protobuf fields may come in any order).
    #[allow(clippy::too_many_arguments)]
    fn put_image(
        &mut self,
        topic: &'static str,
        t_ns: u64,
        w: u32,
        h: u32,
        encoding: &str,
        bytes_per_pixel: u32,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<(), RecordError> {
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let schema =
                    RawImage::get_schema().ok_or_else(|| write_err(&self.path, "no schema"))?;
                let enc = RawImage::get_message_encoding();
                self.channel(topic, &schema.name, &schema.encoding, &schema.data, &enc)?
            }
        };
        let header = RawImage {
            timestamp: stamp(t_ns),
            frame_id: "camera".into(),
            width: w,
            height: h,
            encoding: encoding.into(),
            step: bytes_per_pixel * w,
            data: Default::default(),
        };
        let len = (bytes_per_pixel * w * h) as usize;
        self.buf.clear();
        prost::Message::encode(&header, &mut self.buf).map_err(|e| write_err(&self.path, e))?;
        prost::encoding::encode_key(6, prost::encoding::WireType::LengthDelimited, &mut self.buf);
        prost::encoding::encode_varint(len as u64, &mut self.buf);
        let at = self.buf.len();
        self.buf.resize(at + len, 0);
        fill(&mut self.buf[at..]);
        self.emit(id, t_ns)
    }

    /// Write one of our JSON messages.
    fn put_json(
        &mut self,
        topic: &'static str,
        schema_name: &str,
        schema: &str,
        t_ns: u64,
        msg: &impl Serialize,
    ) -> Result<(), RecordError> {
        let id = self.channel(topic, schema_name, "jsonschema", schema.as_bytes(), "json")?;
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| write_err(&self.path, e))?;
        self.emit(id, t_ns)
    }

    fn write_static(
        &mut self,
        world: &World,
        start: Vec3,
        goal: Vec3,
        meta: &serde_json::Value,
    ) -> Result<(), RecordError> {
        // Metadata record: one entry per top-level key of `meta` (strings as they are, others as JSON).
        let mut md = BTreeMap::new();
        md.insert("world".to_string(), world.name.clone());
        md.insert("world_seed".to_string(), world.seed.to_string());
        md.insert(
            "world_digest".to_string(),
            format!("{:016x}", world.digest()),
        );
        md.insert("start".to_string(), format!("{:?}", start.to_array()));
        md.insert("goal".to_string(), format!("{:?}", goal.to_array()));
        match meta {
            serde_json::Value::Object(m) => {
                for (k, v) in m {
                    let s = match v {
                        serde_json::Value::String(s) => s.clone(),
                        v => v.to_string(),
                    };
                    md.insert(k.clone(), s);
                }
            }
            serde_json::Value::Null => {}
            v => {
                md.insert("meta".to_string(), v.to_string());
            }
        }
        let path = self.path.clone();
        self.writer()?
            .write_metadata(&mcap::records::Metadata {
                name: "simrun".into(),
                metadata: md,
            })
            .map_err(|e| write_err(&path, e))?;

        let scene = world_scene(world);
        self.put(topics::SCENE_WORLD, 0, &scene)?;
        let markers = SceneUpdate {
            deletions: vec![],
            entities: vec![
                marker("start", start, 0.6, [40, 200, 60]),
                marker("goal", goal, 1.0, [40, 120, 255]),
            ],
        };
        self.put(topics::SCENE_MARKERS, 0, &markers)
    }

    fn write_tick(&mut self, d: &TickData) -> Result<(), RecordError> {
        let (Some(state), Some(cam), Some(dec), Some(sec)) =
            (d.state, d.pose, d.decision, d.section)
        else {
            return Err(write_err(&self.path, "incomplete tick"));
        };
        let t = ns(state.time);
        self.last_ns = self.last_ns.max(t);
        let ts = stamp(t);
        let (w, h) = (d.width as u32, d.height as u32);
        let k = Intrinsics::from_hfov(d.width, d.height, self.options.hfov_deg);

        if !self.calibrated {
            self.calibrated = true;
            let (fx, fy, cx, cy) = (k.fx as f64, k.fy as f64, k.cx as f64, k.cy as f64);
            let calib = CameraCalibration {
                timestamp: ts,
                frame_id: "camera".into(),
                width: w,
                height: h,
                distortion_model: "plumb_bob".into(),
                d: vec![0.0; 5],
                k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            };
            self.put(topics::CALIBRATION, t, &calib)?;
        }

        // Images: the pixel data goes straight into the message buffer (no intermediate copies).
        let raw = |v: &[f32], out: &mut [u8]| {
            for (o, x) in out.chunks_exact_mut(4).zip(v) {
                o.copy_from_slice(&x.to_le_bytes());
            }
        };
        if d.has_rgb {
            self.put_image(topics::RGB, t, w, h, "rgb8", 3, |o| {
                o.copy_from_slice(&d.rgb)
            })?;
        }
        self.put_image(topics::DEPTH, t, w, h, "rgb8", 3, |o| {
            depth_to_rgb_into(&d.depth, o)
        })?;
        self.put_image(topics::ESTIMATE, t, w, h, "rgb8", 3, |o| {
            depth_to_rgb_into(&d.estimate, o)
        })?;
        if self.options.raw_depth {
            self.put_image(topics::DEPTH_RAW, t, w, h, "32FC1", 4, |o| raw(&d.depth, o))?;
            self.put_image(topics::ESTIMATE_RAW, t, w, h, "32FC1", 4, |o| {
                raw(&d.estimate, o)
            })?;
        }
        if d.has_flow {
            let (fw, fh) = (d.flow_width as u32, d.flow_height as u32);
            self.put_image(topics::FLOW, t, fw, fh, "rgb8", 3, |o| {
                o.copy_from_slice(&d.flow)
            })?;
        }

        // The chosen section on the image.
        let colour = decision_colour(&dec);
        let p2 = |x: f64, y: f64| Point2 { x, y };
        let (x0, y0, x1, y1) = (sec.x0 as f64, sec.y0 as f64, sec.x1 as f64, sec.y1 as f64);
        let ann = ImageAnnotations {
            timestamp: ts,
            circles: vec![],
            points: vec![
                PointsAnnotation {
                    timestamp: ts,
                    r#type: points_annotation::Type::LineLoop as i32,
                    points: vec![p2(x0, y0), p2(x1, y0), p2(x1, y1), p2(x0, y1)],
                    outline_color: rgba(colour, 1.0),
                    outline_colors: vec![],
                    fill_color: rgba(colour, 0.15),
                    thickness: 2.0,
                    metadata: vec![],
                },
                PointsAnnotation {
                    timestamp: ts,
                    r#type: points_annotation::Type::Points as i32,
                    points: vec![p2(dec.u as f64, dec.v as f64)],
                    outline_color: rgba(colour, 1.0),
                    outline_colors: vec![],
                    fill_color: rgba(colour, 1.0),
                    thickness: 6.0,
                    metadata: vec![],
                },
            ],
            texts: vec![TextAnnotation {
                timestamp: ts,
                position: Some(p2(x0 + 2.0, y0 + 12.0)),
                text: format!(
                    "r{} c{} {:.3}{}",
                    dec.row,
                    dec.col,
                    dec.score,
                    if dec.hover { " HOVER" } else { "" }
                ),
                font_size: 12.0,
                text_color: rgba(colour, 1.0),
                background_color: rgba([0, 0, 0], 0.5),
                metadata: vec![],
            }],
            metadata: vec![],
        };
        self.put(topics::ANNOTATIONS, t, &ann)?;

        // Transforms and pose.
        let inv = state.rotation.inverse();
        let tf_drone = FrameTransform {
            timestamp: ts,
            parent_frame_id: "world".into(),
            child_frame_id: "drone".into(),
            translation: v3(state.position),
            rotation: quat(state.rotation),
        };
        self.put(topics::TF, t, &tf_drone)?;
        let tf_cam = FrameTransform {
            timestamp: ts,
            parent_frame_id: "drone".into(),
            child_frame_id: "camera".into(),
            translation: v3(inv * (cam.position - state.position)),
            rotation: quat((inv * cam.rotation * optical_to_body()).normalize()),
        };
        self.put(topics::TF, t, &tf_cam)?;
        let pif = PoseInFrame {
            timestamp: ts,
            frame_id: "world".into(),
            pose: pose(state.position, state.rotation),
        };
        self.put(topics::POSE, t, &pif)?;
        let st = serde_json::json!({
            "time": state.time,
            "position": state.position.to_array(),
            "velocity": state.velocity.to_array(),
            "speed": state.velocity.length(),
            "yaw": state.yaw(),
            "body_rates": state.body_rates.to_array(),
            "rotor_thrust": state.rotor_thrust,
        });
        self.put_json(
            topics::STATE,
            schemas::STATE_NAME,
            schemas::STATE_SCHEMA,
            t,
            &st,
        )?;
        let dj = serde_json::json!({
            "time": state.time,
            "row": dec.row, "col": dec.col, "u": dec.u, "v": dec.v,
            "score": dec.score, "centre": dec.centre, "hover": dec.hover,
            "section": {"x0": sec.x0, "y0": sec.y0, "x1": sec.x1, "y1": sec.y1},
        });
        self.put_json(
            topics::DECISION,
            schemas::DECISION_NAME,
            schemas::DECISION_SCHEMA,
            t,
            &dj,
        )?;

        // The chosen direction, in the drone's frame (camera axes = body axes).
        let dir = k.ray(dec.u, dec.v).normalize();
        let arrow = SceneUpdate {
            deletions: vec![],
            entities: vec![SceneEntity {
                timestamp: ts,
                frame_id: "drone".into(),
                id: "decision".into(),
                lifetime: None,
                frame_locked: true,
                metadata: vec![],
                arrows: vec![ArrowPrimitive {
                    pose: pose(Vec3::ZERO, Quat::from_rotation_arc(Vec3::X, dir)),
                    shaft_length: 2.5,
                    shaft_diameter: 0.08,
                    head_length: 0.5,
                    head_diameter: 0.25,
                    color: rgba(colour, 1.0),
                }],
                ..Default::default()
            }],
        };
        self.put(topics::SCENE_DECISION, t, &arrow)?;

        // Path so far.
        self.points.push(Point3 {
            x: state.position.x as f64,
            y: state.position.y as f64,
            z: state.position.z as f64,
        });
        self.ticks += 1;
        if (self.ticks - 1).is_multiple_of(self.options.path_every.max(1)) {
            self.write_path(t)?;
        }
        Ok(())
    }

    fn write_path(&mut self, t: u64) -> Result<(), RecordError> {
        self.last_path_tick = self.ticks;
        let update = SceneUpdate {
            deletions: vec![],
            entities: vec![SceneEntity {
                timestamp: stamp(t),
                frame_id: "world".into(),
                id: "path".into(),
                lines: vec![LinePrimitive {
                    r#type: line_primitive::Type::LineStrip as i32,
                    pose: pose(Vec3::ZERO, Quat::IDENTITY),
                    thickness: 0.12,
                    scale_invariant: false,
                    points: self.points.clone(),
                    color: rgba([255, 220, 0], 1.0),
                    colors: vec![],
                    indices: vec![],
                }],
                ..Default::default()
            }],
        };
        self.put(topics::SCENE_PATH, t, &update)
    }

    fn finish(&mut self, outcome: &serde_json::Value) -> Result<(), RecordError> {
        let mut t = self.last_ns;
        if let Some(s) = outcome.get("time").and_then(|v| v.as_f64())
            && s.is_finite()
        {
            t = t.max(ns(s));
        }
        if self.ticks > 0 && self.last_path_tick != self.ticks {
            self.write_path(self.last_ns)?;
        }
        if let Some(c) = outcome.get("collision").filter(|c| !c.is_null()) {
            let p = c
                .get("position")
                .and_then(|p| serde_json::from_value::<[f32; 3]>(p.clone()).ok());
            if let Some(p) = p {
                let kind = c.get("kind").and_then(|k| k.as_str()).unwrap_or("?");
                let mut e = marker("collision", Vec3::from_array(p), 0.8, [255, 30, 30]);
                e.texts[0].text = format!("collision: {kind}");
                let update = SceneUpdate {
                    deletions: vec![],
                    entities: vec![e],
                };
                self.put(topics::SCENE_MARKERS, t, &update)?;
            }
        }
        self.put_json(
            topics::OUTCOME,
            schemas::OUTCOME_NAME,
            schemas::OUTCOME_SCHEMA,
            t,
            outcome,
        )?;
        self.close()
    }

    fn close(&mut self) -> Result<(), RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(());
        };
        w.finish().map_err(|e| write_err(&self.path, e))?;
        w.into_inner()
            .into_inner()
            .map_err(|e| RecordError::io(&self.path, e.into_error()))?;
        Ok(())
    }
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Write {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// A sphere with a text label above it.
fn marker(id: &str, p: Vec3, size: f64, colour: [u8; 3]) -> SceneEntity {
    SceneEntity {
        frame_id: "world".into(),
        id: id.into(),
        spheres: vec![SpherePrimitive {
            pose: pose(p, Quat::IDENTITY),
            size: Some(Vector3 {
                x: size,
                y: size,
                z: size,
            }),
            color: rgba(colour, 0.9),
        }],
        texts: vec![TextPrimitive {
            pose: pose(p + Vec3::new(0.0, 0.0, size as f32), Quat::IDENTITY),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: rgba([255, 255, 255], 1.0),
            text: id.into(),
        }],
        ..Default::default()
    }
}

/// The ground and every obstacle, one entity per kind (so the metadata names the kind).
fn world_scene(world: &World) -> SceneUpdate {
    let he = world.half_extent.max(1.0) as f64;
    let mut ground = SceneEntity {
        frame_id: "world".into(),
        id: "ground".into(),
        metadata: vec![KeyValuePair {
            key: "kind".into(),
            value: "ground".into(),
        }],
        ..Default::default()
    };
    ground.cubes.push(CubePrimitive {
        pose: pose(Vec3::new(0.0, 0.0, -0.05), Quat::IDENTITY),
        size: Some(Vector3 {
            x: 2.0 * he,
            y: 2.0 * he,
            z: 0.1,
        }),
        color: rgba(world.ground.color, 1.0),
    });
    let mut by_kind: BTreeMap<&'static str, SceneEntity> = BTreeMap::new();
    for o in &world.obstacles {
        let kind: Kind = o.kind;
        let e = by_kind.entry(kind.name()).or_insert_with(|| SceneEntity {
            frame_id: "world".into(),
            id: format!("obstacles/{}", kind.name()),
            metadata: vec![KeyValuePair {
                key: "kind".into(),
                value: kind.name().into(),
            }],
            ..Default::default()
        });
        let colour = rgba(o.material.color, 1.0);
        let p = pose(o.position, o.rotation);
        match &o.shape {
            Shape::Cuboid { half_extents } => e.cubes.push(CubePrimitive {
                pose: p,
                size: v3(*half_extents * 2.0),
                color: colour,
            }),
            Shape::Cylinder {
                radius,
                half_height,
            }
            | Shape::Cone {
                radius,
                half_height,
            } => e.cylinders.push(CylinderPrimitive {
                pose: p,
                size: v3(Vec3::new(2.0 * radius, 2.0 * radius, 2.0 * half_height)),
                bottom_scale: 1.0,
                top_scale: if matches!(o.shape, Shape::Cone { .. }) {
                    0.0
                } else {
                    1.0
                },
                color: colour,
            }),
            Shape::Sphere { radius } => e.spheres.push(SpherePrimitive {
                pose: p,
                size: v3(Vec3::splat(2.0 * radius)),
                color: colour,
            }),
            Shape::Mesh(m) => e.triangles.push(TriangleListPrimitive {
                pose: p,
                points: m
                    .vertices
                    .iter()
                    .map(|v| Point3 {
                        x: v[0] as f64,
                        y: v[1] as f64,
                        z: v[2] as f64,
                    })
                    .collect(),
                color: colour,
                colors: vec![],
                indices: m.triangles.iter().flatten().copied().collect(),
            }),
        }
    }
    let mut entities = vec![ground];
    entities.extend(by_kind.into_values());
    SceneUpdate {
        deletions: vec![],
        entities,
    }
}
