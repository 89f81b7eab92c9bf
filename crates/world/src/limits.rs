//! Limits on a world file, checked when it is parsed ([`crate::WorldConfig::parse`]) so that
//! generating it can neither panic, loop forever nor exhaust memory: every number finite, every range
//! `[lo, hi]` non-empty, sizes positive and smaller than the world, counts bounded, and an upper
//! bound on the obstacles the file can generate under [`MAX_OBSTACLES`]. Each error names the key
//! and the limit. The README's "Limits and errors" lists them.

use crate::{Style, WorldConfig};

/// Largest `half_extent` (m). Positions are `f32`: at 2 km a step of the physics is still resolved
/// to well under a millimetre; at 1e6 m it is not, and flights time out.
pub const MAX_HALF_EXTENT: f32 = 2000.0;
/// Most obstacles a world file may generate, bounded from its keys before generating (the embedded
/// City, the densest, generates a few thousand).
pub const MAX_OBSTACLES: f64 = 200_000.0;
/// Largest count of one kind of obstacle (`cubes`, `rocks`, a placement's `count`, ...).
pub const MAX_COUNT: usize = 100_000;
/// Highest route altitude a world file or a suite may give (m above the ground).
pub const MAX_ALTITUDE: f32 = 500.0;
/// Tallest obstacle, wall or tree (m).
pub const MAX_HEIGHT: f32 = 1000.0;
/// Most triangles in one OBJ mesh, and the largest OBJ file read (bytes).
pub const MAX_MESH_TRIANGLES: usize = 1_000_000;
pub const MAX_MESH_BYTES: u64 = 256 << 20;

/// Obstacles a generator helper may push per item (a tree is a trunk and up to two crowns, a pole a
/// mast and an arm, a house walls and a roof, a car a body and a cabin).
const PER_ITEM: f64 = 3.0;

pub(crate) fn check(c: &WorldConfig) -> Result<(), String> {
    let half = c.half_extent;
    if !(half.is_finite() && (20.0..=MAX_HALF_EXTENT).contains(&half)) {
        return Err(format!(
            "half_extent must be a finite number from 20 to {MAX_HALF_EXTENT} m, got {half}"
        ));
    }
    let a = &c.atmosphere;
    if !(a.sun_direction.iter().all(|v| v.is_finite()) && a.sun_direction.iter().any(|v| *v != 0.0))
    {
        return Err(format!(
            "atmosphere.sun_direction must be a finite, non-zero vector, got {:?}",
            a.sun_direction
        ));
    }
    if !(a.fog_distance.is_finite() && a.fog_distance >= 0.0) {
        return Err(format!(
            "atmosphere.fog_distance must be a finite number >= 0 (0: no fog), got {}",
            a.fog_distance
        ));
    }
    pattern("ground", &c.ground.pattern)?;
    let mut k = Keys { half, bound: 0.0 };
    match c.style {
        Style::Blocks => {
            let p = c.blocks.clone().unwrap_or_default();
            k.height("[blocks] wall_height", p.wall_height)?;
            k.size("[blocks] cube_size", p.cube_size)?;
            k.size("[blocks] tower_width", p.tower_width)?;
            k.heights("[blocks] tower_height", p.tower_height)?;
            k.size("[blocks] sphere_radius", p.sphere_radius)?;
            k.size("[blocks] cone_radius", p.cone_radius)?;
            k.bound = 4.0;
            for (key, n) in [
                ("cubes", p.cubes),
                ("towers", p.towers),
                ("spheres", p.spheres),
                ("cones", p.cones),
                ("poles", p.poles),
            ] {
                k.count(&format!("[blocks] {key}"), n)?;
            }
        }
        Style::City => {
            let p = c.city.clone().unwrap_or_default();
            k.range(
                "[city] block_size",
                p.block_size,
                10.0,
                4.0 * MAX_HALF_EXTENT,
            )?;
            k.range(
                "[city] street_width",
                p.street_width,
                0.0,
                4.0 * MAX_HALF_EXTENT,
            )?;
            k.heights("[city] building_height", p.building_height)?;
            let [lo, hi] = p.buildings_per_side;
            if !(1..=100).contains(&lo) || hi < lo || hi > 100 {
                return Err(format!(
                    "[city] buildings_per_side must be [lo, hi] with 1 <= lo <= hi <= 100, got [{lo}, {hi}]"
                ));
            }
            k.range(
                "[city] lamp_spacing",
                [p.lamp_spacing; 2],
                1.0,
                4.0 * MAX_HALF_EXTENT,
            )?;
            for (key, v) in [
                ("tree_probability", p.tree_probability),
                ("car_probability", p.car_probability),
                ("plaza_probability", p.plaza_probability),
            ] {
                probability(&format!("[city] {key}"), v)?;
            }
            // Blocks cover the region and 40 m beyond each side; each holds a plinth, its buildings
            // or a plaza's trees, and along its four edges a lamp, a tree and a car every lamp_spacing.
            let cuts = ((2.0 * half as f64 + 80.0) / (p.block_size[0] + p.street_width[0]) as f64)
                .ceil()
                + 1.0;
            let buildings = (hi * hi).max(8) as f64;
            let slots = 4.0 * ((p.block_size[1] / p.lamp_spacing).floor() as f64 + 1.0);
            k.bound = cuts * cuts * (1.0 + PER_ITEM * (buildings + 3.0 * slots));
        }
        Style::Coastline => {
            let p = c.coastline.clone().unwrap_or_default();
            k.size("[coastline] rock_radius", p.rock_radius)?;
            // Palms and houses stand on land west of the shore, clear of the coast road 20 m inland.
            let land = -half + 40.0;
            if !(p.shore_x.is_finite() && (land..=1e6).contains(&p.shore_x)) {
                return Err(format!(
                    "[coastline] shore_x must be a finite number from -half_extent + 40 ({land} m) up, so that there is land to build on, got {}",
                    p.shore_x
                ));
            }
            k.bound = 2.0;
            for (key, n) in [
                ("rocks", p.rocks),
                ("palms", p.palms),
                ("poles", p.poles),
                ("houses", p.houses),
            ] {
                k.count(&format!("[coastline] {key}"), n)?;
            }
        }
        Style::Neighborhood => {
            let p = c.neighborhood.clone().unwrap_or_default();
            k.range(
                "[neighborhood] lot_size",
                p.lot_size,
                10.0,
                4.0 * MAX_HALF_EXTENT,
            )?;
            k.range(
                "[neighborhood] street_width",
                [p.street_width; 2],
                1.0,
                4.0 * MAX_HALF_EXTENT,
            )?;
            k.range(
                "[neighborhood] house_size",
                p.house_size,
                0.5,
                4.0 * MAX_HALF_EXTENT,
            )?;
            k.heights("[neighborhood] house_height", p.house_height)?;
            k.heights("[neighborhood] tree_height", p.tree_height)?;
            let [lo, hi] = p.trees_per_lot;
            if hi < lo || hi > 100 {
                return Err(format!(
                    "[neighborhood] trees_per_lot must be [lo, hi] with lo <= hi <= 100, got [{lo}, {hi}]"
                ));
            }
            k.range(
                "[neighborhood] power_pole_spacing",
                [p.power_pole_spacing; 2],
                1.0,
                4.0 * MAX_HALF_EXTENT,
            )?;
            for (key, v) in [
                ("fence_probability", p.fence_probability),
                ("car_probability", p.car_probability),
            ] {
                probability(&format!("[neighborhood] {key}"), v)?;
            }
            // Streets every street_width + two lot depths, 20 m beyond each side; along each, power
            // poles and two rows of lots, each lot a house, a car, its trees and two fences.
            let span = 2.0 * half as f64 + 40.0;
            let streets = (span / (p.street_width + 2.0 * p.lot_size[0]) as f64).ceil() + 1.0;
            let poles = (span / p.power_pole_spacing as f64).ceil() + 1.0;
            let lots = 2.0 * ((span / p.lot_size[0] as f64).ceil() + 1.0);
            k.bound = streets * (1.0 + PER_ITEM * poles + lots * PER_ITEM * (4.0 + hi as f64));
        }
    }
    for (i, p) in c.place.iter().enumerate() {
        let key = format!("place #{}", i + 1);
        if p.count > MAX_COUNT {
            return Err(format!(
                "{key}: count {} exceeds the limit of {MAX_COUNT}",
                p.count
            ));
        }
        if let Some(xy) = p.position
            && !xy.iter().all(|v| v.is_finite())
        {
            return Err(format!("{key}: position must be finite, got {xy:?}"));
        }
        pattern(&format!("{key}: material"), &p.material.pattern)?;
        if !p.yaw_deg.is_finite() {
            return Err(format!("{key}: yaw_deg must be finite, got {}", p.yaw_deg));
        }
        k.bound += p.count.max(1) as f64;
    }
    if k.bound > MAX_OBSTACLES {
        return Err(format!(
            "the file can generate up to {:.0} obstacles, over the limit of {MAX_OBSTACLES} (fewer or larger obstacles, wider spacings, or a smaller half_extent)",
            k.bound
        ));
    }
    Ok(())
}

/// Checks of one file's keys, with the running bound on obstacles.
struct Keys {
    half: f32,
    bound: f64,
}

impl Keys {
    /// A range `[lo, hi]`: finite, `min <= lo <= hi <= max`.
    fn range(&self, key: &str, [lo, hi]: [f32; 2], min: f32, max: f32) -> Result<(), String> {
        if lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max {
            Ok(())
        } else if lo == hi {
            Err(format!(
                "{key} must be a finite number from {min} to {max}, got {lo}"
            ))
        } else {
            Err(format!(
                "{key} must be [lo, hi] with {min} <= lo <= hi <= {max}, got [{lo}, {hi}]"
            ))
        }
    }
    /// The size of an obstacle scattered over the region: positive and at most half the region's
    /// half extent, so that the obstacle fits inside it.
    fn size(&self, key: &str, r: [f32; 2]) -> Result<(), String> {
        self.range(key, r, 0.01, self.half / 2.0)
    }
    fn heights(&self, key: &str, r: [f32; 2]) -> Result<(), String> {
        self.range(key, r, 0.01, MAX_HEIGHT)
    }
    fn height(&self, key: &str, v: f32) -> Result<(), String> {
        self.range(key, [v; 2], 0.01, MAX_HEIGHT)
    }
    fn count(&mut self, key: &str, n: usize) -> Result<(), String> {
        if n > MAX_COUNT {
            return Err(format!("{key} = {n} exceeds the limit of {MAX_COUNT}"));
        }
        self.bound += PER_ITEM * n as f64;
        Ok(())
    }
}

fn probability(key: &str, p: f32) -> Result<(), String> {
    if (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(format!("{key} must be a probability from 0 to 1, got {p}"))
    }
}

/// A surface pattern's lengths are positive and its amounts finite (the renderer divides by lengths).
fn pattern(key: &str, p: &crate::Pattern) -> Result<(), String> {
    use crate::Pattern::*;
    let (lengths, amounts): (&[f32], &[f32]) = match p {
        Plain => (&[], &[]),
        Noise { scale, amount } => (&[*scale][..], &[*amount][..]),
        Windows { spacing, floor } => (&[*spacing, *floor][..], &[][..]),
        Checker { size, amount } => (&[*size][..], &[*amount][..]),
        Stripes { period, width } => (&[*period][..], &[*width][..]),
    };
    if lengths.iter().all(|v| v.is_finite() && *v > 0.0) && amounts.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(format!(
            "{key}: the pattern's lengths must be positive and its numbers finite, got {p:?}"
        ))
    }
}
