//! Colour maps: turbo, and depth images to RGB on a log scale.

use std::sync::OnceLock;

/// Google's Turbo colour map (polynomial fit), `t` in `[0, 1]` (clamped), dark blue to dark red.
pub fn turbo(t: f32) -> [u8; 3] {
    let x = t.clamp(0.0, 1.0) as f64;
    let (x2, x3) = (x * x, x * x * x);
    let (x4, x5) = (x2 * x2, x2 * x3);
    let r = 0.13572138 + 4.6153926 * x - 42.66032258 * x2 + 132.13108234 * x3 - 152.94239396 * x4
        + 59.28637943 * x5;
    let g = 0.09140261 + 2.19418839 * x + 4.84296658 * x2 - 14.18503333 * x3
        + 4.27729857 * x4
        + 2.82956604 * x5;
    let b = 0.1066733 + 12.64194608 * x - 60.58204836 * x2 + 110.36276771 * x3 - 89.90310912 * x4
        + 27.34824973 * x5;
    let q = |c: f64| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    [q(r), q(g), q(b)]
}

/// Largest value of the depth colour scale (m, or a learned method's relative 0-255 unit).
pub const DEPTH_SCALE_MAX: f32 = 255.0;

/// Mantissa bits of `1 + depth` kept by the lookup table (512 steps per octave, 8 octaves).
const MANTISSA_BITS: u32 = 9;
const TABLE_LEN: usize = 8 << MANTISSA_BITS;

/// Lookup table indexed by the top bits of the float `1 + depth` in `[1, 256)`: one RGB per entry,
/// then black (sky, invalid) at `TABLE_LEN`.
fn depth_table() -> &'static [[u8; 3]] {
    static TABLE: OnceLock<Vec<[u8; 3]>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..TABLE_LEN)
            .map(|i| {
                // Centre of the entry's interval, as log2(1 + depth) in [0, 8).
                let bits = (0x3f80_0000u32) + (((i as u32) << 1 | 1) << (22 - MANTISSA_BITS));
                let t = f32::from_bits(bits).log2() / (DEPTH_SCALE_MAX + 1.0).log2();
                turbo(1.0 - t)
            })
            .chain(std::iter::once([0, 0, 0]))
            .collect()
    })
}

/// Colour a depth-like image (larger = farther) on a log scale: `log2(1 + d) / 8`, so 0 is red (near),
/// 255 and beyond dark blue (far); non-finite values (sky, no return) and negative ones are black.
/// Works for metres and for the learned methods' relative 0-255 depth alike. `out` is resized to
/// `3 * depth.len()`.
pub fn depth_to_rgb(depth: &[f32], out: &mut Vec<u8>) {
    out.clear();
    out.resize(depth.len() * 3, 0);
    depth_to_rgb_into(depth, out);
}

/// [`depth_to_rgb`] into a slice of exactly `3 * depth.len()` bytes.
pub(crate) fn depth_to_rgb_into(depth: &[f32], out: &mut [u8]) {
    debug_assert_eq!(out.len(), 3 * depth.len());
    let table = depth_table();
    let index = |d: f32| -> usize {
        // Non-finite and negative values take the black entry at TABLE_LEN (branch-free).
        let ok = d.is_finite() & (d >= 0.0);
        let bits = (1.0 + if ok { d } else { 0.0 }).to_bits();
        let i = (((bits - 0x3f80_0000) >> (23 - MANTISSA_BITS)) as usize).min(TABLE_LEN - 1);
        if ok { i } else { TABLE_LEN }
    };
    for (px, &d) in out.chunks_exact_mut(3).zip(depth) {
        px.copy_from_slice(&table[index(d)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_scale_is_monotone_and_marks_sky() {
        let d = [0.0, 1.0, 10.0, 100.0, 1000.0, f32::INFINITY, f32::NAN, -1.0];
        let mut out = Vec::new();
        depth_to_rgb(&d, &mut out);
        assert_eq!(out.len(), 24);
        // Near is red-dominant, far blue-dominant.
        assert!(out[0] > out[2]);
        assert!(out[3 * 3 + 2] > out[3 * 3]);
        for k in 5..8 {
            assert_eq!(&out[3 * k..3 * k + 3], &[0, 0, 0]);
        }
        // The table agrees with the exact mapping to within one step.
        for &v in &[0.3f32, 2.0, 7.5, 42.0, 200.0] {
            depth_to_rgb(&[v], &mut out);
            let t = (1.0 + v).log2() / 8.0;
            let exact = turbo(1.0 - t);
            for c in 0..3 {
                assert!(
                    (out[c] as i32 - exact[c] as i32).abs() <= 3,
                    "{v}: {out:?} {exact:?}"
                );
            }
        }
    }
}
