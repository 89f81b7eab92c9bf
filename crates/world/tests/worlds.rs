//! The shipped world files: they parse, generate deterministically and contain what each style promises.

use simrun_world::{Kind, Shape, WorldConfig, generate};
use std::path::PathBuf;

fn config(name: &str) -> WorldConfig {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../worlds/{name}.toml"));
    WorldConfig::load(&p).unwrap()
}

use simrun_maps::MAPS;

#[test]
fn same_seed_same_world_byte_for_byte() {
    for m in MAPS {
        let c = config(m);
        let a = generate(&c, 42);
        let b = generate(&c, 42);
        assert_eq!(a, b, "{m}");
        assert_eq!(a.digest(), b.digest());
        let other = generate(&c, 43);
        assert_ne!(
            a.digest(),
            other.digest(),
            "{m}: seeds 42 and 43 gave the same world"
        );
    }
}

#[test]
fn worlds_contain_their_obstacle_kinds_and_thin_obstacles() {
    for m in MAPS {
        let w = generate(&config(m), 7);
        let has = |k: Kind| w.obstacles.iter().any(|o| o.kind == k);
        let thin = w
            .obstacles
            .iter()
            .any(|o| matches!(o.shape, Shape::Cylinder { radius, .. } if radius <= 0.15));
        assert!(thin, "{m}: no thin poles or trunks");
        for o in &w.obstacles {
            assert!(o.position.is_finite(), "{m}: non-finite obstacle");
        }
        match m {
            "blocks" => assert!(has(Kind::Block) && has(Kind::Wall)),
            "city" => assert!(
                has(Kind::Building)
                    && has(Kind::Lamp)
                    && has(Kind::Pole)
                    && has(Kind::Car)
                    && has(Kind::Tree)
            ),
            "coastline" => assert!(has(Kind::Water) && has(Kind::Rock) && has(Kind::Trunk)),
            "neighborhood" => assert!(
                has(Kind::House)
                    && has(Kind::Roof)
                    && has(Kind::Fence)
                    && has(Kind::Tree)
                    && has(Kind::Pole)
            ),
            _ => unreachable!(),
        }
    }
}

#[test]
fn coastline_places_obj_rocks() {
    let w = generate(&config("coastline"), 1);
    let meshes = w
        .obstacles
        .iter()
        .filter(|o| matches!(o.shape, Shape::Mesh(_)) && o.kind == Kind::Rock)
        .count();
    assert_eq!(meshes, 10);
}

#[test]
fn city_is_denser_than_coastline() {
    let density = |m: &str| {
        let w = generate(&config(m), 3);
        let area = (2.0 * w.half_extent).powi(2);
        // Footprint of obstacles taller than 2 m inside the flight region.
        let mut covered = 0.0;
        for o in &w.obstacles {
            let (lo, hi) = o.aabb();
            if hi.z > 2.0 && lo.x.abs() < w.half_extent && lo.y.abs() < w.half_extent {
                covered += (hi.x - lo.x) * (hi.y - lo.y);
            }
        }
        covered / area
    };
    let (city, coast) = (density("city"), density("coastline"));
    assert!(city > 4.0 * coast, "city {city} vs coastline {coast}");
}
