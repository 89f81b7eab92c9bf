//! Test-frame lists and the raw layout's paths.
//!
//! A list has one frame per line, `DATE/DRIVE FRAME SIDE` (`2011_09_26/2011_09_26_drive_0002_sync
//! 0000000069 l`), the format the Eigen-split literature shares; `l` is the left colour camera
//! (`image_02`), `r` the right (`image_03`). Blank lines and lines starting with `#` are skipped.

use std::path::{Path, PathBuf};

use crate::KittiError;

/// The Eigen et al. 2014 test split: 697 frames of 28 drives (left camera), as the Eigen-split
/// literature lists it (here in the layout of monodepth2's `splits/eigen/test_files.txt`).
pub const EIGEN_TEST: &str = include_str!("../data/eigen_test_files.txt");

/// A list by name: `eigen` (the embedded [`EIGEN_TEST`]) or the path of a list file; with how a
/// report names it.
pub fn load(name: &str) -> Result<(Vec<Entry>, String), KittiError> {
    if name == "eigen" {
        let entries = parse(EIGEN_TEST, Path::new("eigen split"))?;
        return Ok((entries, "the Eigen test split (697 frames)".into()));
    }
    let path = PathBuf::from(name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        KittiError::file(
            &path,
            format!("neither `eigen` nor a readable list file ({e})"),
        )
    })?;
    Ok((parse(&text, &path)?, format!("`{}`", path.display())))
}

/// One test frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entry {
    /// `2011_09_26`.
    pub date: String,
    /// `2011_09_26_drive_0002_sync`.
    pub drive: String,
    /// Frame number (file names have ten digits).
    pub frame: u32,
    /// 2 (left, `l`) or 3 (right, `r`).
    pub camera: u8,
}

impl Entry {
    fn frame_name(&self, frame: u32) -> String {
        format!("{frame:010}")
    }
    fn drive_dir(&self, root: &Path) -> PathBuf {
        root.join(&self.date).join(&self.drive)
    }
    /// The colour image of this frame.
    pub fn image(&self, root: &Path) -> PathBuf {
        self.image_of(root, self.frame)
    }
    /// The colour image of another frame of the same drive and camera.
    pub fn image_of(&self, root: &Path, frame: u32) -> PathBuf {
        self.drive_dir(root)
            .join(format!("image_0{}", self.camera))
            .join("data")
            .join(format!("{}.png", self.frame_name(frame)))
    }
    /// The velodyne scan of this frame.
    pub fn velodyne(&self, root: &Path) -> PathBuf {
        self.drive_dir(root)
            .join("velodyne_points")
            .join("data")
            .join(format!("{}.bin", self.frame_name(self.frame)))
    }
    /// The annotated depth map (KITTI depth's `proj_depth/groundtruth`), placed in the drive folder.
    pub fn annotated(&self, root: &Path) -> PathBuf {
        self.drive_dir(root)
            .join("proj_depth")
            .join("groundtruth")
            .join(format!("image_0{}", self.camera))
            .join(format!("{}.png", self.frame_name(self.frame)))
    }
    /// The folder of the calibration files.
    pub fn calib_dir(&self, root: &Path) -> PathBuf {
        root.join(&self.date)
    }
    /// `DATE/DRIVE FRAME` for messages.
    pub fn label(&self) -> String {
        format!(
            "{}/{} {}",
            self.date,
            self.drive,
            self.frame_name(self.frame)
        )
    }
}

/// Parse a list; `path` names it in errors (with the line number). A frame listed twice is an
/// error naming both lines.
pub fn parse(text: &str, path: &Path) -> Result<Vec<Entry>, KittiError> {
    let mut out = Vec::new();
    // Each frame's first line: a frame listed twice would be counted twice in every metric.
    let mut first_line = std::collections::HashMap::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = |why: &str| {
            KittiError::file(
                path,
                format!(
                    "line {}: {why}: `{line}` (want `DATE/DRIVE FRAME l|r`)",
                    k + 1
                ),
            )
        };
        let parts: Vec<&str> = line.split_whitespace().collect();
        if parts.len() != 3 {
            return Err(bad("three fields expected"));
        }
        let (date, drive) = parts[0]
            .split_once('/')
            .filter(|(d, r)| !d.is_empty() && !r.is_empty() && !r.contains('/'))
            .ok_or_else(|| bad("the first field is not DATE/DRIVE"))?;
        if !drive.starts_with(date) {
            return Err(bad("the drive does not belong to the date"));
        }
        let frame: u32 = parts[1]
            .parse()
            .map_err(|_| bad("the frame is not a number"))?;
        let camera = match parts[2] {
            "l" => 2,
            "r" => 3,
            _ => return Err(bad("the side is not `l` or `r`")),
        };
        if let Some(earlier) = first_line.insert((parts[0], frame, camera), k + 1) {
            return Err(bad(&format!("the frame of line {earlier} again")));
        }
        out.push(Entry {
            date: date.to_string(),
            drive: drive.to_string(),
            frame,
            camera,
        });
    }
    if out.is_empty() {
        return Err(KittiError::file(path, "the list has no frames"));
    }
    Ok(out)
}
