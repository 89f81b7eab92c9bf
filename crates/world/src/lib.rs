//! # simrun-world
//!
//! Procedural, seeded worlds for the simrun flight harness.
//!
//! This crate owns:
//! - the obstacle model ([`Obstacle`], [`Shape`], [`Kind`], [`Material`], [`Pattern`]): what a world is made
//!   of, in world coordinates (metres, `z` up, ground plane at `z = 0`, the map centred on the origin);
//! - the world definition files (`worlds/*.toml`, [`WorldConfig`]), parsed strictly (unknown keys are
//!   errors that name the file);
//! - the four generators (`blocks`, `city`, `coastline`, `neighborhood`), pure functions of a config and a
//!   seed: the same seed gives the same world, byte for byte;
//! - triangle meshes loaded from Wavefront OBJ files with `tobj`, placeable by any world file.
//!
//! It must not know about physics, cameras, planners or the harness: those crates read a [`World`], nothing
//! here reads them.

mod config;
mod generate;
pub mod limits;
mod mesh;
pub mod strict;

pub use config::{
    BlocksParams, CityParams, CoastlineParams, ConfigError, NeighborhoodParams, PlaceShape,
    Placement, Style, WorldConfig,
};
pub use generate::generate;
pub use mesh::{MeshError, TriMesh, load_obj, parse_obj};

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What an obstacle is; recorded with every collision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    Ground,
    Road,
    Water,
    Building,
    House,
    Roof,
    Tree,
    Trunk,
    Pole,
    Lamp,
    Car,
    Rock,
    Wall,
    Fence,
    Block,
    Mesh,
}

impl Kind {
    /// Lower-case name, as in world files and result JSON.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Ground => "ground",
            Kind::Road => "road",
            Kind::Water => "water",
            Kind::Building => "building",
            Kind::House => "house",
            Kind::Roof => "roof",
            Kind::Tree => "tree",
            Kind::Trunk => "trunk",
            Kind::Pole => "pole",
            Kind::Lamp => "lamp",
            Kind::Car => "car",
            Kind::Rock => "rock",
            Kind::Wall => "wall",
            Kind::Fence => "fence",
            Kind::Block => "block",
            Kind::Mesh => "mesh",
        }
    }
}

/// Procedural surface pattern evaluated by the camera at each visible point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum Pattern {
    /// Flat colour.
    Plain,
    /// Cell noise of the given cell size (m) and relative amplitude (0..1).
    Noise { scale: f32, amount: f32 },
    /// Window grid on vertical faces: window spacing (m), floor height (m).
    Windows { spacing: f32, floor: f32 },
    /// Checkerboard of the given square size (m).
    Checker { size: f32, amount: f32 },
    /// Stripes along world x and y every `period` m (road markings, fences, planks).
    Stripes { period: f32, width: f32 },
}

/// Surface appearance of an obstacle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Base colour, sRGB.
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub color: [u8; 3],
    pub pattern: Pattern,
}

impl Material {
    pub const fn plain(color: [u8; 3]) -> Self {
        Material {
            color,
            pattern: Pattern::Plain,
        }
    }
    pub const fn noise(color: [u8; 3], scale: f32, amount: f32) -> Self {
        Material {
            color,
            pattern: Pattern::Noise { scale, amount },
        }
    }
}

/// Geometry of an obstacle in its local frame (centred on its position; the local `z` axis is up).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Axis-aligned box in the local frame.
    Cuboid {
        half_extents: Vec3,
    },
    /// Cylinder along local `z`.
    Cylinder {
        radius: f32,
        half_height: f32,
    },
    Sphere {
        radius: f32,
    },
    /// Cone along local `z`, apex up.
    Cone {
        radius: f32,
        half_height: f32,
    },
    /// Triangle mesh (local coordinates, already scaled).
    Mesh(Arc<TriMesh>),
}

impl Shape {
    /// Radius of a sphere around the local origin that contains the shape.
    pub fn bounding_radius(&self) -> f32 {
        match self {
            Shape::Cuboid { half_extents } => half_extents.length(),
            Shape::Cylinder {
                radius,
                half_height,
            }
            | Shape::Cone {
                radius,
                half_height,
            } => (radius * radius + half_height * half_height).sqrt(),
            Shape::Sphere { radius } => *radius,
            Shape::Mesh(m) => m.bounding_radius(),
        }
    }
}

/// One static obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    pub shape: Shape,
    pub position: Vec3,
    pub rotation: Quat,
    pub kind: Kind,
    pub material: Material,
}

impl Obstacle {
    /// Axis-aligned bounds in world coordinates (conservative for rotated shapes).
    pub fn aabb(&self) -> (Vec3, Vec3) {
        let local = match &self.shape {
            Shape::Cuboid { half_extents } => *half_extents,
            Shape::Cylinder {
                radius,
                half_height,
            }
            | Shape::Cone {
                radius,
                half_height,
            } => Vec3::new(*radius, *radius, *half_height),
            Shape::Sphere { radius } => Vec3::splat(*radius),
            Shape::Mesh(m) => m.half_extent_about_origin(),
        };
        // Rotate the local box's extents (|R| * e).
        let m = glam::Mat3::from_quat(self.rotation);
        let e = Vec3::new(
            m.x_axis.x.abs() * local.x + m.y_axis.x.abs() * local.y + m.z_axis.x.abs() * local.z,
            m.x_axis.y.abs() * local.x + m.y_axis.y.abs() * local.y + m.z_axis.y.abs() * local.z,
            m.x_axis.z.abs() * local.x + m.y_axis.z.abs() * local.y + m.z_axis.z.abs() * local.z,
        );
        (self.position - e, self.position + e)
    }
}

/// Lighting and atmosphere, used by the camera.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Atmosphere {
    /// Direction towards the sun (need not be normalised).
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub sun_direction: [f32; 3],
    /// Sky colour at the horizon and at the zenith.
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub sky_horizon: [u8; 3],
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub sky_zenith: [u8; 3],
    /// Distance (m) at which fog reaches 63 % (exponential fog). 0 disables fog.
    pub fog_distance: f32,
}

impl Default for Atmosphere {
    fn default() -> Self {
        Atmosphere {
            sun_direction: [0.4, 0.3, 0.85],
            sky_horizon: [200, 215, 230],
            sky_zenith: [90, 140, 210],
            fog_distance: 400.0,
        }
    }
}

/// A generated world: the ground, the obstacles and the region flights may use.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// Map name (`blocks`, `city`, ...).
    pub name: String,
    /// Seed the world was generated from.
    pub seed: u64,
    /// Half the side of the square flight region, centred on the origin (m).
    pub half_extent: f32,
    /// Highest altitude a flight may be assigned (m).
    pub max_altitude: f32,
    /// Lowest altitude a flight may be assigned (m).
    pub min_altitude: f32,
    /// Ground material (the ground is the plane `z = 0` and is an obstacle of kind [`Kind::Ground`]).
    pub ground: Material,
    pub atmosphere: Atmosphere,
    pub obstacles: Vec<Obstacle>,
}

impl World {
    /// A stable 64-bit digest of the world's content (FNV-1a over a canonical text dump), used to show
    /// determinism and to stamp results.
    pub fn digest(&self) -> u64 {
        let mut h = simrun_hash::Fnv1a::new();
        let mut eat = |bytes: &[u8]| h.write(bytes);
        eat(self.name.as_bytes());
        eat(&self.seed.to_le_bytes());
        for f in [self.half_extent, self.max_altitude, self.min_altitude] {
            eat(&f.to_bits().to_le_bytes());
        }
        for o in &self.obstacles {
            eat(format!("{:?}", o.kind).as_bytes());
            for f in o
                .position
                .to_array()
                .iter()
                .chain(o.rotation.to_array().iter())
            {
                eat(&f.to_bits().to_le_bytes());
            }
            match &o.shape {
                Shape::Mesh(m) => {
                    for v in &m.vertices {
                        for f in v {
                            eat(&f.to_bits().to_le_bytes());
                        }
                    }
                }
                s => eat(format!("{s:?}").as_bytes()),
            }
            eat(format!("{:?}", o.material).as_bytes());
        }
        h.finish()
    }

    /// Distance from `p` to the nearest obstacle's bounding box, the ground plane excluded (a cheap
    /// clearance bound used when choosing start and goal points; exact clearance comes from the physics
    /// crate). Flat obstacles lying on the ground (roads, sidewalks, water, under 0.5 m tall) count only
    /// when `p` is within 0.5 m above them.
    pub fn aabb_clearance(&self, p: Vec3) -> f32 {
        let mut best = f32::INFINITY;
        for o in &self.obstacles {
            let (lo, hi) = o.aabb();
            let d = (lo - p).max(p - hi).max(Vec3::ZERO).length();
            if hi.z < 0.5 && p.z - hi.z > 0.5 {
                continue;
            }
            best = best.min(d);
        }
        best
    }
}
