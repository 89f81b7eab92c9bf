//! Middlebury `.flo` files: the 4-byte tag `PIEH` (the float 202021.25),
//! width and height as little-endian `i32`, then `(u, v)` as little-endian
//! `f32`, row-major. Following Middlebury, values larger than 1e9 in
//! magnitude mean "unknown": they are read as NaN, and NaN is written as
//! 1e10.

use std::io::{Read, Write};
use std::path::Path;

use crate::error::FlowError;
use crate::field::FlowField;

const TAG: f32 = 202021.25;
const UNKNOWN: f32 = 1e10;
const UNKNOWN_THRESH: f32 = 1e9;
const MAX_SIDE: usize = 1 << 16;

/// Writes `flow` to `path`.
pub fn write_flo(path: impl AsRef<Path>, flow: &FlowField) -> Result<(), FlowError> {
    let path = path.as_ref();
    let io = |source| FlowError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    write_flo_to(&mut w, flow).map_err(io)?;
    w.flush().map_err(io)
}

/// Writes `flow` in `.flo` format to any writer.
pub fn write_flo_to(w: &mut impl Write, flow: &FlowField) -> std::io::Result<()> {
    let too_big = |_| std::io::Error::other("flow field too large for .flo");
    w.write_all(&TAG.to_le_bytes())?;
    w.write_all(&i32::try_from(flow.width).map_err(too_big)?.to_le_bytes())?;
    w.write_all(&i32::try_from(flow.height).map_err(too_big)?.to_le_bytes())?;
    let mut buf = Vec::with_capacity(flow.data.len() * 4);
    for &v in &flow.data {
        let v = if v.is_nan() { UNKNOWN } else { v };
        buf.extend_from_slice(&v.to_le_bytes());
    }
    w.write_all(&buf)
}

/// Reads a `.flo` file.
pub fn read_flo(path: impl AsRef<Path>) -> Result<FlowField, FlowError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| FlowError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_flo(&bytes).map_err(|msg| FlowError::Format {
        path: path.to_path_buf(),
        msg,
    })
}

/// Reads `.flo` data from any reader.
pub fn read_flo_from(r: &mut impl Read) -> Result<FlowField, FlowError> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes).map_err(|source| FlowError::Io {
        path: "<reader>".into(),
        source,
    })?;
    parse_flo(&bytes).map_err(|msg| FlowError::Format {
        path: "<reader>".into(),
        msg,
    })
}

fn parse_flo(bytes: &[u8]) -> Result<FlowField, String> {
    if bytes.len() < 12 {
        return Err(format!("file too short ({} bytes)", bytes.len()));
    }
    let word = |i: usize| <[u8; 4]>::try_from(&bytes[i..i + 4]).expect("4 bytes");
    if f32::from_le_bytes(word(0)) != TAG {
        return Err("missing PIEH tag (not a .flo file, or wrong byte order)".into());
    }
    let w = i32::from_le_bytes(word(4));
    let h = i32::from_le_bytes(word(8));
    if w <= 0 || h <= 0 || w as usize > MAX_SIDE || h as usize > MAX_SIDE {
        return Err(format!("implausible size {w}x{h}"));
    }
    let (w, h) = (w as usize, h as usize);
    let want = 12 + 8 * w * h;
    if bytes.len() != want {
        return Err(format!(
            "expected {want} bytes for {w}x{h}, found {}",
            bytes.len()
        ));
    }
    let data = bytes[12..]
        .chunks_exact(4)
        .map(|c| {
            let v = f32::from_le_bytes(<[u8; 4]>::try_from(c).expect("4 bytes"));
            if v.abs() > UNKNOWN_THRESH {
                f32::NAN
            } else {
                v
            }
        })
        .collect();
    Ok(FlowField {
        width: w,
        height: h,
        data,
    })
}
