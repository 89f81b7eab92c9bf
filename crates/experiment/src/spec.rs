//! A run as its caller states it ([`RunSpec`]: names, files and overrides, what the command line and
//! the Python package take), turned into a [`Plan`] with every check made before any flight.

use crate::run::Plan;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use simrun_harness::Suite;
use simrun_harness::{AltitudeMode, RendererKind, Settings};
use simrun_methods::DepthUnits;
use simrun_planner::{MaxSum, Rule, RuleEntry, RuleInputs, SectionRule};
use std::path::{Path, PathBuf};

/// A suite by name: `paper`, a file, or `scenarios/<name>.toml` (found as weights are:
/// [`simrun_methods::learned::locate`]).
pub fn load_suite(name: &str) -> Result<Suite> {
    Ok(load_suite_protocol(name)?.0)
}

/// A suite by name (as [`load_suite`]) with its protocol: the file's `[protocol]` table (the planner
/// rule and the depth units; see [`Protocol`]), or the paper's when it has none.
pub fn load_suite_protocol(name: &str) -> Result<(Suite, Protocol)> {
    if name == "paper" {
        return Ok((Suite::paper(), Default::default()));
    }
    use simrun_methods::learned::{locate, looked_in};
    let p = Path::new(name);
    let path = if p.exists() {
        p.to_path_buf()
    } else {
        let in_dir = Path::new("scenarios").join(format!("{name}.toml"));
        match locate(&in_dir) {
            Some(found) => found,
            None => bail!(
                "unknown suite `{name}`: not `paper`, not a file, and no scenarios/{name}.toml ({})",
                looked_in(&in_dir)
            ),
        }
    };
    parse_suite_protocol(&path)
}

/// Read a suite file with its `[protocol]` table. The table is the experiment's (the scenario crate
/// knows nothing of planners or depth units); the rest is the suite, parsed by the scenario crate.
pub fn parse_suite_protocol(path: &Path) -> Result<(Suite, Protocol)> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{shown}: cannot read suite file"))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{shown}: malformed suite file: {e}"))?;
    let Some(p) = table.remove("protocol") else {
        return Ok((Suite::parse(&text, &shown)?, Default::default()));
    };
    let protocol: Protocol = p
        .try_into()
        .map_err(|e| anyhow::anyhow!("{shown}: malformed [protocol] table: {e}"))?;
    protocol
        .validate()
        .map_err(|e| anyhow::anyhow!("{shown}: [protocol]: {e}"))?;
    let rest = toml::to_string(&table)?;
    Ok((Suite::parse(&rest, &shown)?, protocol))
}

/// The seeds of the evaluation suites, each with where it is set: the built-in `paper` suite's and
/// the top-level `seed` of every suite file in `scenarios/` (found as [`load_suite`] finds them; a
/// grid file has none). Training flights must not use them (`simrun dataset` refuses them).
pub fn evaluation_seeds() -> Vec<(u64, String)> {
    let mut seeds = vec![(
        simrun_harness::Suite::paper().seed,
        "the built-in paper suite".into(),
    )];
    let Some(dir) = simrun_methods::learned::locate(Path::new("scenarios")) else {
        return seeds;
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for f in files {
        let Some(table) = std::fs::read_to_string(&f)
            .ok()
            .and_then(|t| t.parse::<toml::Table>().ok())
        else {
            continue;
        };
        if let Some(seed) = table.get("seed").and_then(toml::Value::as_integer) {
            seeds.push((seed as u64, f.display().to_string()));
        }
    }
    seeds
}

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
    pub fn name(self) -> &'static str {
        match self {
            RendererChoice::Cpu => "cpu",
            RendererChoice::Wgpu => "wgpu",
            RendererChoice::Auto => "auto",
        }
    }

    /// The renderer to fly with and, for wgpu, the adapter it will run on. Asking for wgpu where
    /// there is no adapter at all is an error.
    #[cfg(feature = "wgpu")]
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

    /// Built without the `wgpu` feature: the CPU renderer, and `wgpu` an error saying how to
    /// build with it.
    #[cfg(not(feature = "wgpu"))]
    pub fn resolve(self) -> Result<(RendererKind, Option<String>)> {
        match self {
            RendererChoice::Cpu | RendererChoice::Auto => Ok((RendererKind::Cpu, None)),
            RendererChoice::Wgpu => bail!(
                "--renderer wgpu: this simrun was built without the wgpu renderer (the `wgpu` cargo feature, off by default to keep the first build short): build it with `cargo build --release -p simrun --features wgpu` (or `--features full`)"
            ),
        }
    }
}

impl std::str::FromStr for RendererChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [
            RendererChoice::Cpu,
            RendererChoice::Wgpu,
            RendererChoice::Auto,
        ]
        .into_iter()
        .find(|c| c.name() == s)
        .ok_or_else(|| format!("unknown renderer `{s}` (known: cpu, wgpu, auto)"))
    }
}

/// The planner rule as a user picks it: a name in the planner's list of rules
/// ([`Rule::entries`]: `paper`, `perez`, `clearance`), in files and on the command line alike.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlannerChoice(&'static str);

impl Default for PlannerChoice {
    /// The paper's rule: the section with the largest total depth.
    fn default() -> Self {
        PlannerChoice(<MaxSum as SectionRule>::NAME)
    }
}

impl Serialize for PlannerChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0)
    }
}

impl<'de> Deserialize<'de> for PlannerChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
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
        self.0
    }

    /// The planner's entry of this rule.
    pub fn entry(self) -> RuleEntry {
        Rule::entry(self.0).expect("a PlannerChoice names a known rule")
    }

    /// The rule for a flight with `settings` (their latency is part of the clearance rule's
    /// reaction time); `threat_distance` (in the method's units) is Perez's threat threshold.
    pub fn rule(self, threat_distance: f32, settings: &Settings) -> Rule {
        (self.entry().make)(&rule_inputs(threat_distance, settings))
    }
}

/// What the planner's rules are built from for a flight with `settings`.
pub fn rule_inputs(threat_distance: f32, settings: &Settings) -> RuleInputs {
    RuleInputs {
        threat_distance,
        clearance: simrun_harness::step::clearance_constants(settings),
        primitives: simrun_harness::step::primitives_constants(settings),
    }
}

impl std::str::FromStr for PlannerChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Rule::entry(s).map(|e| PlannerChoice(e.name))
    }
}

/// How a suite's flights are flown beyond its routes: the `[protocol]` table of a suite file. A
/// suite without one flies the paper's protocol (max-sum planner, each method in its own units).
/// Unknown keys are errors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// The planner rule: `paper` (max-sum), `perez`, `clearance` (any name of [`Rule::entries`]).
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
        if self.planner.entry().metric && self.depth_units != DepthUnits::Metric {
            return Err(format!(
                "the {} planner reads metres: set depth_units = \"metric\"",
                self.planner.name()
            ));
        }
        Ok(())
    }
}

/// What to fly, before anything is loaded. With the `cli` feature it is also the command line's run
/// arguments (`simrun [run]`, `bench`, each Slurm task): each setting is declared once, here, and
/// its doc comment is its `--help`. `threads` and `worlds` are the shared options every command
/// takes, and the renderer is chosen as a [`RendererChoice`]; the command line fills those in.
///
/// It is also what the Python package's keyword arguments become, in one place: a JSON object of
/// any of these fields ([`RunSpec::from_json`]; unknown fields are errors, and the named choices are
/// parsed as the command line parses them, with the same messages).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields)]
pub struct RunSpec {
    /// Map to fly: blocks, city, coastline, neighborhood, or `all` (the suite's maps).
    #[cfg_attr(feature = "cli", arg(long, default_value = "city"))]
    pub map: String,
    /// Depth method: depth10 (no return beyond 10 m), depth10-clamp, depth255, a learned estimator:
    /// pix2pix, pix2pix-flow, cyclegan, ours (weights from --weights or results/models/<method>.bin),
    /// a rung of the ladder of known-bad depth (`depth255-rel:noise=0.3`), or onnx:MODEL.onnx (any
    /// ONNX depth model, described by its sidecar MODEL.toml).
    #[cfg_attr(feature = "cli", arg(long, default_value = "depth255"))]
    pub method: String,
    /// Weights file of a learned method (default: results/models/<method>.bin).
    #[cfg_attr(feature = "cli", arg(long))]
    pub weights: Option<PathBuf>,
    /// Suite: `paper` (built in) or a suite TOML file (see scenarios/).
    #[cfg_attr(feature = "cli", arg(long, default_value = "paper"))]
    pub suite: String,
    /// Flights per map (default: the suite's; 400 for the paper suite), 1 to 1,000,000.
    #[cfg_attr(feature = "cli", arg(long, allow_negative_numbers = true))]
    pub flights: Option<usize>,
    /// Suite seed (default: the suite's).
    #[cfg_attr(feature = "cli", arg(long))]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    #[cfg_attr(feature = "cli", arg(skip))]
    pub threads: Option<usize>,
    /// Fly up to B flights in lockstep and estimate their frames in one batch a tick (the learned
    /// networks and onnx: models; Python callables with `simrun.evaluate(f, batch=B)`). The flights
    /// and outcomes are those of the unbatched run. Default: unbatched, or an ONNX sidecar's
    /// `batch`.
    #[cfg_attr(feature = "cli", arg(long))]
    pub batch: Option<usize>,
    /// Directory of world files instead of the embedded ones.
    #[cfg_attr(feature = "cli", arg(skip))]
    pub worlds: Option<PathBuf>,
    /// Latency of the depth method (ms of sim time from frame to command). Default: the method's
    /// modelled CPU inference time (0 for depth cameras; pix2pix 8, pix2pix-flow 10, cyclegan 20,
    /// ours 12), or an ONNX model's measured one.
    #[cfg_attr(feature = "cli", arg(long))]
    pub latency_ms: Option<f32>,
    /// Latency from the paper's inference-time table instead: the method's time on the Jetson
    /// Nano, the Xavier NX or the RTX 2070 SUPER (depth cameras 0; stamped into the result file).
    #[cfg_attr(
        feature = "cli",
        arg(
            long,
            value_name = "DEVICE",
            conflicts_with = "latency_ms",
            value_parser = clap::builder::TypedValueParser::try_map(
                clap::builder::PossibleValuesParser::new(["nano", "xavier", "rtx2070"]),
                |s| simrun_methods::registry::Device::parse(&s)
            )
        )
    )]
    #[serde(deserialize_with = "parsed", serialize_with = "device_name")]
    pub latency_profile: Option<simrun_methods::registry::Device>,
    /// The renderer (the command line picks it as a [`RendererChoice`]).
    #[cfg_attr(feature = "cli", arg(skip = RendererKind::Cpu))]
    #[serde(deserialize_with = "renderer")]
    pub renderer: RendererKind,
    /// Planner rule: paper (max-sum), perez, or clearance (needs --depth-units metric). Default:
    /// the suite's protocol's, else paper.
    #[cfg_attr(feature = "cli", arg(long, value_name = "RULE"))]
    #[serde(deserialize_with = "parsed")]
    pub planner: Option<PlannerChoice>,
    /// Perez's rule: pixels nearer than this (in the method's units) are threats. Default: the
    /// suite's protocol's, else 5.
    #[cfg_attr(feature = "cli", arg(long))]
    pub threat_distance: Option<f32>,
    /// What the planner's image is in: native (the paper's: cameras in metres, learned methods
    /// relative 0-255) or metric (every method in metres). Default: the suite's protocol's.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UNITS"))]
    #[serde(deserialize_with = "parsed")]
    pub depth_units: Option<DepthUnits>,
    /// Cruise speed in m/s (default: the suite's).
    #[cfg_attr(feature = "cli", arg(long, value_name = "M/S"))]
    pub cruise_speed: Option<f32>,
    /// How the chosen direction is flown vertically: hold (the route's altitude, horizontal steering
    /// only), ceiling (3D, at most 3 m above the route's altitude), free (3D, no ceiling). Default:
    /// the suite's.
    #[cfg_attr(feature = "cli", arg(long, value_name = "MODE"))]
    #[serde(deserialize_with = "parsed")]
    pub altitude_mode: Option<AltitudeMode>,
    /// Whether tree crowns collide (trunks always do). Default: the suite's.
    #[cfg_attr(feature = "cli", arg(long, value_name = "BOOL"))]
    pub canopy: Option<bool>,
    /// Route altitude range: MIN,MAX in metres on every map, or `world` for each world file's own
    /// range. Default: the suite's.
    #[cfg_attr(feature = "cli", arg(long, value_name = "MIN,MAX|world"))]
    pub altitude: Option<AltitudeRange>,
    /// Physics rate (Hz), 200 to 20,000.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = Settings::default().physics_hz))]
    pub physics_hz: f32,
}

/// A named choice given as a string, parsed by its `FromStr` (the command line's parser and its
/// messages).
fn parsed<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: std::str::FromStr<Err = String>,
{
    match Option::<String>::deserialize(d)? {
        None => Ok(None),
        Some(s) => s.parse().map(Some).map_err(serde::de::Error::custom),
    }
}

/// A latency profile as its name (what [`parsed`] reads back).
fn device_name<S: serde::Serializer>(
    d: &Option<simrun_methods::registry::Device>,
    s: S,
) -> Result<S::Ok, S::Error> {
    d.map(|d| d.name()).serialize(s)
}

/// The renderer as a string: `cpu`, `wgpu` or `auto` ([`RendererChoice::resolve`]).
fn renderer<'de, D: serde::Deserializer<'de>>(d: D) -> Result<RendererKind, D::Error> {
    let choice: RendererChoice = String::deserialize(d)?
        .parse()
        .map_err(serde::de::Error::custom)?;
    choice
        .resolve()
        .map(|(kind, _)| kind)
        .map_err(|e| serde::de::Error::custom(format!("{e:#}")))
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
            batch: None,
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
    /// A run from a JSON object of its fields (the rest take their defaults): how the Python package
    /// states a run. Errors name the field.
    pub fn from_json(text: &str) -> Result<RunSpec> {
        serde_json::from_str(text).map_err(|e| anyhow::anyhow!("run settings: {e}"))
    }

    /// The spec as the JSON object [`RunSpec::from_json`] reads back to the same run (the renderer
    /// as resolved: `cpu` or `wgpu`). How a Slurm task is told its run.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a run spec is plain data")
    }

    /// The suite with this spec's overrides.
    pub fn suite(&self) -> Result<simrun_harness::Suite> {
        Ok(self.suite_protocol()?.0)
    }

    /// The suite and its protocol, with this spec's overrides.
    pub fn suite_protocol(&self) -> Result<(simrun_harness::Suite, Protocol)> {
        self.suite_protocol_from(load_suite_protocol(&self.suite)?)
    }

    /// This spec's overrides applied to a suite and protocol the caller found itself (a command's
    /// own built-in suite, as `simrun dataset`'s `dataset`).
    pub fn suite_protocol_from(
        &self,
        (mut suite, mut protocol): (simrun_harness::Suite, Protocol),
    ) -> Result<(simrun_harness::Suite, Protocol)> {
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

    /// The flight settings under `protocol` (see [`RunSpec::settings`]).
    pub fn settings_for(&self, protocol: &Protocol) -> Result<Settings> {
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
                simrun_maps::load(m, self.worlds.as_deref())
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
        )?
        .batched(self.batch, self.weights.as_deref())?;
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
        assert_eq!(
            protocol.planner,
            "clearance".parse::<PlannerChoice>().unwrap()
        );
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
            planner: Some("perez".parse::<PlannerChoice>().unwrap()),
            threat_distance: Some(10.0),
            ..spec.clone()
        }
        .settings()
        .unwrap();
        assert_eq!(
            s.planner.rule,
            Rule::Threat(simrun_planner::Threat {
                threshold: 10.0,
                max_share: 0.15
            })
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
            (Rule::MaxSum(MaxSum {}), DepthUnits::Native)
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
            let e = load_suite_protocol(&p.display().to_string()).err().unwrap();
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

    /// A spec written as JSON reads back to the same run, every field set; the renderer's names
    /// are parsed once, with the command line's message.
    #[test]
    fn a_spec_round_trips_through_json() {
        let spec = RunSpec {
            map: "all".into(),
            method: "depth255:noise=0.5".into(),
            weights: Some("w/ours.bin".into()),
            suite: "scenarios/ci.toml".into(),
            flights: Some(12),
            seed: Some(u64::MAX),
            threads: Some(3),
            batch: Some(16),
            worlds: Some("my worlds".into()),
            latency_ms: None,
            latency_profile: Some(Device::Xavier),
            renderer: RendererKind::Cpu,
            planner: Some("clearance".parse::<PlannerChoice>().unwrap()),
            threat_distance: Some(7.5),
            depth_units: Some(DepthUnits::Metric),
            cruise_speed: Some(3.0),
            altitude_mode: Some(AltitudeMode::Ceiling),
            canopy: Some(false),
            altitude: Some(AltitudeRange::Metres([2.0, 6.5])),
            physics_hz: 400.0,
        };
        let back = RunSpec::from_json(&spec.to_json()).unwrap();
        assert_eq!(format!("{back:?}"), format!("{spec:?}"));
        let world = RunSpec {
            altitude: Some(AltitudeRange::World),
            latency_ms: Some(4.0),
            latency_profile: None,
            ..spec
        };
        let back = RunSpec::from_json(&world.to_json()).unwrap();
        assert_eq!(format!("{back:?}"), format!("{world:?}"));
        assert_eq!("auto".parse(), Ok(RendererChoice::Auto));
        let e = RunSpec::from_json(r#"{"renderer": "vulkan"}"#).unwrap_err();
        assert!(e.to_string().contains("known: cpu, wgpu, auto"), "{e}");
    }
}
