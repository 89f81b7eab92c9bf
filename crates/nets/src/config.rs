//! What a network is: its kind, input size, widths and ablation switches. Stored in every weights file.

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

/// Everything that fixes a network's shape and its input encoding.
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
