//! The U-Net generators: Pix2Pix's (also used by `pix2pix-flow`) and the paper's flow-attention U-Net.
//!
//! Layout (`L = log2(size)` levels, channels `c_i = ngf * min(2^(i-1), 8)`):
//! - encoder level `i`: activation, 4x4 convolution with stride 2, batch norm (not on the first level
//!   and not on the 1x1 bottleneck), as in Pix2Pix. Pix2Pix uses LeakyReLU(0.2); `ours` uses ReLU, as
//!   the paper's section 2.1 says;
//! - decoder level `i`: ReLU, 4x4 transposed convolution with stride 2, batch norm (not on the output);
//!   with skip connections its input is the previous decoder output concatenated with the encoder's
//!   level-`i` output; the last layer ends in `tanh` (depth normalised to `[-1, 1]`);
//! - `ours`' attention block: two 4x4 stride-2 convolutions on the two-channel flow map (batch norm and
//!   ReLU between them), then a sigmoid; its `c_2` channels at 1/4 resolution multiply the RGB encoder's
//!   level-2 features. The skip connection of level 2 carries the RGB features before the
//!   multiplication, so skips come from the RGB encoder only (section 2.1).
//!
//! Dropout (Pix2Pix's noise source) is left out so that inference is deterministic.

use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{leaky_relu, relu, sigmoid, tanh};

use crate::config::{ModelKind, NetConfig};

/// Level of the encoder whose features the attention block multiplies (1/4 resolution).
pub const ATTENTION_LEVEL: usize = 2;

pub(crate) fn conv4(cin: usize, cout: usize, stride: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([cin, cout], [4, 4])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .with_initializer(burn::nn::Initializer::Normal {
            mean: 0.0,
            std: 0.02,
        })
        .init(device)
}

pub(crate) fn convt4(cin: usize, cout: usize, device: &Device) -> ConvTranspose2d {
    ConvTranspose2dConfig::new([cin, cout], [4, 4])
        .with_stride([2, 2])
        .with_padding([1, 1])
        .with_initializer(burn::nn::Initializer::Normal {
            mean: 0.0,
            std: 0.02,
        })
        .init(device)
}

pub(crate) fn bn(c: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(c).init(device)
}

#[derive(Module, Debug)]
pub struct Down {
    conv: Conv2d,
    norm: Option<BatchNorm>,
}

#[derive(Module, Debug)]
pub struct Up {
    conv: ConvTranspose2d,
    norm: Option<BatchNorm>,
}

/// The optical-flow attention block of section 2.1.
#[derive(Module, Debug)]
pub struct FlowAttention {
    conv1: Conv2d,
    norm1: BatchNorm,
    conv2: Conv2d,
}

impl FlowAttention {
    pub fn new(channels: usize, ngf: usize, device: &Device) -> Self {
        FlowAttention {
            conv1: conv4(2, ngf, 2, device),
            norm1: bn(ngf, device),
            conv2: conv4(ngf, channels, 2, device),
        }
    }

    /// Attention weights in `(0, 1)`, `[batch, channels, h/4, w/4]` for a `[batch, 2, h, w]` flow map.
    pub fn forward(&self, flow: Tensor<4>) -> Tensor<4> {
        let x = relu(self.norm1.forward(self.conv1.forward(flow)));
        sigmoid(self.conv2.forward(x))
    }
}

/// A U-Net generator: Pix2Pix's, or with `attention` the paper's.
#[derive(Module, Debug)]
pub struct UNet {
    downs: Vec<Down>,
    ups: Vec<Up>,
    attention: Option<FlowAttention>,
    skips: bool,
    slope: f64,
}

/// A U-Net's layers by reference: encoder and decoder convolutions with their batch norms, the
/// attention block's (conv1, norm1, conv2).
pub(crate) struct UNetParts<'a> {
    pub downs: Vec<(&'a Conv2d, Option<&'a BatchNorm>)>,
    pub ups: Vec<(&'a ConvTranspose2d, Option<&'a BatchNorm>)>,
    pub attention: Option<(&'a Conv2d, &'a BatchNorm, &'a Conv2d)>,
    pub skips: bool,
    pub slope: f64,
}

/// Channels of encoder level `i` (1-based).
pub fn level_channels(ngf: usize, i: usize) -> usize {
    ngf * (1usize << (i - 1).min(3))
}

impl UNet {
    pub fn new(cfg: &NetConfig, device: &Device) -> Self {
        let n = cfg.levels();
        let c = |i: usize| level_channels(cfg.ngf, i);
        let downs = (1..=n)
            .map(|i| Down {
                conv: conv4(
                    if i == 1 { cfg.in_channels() } else { c(i - 1) },
                    c(i),
                    2,
                    device,
                ),
                norm: (i != 1 && i != n).then(|| bn(c(i), device)),
            })
            .collect();
        // Decoder layers from the bottleneck up: ups[0] is level n, ups[n-1] is level 1 (the output).
        let ups = (1..=n)
            .rev()
            .map(|i| {
                let cin = if i == n || !cfg.skips { c(i) } else { 2 * c(i) };
                let cout = if i == 1 { 1 } else { c(i - 1) };
                Up {
                    conv: convt4(cin, cout, device),
                    norm: (i != 1).then(|| bn(cout, device)),
                }
            })
            .collect();
        let attention = (cfg.kind == ModelKind::Ours && cfg.attention)
            .then(|| FlowAttention::new(c(ATTENTION_LEVEL), cfg.ngf, device));
        UNet {
            downs,
            ups,
            attention,
            skips: cfg.skips,
            slope: if cfg.kind == ModelKind::Ours {
                0.0
            } else {
                0.2
            },
        }
    }

    /// The layers, for [`crate::fast::FastNet`].
    pub(crate) fn parts(&self) -> UNetParts<'_> {
        UNetParts {
            downs: self
                .downs
                .iter()
                .map(|d| (&d.conv, d.norm.as_ref()))
                .collect(),
            ups: self
                .ups
                .iter()
                .map(|u| (&u.conv, u.norm.as_ref()))
                .collect(),
            attention: self
                .attention
                .as_ref()
                .map(|a| (&a.conv1, &a.norm1, &a.conv2)),
            skips: self.skips,
            slope: self.slope,
        }
    }

    /// Whether the network reads a flow map.
    pub fn has_attention(&self) -> bool {
        self.attention.is_some()
    }

    /// Depth in `[-1, 1]`, `[batch, 1, size, size]`, from the image `[batch, 3, size, size]` and, with
    /// attention, the flow map `[batch, 2, size, size]` (ignored without attention).
    pub fn forward(&self, image: Tensor<4>, flow: Option<Tensor<4>>) -> Tensor<4> {
        let mut skips: Vec<Tensor<4>> = Vec::with_capacity(self.downs.len());
        let mut x = image;
        for (k, down) in self.downs.iter().enumerate() {
            if k > 0 {
                x = if self.slope > 0.0 {
                    leaky_relu(x, self.slope)
                } else {
                    relu(x)
                };
            }
            x = down.conv.forward(x);
            if let Some(norm) = &down.norm {
                x = norm.forward(x);
            }
            if k + 1 == ATTENTION_LEVEL
                && let (Some(att), Some(flow)) = (&self.attention, &flow)
            {
                skips.push(x.clone());
                x = x * att.forward(flow.clone());
                continue;
            }
            skips.push(x.clone());
        }
        let n = self.ups.len();
        for (j, up) in self.ups.iter().enumerate() {
            // ups[j] decodes level n - j.
            if j > 0 && self.skips {
                x = Tensor::cat(vec![x, skips[n - 1 - j].clone()], 1);
            }
            x = up.conv.forward(relu(x));
            if let Some(norm) = &up.norm {
                x = norm.forward(x);
            }
        }
        tanh(x)
    }
}
