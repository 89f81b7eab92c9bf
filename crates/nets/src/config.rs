//! What a network is: its kind, input size, widths, ablation switches and the encoding of its depth
//! targets. Stored in every weights file.

use serde::{Deserialize, Serialize};

use crate::NetError;

/// The four learned methods of the paper's comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// Shimada et al. 2021 [33]: the Pix2Pix U-Net generator on RGB alone.
    Pix2pix,
    /// Shimada et al. 2022 [34]: the same generator on RGB with optical-flow pixels embedded on a grid.
    Pix2pixFlow,
    /// CycleGAN [46]: ResNet generators trained unpaired both ways; RGB -> depth is the estimator.
    Cyclegan,
    /// The paper's network: RGB U-Net with an optical-flow attention block (section 2.1).
    Ours,
}

impl ModelKind {
    pub const ALL: [ModelKind; 4] = [
        ModelKind::Pix2pix,
        ModelKind::Pix2pixFlow,
        ModelKind::Cyclegan,
        ModelKind::Ours,
    ];

    /// The `--method` / `--model` name.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Pix2pix => "pix2pix",
            ModelKind::Pix2pixFlow => "pix2pix-flow",
            ModelKind::Cyclegan => "cyclegan",
            ModelKind::Ours => "ours",
        }
    }

    pub fn from_name(name: &str) -> Option<ModelKind> {
        ModelKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether the network's input needs optical flow (and so the previous frame).
    pub fn uses_flow(self) -> bool {
        matches!(self, ModelKind::Pix2pixFlow | ModelKind::Ours)
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The largest depth either target encoding represents (m): the paper's normalisation cap.
pub const DEPTH_MAX_M: f32 = 255.0;

/// The nearest depth the `log` encoding represents (m): nearer truth is encoded as this, and the
/// network's output never decodes below it. Half a metre is well inside the drone's collision
/// radius plus its stopping distance, so nothing the planner needs is lost, and it keeps the log's
/// range (ln 510, about 6.2) from spending the output's resolution on centimetres.
pub const LOG_MIN_M: f32 = 0.5;

/// How depth in metres becomes the network's target, and its output (in `[-1, 1]`) metres again.
/// Training encodes the targets with it, and everything that reads a network's output (inference,
/// evaluation, the closed loop) decodes by the weights file's.
///
/// - `linear` (the paper's, the default): `d` clamped to `[0, 255]` m (NaN reads 255),
///   `t = d / 127.5 - 1`; back, `d = (clamp(t, -1, 1) + 1) * 127.5`. A metre of error weighs the
///   same at 3 m as at 200 m.
/// - `log`: `d` clamped to `[LOG_MIN_M, 255]` m (NaN reads 255),
///   `t = 2 ln(d / LOG_MIN_M) / ln(255 / LOG_MIN_M) - 1`; back,
///   `d = LOG_MIN_M * exp((clamp(t, -1, 1) + 1) / 2 * ln(255 / LOG_MIN_M))`, computed in f64 and
///   clamped to `[LOG_MIN_M, 255]` against rounding. An L1 error in `t` is a relative error in
///   metres, the same at every distance.
///
/// Decoding inverts encoding on the encoding's range (to f32 rounding); depth outside it comes back
/// as the nearer end.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthEncoding {
    #[default]
    Linear,
    Log,
}

impl DepthEncoding {
    pub const ALL: [DepthEncoding; 2] = [DepthEncoding::Linear, DepthEncoding::Log];

    /// The `--encoding` name, as the weights file's header spells it.
    pub fn name(self) -> &'static str {
        match self {
            DepthEncoding::Linear => "linear",
            DepthEncoding::Log => "log",
        }
    }

    /// Whether this is the paper's encoding (the one a header without the field means).
    pub fn is_linear(&self) -> bool {
        *self == DepthEncoding::Linear
    }

    /// The depths (m) the encoding represents: `[0, 255]` or `[LOG_MIN_M, 255]`.
    pub fn range_m(self) -> (f32, f32) {
        match self {
            DepthEncoding::Linear => (0.0, DEPTH_MAX_M),
            DepthEncoding::Log => (LOG_MIN_M, DEPTH_MAX_M),
        }
    }

    /// Depth in metres to the network's target in `[-1, 1]`.
    pub fn encode(self, d: f32) -> f32 {
        let (lo, hi) = self.range_m();
        let d = if d.is_nan() { hi } else { d.clamp(lo, hi) };
        match self {
            DepthEncoding::Linear => d / 127.5 - 1.0,
            DepthEncoding::Log => {
                let u = (d as f64 / LOG_MIN_M as f64).ln() / log_span();
                (2.0 * u - 1.0) as f32
            }
        }
    }

    /// The network's output back to metres, within [`DepthEncoding::range_m`] (NaN stays NaN).
    pub fn decode(self, v: f32) -> f32 {
        match self {
            DepthEncoding::Linear => (v.clamp(-1.0, 1.0) + 1.0) * 127.5,
            DepthEncoding::Log => {
                let u = (v.clamp(-1.0, 1.0) as f64 + 1.0) / 2.0;
                let d = (LOG_MIN_M as f64 * (u * log_span()).exp()) as f32;
                d.clamp(LOG_MIN_M, DEPTH_MAX_M)
            }
        }
    }
}

/// `ln(255 / LOG_MIN_M)`: the log encoding's span.
fn log_span() -> f64 {
    (DEPTH_MAX_M as f64 / LOG_MIN_M as f64).ln()
}

impl std::fmt::Display for DepthEncoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for DepthEncoding {
    type Err = String;
    fn from_str(s: &str) -> Result<DepthEncoding, String> {
        DepthEncoding::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| format!("unknown target encoding `{s}`: linear or log"))
    }
}

/// Everything that fixes a network's shape, its input encoding and its depth targets' encoding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    pub kind: ModelKind,
    /// Side of the square input and output image (a power of two, 16..=512). Camera frames are resized
    /// to it (box filter for RGB) and the estimate is resized back.
    pub size: usize,
    /// Base width of the generator (channels of its first layer).
    pub ngf: usize,
    /// Base width of the discriminators.
    pub ndf: usize,
    /// `ours`: the optical-flow attention block (Table 5 column "Optical Flow Attention").
    pub attention: bool,
    /// `ours`: U-Net skip connections from the RGB encoder (Table 5 column "Skip Connection").
    pub skips: bool,
    /// `ours`: train with the perceptual discriminator (Table 5 column "Perceptual Discriminator").
    /// Training-only; the trained generator does not depend on it.
    pub perceptual: bool,
    /// `pix2pix-flow`: every `flow_grid`-th pixel in x and y carries the flow magnitude.
    pub flow_grid: usize,
    /// `cyclegan`: residual blocks in each generator.
    pub resnet_blocks: usize,
    /// Flow (pixels at the network's input size) that maps to 1.0 in the network input; larger
    /// displacements are clamped. The default is `size / 16` (16 px at 256x256).
    pub flow_max_px: f32,
    /// How depth targets are encoded and the output decoded to metres. Headers written before the
    /// field existed have none and read `linear`; a `linear` header leaves it out too, so that
    /// such files are byte for byte what they were (and older builds read them), while an older
    /// build refuses a `log` file (an unknown field) rather than decode it linearly.
    #[serde(default, skip_serializing_if = "DepthEncoding::is_linear")]
    pub encoding: DepthEncoding,
}

impl NetConfig {
    /// The defaults for `kind`: `ours` with all three components, `pix2pix-flow` with a 4-pixel grid,
    /// CycleGAN with 6 residual blocks below 256 px and 9 from 256 px (as in its paper).
    pub fn new(kind: ModelKind, size: usize, ngf: usize) -> NetConfig {
        NetConfig {
            kind,
            size,
            ngf,
            ndf: ngf,
            attention: kind == ModelKind::Ours,
            skips: true,
            perceptual: kind == ModelKind::Ours,
            flow_grid: 4,
            resnet_blocks: if size >= 256 { 9 } else { 6 },
            flow_max_px: size as f32 / 16.0,
            encoding: DepthEncoding::Linear,
        }
    }

    /// Number of stride-2 levels of the U-Net: down to a 1x1 bottleneck.
    pub fn levels(&self) -> usize {
        self.size.trailing_zeros() as usize
    }

    /// Channels of the generator's image input.
    pub fn in_channels(&self) -> usize {
        3
    }

    /// Reject shapes the networks cannot be built with.
    pub fn validate(&self) -> Result<(), NetError> {
        let bad = |m: String| Err(NetError::Config(m));
        if !self.size.is_power_of_two() || !(16..=512).contains(&self.size) {
            return bad(format!(
                "size {} must be a power of two from 16 to 512",
                self.size
            ));
        }
        if self.ngf == 0 || self.ngf > 256 || self.ndf == 0 || self.ndf > 256 {
            return bad(format!(
                "widths ngf {} / ndf {} must be 1..=256",
                self.ngf, self.ndf
            ));
        }
        if self.kind != ModelKind::Ours && (!self.skips || self.attention) {
            return bad(format!(
                "the attention/skip ablation switches apply to `ours` only, not `{}`",
                self.kind
            ));
        }
        if self.kind == ModelKind::Pix2pixFlow && self.flow_grid < 2 {
            return bad(format!("flow grid {} must be at least 2", self.flow_grid));
        }
        if self.kind == ModelKind::Cyclegan && self.resnet_blocks == 0 {
            return bad("CycleGAN needs at least one residual block".into());
        }
        if !(self.flow_max_px.is_finite() && self.flow_max_px > 0.0) {
            return bad(format!("flow_max_px {} must be positive", self.flow_max_px));
        }
        Ok(())
    }

    /// A short label of `ours`' ablation switches, e.g. `P+A+S` (perceptual, attention, skips); `-` for
    /// the other networks.
    pub fn ablation_label(&self) -> String {
        if self.kind != ModelKind::Ours {
            return "-".into();
        }
        let parts: Vec<&str> = [
            (self.perceptual, "P"),
            (self.attention, "A"),
            (self.skips, "S"),
        ]
        .into_iter()
        .filter_map(|(on, l)| on.then_some(l))
        .collect();
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join("+")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decoding inverts encoding at every depth of each encoding's range, to f32 rounding: an
    /// absolute 2e-5 m for linear (a step of the target near 1 is 7.6e-6 m), a relative 1e-6 for
    /// log.
    #[test]
    fn both_encodings_round_trip_at_many_depths() {
        for enc in DepthEncoding::ALL {
            let (lo, hi) = enc.range_m();
            let from = lo.max(0.01) as f64;
            for k in 0..=10_000 {
                // Geometric steps, so that centimetres and hundreds of metres are both visited.
                let d = (from * (hi as f64 / from).powf(k as f64 / 1e4)) as f32;
                let d = d.clamp(lo, hi);
                let t = enc.encode(d);
                assert!((-1.0..=1.0).contains(&t), "{enc} {d} m -> {t}");
                let back = enc.decode(t);
                let ok = match enc {
                    DepthEncoding::Linear => (back - d).abs() <= 2e-5,
                    DepthEncoding::Log => (back - d).abs() <= 1e-6 * d,
                };
                assert!(ok, "{enc}: {d} m -> {t} -> {back} m");
            }
            // The targets order depth as the metres do.
            assert!(enc.encode(3.0) < enc.encode(3.1) && enc.encode(200.0) < enc.encode(201.0));
        }
        // Linear is the paper's formula, exactly.
        for d in [0.0f32, 0.37, 3.0, 17.25, 127.5, 200.0, 255.0] {
            assert_eq!(DepthEncoding::Linear.encode(d), d / 127.5 - 1.0);
        }
        // Log spends as much of [-1, 1] on 0.5-11.3 m as on 11.3-255 m (the geometric mean).
        let mid = (0.5f64 * 255.0).sqrt() as f32;
        assert!(DepthEncoding::Log.encode(mid).abs() < 1e-6);
    }

    /// The ends clamp: nearer than the range reads its near end, farther (sky, infinity, NaN) the
    /// far end, and outputs outside [-1, 1] decode to the ends.
    #[test]
    fn encodings_clamp_at_their_ends() {
        use DepthEncoding::{Linear, Log};
        for enc in DepthEncoding::ALL {
            let (lo, hi) = enc.range_m();
            assert_eq!(enc.encode(lo), -1.0, "{enc}");
            assert_eq!(enc.encode(hi), 1.0, "{enc}");
            for far in [255.0, 300.0, 1e9, f32::INFINITY, f32::NAN] {
                assert_eq!(enc.encode(far), 1.0, "{enc} {far}");
            }
            for near in [-5.0, f32::NEG_INFINITY] {
                assert_eq!(enc.encode(near), -1.0, "{enc} {near}");
            }
            assert_eq!(enc.decode(-1.0), lo, "{enc}");
            assert_eq!(enc.decode(-3.0), lo, "{enc}");
            assert_eq!(enc.decode(1.0), hi, "{enc}");
            assert_eq!(enc.decode(7.0), hi, "{enc}");
            assert!(enc.decode(f32::NAN).is_nan());
        }
        assert_eq!(Linear.range_m(), (0.0, 255.0));
        assert_eq!(Log.range_m(), (LOG_MIN_M, 255.0));
        // Under the log encoding 0.1 m and 0.5 m are the same target.
        assert_eq!(Log.encode(0.1), Log.encode(0.5));
        assert_eq!(Linear.decode(0.0), 127.5);
    }

    #[test]
    fn encodings_are_named_and_default_to_linear() {
        assert_eq!(DepthEncoding::default(), DepthEncoding::Linear);
        assert_eq!("log".parse::<DepthEncoding>(), Ok(DepthEncoding::Log));
        assert_eq!("linear".parse::<DepthEncoding>(), Ok(DepthEncoding::Linear));
        let e = "cubic".parse::<DepthEncoding>().unwrap_err();
        assert!(e.contains("cubic") && e.contains("linear or log"), "{e}");
        assert_eq!(
            NetConfig::new(ModelKind::Ours, 128, 16).encoding,
            DepthEncoding::Linear
        );
        // A configuration's JSON: linear leaves the field out (as headers before it were), log
        // writes it; both read back, and a header without it reads linear.
        let mut cfg = NetConfig::new(ModelKind::Pix2pix, 32, 4);
        let linear = serde_json::to_value(&cfg).unwrap();
        assert!(linear.get("encoding").is_none(), "{linear}");
        cfg.encoding = DepthEncoding::Log;
        let log = serde_json::to_value(&cfg).unwrap();
        assert_eq!(log["encoding"], "log");
        assert_eq!(serde_json::from_value::<NetConfig>(log).unwrap(), cfg);
        let mut explicit = linear.clone();
        explicit["encoding"] = "linear".into();
        let back: NetConfig = serde_json::from_value(explicit).unwrap();
        assert_eq!(back.encoding, DepthEncoding::Linear);
        assert_eq!(
            serde_json::from_value::<NetConfig>(linear)
                .unwrap()
                .encoding,
            DepthEncoding::Linear
        );
    }
}
