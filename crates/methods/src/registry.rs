//! The method registry: every depth method is declared here, once, with its constructor and what
//! the rest of simrun needs to know about it (its command-line name and usage, whether it needs
//! colour or weights, its modelled latency, its column in Table 6, whether the regression gate
//! covers it). [`crate::factory`], [`crate::modelled_latency_ms`], [`crate::is_learned`], the error
//! listing known methods, the Table 6 tables and the gate's default methods all read it: adding a
//! method is one entry here plus the file that implements it and its constructor. The paper's
//! numbers for a method are in `simrun_paper`, found by the method's name.

use std::sync::Arc;

use simrun_nets::ModelKind;

use crate::{
    BatchConstructor, BeyondRange, Constructor, Factory, Instance, MethodError, ModelFile, Setup,
};

/// How a name selects an entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Params {
    /// Exactly `name`.
    None,
    /// `name`, or `name:PARAMS`.
    Optional,
    /// Only `name:PARAMS` (the bare name is another entry, or nothing).
    Required,
}

/// Where `--latency-profile` finds a method's inference time on the paper's devices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperTime {
    /// A sensor's reading or a synthetic image: no inference, 0 ms.
    Zero,
    /// The paper's Table 3 row of this network.
    Table3(ModelKind),
    /// The paper has no time for it.
    Unknown,
}

/// Everything simrun knows about a method besides its implementation.
#[derive(Clone, Copy, Debug)]
pub struct MethodInfo {
    /// The `--method` name (for the ladder, the family's name).
    pub name: &'static str,
    /// How the name is written on the command line (the ladder's parameters).
    pub usage: &'static str,
    pub params: Params,
    /// Its constructor.
    pub make: Constructor,
    /// Its batched constructor, if it runs batched (`--batch`).
    pub batched: Option<BatchConstructor>,
    /// The network of a learned method (it needs a weights file).
    pub model: Option<ModelKind>,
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
    /// Where the method's inference time on the paper's three devices is, for `--latency-profile`:
    /// the paper's Table 3 (AirSim, 256x256) for a learned method. Of the two tables the paper's
    /// text prints, Table 3 is the one with the smaller times (the KITTI table's input has four
    /// times the pixels) and the one whose ratios its text quotes (Kuznietsov et al. over ours:
    /// 2.95, 2.70, 2.67).
    pub paper_time: PaperTime,
    /// Its column header in Table 6 (the paper's rates, where it has them, are
    /// `simrun_paper::table6(name)`).
    pub table6: Option<&'static str>,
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
    match m.paper_time {
        PaperTime::Zero => Ok(0.0),
        PaperTime::Table3(kind) => {
            Ok(simrun_nets::zoo::Network::of_kind(kind).paper_table3()[device as usize] as f32)
        }
        PaperTime::Unknown => Err(format!(
            "the paper has no inference time for `{name}`; give --latency-ms instead of --latency-profile"
        )),
    }
}

/// A constructor's factory for a method that loads nothing: `make` is checked once on the spec
/// (so a bad spec fails before any flight), then called per flight.
fn per_flight(
    spec: &str,
    setup: &Setup<'_>,
    make: Instance,
) -> Result<(Factory, Option<ModelFile>), MethodError> {
    let units = setup.units;
    make(spec, units)?;
    let spec = spec.to_string();
    Ok((Arc::new(move || make(&spec, units)), None))
}

/// An entry of a method that loads nothing and needs no colour.
const fn synthetic(
    name: &'static str,
    usage: &'static str,
    params: Params,
    make: Constructor,
    table6: Option<&'static str>,
    gated: bool,
) -> MethodInfo {
    MethodInfo {
        name,
        usage,
        params,
        make,
        batched: None,
        model: None,
        needs_rgb: false,
        latency_ms: 0.0,
        paper_time: PaperTime::Zero,
        table6,
        gated,
    }
}

const fn learned(
    kind: ModelKind,
    name: &'static str,
    latency_ms: f32,
    header: &'static str,
) -> MethodInfo {
    MethodInfo {
        name,
        usage: name,
        params: Params::None,
        make: crate::learned::construct,
        batched: Some(crate::learned::construct_batched),
        model: Some(kind),
        needs_rgb: true,
        latency_ms,
        paper_time: PaperTime::Table3(kind),
        table6: Some(header),
        gated: false,
    }
}

/// A depth camera's constructor: its range in metres and whether it reads 0 beyond it
/// ([`BeyondRange::Zero`]) or clamps ([`BeyondRange::Clamp`]).
fn camera<const RANGE_M: u32, const ZERO_BEYOND: bool>(
    spec: &str,
    s: &Setup<'_>,
) -> Result<(Factory, Option<ModelFile>), MethodError> {
    per_flight(spec, s, |n, _| {
        let beyond = if ZERO_BEYOND {
            BeyondRange::Zero
        } else {
            BeyondRange::Clamp
        };
        Ok(Box::new(crate::DepthCamera::new(n, RANGE_M as f32, beyond)))
    })
}
fn constant(spec: &str, s: &Setup<'_>) -> Result<(Factory, Option<ModelFile>), MethodError> {
    per_flight(spec, s, |_, _| {
        Ok(Box::new(crate::ladder::Floor::constant()))
    })
}
fn straight(spec: &str, s: &Setup<'_>) -> Result<(Factory, Option<ModelFile>), MethodError> {
    per_flight(spec, s, |_, _| {
        Ok(Box::new(crate::ladder::Floor::straight()))
    })
}
fn ladder(spec: &str, s: &Setup<'_>) -> Result<(Factory, Option<ModelFile>), MethodError> {
    per_flight(spec, s, crate::ladder::relative)
}
fn metric_ladder(spec: &str, s: &Setup<'_>) -> Result<(Factory, Option<ModelFile>), MethodError> {
    per_flight(spec, s, crate::ladder::metric)
}

/// Every method, in the order of Table 6's columns (the paper's first, then the extra ones).
pub const METHODS: &[MethodInfo] = &[
    synthetic(
        "depth10",
        "depth10",
        Params::None,
        camera::<10, true>,
        Some("10 m"),
        true,
    ),
    synthetic(
        "depth255",
        "depth255",
        Params::None,
        camera::<255, false>,
        Some("255 m"),
        true,
    ),
    learned(ModelKind::Pix2pix, "pix2pix", 8.0, "Shimada [33] (pix2pix)"),
    learned(
        ModelKind::Pix2pixFlow,
        "pix2pix-flow",
        10.0,
        "Shimada [34] (pix2pix-flow)",
    ),
    learned(ModelKind::Cyclegan, "cyclegan", 20.0, "CycleGAN [46]"),
    learned(ModelKind::Ours, "ours", 12.0, "Ours"),
    synthetic(
        "depth10-clamp",
        "depth10-clamp",
        Params::None,
        camera::<10, false>,
        Some("10 m, clamped (extra)"),
        true,
    ),
    synthetic(
        "depth255-rel",
        "depth255-rel[:noise=S,blur=R,scale=K,lowres=N,holes=F,cell=C,lag=T,erase=D,erase_frac=F,erase_fill=far|behind,fatten=R,thin=R,pnoise=S,hold=K|ar=RHO]",
        Params::Optional,
        ladder,
        Some("255 m, relative 0-255 (extra)"),
        false,
    ),
    synthetic(
        "depth255",
        "depth255:noise=S,blur=R,scale=K,lowres=N,holes=F,cell=C,lag=T,erase=D,erase_frac=F,erase_fill=far|behind,fatten=R,thin=R,pnoise=S,hold=K|ar=RHO",
        Params::Required,
        metric_ladder,
        None,
        false,
    ),
    synthetic("constant", "constant", Params::None, constant, None, false),
    synthetic("straight", "straight", Params::None, straight, None, false),
    // Its latency is measured when the model loads (the median inference time), not modelled.
    MethodInfo {
        name: "onnx",
        usage: "onnx:MODEL.onnx",
        params: Params::Required,
        make: crate::onnx::construct,
        batched: Some(crate::onnx::construct_batched),
        model: None,
        needs_rgb: true,
        latency_ms: 0.0,
        paper_time: PaperTime::Unknown,
        table6: None,
        gated: false,
    },
];

/// The registry entry of a method spec: a name, or a family's `name:PARAMS` (a ladder spec
/// `depth255-rel:...`, a metric ladder spec `depth255:...`, an ONNX model `onnx:MODEL.onnx`).
pub fn info(spec: &str) -> Option<&'static MethodInfo> {
    METHODS.iter().find(|m| match spec.strip_prefix(m.name) {
        Some("") => m.params != Params::Required,
        Some(rest) => m.params != Params::None && rest.starts_with(':'),
        None => false,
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

/// A method's column in Table 6: its header, and the paper's collision rates (%) on
/// `simrun_paper::MAPS` where the paper has the column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table6 {
    pub header: &'static str,
    pub paper: Option<[f64; 4]>,
}

/// Table 6's columns: `(method, column)`, the paper's first.
pub fn table6_columns() -> Vec<(&'static str, Table6)> {
    let cols = METHODS.iter().filter_map(|m| {
        m.table6.map(|header| {
            let paper = simrun_paper::table6(m.name);
            (m.name, Table6 { header, paper })
        })
    });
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
        let refused = crate::factory("no-such-method", None)
            .err()
            .unwrap()
            .to_string();
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
        for m in METHODS {
            let weights = root.join(format!("results/models/{}.bin", m.name));
            let learned = m.model.is_some();
            // An ONNX entry is built from a committed test model; a family needing parameters
            // from one of its specs.
            let onnx = m.name == "onnx";
            if onnx && cfg!(not(feature = "onnx")) {
                // Built without tract: the entry is known, and constructing it says how to build it.
                let e = crate::factory("onnx:m.onnx", None)
                    .err()
                    .unwrap()
                    .to_string();
                assert!(e.contains("--features onnx"), "{e}");
                continue;
            }
            let spec = match m.params {
                Params::Required if onnx => {
                    format!("onnx:{}", root.join("tests/onnx/mono_unet.onnx").display())
                }
                Params::Required => format!("{}:noise=0.5", m.name),
                _ => m.name.to_string(),
            };
            let (factory, model) =
                crate::factory(&spec, learned.then_some(weights.as_path())).unwrap();
            assert_eq!(model.is_some(), learned || onnx, "{}", m.name);
            let method = factory().unwrap();
            assert_eq!(method.name(), spec);
            assert_eq!(method.needs_rgb(), m.needs_rgb, "{}", m.name);
            assert_eq!(method.flies_straight(), m.name == "straight", "{}", m.name);
            assert_eq!(crate::is_learned(&spec), learned, "{}", m.name);
            assert_eq!(
                crate::modelled_latency_ms(&spec),
                m.latency_ms,
                "{}",
                m.name
            );
            assert!(
                info(&spec).is_some_and(|i| (i.name, i.params) == (m.name, m.params)),
                "{spec}"
            );
            assert!(
                refused.contains(m.usage),
                "{} missing from: {refused}",
                m.name
            );
            let camera_range = match m.name {
                "depth10" | "depth10-clamp" => Some(10.0),
                "depth255" => Some(255.0),
                _ => None,
            };
            if let Some(range) = camera_range {
                assert_eq!(method.range(), Some(range), "{spec}");
            }
            // Its time on the paper's devices is Table 3's for a learned method.
            let nano = paper_latency_ms(&spec, Device::Nano);
            match m.model {
                Some(kind) => assert_eq!(
                    nano.unwrap(),
                    simrun_nets::zoo::Network::of_kind(kind).paper_table3()[0] as f32
                ),
                None if onnx => assert!(nano.is_err()),
                None => assert_eq!(nano, Ok(0.0)),
            }
        }
        // A ladder spec is its family's entry; a near miss is no method.
        assert_eq!(
            info("depth255-rel:noise=1").map(|m| m.name),
            Some("depth255-rel")
        );
        assert!(info("depth255-relx").is_none());
        assert_eq!(info("depth255").map(|m| m.params), Some(Params::None));
        assert_eq!(
            info("depth255:noise=1").map(|m| m.params),
            Some(Params::Required)
        );
        assert!(info("onnx").is_none() && info("constant:x").is_none());
        // The paper's six Table 6 columns come first, the extra ones after.
        let cols = table6_columns();
        assert_eq!(cols.iter().filter(|(_, t)| t.paper.is_some()).count(), 6);
        assert!(cols.iter().take(6).all(|(_, t)| t.paper.is_some()));
        assert_eq!(gated(), ["depth10", "depth255", "depth10-clamp"]);
    }
}
