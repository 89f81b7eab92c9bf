//! One frame through a method, outside any flight (`simrun estimate`): two colour images in (the
//! previous frame and the current one), the method's raw output and the planner's image out, as
//! `.npy` (float32) and PNG files.

use anyhow::{Context, Result, bail};
use simrun_camera::Frame;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What one frame gave.
pub struct Estimate {
    pub method: String,
    pub width: usize,
    pub height: usize,
    /// The planner's image at the frame's size (larger is farther).
    pub planner: Vec<f32>,
    /// The method's own output (`width`, `height`, values, units), where it has one.
    pub raw: Option<(usize, usize, Vec<f32>, &'static str)>,
}

fn frame_of(path: &Path) -> Result<Frame> {
    let img = simrun_flow::vis::read_png_rgb(path)?;
    Ok(Frame {
        width: img.width,
        height: img.height,
        depth: vec![f32::INFINITY; img.width * img.height],
        rgb: img.data,
        has_rgb: true,
    })
}

/// Run `method` (with `weights` for a learned one) on `rgb`, after `previous` for methods that use
/// the previous frame.
pub fn estimate(
    method: &str,
    weights: Option<&Path>,
    previous: &Path,
    rgb: &Path,
) -> Result<Estimate> {
    let (factory, _) = simrun_methods::factory(method, weights)?;
    let mut m = factory()?;
    if !m.needs_rgb() {
        bail!(
            "`{}` does not read colour images (a depth camera, a ladder rung or a floor reads the renderer's depth); estimate runs the learned methods and ONNX models",
            m.name()
        );
    }
    let prev = frame_of(previous)?;
    let cur = frame_of(rgb)?;
    if (prev.width, prev.height) != (cur.width, cur.height) {
        bail!(
            "{} is {}x{} but {} is {}x{}: the frames must have the same size",
            previous.display(),
            prev.width,
            prev.height,
            rgb.display(),
            cur.width,
            cur.height
        );
    }
    m.begin_flight(0);
    let mut planner = Vec::new();
    if m.needs_previous() {
        m.estimate(&prev, &mut planner)?;
    }
    m.estimate(&cur, &mut planner)?;
    let raw = m
        .raw_output()
        .map(|r| (r.width, r.height, r.values.to_vec(), r.units));
    Ok(Estimate {
        method: m.name().to_string(),
        width: cur.width,
        height: cur.height,
        planner,
        raw,
    })
}

/// Write `values` (`height` rows of `width`) as a NumPy `.npy` file of little-endian float32.
pub fn write_npy(path: &Path, values: &[f32], width: usize, height: usize) -> Result<()> {
    assert_eq!(values.len(), width * height);
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({height}, {width}), }}");
    // Magic (6) + version (2) + length (2) + header + '\n', padded to a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + 4 * values.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let mut f =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    f.write_all(&bytes)
        .with_context(|| format!("writing {}", path.display()))
}

/// The files [`write`] makes from an output stem `DEPTH`.
pub struct Outputs {
    /// `DEPTH.npy`: the raw output (or the planner's image for a method without one).
    pub npy: PathBuf,
    /// `DEPTH.png`: the planner's image as 8-bit grey (0 nearest, 255 farthest).
    pub png: PathBuf,
    /// `DEPTH.color.png`: the planner's image in the recordings' colours (near red, far blue).
    pub color: Option<PathBuf>,
}

impl Outputs {
    /// What was written from `e`, a line per file.
    pub fn report(&self, e: &Estimate) -> String {
        let units = e.raw.as_ref().map_or("the planner's image", |r| r.3);
        let (w, h) = e.raw.as_ref().map_or((e.width, e.height), |r| (r.0, r.1));
        let mut s = format!("{}: {w}x{h} {units} -> {}\n", e.method, self.npy.display());
        s += &format!(
            "{}: the planner's image, {}x{}, 0 nearest to 255 farthest -> {}\n",
            e.method,
            e.width,
            e.height,
            self.png.display()
        );
        if let Some(c) = &self.color {
            s += &format!("{}: in colour -> {}\n", e.method, c.display());
        }
        s
    }
}

/// Write an estimate's files next to the stem `out` (any extension is replaced); `out` may not be a
/// directory, and none of them may be one of `inputs` (the frames it was estimated from).
pub fn write(e: &Estimate, out: &Path, color: bool, inputs: &[&Path]) -> Result<Outputs> {
    // `d/` would become `d.npy` beside the directory, outside the path given.
    crate::results::check_not_directory(out, "--out", "a file stem", "depth")?;
    let npy = out.with_extension("npy");
    let mut all = vec![npy.clone(), out.with_extension("png")];
    if color {
        all.push(out.with_extension("color.png"));
    }
    crate::results::check_outputs_distinct(&all, inputs)?;
    match &e.raw {
        Some((w, h, values, _)) => write_npy(&npy, values, *w, *h)?,
        None => write_npy(&npy, &e.planner, e.width, e.height)?,
    }
    let png = out.with_extension("png");
    let grey: Vec<u8> = e
        .planner
        .iter()
        .map(|v| v.clamp(0.0, 255.0).round() as u8)
        .collect();
    simrun_flow::vis::write_png_gray(&png, e.width, e.height, &grey)?;
    let color = if color {
        let p = out.with_extension("color.png");
        let mut rgb = Vec::new();
        simrun_record::depth_to_rgb(&e.planner, &mut rgb);
        simrun_flow::vis::write_png_rgb(&p, e.width, e.height, &rgb)?;
        Some(p)
    } else {
        None
    };
    Ok(Outputs { npy, png, color })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_files_have_numpys_header_and_alignment() {
        let dir = std::env::temp_dir().join(format!("simrun-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npy");
        write_npy(&p, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 3, 2).unwrap();
        let b = std::fs::read(&p).unwrap();
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hl]).unwrap();
        assert!(
            header.contains("'shape': (2, 3)") && header.ends_with('\n'),
            "{header}"
        );
        let v: Vec<f32> = b[10 + hl..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        assert_eq!(v, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
