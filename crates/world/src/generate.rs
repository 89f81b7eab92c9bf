//! The four procedural generators. Each is a pure function of the config and the seed.

use crate::config::{PlaceShape, Style, WorldConfig};
use crate::{Kind, Material, Obstacle, Pattern, Shape, TriMesh, World};
use glam::{Quat, Vec2, Vec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Generate the world described by `cfg` with `seed`. Same inputs, same world, byte for byte.
pub fn generate(cfg: &WorldConfig, seed: u64) -> World {
    let mut b = Builder {
        rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5157_4f52_4c44_0000),
        obstacles: Vec::new(),
        half: cfg.half_extent,
    };
    match cfg.style {
        Style::Blocks => blocks(&mut b, cfg),
        Style::City => city(&mut b, cfg),
        Style::Coastline => coastline(&mut b, cfg),
        Style::Neighborhood => neighborhood(&mut b, cfg),
    }
    place(&mut b, cfg);
    World {
        name: cfg.name.clone(),
        seed,
        half_extent: cfg.half_extent,
        min_altitude: cfg.altitude[0],
        max_altitude: cfg.altitude[1],
        ground: cfg.ground,
        atmosphere: cfg.atmosphere,
        obstacles: b.obstacles,
    }
}

struct Builder {
    rng: ChaCha8Rng,
    obstacles: Vec<Obstacle>,
    half: f32,
}

impl Builder {
    fn range(&mut self, r: [f32; 2]) -> f32 {
        if r[1] > r[0] {
            self.rng.random_range(r[0]..r[1])
        } else {
            r[0]
        }
    }
    fn urange(&mut self, r: [usize; 2]) -> usize {
        if r[1] > r[0] {
            self.rng.random_range(r[0]..=r[1])
        } else {
            r[0]
        }
    }
    fn chance(&mut self, p: f32) -> bool {
        self.rng.random_range(0.0f32..1.0) < p
    }
    fn point(&mut self, margin: f32) -> Vec2 {
        let h = self.half - margin;
        Vec2::new(self.rng.random_range(-h..h), self.rng.random_range(-h..h))
    }
    fn yaw(&mut self) -> f32 {
        self.rng.random_range(0.0..std::f32::consts::TAU)
    }
    /// Vary a colour's brightness and hue slightly.
    fn tint(&mut self, c: [u8; 3], amount: f32) -> [u8; 3] {
        let k = 1.0 + self.rng.random_range(-amount..amount);
        let mut out = [0u8; 3];
        for (i, ch) in c.iter().enumerate() {
            let j = 1.0 + self.rng.random_range(-amount * 0.4..amount * 0.4);
            out[i] = (*ch as f32 * k * j).clamp(0.0, 255.0) as u8;
        }
        out
    }
    fn push(&mut self, shape: Shape, position: Vec3, yaw: f32, kind: Kind, material: Material) {
        self.obstacles.push(Obstacle {
            shape,
            position,
            rotation: Quat::from_rotation_z(yaw),
            kind,
            material,
        });
    }
    /// A box standing on the ground (or on `base` m).
    fn block(&mut self, at: Vec2, size: Vec3, base: f32, yaw: f32, kind: Kind, m: Material) {
        self.push(
            Shape::Cuboid {
                half_extents: size * 0.5,
            },
            at.extend(base + size.z * 0.5),
            yaw,
            kind,
            m,
        );
    }
    fn cylinder(&mut self, at: Vec2, radius: f32, height: f32, base: f32, kind: Kind, m: Material) {
        self.push(
            Shape::Cylinder {
                radius,
                half_height: height * 0.5,
            },
            at.extend(base + height * 0.5),
            0.0,
            kind,
            m,
        );
    }
    fn tree(&mut self, at: Vec2, height: f32, palm: bool) {
        let trunk_r = if palm {
            self.range([0.12, 0.2])
        } else {
            self.range([0.1, 0.3])
        };
        let trunk_h = height * if palm { 0.85 } else { 0.45 };
        let bark = self.tint([95, 70, 50], 0.15);
        self.cylinder(
            at,
            trunk_r,
            trunk_h,
            0.0,
            Kind::Trunk,
            Material::noise(bark, 0.15, 0.25),
        );
        let leaves = self.tint([60, 110, 45], 0.25);
        let crown = Material::noise(leaves, 0.35, 0.35);
        if palm {
            let r = self.range([1.5, 2.5]);
            self.push(
                Shape::Sphere { radius: r },
                at.extend(trunk_h + r * 0.4),
                0.0,
                Kind::Tree,
                crown,
            );
        } else if self.chance(0.4) {
            let r = height * self.range([0.2, 0.3]);
            let ch = height - trunk_h * 0.6;
            self.push(
                Shape::Cone {
                    radius: r,
                    half_height: ch * 0.5,
                },
                at.extend(height - ch * 0.5),
                0.0,
                Kind::Tree,
                crown,
            );
        } else {
            let r = (height - trunk_h) * 0.5 + 0.4;
            self.push(
                Shape::Sphere { radius: r },
                at.extend(height - r),
                0.0,
                Kind::Tree,
                crown,
            );
        }
    }
    fn pole(&mut self, at: Vec2, radius: f32, height: f32, kind: Kind, arm: Option<f32>) {
        let metal = self.tint([110, 110, 115], 0.15);
        let m = Material::noise(metal, 0.3, 0.1);
        self.cylinder(at, radius, height, 0.0, kind, m);
        if let Some(yaw) = arm {
            let len = 1.6;
            let dir = Vec2::new(yaw.cos(), yaw.sin());
            self.block(
                at + dir * (len * 0.5),
                Vec3::new(len, 0.12, 0.12),
                height - 0.3,
                yaw,
                kind,
                m,
            );
        }
    }
    fn car(&mut self, at: Vec2, yaw: f32) {
        const COLOURS: [[u8; 3]; 6] = [
            [180, 30, 30],
            [30, 60, 160],
            [220, 220, 220],
            [30, 30, 35],
            [200, 170, 40],
            [120, 125, 130],
        ];
        let c = COLOURS[self.rng.random_range(0..COLOURS.len())];
        let paint = Material::plain(self.tint(c, 0.1));
        self.block(at, Vec3::new(4.4, 1.8, 0.9), 0.3, yaw, Kind::Car, paint);
        let glass = Material::plain([40, 50, 60]);
        self.block(at, Vec3::new(2.2, 1.6, 0.6), 1.2, yaw, Kind::Car, glass);
    }
    fn house(&mut self, at: Vec2, w: f32, d: f32, h: f32, yaw: f32) {
        const WALLS: [[u8; 3]; 5] = [
            [225, 215, 190],
            [200, 170, 140],
            [170, 190, 200],
            [235, 235, 230],
            [180, 150, 120],
        ];
        let c = WALLS[self.rng.random_range(0..WALLS.len())];
        let wall = Material {
            color: self.tint(c, 0.08),
            pattern: Pattern::Windows {
                spacing: 3.0,
                floor: 2.8,
            },
        };
        self.block(at, Vec3::new(w, d, h), 0.0, yaw, Kind::House, wall);
        let roof_h = self.range([1.5, 3.5]);
        let roof = Material::noise(self.tint([130, 60, 45], 0.2), 0.4, 0.2);
        let mesh = gable_roof(w + 0.6, d + 0.6, roof_h);
        self.push(
            Shape::Mesh(Arc::new(mesh)),
            at.extend(h),
            yaw,
            Kind::Roof,
            roof,
        );
    }
}

/// A gable-roof prism: base `w` x `d` at local z = 0, ridge along local x at height `h`.
fn gable_roof(w: f32, d: f32, h: f32) -> TriMesh {
    let (x, y) = (w * 0.5, d * 0.5);
    let vertices = vec![
        [-x, -y, 0.0],
        [x, -y, 0.0],
        [x, y, 0.0],
        [-x, y, 0.0],
        [-x, 0.0, h],
        [x, 0.0, h],
    ];
    let triangles = vec![
        [0, 1, 5],
        [0, 5, 4], // south slope
        [2, 3, 4],
        [2, 4, 5], // north slope
        [1, 2, 5], // east gable
        [3, 0, 4], // west gable
        [0, 3, 2],
        [0, 2, 1], // bottom
    ];
    TriMesh {
        vertices,
        triangles,
    }
}

fn blocks(b: &mut Builder, cfg: &WorldConfig) {
    let p = cfg.blocks.clone().unwrap_or_default();
    let h = b.half + 5.0;
    let wall = Material {
        color: [170, 170, 175],
        pattern: Pattern::Checker {
            size: 4.0,
            amount: 0.15,
        },
    };
    for (at, size) in [
        (
            Vec2::new(0.0, h),
            Vec3::new(2.0 * h + 2.0, 1.0, p.wall_height),
        ),
        (
            Vec2::new(0.0, -h),
            Vec3::new(2.0 * h + 2.0, 1.0, p.wall_height),
        ),
        (Vec2::new(h, 0.0), Vec3::new(1.0, 2.0 * h, p.wall_height)),
        (Vec2::new(-h, 0.0), Vec3::new(1.0, 2.0 * h, p.wall_height)),
    ] {
        b.block(at, size, 0.0, 0.0, Kind::Wall, wall);
    }
    const PAINT: [[u8; 3]; 7] = [
        [230, 230, 230],
        [200, 60, 50],
        [60, 90, 200],
        [240, 200, 60],
        [80, 170, 90],
        [160, 90, 180],
        [240, 140, 50],
    ];
    let paint = |b: &mut Builder| {
        let c = PAINT[b.rng.random_range(0..PAINT.len())];
        let c = b.tint(c, 0.1);
        if b.chance(0.5) {
            Material::plain(c)
        } else {
            Material {
                color: c,
                pattern: Pattern::Checker {
                    size: 1.0,
                    amount: 0.2,
                },
            }
        }
    };
    for _ in 0..p.cubes {
        let s = b.range(p.cube_size);
        let at = b.point(s);
        let yaw = b.yaw();
        let m = paint(b);
        let base = if b.chance(0.2) {
            b.range([0.0, 4.0])
        } else {
            0.0
        };
        b.block(at, Vec3::splat(s), base, yaw, Kind::Block, m);
    }
    for _ in 0..p.towers {
        let w = b.range(p.tower_width);
        let d = b.range(p.tower_width);
        let ht = b.range(p.tower_height);
        let at = b.point(w);
        let yaw = b.yaw();
        let m = paint(b);
        b.block(at, Vec3::new(w, d, ht), 0.0, yaw, Kind::Block, m);
    }
    for _ in 0..p.spheres {
        let r = b.range(p.sphere_radius);
        let at = b.point(r);
        let z = r + if b.chance(0.3) {
            b.range([0.0, 5.0])
        } else {
            0.0
        };
        let m = paint(b);
        b.push(
            Shape::Sphere { radius: r },
            at.extend(z),
            0.0,
            Kind::Block,
            m,
        );
    }
    for _ in 0..p.cones {
        let r = b.range(p.cone_radius);
        let ht = r * b.range([1.5, 3.0]);
        let at = b.point(r);
        let m = paint(b);
        b.push(
            Shape::Cone {
                radius: r,
                half_height: ht * 0.5,
            },
            at.extend(ht * 0.5),
            0.0,
            Kind::Block,
            m,
        );
    }
    for _ in 0..p.poles {
        let at = b.point(1.0);
        let ht = b.range([4.0, 10.0]);
        let r = b.range([0.05, 0.15]);
        b.pole(at, r, ht, Kind::Pole, None);
    }
}

/// Cut `[-half, half]` into alternating blocks and streets; returns (block start, block end) pairs.
fn grid_cuts(b: &mut Builder, block: [f32; 2], street: [f32; 2], extra: f32) -> Vec<(f32, f32)> {
    let mut out = Vec::new();
    let mut x = -b.half - extra;
    while x < b.half + extra {
        let len = b.range(block);
        out.push((x, x + len));
        x += len + b.range(street);
    }
    out
}

fn city(b: &mut Builder, cfg: &WorldConfig) {
    let p = cfg.city.clone().unwrap_or_default();
    // Blocks extend beyond the flight region so that the skyline has no edge.
    let xs = grid_cuts(b, p.block_size, p.street_width, 40.0);
    let ys = grid_cuts(b, p.block_size, p.street_width, 40.0);
    const FACADES: [[u8; 3]; 6] = [
        [150, 150, 155],
        [185, 175, 160],
        [120, 130, 145],
        [200, 195, 185],
        [160, 120, 100],
        [90, 100, 110],
    ];
    let sidewalk = Material::noise([165, 160, 150], 0.6, 0.12);
    for &(x0, x1) in &xs {
        for &(y0, y1) in &ys {
            let c = Vec2::new((x0 + x1) * 0.5, (y0 + y1) * 0.5);
            let size = Vec2::new(x1 - x0, y1 - y0);
            // Sidewalk plinth (counts as ground).
            b.block(c, size.extend(0.15), 0.0, 0.0, Kind::Ground, sidewalk);
            let inner = size - Vec2::splat(5.0);
            if b.chance(p.plaza_probability) {
                let n = b.urange([3, 8]);
                for _ in 0..n {
                    let at = c + Vec2::new(
                        b.range([-0.5, 0.5]) * inner.x,
                        b.range([-0.5, 0.5]) * inner.y,
                    );
                    let ht = b.range([5.0, 12.0]);
                    b.tree(at, ht, false);
                }
                continue;
            }
            let nx = b.urange(p.buildings_per_side);
            let ny = b.urange(p.buildings_per_side);
            let lot = Vec2::new(inner.x / nx as f32, inner.y / ny as f32);
            for i in 0..nx {
                for j in 0..ny {
                    let at = c - inner * 0.5 + lot * Vec2::new(i as f32 + 0.5, j as f32 + 0.5);
                    let w = lot.x * b.range([0.75, 0.98]);
                    let d = lot.y * b.range([0.75, 0.98]);
                    let ht = {
                        // Skewed towards lower buildings, a few towers.
                        let u: f32 = b.range([0.0, 1.0]);
                        p.building_height[0] + (p.building_height[1] - p.building_height[0]) * u * u
                    };
                    let fc = FACADES[b.rng.random_range(0..FACADES.len())];
                    let facade = Material {
                        color: b.tint(fc, 0.12),
                        pattern: Pattern::Windows {
                            spacing: b.range([2.5, 4.0]),
                            floor: b.range([3.0, 4.0]),
                        },
                    };
                    b.block(at, Vec3::new(w, d, ht), 0.15, 0.0, Kind::Building, facade);
                }
            }
            // Street furniture along the block's edges: lamps, trees, parked cars.
            let edge = 1.2;
            let corners = [
                (Vec2::new(x0 + edge, y0 + edge), Vec2::X, x1 - x0, -Vec2::Y),
                (Vec2::new(x0 + edge, y1 - edge), Vec2::X, x1 - x0, Vec2::Y),
                (Vec2::new(x0 + edge, y0 + edge), Vec2::Y, y1 - y0, -Vec2::X),
                (Vec2::new(x1 - edge, y0 + edge), Vec2::Y, y1 - y0, Vec2::X),
            ];
            for (start, dir, len, out) in corners {
                let n = ((len - 2.0 * edge) / p.lamp_spacing).floor() as usize;
                for k in 0..=n {
                    let at = start + dir * (k as f32 * p.lamp_spacing);
                    if k == 0 {
                        // Traffic light at the corner.
                        let arm = (out.y).atan2(out.x);
                        b.pole(at, 0.12, 5.5, Kind::Pole, Some(arm));
                        continue;
                    }
                    let arm = out.y.atan2(out.x);
                    b.pole(at, 0.09, 7.0, Kind::Lamp, Some(arm));
                    let mid = at + dir * (p.lamp_spacing * 0.5);
                    if b.chance(p.tree_probability) {
                        let ht = b.range([5.0, 9.0]);
                        b.tree(mid, ht, false);
                    }
                    if b.chance(p.car_probability) {
                        let yaw = dir.y.atan2(dir.x);
                        b.car(mid + out * 2.5, yaw);
                    }
                }
            }
        }
    }
}

fn coastline(b: &mut Builder, cfg: &WorldConfig) {
    let p = cfg.coastline.clone().unwrap_or_default();
    let h = b.half + 60.0;
    // The sea: a water slab beyond the shore.
    let sea_w = h - p.shore_x;
    if sea_w > 0.0 {
        b.block(
            Vec2::new(p.shore_x + sea_w * 0.5, 0.0),
            Vec3::new(sea_w, 2.0 * h, 0.05),
            0.0,
            0.0,
            Kind::Water,
            Material::noise([40, 90, 140], 1.5, 0.15),
        );
    }
    // The coast road, parallel to the shore.
    let road_x = p.shore_x - 20.0;
    b.block(
        Vec2::new(road_x, 0.0),
        Vec3::new(8.0, 2.0 * h, 0.05),
        0.0,
        0.0,
        Kind::Road,
        Material {
            color: [70, 70, 75],
            pattern: Pattern::Stripes {
                period: 6.0,
                width: 0.15,
            },
        },
    );
    let land = |b: &mut Builder, margin: f32| loop {
        let q = b.point(margin);
        if q.x < p.shore_x - margin && (q.x - road_x).abs() > 6.0 {
            return q;
        }
    };
    for _ in 0..p.rocks {
        let r = b.range(p.rock_radius);
        let at = b.point(r);
        let grey = b.tint([120, 115, 105], 0.15);
        b.push(
            Shape::Sphere { radius: r },
            at.extend(r * 0.3),
            0.0,
            Kind::Rock,
            Material::noise(grey, 0.4, 0.3),
        );
    }
    for _ in 0..p.palms {
        let at = land(b, 2.0);
        let ht = b.range([6.0, 11.0]);
        b.tree(at, ht, true);
    }
    let spacing = 2.0 * b.half / p.poles.max(1) as f32;
    for i in 0..p.poles {
        let y = -b.half + spacing * (i as f32 + 0.5);
        b.pole(Vec2::new(road_x - 5.0, y), 0.14, 8.0, Kind::Pole, Some(0.0));
    }
    for _ in 0..p.houses {
        let at = land(b, 10.0);
        let w = b.range([7.0, 12.0]);
        let d = b.range([6.0, 10.0]);
        let ht = b.range([3.0, 6.0]);
        let yaw = b.yaw();
        b.house(at, w, d, ht, yaw);
    }
}

fn neighborhood(b: &mut Builder, cfg: &WorldConfig) {
    let p = cfg.neighborhood.clone().unwrap_or_default();
    // Streets run along y; each block between two streets holds two rows of lots.
    let road = Material {
        color: [75, 75, 80],
        pattern: Pattern::Stripes {
            period: 5.0,
            width: 0.12,
        },
    };
    let mut x = -b.half - 20.0;
    while x < b.half + 20.0 {
        // Street
        b.block(
            Vec2::new(x + p.street_width * 0.5, 0.0),
            Vec3::new(p.street_width, 2.0 * b.half + 80.0, 0.04),
            0.0,
            0.0,
            Kind::Road,
            road,
        );
        // Power poles along the street's east side.
        let mut y = -b.half - 20.0;
        while y < b.half + 20.0 {
            b.pole(
                Vec2::new(x + p.street_width + 0.6, y),
                0.14,
                9.0,
                Kind::Pole,
                Some(std::f32::consts::PI),
            );
            y += p.power_pole_spacing;
        }
        let x0 = x + p.street_width;
        // Two rows of lots, facing the streets on either side.
        let depth = b.range(p.lot_size);
        for row in 0..2 {
            let lx0 = x0 + row as f32 * depth;
            let mut y = -b.half - 20.0;
            while y < b.half + 20.0 {
                let width = b.range(p.lot_size);
                let c = Vec2::new(lx0 + depth * 0.5, y + width * 0.5);
                lot(b, &p, c, Vec2::new(depth, width), row == 0);
                y += width;
            }
        }
        x = x0 + 2.0 * depth;
    }
}

fn lot(b: &mut Builder, p: &crate::NeighborhoodParams, c: Vec2, size: Vec2, street_west: bool) {
    let face = if street_west { -1.0 } else { 1.0 };
    let w = b.range(p.house_size).min(size.x - 6.0);
    let d = b.range(p.house_size).min(size.y - 4.0);
    let ht = b.range(p.house_height);
    let house_at = c + Vec2::new(face * (size.x * 0.5 - w * 0.5 - 5.0), 0.0);
    b.house(house_at, w, d, ht, 0.0);
    if b.chance(p.car_probability) {
        let at = c + Vec2::new(face * (size.x * 0.5 - 2.5), size.y * 0.5 - 2.0);
        b.car(at, 0.0);
    }
    let n = b.urange(p.trees_per_lot);
    for _ in 0..n {
        // Trees in the back garden and along the sides.
        let at = c + Vec2::new(
            -face * b.range([0.0, 0.45]) * size.x,
            b.range([-0.45, 0.45]) * size.y,
        );
        let ht = b.range(p.tree_height);
        b.tree(at, ht, false);
    }
    if b.chance(p.fence_probability) {
        let fence = Material {
            color: b.tint([200, 190, 170], 0.1),
            pattern: Pattern::Stripes {
                period: 0.3,
                width: 0.05,
            },
        };
        // Fence along the lot's back and one side.
        let back = c + Vec2::new(-face * size.x * 0.5, 0.0);
        b.block(
            back,
            Vec3::new(0.08, size.y, 1.3),
            0.0,
            0.0,
            Kind::Fence,
            fence,
        );
        let side = c + Vec2::new(0.0, size.y * 0.5);
        b.block(
            side,
            Vec3::new(size.x, 0.08, 1.3),
            0.0,
            0.0,
            Kind::Fence,
            fence,
        );
    }
}

/// Obstacles placed by the world file's `[[place]]` entries.
fn place(b: &mut Builder, cfg: &WorldConfig) {
    for (i, p) in cfg.place.iter().enumerate() {
        let (shape, lift) = match &p.shape {
            PlaceShape::Box { size } => (
                Shape::Cuboid {
                    half_extents: Vec3::from_array(*size) * 0.5,
                },
                size[2] * 0.5,
            ),
            PlaceShape::Cylinder { radius, height } => (
                Shape::Cylinder {
                    radius: *radius,
                    half_height: height * 0.5,
                },
                height * 0.5,
            ),
            PlaceShape::Sphere { radius } => (Shape::Sphere { radius: *radius }, *radius),
            PlaceShape::Cone { radius, height } => (
                Shape::Cone {
                    radius: *radius,
                    half_height: height * 0.5,
                },
                height * 0.5,
            ),
            PlaceShape::Mesh { .. } => {
                let mesh = cfg.meshes[i]
                    .clone()
                    .expect("WorldConfig::load resolves every mesh placement");
                let lift = -mesh.min_z();
                (Shape::Mesh(mesh), lift)
            }
        };
        match p.position {
            Some(xy) => {
                let yaw = p.yaw_deg.to_radians();
                b.push(
                    shape,
                    Vec2::from_array(xy).extend(lift),
                    yaw,
                    p.kind,
                    p.material,
                );
            }
            None => {
                for _ in 0..p.count {
                    let at = b.point(2.0);
                    let yaw = b.yaw();
                    let m = Material {
                        color: b.tint(p.material.color, 0.15),
                        pattern: p.material.pattern,
                    };
                    b.push(shape.clone(), at.extend(lift), yaw, p.kind, m);
                }
            }
        }
    }
}
