//! The fast inference path (`simrun_nets::fast`) against the burn module it was compiled from, on the
//! committed weights of every learned method and on frame sequences the closed loop renders: camera
//! frames of all four maps, with the drone moving, so that the flow networks see real flow.
//!
//! The tolerance that keeps outcomes unchanged: every estimate within 1e-4 relative (of the value, or
//! of 1 m for values below 1 m) of the reference, and the planner's relative 0-255 map within 0.05.

use std::path::PathBuf;

use glam::Vec3;
use simrun_camera::{CameraPose, CpuRenderer, Frame, Intrinsics, Renderer, Scene};
use simrun_methods::learned::relative_0_255;
use simrun_nets::Estimator;
use simrun_world::{WorldConfig, generate};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Six consecutive frames (0.1 s apart at 5 m/s) of each map, from the middle of a world instance.
fn sequences() -> Vec<(String, Vec<Frame>)> {
    let k = Intrinsics::from_hfov(256, 256, 90.0);
    let mut out = Vec::new();
    for map in simrun_harness::MAPS {
        let cfg = WorldConfig::load(&repo().join(format!("worlds/{map}.toml"))).unwrap();
        let world = generate(&cfg, 11);
        let scene = Scene::from_world(&world);
        let mut renderer = CpuRenderer::new();
        let mut frames = Vec::new();
        for t in 0..6 {
            let p = Vec3::new(-20.0 + 0.5 * t as f32, -3.0 + 0.1 * t as f32, 3.0);
            let mut f = Frame::default();
            renderer
                .render(&scene, &k, &CameraPose::level(p, 0.3), true, &mut f)
                .unwrap();
            frames.push(f);
        }
        out.push((map.to_string(), frames));
    }
    out
}

#[test]
fn the_fast_path_equals_the_burn_module_on_the_committed_weights() {
    let seqs = sequences();
    for name in ["pix2pix", "pix2pix-flow", "cyclegan", "ours"] {
        let path = repo().join(format!("results/models/{name}.bin"));
        let mut fast = Estimator::load(&path, simrun_nets::cpu()).unwrap();
        let mut reference = Estimator::load(&path, simrun_nets::cpu()).unwrap();
        let (mut worst, mut worst_rel) = (0.0f32, 0.0f32);
        for (map, frames) in &seqs {
            fast.reset();
            reference.reset();
            for (i, f) in frames.iter().enumerate() {
                let a = fast.estimate(&f.rgb, f.width, f.height).unwrap();
                let b = reference
                    .estimate_reference(&f.rgb, f.width, f.height)
                    .unwrap();
                assert_eq!(a.len(), b.len());
                for (x, y) in a.iter().zip(&b) {
                    let d = (x - y).abs();
                    worst = worst.max(d / y.abs().max(1.0));
                    assert!(
                        d <= 1e-4 * y.abs().max(1.0),
                        "{name} on {map}, frame {i}: fast {x} m, reference {y} m"
                    );
                }
                let spread = b.iter().fold(0.0f32, |m, v| m.max(*v))
                    - b.iter().fold(255.0f32, |m, v| m.min(*v));
                assert!(
                    spread > 1.0,
                    "{name} on {map}: a flat estimate tests nothing"
                );
                let (mut ra, mut rb) = (a.clone(), b.clone());
                relative_0_255(&mut ra);
                relative_0_255(&mut rb);
                for (x, y) in ra.iter().zip(&rb) {
                    worst_rel = worst_rel.max((x - y).abs());
                }
            }
        }
        assert!(
            worst_rel <= 0.05,
            "{name}: relative maps differ by {worst_rel}"
        );
        eprintln!("{name}: worst relative difference {worst:.2e}, relative map {worst_rel:.2e}");
    }
}

#[test]
fn a_previous_frame_set_without_inference_gives_the_same_estimate() {
    // `set_previous` stores the frame the flow reads, as an `estimate` of it would, without running
    // the network: the next estimate is the same, bit for bit, on every committed network.
    let seqs = sequences();
    for name in ["pix2pix", "pix2pix-flow", "cyclegan", "ours"] {
        let path = repo().join(format!("results/models/{name}.bin"));
        let mut run = Estimator::load(&path, simrun_nets::cpu()).unwrap();
        let mut set = Estimator::load(&path, simrun_nets::cpu()).unwrap();
        for (map, frames) in &seqs {
            let (prev, cur) = (&frames[2], &frames[3]);
            run.reset();
            set.reset();
            run.estimate(&prev.rgb, prev.width, prev.height).unwrap();
            set.set_previous(&prev.rgb, prev.width, prev.height);
            let a = run.estimate(&cur.rgb, cur.width, cur.height).unwrap();
            let b = set.estimate(&cur.rgb, cur.width, cur.height).unwrap();
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{name} on {map}"
            );
        }
    }
}
