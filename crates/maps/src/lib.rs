//! The maps: the world files built into the binary (so `simrun` runs from any directory), the one
//! list of map names ([`MAPS`], derived from them), and loading a world directory from disk instead
//! (`--worlds DIR`).
//!
//! It knows the world files and the world crate's parser, nothing of suites, flights or methods. A
//! new map is a world file in `worlds/` and one line in [`EMBEDDED`].

use anyhow::{Result, bail};
use simrun_world::{WorldConfig, parse_obj};
use std::path::{Path, PathBuf};

/// Each map's name and its embedded world file, in the order maps are listed everywhere (tables,
/// `--map all`, training's class labels).
const EMBEDDED: [(&str, &str); 4] = [
    ("blocks", include_str!("../../../worlds/blocks.toml")),
    ("city", include_str!("../../../worlds/city.toml")),
    ("coastline", include_str!("../../../worlds/coastline.toml")),
    (
        "neighborhood",
        include_str!("../../../worlds/neighborhood.toml"),
    ),
];

/// The maps, in order: the names of the embedded world files.
pub const MAPS: [&str; EMBEDDED.len()] = {
    let mut out = [""; EMBEDDED.len()];
    let mut i = 0;
    while i < EMBEDDED.len() {
        out[i] = EMBEDDED[i].0;
        i += 1;
    }
    out
};

/// The position of `map` in [`MAPS`] (training's class label), or an error naming the known maps.
pub fn index_of(map: &str) -> Result<usize> {
    match MAPS.iter().position(|m| *m == map) {
        Some(i) => Ok(i),
        None => bail!("unknown map `{map}`; known maps: {}", MAPS.join(", ")),
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_map_loads_and_the_list_is_the_embedded_files() {
        assert_eq!(MAPS, ["blocks", "city", "coastline", "neighborhood"]);
        for (i, m) in MAPS.iter().enumerate() {
            load(m, None).unwrap();
            assert_eq!(index_of(m).unwrap(), i);
        }
        let e = index_of("mars").unwrap_err().to_string();
        assert!(
            e.contains("unknown map `mars`") && e.contains("coastline"),
            "{e}"
        );
        let e = load("mars", None).unwrap_err().to_string();
        assert!(e.contains("unknown map `mars`"), "{e}");
    }
}
