//! The world files built into the binary (so `simrun` runs from any directory), and loading a world
//! directory from disk instead (`--worlds DIR`).

use anyhow::{Result, bail};
use simrun_world::{WorldConfig, parse_obj};
use std::path::{Path, PathBuf};

const EMBEDDED: [(&str, &str); 4] = [
    ("blocks", include_str!("../../../worlds/blocks.toml")),
    ("city", include_str!("../../../worlds/city.toml")),
    ("coastline", include_str!("../../../worlds/coastline.toml")),
    (
        "neighborhood",
        include_str!("../../../worlds/neighborhood.toml"),
    ),
];

const EMBEDDED_MESHES: [(&str, &[u8]); 1] = [(
    "meshes/rock.obj",
    include_bytes!("../../../worlds/meshes/rock.obj"),
)];

/// The world config of `map`: from `dir/<map>.toml` when a directory is given, else the embedded copy.
pub fn load(map: &str, dir: Option<&Path>) -> Result<WorldConfig> {
    if let Some(dir) = dir {
        let path = dir.join(format!("{map}.toml"));
        if !path.exists() {
            bail!("unknown map `{map}`: no {map}.toml in {}", dir.display());
        }
        return Ok(WorldConfig::load(&path)?);
    }
    let Some((_, text)) = EMBEDDED.iter().find(|(name, _)| *name == map) else {
        let known: Vec<_> = EMBEDDED.iter().map(|(n, _)| *n).collect();
        bail!(
            "unknown map `{map}`; known maps: {}, all (or pass --worlds DIR for your own)",
            known.join(", ")
        );
    };
    let label = PathBuf::from(format!("<embedded>/worlds/{map}.toml"));
    let resolve = |path: &Path, scale: f32, y_up: bool| {
        let rel = path.strip_prefix("worlds").unwrap_or(path);
        let key = rel.to_string_lossy().replace('\\', "/");
        match EMBEDDED_MESHES.iter().find(|(k, _)| *k == key) {
            Some((_, bytes)) => parse_obj(bytes, path, scale, y_up),
            None => simrun_world::load_obj(path, scale, y_up),
        }
    };
    Ok(WorldConfig::parse_with(
        text,
        &label,
        PathBuf::from("worlds"),
        &resolve,
    )?)
}
