//! The wgpu renderer against the CPU renderer, pixel by pixel, on a test scene at several poses.
//!
//! Needs a wgpu adapter; a software one (Mesa lavapipe) is accepted. Without any adapter the test
//! prints "skipped: no wgpu adapter" and passes, unless `SIMRUN_REQUIRE_WGPU=1`, when it fails.

use glam::{Quat, Vec3};
use simrun_camera::{CameraPose, CpuRenderer, Frame, Intrinsics, Renderer, Scene};
use simrun_world::{Atmosphere, Kind, Material, Obstacle, Pattern, Shape, TriMesh, World};
use std::sync::Arc;

mod common;

use common::{RGB_CLOSE, compare, renderer};

// Tolerances, per pose and image size (documented in the crate docs and README). Measured on lavapipe
// (Mesa 22.3.6, llvmpipe, Vulkan), worst pose, after the CPU renderer shaded the ground at z = 0, took
// depth from the triangle plane and both sampled patterns 1 mm inside the surface: classification
// 99.989 %, depth 99.995 %, RGB mean 0.014, within 8 levels 99.9875 % (edge pixels only).
/// Fraction of pixels on which sky/hit classification must agree.
const MIN_CLASS_AGREE: f64 = 0.998;
/// Fraction of pixels hit in both frames whose depth must agree to `DEPTH_REL` (1e-4).
const MIN_DEPTH_AGREE: f64 = 0.999;
/// Mean absolute RGB difference (levels, over all channels).
const MAX_RGB_MEAN: f64 = 0.1;
/// Fraction of pixels whose every channel must be within `RGB_CLOSE` levels.
const MIN_RGB_CLOSE: f64 = 0.999;

fn obstacle(shape: Shape, position: Vec3, rotation: Quat, material: Material) -> Obstacle {
    Obstacle {
        shape,
        position,
        rotation,
        kind: Kind::Block,
        material,
    }
}

pub fn test_world() -> World {
    let yaw = Quat::from_rotation_z;
    // A two-sided mesh (OBJ-like): a single vertical quad facing -x, wound clockwise from the camera.
    let quad = TriMesh {
        vertices: vec![
            [0.0, -1.5, -1.5],
            [0.0, 1.5, -1.5],
            [0.0, 1.5, 1.5],
            [0.0, -1.5, 1.5],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    World {
        name: "wgpu-test".into(),
        seed: 7,
        half_extent: 60.0,
        min_altitude: 2.0,
        max_altitude: 5.0,
        // Stripes depend on the ground point's x and y only; see `checker_ground` for why not a checker.
        ground: Material {
            color: [90, 110, 70],
            pattern: Pattern::Stripes {
                period: 3.0,
                width: 0.4,
            },
        },
        atmosphere: Atmosphere::default(),
        obstacles: vec![
            obstacle(
                Shape::Cuboid {
                    half_extents: Vec3::new(2.0, 3.0, 4.0),
                },
                Vec3::new(15.0, 2.0, 4.0),
                yaw(0.3),
                Material {
                    color: [180, 170, 160],
                    pattern: Pattern::Windows {
                        spacing: 1.5,
                        floor: 2.0,
                    },
                },
            ),
            obstacle(
                Shape::Cylinder {
                    radius: 0.5,
                    half_height: 3.0,
                },
                Vec3::new(8.0, -3.0, 3.0),
                yaw(0.0),
                Material::noise([120, 80, 50], 0.3, 0.2),
            ),
            obstacle(
                Shape::Sphere { radius: 2.0 },
                Vec3::new(25.0, -8.0, 6.0),
                yaw(0.0),
                Material::plain([60, 140, 60]),
            ),
            obstacle(
                Shape::Cone {
                    radius: 2.0,
                    half_height: 3.0,
                },
                Vec3::new(12.0, 8.0, 3.0),
                yaw(0.0),
                Material {
                    color: [200, 60, 40],
                    pattern: Pattern::Stripes {
                        period: 1.0,
                        width: 0.2,
                    },
                },
            ),
            // A box straddling the near plane at the first pose: clipped triangles.
            obstacle(
                Shape::Cuboid {
                    half_extents: Vec3::new(1.0, 0.3, 0.3),
                },
                Vec3::new(0.5, 1.0, 2.0),
                yaw(0.0),
                Material::plain([200, 100, 50]),
            ),
            // A thin pole, 5 cm across.
            obstacle(
                Shape::Cylinder {
                    radius: 0.025,
                    half_height: 5.0,
                },
                Vec3::new(4.0, 0.5, 5.0),
                yaw(0.0),
                Material::plain([50, 50, 50]),
            ),
            // A tilted box, far.
            obstacle(
                Shape::Cuboid {
                    half_extents: Vec3::new(5.0, 5.0, 10.0),
                },
                Vec3::new(55.0, 10.0, 10.0),
                Quat::from_rotation_z(0.7) * Quat::from_rotation_x(0.2),
                Material::noise([140, 140, 150], 1.0, 0.15),
            ),
            // A two-sided mesh.
            obstacle(
                Shape::Mesh(Arc::new(quad)),
                Vec3::new(20.0, -2.0, 2.0),
                yaw(0.2),
                Material::plain([30, 90, 200]),
            ),
        ],
    }
}

fn poses() -> Vec<(&'static str, CameraPose)> {
    let p = |pos: Vec3, yaw: f32, pitch: f32, roll: f32| CameraPose {
        position: pos,
        rotation: Quat::from_rotation_z(yaw)
            * Quat::from_rotation_y(-pitch)
            * Quat::from_rotation_x(roll),
    };
    vec![
        ("level", p(Vec3::new(0.0, 0.0, 2.0), 0.0, 0.0, 0.0)),
        ("pitched", p(Vec3::new(-2.0, 1.0, 3.5), 0.2, -0.15, 0.0)),
        ("rolled", p(Vec3::new(3.0, -6.0, 1.0), 0.6, 0.1, 0.35)),
        ("down", p(Vec3::new(10.0, 0.0, 12.0), 0.1, -0.9, 0.1)),
        ("low", p(Vec3::new(-5.0, -1.0, 0.4), -0.1, 0.05, -0.2)),
        ("back", p(Vec3::new(35.0, -3.0, 3.0), 3.0, 0.0, 0.0)),
    ]
}

#[test]
fn wgpu_matches_cpu() {
    let Some(mut gpu) = renderer() else { return };
    let world = test_world();
    let scene = Scene::from_world(&world);
    let mut cpu = CpuRenderer::new();
    let mut failures = Vec::new();
    for k in [
        Intrinsics::default_drone(),
        Intrinsics::from_hfov(320, 200, 70.0),
    ] {
        for (name, pose) in poses() {
            let (mut a, mut b) = (Frame::default(), Frame::default());
            cpu.render(&scene, &k, &pose, true, &mut a).unwrap();
            gpu.render(&scene, &k, &pose, true, &mut b).unwrap();
            assert_eq!((b.width, b.height), (k.width, k.height));
            assert_eq!(b.depth.len(), k.width * k.height);
            assert_eq!(b.rgb.len(), 3 * k.width * k.height);
            assert!(b.has_rgb);
            let s = compare(&a, &b);
            let sky =
                a.depth.iter().filter(|d| !d.is_finite()).count() as f64 / a.depth.len() as f64;
            eprintln!(
                "{}x{} {name:8}: sky {:5.1} %, class agree {:.4} %, depth agree {:.4} % (max rel {:.2e}), \
                 rgb mean {:.3}, within {RGB_CLOSE} {:.4} %, max {}",
                k.width,
                k.height,
                100.0 * sky,
                100.0 * s.class_agree,
                100.0 * s.depth_agree,
                s.max_rel,
                s.rgb_mean,
                100.0 * s.rgb_close,
                s.rgb_max
            );
            if s.class_agree < MIN_CLASS_AGREE
                || s.depth_agree < MIN_DEPTH_AGREE
                || s.rgb_mean > MAX_RGB_MEAN
                || s.rgb_close < MIN_RGB_CLOSE
            {
                failures.push(format!("{}x{} {name}", k.width, k.height));
            }

            // Depth only: same depth, colour untouched.
            let mut c = Frame::default();
            gpu.render(&scene, &k, &pose, false, &mut c).unwrap();
            assert!(!c.has_rgb);
            assert_eq!(
                c.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
                b.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
                "{name}: depth differs between want_rgb true and false"
            );
        }
    }
    assert!(failures.is_empty(), "outside tolerance: {failures:?}");
}

#[test]
fn wgpu_is_deterministic_and_switches_scenes() {
    let Some(mut gpu) = renderer() else { return };
    let k = Intrinsics::default_drone();
    let pose = poses()[1].1;
    let a_scene = Scene::from_world(&test_world());
    let mut empty_world = test_world();
    empty_world.obstacles.clear();
    let b_scene = Scene::from_world(&empty_world);
    assert_ne!(a_scene.id, b_scene.id);

    let mut first = Frame::default();
    gpu.render(&a_scene, &k, &pose, true, &mut first).unwrap();
    let mut empty = Frame::default();
    gpu.render(&b_scene, &k, &pose, true, &mut empty).unwrap();
    let mut again = Frame::default();
    gpu.render(&a_scene, &k, &pose, true, &mut again).unwrap();
    assert_eq!(first, again, "same scene and pose must give the same frame");
    assert_ne!(first, empty);

    // The empty scene is ground and sky only: compare with the CPU.
    let mut cpu_empty = Frame::default();
    CpuRenderer::new()
        .render(&b_scene, &k, &pose, true, &mut cpu_empty)
        .unwrap();
    let s = compare(&cpu_empty, &empty);
    assert!(s.class_agree > 0.999 && s.depth_agree > 0.999 && s.rgb_close > 0.999);

    // Looking straight up from the ground: all sky, inf depth.
    let up = CameraPose {
        position: Vec3::new(0.0, 0.0, 1.0),
        rotation: Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2),
    };
    gpu.render(&b_scene, &k, &up, true, &mut empty).unwrap();
    assert!(empty.depth.iter().all(|d| *d == f32::INFINITY));

    // Zero size is an error, not a panic.
    let zero = Intrinsics::from_hfov(0, 0, 90.0);
    assert!(
        gpu.render(&a_scene, &zero, &pose, true, &mut empty)
            .is_err()
    );
}

/// A checker (or noise) ground depends on the cell of the ground point's `z`. The CPU renderer shades the
/// ground at the computed point, whose `z` is +-1e-6 rather than 0, so its checker parity flips from
/// pixel to pixel (speckle); this renderer shades at `z = 0` exactly. Until the CPU renderer does the
/// same, only depth and sky/hit classification are compared here; the RGB figures are printed.
#[test]
fn checker_ground() {
    let Some(mut gpu) = renderer() else { return };
    let mut world = test_world();
    world.ground.pattern = Pattern::Checker {
        size: 2.0,
        amount: 0.1,
    };
    let scene = Scene::from_world(&world);
    let k = Intrinsics::default_drone();
    let mut cpu = CpuRenderer::new();
    for (name, pose) in poses() {
        let (mut a, mut b) = (Frame::default(), Frame::default());
        cpu.render(&scene, &k, &pose, true, &mut a).unwrap();
        gpu.render(&scene, &k, &pose, true, &mut b).unwrap();
        let s = compare(&a, &b);
        eprintln!(
            "checker ground {name:8}: class agree {:.4} %, depth agree {:.4} %, rgb mean {:.3}, within \
             {RGB_CLOSE} {:.4} %",
            100.0 * s.class_agree,
            100.0 * s.depth_agree,
            s.rgb_mean,
            100.0 * s.rgb_close
        );
        assert!(s.class_agree >= MIN_CLASS_AGREE, "{name}");
        assert!(s.depth_agree >= MIN_DEPTH_AGREE, "{name}");
    }
}

/// `hardware_adapter_available` (the `--renderer auto` test) agrees with what `WgpuRenderer::new` with
/// default options (hardware only) can open. Needs no adapter.
#[test]
fn auto_selection_is_consistent() {
    let hw = simrun_camera_wgpu::hardware_adapter_available();
    let r = simrun_camera_wgpu::WgpuRenderer::new(simrun_camera_wgpu::WgpuOptions::default());
    eprintln!(
        "hardware adapter: {hw}; adapters: {:?}",
        simrun_camera_wgpu::list_adapters()
            .iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
    );
    assert_eq!(hw, r.is_ok(), "{:?}", r.err());
    if let Ok(r) = r {
        assert!(!r.is_software());
    }
}
