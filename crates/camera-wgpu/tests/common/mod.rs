//! Helpers shared by the integration tests.

#![allow(dead_code)]

use simrun_camera::Frame;
use simrun_camera_wgpu::{WgpuOptions, WgpuRenderer};
use std::io::Write;

/// Relative depth difference counted as agreement.
pub const DEPTH_REL: f32 = 1e-4;
/// A pixel is "close" in colour when every channel is within this many levels.
pub const RGB_CLOSE: u8 = 8;

/// The wgpu renderer on any adapter (software accepted), or `None` after printing
/// "skipped: no wgpu adapter" to stderr. With `SIMRUN_REQUIRE_WGPU=1` a missing adapter panics instead.
pub fn renderer() -> Option<WgpuRenderer> {
    match WgpuRenderer::new(WgpuOptions::allow_software()) {
        Ok(r) => {
            // Straight to stderr, past the test harness's output capture, so that CI logs show it.
            let _ = writeln!(std::io::stderr(), "wgpu adapter: {}", r.adapter_info());
            Some(r)
        }
        Err(e) => {
            if std::env::var("SIMRUN_REQUIRE_WGPU").is_ok_and(|v| v == "1") {
                panic!("SIMRUN_REQUIRE_WGPU=1 but no wgpu adapter: {e}");
            }
            let _ = writeln!(std::io::stderr(), "skipped: no wgpu adapter ({e})");
            None
        }
    }
}

pub struct Stats {
    pub class_agree: f64,
    pub depth_agree: f64,
    pub max_rel: f32,
    pub rgb_mean: f64,
    pub rgb_close: f64,
    pub rgb_max: u8,
}

/// `a` against `b`: sky/hit classification, depth where both hit (relative difference `< DEPTH_REL`),
/// RGB over all pixels.
pub fn compare(a: &Frame, b: &Frame) -> Stats {
    let n = a.width * a.height;
    let (mut class_ok, mut both, mut depth_ok) = (0usize, 0usize, 0usize);
    let mut max_rel = 0f32;
    for i in 0..n {
        let (x, y) = (a.depth[i], b.depth[i]);
        if x.is_finite() == y.is_finite() {
            class_ok += 1;
        }
        if x.is_finite() && y.is_finite() {
            both += 1;
            let rel = (x - y).abs() / x.abs().max(1e-6);
            if rel < DEPTH_REL {
                depth_ok += 1;
            }
            max_rel = max_rel.max(rel);
        }
    }
    let (mut sum, mut close, mut rgb_max) = (0u64, 0usize, 0u8);
    for i in 0..n {
        let mut px_max = 0u8;
        for c in 0..3 {
            let d = a.rgb[3 * i + c].abs_diff(b.rgb[3 * i + c]);
            sum += d as u64;
            px_max = px_max.max(d);
        }
        if px_max <= RGB_CLOSE {
            close += 1;
        }
        rgb_max = rgb_max.max(px_max);
    }
    Stats {
        class_agree: class_ok as f64 / n as f64,
        depth_agree: if both == 0 {
            1.0
        } else {
            depth_ok as f64 / both as f64
        },
        max_rel,
        rgb_mean: sum as f64 / (3 * n) as f64,
        rgb_close: close as f64 / n as f64,
        rgb_max,
    }
}
