//! # simrun-kitti
//!
//! KITTI's raw data, read for depth evaluation (the paper's Table 2), for users who have it:
//! - [`split`]: the list of test frames (the Eigen et al. split of 697 frames is embedded,
//!   [`split::EIGEN_TEST`]) and where each frame's files lie in the raw layout
//!   (`DATE/DATE_drive_NNNN_sync/image_02/data/FRAME.png`, `velodyne_points/data/FRAME.bin`, the
//!   calibration files in `DATE/`, the annotated maps under `proj_depth/groundtruth/image_02/`);
//! - [`calib`]: `calib_cam_to_cam.txt` and `calib_velo_to_cam.txt`, and the projection of velodyne
//!   points into a depth map ([`calib::Calib::depth_map`]) with the conventions of the KITTI
//!   development kit as the Eigen-split literature uses them;
//! - [`io`]: images, velodyne scans and annotated depth maps from disk, every error naming its file;
//! - [`eval`]: the evaluation protocol: Garg's crop, the 80 m cap, optional median scaling, and the
//!   per-image metrics (RMSE, Rel, delta 1-3, and the usual Sq Rel and RMSE log) averaged over images.
//!
//! It knows files, matrices and depth maps. It must not know networks, the simulator or the harness:
//! callers hand it predictions as depth maps in metres.

pub mod calib;
pub mod eval;
pub mod io;
pub mod split;

use std::path::PathBuf;

/// A problem with one KITTI file.
#[derive(Debug, thiserror::Error)]
pub enum KittiError {
    #[error("{path}: {problem}")]
    File { path: PathBuf, problem: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl KittiError {
    pub(crate) fn file(path: impl Into<PathBuf>, problem: impl Into<String>) -> KittiError {
        KittiError::File {
            path: path.into(),
            problem: problem.into(),
        }
    }
}

/// A depth map in metres, row-major, `0` where there is no ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl DepthMap {
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }
}

/// An 8-bit RGB image, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Rgb {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

/// Where a frame's ground truth comes from (with the `cli` feature, `--gt`'s values).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum GroundTruth {
    /// Velodyne scans projected with the calibration files (the Eigen split's usual truth).
    Velodyne,
    /// KITTI depth's annotated maps (denser and cleaner), placed as
    /// DRIVE/proj_depth/groundtruth/image_02/FRAME.png.
    Annotated,
}

/// One test frame, loaded.
#[derive(Clone, Debug)]
pub struct Sample {
    pub image: Rgb,
    /// The frame before it in the drive, when its image exists (for methods that read optical flow).
    pub previous: Option<Rgb>,
    pub truth: DepthMap,
}

/// Load a list entry from the raw layout under `root`; every missing or bad file is an error naming
/// it and the entry.
pub fn load_sample(
    root: &std::path::Path,
    entry: &split::Entry,
    truth: GroundTruth,
) -> Result<Sample, KittiError> {
    let image_path = entry.image(root);
    if !image_path.is_file() {
        return Err(KittiError::file(
            &image_path,
            format!("list entry `{}` has no image here", entry.label()),
        ));
    }
    let image = io::read_image(&image_path)?;
    let previous = match entry.frame.checked_sub(1) {
        Some(f) if entry.image_of(root, f).is_file() => {
            let prev = io::read_image(&entry.image_of(root, f))?;
            ((prev.width, prev.height) == (image.width, image.height)).then_some(prev)
        }
        _ => None,
    };
    let truth = match truth {
        GroundTruth::Velodyne => {
            let calib = calib::Calib::read(&entry.calib_dir(root), entry.camera)?;
            let scan = entry.velodyne(root);
            if !scan.is_file() {
                return Err(KittiError::file(
                    &scan,
                    format!("list entry `{}` has no velodyne scan here", entry.label()),
                ));
            }
            calib.depth_map(&io::read_velodyne(&scan)?)
        }
        GroundTruth::Annotated => {
            let path = entry.annotated(root);
            if !path.is_file() {
                return Err(KittiError::file(
                    &path,
                    format!(
                        "list entry `{}` has no annotated depth map here (KITTI depth's proj_depth/groundtruth, placed in the drive's folder)",
                        entry.label()
                    ),
                ));
            }
            io::read_annotated(&path)?
        }
    };
    if (truth.width, truth.height) != (image.width, image.height) {
        return Err(KittiError::file(
            entry.image(root),
            format!(
                "the image is {}x{} but its ground truth {}x{}",
                image.width, image.height, truth.width, truth.height
            ),
        ));
    }
    Ok(Sample {
        image,
        previous,
        truth,
    })
}
