//! World files that would make the generator panic, loop forever or exhaust memory are refused when
//! parsed, each error naming the file, the key and the limit. Before these checks each case below
//! panicked ("cannot sample empty range"), hung, or allocated without bound.

use simrun_world::{WorldConfig, generate, limits};
use std::path::{Path, PathBuf};

fn world(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/../../worlds/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

fn parse(text: &str) -> Result<WorldConfig, String> {
    WorldConfig::parse_with(
        text,
        Path::new("worlds/t.toml"),
        PathBuf::new(),
        &|p, s, y| simrun_world::parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", p, s, y),
    )
    .map_err(|e| e.to_string())
}

/// `base` with the line starting `key =` replaced by `key = value`.
fn with(base: &str, key: &str, value: &str) -> String {
    let line = base
        .lines()
        .find(|l| l.starts_with(&format!("{key} =")))
        .unwrap_or_else(|| panic!("no `{key}` in the world file"));
    base.replace(line, &format!("{key} = {value}"))
}

#[test]
fn the_embedded_worlds_are_within_every_limit() {
    for name in simrun_maps::MAPS {
        let cfg = parse(&world(name)).unwrap();
        let w = generate(&cfg, 7);
        assert!((w.obstacles.len() as f64) < limits::MAX_OBSTACLES / 10.0);
    }
}

#[test]
fn bad_generator_keys_are_errors_naming_file_key_and_limit() {
    let cases = [
        (
            "blocks",
            "cube_size",
            "[nan, 4.0]",
            "[blocks] cube_size must be [lo, hi]",
        ),
        (
            "blocks",
            "cube_size",
            "[8.0, 2.0]",
            "[blocks] cube_size must be [lo, hi]",
        ),
        // Obstacles larger than the world: there was no room to scatter them.
        ("blocks", "sphere_radius", "[1.0, 500.0]", "<= 60"),
        (
            "blocks",
            "cubes",
            "300000000",
            "cubes = 300000000 exceeds the limit of 100000",
        ),
        (
            "blocks",
            "wall_height",
            "inf",
            "[blocks] wall_height must be a finite number",
        ),
        (
            "city",
            "block_size",
            "[0.0, 0.0]",
            "[city] block_size must be a finite number from 10",
        ),
        (
            "city",
            "lamp_spacing",
            "0.0",
            "[city] lamp_spacing must be a finite number from 1",
        ),
        (
            "city",
            "buildings_per_side",
            "[3, 1]",
            "buildings_per_side must be [lo, hi]",
        ),
        (
            "city",
            "tree_probability",
            "nan",
            "tree_probability must be a probability",
        ),
        (
            "city",
            "half_extent",
            "2000.0",
            "obstacles, over the limit of 200000",
        ),
        (
            "coastline",
            "shore_x",
            "-1000.0",
            "[coastline] shore_x must be a finite number",
        ),
        (
            "coastline",
            "rocks",
            "18446744073709551615",
            "rocks = 18446744073709551615 exceeds",
        ),
        (
            "neighborhood",
            "power_pole_spacing",
            "0.0",
            "power_pole_spacing must be",
        ),
        (
            "neighborhood",
            "lot_size",
            "[1e-3, 1e-3]",
            "lot_size must be a finite number",
        ),
        (
            "neighborhood",
            "trees_per_lot",
            "[0, 1000000]",
            "trees_per_lot must be [lo, hi]",
        ),
        (
            "neighborhood",
            "half_extent",
            "1e6",
            "half_extent must be a finite number from 20 to 2000 m",
        ),
        // A route altitude of 1e30 m used to be flown (and "reached") unless a suite overrode it.
        (
            "blocks",
            "altitude",
            "[2.0, 1e30]",
            "altitude must be [min, max] with 0.5 <= min <= max <= 500 m",
        ),
    ];
    for (map, key, value, want) in cases {
        let text = with(&world(map), key, value);
        let e = parse(&text).expect_err(&format!("{map} {key} = {value} was accepted"));
        assert!(
            e.contains("worlds/t.toml") && e.contains(want),
            "{map} {key} = {value}: {e}"
        );
    }
}

#[test]
fn bad_materials_placements_and_atmospheres_are_errors() {
    let base = world("coastline");
    let cases = [
        (
            base.replace("scale = 2.0, amount = 0.2", "scale = 0.0, amount = 0.2"),
            "ground: the pattern's lengths must be positive",
        ),
        (
            base.replace("fog_distance = 500.0", "fog_distance = nan"),
            "atmosphere.fog_distance",
        ),
        (
            base.replace(
                "sun_direction = [0.3, -0.4, 0.85]",
                "sun_direction = [0.0, 0.0, 0.0]",
            ),
            "atmosphere.sun_direction",
        ),
        (
            base.replace("count = 10", "count = 100000000"),
            "place #1: count 100000000 exceeds the limit of 100000",
        ),
    ];
    for (text, want) in cases {
        assert_ne!(text, base, "{want}: the edit did not apply");
        let e = parse(&text).unwrap_err();
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn meshes_over_the_triangle_limit_or_overflowing_their_scale_are_errors() {
    let n = limits::MAX_MESH_TRIANGLES + 1;
    let mut obj = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    obj.push_str(&"f 1 2 3\n".repeat(n));
    let e = simrun_world::parse_obj(obj.as_bytes(), Path::new("big.obj"), 1.0, false).unwrap_err();
    assert!(
        e.to_string().contains("big.obj")
            && e.to_string()
                .contains("exceeds the limit of 1000000 triangles"),
        "{e}"
    );
    let e = simrun_world::parse_obj(
        b"v 1e30 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        Path::new("s.obj"),
        1e30,
        false,
    )
    .unwrap_err();
    assert!(e.to_string().contains("vertex 0 is not finite"), "{e}");
}
