//! # simrun-methods
//!
//! Depth *methods*: what turns a camera frame into the depth image the planner reads.
//!
//! - `depth10`: a 10 m depth camera (a cheap real sensor). Within 10 m it reads ground truth; beyond its
//!   range a real time-of-flight or stereo sensor has no return and reports 0, and so does this one (sky
//!   included). The max-sum planner reads 0 as "nearest", so the drone is drawn towards whatever is
//!   within 10 m. This is our choice over design.md's clamp: it is what real sensors do, and only it
//!   explains the paper's 70.5 % collisions with a 10 m camera on the nearly empty Coastline.
//! - `depth10-clamp`: design.md's variant: ground truth clipped to 10 m, anything farther reads 10 m.
//! - `depth255`: the ideal 255 m camera, ground truth clipped to 255 m.
//! - The learned monocular estimators (`pix2pix`, `pix2pix-flow`, `cyclegan`, `ours`) are listed but not
//!   built yet: asking for them is a clear error.
//!
//! Every method has a latency: the simulated time between the frame and the moment the command computed
//! from it takes effect (default 0; later issues model inference time).
//!
//! This crate reads camera frames and knows nothing about physics, planners or the harness.

use serde::{Deserialize, Serialize};
use simrun_camera::Frame;

/// A depth method, run once per control tick.
pub trait DepthMethod: Send {
    fn name(&self) -> &str;
    /// Whether the method needs the frame's RGB (renderers skip colour otherwise).
    fn needs_rgb(&self) -> bool;
    /// Whether the method also wants the previous frame (optical-flow methods).
    fn needs_previous(&self) -> bool {
        false
    }
    /// Range of a depth camera: every true depth beyond it reads the same. `None`: the method looks at
    /// everything (learned methods).
    fn range(&self) -> Option<f32> {
        None
    }
    /// Turn a frame into the planner's image (larger = farther), written to `out` (`width*height`).
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError>;
}

/// A method failed or cannot be built.
#[derive(Clone, Debug, thiserror::Error)]
pub enum MethodError {
    #[error("unknown method `{0}`; known methods: {known}", known = KNOWN.join(", "))]
    Unknown(String),
    #[error(
        "method `{0}` is not available yet: it needs trained weights (see the learned-methods issue)"
    )]
    NotBuilt(String),
    #[error("method `{method}`: {message}")]
    Failed { method: String, message: String },
}

/// Every method name `simrun` accepts.
pub const KNOWN: &[&str] = &[
    "depth10",
    "depth10-clamp",
    "depth255",
    "pix2pix",
    "pix2pix-flow",
    "cyclegan",
    "ours",
];

/// What a depth camera reports beyond its range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeyondRange {
    /// Read the maximum range (design.md's wording; `depth10-clamp`).
    Clamp,
    /// No return: read 0, as real time-of-flight and stereo sensors do (`depth10`).
    Zero,
}

/// A ground-truth depth camera with a maximum range.
#[derive(Clone, Debug)]
pub struct DepthCamera {
    name: String,
    pub range: f32,
    pub beyond: BeyondRange,
}

impl DepthCamera {
    pub fn new(name: &str, range: f32, beyond: BeyondRange) -> Self {
        DepthCamera {
            name: name.to_owned(),
            range,
            beyond,
        }
    }
}

impl DepthMethod for DepthCamera {
    fn name(&self) -> &str {
        &self.name
    }
    fn needs_rgb(&self) -> bool {
        false
    }
    fn range(&self) -> Option<f32> {
        Some(self.range)
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        out.clear();
        let (r, beyond) = (self.range, self.beyond);
        out.extend(frame.depth.iter().map(|&d| {
            if d.is_nan() {
                // Never produced by the renderers; "no information" must not read as "far".
                0.0
            } else if d <= r {
                d.max(0.0)
            } else {
                match beyond {
                    BeyondRange::Clamp => r,
                    BeyondRange::Zero => 0.0,
                }
            }
        }));
        Ok(())
    }
}

/// Build a method by name.
pub fn by_name(name: &str) -> Result<Box<dyn DepthMethod>, MethodError> {
    match name {
        "depth10" => Ok(Box::new(DepthCamera::new(name, 10.0, BeyondRange::Zero))),
        "depth10-clamp" => Ok(Box::new(DepthCamera::new(name, 10.0, BeyondRange::Clamp))),
        "depth255" => Ok(Box::new(DepthCamera::new(name, 255.0, BeyondRange::Clamp))),
        "pix2pix" | "pix2pix-flow" | "cyclegan" | "ours" => Err(MethodError::NotBuilt(name.into())),
        other => Err(MethodError::Unknown(other.into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(depth: Vec<f32>) -> Frame {
        Frame {
            width: depth.len(),
            height: 1,
            rgb: vec![],
            depth,
            has_rgb: false,
        }
    }

    #[test]
    fn depth10_has_no_return_beyond_range_and_the_clamp_variant_clamps() {
        let f = frame(vec![1.0, 9.5, 10.0, 42.0, f32::INFINITY]);
        let mut out = Vec::new();
        by_name("depth10").unwrap().estimate(&f, &mut out).unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 0.0, 0.0]);
        by_name("depth10-clamp")
            .unwrap()
            .estimate(&f, &mut out)
            .unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 10.0, 10.0]);
        by_name("depth255").unwrap().estimate(&f, &mut out).unwrap();
        assert_eq!(out, vec![1.0, 9.5, 10.0, 42.0, 255.0]);
    }

    #[test]
    fn unknown_and_unbuilt_methods_are_clear_errors() {
        let e = by_name("lidar").err().unwrap().to_string();
        assert!(e.contains("lidar") && e.contains("depth255"), "{e}");
        let e = by_name("ours").err().unwrap().to_string();
        assert!(e.contains("not available yet"), "{e}");
    }
}
