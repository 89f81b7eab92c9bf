//! Flow between two image files, as `simrun flow` computes it: both frames read as grey, their
//! sizes checked (and an initial field's), the flow computed `repeat` times for timing.

use std::path::Path;
use std::time::Instant;

use crate::{Farneback, FarnebackParams, FlowError, FlowField, flo, vis};

/// The flow of one file pair and the time of each computation.
#[derive(Debug)]
pub struct FileFlow {
    /// The field from PREV to NEXT.
    pub flow: FlowField,
    /// Milliseconds of each repeat.
    pub times_ms: Vec<f64>,
}

/// Compute the flow from `prev` to `next` (PNG, grey or colour; colour converted with OpenCV's
/// weights), starting from the `.flo` field `init` when given, `repeat` times (at least once);
/// `each` is told each repeat's time as it ends. `params.use_initial_flow` follows `init`.
pub fn flow_files(
    prev: &Path,
    next: &Path,
    init: Option<&Path>,
    mut params: FarnebackParams,
    repeat: usize,
    each: &mut dyn FnMut(usize, f64),
) -> Result<FileFlow, FlowError> {
    if repeat == 0 {
        return Err(FlowError::InvalidParam("repeat must be at least 1".into()));
    }
    let a = vis::read_png_gray(prev)?;
    let b = vis::read_png_gray(next)?;
    let same = |what, w: usize, h: usize| {
        if (w, h) == (a.width, a.height) {
            Ok(())
        } else {
            Err(FlowError::SizeMismatch {
                what,
                got_w: w,
                got_h: h,
                want_w: a.width,
                want_h: a.height,
            })
        }
    };
    same("NEXT (against PREV)", b.width, b.height)?;
    let init = init.map(flo::read_flo).transpose()?;
    if let Some(f) = &init {
        same("the initial flow (against the frames)", f.width, f.height)?;
    }
    params.use_initial_flow = init.is_some();
    let mut fb = Farneback::new(params)?;
    let mut flow = FlowField::new(a.width, a.height);
    let mut times_ms = Vec::with_capacity(repeat);
    for i in 0..repeat {
        if let Some(f) = &init {
            flow.data.copy_from_slice(&f.data);
        }
        let t0 = Instant::now();
        fb.calc(&a, &b, &mut flow)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        each(i, ms);
        times_ms.push(ms);
    }
    Ok(FileFlow { flow, times_ms })
}

impl FileFlow {
    /// Two lines: the size and the repeats' mean, median and least time; the mean and largest
    /// flow length.
    pub fn summary(&self) -> String {
        let t = &self.times_ms;
        let mut sorted = t.clone();
        sorted.sort_by(f64::total_cmp);
        let mags = self.flow.magnitude();
        let mean_mag = mags.iter().map(|&m| f64::from(m)).sum::<f64>() / mags.len().max(1) as f64;
        format!(
            "flow {}x{} repeats={} mean_ms={:.3} median_ms={:.3} min_ms={:.3}\nmean |flow| {mean_mag:.4} px, max |flow| {:.4} px\n",
            self.flow.width,
            self.flow.height,
            t.len(),
            t.iter().sum::<f64>() / t.len().max(1) as f64,
            sorted.get(sorted.len() / 2).copied().unwrap_or(0.0),
            sorted.first().copied().unwrap_or(0.0),
            self.flow.max_magnitude()
        )
    }
}
