//! Flight suites (`scenarios/*.toml`) and the pure function from `(suite seed, map, flight index)` to a
//! flight: world instance, start, goal and altitude.
//!
//! It owns what a suite says and how a flight's world seed and route follow from it. With the world
//! generator and the physics it defines the flights, so its sources are part of the simulator
//! fingerprint that result files carry. It must not know how a flight is flown: no camera, method,
//! planner or harness.
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use simrun_world::World;
use std::path::Path;

/// Most flights per map a suite (or a run's `--flights`) may ask for.
pub const MAX_FLIGHTS: usize = 1_000_000;

/// A suite of flights. Unknown keys are errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    pub name: String,
    /// Suite seed: with the map name and the flight index it fixes every flight.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Flights per map.
    pub flights: usize,
    /// Maps the suite flies by default (`--map all`).
    #[serde(default = "all_maps")]
    pub maps: Vec<String>,
    /// Range of straight-line start-goal distances (m).
    #[serde(default = "default_distance")]
    #[serde(deserialize_with = "simrun_world::strict::exactly")]
    pub distance: [f32; 2],
    /// Cruise speed (m/s).
    #[serde(default = "default_cruise")]
    pub cruise_speed: f32,
    /// A flight times out after this many times its straight-line time at cruise speed.
    #[serde(default = "default_timeout")]
    pub timeout_factor: f32,
    /// A flight has reached its goal within this horizontal distance (m).
    #[serde(default = "default_reach")]
    pub reach_radius: f32,
    /// Minimum clearance (bounding boxes, m) of start and goal points from obstacles.
    #[serde(default = "default_clearance")]
    pub start_clearance: f32,
    /// Explicit routes; when present, flight `i` flies `routes[i % len]` in world instance `i`.
    #[serde(default)]
    pub routes: Vec<RouteSpec>,
    /// How the planner's choice moves the drone vertically ([`AltitudeMode`]). The paper does not say;
    /// a file without the key means `ceiling`, the behaviour before the key existed.
    #[serde(default)]
    pub altitude_mode: AltitudeMode,
    /// Whether tree crowns (obstacles of kind `tree`) collide. Trunks always do. In AirSim only trunks
    /// do (AirSim issue #1026); the paper does not say. A file without the key means `true`.
    #[serde(default = "yes")]
    pub canopy: bool,
    /// Route altitude range `[min, max]` (m) on every map, instead of each world file's own range.
    /// The paper does not state its flight altitude.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "simrun_world::strict::exactly_opt")]
    pub altitude: Option<[f32; 2]>,
}

/// How the chosen section's direction is flown vertically.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AltitudeMode {
    /// The section sets only the horizontal direction; the route's altitude is held (AirSim's
    /// `moveByVelocityZ` pattern).
    Hold,
    /// A 3D direction under a geofence `Settings::altitude_band` above the route's altitude, with no
    /// floor (the behaviour before the setting existed).
    #[default]
    Ceiling,
    /// A 3D direction with no ceiling; the ground is the floor.
    Free,
}

impl AltitudeMode {
    pub fn name(self) -> &'static str {
        match self {
            AltitudeMode::Hold => "hold",
            AltitudeMode::Ceiling => "ceiling",
            AltitudeMode::Free => "free",
        }
    }
}

impl std::str::FromStr for AltitudeMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "hold" => Ok(AltitudeMode::Hold),
            "ceiling" => Ok(AltitudeMode::Ceiling),
            "free" => Ok(AltitudeMode::Free),
            _ => Err(format!(
                "unknown altitude mode `{s}` (known: hold, ceiling, free)"
            )),
        }
    }
}

fn yes() -> bool {
    true
}

fn default_seed() -> u64 {
    2023
}
fn all_maps() -> Vec<String> {
    MAPS.iter().map(|s| s.to_string()).collect()
}
fn default_distance() -> [f32; 2] {
    [40.0, 150.0]
}
fn default_cruise() -> f32 {
    5.0
}
fn default_timeout() -> f32 {
    3.0
}
fn default_reach() -> f32 {
    2.0
}
fn default_clearance() -> f32 {
    3.0
}

/// The maps, in the paper's order: simrun's one list, derived from the embedded world files.
pub use simrun_maps::MAPS;

/// A route fixed by a scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteSpec {
    #[serde(deserialize_with = "simrun_world::strict::exactly")]
    pub start: [f32; 3],
    #[serde(deserialize_with = "simrun_world::strict::exactly")]
    pub goal: [f32; 3],
}

/// Everything that defines one flight, before any method flies it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Route {
    pub index: usize,
    pub world_seed: u64,
    #[serde(deserialize_with = "simrun_world::strict::exactly")]
    pub start: [f32; 3],
    #[serde(deserialize_with = "simrun_world::strict::exactly")]
    pub goal: [f32; 3],
    /// Assigned altitude (m): start and goal height.
    pub altitude: f32,
    /// Straight-line distance (m).
    pub distance: f32,
    /// Time limit (s).
    pub timeout: f32,
}

/// A problem with a suite file.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    #[error("{path}: cannot read suite file: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: malformed suite file: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error(
        "map `{map}`, flight {index}: no free start/goal pair found after {tries} tries (world too dense for the suite's distances?)"
    )]
    NoRoute {
        map: String,
        index: usize,
        tries: usize,
    },
}

impl Suite {
    /// The paper's setup: 400 flights per map, random direction, 40-150 m, with the settings the paper
    /// leaves open as the calibration study chose them (`results/study.md`: the closest of 24
    /// configurations to the paper's depth-camera rows): `free` altitude, no canopy, routes at 2-4 m.
    pub fn paper() -> Self {
        Suite {
            name: "paper".into(),
            seed: default_seed(),
            flights: 400,
            maps: all_maps(),
            distance: default_distance(),
            cruise_speed: default_cruise(),
            timeout_factor: default_timeout(),
            reach_radius: default_reach(),
            start_clearance: default_clearance(),
            routes: vec![],
            altitude_mode: AltitudeMode::Free,
            canopy: false,
            altitude: Some([2.0, 4.0]),
        }
    }

    pub fn load(path: &Path) -> Result<Self, SuiteError> {
        let text = std::fs::read_to_string(path).map_err(|source| SuiteError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, path: &str) -> Result<Self, SuiteError> {
        let s: Suite = toml::from_str(text).map_err(|e| SuiteError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
        s.validate().map_err(|message| SuiteError::Invalid {
            path: path.into(),
            message,
        })?;
        Ok(s)
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.flights == 0 {
            return Err(
                "flights must be at least 1 (a run of no flights would write an empty result)"
                    .into(),
            );
        }
        if self.flights > MAX_FLIGHTS {
            return Err(format!(
                "flights {} exceeds the limit of {MAX_FLIGHTS} per map (split a larger run by seed)",
                self.flights
            ));
        }
        // A result file holds the suite, and JSON has no NaN or infinity: such a file could not be
        // read back.
        if !(self.start_clearance.is_finite() && self.start_clearance >= 0.0) {
            return Err(format!(
                "start_clearance must be a finite number >= 0, got {}",
                self.start_clearance
            ));
        }
        for (i, r) in self.routes.iter().enumerate() {
            if r.start.iter().chain(&r.goal).any(|v| !v.is_finite()) {
                return Err(format!(
                    "route {i} has a non-finite coordinate (start {:?}, goal {:?})",
                    r.start, r.goal
                ));
            }
        }
        let [lo, hi] = self.distance;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
            return Err(format!(
                "distance must be [min, max] with 0 < min <= max, got [{lo}, {hi}]"
            ));
        }
        for (k, v) in [
            ("cruise_speed", self.cruise_speed),
            ("timeout_factor", self.timeout_factor),
            ("reach_radius", self.reach_radius),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{k} must be positive, got {v}"));
            }
        }
        if self.cruise_speed > 10.0 {
            return Err(format!(
                "cruise_speed {} exceeds the controller's 10 m/s limit",
                self.cruise_speed
            ));
        }
        let top = simrun_world::limits::MAX_ALTITUDE;
        if let Some([lo, hi]) = self.altitude
            && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo && hi <= top)
        {
            return Err(format!(
                "altitude must be [min, max] with 0 < min <= max <= {top} m, got [{lo}, {hi}]"
            ));
        }
        // Map names are not checked here: a suite may name worlds of a `--worlds` directory, and the
        // run checks each name when it loads the world.
        Ok(())
    }
}

/// SplitMix64 step: a well-mixed 64-bit function.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Seed of stream `stream` of flight `index` of `map` in a suite with `seed`.
pub fn flight_seed(seed: u64, map: &str, index: usize, stream: &str) -> u64 {
    use simrun_hash::fnv1a64;
    splitmix64(
        splitmix64(splitmix64(seed ^ fnv1a64(map.as_bytes())) ^ index as u64)
            ^ fnv1a64(stream.as_bytes()),
    )
}

/// Deterministic uniform numbers from a 64-bit state (SplitMix64): avoids depending on a crate's
/// sampling algorithm for what defines a flight.
struct Draw(u64);

impl Draw {
    fn unit(&mut self) -> f32 {
        self.0 = splitmix64(self.0);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// The world seed of flight `index` (each flight gets its own world instance).
pub fn world_seed(suite: &Suite, map: &str, index: usize) -> u64 {
    flight_seed(suite.seed, map, index, "world")
}

/// Start, goal and altitude of flight `index` in `world` (generated with [`world_seed`]).
pub fn route(suite: &Suite, map: &str, index: usize, world: &World) -> Result<Route, SuiteError> {
    let mut d = Draw(flight_seed(suite.seed, map, index, "route"));
    let [lo, hi] = suite
        .altitude
        .unwrap_or([world.min_altitude, world.max_altitude]);
    let alt = d.range(lo, hi);
    let finish = |start: Vec3, goal: Vec3| {
        let distance = start.distance(goal);
        Route {
            index,
            world_seed: world.seed,
            start: start.to_array(),
            goal: goal.to_array(),
            altitude: alt,
            distance,
            timeout: suite.timeout_factor * distance / suite.cruise_speed,
        }
    };
    if !suite.routes.is_empty() {
        let r = &suite.routes[index % suite.routes.len()];
        return Ok(finish(Vec3::from_array(r.start), Vec3::from_array(r.goal)));
    }
    let h = world.half_extent - 5.0;
    let clear = suite.start_clearance;
    const TRIES: usize = 10_000;
    for _ in 0..TRIES {
        let s = Vec2::new(d.range(-h, h), d.range(-h, h)).extend(alt);
        let dir = d.range(0.0, std::f32::consts::TAU);
        let dist = d.range(suite.distance[0], suite.distance[1]);
        let g = s + Vec3::new(dir.cos(), dir.sin(), 0.0) * dist;
        if g.x.abs() > h || g.y.abs() > h {
            continue;
        }
        if world.aabb_clearance(s) < clear || world.aabb_clearance(g) < clear {
            continue;
        }
        return Ok(finish(s, g));
    }
    Err(SuiteError::NoRoute {
        map: map.into(),
        index,
        tries: TRIES,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `[min, max]` or a coordinate with extra values is an error naming the file, never
    /// truncated.
    #[test]
    fn a_list_longer_than_its_field_is_an_error() {
        let ci = include_str!("../../../scenarios/ci.toml");
        let long = ci.replace("distance = [40.0, 150.0]", "distance = [40.0, 150.0, 7.0]");
        assert_ne!(long, ci);
        let e = Suite::parse(&long, "long.toml").unwrap_err().to_string();
        assert!(
            e.contains("long.toml") && e.contains("exactly 2 values, got 3"),
            "{e}"
        );
        let route =
            format!("{ci}\n[[routes]]\nstart = [0.0, 0.0, 3.0, 1.0]\ngoal = [50.0, 0.0, 3.0]\n");
        let e = Suite::parse(&route, "r.toml").unwrap_err().to_string();
        assert!(e.contains("exactly 3 values, got 4"), "{e}");
    }

    #[test]
    fn seeds_differ_by_map_index_and_stream() {
        let a = flight_seed(1, "city", 0, "world");
        assert_ne!(a, flight_seed(1, "city", 1, "world"));
        assert_ne!(a, flight_seed(1, "blocks", 0, "world"));
        assert_ne!(a, flight_seed(1, "city", 0, "route"));
        assert_ne!(a, flight_seed(2, "city", 0, "world"));
        assert_eq!(a, flight_seed(1, "city", 0, "world"));
    }

    #[test]
    fn the_committed_suite_files_are_the_built_in_paper_suite_and_its_ci_twin() {
        let paper =
            Suite::parse(include_str!("../../../scenarios/paper.toml"), "paper.toml").unwrap();
        assert_eq!(paper, Suite::paper());
        // The gate flies the same configuration on other flights.
        let ci = Suite::parse(include_str!("../../../scenarios/ci.toml"), "ci.toml").unwrap();
        assert_eq!(
            Suite {
                name: "paper".into(),
                seed: 2023,
                flights: 400,
                ..ci
            },
            Suite::paper()
        );
    }

    #[test]
    fn suite_files_are_strict() {
        let ok = "name = \"x\"\nflights = 3\n";
        let s = Suite::parse(ok, "x.toml").unwrap();
        assert_eq!(s.distance, [40.0, 150.0]);
        let e = Suite::parse("name = \"x\"\nflights = 3\nflihgts = 4\n", "x.toml").unwrap_err();
        assert!(e.to_string().contains("x.toml"), "{e}");
        // Map names are the run's to check (a suite may name worlds of a --worlds directory).
        let s = Suite::parse("name = \"x\"\nflights = 3\nmaps = [\"mars\"]\n", "x.toml").unwrap();
        assert_eq!(s.maps, ["mars"]);
        // Route altitudes are bounded where they are parsed.
        let e = Suite::parse(
            "name = \"x\"\nflights = 3\naltitude = [2.0, 1e30]\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("<= 500 m"), "{e}");
        // Numbers a result file could not hold, and counts a run could not allocate, name the file.
        for (line, want) in [
            (
                "start_clearance = nan",
                "start_clearance must be a finite number",
            ),
            ("flights = 1000000000000", "exceeds the limit of 1000000"),
            ("flights = 0", "flights must be at least 1"),
            (
                "[[routes]]\nstart = [0.0, 0.0, 3.0]\ngoal = [inf, 0.0, 3.0]",
                "route 0 has a non-finite coordinate",
            ),
        ] {
            let text = format!("name = \"x\"\nflights = 3\n{line}\n")
                .replace("flights = 3\nflights", "flights");
            let e = Suite::parse(&text, "x.toml").unwrap_err().to_string();
            assert!(e.contains("x.toml") && e.contains(want), "{line}: {e}");
        }
    }
}
