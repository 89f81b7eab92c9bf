//! The Python bindings (`simrun._simrun`); the package's Python side documents the API.

use crate::Lines;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict};
use simrun_experiment::gym::{Action, Obs, Session};
use simrun_experiment::record::RecordOpts;
use simrun_experiment::run::{Progress, Silent};
use simrun_experiment::spec::RunSpec;
use simrun_methods::batch::{Batched, Lockstep};
use simrun_methods::external::{Estimator, External, ExternalOutput, Input, ViaLockstep};
use simrun_methods::{DepthMethod, Factory};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(simrun_experiment::error_line(&e))
}

/// Write `v` into `buf` as native-endian float32 bytes (`buf` is `4 * v.len()` long).
fn write_f32s(buf: &mut [u8], v: &[f32]) -> PyResult<()> {
    for (b, x) in buf.chunks_exact_mut(4).zip(v) {
        b.copy_from_slice(&x.to_ne_bytes());
    }
    Ok(())
}

/// `v` as native-endian float32 bytes, written straight into a new Python `bytes` (one copy).
fn f32_pybytes<'py>(py: Python<'py>, v: &[f32]) -> PyResult<Bound<'py, PyBytes>> {
    PyBytes::new_with(py, v.len() * 4, |buf| write_f32s(buf, v))
}

/// `v` as native-endian float32 bytes in a new `bytearray` (one copy; numpy views it writable
/// without copying again).
fn f32_bytearray<'py>(py: Python<'py>, v: &[f32]) -> PyResult<Bound<'py, PyByteArray>> {
    PyByteArray::new_with(py, v.len() * 4, |buf| write_f32s(buf, v))
}

fn obs_dict<'py>(py: Python<'py>, o: &Obs) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("flight", o.flight)?;
    d.set_item("width", o.width)?;
    d.set_item("height", o.height)?;
    // Each observation's own buffers, which the Env wraps as numpy arrays without another copy.
    d.set_item("rgb", PyByteArray::new(py, &o.rgb))?;
    d.set_item("depth", f32_bytearray(py, &o.depth)?)?;
    d.set_item("position", o.position.to_vec())?;
    d.set_item("rotation", o.rotation.to_vec())?;
    d.set_item("camera_position", o.camera_position.to_vec())?;
    d.set_item("camera_rotation", o.camera_rotation.to_vec())?;
    d.set_item("velocity", o.velocity.to_vec())?;
    d.set_item("goal", o.goal.to_vec())?;
    d.set_item("time", o.time)?;
    d.set_item("status", o.status.name())?;
    let record = match &o.record {
        Some(r) => {
            Some(serde_json::to_string(r).map_err(|e| PyRuntimeError::new_err(e.to_string()))?)
        }
        None => None,
    };
    d.set_item("record", record)?;
    Ok(d)
}

/// One map of a suite, flown a flight at a time.
#[pyclass(name = "Session", module = "simrun._simrun")]
struct PySession {
    inner: Session,
}

#[pymethods]
impl PySession {
    /// A session of the run `run` describes (a JSON object of `RunSpec` fields, as `evaluate`
    /// takes; its flights fly with no latency unless given one).
    #[new]
    #[pyo3(signature = (run="{}".to_string()))]
    fn new(py: Python<'_>, run: String) -> PyResult<Self> {
        let mut spec = RunSpec::from_json(&run).map_err(value_error)?;
        spec.latency_ms.get_or_insert(0.0);
        let inner = py.detach(|| Session::new(&spec)).map_err(value_error)?;
        Ok(PySession { inner })
    }

    /// Flights in the suite.
    #[getter]
    fn flights(&self) -> usize {
        self.inner.suite.flights
    }

    /// Planner sections: (rows, columns).
    #[getter]
    fn sections(&self) -> (usize, usize) {
        self.inner.sections()
    }

    /// Camera image size: (height, width).
    #[getter]
    fn image_size(&self) -> (usize, usize) {
        let s = &self.inner.settings;
        (s.camera_height, s.camera_width)
    }

    /// End the session's flight thread; later resets and steps raise.
    fn close(&mut self, py: Python<'_>) {
        let inner = &mut self.inner;
        py.detach(|| inner.close());
    }

    /// Whether `close()` has run.
    #[getter]
    fn closed(&self) -> bool {
        self.inner.is_closed()
    }

    /// Camera intrinsics in pixels: (fx, fy, cx, cy).
    #[getter]
    fn intrinsics(&self) -> (f32, f32, f32, f32) {
        let k = self.inner.intrinsics();
        (k.fx, k.fy, k.cx, k.cy)
    }

    /// Control period (s).
    #[getter]
    fn period(&self) -> f32 {
        self.inner.period()
    }

    #[getter]
    fn map(&self) -> String {
        self.inner.map.clone()
    }

    /// The suite, as JSON.
    #[getter]
    fn suite_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner.suite).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    fn reset<'py>(&self, py: Python<'py>, flight: usize) -> PyResult<Bound<'py, PyDict>> {
        let o = py
            .detach(|| self.inner.reset(flight))
            .map_err(value_error)?;
        obs_dict(py, &o)
    }

    fn step_section<'py>(&self, py: Python<'py>, section: usize) -> PyResult<Bound<'py, PyDict>> {
        let o = py
            .detach(|| self.inner.step(Action::Section(section)))
            .map_err(value_error)?;
        obs_dict(py, &o)
    }

    fn step_velocity<'py>(
        &self,
        py: Python<'py>,
        velocity: [f32; 3],
        yaw_rate: f32,
    ) -> PyResult<Bound<'py, PyDict>> {
        let o = py
            .detach(|| self.inner.step(Action::Velocity { velocity, yaw_rate }))
            .map_err(value_error)?;
        obs_dict(py, &o)
    }
}

/// A Python callable as an estimator: called with the GIL held as
/// `call(previous_rgb: bytes, rgb: bytes, depth: bytes, width, height, tick) -> bytes` (float32).
struct PyEstimator {
    call: Py<PyAny>,
    /// The first exception raised, re-raised to the caller of `evaluate`.
    failure: Arc<Mutex<Option<PyErr>>>,
    /// Set on the first failure or on Ctrl-C: every flight stops at its next tick.
    stop: Arc<AtomicBool>,
}

impl Estimator for PyEstimator {
    fn estimate(&mut self, i: &Input, out: &mut Vec<f32>) -> Result<(), String> {
        if self.stop.load(Ordering::Relaxed) {
            return Err("stopped: the run was interrupted or another flight failed".into());
        }
        Python::attach(|py| {
            let r = f32_pybytes(py, i.depth)
                .and_then(|depth| {
                    self.call.bind(py).call1((
                        PyBytes::new(py, i.previous),
                        PyBytes::new(py, i.rgb),
                        depth,
                        i.width,
                        i.height,
                        i.tick,
                    ))
                })
                .and_then(|obj| {
                    let b = obj.cast::<PyBytes>()?;
                    let bytes = b.as_bytes();
                    if bytes.len() % 4 != 0 {
                        return Err(PyValueError::new_err(
                            "the estimator adapter returned bytes that are not float32",
                        ));
                    }
                    out.clear();
                    out.extend(
                        bytes
                            .chunks_exact(4)
                            .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])),
                    );
                    Ok(())
                });
            r.map_err(|e| {
                let message = e.to_string();
                fail(&self.failure, &self.stop, e);
                message
            })
        })
    }
}

/// A Python callable of a batched run (`simrun.evaluate(f, batch=B)`): the flights' frames are
/// copied once, into three `bytearray`s allocated once for `B` frames (previous colour, colour,
/// ground-truth depth as float32), and the callable's adapter is called once a batch, with the GIL
/// held, as `call(previous, rgb, depth, ticks, n, width, height) -> bytes` (n x H x W float32).
struct PyBatch {
    call: Py<PyAny>,
    failure: Arc<Mutex<Option<PyErr>>>,
    stop: Arc<AtomicBool>,
    size: usize,
    /// `(width, height)` of the frames the buffers hold.
    dims: (usize, usize),
    buffers: Option<[Py<PyByteArray>; 3]>,
    ticks: Vec<usize>,
    out: Vec<f32>,
}

impl PyBatch {
    fn new(
        call: Py<PyAny>,
        failure: Arc<Mutex<Option<PyErr>>>,
        stop: Arc<AtomicBool>,
        size: usize,
    ) -> Self {
        PyBatch {
            call,
            failure,
            stop,
            size,
            dims: (0, 0),
            buffers: None,
            ticks: vec![0; size],
            out: Vec::new(),
        }
    }

    fn failed(&self, e: PyErr) -> String {
        let message = e.to_string();
        fail(&self.failure, &self.stop, e);
        message
    }
}

impl simrun_methods::batch::Core for PyBatch {
    type Item<'a> = Input<'a>;
    fn put(&mut self, k: usize, i: &Input) -> Result<(), String> {
        let (w, h) = (i.width, i.height);
        let n = w * h;
        Python::attach(|py| {
            if self.buffers.is_none() || self.dims != (w, h) {
                let zeros =
                    |len: usize| PyByteArray::new_with(py, len, |_| Ok(())).map(Bound::unbind);
                let b = self.size;
                self.buffers = Some([zeros(b * n * 3)?, zeros(b * n * 3)?, zeros(b * n * 4)?]);
                self.dims = (w, h);
            }
            let [prev, rgb, depth] = self.buffers.as_ref().expect("allocated above");
            // SAFETY: the GIL is held and no Python code runs while the slices are alive; the
            // adapter's numpy views of these buffers are made during a call and never resize them.
            unsafe {
                prev.bind(py).as_bytes_mut()[k * n * 3..(k + 1) * n * 3]
                    .copy_from_slice(i.previous);
                rgb.bind(py).as_bytes_mut()[k * n * 3..(k + 1) * n * 3].copy_from_slice(i.rgb);
                write_f32s(
                    &mut depth.bind(py).as_bytes_mut()[k * n * 4..(k + 1) * n * 4],
                    i.depth,
                )?;
            }
            self.ticks[k] = i.tick;
            Ok(())
        })
        .map_err(|e| self.failed(e))
    }
    fn run(&mut self, n: usize) -> Result<(), String> {
        if self.stop.load(Ordering::Relaxed) {
            return Err("stopped: the run was interrupted or another flight failed".into());
        }
        let (w, h) = self.dims;
        let Some(buffers) = &self.buffers else {
            return Ok(());
        };
        let r = Python::attach(|py| {
            let [prev, rgb, depth] = buffers;
            let obj = self.call.bind(py).call1((
                prev.bind(py),
                rgb.bind(py),
                depth.bind(py),
                self.ticks[..n].to_vec(),
                n,
                w,
                h,
            ))?;
            let b = obj.cast::<PyBytes>()?;
            let bytes = b.as_bytes();
            if bytes.len() != n * w * h * 4 {
                return Err(PyValueError::new_err(format!(
                    "the estimator adapter returned {} bytes for a batch of {n} frames of {w}x{h} (expected {} float32 values)",
                    bytes.len(),
                    n * w * h
                )));
            }
            self.out.clear();
            self.out.extend(
                bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]])),
            );
            Ok(())
        });
        r.map_err(|e| self.failed(e))
    }
    fn take(&mut self, k: usize, out: &mut Vec<f32>) {
        let n = self.dims.0 * self.dims.1;
        out.clear();
        out.extend_from_slice(&self.out[k * n..(k + 1) * n]);
    }
}

/// Stop every flight at its next tick, keeping `e` if it is the run's first failure (it is raised
/// to the caller of `evaluate`).
fn fail(failure: &Mutex<Option<PyErr>>, stop: &AtomicBool, e: PyErr) {
    stop.store(true, Ordering::Relaxed);
    let mut f = failure.lock().unwrap_or_else(|p| p.into_inner());
    if f.is_none() {
        *f = Some(e);
    }
}

/// Fly a run and return its result file as JSON (and write it to `out` when given). `run` is the
/// run's settings as a JSON object of `RunSpec` fields (`simrun.evaluate` makes it from its keyword
/// arguments); the rest are about the Python estimator and the output.
#[pyfunction]
#[pyo3(signature = (estimator=None, run="{}".to_string(), name=None, output="metric".to_string(), out=None, resume=false, progress=true))]
#[allow(clippy::too_many_arguments)]
fn evaluate(
    py: Python<'_>,
    estimator: Option<Py<PyAny>>,
    run: String,
    name: Option<String>,
    output: String,
    out: Option<PathBuf>,
    resume: bool,
    progress: bool,
) -> PyResult<String> {
    let external = estimator.is_some();
    let mut spec = RunSpec::from_json(&run).map_err(value_error)?;
    // A callable's batch is the callable's, not the placeholder method's.
    let batch = if external { spec.batch.take() } else { None };
    if let Some(b) = batch
        && !(1..=simrun_methods::MAX_BATCH).contains(&b)
    {
        return Err(PyValueError::new_err(format!(
            "batch={b}: give 1 to {}",
            simrun_methods::MAX_BATCH
        )));
    }
    // One worker thread unless asked: a Python callable holds the GIL anyway.
    spec.threads.get_or_insert(1);
    if external {
        // A Python estimator replaces the method once the plan is checked, and flies with no
        // latency unless given one.
        spec.method = "depth255".into();
        spec.latency_ms.get_or_insert(0.0);
    }
    let mut plan = py.detach(|| spec.plan()).map_err(value_error)?;
    let failure = Arc::new(Mutex::new(None));
    let stop = Arc::new(AtomicBool::new(false));
    if let Some(call) = estimator {
        let kind = ExternalOutput::parse(&output).map_err(PyValueError::new_err)?;
        if kind == ExternalOutput::Relative
            && plan.settings.depth_units == simrun_methods::DepthUnits::Metric
        {
            return Err(PyValueError::new_err(
                "output=\"relative\": the protocol asks for metric depth (depth_units = \"metric\"), and relative depth is never rescaled into metres; return metres with output=\"metric\"",
            ));
        }
        let label = format!("python:{}", name.as_deref().unwrap_or("estimator"));
        let (f, s, l) = (failure.clone(), stop.clone(), label.clone());
        if let Some(b) = batch {
            let ls = Lockstep::new(PyBatch::new(call, f, s, b), b);
            let shared = ls.clone();
            let factory: Factory = Arc::new(move || {
                let e = ViaLockstep(shared.clone());
                Ok(Box::new(External::new(&l, Box::new(e), kind)) as Box<dyn DepthMethod>)
            });
            plan = plan.with_batched(&label, Batched { factory, slots: ls });
        } else {
            let factory: Factory = Arc::new(move || {
                let call = Python::attach(|py| call.clone_ref(py));
                let e = PyEstimator {
                    call,
                    failure: f.clone(),
                    stop: s.clone(),
                };
                Ok(Box::new(External::new(&l, Box::new(e), kind)) as Box<dyn DepthMethod>)
            });
            plan = plan.with_method(&label, factory);
        }
    }
    // The output path is an argument: checked here, before any flight, as a ValueError (the
    // run checks it again).
    if let Some(out) = &out {
        plan.check_output(out, resume).map_err(value_error)?;
    }
    let lines = Lines::new((plan.suite.flights / 10).max(1));
    let shown: &dyn Progress = if progress { &lines } else { &Silent };
    let rec = RecordOpts::default();
    let ran = py.detach(|| {
        std::thread::scope(|scope| {
            let run = scope.spawn(|| plan.execute(out.as_deref(), resume, &rec, shown));
            // The main thread waits here, attached now and then to let Python run its signal
            // handlers: Ctrl-C stops every flight at its next tick.
            while !run.is_finished() {
                std::thread::sleep(Duration::from_millis(50));
                Python::attach(|py| {
                    if let Err(e) = py.check_signals() {
                        fail(&failure, &stop, e);
                    }
                });
            }
            run.join()
        })
    });
    let ran = ran.map_err(|_| PyRuntimeError::new_err("simrun: the run panicked"))?;
    match ran {
        Ok(file) => {
            serde_json::to_string(&file).map_err(|e| PyRuntimeError::new_err(e.to_string()))
        }
        Err(e) => {
            if let Some(raised) = failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
                return Err(raised);
            }
            Err(PyRuntimeError::new_err(simrun_experiment::error_line(&e)))
        }
    }
}

/// A result file, read and checked by simrun's reader, as JSON.
#[pyfunction]
fn read_results(path: PathBuf) -> PyResult<String> {
    let f = simrun_experiment::results::read_results(&path).map_err(value_error)?;
    serde_json::to_string(&f).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The command line's summary table of a result file's JSON.
#[pyfunction]
fn summary_table(json: &str) -> PyResult<String> {
    let f: simrun_harness::ResultFile = serde_json::from_str(json)
        .map_err(|e| PyValueError::new_err(format!("not a simrun result: {e}")))?;
    Ok(simrun_harness::summary_table(&f.runs))
}

/// The names and specs of the built-in methods.
#[pyfunction]
fn methods() -> Vec<String> {
    simrun_methods::registry::usages()
        .into_iter()
        .map(|s| s.to_string())
        .collect()
}

/// The maps, in order (the embedded world files' names).
#[pyfunction]
fn maps() -> Vec<String> {
    simrun_maps::MAPS.iter().map(|s| s.to_string()).collect()
}

#[pymodule]
fn _simrun(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySession>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(read_results, m)?)?;
    m.add_function(wrap_pyfunction!(summary_table, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(maps, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("GIT_REVISION", simrun_experiment::GIT_REVISION)?;
    Ok(())
}
