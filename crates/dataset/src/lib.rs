//! # simrun-dataset
//!
//! The training dataset of the learned depth methods, on disk: this crate owns the format, writing it
//! ([`Writer`]) and reading it ([`Dataset`]). It knows nothing about the simulator, the harness or
//! networks; `simrun dataset` fills it from closed-loop flights and the training code reads it.
//!
//! ## Format (version 1)
//!
//! ```text
//! DIR/manifest.json
//! DIR/train/<stem>_prev.png   DIR/train/<stem>_rgb.png   DIR/train/<stem>_depth.png
//! DIR/val/...                 DIR/test/...
//! ```
//!
//! - `manifest.json` ([`Manifest`]): `format` (`"simrun-dataset"`), `version` (1), `complete` (false
//!   while a generator is still filling the directory), the camera (`width`, `height`, `hfov_deg`), the
//!   recipe (`seed`, `every`, `max_per_flight`, the `requested` counts per split, `maps`, `method`), where
//!   it came from (`git_revision`, `generator`, and `provenance`: the generator's own settings, opaque
//!   here), `flights_decided` (per map, how many flights, in index order, have been taken or passed
//!   over: what a resumed generator continues from) and `samples`, one [`SampleInfo`] per sample in
//!   index order: `index`, `split`, `map`, `flight` (index within the map), `tick` (control tick),
//!   `time` (sim s), `stem`, and the camera `pose` of the frame and `prev_pose` of the previous one
//!   (camera to world, position in m and rotation as an `[x, y, z, w]` quaternion; camera `x` forward,
//!   `y` left, `z` up), and `taken_over` (true when the ideal camera flew that tick in the method's
//!   place; absent: false).
//! - Optional, absent in manifests of the default recording and in those written before they
//!   existed (which read as the default): `run` (the run the flights were flown under, opaque here,
//!   compared key by key on resume), `takeover` (true: the ideal camera took over near obstacles)
//!   and `flight_ends` (per map and flight, how each flight that gave samples ended, and when and
//!   why each takeover began).
//! - `<stem>_prev.png`: the RGB frame of the previous control tick, `<stem>_rgb.png`: the frame itself;
//!   both 8-bit RGB PNG, `width` x `height`, row-major.
//! - `<stem>_depth.png`: planar depth (metres along the optical axis) as a 16-bit grayscale PNG: value
//!   `round(depth_m * 256)` for depth < 255.99 m (resolution 1/256 m, 3.9 mm), 65535 for no return
//!   (sky, or anything at or beyond 255.99 m). [`decode_depth`] gives metres, `f32::INFINITY` for 65535.
//!
//! Writing is crash-safe: the manifest is replaced atomically (written beside, then renamed) after the
//! image files it lists are written, so a killed generator leaves a manifest that lists only complete
//! samples. A directory whose manifest says `complete: false` is refused by [`Dataset::open`] (use
//! [`Dataset::open_incomplete`] to look at it anyway).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The `format` tag of a manifest.
pub const FORMAT: &str = "simrun-dataset";
/// The format version this crate reads and writes.
pub const VERSION: u32 = 1;
/// The manifest's file name in a dataset directory.
pub const MANIFEST: &str = "manifest.json";
/// Depth PNG units per metre.
pub const DEPTH_SCALE: f32 = 256.0;
/// Depth PNG value of "no return" (sky, or at least [`DEPTH_MAX`]).
pub const DEPTH_NO_RETURN: u16 = 65535;
/// Depths at or beyond this many metres are stored as [`DEPTH_NO_RETURN`].
pub const DEPTH_MAX: f32 = 255.99;

/// A problem with a dataset; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a valid simrun dataset manifest: {message}", path.display())]
    Manifest { path: PathBuf, message: String },
    #[error(
        "{}: the dataset is incomplete (its generator was interrupted); finish it by running the same `simrun dataset` command with --resume",
        path.display()
    )]
    Incomplete { path: PathBuf },
    #[error("{}: not a readable PNG (missing data or truncated?): {message}", path.display())]
    Png { path: PathBuf, message: String },
    #[error("{}: image is {got}, the manifest says {expected}", path.display())]
    Size {
        path: PathBuf,
        expected: String,
        got: String,
    },
    #[error("{}: expected a {expected} PNG, found {found}", path.display())]
    Kind {
        path: PathBuf,
        expected: &'static str,
        found: String,
    },
    #[error("{}: {message}", path.display())]
    Directory { path: PathBuf, message: String },
    #[error("{}: cannot resume: the dataset was made with different settings: {message}", path.display())]
    Mismatch { path: PathBuf, message: String },
    #[error("{}: wrong buffer size for a {width}x{height} image: {message}", path.display())]
    Buffer {
        path: PathBuf,
        width: usize,
        height: usize,
        message: String,
    },
    #[error("unknown split `{0}` (expected train, val or test)")]
    UnknownSplit(String),
}

type Result<T, E = DatasetError> = std::result::Result<T, E>;

fn io<'a>(
    path: &'a Path,
    action: &'static str,
) -> impl FnOnce(std::io::Error) -> DatasetError + 'a {
    move |source| DatasetError::Io {
        path: path.to_owned(),
        action,
        source,
    }
}

/// Which part of the dataset a sample belongs to. Splits are by flight: all samples of a flight are in
/// one split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// `"train"`, `"val"` or `"test"`: also the split's subdirectory.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Split {
    type Err = DatasetError;
    fn from_str(s: &str) -> Result<Split> {
        Split::ALL
            .into_iter()
            .find(|x| x.name() == s)
            .ok_or_else(|| DatasetError::UnknownSplit(s.into()))
    }
}

/// A count per split.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitCounts {
    pub train: usize,
    pub val: usize,
    pub test: usize,
}

impl SplitCounts {
    pub fn get(&self, s: Split) -> usize {
        match s {
            Split::Train => self.train,
            Split::Val => self.val,
            Split::Test => self.test,
        }
    }
    pub fn get_mut(&mut self, s: Split) -> &mut usize {
        match s {
            Split::Train => &mut self.train,
            Split::Val => &mut self.val,
            Split::Test => &mut self.test,
        }
    }
    pub fn total(&self) -> usize {
        self.train + self.val + self.test
    }
}

/// A camera pose: camera to world. Position in metres; rotation as a unit quaternion `[x, y, z, w]`.
/// Camera frame: `x` forward (the optical axis), `y` left, `z` up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: [f32; 3],
    pub rotation: [f32; 4],
}

/// One of the three images of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Image {
    /// RGB of the previous control tick.
    Prev,
    /// RGB of the sample's tick.
    Rgb,
    /// Planar depth of the sample's tick.
    Depth,
}

impl Image {
    pub const ALL: [Image; 3] = [Image::Prev, Image::Rgb, Image::Depth];

    /// File-name suffix after the stem.
    pub fn suffix(self) -> &'static str {
        match self {
            Image::Prev => "_prev.png",
            Image::Rgb => "_rgb.png",
            Image::Depth => "_depth.png",
        }
    }
}

/// What the manifest says about one sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleInfo {
    /// Position in the manifest's sample list.
    pub index: usize,
    pub split: Split,
    pub map: String,
    /// Flight index within the map.
    pub flight: usize,
    /// Control tick of the frame (the previous frame is tick - 1).
    pub tick: usize,
    /// Sim time of the frame (s).
    pub time: f64,
    /// File stem: the images are `<split>/<stem>_{prev,rgb,depth}.png`.
    pub stem: String,
    /// Camera pose of the frame.
    pub pose: Pose,
    /// Camera pose of the previous frame.
    pub prev_pose: Pose,
    /// The ideal camera flew this tick in place of the recorded run's method (a dataset recorded
    /// with takeover; the label is the true depth either way). Absent (false) in manifests written
    /// before takeover existed and for every tick the method flew itself.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub taken_over: bool,
}

impl SampleInfo {
    /// The stem `simrun dataset` gives a sample: `<map>_<flight:05>_<tick:04>`.
    pub fn stem_for(map: &str, flight: usize, tick: usize) -> String {
        format!("{map}_{flight:05}_{tick:04}")
    }

    /// Path of one of the sample's images under the dataset directory `root`.
    pub fn path(&self, root: &Path, image: Image) -> PathBuf {
        root.join(self.split.name())
            .join(format!("{}{}", self.stem, image.suffix()))
    }
}

/// A loaded sample: both RGB frames (row-major, 3 bytes per pixel) and depth in metres
/// (`f32::INFINITY` for no return).
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub width: usize,
    pub height: usize,
    pub prev_rgb: Vec<u8>,
    pub rgb: Vec<u8>,
    pub depth: Vec<f32>,
}

/// `manifest.json`: the dataset's recipe and its sample list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    pub version: u32,
    /// False while a generator is still filling the directory.
    pub complete: bool,
    pub width: usize,
    pub height: usize,
    /// Horizontal field of view of the camera (degrees).
    pub hfov_deg: f32,
    /// Seed of the flights' routes and worlds.
    pub seed: u64,
    /// A sample every this many control ticks.
    pub every: usize,
    pub max_per_flight: usize,
    /// Samples asked for per split.
    pub requested: SplitCounts,
    pub maps: Vec<String>,
    /// Depth method that flew the drone.
    pub method: String,
    pub git_revision: String,
    /// Program and version that wrote the dataset.
    pub generator: String,
    /// The generator's own settings (suite, simulator settings); opaque to this crate.
    #[serde(default)]
    pub provenance: serde_json::Value,
    /// Per map: flights `0..n` have been decided (taken or passed over) in index order.
    #[serde(default)]
    pub flights_decided: BTreeMap<String, usize>,
    /// The run the flights were flown under, as its caller states it (`simrun dataset`: the
    /// `RunSpec`, suite, planner, units, cruise speed and the method that flies), opaque here;
    /// compared key by key on resume. Absent: the default recording (the ideal camera under the
    /// paper's planner on the dataset suite), as in every manifest written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<serde_json::Value>,
    /// The ideal camera took over whenever the true clearance ahead fell below the stopping
    /// distance (see `SampleInfo::taken_over`). Absent: false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub takeover: bool,
    /// How each flight that gave samples ended, per map and flight index (recorded with a `run`:
    /// a method that crashes ends its flights early). Absent: not recorded.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub flight_ends: BTreeMap<String, BTreeMap<usize, FlightEnd>>,
    pub samples: Vec<SampleInfo>,
}

/// How a recorded flight ended (see [`Manifest::flight_ends`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightEnd {
    /// `reached`, `collision`, `timeout`, or `stopped` (it had given its samples).
    pub outcome: String,
    /// Sim time at the end (s).
    pub time: f64,
    /// Control ticks the ideal camera flew in place of the method (takeover).
    #[serde(default)]
    pub taken_over_ticks: usize,
    /// Each takeover's start, in order (absent in manifests written before they were recorded).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub takeovers: Vec<TakeoverStart>,
}

/// When and why the ideal camera began to fly in the method's place (see [`FlightEnd::takeovers`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeoverStart {
    /// Sim time of the first tick flown by the ideal camera (s).
    pub time: f64,
    /// `near` (the true clearance ahead fell below the stopping distance) or `stall` (the method
    /// had moved the drone nowhere for a while).
    pub cause: String,
}

/// The first difference between two runs (JSON objects), named by its key: "run.method is
/// \"ours\" there, \"constant\" here". A missing run is the default recording.
fn run_difference(there: Option<&serde_json::Value>, here: Option<&serde_json::Value>) -> String {
    let show = |v: Option<&serde_json::Value>| match v {
        Some(v) => serde_json::to_string(v).unwrap_or_default(),
        None => "absent".into(),
    };
    if let (Some(serde_json::Value::Object(a)), Some(serde_json::Value::Object(b))) = (there, here)
    {
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        for k in keys {
            if a.get(k) != b.get(k) {
                return format!(
                    "run.{k} is {} there, {} here",
                    show(a.get(k)),
                    show(b.get(k))
                );
            }
        }
    }
    let default = |v: Option<&serde_json::Value>| match v {
        Some(_) => show(v),
        None => "absent (the default recording)".into(),
    };
    format!("run is {} there, {} here", default(there), default(here))
}

impl Manifest {
    /// A manifest with no samples yet.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        width: usize,
        height: usize,
        hfov_deg: f32,
        seed: u64,
        every: usize,
        max_per_flight: usize,
        requested: SplitCounts,
        maps: Vec<String>,
        method: &str,
        git_revision: &str,
        generator: &str,
        provenance: serde_json::Value,
    ) -> Manifest {
        Manifest {
            format: FORMAT.into(),
            version: VERSION,
            complete: false,
            width,
            height,
            hfov_deg,
            seed,
            every,
            max_per_flight,
            requested,
            maps,
            method: method.into(),
            git_revision: git_revision.into(),
            generator: generator.into(),
            provenance,
            flights_decided: BTreeMap::new(),
            run: None,
            takeover: false,
            flight_ends: BTreeMap::new(),
            samples: Vec::new(),
        }
    }

    /// Samples present per split.
    pub fn counts(&self) -> SplitCounts {
        let mut c = SplitCounts::default();
        for s in &self.samples {
            *c.get_mut(s.split) += 1;
        }
        c
    }

    /// Samples present per map and split.
    pub fn counts_by_map(&self) -> BTreeMap<String, SplitCounts> {
        let mut m: BTreeMap<String, SplitCounts> = BTreeMap::new();
        for s in &self.samples {
            *m.entry(s.map.clone()).or_default().get_mut(s.split) += 1;
        }
        m
    }

    /// The first difference in what defines the samples (camera, recipe, provenance), if any. The git
    /// revision and generator are not compared.
    pub fn recipe_difference(&self, other: &Manifest) -> Option<String> {
        macro_rules! cmp {
            ($($f:ident),*) => {$(
                if self.$f != other.$f {
                    return Some(format!(
                        "{} is {} there, {} here",
                        stringify!($f),
                        serde_json::to_string(&self.$f).unwrap_or_default(),
                        serde_json::to_string(&other.$f).unwrap_or_default()
                    ));
                }
            )*};
        }
        cmp!(
            format,
            version,
            width,
            height,
            hfov_deg,
            seed,
            every,
            max_per_flight,
            requested,
            maps,
            method,
            takeover
        );
        // The run before the provenance (the settings it resolves to): its message names the key.
        if self.run != other.run {
            return Some(run_difference(self.run.as_ref(), other.run.as_ref()));
        }
        cmp!(provenance);
        None
    }

    /// The manifest as written: the header pretty-printed, one sample per line.
    pub fn to_json(&self) -> String {
        let head = Manifest {
            samples: Vec::new(),
            ..self.clone()
        };
        let mut s = serde_json::to_string_pretty(&head).expect("a manifest serialises");
        if !self.samples.is_empty() {
            // `samples` is the last field: `"samples": []\n}`.
            let cut = s.rfind("[]").expect("the empty sample list");
            s.truncate(cut);
            s.push_str("[\n");
            for (i, x) in self.samples.iter().enumerate() {
                s.push_str("    ");
                s.push_str(&serde_json::to_string(x).expect("a sample serialises"));
                s.push_str(if i + 1 < self.samples.len() {
                    ",\n"
                } else {
                    "\n"
                });
            }
            s.push_str("  ]\n}");
        }
        s.push('\n');
        s
    }

    /// Parse and check a manifest; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Manifest> {
        let bad = |message: String| DatasetError::Manifest {
            path: path.to_owned(),
            message,
        };
        let m: Manifest = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        if m.format != FORMAT {
            return Err(bad(format!("format is `{}`, not `{FORMAT}`", m.format)));
        }
        if m.version != VERSION {
            return Err(bad(format!(
                "format version {} (this program reads version {VERSION})",
                m.version
            )));
        }
        if m.width == 0 || m.height == 0 || m.width > 1 << 16 || m.height > 1 << 16 {
            return Err(bad(format!("bad image size {}x{}", m.width, m.height)));
        }
        let mut stems = std::collections::HashSet::new();
        for (i, s) in m.samples.iter().enumerate() {
            if s.index != i {
                return Err(bad(format!("sample {i} has index {}", s.index)));
            }
            let safe = !s.stem.is_empty()
                && s.stem
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
            if !safe {
                return Err(bad(format!("sample {i} has a bad stem `{}`", s.stem)));
            }
            if !stems.insert((s.split, s.stem.as_str())) {
                return Err(bad(format!(
                    "sample {i}: stem `{}` listed twice in {}",
                    s.stem, s.split
                )));
            }
        }
        Ok(m)
    }

    /// Read and check `path`.
    pub fn load(path: &Path) -> Result<Manifest> {
        let text = std::fs::read_to_string(path).map_err(io(path, "read the manifest"))?;
        Manifest::parse(&text, path)
    }
}

/// A dataset directory opened for reading.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub root: PathBuf,
    pub manifest: Manifest,
}

impl Dataset {
    /// Open a finished dataset: reads and checks `dir/manifest.json`. An incomplete dataset (its
    /// generator was interrupted) is an error.
    pub fn open(dir: &Path) -> Result<Dataset> {
        let d = Dataset::open_incomplete(dir)?;
        if !d.manifest.complete {
            return Err(DatasetError::Incomplete {
                path: dir.join(MANIFEST),
            });
        }
        Ok(d)
    }

    /// Open a dataset even if its generator has not finished (it lists only complete samples).
    pub fn open_incomplete(dir: &Path) -> Result<Dataset> {
        let manifest = Manifest::load(&dir.join(MANIFEST))?;
        Ok(Dataset {
            root: dir.to_owned(),
            manifest,
        })
    }

    /// The samples of one split, in index order.
    pub fn samples(&self, split: Split) -> Vec<&SampleInfo> {
        self.manifest
            .samples
            .iter()
            .filter(|s| s.split == split)
            .collect()
    }

    /// Path of one image of a sample.
    pub fn path(&self, info: &SampleInfo, image: Image) -> PathBuf {
        info.path(&self.root, image)
    }

    /// Read a sample's three images.
    pub fn load(&self, info: &SampleInfo) -> Result<Sample> {
        let (w, h) = (self.manifest.width, self.manifest.height);
        let read = |image: Image, kind: PngKind| {
            let path = self.path(info, image);
            let bytes = std::fs::read(&path).map_err(io(&path, "read the image"))?;
            decode_png(&bytes, kind, w, h, &path)
        };
        let prev_rgb = read(Image::Prev, PngKind::Rgb8)?;
        let rgb = read(Image::Rgb, PngKind::Rgb8)?;
        let depth = read(Image::Depth, PngKind::Gray16)?
            .chunks_exact(2)
            .map(|b| decode_depth(u16::from_be_bytes([b[0], b[1]])))
            .collect();
        Ok(Sample {
            width: w,
            height: h,
            prev_rgb,
            rgb,
            depth,
        })
    }
}

/// Depth in metres to its 16-bit PNG value: `round(m * 256)`, [`DEPTH_NO_RETURN`] for `inf`, NaN or
/// anything at or beyond [`DEPTH_MAX`]; negative depths read 0.
pub fn encode_depth(m: f32) -> u16 {
    if m.is_nan() || m >= DEPTH_MAX {
        DEPTH_NO_RETURN
    } else if m <= 0.0 {
        0
    } else {
        (m * DEPTH_SCALE).round() as u16
    }
}

/// A 16-bit depth PNG value to metres; `f32::INFINITY` for [`DEPTH_NO_RETURN`].
pub fn decode_depth(v: u16) -> f32 {
    if v == DEPTH_NO_RETURN {
        f32::INFINITY
    } else {
        v as f32 / DEPTH_SCALE
    }
}

/// The two kinds of PNG in a dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PngKind {
    /// 8-bit RGB.
    Rgb8,
    /// 16-bit grayscale (big-endian samples, as PNG stores them).
    Gray16,
}

impl PngKind {
    fn name(self) -> &'static str {
        match self {
            PngKind::Rgb8 => "8-bit RGB",
            PngKind::Gray16 => "16-bit grayscale",
        }
    }
    fn bytes_per_pixel(self) -> usize {
        match self {
            PngKind::Rgb8 => 3,
            PngKind::Gray16 => 2,
        }
    }
}

/// Encode raw image data (`kind`'s layout, row-major) as a PNG. Deterministic: the same pixels give the
/// same bytes. `path` only names the image in errors.
pub fn encode_png(
    data: &[u8],
    kind: PngKind,
    width: usize,
    height: usize,
    path: &Path,
) -> Result<Vec<u8>> {
    let buffer = |message: String| DatasetError::Buffer {
        path: path.to_owned(),
        width,
        height,
        message,
    };
    if data.len() != width * height * kind.bytes_per_pixel() {
        return Err(buffer(format!(
            "{} bytes for {} pixels of {}",
            data.len(),
            width * height,
            kind.name()
        )));
    }
    let mut out = Vec::with_capacity(data.len() / 2);
    {
        let mut e = png::Encoder::new(&mut out, width as u32, height as u32);
        match kind {
            PngKind::Rgb8 => {
                e.set_color(png::ColorType::Rgb);
                e.set_depth(png::BitDepth::Eight);
            }
            PngKind::Gray16 => {
                e.set_color(png::ColorType::Grayscale);
                e.set_depth(png::BitDepth::Sixteen);
            }
        }
        e.set_compression(png::Compression::Fast);
        let mut w = e.write_header().map_err(|e| buffer(e.to_string()))?;
        w.write_image_data(data)
            .map_err(|e| buffer(e.to_string()))?;
        w.finish().map_err(|e| buffer(e.to_string()))?;
    }
    Ok(out)
}

/// Decode a PNG that must be `kind` and `width` x `height`; returns its raw data (`kind`'s layout).
/// `path` names the file in errors.
pub fn decode_png(
    bytes: &[u8],
    kind: PngKind,
    width: usize,
    height: usize,
    path: &Path,
) -> Result<Vec<u8>> {
    let png_err = |e: png::DecodingError| DatasetError::Png {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let mut reader = png::Decoder::new(Cursor::new(bytes))
        .read_info()
        .map_err(png_err)?;
    let info = reader.info();
    let (w, h) = (info.width as usize, info.height as usize);
    let (color, depth) = (info.color_type, info.bit_depth);
    let ok = match kind {
        PngKind::Rgb8 => color == png::ColorType::Rgb && depth == png::BitDepth::Eight,
        PngKind::Gray16 => color == png::ColorType::Grayscale && depth == png::BitDepth::Sixteen,
    };
    if !ok {
        return Err(DatasetError::Kind {
            path: path.to_owned(),
            expected: kind.name(),
            found: format!("{color:?} with {} bits", depth as u8),
        });
    }
    if (w, h) != (width, height) {
        return Err(DatasetError::Size {
            path: path.to_owned(),
            expected: format!("{width}x{height}"),
            got: format!("{w}x{h}"),
        });
    }
    let mut buf = vec![0; width * height * kind.bytes_per_pixel()];
    reader.next_frame(&mut buf).map_err(png_err)?;
    Ok(buf)
}

/// A sample's three images, encoded and ready to write.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EncodedSample {
    pub prev: Vec<u8>,
    pub rgb: Vec<u8>,
    pub depth: Vec<u8>,
}

impl EncodedSample {
    /// Encode the previous and current RGB frames (3 bytes per pixel) and the planar depth (m).
    pub fn encode(
        width: usize,
        height: usize,
        prev_rgb: &[u8],
        rgb: &[u8],
        depth_m: &[f32],
    ) -> Result<EncodedSample> {
        let here = Path::new("<sample being encoded>");
        let depth: Vec<u8> = depth_m
            .iter()
            .flat_map(|&d| encode_depth(d).to_be_bytes())
            .collect();
        Ok(EncodedSample {
            prev: encode_png(prev_rgb, PngKind::Rgb8, width, height, here)?,
            rgb: encode_png(rgb, PngKind::Rgb8, width, height, here)?,
            depth: encode_png(&depth, PngKind::Gray16, width, height, here)?,
        })
    }

    /// Bytes of the three files.
    pub fn len(&self) -> usize {
        self.prev.len() + self.rgb.len() + self.depth.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Fills a dataset directory: samples are added (their files written at once), and [`Writer::commit`]
/// replaces the manifest atomically, so an interrupted writer leaves a manifest that lists only
/// samples whose files are complete.
pub struct Writer {
    root: PathBuf,
    manifest: Manifest,
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(io(&tmp, "write"))?;
    std::fs::rename(&tmp, path).map_err(io(path, "replace"))
}

impl Writer {
    /// Start a new dataset in `dir` (created if missing) with `manifest`'s recipe and no samples.
    /// A directory that is not empty is an error.
    pub fn create(dir: &Path, manifest: Manifest) -> Result<Writer> {
        std::fs::create_dir_all(dir).map_err(io(dir, "create the directory"))?;
        let mut entries = std::fs::read_dir(dir).map_err(io(dir, "list the directory"))?;
        if entries.next().is_some() {
            return Err(DatasetError::Directory {
                path: dir.to_owned(),
                message: "the directory is not empty; pass --resume to continue an interrupted \
                          dataset there, or choose another directory"
                    .into(),
            });
        }
        for s in Split::ALL {
            let d = dir.join(s.name());
            std::fs::create_dir_all(&d).map_err(io(&d, "create the directory"))?;
        }
        let w = Writer {
            root: dir.to_owned(),
            manifest: Manifest {
                complete: false,
                flights_decided: BTreeMap::new(),
                flight_ends: BTreeMap::new(),
                samples: Vec::new(),
                ..manifest
            },
        };
        w.commit()?;
        Ok(w)
    }

    /// Continue an interrupted dataset in `dir` whose recipe must equal `manifest`'s (the git revision
    /// may differ: the caller can compare [`Writer::manifest`]'s). Checks that every listed sample's
    /// files exist. A missing or empty directory starts a new dataset instead.
    pub fn resume(dir: &Path, manifest: Manifest) -> Result<Writer> {
        let path = dir.join(MANIFEST);
        if !path.exists() {
            let empty = match std::fs::read_dir(dir) {
                Ok(mut e) => e.next().is_none(),
                Err(_) => !dir.exists(),
            };
            if empty {
                return Writer::create(dir, manifest);
            }
            return Err(DatasetError::Directory {
                path: dir.to_owned(),
                message: format!(
                    "cannot resume: no {MANIFEST} here, and the directory is not empty"
                ),
            });
        }
        let old = Manifest::load(&path)?;
        if let Some(message) = old.recipe_difference(&manifest) {
            return Err(DatasetError::Mismatch { path, message });
        }
        // A commit killed between writing the new manifest and putting it in place leaves its
        // temporary file; the manifest in place is the last complete one.
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        if tmp.is_file() {
            std::fs::remove_file(&tmp).map_err(io(&tmp, "remove"))?;
        }
        for s in &old.samples {
            for image in Image::ALL {
                let p = s.path(dir, image);
                if !p.is_file() {
                    return Err(DatasetError::Directory {
                        path: p,
                        message: format!("listed in {MANIFEST} (sample {}) but missing", s.index),
                    });
                }
            }
        }
        for s in Split::ALL {
            let d = dir.join(s.name());
            std::fs::create_dir_all(&d).map_err(io(&d, "create the directory"))?;
        }
        Ok(Writer {
            root: dir.to_owned(),
            manifest: old,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Record how flight `flight` of `map` ended (committed with the next [`Writer::commit`]).
    pub fn set_flight_end(&mut self, map: &str, flight: usize, end: FlightEnd) {
        self.manifest
            .flight_ends
            .entry(map.to_string())
            .or_default()
            .insert(flight, end);
    }

    /// Write a sample's files and add it to the manifest (committed with the next [`Writer::commit`]).
    /// `info.index` is set to its position.
    pub fn add(&mut self, mut info: SampleInfo, files: &EncodedSample) -> Result<&SampleInfo> {
        info.index = self.manifest.samples.len();
        for (image, bytes) in [
            (Image::Prev, &files.prev),
            (Image::Rgb, &files.rgb),
            (Image::Depth, &files.depth),
        ] {
            let p = info.path(&self.root, image);
            std::fs::write(&p, bytes).map_err(io(&p, "write"))?;
        }
        self.manifest.samples.push(info);
        Ok(self.manifest.samples.last().expect("just pushed"))
    }

    /// Record that flights `0..n` of `map` have been decided.
    pub fn set_flights_decided(&mut self, map: &str, n: usize) {
        self.manifest.flights_decided.insert(map.into(), n);
    }

    /// Replace the manifest on disk with the current one, atomically.
    pub fn commit(&self) -> Result<()> {
        write_atomic(
            &self.root.join(MANIFEST),
            self.manifest.to_json().as_bytes(),
        )
    }

    /// Mark the dataset complete and commit it.
    pub fn finish(mut self) -> Result<Manifest> {
        self.manifest.complete = true;
        self.commit()?;
        Ok(self.manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("simrun-dataset-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn recipe(w: usize, h: usize) -> Manifest {
        Manifest::new(
            w,
            h,
            90.0,
            4242,
            5,
            40,
            SplitCounts {
                train: 2,
                val: 1,
                test: 0,
            },
            vec!["city".into()],
            "depth255",
            "abc",
            "test",
            serde_json::json!({"suite": "x"}),
        )
    }

    fn info(split: Split, flight: usize, tick: usize) -> SampleInfo {
        SampleInfo {
            index: 0,
            split,
            map: "city".into(),
            flight,
            tick,
            time: tick as f64 * 0.1,
            stem: SampleInfo::stem_for("city", flight, tick),
            pose: Pose {
                position: [1.0, 2.0, 3.5],
                rotation: [0.0, 0.0, 0.0, 1.0],
            },
            prev_pose: Pose::default(),
            taken_over: false,
        }
    }

    /// A manifest written before runs, takeover and flight ends existed reads with none of them
    /// (every tick flown by the method itself); a resume under another run names the key.
    #[test]
    fn old_manifests_read_as_the_default_recording_and_runs_are_compared_by_key() {
        let mut m = recipe(4, 4);
        m.samples.push(info(Split::Train, 0, 5));
        let text = m.to_json();
        assert!(
            !text.contains("taken_over") && !text.contains("\"run\""),
            "{text}"
        );
        let back: Manifest = serde_json::from_str(&text).unwrap();
        assert!(!back.samples[0].taken_over && back.run.is_none() && !back.takeover);
        assert_eq!(back.recipe_difference(&m), None);
        let mut flown = m.clone();
        flown.run = Some(serde_json::json!({"method": "ours", "suite": "ci"}));
        flown.takeover = true;
        flown.samples[0].taken_over = true;
        let back: Manifest = serde_json::from_str(&flown.to_json()).unwrap();
        assert_eq!((back.run.clone(), back.takeover), (flown.run.clone(), true));
        assert!(back.samples[0].taken_over);
        let e = m.recipe_difference(&flown).unwrap();
        assert!(e.contains("takeover"), "{e}");
        let mut other = flown.clone();
        other.run = Some(serde_json::json!({"method": "constant", "suite": "ci"}));
        let e = other.recipe_difference(&flown).unwrap();
        assert_eq!(e, "run.method is \"constant\" there, \"ours\" here");
        let e = m
            .recipe_difference(&Manifest {
                takeover: false,
                ..flown
            })
            .unwrap();
        assert!(e.contains("absent (the default recording)"), "{e}");
    }

    /// A small sample with recognisable pixels.
    fn pixels(w: usize, h: usize, k: u8) -> (Vec<u8>, Vec<u8>, Vec<f32>) {
        let prev = (0..w * h * 3).map(|i| (i as u8).wrapping_mul(k)).collect();
        let rgb = (0..w * h * 3).map(|i| (i as u8) ^ k).collect();
        let depth = (0..w * h)
            .map(|i| match i % 5 {
                0 => f32::INFINITY,
                1 => 300.0,
                _ => i as f32 * 0.37 + k as f32,
            })
            .collect();
        (prev, rgb, depth)
    }

    fn write_small(dir: &Path) -> Manifest {
        let (w, h) = (7, 5);
        let mut wr = Writer::create(dir, recipe(w, h)).unwrap();
        for (k, (split, flight, tick)) in [
            (Split::Train, 0, 5),
            (Split::Train, 0, 10),
            (Split::Val, 8, 5),
        ]
        .into_iter()
        .enumerate()
        {
            let (p, r, d) = pixels(w, h, k as u8 + 1);
            let e = EncodedSample::encode(w, h, &p, &r, &d).unwrap();
            wr.add(info(split, flight, tick), &e).unwrap();
        }
        wr.set_flights_decided("city", 9);
        wr.finish().unwrap()
    }

    #[test]
    fn depth_encoding() {
        assert_eq!(encode_depth(0.0), 0);
        assert_eq!(encode_depth(1.0), 256);
        assert_eq!(encode_depth(1.5 / 256.0), 2); // rounds half away from zero
        assert_eq!(encode_depth(10.001), 2560);
        assert_eq!(encode_depth(255.98), 65531);
        assert_eq!(encode_depth(255.989), 65533);
        assert_eq!(encode_depth(255.99), DEPTH_NO_RETURN);
        assert_eq!(encode_depth(1e6), DEPTH_NO_RETURN);
        assert_eq!(encode_depth(f32::INFINITY), DEPTH_NO_RETURN);
        assert_eq!(encode_depth(f32::NAN), DEPTH_NO_RETURN);
        assert_eq!(encode_depth(-1.0), 0);
        assert_eq!(decode_depth(DEPTH_NO_RETURN), f32::INFINITY);
        assert_eq!(decode_depth(256), 1.0);
        assert_eq!(decode_depth(65533), 65533.0 / 256.0);
        for d in [0.3f32, 1.0, 7.77, 42.0, 100.123, 255.9] {
            assert!(
                (decode_depth(encode_depth(d)) - d).abs() <= 0.5 / 256.0,
                "{d}"
            );
        }
    }

    #[test]
    fn write_read_round_trip() {
        let dir = tmp("roundtrip");
        let written = write_small(&dir);
        let ds = Dataset::open(&dir).unwrap();
        assert_eq!(ds.manifest, written);
        assert!(ds.manifest.complete);
        assert_eq!(ds.manifest.flights_decided["city"], 9);
        assert_eq!(ds.samples(Split::Train).len(), 2);
        assert_eq!(ds.samples(Split::Val).len(), 1);
        assert!(ds.samples(Split::Test).is_empty());
        assert_eq!(
            ds.manifest.counts(),
            SplitCounts {
                train: 2,
                val: 1,
                test: 0
            }
        );
        for (k, s) in ds.manifest.samples.iter().enumerate() {
            assert_eq!(s.index, k);
            let got = ds.load(s).unwrap();
            let (p, r, d) = pixels(7, 5, k as u8 + 1);
            assert_eq!((got.width, got.height), (7, 5));
            assert_eq!(got.prev_rgb, p);
            assert_eq!(got.rgb, r);
            for (a, b) in got.depth.iter().zip(&d) {
                if *b >= DEPTH_MAX {
                    assert_eq!(*a, f32::INFINITY);
                } else {
                    assert!((a - b).abs() <= 0.5 / 256.0, "{a} vs {b}");
                }
            }
        }
        let v = ds.samples(Split::Val)[0];
        assert!(
            ds.path(v, Image::Depth)
                .ends_with("val/city_00008_0005_depth.png")
        );
        // The manifest is plain JSON with one sample per line.
        let text = std::fs::read_to_string(dir.join(MANIFEST)).unwrap();
        assert_eq!(text.lines().filter(|l| l.contains("\"stem\"")).count(), 3);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["samples"][2]["split"], "val");
        assert_eq!("val".parse::<Split>().unwrap(), Split::Val);
        assert_eq!(Split::Test.to_string(), "test");
        assert!("training".parse::<Split>().is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn writing_is_deterministic() {
        let (a, b) = (tmp("det-a"), tmp("det-b"));
        write_small(&a);
        write_small(&b);
        for entry in [
            "manifest.json",
            "train/city_00000_0010_rgb.png",
            "val/city_00008_0005_depth.png",
        ] {
            assert_eq!(
                std::fs::read(a.join(entry)).unwrap(),
                std::fs::read(b.join(entry)).unwrap()
            );
        }
        std::fs::remove_dir_all(&a).unwrap();
        std::fs::remove_dir_all(&b).unwrap();
    }

    #[test]
    fn truncated_missing_and_wrong_images_name_the_file() {
        let dir = tmp("truncated");
        write_small(&dir);
        let ds = Dataset::open(&dir).unwrap();
        let s = &ds.manifest.samples[1];
        let rgb = ds.path(s, Image::Rgb);
        let bytes = std::fs::read(&rgb).unwrap();
        std::fs::write(&rgb, &bytes[..bytes.len() / 2]).unwrap();
        let e = ds.load(s).unwrap_err().to_string();
        assert!(
            e.contains("city_00000_0010_rgb.png") && e.contains("PNG"),
            "{e}"
        );
        std::fs::write(&rgb, &bytes[..20]).unwrap();
        let e = ds.load(s).unwrap_err().to_string();
        assert!(e.contains("city_00000_0010_rgb.png"), "{e}");

        std::fs::write(&rgb, &bytes).unwrap();
        assert!(ds.load(s).is_ok());
        let depth = ds.path(s, Image::Depth);
        std::fs::remove_file(&depth).unwrap();
        let e = ds.load(s).unwrap_err().to_string();
        assert!(
            e.contains("city_00000_0010_depth.png") && e.contains("cannot read"),
            "{e}"
        );

        // Wrong size, and an RGB file where depth belongs.
        let other = ds.path(&ds.manifest.samples[0], Image::Rgb);
        let small = encode_png(&[0; 4 * 3 * 3], PngKind::Rgb8, 4, 3, &other).unwrap();
        std::fs::write(&rgb, small).unwrap();
        let e = ds.load(s).unwrap_err().to_string();
        assert!(
            e.contains("city_00000_0010_rgb.png") && e.contains("4x3") && e.contains("7x5"),
            "{e}"
        );
        std::fs::copy(&other, &depth).unwrap();
        std::fs::copy(&other, &rgb).unwrap();
        let e = ds.load(s).unwrap_err().to_string();
        assert!(
            e.contains("city_00000_0010_depth.png") && e.contains("16-bit grayscale"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_garbled_and_incomplete_manifests_are_clear_errors() {
        let dir = tmp("manifest");
        let e = Dataset::open(&dir).unwrap_err().to_string();
        assert!(
            e.contains("manifest.json") && e.contains("cannot read"),
            "{e}"
        );
        write_small(&dir);
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, &text[..text.len() / 2]).unwrap();
        let e = Dataset::open(&dir).unwrap_err().to_string();
        assert!(
            e.contains("manifest.json") && e.contains("not a valid"),
            "{e}"
        );
        std::fs::write(&path, "{\"hello\": 1}").unwrap();
        let e = Dataset::open(&dir).unwrap_err().to_string();
        assert!(
            e.contains("manifest.json") && e.contains("missing field"),
            "{e}"
        );
        std::fs::write(&path, text.replace("\"version\": 1", "\"version\": 99")).unwrap();
        let e = Dataset::open(&dir).unwrap_err().to_string();
        assert!(e.contains("version 99"), "{e}");
        std::fs::write(&path, text.replace("city_00000_0010", "../../etc")).unwrap();
        let e = Dataset::open(&dir).unwrap_err().to_string();
        assert!(e.contains("bad stem"), "{e}");
        std::fs::write(
            &path,
            text.replace("\"complete\": true", "\"complete\": false"),
        )
        .unwrap();
        let e = Dataset::open(&dir).unwrap_err().to_string();
        assert!(e.contains("incomplete") && e.contains("--resume"), "{e}");
        assert_eq!(
            Dataset::open_incomplete(&dir)
                .unwrap()
                .manifest
                .samples
                .len(),
            3
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn create_refuses_a_non_empty_directory_and_resume_checks_the_recipe() {
        let dir = tmp("resume");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), "x").unwrap();
        let e = Writer::create(&dir, recipe(7, 5))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("not empty") && e.contains("--resume"), "{e}");
        let e = Writer::resume(&dir, recipe(7, 5))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("no manifest.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();

        write_small(&dir);
        let mut other = recipe(7, 5);
        other.seed = 1;
        let e = Writer::resume(&dir, other).err().unwrap().to_string();
        assert!(e.contains("seed is 4242 there, 1 here"), "{e}");
        // A commit killed before its rename left the new manifest's temporary file: resuming
        // keeps the manifest in place and removes it.
        let torn = dir.join(format!("{MANIFEST}.tmp"));
        std::fs::write(&torn, "{\"torn").unwrap();
        let w = Writer::resume(&dir, recipe(7, 5)).unwrap();
        assert_eq!(w.manifest().samples.len(), 3);
        assert!(!torn.exists());
        let gone = w.manifest().samples[2].path(&dir, Image::Prev);
        std::fs::remove_file(&gone).unwrap();
        let e = Writer::resume(&dir, recipe(7, 5))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("city_00008_0005_prev.png") && e.contains("missing"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
        // Resuming into nothing starts afresh.
        let w = Writer::resume(&dir, recipe(7, 5)).unwrap();
        assert!(w.manifest().samples.is_empty() && dir.join(MANIFEST).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
