//! The method registry: every depth method is declared here, once, with what the rest of simrun needs
//! to know about it (its command-line name and usage, whether it needs colour or weights, its modelled
//! latency, its column in the paper's Table 6 and the paper's rates there, whether the regression gate
//! covers it). [`crate::by_name`], [`crate::factory`], [`crate::modelled_latency_ms`],
//! [`crate::is_learned`], the error listing known methods, the Table 6 tables and the gate's default
//! methods all read it: adding a method is one entry here plus its implementation.

use simrun_nets::ModelKind;

use crate::BeyondRange;

/// How a method is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Build {
    /// A ground-truth depth camera with a range and a reading beyond it.
    Camera { range: f32, beyond: BeyondRange },
    /// A trained network from a weights file.
    Learned(ModelKind),
    /// The ladder of known-bad depth: `name` alone, or `name:KEY=VALUE,...` (see [`crate::ladder`]).
    Ladder,
    /// The metric ladder: `depth255:KEY=VALUE,...`, the ideal camera degraded in metres.
    MetricLadder,
    /// A model exported to ONNX: `onnx:MODEL.onnx` with its sidecar `MODEL.toml` (see [`crate::onnx`]).
    Onnx,
    /// A uniform image (`constant`).
    Constant,
    /// Ignores the image and flies at the goal (`straight`).
    Straight,
}

/// The paper's maps and their titles, in the order of its tables: the order of a [`Table6`]'s
/// `paper` rates. (simrun's own map list is `simrun_maps::MAPS`; a test of `simrun-report` checks
/// that it holds each of these.)
pub const PAPER_MAPS: [(&str, &str); 4] = [
    ("blocks", "Blocks"),
    ("city", "City"),
    ("coastline", "Coastline"),
    ("neighborhood", "Neighborhood"),
];

/// A method's column in the paper's Table 6.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table6 {
    /// The column header.
    pub header: &'static str,
    /// The paper's collision rates (%) on [`PAPER_MAPS`], in order; `None` for a column
    /// the paper does not have (shown as an extra column when its runs exist).
    pub paper: Option<[f64; 4]>,
}

/// Everything simrun knows about a method besides its implementation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MethodInfo {
    /// The `--method` name (for the ladder, the family's name).
    pub name: &'static str,
    /// How the name is written on the command line (the ladder's parameters).
    pub usage: &'static str,
    pub build: Build,
    /// Whether the method reads the frame's colour.
    pub needs_rgb: bool,
    /// The default latency (ms of simulated time between a frame and its command). Depth cameras: 0.
    /// Learned methods: the per-frame CPU time of the network at 128x128, ngf 16, plus its Farnebäck
    /// flow where it uses one, measured with `cargo bench -p simrun-nets --bench inference` on the
    /// 2-core development machine (one thread, batch 1, burn): pix2pix 7.7 ms, pix2pix-flow 7.7 +
    /// 2.3, cyclegan 19.3 (at ngf 8, the width of its committed weights), ours 9.4 + 2.3; rounded up
    /// for the resizing around the network. Constants, so that outcomes never depend on the machine's
    /// speed; an experiment setting, not a measurement of today's code (`--latency-ms` overrides it).
    pub latency_ms: f32,
    /// The paper's inference time of the method (ms) on its three devices, in [`Device`] order, for
    /// `--latency-profile`: its Table 3 (AirSim, 256x256), as `simrun_nets::zoo` holds it; 0 for the
    /// depth cameras and the ladder (a sensor's reading, no inference); `None` where the paper has no
    /// time (an ONNX model). Of the two tables the paper's text prints, Table 3 is the one with the
    /// smaller times (the KITTI table's input has four times the pixels) and the one whose ratios
    /// its text quotes (Kuznietsov et al. over ours: 2.95, 2.70, 2.67).
    pub paper_ms: Option<[f32; 3]>,
    pub table6: Option<Table6>,
    /// Whether `simrun gate` covers it by default.
    pub gated: bool,
}

/// The devices the paper times its networks on (its inference-time table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Device {
    /// NVIDIA Jetson Nano.
    Nano,
    /// NVIDIA Jetson Xavier NX.
    Xavier,
    /// NVIDIA GeForce RTX 2070 SUPER.
    Rtx2070,
}

impl Device {
    pub const ALL: [Device; 3] = [Device::Nano, Device::Xavier, Device::Rtx2070];

    pub fn name(self) -> &'static str {
        match self {
            Device::Nano => "nano",
            Device::Xavier => "xavier",
            Device::Rtx2070 => "rtx2070",
        }
    }

    pub fn parse(s: &str) -> Result<Device, String> {
        Device::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| format!("unknown latency profile `{s}`: use nano, xavier or rtx2070"))
    }
}

impl std::str::FromStr for Device {
    type Err = String;
    fn from_str(s: &str) -> Result<Device, String> {
        Device::parse(s)
    }
}

/// Method `name`'s inference time on `device` in the paper (ms): what `--latency-profile` flies
/// with. An error for a method the paper does not time.
pub fn paper_latency_ms(name: &str, device: Device) -> Result<f32, String> {
    let m = info(name).ok_or_else(|| format!("unknown method `{name}`"))?;
    let t = m.paper_ms.ok_or_else(|| {
        format!("the paper has no inference time for `{name}`; give --latency-ms instead of --latency-profile")
    })?;
    Ok(t[device as usize])
}

const fn camera(
    name: &'static str,
    range: f32,
    beyond: BeyondRange,
    table6: Option<Table6>,
) -> MethodInfo {
    MethodInfo {
        name,
        usage: name,
        build: Build::Camera { range, beyond },
        needs_rgb: false,
        latency_ms: 0.0,
        paper_ms: Some([0.0; 3]),
        table6,
        gated: true,
    }
}

/// The paper's Table 3 times of a learned method (`simrun_nets::zoo`, which also prints them beside
/// ours in `results/table3.md`), for `--latency-profile`.
const fn table3_ms(kind: ModelKind) -> [f32; 3] {
    let t = simrun_nets::zoo::Network::of_kind(kind).paper_table3();
    [t[0] as f32, t[1] as f32, t[2] as f32]
}

const fn learned(
    kind: ModelKind,
    name: &'static str,
    latency_ms: f32,
    header: &'static str,
    paper: [f64; 4],
) -> MethodInfo {
    MethodInfo {
        name,
        usage: name,
        build: Build::Learned(kind),
        needs_rgb: true,
        latency_ms,
        paper_ms: Some(table3_ms(kind)),
        table6: Some(Table6 {
            header,
            paper: Some(paper),
        }),
        gated: false,
    }
}

/// Every method, in the order of Table 6's columns (the paper's first, then the extra ones).
pub const METHODS: &[MethodInfo] = &[
    camera(
        "depth10",
        10.0,
        BeyondRange::Zero,
        Some(Table6 {
            header: "10 m",
            paper: Some([58.75, 73.5, 70.5, 82.0]),
        }),
    ),
    camera(
        "depth255",
        255.0,
        BeyondRange::Clamp,
        Some(Table6 {
            header: "255 m",
            paper: Some([7.0, 26.0, 0.25, 7.0]),
        }),
    ),
    learned(
        ModelKind::Pix2pix,
        "pix2pix",
        8.0,
        "Shimada [33] (pix2pix)",
        [17.5, 34.75, 1.5, 2.5],
    ),
    learned(
        ModelKind::Pix2pixFlow,
        "pix2pix-flow",
        10.0,
        "Shimada [34] (pix2pix-flow)",
        [14.5, 34.0, 1.25, 1.0],
    ),
    learned(
        ModelKind::Cyclegan,
        "cyclegan",
        20.0,
        "CycleGAN [46]",
        [15.0, 36.5, 1.5, 5.5],
    ),
    learned(
        ModelKind::Ours,
        "ours",
        12.0,
        "Ours",
        [5.5, 26.5, 0.0, 0.25],
    ),
    camera(
        "depth10-clamp",
        10.0,
        BeyondRange::Clamp,
        Some(Table6 {
            header: "10 m, clamped (extra)",
            paper: None,
        }),
    ),
    MethodInfo {
        name: "depth255-rel",
        usage: "depth255-rel[:noise=S,blur=R,scale=K,lowres=N,holes=F,cell=C]",
        build: Build::Ladder,
        needs_rgb: false,
        latency_ms: 0.0,
        paper_ms: Some([0.0; 3]),
        table6: Some(Table6 {
            header: "255 m, relative 0-255 (extra)",
            paper: None,
        }),
        gated: false,
    },
    MethodInfo {
        name: "depth255",
        usage: "depth255:noise=S,blur=R,scale=K,lowres=N,holes=F,cell=C",
        build: Build::MetricLadder,
        needs_rgb: false,
        latency_ms: 0.0,
        paper_ms: Some([0.0; 3]),
        table6: None,
        gated: false,
    },
    MethodInfo {
        name: "constant",
        usage: "constant",
        build: Build::Constant,
        needs_rgb: false,
        latency_ms: 0.0,
        paper_ms: Some([0.0; 3]),
        table6: None,
        gated: false,
    },
    MethodInfo {
        name: "straight",
        usage: "straight",
        build: Build::Straight,
        needs_rgb: false,
        latency_ms: 0.0,
        paper_ms: Some([0.0; 3]),
        table6: None,
        gated: false,
    },
    // Its latency is measured when the model loads (the median inference time), not modelled.
    MethodInfo {
        name: "onnx",
        usage: "onnx:MODEL.onnx",
        build: Build::Onnx,
        needs_rgb: true,
        latency_ms: 0.0,
        paper_ms: None,
        table6: None,
        gated: false,
    },
];

/// The registry entry of a method name (a ladder spec `depth255-rel:...`, a metric ladder spec
/// `depth255:...` and an ONNX model `onnx:MODEL.onnx` are their family's entry).
pub fn info(name: &str) -> Option<&'static MethodInfo> {
    METHODS.iter().find(|m| {
        (m.name == name && m.build != Build::MetricLadder)
            || (matches!(m.build, Build::Ladder | Build::Onnx | Build::MetricLadder)
                && name
                    .strip_prefix(m.name)
                    .is_some_and(|rest| rest.starts_with(':')))
    })
}

/// How every method is written on the command line.
pub fn usages() -> Vec<&'static str> {
    METHODS.iter().map(|m| m.usage).collect()
}

/// The methods `simrun gate` covers unless told otherwise.
pub fn gated() -> Vec<&'static str> {
    METHODS.iter().filter(|m| m.gated).map(|m| m.name).collect()
}

/// Table 6's columns: `(method, column)`, the paper's first.
pub fn table6_columns() -> Vec<(&'static str, Table6)> {
    let cols = METHODS.iter().filter_map(|m| m.table6.map(|t| (m.name, t)));
    let (paper, extra): (Vec<_>, Vec<_>) = cols.partition(|(_, t)| t.paper.is_some());
    paper.into_iter().chain(extra).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// Every registry entry is seen by every consumer in this crate: it builds under its own name
    /// (learned ones from the committed weights), reports the declared colour need, latency and
    /// kind, and is listed when an unknown name is refused.
    #[test]
    fn every_registered_method_builds_and_every_consumer_sees_it() {
        let refused = crate::by_name("no-such-method").err().unwrap().to_string();
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
        for m in METHODS {
            let weights = root.join(format!("results/models/{}.bin", m.name));
            let learned = matches!(m.build, Build::Learned(_));
            // An ONNX entry is built from a committed test model.
            let spec = match m.build {
                Build::Onnx => format!("onnx:{}", root.join("tests/onnx/mono_unet.onnx").display()),
                Build::MetricLadder => "depth255:noise=0.5".to_string(),
                _ => m.name.to_string(),
            };
            let (factory, model) =
                crate::factory(&spec, learned.then_some(weights.as_path())).unwrap();
            assert_eq!(
                model.is_some(),
                learned || m.build == Build::Onnx,
                "{}",
                m.name
            );
            let method = factory().unwrap();
            assert_eq!(method.name(), spec);
            assert_eq!(method.needs_rgb(), m.needs_rgb, "{}", m.name);
            assert_eq!(
                method.flies_straight(),
                m.build == Build::Straight,
                "{}",
                m.name
            );
            assert_eq!(crate::is_learned(&spec), learned, "{}", m.name);
            assert_eq!(
                crate::modelled_latency_ms(&spec),
                m.latency_ms,
                "{}",
                m.name
            );
            assert_eq!(info(&spec), Some(m));
            assert!(
                refused.contains(m.usage),
                "{} missing from: {refused}",
                m.name
            );
            if let Build::Camera { range, .. } = m.build {
                assert_eq!(method.range(), Some(range));
            }
        }
        // A ladder spec is its family's entry; a near miss is no method.
        assert_eq!(
            info("depth255-rel:noise=1").map(|m| m.name),
            Some("depth255-rel")
        );
        assert!(info("depth255-relx").is_none());
        // The paper's six Table 6 columns come first, the extra ones after.
        let cols = table6_columns();
        assert_eq!(cols.iter().filter(|(_, t)| t.paper.is_some()).count(), 6);
        assert!(cols.iter().take(6).all(|(_, t)| t.paper.is_some()));
        assert_eq!(gated(), ["depth10", "depth255", "depth10-clamp"]);
    }
}
