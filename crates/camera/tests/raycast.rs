//! The CPU rasteriser against parry3d ray casts through every pixel centre.

use glam::{Quat, Vec3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use simrun_camera::{CameraPose, CpuRenderer, Frame, Intrinsics, Renderer, Scene};
use simrun_world::{Atmosphere, Kind, Material, Obstacle, Shape, World};

fn obstacle(shape: Shape, position: Vec3, yaw: f32) -> Obstacle {
    Obstacle {
        shape,
        position,
        rotation: Quat::from_rotation_z(yaw),
        kind: Kind::Block,
        material: Material::plain([200, 100, 50]),
    }
}

fn test_world() -> World {
    World {
        name: "test".into(),
        seed: 1,
        half_extent: 50.0,
        min_altitude: 2.0,
        max_altitude: 5.0,
        ground: Material::plain([90, 110, 70]),
        atmosphere: Atmosphere::default(),
        obstacles: vec![
            obstacle(
                Shape::Cuboid {
                    half_extents: Vec3::new(2.0, 3.0, 4.0),
                },
                Vec3::new(15.0, 2.0, 4.0),
                0.3,
            ),
            obstacle(
                Shape::Cylinder {
                    radius: 0.5,
                    half_height: 3.0,
                },
                Vec3::new(8.0, -3.0, 3.0),
                0.0,
            ),
            obstacle(
                Shape::Sphere { radius: 2.0 },
                Vec3::new(25.0, -8.0, 6.0),
                0.0,
            ),
            obstacle(
                Shape::Cone {
                    radius: 2.0,
                    half_height: 3.0,
                },
                Vec3::new(12.0, 8.0, 3.0),
                0.0,
            ),
            // A box straddling the near plane: clipped triangles.
            obstacle(
                Shape::Cuboid {
                    half_extents: Vec3::new(1.0, 0.3, 0.3),
                },
                Vec3::new(0.5, 1.0, 2.0),
                0.0,
            ),
            // A thin pole, 5 cm across.
            obstacle(
                Shape::Cylinder {
                    radius: 0.025,
                    half_height: 5.0,
                },
                Vec3::new(4.0, 0.5, 5.0),
                0.0,
            ),
        ],
    }
}

#[test]
fn cpu_depth_matches_parry_ray_casts() {
    let world = test_world();
    let scene = Scene::from_world(&world);
    let mesh = TriMesh::new(scene.positions.clone(), scene.triangles.clone()).unwrap();
    let k = Intrinsics::default_drone();
    for (pos, yaw, pitch) in [
        (Vec3::new(0.0, 0.0, 2.0), 0.0f32, 0.0f32),
        (Vec3::new(-2.0, 1.0, 3.5), 0.2, -0.15),
        (Vec3::new(3.0, -6.0, 1.0), 0.6, 0.1),
    ] {
        let pose = CameraPose {
            position: pos,
            rotation: Quat::from_rotation_z(yaw) * Quat::from_rotation_y(-pitch),
        };
        let mut frame = Frame::default();
        CpuRenderer::new()
            .render(&scene, &k, &pose, true, &mut frame)
            .unwrap();
        let (mut bad, mut total, mut sky_mismatch) = (0, 0, 0);
        for row in 0..k.height {
            for col in 0..k.width {
                let r_cam = k.ray(col as f32 + 0.5, row as f32 + 0.5);
                let dir = pose.rotation * r_cam;
                let ray = Ray::new(pos, dir);
                // Parameter t along `dir` (forward component 1) is the planar depth.
                let t_mesh = mesh.cast_local_ray(&ray, 1e4, true);
                let t_ground = if dir.z < 0.0 {
                    Some(-pos.z / dir.z)
                } else {
                    None
                };
                let t = match (t_mesh, t_ground) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                let d = frame.depth[row * k.width + col];
                total += 1;
                match t {
                    None => {
                        if d.is_finite() {
                            sky_mismatch += 1;
                        }
                    }
                    Some(t) => {
                        if (d - t).abs() > 1e-4 * t.max(1.0) {
                            bad += 1;
                        }
                    }
                }
            }
        }
        // Only pixels whose centre grazes a triangle edge may disagree.
        let frac = (bad + sky_mismatch) as f64 / total as f64;
        assert!(
            frac < 0.002,
            "pose {pos:?}: {bad} depth and {sky_mismatch} sky mismatches of {total}"
        );
    }
}

#[test]
fn tessellated_normals_point_outward() {
    let world = test_world();
    let scene = Scene::from_world(&world);
    for obj in &scene.objects[..4] {
        let t0 = obj.first_triangle as usize;
        for ti in t0..t0 + obj.triangle_count as usize {
            let tri = scene.triangles[ti];
            let centroid = (scene.positions[tri[0] as usize]
                + scene.positions[tri[1] as usize]
                + scene.positions[tri[2] as usize])
                / 3.0;
            assert!(scene.normals[ti].dot(centroid - obj.center) > 0.0);
        }
    }
}

#[test]
fn a_wall_ahead_reads_its_distance_and_sky_is_infinite() {
    let world = World {
        obstacles: vec![obstacle(
            Shape::Cuboid {
                half_extents: Vec3::new(0.5, 50.0, 50.0),
            },
            Vec3::new(10.5, 0.0, 60.0),
            0.0,
        )],
        ..test_world()
    };
    let scene = Scene::from_world(&world);
    let k = Intrinsics::default_drone();
    let mut f = Frame::default();
    let pose = CameraPose::level(Vec3::new(0.0, 0.0, 60.0), 0.0);
    CpuRenderer::new()
        .render(&scene, &k, &pose, false, &mut f)
        .unwrap();
    // Planar depth of a fronto-parallel wall is the same at every pixel.
    for d in &f.depth {
        assert!((d - 10.0).abs() < 1e-4, "{d}");
    }
    let pose = CameraPose::level(Vec3::new(0.0, 0.0, 60.0), std::f32::consts::PI);
    CpuRenderer::new()
        .render(&scene, &k, &pose, false, &mut f)
        .unwrap();
    assert!(f.depth[0].is_infinite());
    // Below the horizon the ground: planar depth h / tan(angle below axis).
    let row = 200;
    let v = row as f32 + 0.5;
    let expect = 60.0 / ((v - k.cy) / k.fy);
    let got = f.depth[row * k.width + 128];
    assert!((got - expect).abs() < 1e-3 * expect, "{got} vs {expect}");
}

#[test]
fn occlusion_culling_does_not_change_the_depth_image() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../worlds/city.toml"
    ))
    .unwrap();
    let cfg =
        simrun_world::WorldConfig::parse(&text, std::path::Path::new("city.toml"), "worlds".into())
            .unwrap();
    let world = simrun_world::generate(&cfg, 5);
    let scene = Scene::from_world(&world);
    let k = Intrinsics::default_drone();
    let mut on = CpuRenderer::new();
    let mut off = CpuRenderer::new();
    off.occlusion_culling = false;
    let (mut a, mut b) = (Frame::default(), Frame::default());
    for i in 0..12 {
        let pose = CameraPose::level(
            Vec3::new(-60.0 + 10.0 * i as f32, 3.0 * i as f32 - 10.0, 6.0),
            0.5 * i as f32,
        );
        on.render(&scene, &k, &pose, false, &mut a).unwrap();
        off.render(&scene, &k, &pose, false, &mut b).unwrap();
        assert_eq!(a.depth, b.depth, "pose {i}");
    }
}

#[test]
fn depth_limit_is_exact_for_a_ranged_camera() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../worlds/neighborhood.toml"
    ))
    .unwrap();
    let cfg =
        simrun_world::WorldConfig::parse(&text, std::path::Path::new("n.toml"), "worlds".into())
            .unwrap();
    let scene = Scene::from_world(&simrun_world::generate(&cfg, 9));
    let k = Intrinsics::default_drone();
    for limit in [10.0f32, 255.0] {
        let mut limited = CpuRenderer::new();
        limited.set_depth_limit(limit);
        let mut full = CpuRenderer::new();
        let (mut a, mut b) = (Frame::default(), Frame::default());
        for i in 0..10 {
            let pose = CameraPose::level(
                Vec3::new(-50.0 + 9.0 * i as f32, 4.0 * i as f32 - 20.0, 5.0),
                0.6 * i as f32,
            );
            limited.render(&scene, &k, &pose, false, &mut a).unwrap();
            full.render(&scene, &k, &pose, false, &mut b).unwrap();
            for (x, y) in a.depth.iter().zip(&b.depth) {
                if *y <= limit {
                    assert_eq!(x, y, "limit {limit}, pose {i}");
                } else {
                    assert!(*x > limit, "limit {limit}, pose {i}: {x} vs {y}");
                }
            }
        }
    }
}
