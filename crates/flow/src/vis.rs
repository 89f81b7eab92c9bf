//! PNG input and flow visualisation: the Middlebury colour wheel (hue =
//! direction, saturation = length) and the grey magnitude map that the paper
//! shows as "simplified depth".

use std::io::BufWriter;
use std::path::Path;

use crate::error::FlowError;
use crate::field::FlowField;
use crate::image::{GrayImage, rgb_to_gray_u8};

/// Reads a PNG as a grey image on the 0..=255 scale. Colour images are
/// converted with OpenCV's weights (see [`rgb_to_gray_u8`]), alpha is
/// ignored, 16-bit samples are scaled to 0..=255 (kept fractional), palette
/// and low-bit-depth images are expanded.
pub fn read_png_gray(path: impl AsRef<Path>) -> Result<GrayImage, FlowError> {
    let path = path.as_ref();
    decode_png_gray(open(path)?, path)
}

fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>, FlowError> {
    let file = std::fs::File::open(path).map_err(|source| FlowError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(std::io::BufReader::new(file))
}

/// The largest image [`read_png_gray`] decodes, in pixels (4096 x 4096): dense flow needs about
/// 140 bytes per pixel, so this keeps a pair inside about 5 GB. Checked from the PNG header, before
/// any pixel is decoded; downscale larger images first.
pub const MAX_PIXELS: u64 = 4096 * 4096;

/// [`read_png_gray`] from any reader; `path` names the image in errors.
pub fn decode_png_gray(
    input: impl std::io::BufRead + std::io::Seek,
    path: &Path,
) -> Result<GrayImage, FlowError> {
    let mut data = Vec::new();
    let (w, h) = decode_pixels(input, path, |px, channels, sixteen| {
        let s = |c: usize| -> f32 {
            if sixteen {
                f32::from(u16::from_be_bytes([px[2 * c], px[2 * c + 1]])) / 257.0
            } else {
                f32::from(px[c])
            }
        };
        let v = if channels >= 3 {
            if sixteen {
                0.299 * s(0) + 0.587 * s(1) + 0.114 * s(2)
            } else {
                f32::from(rgb_to_gray_u8(px[0], px[1], px[2]))
            }
        } else {
            s(0)
        };
        data.push(v);
    })?;
    GrayImage::from_f32(w, h, data)
}

/// A colour image: `width * height * 3` bytes, row-major RGB.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height * 3` bytes, row-major RGB.
    pub data: Vec<u8>,
}

/// Reads a PNG as 8-bit RGB: grey images are repeated into the three channels, alpha is ignored,
/// 16-bit samples are rounded to 8 bits, palette and low-bit-depth images are expanded. The size
/// limit is [`MAX_PIXELS`], as for [`read_png_gray`].
pub fn read_png_rgb(path: impl AsRef<Path>) -> Result<RgbImage, FlowError> {
    let path = path.as_ref();
    decode_png_rgb(open(path)?, path)
}

/// [`read_png_rgb`] from any reader; `path` names the image in errors.
pub fn decode_png_rgb(
    input: impl std::io::BufRead + std::io::Seek,
    path: &Path,
) -> Result<RgbImage, FlowError> {
    let mut data = Vec::new();
    let (width, height) = decode_pixels(input, path, |px, channels, sixteen| {
        let s = |c: usize| -> u8 {
            if sixteen {
                ((u32::from(u16::from_be_bytes([px[2 * c], px[2 * c + 1]])) + 128) / 257) as u8
            } else {
                px[c]
            }
        };
        if channels >= 3 {
            data.extend([s(0), s(1), s(2)]);
        } else {
            data.extend([s(0); 3]);
        }
    })?;
    Ok(RgbImage {
        width,
        height,
        data,
    })
}

/// Decode a PNG and hand each pixel's samples (`channels` of them, two bytes each when `sixteen`)
/// to `each`, row by row; returns the size. The header's size is checked against [`MAX_PIXELS`]
/// before any pixel is decoded.
fn decode_pixels(
    input: impl std::io::BufRead + std::io::Seek,
    path: &Path,
    mut each: impl FnMut(&[u8], usize, bool),
) -> Result<(usize, usize), FlowError> {
    let dec_err = |source| FlowError::PngDecode {
        path: path.to_path_buf(),
        source,
    };
    let mut dec = png::Decoder::new(input);
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(dec_err)?;
    let (w, h) = (reader.info().width, reader.info().height);
    if w as u64 * h as u64 > MAX_PIXELS {
        return Err(FlowError::Format {
            path: path.to_path_buf(),
            msg: format!(
                "the PNG header says {w}x{h}, {} pixels: over the limit of {MAX_PIXELS} (4096x4096); downscale the images",
                w as u64 * h as u64
            ),
        });
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| FlowError::Format {
            path: path.to_path_buf(),
            msg: "image too large".into(),
        })?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(dec_err)?;
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => {
            return Err(FlowError::Format {
                path: path.to_path_buf(),
                msg: "unexpanded palette image".into(),
            });
        }
    };
    let sixteen = info.bit_depth == png::BitDepth::Sixteen;
    let bps = if sixteen { 2 } else { 1 };
    for row in buf.chunks_exact(info.line_size).take(h) {
        for px in row.chunks_exact(channels * bps).take(w) {
            each(px, channels, sixteen);
        }
    }
    Ok((w, h))
}

fn write_png(
    path: &Path,
    w: usize,
    h: usize,
    color: png::ColorType,
    data: &[u8],
) -> Result<(), FlowError> {
    let file = std::fs::File::create(path).map_err(|source| FlowError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let enc_err = |source| FlowError::PngEncode {
        path: path.to_path_buf(),
        source,
    };
    let (w32, h32) = match (u32::try_from(w), u32::try_from(h)) {
        (Ok(a), Ok(b)) if a > 0 && b > 0 => (a, b),
        _ => {
            return Err(FlowError::Empty {
                width: w,
                height: h,
            });
        }
    };
    let mut enc = png::Encoder::new(BufWriter::new(file), w32, h32);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(enc_err)?;
    writer.write_image_data(data).map_err(enc_err)?;
    writer.finish().map_err(enc_err)
}

/// Writes 8-bit grey samples (`w * h`, row-major) as PNG.
pub fn write_png_gray(
    path: impl AsRef<Path>,
    w: usize,
    h: usize,
    data: &[u8],
) -> Result<(), FlowError> {
    crate::error::check_len(data.len(), w, h, 1)?;
    write_png(path.as_ref(), w, h, png::ColorType::Grayscale, data)
}

/// Writes 8-bit RGB samples (`3 * w * h`, row-major) as PNG.
pub fn write_png_rgb(
    path: impl AsRef<Path>,
    w: usize,
    h: usize,
    data: &[u8],
) -> Result<(), FlowError> {
    crate::error::check_len(data.len(), w, h, 3)?;
    write_png(path.as_ref(), w, h, png::ColorType::Rgb, data)
}

/// Writes a grey image, clamping samples to 0..=255 and rounding.
pub fn write_gray_image_png(path: impl AsRef<Path>, img: &GrayImage) -> Result<(), FlowError> {
    let data: Vec<u8> = img
        .data
        .iter()
        .map(|&v| v.round().clamp(0.0, 255.0) as u8)
        .collect();
    write_png_gray(path, img.width, img.height, &data)
}

const RY: usize = 15;
const YG: usize = 6;
const GC: usize = 4;
const CB: usize = 11;
const BM: usize = 13;
const MR: usize = 6;
const NCOLS: usize = RY + YG + GC + CB + BM + MR;

fn colour_wheel() -> [[f32; 3]; NCOLS] {
    let mut wheel = [[0.0f32; 3]; NCOLS];
    let mut k = 0;
    let mut seg = |len: usize, f: &dyn Fn(f32) -> [f32; 3]| {
        for i in 0..len {
            wheel[k] = f((255 * i / len) as f32);
            k += 1;
        }
    };
    seg(RY, &|t| [255.0, t, 0.0]);
    seg(YG, &|t| [255.0 - t, 255.0, 0.0]);
    seg(GC, &|t| [0.0, 255.0, t]);
    seg(CB, &|t| [0.0, 255.0 - t, 255.0]);
    seg(BM, &|t| [t, 0.0, 255.0]);
    seg(MR, &|t| [255.0, 0.0, 255.0 - t]);
    wheel
}

/// `atan2(y, x)` to within 1e-5 rad (a minimax polynomial on `[0, 1]` and octant folding); several
/// times faster than libm's, which dominated the colour coding of a flow field.
fn fast_atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if hi == 0.0 {
        return if x.is_sign_negative() {
            PI.copysign(y)
        } else {
            0.0f32.copysign(y)
        };
    }
    let a = lo / hi;
    let s = a * a;
    let mut r = ((((-0.013_480_47 * s + 0.057_477_314) * s - 0.121_239_07) * s + 0.195_635_15) * s
        - 0.332_994_57)
        * s
        * a
        + a;
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    r.copysign(y)
}

/// The colour of a flow vector already divided by the normalising radius.
fn wheel_colour(wheel: &[[f32; 3]; NCOLS], fx: f32, fy: f32) -> [u8; 3] {
    // sqrt rather than hypot and truncation rather than floor (fk >= 0): both inline.
    let rad = (fx * fx + fy * fy).sqrt();
    let a = fast_atan2(-fy, -fx) / std::f32::consts::PI;
    let fk = ((a + 1.0) / 2.0 * (NCOLS - 1) as f32).max(0.0);
    let k0 = (fk as usize).min(NCOLS - 1);
    let k1 = (k0 + 1) % NCOLS;
    let f = fk - k0 as f32;
    let mut out = [0u8; 3];
    for ((o, &c0), &c1) in out.iter_mut().zip(&wheel[k0]).zip(&wheel[k1]) {
        let mut c = (1.0 - f) * c0 + f * c1;
        if rad <= 1.0 {
            c = 1.0 - rad * (1.0 - c);
        } else {
            c *= 0.75;
        }
        *o = (255.0 * c).clamp(0.0, 255.0) as u8;
    }
    out
}

/// The colour wheel normalised to `[0, 1]`.
fn unit_wheel() -> [[f32; 3]; NCOLS] {
    let mut wheel = colour_wheel();
    for c in wheel.iter_mut().flatten() {
        *c /= 255.0;
    }
    wheel
}

/// Nodes per axis of the lookup table over the square `[-1, 1]^2` of normalised flow (a node every
/// 1/128, so that zero motion is a node and stays exactly white).
const LUT_SIDE: usize = 257;

/// Colours of normalised flow vectors at the table's nodes.
fn colour_lut() -> &'static [[u8; 3]] {
    static LUT: std::sync::OnceLock<Vec<[u8; 3]>> = std::sync::OnceLock::new();
    LUT.get_or_init(|| {
        let wheel = unit_wheel();
        let c = |i: usize| i as f32 / (LUT_SIDE - 1) as f32 * 2.0 - 1.0;
        (0..LUT_SIDE * LUT_SIDE)
            .map(|k| wheel_colour(&wheel, c(k % LUT_SIDE), c(k / LUT_SIDE)))
            .collect()
    })
}

/// Middlebury colour coding of `flow` as interleaved RGB, `3 * w * h`
/// bytes. Vectors are divided by `max_radius` (default: the field's largest
/// finite magnitude); lengths beyond 1 are darkened; NaN is black. Vectors
/// within the unit square take the colour of the nearest node of a table
/// with a node every 1/128 of the radius; the rest are computed.
pub fn flow_to_rgb(flow: &FlowField, max_radius: Option<f32>) -> Vec<u8> {
    let wheel = unit_wheel();
    let lut = colour_lut();
    let maxr = max_radius.unwrap_or_else(|| flow.max_magnitude());
    let inv = if maxr > 0.0 { 1.0 / maxr } else { 0.0 };
    let half = (LUT_SIDE - 1) as f32 / 2.0;
    let mut out = vec![0u8; flow.data.len() / 2 * 3];
    for (p, o) in flow.data.chunks_exact(2).zip(out.chunks_exact_mut(3)) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            continue;
        }
        let (fx, fy) = (p[0] * inv, p[1] * inv);
        let colour = if fx.abs() < 1.0 && fy.abs() < 1.0 {
            let i = ((fx + 1.0) * half + 0.5) as usize;
            let j = ((fy + 1.0) * half + 0.5) as usize;
            lut[j.min(LUT_SIDE - 1) * LUT_SIDE + i.min(LUT_SIDE - 1)]
        } else {
            wheel_colour(&wheel, fx, fy)
        };
        o.copy_from_slice(&colour);
    }
    out
}

/// Writes the colour-wheel visualisation of `flow` as PNG.
pub fn write_flow_png(
    path: impl AsRef<Path>,
    flow: &FlowField,
    max_radius: Option<f32>,
) -> Result<(), FlowError> {
    let rgb = flow_to_rgb(flow, max_radius);
    write_png_rgb(path, flow.width, flow.height, &rgb)
}

/// The magnitude map as 8-bit grey: `255 * |flow| / max` (default `max`: the
/// largest finite magnitude), clamped; NaN is 0. Bright = moving fast, i.e.
/// near, under camera translation ("simplified depth").
pub fn magnitude_to_gray(flow: &FlowField, max: Option<f32>) -> Vec<u8> {
    let maxr = max.unwrap_or_else(|| flow.max_magnitude());
    let inv = if maxr > 0.0 { 255.0 / maxr } else { 0.0 };
    flow.data
        .chunks_exact(2)
        .map(|p| {
            let m = p[0].hypot(p[1]);
            if m.is_finite() {
                (m * inv).round().clamp(0.0, 255.0) as u8
            } else {
                0
            }
        })
        .collect()
}

/// Writes the magnitude map of `flow` as a grey PNG.
pub fn write_magnitude_png(
    path: impl AsRef<Path>,
    flow: &FlowField,
    max: Option<f32>,
) -> Result<(), FlowError> {
    let g = magnitude_to_gray(flow, max);
    write_png_gray(path, flow.width, flow.height, &g)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_lookup_table_matches_the_direct_colours() {
        let wheel = super::unit_wheel();
        let lut = super::colour_lut();
        let mut worst = 0i32;
        for k in 0..20_000 {
            let (fx, fy) = (
                ((k * 37) % 199) as f32 / 99.5 - 1.0,
                ((k * 91) % 211) as f32 / 105.5 - 1.0,
            );
            // The wheel has a seam where `atan2(-fy, -fx)` wraps (flow pointing along +x): there
            // the direct colour itself jumps, so a cell straddling it may take either side.
            // So does the darkening beyond radius 1.
            let seam = (fx > 0.0 && fy.abs() < 2.0 / 128.0)
                || ((fx * fx + fy * fy).sqrt() - 1.0).abs() < 2.0 / 128.0;
            if fx.abs() >= 1.0 || fy.abs() >= 1.0 || seam {
                continue;
            }
            let i = ((fx + 1.0) * 128.0 + 0.5) as usize;
            let j = ((fy + 1.0) * 128.0 + 0.5) as usize;
            let a = lut[j * 257 + i];
            let b = super::wheel_colour(&wheel, fx, fy);
            for c in 0..3 {
                worst = worst.max((a[c] as i32 - b[c] as i32).abs());
            }
        }
        // Cells are 1/128 of the radius wide: a few levels of difference at most.
        assert!(worst <= 8, "worst channel difference {worst}");
    }

    #[test]
    fn fast_atan2_matches_libm() {
        let mut worst = 0.0f32;
        for i in -200..=200 {
            for j in -200..=200 {
                let (y, x) = (i as f32 * 0.37, j as f32 * 0.53);
                worst = worst.max((super::fast_atan2(y, x) - y.atan2(x)).abs());
            }
        }
        assert!(worst < 2e-5, "worst error {worst} rad");
        for (y, x) in [
            (0.0f32, 1.0f32),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 0.0),
        ] {
            assert!(
                (super::fast_atan2(y, x) - y.atan2(x)).abs() < 1e-6,
                "({y}, {x})"
            );
        }
    }
}
