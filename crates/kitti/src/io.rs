//! Files of the raw layout: velodyne scans, colour images and annotated depth maps.

use std::io::BufReader;
use std::path::Path;

use crate::{DepthMap, KittiError, Rgb};

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> KittiError + '_ {
    move |source| KittiError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A velodyne scan: little-endian `f32` quadruples (forward, left, up, reflectance).
pub fn read_velodyne(path: &Path) -> Result<Vec<[f32; 4]>, KittiError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    if bytes.len() % 16 != 0 {
        return Err(KittiError::file(
            path,
            format!(
                "truncated velodyne scan: {} bytes is not a whole number of 16-byte points",
                bytes.len()
            ),
        ));
    }
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let points: Vec<[f32; 4]> = bytes
        .chunks_exact(16)
        .map(|p| [f(&p[0..4]), f(&p[4..8]), f(&p[8..12]), f(&p[12..16])])
        .collect();
    if let Some(k) = points
        .iter()
        .position(|p| p[..3].iter().any(|v| !v.is_finite()))
    {
        return Err(KittiError::file(
            path,
            format!("point {k} is not finite: {:?}", points[k]),
        ));
    }
    Ok(points)
}

struct Decoded {
    width: usize,
    height: usize,
    channels: usize,
    sixteen: bool,
    rows: Vec<u8>,
    line: usize,
}

fn decode(path: &Path) -> Result<Decoded, KittiError> {
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let bad = |e: png::DecodingError| KittiError::file(path, format!("not a readable PNG: {e}"));
    let mut dec = png::Decoder::new(BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(bad)?;
    let (w, h) = (reader.info().width as u64, reader.info().height as u64);
    if w * h > 16 << 20 {
        return Err(KittiError::file(
            path,
            format!("{w}x{h} is larger than any KITTI image"),
        ));
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| KittiError::file(path, "image too large"))?;
    let mut rows = vec![0u8; size];
    let info = reader.next_frame(&mut rows).map_err(bad)?;
    let channels = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err(KittiError::file(path, "unexpanded palette PNG")),
    };
    Ok(Decoded {
        width: info.width as usize,
        height: info.height as usize,
        channels,
        sixteen: info.bit_depth == png::BitDepth::Sixteen,
        rows,
        line: info.line_size,
    })
}

/// A colour image (grey images are repeated into three channels, alpha dropped, 16-bit rounded).
pub fn read_image(path: &Path) -> Result<Rgb, KittiError> {
    let d = decode(path)?;
    let bps = if d.sixteen { 2 } else { 1 };
    let mut data = Vec::with_capacity(d.width * d.height * 3);
    for row in d.rows.chunks_exact(d.line).take(d.height) {
        for px in row.chunks_exact(d.channels * bps).take(d.width) {
            let s = |c: usize| -> u8 {
                if d.sixteen {
                    ((u32::from(u16::from_be_bytes([px[2 * c], px[2 * c + 1]])) + 128) / 257) as u8
                } else {
                    px[c]
                }
            };
            if d.channels >= 3 {
                data.extend([s(0), s(1), s(2)]);
            } else {
                data.extend([s(0); 3]);
            }
        }
    }
    Ok(Rgb {
        width: d.width,
        height: d.height,
        data,
    })
}

/// An annotated depth map of KITTI depth: a 16-bit grey PNG, depth in metres = value / 256, 0 where
/// there is no ground truth.
pub fn read_annotated(path: &Path) -> Result<DepthMap, KittiError> {
    let d = decode(path)?;
    if !(d.sixteen && d.channels == 1) {
        return Err(KittiError::file(
            path,
            "an annotated depth map must be a 16-bit grey PNG",
        ));
    }
    let mut data = Vec::with_capacity(d.width * d.height);
    for row in d.rows.chunks_exact(d.line).take(d.height) {
        for px in row.chunks_exact(2).take(d.width) {
            data.push(f32::from(u16::from_be_bytes([px[0], px[1]])) / 256.0);
        }
    }
    Ok(DepthMap {
        width: d.width,
        height: d.height,
        data,
    })
}
