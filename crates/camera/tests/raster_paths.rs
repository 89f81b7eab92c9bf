//! The rasteriser's scan paths give the same frames, bit for bit, and the same frames as the
//! renderer that made the committed results.
//!
//! Frames of all four embedded worlds from 40 drone-like poses each (some inside obstacles, so
//! near-plane clipping is exercised), depth and colour, are hashed (and rendered without colour
//! too, which must not change the depth); `data/frames.fnv` holds the
//! hashes the renderer gave before its scan was vectorised (commit 5ab7e13). A change that alters a
//! single depth bit or colour byte fails here; if such a change is meant, every committed result
//! made with the CPU renderer must be flown again, and this file rewritten with
//! `SIMRUN_WRITE_FRAME_HASHES=1 cargo test --release -p simrun-camera --test raster_paths`.

use std::path::Path;

use simrun_camera::{CpuRenderer, Frame, Intrinsics, RasterPath, Renderer};

#[path = "support/poses.rs"]
mod poses;

use simrun_maps::MAPS;
const POSES: usize = 40;

fn fnv(frame: &Frame) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: u8| {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    };
    for d in &frame.depth {
        d.to_bits().to_le_bytes().into_iter().for_each(&mut eat);
    }
    frame.rgb.iter().copied().for_each(&mut eat);
    h
}

/// Hash of every frame, `map pose hash` per line, rendered with `path`.
fn hashes(path: RasterPath) -> Vec<String> {
    let k = Intrinsics::default_drone();
    let mut lines = Vec::new();
    for map in MAPS {
        let (half, scene) = poses::scene(map);
        let mut r = CpuRenderer::new();
        r.path = path;
        let mut out = Frame::default();
        let mut depth_only = Frame::default();
        for (i, p) in poses::poses(half, POSES, 0x2545_f491_4f6c_dd1d, (0.3, 8.0), 0.8)
            .iter()
            .enumerate()
        {
            r.render(&scene, &k, p, true, &mut out).unwrap();
            lines.push(format!("{map} {i} {:016x}", fnv(&out)));
            // A frame rendered without colour has the same depth.
            r.render(&scene, &k, p, false, &mut depth_only).unwrap();
            let same = out
                .depth
                .iter()
                .zip(&depth_only.depth)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{map} pose {i}: the depth differs without colour");
        }
    }
    lines
}

#[test]
fn every_scan_path_gives_the_committed_frames() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/frames.fnv");
    let scalar = hashes(RasterPath::Scalar);
    if std::env::var_os("SIMRUN_WRITE_FRAME_HASHES").is_some() {
        std::fs::write(&file, scalar.join("\n") + "\n").unwrap();
    }
    let want: Vec<String> = std::fs::read_to_string(&file)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    assert_eq!(want.len(), MAPS.len() * POSES);
    let fast = hashes(RasterPath::Fast);
    for (path, got) in [("scalar", &scalar), ("fast", &fast)] {
        let differ: Vec<_> = want.iter().zip(got).filter(|(a, b)| a != b).collect();
        assert!(
            differ.is_empty(),
            "{path} path: {} of {} frames differ from {}, first: {:?}",
            differ.len(),
            want.len(),
            file.display(),
            differ[0]
        );
    }
}
