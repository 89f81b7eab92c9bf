//! World definition files (`worlds/<map>.toml`).
//!
//! Every table is parsed with `deny_unknown_fields`: a misspelt key is an error naming the file, never a
//! silently ignored setting. Keys left out take the defaults documented on each field.

use crate::{Atmosphere, Kind, Material, Pattern, TriMesh, load_obj};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Which generator builds the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Style {
    Blocks,
    City,
    Coastline,
    Neighborhood,
}

/// A parsed world definition.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Map name used on the command line and in results.
    pub name: String,
    pub style: Style,
    /// Half the side of the square flight region (m).
    pub half_extent: f32,
    /// Range of flight altitudes (m above ground).
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub altitude: [f32; 2],
    #[serde(default)]
    pub atmosphere: Atmosphere,
    /// Ground material.
    pub ground: Material,
    #[serde(default)]
    pub blocks: Option<BlocksParams>,
    #[serde(default)]
    pub city: Option<CityParams>,
    #[serde(default)]
    pub coastline: Option<CoastlineParams>,
    #[serde(default)]
    pub neighborhood: Option<NeighborhoodParams>,
    /// Extra obstacles any world may place (fixed or scattered), OBJ meshes included.
    #[serde(default)]
    pub place: Vec<Placement>,
    /// Directory the file was read from (mesh paths are relative to it). Not a TOML key.
    #[serde(skip)]
    pub dir: PathBuf,
    /// The loaded mesh of each `[[place]]` entry that is a mesh (same order as `place`). Not a TOML key.
    #[serde(skip)]
    pub meshes: Vec<Option<Arc<TriMesh>>>,
}

/// Blocks: a walled arena with scattered cubes, towers, spheres and cones.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BlocksParams {
    pub wall_height: f32,
    pub cubes: usize,
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub cube_size: [f32; 2],
    pub towers: usize,
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub tower_width: [f32; 2],
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub tower_height: [f32; 2],
    pub spheres: usize,
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub sphere_radius: [f32; 2],
    pub cones: usize,
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub cone_radius: [f32; 2],
    pub poles: usize,
}

impl Default for BlocksParams {
    fn default() -> Self {
        BlocksParams {
            wall_height: 20.0,
            cubes: 60,
            cube_size: [2.0, 8.0],
            towers: 20,
            tower_width: [3.0, 8.0],
            tower_height: [12.0, 40.0],
            spheres: 15,
            sphere_radius: [1.0, 4.0],
            cones: 15,
            cone_radius: [1.0, 4.0],
            poles: 10,
        }
    }
}

/// City: a street grid of tall buildings, lamps, traffic lights, trees and parked cars.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CityParams {
    /// Side length range of a city block (m).
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub block_size: [f32; 2],
    /// Street width range (m).
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub street_width: [f32; 2],
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub building_height: [f32; 2],
    /// Buildings along each side of a block.
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub buildings_per_side: [usize; 2],
    /// Spacing of street lamps along streets (m).
    pub lamp_spacing: f32,
    /// Probability of a street tree at each lamp slot.
    pub tree_probability: f32,
    /// Probability of a parked car at each lamp slot.
    pub car_probability: f32,
    /// Probability that a block is a plaza (low buildings, open space).
    pub plaza_probability: f32,
}

impl Default for CityParams {
    fn default() -> Self {
        CityParams {
            block_size: [30.0, 60.0],
            street_width: [8.0, 20.0],
            building_height: [8.0, 90.0],
            buildings_per_side: [1, 3],
            lamp_spacing: 15.0,
            tree_probability: 0.35,
            car_probability: 0.3,
            plaza_probability: 0.1,
        }
    }
}

/// Coastline: open terrain beside the sea, a coast road, sparse rocks, palms, poles and houses.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CoastlineParams {
    /// `x` coordinate of the shore (sea for larger `x`).
    pub shore_x: f32,
    pub rocks: usize,
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub rock_radius: [f32; 2],
    pub palms: usize,
    pub poles: usize,
    pub houses: usize,
}

impl Default for CoastlineParams {
    fn default() -> Self {
        CoastlineParams {
            shore_x: 60.0,
            rocks: 25,
            rock_radius: [0.8, 3.5],
            palms: 40,
            poles: 15,
            houses: 6,
        }
    }
}

/// Neighborhood: suburban lots with houses, roofs, fences, trees, power poles and cars.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NeighborhoodParams {
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub lot_size: [f32; 2],
    pub street_width: f32,
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub house_size: [f32; 2],
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub house_height: [f32; 2],
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub trees_per_lot: [usize; 2],
    #[serde(deserialize_with = "crate::strict::exactly")]
    pub tree_height: [f32; 2],
    pub fence_probability: f32,
    pub power_pole_spacing: f32,
    pub car_probability: f32,
}

impl Default for NeighborhoodParams {
    fn default() -> Self {
        NeighborhoodParams {
            lot_size: [22.0, 32.0],
            street_width: 10.0,
            house_size: [8.0, 14.0],
            house_height: [3.0, 7.0],
            trees_per_lot: [0, 3],
            tree_height: [5.0, 14.0],
            fence_probability: 0.5,
            power_pole_spacing: 30.0,
            car_probability: 0.4,
        }
    }
}

/// Shape of a placed obstacle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "lowercase", tag = "type")]
pub enum PlaceShape {
    Box {
        #[serde(deserialize_with = "crate::strict::exactly")]
        size: [f32; 3],
    },
    Cylinder {
        radius: f32,
        height: f32,
    },
    Sphere {
        radius: f32,
    },
    Cone {
        radius: f32,
        height: f32,
    },
    /// OBJ file, relative to the world file's directory.
    Mesh {
        file: PathBuf,
        #[serde(default = "one")]
        scale: f32,
        /// The OBJ file is `y` up (most exporters); rotated to our `z` up.
        #[serde(default = "yes")]
        y_up: bool,
    },
}

fn one() -> f32 {
    1.0
}
fn yes() -> bool {
    true
}

/// An obstacle (or a scattered set of them) that a world file places explicitly.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    pub shape: PlaceShape,
    pub kind: Kind,
    #[serde(default = "default_material")]
    pub material: Material,
    /// Ground position `[x, y]`; the obstacle stands on the ground. Omit and set `count` to scatter.
    #[serde(default)]
    #[serde(deserialize_with = "crate::strict::exactly_opt")]
    pub position: Option<[f32; 2]>,
    /// Number of copies scattered uniformly over the map (with random yaw), when `position` is absent.
    #[serde(default)]
    pub count: usize,
    /// Yaw in degrees (fixed placements).
    #[serde(default)]
    pub yaw_deg: f32,
}

fn default_material() -> Material {
    Material {
        color: [150, 150, 150],
        pattern: Pattern::Noise {
            scale: 0.5,
            amount: 0.2,
        },
    }
}

/// A problem with a world file; always names the file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read world file: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: malformed world file: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error(transparent)]
    Mesh(#[from] crate::MeshError),
}

impl WorldConfig {
    /// Read and validate a world file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        let dir = path.parent().map(Path::to_owned).unwrap_or_default();
        Self::parse(&text, path, dir)
    }

    /// Parse world-file text; `path` is only used in error messages, `dir` resolves mesh paths on disk.
    pub fn parse(text: &str, path: &Path, dir: PathBuf) -> Result<Self, ConfigError> {
        Self::parse_with(text, path, dir, &|file, scale, y_up| {
            load_obj(file, scale, y_up)
        })
    }

    /// Parse world-file text, loading meshes through `mesh` (called with the mesh path joined to `dir`,
    /// the scale and the y-up flag): lets a binary serve embedded meshes.
    pub fn parse_with(
        text: &str,
        path: &Path,
        dir: PathBuf,
        mesh: &dyn Fn(&Path, f32, bool) -> Result<TriMesh, crate::MeshError>,
    ) -> Result<Self, ConfigError> {
        let mut cfg: WorldConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        cfg.dir = dir;
        cfg.validate().map_err(|message| ConfigError::Invalid {
            path: path.to_owned(),
            message,
        })?;
        for p in &cfg.place {
            let mesh = match &p.shape {
                PlaceShape::Mesh { file, scale, y_up } => {
                    Some(Arc::new(mesh(&cfg.dir.join(file), *scale, *y_up)?))
                }
                _ => None,
            };
            cfg.meshes.push(mesh);
        }
        Ok(cfg)
    }

    fn validate(&self) -> Result<(), String> {
        crate::limits::check(self)?;
        let [lo, hi] = self.altitude;
        let top = crate::limits::MAX_ALTITUDE;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.5 && hi >= lo && hi <= top) {
            return Err(format!(
                "altitude must be [min, max] with 0.5 <= min <= max <= {top} m, got [{lo}, {hi}]"
            ));
        }
        let present = [
            (Style::Blocks, self.blocks.is_some(), "blocks"),
            (Style::City, self.city.is_some(), "city"),
            (Style::Coastline, self.coastline.is_some(), "coastline"),
            (
                Style::Neighborhood,
                self.neighborhood.is_some(),
                "neighborhood",
            ),
        ];
        for (style, is_there, table) in present {
            if is_there && style != self.style {
                return Err(format!(
                    "table [{table}] does not belong to a world of style {:?}",
                    self.style
                ));
            }
        }
        for (i, p) in self.place.iter().enumerate() {
            if p.position.is_none() && p.count == 0 {
                return Err(format!(
                    "place #{}: give either `position` or a `count` to scatter",
                    i + 1
                ));
            }
            let dims: Vec<f32> = match &p.shape {
                PlaceShape::Box { size } => size.to_vec(),
                PlaceShape::Cylinder { radius, height } | PlaceShape::Cone { radius, height } => {
                    vec![*radius, *height]
                }
                PlaceShape::Sphere { radius } => vec![*radius],
                PlaceShape::Mesh { scale, .. } => vec![*scale],
            };
            if dims.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
                return Err(format!(
                    "place #{}: sizes must be positive and finite, got {dims:?}",
                    i + 1
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "t"
style = "blocks"
half_extent = 50.0
altitude = [2.0, 5.0]
ground = { color = [90, 110, 70], pattern = { type = "plain" } }
"#;

    #[test]
    fn minimal_file_parses_with_defaults() {
        let c = WorldConfig::parse(MINIMAL, Path::new("t.toml"), PathBuf::new()).unwrap();
        assert_eq!(c.style, Style::Blocks);
        assert!(c.blocks.is_none());
    }

    #[test]
    fn unknown_key_is_an_error_naming_the_file() {
        let text = format!("{MINIMAL}\nbogus = 3\n");
        let e = WorldConfig::parse(&text, Path::new("worlds/t.toml"), PathBuf::new())
            .unwrap_err()
            .to_string();
        assert!(e.contains("worlds/t.toml") && e.contains("bogus"), "{e}");
    }

    #[test]
    fn unknown_key_in_generator_table_is_an_error() {
        let text = format!("{MINIMAL}\n[blocks]\ncubez = 3\n");
        let e = WorldConfig::parse(&text, Path::new("t.toml"), PathBuf::new()).unwrap_err();
        assert!(e.to_string().contains("cubez"), "{e}");
    }

    #[test]
    fn wrong_generator_table_is_an_error() {
        let text = format!("{MINIMAL}\n[city]\nlamp_spacing = 3.0\n");
        assert!(WorldConfig::parse(&text, Path::new("t.toml"), PathBuf::new()).is_err());
    }

    #[test]
    fn bad_altitude_is_an_error() {
        let text = MINIMAL.replace("[2.0, 5.0]", "[5.0, 2.0]");
        let e = WorldConfig::parse(&text, Path::new("t.toml"), PathBuf::new()).unwrap_err();
        assert!(e.to_string().contains("altitude"), "{e}");
    }

    /// A fixed-length list with more values than it takes is an error naming the file, never
    /// truncated: the range, a colour, a generator's range.
    #[test]
    fn a_list_longer_than_its_field_is_an_error() {
        for (from, to) in [
            ("[2.0, 5.0]", "[2.0, 5.0, 40.0]"),
            ("[90, 110, 70]", "[90, 110, 70, 255]"),
        ] {
            let text = MINIMAL.replace(from, to);
            let e = WorldConfig::parse(&text, Path::new("t.toml"), PathBuf::new())
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("t.toml") && (e.contains("got 3") || e.contains("got 4")),
                "{e}"
            );
        }
        let text = format!("{MINIMAL}[blocks]\ncube_size = [1.0, 2.0, 3.0]\n");
        let e = WorldConfig::parse(&text, Path::new("t.toml"), PathBuf::new()).unwrap_err();
        assert!(e.to_string().contains("exactly 2 values, got 3"), "{e}");
    }
}
