//! A run as its caller states it ([`RunSpec`]: names, files and overrides, what the command line and
//! the Python package take), turned into a [`Plan`] with every check made before any flight.

use crate::run::{Plan, load_suite};
use anyhow::{Result, bail};
use simrun_harness::{AltitudeMode, RendererKind, Settings};
use simrun_planner::Rule;
use std::path::PathBuf;

/// What to fly, before anything is loaded.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// A map, or `all` (the suite's maps).
    pub map: String,
    /// A method name or spec (`depth255`, `ours`, `depth255-rel:noise=0.3`, `onnx:MODEL.onnx`).
    pub method: String,
    /// A learned method's weights file (default: `results/models/<method>.bin`).
    pub weights: Option<PathBuf>,
    /// `paper` or a suite file (see [`load_suite`]).
    pub suite: String,
    /// Flights per map (default: the suite's).
    pub flights: Option<usize>,
    /// Suite seed (default: the suite's).
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Directory of world files instead of the embedded ones.
    pub worlds: Option<PathBuf>,
    /// The method's latency in ms (default: its modelled latency, or an ONNX model's measured one).
    pub latency_ms: Option<f32>,
    pub renderer: RendererKind,
    pub rule: Rule,
    /// Default: the suite's.
    pub altitude_mode: Option<AltitudeMode>,
    /// Whether tree crowns collide (default: the suite's).
    pub canopy: Option<bool>,
    pub physics_hz: f32,
}

impl Default for RunSpec {
    fn default() -> Self {
        RunSpec {
            map: "city".into(),
            method: "depth255".into(),
            weights: None,
            suite: "paper".into(),
            flights: None,
            seed: None,
            threads: None,
            worlds: None,
            latency_ms: None,
            renderer: RendererKind::Cpu,
            rule: Rule::MaxSum,
            altitude_mode: None,
            canopy: None,
            physics_hz: Settings::default().physics_hz,
        }
    }
}

impl RunSpec {
    /// The suite with this spec's overrides.
    pub fn suite(&self) -> Result<simrun_harness::Suite> {
        let mut suite = load_suite(&self.suite)?;
        if let Some(n) = self.flights {
            suite.flights = n;
        }
        if let Some(s) = self.seed {
            suite.seed = s;
        }
        if let Some(m) = self.altitude_mode {
            suite.altitude_mode = m;
        }
        if let Some(c) = self.canopy {
            suite.canopy = c;
        }
        Ok(suite)
    }

    /// The flight settings: the method's latency, the planner rule, the renderer, the physics rate.
    pub fn settings(&self) -> Result<Settings> {
        let latency_ms = self
            .latency_ms
            .unwrap_or_else(|| simrun_methods::modelled_latency_ms(&self.method));
        if !(latency_ms.is_finite() && latency_ms >= 0.0) {
            bail!("latency must be >= 0 ms, got {latency_ms}");
        }
        Ok(Settings {
            physics_hz: self.physics_hz,
            latency: latency_ms / 1000.0,
            planner: simrun_planner::PlannerConfig {
                rule: self.rule,
                ..Default::default()
            },
            renderer: self.renderer,
            ..Default::default()
        })
    }

    /// The maps this spec flies.
    pub fn maps(&self, suite: &simrun_harness::Suite) -> Vec<String> {
        if self.map == "all" {
            suite.maps.clone()
        } else {
            vec![self.map.clone()]
        }
    }

    /// The plan: suite, settings, method (weights or model loaded), maps (worlds loaded), all
    /// checked. An ONNX model flies with its measured inference time as its latency unless
    /// [`RunSpec::latency_ms`] is given (the plan's `measured_latency_ms` says so).
    pub fn plan(&self) -> Result<Plan> {
        let suite = self.suite()?;
        let maps = self.maps(&suite);
        let mut plan = Plan::new(
            suite,
            self.settings()?,
            (&self.method, self.weights.as_deref()),
            &maps,
            self.worlds.as_deref(),
            self.threads,
        )?;
        if let (Some(ms), None) = (plan.measured_latency_ms, self.latency_ms) {
            plan.settings.latency = ms / 1000.0;
        }
        Ok(plan)
    }
}
