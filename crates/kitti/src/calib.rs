//! Calibration files and the projection of velodyne points into a camera's depth map.
//!
//! `calib_cam_to_cam.txt` gives each rectified camera's size `S_rect_0c` (width, height) and 3x4
//! projection `P_rect_0c`, and the rectifying rotation `R_rect_00`; `calib_velo_to_cam.txt` gives the
//! velodyne-to-camera-0 rotation `R` and translation `T`. A point `X` of the scan (forward, left, up,
//! metres) lands at `P_rect_0c * R_rect_00 * [R T] * [X; 1] = (a, b, d)`: pixel `(a/d, b/d)`, depth
//! `d`. Following the KITTI development kit's Matlab code (and the Eigen-split literature that
//! reproduces it), a pixel's indices are `round(a/d) - 1` and `round(b/d) - 1` (rounding half to
//! even), points behind the scanner (`forward < 0`) are dropped, a pixel hit by several points keeps
//! the nearest, and negative depths become 0 (no ground truth).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::{DepthMap, KittiError};

/// What the projection of one camera needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Calib {
    /// Rectified image size (width, height).
    pub size: (usize, usize),
    /// `P_rect_0c * R_rect_00 * [R T]`, 3x4, row-major.
    pub velo_to_image: [[f64; 4]; 3],
}

fn read_file(path: &Path) -> Result<HashMap<String, Vec<f64>>, KittiError> {
    let text = std::fs::read_to_string(path).map_err(|source| KittiError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = HashMap::new();
    for line in text.lines() {
        let Some((key, values)) = line.split_once(':') else {
            continue;
        };
        // Non-numeric entries (calib_time, corner_dist) are not needed.
        let nums: Result<Vec<f64>, _> = values.split_whitespace().map(str::parse).collect();
        if let Ok(nums) = nums
            && !nums.is_empty()
        {
            out.insert(key.trim().to_string(), nums);
        }
    }
    Ok(out)
}

fn get<'a>(
    map: &'a HashMap<String, Vec<f64>>,
    key: &str,
    n: usize,
    path: &Path,
) -> Result<&'a [f64], KittiError> {
    let v = map
        .get(key)
        .ok_or_else(|| KittiError::file(path, format!("no `{key}` entry")))?;
    if v.len() != n {
        return Err(KittiError::file(
            path,
            format!("`{key}` has {} numbers, not {n}", v.len()),
        ));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(KittiError::file(path, format!("`{key}` is not finite")));
    }
    Ok(v)
}

/// 4x4 times 4x4, row-major.
fn mul4(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

impl Calib {
    /// Read the two calibration files of the date folder `dir` for camera `camera` (2 or 3).
    pub fn read(dir: &Path, camera: u8) -> Result<Calib, KittiError> {
        let cam_path: PathBuf = dir.join("calib_cam_to_cam.txt");
        let velo_path: PathBuf = dir.join("calib_velo_to_cam.txt");
        let cam = read_file(&cam_path)?;
        let velo = read_file(&velo_path)?;
        let s = get(&cam, &format!("S_rect_0{camera}"), 2, &cam_path)?;
        if !(s[0] >= 1.0 && s[1] >= 1.0 && s[0] <= 8192.0 && s[1] <= 8192.0) {
            return Err(KittiError::file(
                &cam_path,
                format!(
                    "`S_rect_0{camera}` {} x {} is not an image size",
                    s[0], s[1]
                ),
            ));
        }
        let p = get(&cam, &format!("P_rect_0{camera}"), 12, &cam_path)?;
        let r_rect = get(&cam, "R_rect_00", 9, &cam_path)?;
        let r = get(&velo, "R", 9, &velo_path)?;
        let t = get(&velo, "T", 3, &velo_path)?;
        let mut rect = [[0.0; 4]; 4];
        let mut v2c = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                rect[i][j] = r_rect[3 * i + j];
                v2c[i][j] = r[3 * i + j];
            }
            v2c[i][3] = t[i];
        }
        rect[3][3] = 1.0;
        v2c[3][3] = 1.0;
        let mut p4 = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..4 {
                p4[i][j] = p[4 * i + j];
            }
        }
        let m = mul4(&mul4(&p4, &rect), &v2c);
        Ok(Calib {
            size: (s[0] as usize, s[1] as usize),
            velo_to_image: [m[0], m[1], m[2]],
        })
    }

    /// The depth map of a velodyne scan (points `[forward, left, up, reflectance]`).
    pub fn depth_map(&self, points: &[[f32; 4]]) -> DepthMap {
        let (w, h) = self.size;
        let mut data = vec![f32::INFINITY; w * h];
        let m = &self.velo_to_image;
        for p in points {
            if p[0] < 0.0 {
                continue;
            }
            let x = [p[0] as f64, p[1] as f64, p[2] as f64, 1.0];
            let row = |r: &[f64; 4]| r.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
            let (a, b, d) = (row(&m[0]), row(&m[1]), row(&m[2]));
            let u = (a / d).round_ties_even() - 1.0;
            let v = (b / d).round_ties_even() - 1.0;
            if !(u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64) {
                continue;
            }
            let cell = &mut data[v as usize * w + u as usize];
            *cell = cell.min(d as f32);
        }
        for v in &mut data {
            if !v.is_finite() || *v < 0.0 {
                *v = 0.0;
            }
        }
        DepthMap {
            width: w,
            height: h,
            data,
        }
    }
}
