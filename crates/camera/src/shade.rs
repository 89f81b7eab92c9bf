//! The shading model every renderer reproduces. Only 32-bit integer and f32 arithmetic, so that a GPU
//! shader can follow it step by step.

use glam::Vec3;
use simrun_world::{Atmosphere, Material, Pattern};

/// Integer hash of a lattice cell, in `[0, 1)`. Wrapping u32 arithmetic only.
pub fn hash3(x: i32, y: i32, z: i32) -> f32 {
    let mut h = (x as u32)
        .wrapping_mul(0x8da6_b343)
        .wrapping_add((y as u32).wrapping_mul(0xd816_3841))
        .wrapping_add((z as u32).wrapping_mul(0xcb1a_b31f));
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f32 / 16_777_216.0
}

/// `x.floor()`, bit for bit (signed zeros and NaN included), without a call into libm: the target's
/// baseline x86-64 has no rounding instruction, and `floorf` was a measurable part of shading.
#[inline(always)]
pub fn floor(x: f32) -> f32 {
    if x.is_nan() || x.abs() >= 8_388_608.0 {
        // NaN, and every float from 2^23 up, is its own floor.
        return x;
    }
    let t = (x as i32) as f32;
    let t = if t > x { t - 1.0 } else { t };
    t.copysign(x)
}

/// `x.floor() as i32`, with the same saturation.
#[inline(always)]
fn floor_i32(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x {
        i.saturating_sub(1)
    } else {
        i
    }
}

fn cell(p: Vec3, size: f32) -> (i32, i32, i32) {
    let q = p / size;
    (floor_i32(q.x), floor_i32(q.y), floor_i32(q.z))
}

/// Brightness factor (and whether the point is a marking) of a pattern at world point `p` with normal `n`.
/// Returns `(factor, marking)`: marking points are painted near-white.
pub fn pattern_factor(pattern: &Pattern, p: Vec3, n: Vec3) -> (f32, bool) {
    match *pattern {
        Pattern::Plain => (1.0, false),
        Pattern::Noise { scale, amount } => {
            let (x, y, z) = cell(p, scale);
            (1.0 + amount * (2.0 * hash3(x, y, z) - 1.0), false)
        }
        Pattern::Checker { size, amount } => {
            let (x, y, z) = cell(p, size);
            let odd = (x + y + z).rem_euclid(2) == 1;
            (if odd { 1.0 + amount } else { 1.0 - amount }, false)
        }
        Pattern::Windows { spacing, floor } => {
            if n.z.abs() > 0.5 {
                let (x, y, z) = cell(p, 1.0);
                return (0.85 + 0.1 * hash3(x, y, z), false);
            }
            // Coordinate along the face.
            let s = p.x * -n.y + p.y * n.x;
            let fs = s / spacing - self::floor(s / spacing);
            let fz = p.z / floor - self::floor(p.z / floor);
            if fs > 0.2 && fs < 0.8 && fz > 0.3 && fz < 0.85 {
                let lit = hash3(floor_i32(s / spacing), floor_i32(p.z / floor), 7);
                (0.3 + 0.35 * lit, false)
            } else {
                (1.0, false)
            }
        }
        Pattern::Stripes { period, width } => {
            let fx = p.x / period - self::floor(p.x / period);
            let fy = p.y / period - self::floor(p.y / period);
            let w = width / period;
            (1.0, fx < w || fy < w)
        }
    }
}

/// Sky colour along a world-space viewing direction.
pub fn sky_color(atm: &Atmosphere, dir: Vec3) -> [u8; 3] {
    let d = dir.normalize();
    let t = d.z.clamp(0.0, 1.0).sqrt();
    let mut out = [0u8; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let h = atm.sky_horizon[i] as f32;
        let z = atm.sky_zenith[i] as f32;
        *o = (h + (z - h) * t + 0.5) as u8;
    }
    out
}

/// Colour of a surface point: material pattern, Lambert shading from the sun plus ambient, exponential
/// fog towards the horizon colour at `distance` (Euclidean, m).
pub fn shade(atm: &Atmosphere, m: &Material, p: Vec3, n: Vec3, distance: f32) -> [u8; 3] {
    shade_lit(atm, sun_direction(atm), m, p, n, distance)
}

/// The unit sun direction of [`shade`] (computed once per frame by renderers).
pub fn sun_direction(atm: &Atmosphere) -> Vec3 {
    Vec3::from_array(atm.sun_direction).normalize()
}

/// [`shade`] with the sun direction already normalised ([`sun_direction`]): the same bits.
#[inline]
pub fn shade_lit(
    atm: &Atmosphere,
    sun: Vec3,
    m: &Material,
    p: Vec3,
    n: Vec3,
    distance: f32,
) -> [u8; 3] {
    let light = 0.45 + 0.55 * n.dot(sun).max(0.0);
    // Sample the pattern 1 mm inside the surface: a face lying exactly on a cell boundary (a roof at
    // z = 8 with 1 m cells) must not take its cell from rounding.
    let (factor, marking) = pattern_factor(&m.pattern, p - n * 1e-3, n);
    let fog = if atm.fog_distance > 0.0 {
        1.0 - (-distance / atm.fog_distance).exp()
    } else {
        0.0
    };
    let mut out = [0u8; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let base = if marking { 235.0 } else { m.color[i] as f32 };
        let c = (base * factor * light).min(255.0);
        let h = atm.sky_horizon[i] as f32;
        *o = (c + (h - c) * fog + 0.5).clamp(0.0, 255.0) as u8;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_is_in_unit_interval_and_varies() {
        let mut seen = std::collections::HashSet::new();
        for x in -50..50 {
            let h = hash3(x, 3, -7);
            assert!((0.0..1.0).contains(&h));
            seen.insert((h * 1000.0) as i32);
        }
        assert!(seen.len() > 60);
    }

    #[test]
    fn the_inline_floor_is_floor_bit_for_bit() {
        let mut xs = vec![
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1.5,
            2.999_999_8,
            -2.999_999_8,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            -8_388_609.0,
            1e20,
            -1e20,
            3e9,
            -3e9,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let mut h = 0x1234_5678u32;
        for _ in 0..100_000 {
            h ^= h << 13;
            h ^= h >> 17;
            h ^= h << 5;
            xs.push(f32::from_bits(h));
            xs.push((h as f32 / u32::MAX as f32 - 0.5) * 2000.0);
        }
        for x in xs {
            if x.is_nan() {
                assert!(floor(x).is_nan());
            } else {
                assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "floor({x:e})");
            }
            assert_eq!(floor_i32(x), x.floor() as i32, "floor_i32({x:e})");
        }
    }

    #[test]
    fn fog_fades_to_horizon() {
        let atm = Atmosphere::default();
        let m = Material::plain([10, 10, 10]);
        let far = shade(&atm, &m, Vec3::ZERO, Vec3::Z, 1e6);
        assert_eq!(far, atm.sky_horizon);
        let near = shade(&atm, &m, Vec3::ZERO, Vec3::Z, 0.0);
        assert!(near[0] < 20);
    }
}
