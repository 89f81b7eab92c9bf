//! Wiring `simrun-record` into runs: `--record DIR` (MCAP per flight), `--record-flights`,
//! `--record-collisions`, `--frames DIR` (contact sheet and top-down map per recorded flight).

use anyhow::{Context, Result, bail};
use glam::Vec3;
use simrun_camera::{CameraPose, Frame};
use simrun_harness::{FlightRecord, Observer, ObserverError, Route};
use simrun_physics::DroneState;
use simrun_planner::{Decision, PlannerConfig};
use simrun_record::{FlightRecorder, MapPath, SheetTick, contact_sheet, top_down_map};
use simrun_world::World;
use std::path::PathBuf;

/// What to record: with the `cli` feature, also the command line's recording options (their ids
/// are prefixed, as a run's own `flights` is another option).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct RecordOpts {
    /// Write an MCAP recording (Foxglove schemas) of each recorded flight into DIR.
    #[cfg_attr(
        feature = "cli",
        arg(id = "record_dir", long = "record", value_name = "DIR")
    )]
    pub dir: Option<PathBuf>,
    /// Write a PNG contact sheet and a top-down map of each recorded flight into DIR.
    #[cfg_attr(
        feature = "cli",
        arg(id = "record_frames", long = "frames", value_name = "DIR")
    )]
    pub frames: Option<PathBuf>,
    /// Flights to record, by index: `--record-flights 0,5,17`.
    #[cfg_attr(
        feature = "cli",
        arg(
            id = "record_flights",
            long = "record-flights",
            value_delimiter = ',',
            value_name = "I,J,..."
        )
    )]
    pub flights: Vec<usize>,
    /// Record every flight that collided (flown again with the recorder attached: flights are
    /// deterministic).
    #[cfg_attr(
        feature = "cli",
        arg(id = "record_collisions", long = "record-collisions")
    )]
    pub collisions: bool,
    /// Chunk compression of recordings: zstd (level 1), lz4 or none. On the development machine lz4
    /// costs the same CPU time as zstd for 25 % larger files.
    #[cfg_attr(
        feature = "cli",
        arg(
            id = "record_compression",
            long = "record-compression",
            value_enum,
            default_value = "zstd"
        )
    )]
    pub compression: simrun_record::Compression,
}

impl Default for RecordOpts {
    fn default() -> Self {
        RecordOpts {
            dir: None,
            frames: None,
            flights: vec![],
            collisions: false,
            compression: simrun_record::RecordOptions::default().compression,
        }
    }
}

impl RecordOpts {
    /// The command-line words that give these options (what a Slurm task passes on).
    pub fn args(&self) -> Vec<String> {
        let mut v = vec![];
        let mut path = |flag: &str, p: &Option<PathBuf>| {
            if let Some(p) = p {
                v.extend([flag.to_string(), p.display().to_string()]);
            }
        };
        path("--record", &self.dir);
        path("--frames", &self.frames);
        if !self.flights.is_empty() {
            let list: Vec<String> = self.flights.iter().map(|i| i.to_string()).collect();
            v.extend(["--record-flights".into(), list.join(",")]);
        }
        if self.collisions {
            v.push("--record-collisions".into());
        }
        v.extend([
            "--record-compression".into(),
            self.compression.name().into(),
        ]);
        v
    }

    pub fn active(&self) -> bool {
        self.dir.is_some() || self.frames.is_some()
    }

    pub fn validate(&self) -> Result<()> {
        if !self.active() && (self.collisions || !self.flights.is_empty()) {
            bail!("--record-flights and --record-collisions need --record DIR or --frames DIR");
        }
        if self.active() && !self.collisions && self.flights.is_empty() {
            bail!("--record/--frames need --record-flights I,J,... or --record-collisions");
        }
        Ok(())
    }

    /// [`RecordOpts::validate`], and the output directories created, so that a recording that
    /// cannot be made is an error before any flight (not at the first recorded flight's first tick).
    pub fn prepare(&self) -> Result<()> {
        self.validate()?;
        for (flag, dir) in [("--record", &self.dir), ("--frames", &self.frames)] {
            let Some(dir) = dir else { continue };
            if dir.exists() && !dir.is_dir() {
                bail!("{flag} {}: is a file, not a directory", dir.display());
            }
            std::fs::create_dir_all(dir).with_context(|| {
                format!("{flag} {}: cannot create the directory", dir.display())
            })?;
        }
        Ok(())
    }
}

/// The observer of one recorded flight.
pub struct FlightObserver {
    recorder: Option<FlightRecorder>,
    /// A recording that could not be created: the flight fails with it at its first tick.
    failed: Option<ObserverError>,
    planner: PlannerConfig,
    frames: Option<PathBuf>,
    stem: String,
    world: Option<World>,
    sheet: Vec<SheetTick>,
    ticks: usize,
    path: Vec<[f32; 2]>,
    start: [f32; 2],
    goal: [f32; 2],
    /// The method's optical flow of this tick (colour wheel, network size), when it uses flow.
    flow: Option<(usize, usize, Vec<u8>)>,
    /// `flow` resized to the frame.
    flow_frame: Vec<u8>,
}

impl FlightObserver {
    pub fn new(
        opts: &RecordOpts,
        map: &str,
        method: &str,
        planner: PlannerConfig,
        world: &World,
        route: &Route,
        meta: serde_json::Value,
    ) -> Self {
        let stem = format!("{map}-{method}-{:04}", route.index);
        let mut failed = None;
        let recorder = opts.dir.as_ref().and_then(|dir| {
            if let Err(e) = std::fs::create_dir_all(dir) {
                failed = Some(ObserverError::new(format!(
                    "recording: cannot create {}: {e}",
                    dir.display()
                )));
                return None;
            }
            let path = dir.join(format!("{stem}.mcap"));
            FlightRecorder::create_with(
                &path,
                world,
                Vec3::from_array(route.start),
                Vec3::from_array(route.goal),
                meta,
                simrun_record::RecordOptions {
                    compression: opts.compression,
                    ..Default::default()
                },
            )
            .map_err(|e| failed = Some(ObserverError::new(format!("recording: {e}"))))
            .ok()
        });
        FlightObserver {
            recorder,
            failed,
            planner,
            frames: opts.frames.clone(),
            stem,
            world: opts.frames.as_ref().map(|_| world.clone()),
            sheet: Vec::new(),
            ticks: 0,
            path: Vec::new(),
            start: [route.start[0], route.start[1]],
            goal: [route.goal[0], route.goal[1]],
            flow: None,
            flow_frame: Vec::new(),
        }
    }

    /// Resize this tick's flow picture (`flow`) into `flow_frame` at the frame's size, nearest
    /// neighbour (for the contact sheet, whose columns share one size).
    fn flow_at_frame_size(&mut self, w: usize, h: usize) -> bool {
        let Some((fw, fh, rgb)) = &self.flow else {
            return false;
        };
        let (fw, fh) = (*fw, *fh);
        self.flow_frame.clear();
        for y in 0..h {
            let sy = y * fh / h;
            for x in 0..w {
                let p = (sy * fw + x * fw / w) * 3;
                self.flow_frame.extend_from_slice(&rgb[p..p + 3]);
            }
        }
        true
    }
}

/// Ticks kept for the contact sheet: one per second of flight, thinned to at most this many rows.
const SHEET_ROWS: usize = 8;

impl Observer for FlightObserver {
    fn wants_rgb(&self) -> bool {
        true
    }

    fn flow(&mut self, flow: &simrun_methods::FlowField) {
        let rgb = simrun_flow::vis::flow_to_rgb(flow, None);
        self.flow = Some((flow.width, flow.height, rgb));
    }

    fn tick(
        &mut self,
        state: &DroneState,
        pose: &CameraPose,
        frame: &Frame,
        estimate: &[f32],
        decision: &Decision,
    ) -> Result<(), ObserverError> {
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        let section = self
            .planner
            .section(decision.row, decision.col, frame.width, frame.height);
        let flow = self.flow.take();
        let image = flow
            .as_ref()
            .map(|(width, height, rgb)| simrun_record::FlowImage {
                width: *width,
                height: *height,
                rgb,
            });
        if let Some(r) = self.recorder.as_mut() {
            r.tick(state, pose, frame, estimate, decision, section, image)
                .map_err(|e| ObserverError::new(format!("recording: {e}")))?;
        }
        self.flow = flow;
        self.path.push([state.position.x, state.position.y]);
        if self.frames.is_some() && self.ticks.is_multiple_of(10) {
            let has_flow = self.flow_at_frame_size(frame.width, frame.height);
            let flow_frame = std::mem::take(&mut self.flow_frame);
            let flow = has_flow.then_some(flow_frame.as_slice());
            let label = format!(
                "section ({}, {}){}",
                decision.row,
                decision.col,
                if decision.centre { ", to goal" } else { "" }
            );
            self.sheet.push(SheetTick::capture(
                state.time, frame, estimate, flow, section, label,
            ));
            self.flow_frame = flow_frame;
        }
        self.flow = None;
        self.ticks += 1;
        Ok(())
    }

    fn finish(&mut self, record: &FlightRecord) -> Result<(), ObserverError> {
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        if let Some(r) = self.recorder.take() {
            let v = serde_json::to_value(record)
                .map_err(|e| ObserverError::new(format!("recording: {e}")))?;
            r.finish(&v)
                .map_err(|e| ObserverError::new(format!("recording: {e}")))?;
        }
        if let (Some(dir), Some(world)) = (&self.frames, &self.world) {
            std::fs::create_dir_all(dir).map_err(|e| {
                ObserverError::new(format!("recording: cannot create {}: {e}", dir.display()))
            })?;
            // Evenly thinned rows, always including the last captured tick.
            let n = self.sheet.len();
            let rows: Vec<SheetTick> = if n <= SHEET_ROWS {
                std::mem::take(&mut self.sheet)
            } else {
                (0..SHEET_ROWS)
                    .map(|k| self.sheet[k * (n - 1) / (SHEET_ROWS - 1)].clone())
                    .collect()
            };
            if !rows.is_empty() {
                contact_sheet(&dir.join(format!("{}-sheet.png", self.stem)), &rows)
                    .map_err(|e| ObserverError::new(format!("recording: {e}")))?;
            }
            let path = MapPath {
                points: std::mem::take(&mut self.path),
                start: self.start,
                goal: self.goal,
                collision: record
                    .collision
                    .as_ref()
                    .map(|c| [c.position[0], c.position[1]]),
            };
            top_down_map(&dir.join(format!("{}-map.png", self.stem)), world, &[path])
                .map_err(|e| ObserverError::new(format!("recording: {e}")))?;
        }
        Ok(())
    }
}

#[cfg(all(test, feature = "cli"))]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        rec: RecordOpts,
    }

    /// The words a Slurm task is given read back to the same options.
    #[test]
    fn the_recording_options_round_trip_through_their_words() {
        let opts = RecordOpts {
            dir: Some("rec dir".into()),
            frames: Some("pics".into()),
            flights: vec![1, 5],
            collisions: true,
            compression: simrun_record::Compression::Lz4,
        };
        let back = |o: &RecordOpts| {
            Cli::parse_from(std::iter::once("simrun".to_string()).chain(o.args())).rec
        };
        assert_eq!(format!("{:?}", back(&opts)), format!("{opts:?}"));
        let none = RecordOpts::default();
        assert_eq!(format!("{:?}", back(&none)), format!("{none:?}"));
    }
}
