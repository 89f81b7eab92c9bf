//! # simrun-record
//!
//! Makes flights replayable and results visible.
//!
//! This crate owns:
//! - **recordings**: one [MCAP](https://mcap.dev) file per flight, written by [`FlightRecorder`] with
//!   Foxglove's well-known schemas (protobuf encoding, the schemas and their descriptors taken from the
//!   official `foxglove` SDK crate) so the Foxglove app opens it with no setup, plus two JSON-schema
//!   messages of our own (`/planner/decision`, `/outcome`) and `/drone/state`; and [`inspect`], which
//!   summarises a recording (topics, counts, duration, outcome) and reports a truncated or corrupt file as
//!   a [`RecordError`] naming the file, never a panic. The topics are listed in [`topics`] and in the
//!   crate's `README.md`;
//! - **pictures**: [`contact_sheet`] (one row per chosen tick: RGB | depth | estimate | flow | RGB with the
//!   planner's chosen section) and [`top_down_map`] (a world seen from above with flown paths, starts,
//!   goals and collisions), written as PNG;
//! - **plots**: [`rate_plot`], collision rate per map and method with 95 % interval bars, as SVG and PNG
//!   (text drawn with an embedded DejaVu Sans, so no system fonts are needed), and [`scatter_plot`],
//!   labelled rates against a quantity in side-by-side panels with one series drawn as a curve, and
//!   [`line_plot`], named series of points joined as lines (the learning curves).
//!
//! It reads worlds, camera frames and poses, planner decisions and drone states, but must not know the
//! physics internals, the harness (it takes a flight's outcome as `serde_json::Value`) or the command
//! line: the harness decides what to record and the `simrun` binary wires the flags.
//!
//! ## Conventions
//! Timestamps are simulation time in nanoseconds (log time = publish time = the tick's `DroneState::time`).
//! World frame `world`: metres, `z` up. `drone`: the body (x forward, y left, z up). `camera`: the
//! optical frame Foxglove expects for images (x right, y down, z forward), placed by the camera pose.

mod colormap;
mod inspect;
mod lines;
mod pictures;
mod plot;
mod recorder;
mod scatter;
mod schemas;

pub use colormap::{depth_to_rgb, turbo};
pub use inspect::{RecordingSummary, TopicSummary, inspect};
pub use lines::{LineChart, Series, line_plot, line_plot_with_reference};
pub use pictures::{
    MAP_SIDE, MapPath, SHEET_COLUMNS, SheetTick, contact_sheet, contact_sheet_size, kind_colour,
    top_down_map, top_down_map_size,
};
pub use plot::{PlotText, RateRow, rate_plot, rate_plot_with};
pub use recorder::{Compression, FlightRecorder, FlowImage, RecordOptions, topics};
pub use scatter::{Panel, ScatterPoint, scatter_plot};

use std::path::{Path, PathBuf};

/// Something went wrong reading or writing a recording, picture or plot; always names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused to write.
    #[error("{path}: cannot write MCAP: {message}")]
    Write { path: PathBuf, message: String },
    /// The file is not a complete, valid recording (truncated, corrupt, not MCAP).
    #[error("{path}: not a valid MCAP recording: {message}")]
    Corrupt { path: PathBuf, message: String },
    /// The caller passed data that cannot be recorded or drawn (mismatched sizes, empty input, ...).
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// Encoding a PNG or drawing a plot failed.
    #[error("{path}: cannot draw: {message}")]
    Draw { path: PathBuf, message: String },
    /// The background writer thread died.
    #[error("{path}: recorder thread failed: {message}")]
    Thread { path: PathBuf, message: String },
}

impl RecordError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        RecordError::Io {
            path: path.to_owned(),
            source,
        }
    }
    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> Self {
        RecordError::Invalid {
            path: path.to_owned(),
            message: message.into(),
        }
    }
    pub(crate) fn draw(path: &Path, message: impl std::fmt::Display) -> Self {
        RecordError::Draw {
            path: path.to_owned(),
            message: message.to_string(),
        }
    }
}

/// Write an RGB8 image as PNG (fast compression).
pub(crate) fn write_png_rgb(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
) -> Result<(), RecordError> {
    debug_assert_eq!(rgb.len(), width * height * 3);
    let file = std::fs::File::create(path).map_err(|e| RecordError::io(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header().map_err(|e| RecordError::draw(path, e))?;
    w.write_image_data(rgb)
        .map_err(|e| RecordError::draw(path, e))?;
    w.finish().map_err(|e| RecordError::draw(path, e))?;
    Ok(())
}
