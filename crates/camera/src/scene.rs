//! Worlds tessellated into triangles for the renderers.

use glam::Vec3;
use simrun_world::{Atmosphere, Material, Shape, World};

/// A contiguous run of triangles belonging to one obstacle, with a bounding sphere for culling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneObject {
    pub first_vertex: u32,
    pub vertex_count: u32,
    pub first_triangle: u32,
    pub triangle_count: u32,
    pub center: Vec3,
    pub radius: f32,
    /// Winding is not known to be outward counter-clockwise (OBJ meshes): draw both faces.
    pub two_sided: bool,
}

/// A world as triangles in world coordinates. The ground plane `z = 0` is not tessellated: renderers
/// intersect it analytically (exact depth to the horizon).
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Stable id (the world's digest), so that GPU renderers can cache uploads.
    pub id: u64,
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Flat outward normal of each triangle.
    pub normals: Vec<Vec3>,
    /// Index into `materials` of each triangle.
    pub triangle_material: Vec<u32>,
    pub materials: Vec<Material>,
    pub objects: Vec<SceneObject>,
    pub ground: Material,
    pub atmosphere: Atmosphere,
}

impl Scene {
    /// Tessellate every obstacle of `world`.
    pub fn from_world(world: &World) -> Self {
        let mut s = Scene {
            id: world.digest(),
            positions: Vec::new(),
            triangles: Vec::new(),
            normals: Vec::new(),
            triangle_material: Vec::new(),
            materials: Vec::new(),
            objects: Vec::new(),
            ground: world.ground,
            atmosphere: world.atmosphere,
        };
        for o in &world.obstacles {
            let mat = s.materials.len() as u32;
            s.materials.push(o.material);
            let first_triangle = s.triangles.len() as u32;
            let mut local = Vec::new();
            let mut tris = Vec::new();
            let two_sided = tessellate(&o.shape, &mut local, &mut tris);
            let base = s.positions.len() as u32;
            let world_pts: Vec<Vec3> = local.iter().map(|p| o.rotation * *p + o.position).collect();
            let center = o.position;
            let radius = world_pts
                .iter()
                .map(|p| p.distance(center))
                .fold(0.0, f32::max);
            for t in &tris {
                let (a, b, c) = (
                    world_pts[t[0] as usize],
                    world_pts[t[1] as usize],
                    world_pts[t[2] as usize],
                );
                let n = (b - a).cross(c - a).normalize_or_zero();
                s.normals.push(n);
                s.triangles.push([base + t[0], base + t[1], base + t[2]]);
                s.triangle_material.push(mat);
            }
            let vertex_count = world_pts.len() as u32;
            s.positions.extend(world_pts);
            s.objects.push(SceneObject {
                first_vertex: base,
                vertex_count,
                first_triangle,
                triangle_count: tris.len() as u32,
                center,
                radius,
                two_sided,
            });
        }
        s
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }
}

/// Append the shape's local vertices and counter-clockwise (outward) triangles. Returns whether the
/// triangles must be drawn two-sided.
fn tessellate(shape: &Shape, v: &mut Vec<Vec3>, t: &mut Vec<[u32; 3]>) -> bool {
    match shape {
        Shape::Cuboid { half_extents: h } => {
            for i in 0..8 {
                v.push(Vec3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                ));
            }
            // Faces as quads (counter-clockwise seen from outside).
            const QUADS: [[u32; 4]; 6] = [
                [0, 2, 3, 1], // -z
                [4, 5, 7, 6], // +z
                [0, 1, 5, 4], // -y
                [2, 6, 7, 3], // +y
                [0, 4, 6, 2], // -x
                [1, 3, 7, 5], // +x
            ];
            for q in QUADS {
                t.push([q[0], q[1], q[2]]);
                t.push([q[0], q[2], q[3]]);
            }
            false
        }
        Shape::Cylinder {
            radius,
            half_height,
        } => {
            let n = segments(*radius);
            for i in 0..n {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                let (s, c) = a.sin_cos();
                v.push(Vec3::new(radius * c, radius * s, -half_height));
                v.push(Vec3::new(radius * c, radius * s, *half_height));
            }
            let bottom = v.len() as u32;
            v.push(Vec3::new(0.0, 0.0, -half_height));
            v.push(Vec3::new(0.0, 0.0, *half_height));
            for i in 0..n {
                let j = (i + 1) % n;
                let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
                t.push([b0, b1, t1]);
                t.push([b0, t1, t0]);
                t.push([bottom, b1, b0]);
                t.push([bottom + 1, t0, t1]);
            }
            false
        }
        Shape::Cone {
            radius,
            half_height,
        } => {
            let n = segments(*radius);
            for i in 0..n {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                let (s, c) = a.sin_cos();
                v.push(Vec3::new(radius * c, radius * s, -half_height));
            }
            let apex = v.len() as u32;
            v.push(Vec3::new(0.0, 0.0, *half_height));
            v.push(Vec3::new(0.0, 0.0, -half_height));
            for i in 0..n {
                let j = (i + 1) % n;
                t.push([i, j, apex]);
                t.push([apex + 1, j, i]);
            }
            false
        }
        Shape::Sphere { radius } => {
            let (stacks, slices) = if *radius < 1.0 { (6, 10) } else { (8, 14) };
            v.push(Vec3::new(0.0, 0.0, -radius));
            for i in 1..stacks {
                let phi =
                    -std::f32::consts::FRAC_PI_2 + std::f32::consts::PI * i as f32 / stacks as f32;
                for j in 0..slices {
                    let th = std::f32::consts::TAU * j as f32 / slices as f32;
                    v.push(Vec3::new(
                        radius * phi.cos() * th.cos(),
                        radius * phi.cos() * th.sin(),
                        radius * phi.sin(),
                    ));
                }
            }
            let top = v.len() as u32;
            v.push(Vec3::new(0.0, 0.0, *radius));
            let ring = |i: u32, j: u32| 1 + (i * slices) + (j % slices);
            for j in 0..slices {
                t.push([0, ring(0, j + 1), ring(0, j)]);
                t.push([top, ring(stacks - 2, j), ring(stacks - 2, j + 1)]);
            }
            for i in 0..stacks - 2 {
                for j in 0..slices {
                    t.push([ring(i, j), ring(i, j + 1), ring(i + 1, j + 1)]);
                    t.push([ring(i, j), ring(i + 1, j + 1), ring(i + 1, j)]);
                }
            }
            false
        }
        Shape::Mesh(m) => {
            v.extend(m.vertices.iter().map(|p| Vec3::from_array(*p)));
            t.extend(m.triangles.iter().copied());
            true
        }
    }
}

/// Facets around a round shape: thin poles need few, trunks and towers more.
fn segments(radius: f32) -> u32 {
    if radius < 0.2 {
        8
    } else if radius < 1.0 {
        12
    } else {
        20
    }
}
