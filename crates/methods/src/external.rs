//! Estimators that live outside simrun (a Python callable, a test's closure): an [`Estimator`] gets
//! the previous and the current colour frame, and the ground-truth depth for oracles and tests, and
//! writes one depth value per pixel. [`External`] turns that into the planner's image:
//!
//! - [`ExternalOutput::Metric`]: metres, read as the ideal camera reads them (clipped to 255 m;
//!   +inf, the sky, reads 255 m). An estimator that returns the ground truth flies exactly as
//!   `depth255`.
//! - [`ExternalOutput::Relative`]: larger is farther, up to an unknown scale, brought to the learned
//!   methods' per-frame relative 0-255 map (what `depth255-rel` does to the ground truth).
//!
//! A NaN, a negative value or an output of the wrong size is an error naming the estimator and the
//! first bad pixel; it fails the flight instead of flying on garbage.

use crate::{BeyondRange, DepthMethod, MethodError};
use simrun_camera::Frame;

/// What an estimator sees at one control tick.
pub struct Input<'a> {
    pub width: usize,
    pub height: usize,
    /// The previous frame's colour (row-major RGB, `width * height * 3`); on a flight's first tick,
    /// the current frame's.
    pub previous: &'a [u8],
    /// The current frame's colour.
    pub rgb: &'a [u8],
    /// The ground-truth depth in metres (+inf: nothing within the renderer's range), for oracles and
    /// tests; an estimator under evaluation must not read it.
    pub depth: &'a [f32],
    /// The tick's index within the flight (0 for the first frame).
    pub tick: usize,
}

/// A depth estimator implemented outside simrun.
pub trait Estimator: Send {
    /// Write `width * height` depth values (row-major) for `input` into `out`. An error message
    /// fails the flight.
    fn estimate(&mut self, input: &Input, out: &mut Vec<f32>) -> Result<(), String>;
}

impl<F> Estimator for F
where
    F: FnMut(&Input, &mut Vec<f32>) -> Result<(), String> + Send,
{
    fn estimate(&mut self, input: &Input, out: &mut Vec<f32>) -> Result<(), String> {
        self(input, out)
    }
}

/// An [`Estimator`] of a batched run: it hands each flight's input to the run's
/// [`crate::batch::Lockstep`], whose [`crate::batch::Core`] runs the batch (the Python callable of
/// `simrun.evaluate(callable, batch=B)`). The [`External`] around it keeps each flight's previous
/// frame and tick and checks each output, as in an unbatched run.
pub struct ViaLockstep<C: crate::batch::Core>(pub std::sync::Arc<crate::batch::Lockstep<C>>);

impl<C> Estimator for ViaLockstep<C>
where
    C: for<'a> crate::batch::Core<Item<'a> = Input<'a>> + 'static,
{
    fn estimate(&mut self, input: &Input, out: &mut Vec<f32>) -> Result<(), String> {
        self.0.estimate(input, out)
    }
}

/// How an external estimator's values are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExternalOutput {
    /// Depth in metres.
    Metric,
    /// Depth up to an unknown scale (larger is farther).
    Relative,
}

impl ExternalOutput {
    pub fn parse(s: &str) -> Result<ExternalOutput, String> {
        match s {
            "metric" => Ok(ExternalOutput::Metric),
            "relative" => Ok(ExternalOutput::Relative),
            _ => Err(format!(
                "unknown output kind `{s}`: use `metric` (metres) or `relative` (larger is farther)"
            )),
        }
    }
}

/// The range at which metric values saturate, as the ideal camera's.
const METRIC_RANGE: f32 = 255.0;

/// A method running an external [`Estimator`].
pub struct External {
    name: String,
    estimator: Box<dyn Estimator>,
    output: ExternalOutput,
    previous: Option<Vec<u8>>,
    tick: usize,
    /// The estimator's last values, as it returned them.
    raw: Vec<f32>,
    width: usize,
}

impl External {
    pub fn new(name: &str, estimator: Box<dyn Estimator>, output: ExternalOutput) -> External {
        External {
            name: name.to_string(),
            estimator,
            output,
            previous: None,
            tick: 0,
            raw: Vec::new(),
            width: 0,
        }
    }
}

impl DepthMethod for External {
    fn name(&self) -> &str {
        &self.name
    }
    fn needs_rgb(&self) -> bool {
        true
    }
    fn needs_previous(&self) -> bool {
        true
    }
    fn begin_flight(&mut self, _seed: u64) {
        self.previous = None;
        self.tick = 0;
    }
    fn raw_output(&self) -> Option<crate::RawOutput<'_>> {
        (self.width > 0).then_some(crate::RawOutput {
            values: &self.raw,
            width: self.width,
            height: self.raw.len() / self.width,
            units: "the estimator's values, as it returned them",
        })
    }
    fn estimate(&mut self, frame: &Frame, out: &mut Vec<f32>) -> Result<(), MethodError> {
        let fail = |message: String| MethodError::Failed {
            method: self.name.clone(),
            message,
        };
        if !frame.has_rgb {
            return Err(fail("the renderer gave no colour frame".into()));
        }
        let (w, h) = (frame.width, frame.height);
        let input = Input {
            width: w,
            height: h,
            previous: self.previous.as_deref().unwrap_or(&frame.rgb),
            rgb: &frame.rgb,
            depth: &frame.depth,
            tick: self.tick,
        };
        out.clear();
        self.estimator.estimate(&input, out).map_err(fail)?;
        if out.len() != w * h {
            return Err(fail(format!(
                "the estimator returned {} values for a {w}x{h} frame (expected {})",
                out.len(),
                w * h
            )));
        }
        if let Some(i) = out.iter().position(|v| v.is_nan() || *v < 0.0) {
            return Err(fail(format!(
                "the estimator returned {} at pixel (x {}, y {}) of tick {}: depth must be >= 0 (+inf for the sky), never NaN",
                out[i],
                i % w,
                i / w,
                self.tick
            )));
        }
        self.raw.clear();
        self.raw.extend_from_slice(out);
        self.width = w;
        match self.output {
            ExternalOutput::Metric => {
                for v in out.iter_mut() {
                    *v = crate::read_camera(*v, METRIC_RANGE, BeyondRange::Clamp);
                }
            }
            ExternalOutput::Relative => {
                if let Some(i) = out.iter().position(|v| !v.is_finite()) {
                    return Err(fail(format!(
                        "the estimator returned {} at pixel (x {}, y {}): relative depth must be finite",
                        out[i],
                        i % w,
                        i / w
                    )));
                }
                crate::learned::relative_0_255(out);
            }
        }
        match &mut self.previous {
            Some(p) => p.copy_from_slice(&frame.rgb),
            None => self.previous = Some(frame.rgb.clone()),
        }
        self.tick += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(depth: Vec<f32>) -> Frame {
        Frame {
            width: depth.len(),
            height: 1,
            rgb: (0..depth.len() * 3).map(|i| i as u8).collect(),
            depth,
            has_rgb: true,
        }
    }

    #[test]
    fn ground_truth_through_metric_output_reads_as_the_ideal_camera() {
        let f = frame(vec![1.0, 9.5, 300.0, f32::INFINITY, 0.0]);
        let mut cam = Vec::new();
        (crate::factory("depth255", None).unwrap().0)()
            .unwrap()
            .estimate(&f, &mut cam)
            .unwrap();
        let truth = |i: &Input, out: &mut Vec<f32>| {
            out.extend_from_slice(i.depth);
            Ok(())
        };
        let mut m = External::new("truth", Box::new(truth), ExternalOutput::Metric);
        let mut ext = Vec::new();
        m.estimate(&f, &mut ext).unwrap();
        assert_eq!(ext, cam);
    }

    #[test]
    fn the_previous_frame_is_the_last_one_and_a_new_flight_forgets_it() {
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let s = seen.clone();
        let est = move |i: &Input, out: &mut Vec<f32>| {
            s.lock().unwrap().push((i.tick, i.previous[0], i.rgb[0]));
            out.resize(i.width * i.height, 1.0);
            Ok(())
        };
        let mut m = External::new("probe", Box::new(est), ExternalOutput::Relative);
        let mut a = frame(vec![1.0; 4]);
        let mut out = Vec::new();
        m.estimate(&a, &mut out).unwrap();
        a.rgb[0] = 200;
        m.estimate(&a, &mut out).unwrap();
        m.begin_flight(1);
        m.estimate(&a, &mut out).unwrap();
        assert_eq!(
            *seen.lock().unwrap(),
            vec![(0, 0, 0), (1, 0, 200), (0, 200, 200)]
        );
    }

    #[test]
    fn bad_outputs_are_errors_naming_the_problem() {
        let f = frame(vec![1.0; 4]);
        let cases: Vec<(Vec<f32>, &str)> = vec![
            (vec![1.0; 3], "returned 3 values for a 4x1 frame"),
            (vec![1.0, f32::NAN, 1.0, 1.0], "at pixel (x 1, y 0)"),
            (vec![1.0, 1.0, -2.0, 1.0], "must be >= 0"),
        ];
        for (values, want) in cases {
            let est = move |_: &Input, out: &mut Vec<f32>| {
                out.extend_from_slice(&values);
                Ok(())
            };
            let mut m = External::new("bad", Box::new(est), ExternalOutput::Metric);
            let e = m.estimate(&f, &mut Vec::new()).unwrap_err().to_string();
            assert!(e.contains("bad") && e.contains(want), "{e}");
        }
        let inf = |_: &Input, out: &mut Vec<f32>| {
            out.extend_from_slice(&[1.0, f32::INFINITY, 1.0, 1.0]);
            Ok(())
        };
        let mut m = External::new("rel", Box::new(inf), ExternalOutput::Relative);
        let e = m.estimate(&f, &mut Vec::new()).unwrap_err().to_string();
        assert!(e.contains("must be finite"), "{e}");
        let raise = |_: &Input, _: &mut Vec<f32>| Err("ValueError: nope".to_string());
        let mut m = External::new("raiser", Box::new(raise), ExternalOutput::Metric);
        let e = m.estimate(&f, &mut Vec::new()).unwrap_err().to_string();
        assert!(e.contains("raiser") && e.contains("nope"), "{e}");
        assert!(ExternalOutput::parse("disparity").is_err());
    }
}
