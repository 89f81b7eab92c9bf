//! A run as its caller states it ([`RunSpec`]: names, files and overrides, what the command line and
//! the Python package take), turned into a [`Plan`] with every check made before any flight.

use crate::run::{Plan, load_suite_protocol};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use simrun_harness::{AltitudeMode, RendererKind, Settings};
use simrun_methods::DepthUnits;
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum PlannerChoice {
    /// The paper's rule: the section with the largest total depth.
    #[default]
    Paper,
    /// Perez's rule: the least share of threat pixels; hover when none is safe.
    Perez,
    /// The goal-directed clearance rule: the open section nearest the goal (needs metric depth).
    Clearance,
}

/// The route altitude range a run overrides the suite's with: each world file's own range, or one
/// range in metres on every map. In files `"world"` or `[min, max]`; on the command line `world` or
/// `MIN,MAX`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AltitudeRange {
    Metres([f32; 2]),
    World,
}

impl Serialize for AltitudeRange {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            AltitudeRange::World => s.serialize_str("world"),
            AltitudeRange::Metres(a) => a.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for AltitudeRange {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Word(String),
            Pair(Vec<f32>),
        }
        let bad = |what: String| {
            serde::de::Error::custom(format!(
                "altitude {what}: `\"world\"` or [min, max] in metres"
            ))
        };
        match Raw::deserialize(d)
            .map_err(|_| bad("is neither a word nor a list of numbers".into()))?
        {
            Raw::Word(w) if w == "world" => Ok(AltitudeRange::World),
            Raw::Word(w) => Err(bad(format!("`{w}`"))),
            Raw::Pair(v) => match v.as_slice() {
                &[lo, hi] => Ok(AltitudeRange::Metres([lo, hi])),
                _ => Err(bad(format!("{v:?} has {} values", v.len()))),
            },
        }
    }
}

impl std::str::FromStr for AltitudeRange {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "world" {
            return Ok(AltitudeRange::World);
        }
        let bad = || format!("altitude `{s}`: `world` or MIN,MAX in metres");
        let (lo, hi) = s.split_once(',').ok_or_else(bad)?;
        let lo: f32 = lo.trim().parse().map_err(|_| bad())?;
        let hi: f32 = hi.trim().parse().map_err(|_| bad())?;
        Ok(AltitudeRange::Metres([lo, hi]))
    }
}

/// Perez's threat distance unless told one (in the method's units).
pub const DEFAULT_THREAT_DISTANCE: f32 = 5.0;

impl PlannerChoice {
    pub fn name(self) -> &'static str {
        match self {
            PlannerChoice::Paper => "paper",
            PlannerChoice::Perez => "perez",
            PlannerChoice::Clearance => "clearance",
        }
    }

    /// The rule for a flight with `settings` (their latency is part of the clearance rule's
    /// reaction time); `threat_distance` (in the method's units) is Perez's threat threshold.
    pub fn rule(self, threat_distance: f32, settings: &Settings) -> Rule {
        match self {
            PlannerChoice::Paper => Rule::MaxSum,
            PlannerChoice::Perez => Rule::Threat {
                threshold: threat_distance,
                max_share: 0.15,
            },
            PlannerChoice::Clearance => {
                Rule::Clearance(simrun_harness::step::clearance_constants(settings))
            }
        }
    }
}

impl std::str::FromStr for PlannerChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(PlannerChoice::Paper),
            "perez" => Ok(PlannerChoice::Perez),
            "clearance" => Ok(PlannerChoice::Clearance),
            _ => Err(format!(
                "unknown planner `{s}` (known: paper, perez, clearance)"
            )),
        }
    }
}

/// How a suite's flights are flown beyond its routes: the `[protocol]` table of a suite file. A
/// suite without one flies the paper's protocol (max-sum planner, each method in its own units).
/// Unknown keys are errors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// The planner rule: `paper` (max-sum), `perez` or `clearance`.
    #[serde(default)]
    pub planner: PlannerChoice,
    /// Perez's threat distance (in the method's units; default 5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threat_distance: Option<f32>,
    /// What the planner's image is in: `native` (the paper's) or `metric`.
    #[serde(default)]
    pub depth_units: DepthUnits,
}

impl Protocol {
    /// Check the settings make sense together (named as the suite file names them).
    pub fn validate(&self) -> Result<(), String> {
        if let Some(t) = self.threat_distance
            && !(t.is_finite() && t > 0.0)
        {
            return Err(format!("threat_distance must be positive, got {t}"));
        }
        if self.planner == PlannerChoice::Clearance && self.depth_units != DepthUnits::Metric {
            return Err("the clearance planner reads metres: set depth_units = \"metric\"".into());
        }
        Ok(())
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
    /// The planner rule (default: the suite's protocol's, else the paper's).
    pub planner: Option<PlannerChoice>,
    /// Perez's threat distance (default: the suite's protocol's, else 5).
    pub threat_distance: Option<f32>,
    /// What the planner's image is in (default: the suite's protocol's, else native).
    pub depth_units: Option<DepthUnits>,
    /// Cruise speed in m/s (default: the suite's).
    pub cruise_speed: Option<f32>,
    /// Default: the suite's.
    pub altitude_mode: Option<AltitudeMode>,
    /// Whether tree crowns collide (default: the suite's).
    pub canopy: Option<bool>,
    /// Route altitude range (default: the suite's).
    pub altitude: Option<AltitudeRange>,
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
            planner: None,
            threat_distance: None,
            depth_units: None,
            cruise_speed: None,
            altitude_mode: None,
            canopy: None,
            altitude: None,
            physics_hz: Settings::default().physics_hz,
        }
    }
}

impl RunSpec {
    /// The suite with this spec's overrides.
    pub fn suite(&self) -> Result<simrun_harness::Suite> {
        Ok(self.suite_protocol()?.0)
    }

    /// The suite and its protocol, with this spec's overrides.
    pub fn suite_protocol(&self) -> Result<(simrun_harness::Suite, Protocol)> {
        let (mut suite, mut protocol) = load_suite_protocol(&self.suite)?;
        if let Some(p) = self.planner {
            protocol.planner = p;
        }
        if let Some(t) = self.threat_distance {
            protocol.threat_distance = Some(t);
        }
        if let Some(u) = self.depth_units {
            protocol.depth_units = u;
        }
        protocol.validate().map_err(anyhow::Error::msg)?;
        if let Some(v) = self.cruise_speed {
            suite.cruise_speed = v;
            suite.validate().map_err(anyhow::Error::msg)?;
        }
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
        match self.altitude {
            None => {}
            Some(AltitudeRange::World) => suite.altitude = None,
            Some(AltitudeRange::Metres(a)) => {
                suite.altitude = Some(a);
                suite.validate().map_err(anyhow::Error::msg)?;
            }
        }
        Ok((suite, protocol))
    }

    /// The flight settings: the method's latency, the planner rule and depth units (the suite's
    /// protocol with this spec's overrides), the renderer, the physics rate.
    pub fn settings(&self) -> Result<Settings> {
        let (_, protocol) = self.suite_protocol()?;
        self.settings_for(&protocol)
    }

    fn settings_for(&self, protocol: &Protocol) -> Result<Settings> {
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
        let mut settings = Settings {
            physics_hz: self.physics_hz,
            latency: latency_ms / 1000.0,
            renderer: self.renderer,
            latency_profile,
            depth_units: protocol.depth_units,
            ..Default::default()
        };
        settings.planner.rule = protocol.planner.rule(
            protocol.threat_distance.unwrap_or(DEFAULT_THREAT_DISTANCE),
            &settings,
        );
        Ok(settings)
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
        let (suite, protocol) = self.suite_protocol()?;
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
            self.settings_for(&protocol)?,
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
            // The clearance rule's reaction time includes the latency.
            plan.settings.planner.rule = protocol.planner.rule(
                protocol.threat_distance.unwrap_or(DEFAULT_THREAT_DISTANCE),
                &plan.settings,
            );
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use simrun_methods::registry::Device;

    fn suite_file(name: &str, protocol: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("simrun-protocol-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(
            &p,
            format!(
                "name = \"{name}\"\nseed = 7\nflights = 3\naltitude_mode = \"hold\"\n{protocol}"
            ),
        )
        .unwrap();
        p
    }

    #[test]
    fn a_suite_files_protocol_sets_the_planner_and_the_units_and_flags_override_it() {
        let p = suite_file(
            "measuring",
            "[protocol]\nplanner = \"clearance\"\ndepth_units = \"metric\"\n",
        );
        let spec = RunSpec {
            suite: p.display().to_string(),
            ..Default::default()
        };
        let (suite, protocol) = spec.suite_protocol().unwrap();
        assert_eq!((suite.name.as_str(), suite.flights), ("measuring", 3));
        assert_eq!(protocol.planner, PlannerChoice::Clearance);
        let s = spec.settings().unwrap();
        assert_eq!(s.depth_units, DepthUnits::Metric);
        assert!(
            matches!(s.planner.rule, Rule::Clearance(_)),
            "{:?}",
            s.planner.rule
        );
        // The method is built in metres: the relative oracle is refused.
        let e = RunSpec {
            method: "depth255-rel".into(),
            map: "city".into(),
            ..spec.clone()
        }
        .plan()
        .err()
        .unwrap();
        assert!(e.to_string().contains("metric"), "{e}");
        // A flag overrides the file; clearance without metric depth is refused.
        let e = RunSpec {
            depth_units: Some(DepthUnits::Native),
            ..spec.clone()
        }
        .settings()
        .unwrap_err();
        assert!(e.to_string().contains("reads metres"), "{e}");
        let s = RunSpec {
            planner: Some(PlannerChoice::Perez),
            threat_distance: Some(10.0),
            ..spec.clone()
        }
        .settings()
        .unwrap();
        assert_eq!(
            s.planner.rule,
            Rule::Threat {
                threshold: 10.0,
                max_share: 0.15
            }
        );
        // A suite without a protocol flies the paper's, and its result settings read as before.
        let plain = suite_file("plain", "");
        let s = RunSpec {
            suite: plain.display().to_string(),
            ..Default::default()
        }
        .settings()
        .unwrap();
        assert_eq!(
            (s.planner.rule, s.depth_units),
            (Rule::MaxSum, DepthUnits::Native)
        );
        assert!(!serde_json::to_string(&s).unwrap().contains("depth_units"));
    }

    #[test]
    fn a_bad_protocol_table_names_the_file_and_the_key() {
        for (table, needle) in [
            ("[protocol]\nplanner = \"vfh\"\n", "vfh"),
            ("[protocol]\nplaner = \"perez\"\n", "planer"),
            ("[protocol]\nplanner = \"clearance\"\n", "reads metres"),
            ("[protocol]\nthreat_distance = -1.0\n", "threat_distance"),
        ] {
            let p = suite_file("bad", table);
            let e = crate::run::load_suite_protocol(&p.display().to_string())
                .err()
                .unwrap();
            let e = crate::error_line(&e);
            assert!(
                e.contains(needle) && e.contains("bad.toml"),
                "{needle}: {e}"
            );
        }
    }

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
