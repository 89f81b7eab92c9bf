//! The committed weights (`results/models/*.bin`) give the very depth they gave before the target
//! encoding became a field of the network configuration: files written without the field load as
//! `linear`, and each network's estimate of a fixture frame pair hashes to the value recorded with
//! the code before that change.

use std::path::{Path, PathBuf};

use simrun_nets::config::DepthEncoding;
use simrun_nets::{Estimator, cpu};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// FNV-1a 64 of the estimate's bits, in order.
fn hash(depth: &[f32]) -> u64 {
    let bytes: Vec<u8> = depth
        .iter()
        .flat_map(|v| v.to_bits().to_le_bytes())
        .collect();
    simrun_hash::fnv1a64(&bytes)
}

/// (weights file, FNV-1a of the estimate of the second frame after the first), recorded with the
/// code of commit 7496a52, before the encoding field existed.
const EXPECTED: [(&str, u64); 5] = [
    ("results/models/ours.bin", 0x718f0386e62dd011),
    ("results/models/pix2pix.bin", 0x0c473447ab91ec05),
    ("results/models/pix2pix-flow.bin", 0x74db5cb2b1ab1dd7),
    ("results/models/cyclegan.bin", 0xc3d75a8531c1e323),
    ("results/models/cyclegan-ngf16.bin", 0x6fa05b8e53f4456c),
];

#[test]
fn committed_weights_load_as_linear_and_estimate_as_before() {
    let frame = |name: &str| {
        let img = simrun_flow::vis::read_png_rgb(repo(&format!("crates/flow/tests/data/{name}")))
            .unwrap();
        (img.data, img.width, img.height)
    };
    let (prev, w, h) = frame("affine256_camera_prev.png");
    let (next, ..) = frame("affine256_camera_next.png");
    for (rel, want) in EXPECTED {
        let path = repo(rel);
        let bytes = std::fs::read(&path).unwrap();
        let n = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&bytes[16..16 + n]).unwrap();
        assert!(
            header["config"].get("encoding").is_none(),
            "{rel}: written before the field"
        );
        let mut est = Estimator::load(&path, cpu()).unwrap();
        assert_eq!(est.config().encoding, DepthEncoding::Linear, "{rel}");
        est.estimate(&prev, w, h).unwrap();
        let depth = est.estimate(&next, w, h).unwrap();
        assert!(depth.iter().all(|d| (0.0..=255.0).contains(d)), "{rel}");
        assert_eq!(hash(&depth), want, "{rel}: the estimate changed");
    }
}
