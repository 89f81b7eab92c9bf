//! A run as its caller states it ([`RunSpec`]: names, files and overrides, what the command line and
//! the Python package take), turned into a [`Plan`] with every check made before any flight.

use crate::run::{Plan, load_suite};
use anyhow::{Context, Result, bail};
use simrun_harness::{AltitudeMode, RendererKind, Settings};
use simrun_planner::Rule;
use std::path::PathBuf;

/// The renderer as a user picks it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum RendererChoice {
    #[default]
    Cpu,
    Wgpu,
    /// wgpu where a hardware adapter exists, the CPU renderer otherwise.
    Auto,
}

impl RendererChoice {
    /// The renderer to fly with and, for wgpu, the adapter it will run on. Asking for wgpu where
    /// there is no adapter at all is an error.
    pub fn resolve(self) -> Result<(RendererKind, Option<String>)> {
        let wgpu = match self {
            RendererChoice::Cpu => false,
            RendererChoice::Wgpu => true,
            RendererChoice::Auto => simrun_camera_wgpu::hardware_adapter_available(),
        };
        if !wgpu {
            return Ok((RendererKind::Cpu, None));
        }
        match simrun_camera_wgpu::list_adapters().first() {
            Some(ad) => Ok((RendererKind::Wgpu, Some(ad.to_string()))),
            None => bail!(
                "--renderer wgpu: no wgpu adapter found (install a GPU driver, or Mesa's lavapipe: apt-get install mesa-vulkan-drivers)"
            ),
        }
    }
}

/// The planner rule as a user picks it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum PlannerChoice {
    /// The paper's rule: the section with the largest total depth.
    #[default]
    Paper,
    /// Perez's rule: the least share of threat pixels; hover when none is safe.
    Perez,
}

impl PlannerChoice {
    /// The rule; `threat_distance` (in the method's units) is Perez's threat threshold.
    pub fn rule(self, threat_distance: f32) -> Rule {
        match self {
            PlannerChoice::Paper => Rule::MaxSum,
            PlannerChoice::Perez => Rule::Threat {
                threshold: threat_distance,
                max_share: 0.15,
            },
        }
    }
}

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
    /// Fly with the paper's inference time of the method on this device as its latency.
    pub latency_profile: Option<simrun_methods::registry::Device>,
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
            latency_profile: None,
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
        let (latency_ms, latency_profile) = match (self.latency_ms, self.latency_profile) {
            (Some(_), Some(_)) => bail!("give a latency or a latency profile, not both"),
            (Some(ms), None) => (ms, None),
            (None, Some(d)) => (
                simrun_methods::registry::paper_latency_ms(&self.method, d)
                    .map_err(anyhow::Error::msg)?,
                Some(d.name().to_string()),
            ),
            (None, None) => (simrun_methods::modelled_latency_ms(&self.method), None),
        };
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
            latency_profile,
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
        if self.map == "all" {
            // The suite's maps: built in, or in the --worlds directory.
            for m in &maps {
                crate::worlds::load(m, self.worlds.as_deref())
                    .with_context(|| format!("suite `{}` lists map `{m}`", suite.name))?;
            }
        }
        let mut plan = Plan::new(
            suite,
            self.settings()?,
            (&self.method, self.weights.as_deref()),
            &maps,
            self.worlds.as_deref(),
            self.threads,
        )?;
        if let (Some(ms), None, None) = (
            plan.measured_latency_ms,
            self.latency_ms,
            self.latency_profile,
        ) {
            plan.settings.latency = ms / 1000.0;
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use simrun_methods::registry::Device;

    #[test]
    fn a_latency_profile_flies_the_papers_time_and_is_stamped() {
        let spec = |method: &str, ms: Option<f32>, d: Option<Device>| RunSpec {
            method: method.into(),
            latency_ms: ms,
            latency_profile: d,
            ..Default::default()
        };
        let s = spec("ours", None, Some(Device::Nano)).settings().unwrap();
        assert_eq!(
            (s.latency, s.latency_profile.as_deref()),
            (23.8 / 1000.0, Some("nano"))
        );
        let s = spec("pix2pix", None, Some(Device::Rtx2070))
            .settings()
            .unwrap();
        assert!((s.latency - 0.0029).abs() < 1e-7);
        let s = spec("depth255", None, Some(Device::Xavier))
            .settings()
            .unwrap();
        assert_eq!(s.latency, 0.0);
        // Without a profile: the modelled latency, and no stamp.
        let s = spec("ours", None, None).settings().unwrap();
        assert_eq!((s.latency, s.latency_profile), (12.0 / 1000.0, None));
        let e = spec("ours", Some(5.0), Some(Device::Nano))
            .settings()
            .unwrap_err();
        assert!(e.to_string().contains("not both"), "{e}");
        let e = spec("onnx:m.onnx", None, Some(Device::Nano))
            .settings()
            .unwrap_err();
        assert!(e.to_string().contains("no inference time"), "{e}");
        assert!(
            Device::parse("tx2")
                .unwrap_err()
                .contains("nano, xavier or rtx2070")
        );
    }
}
