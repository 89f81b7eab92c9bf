//! Discriminators and the frozen feature CNN of the perceptual discriminator.
//!
//! - [`PatchGan`]: Pix2Pix's 70x70 PatchGAN (4x4 convolutions, strides 2, 2, 2, 1, 1, LeakyReLU(0.2),
//!   batch or instance norm), conditional when fed `cat(rgb, depth)`; it returns a map of logits.
//! - [`FeatureCnn`]: the "pretrained CNN" `F` of the paper's eq. 3. No ImageNet weights can be
//!   downloaded here, so `F` is a small VGG-style CNN (3x3 convolutions, ReLU) pretrained inside the
//!   project on simulator depth maps with a proxy task — classifying which of the four maps a depth
//!   image comes from — and then frozen. That differs from the ImageNet VGG features the paper most
//!   likely used: its features know depth structure, not natural-image texture.
//! - [`PerceptualDisc`]: `D_p`, a small PatchGAN on `F`'s features.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{
    BatchNorm, InstanceNorm, InstanceNormConfig, Linear, LinearConfig, PaddingConfig2d,
};
use burn::prelude::*;
use burn::tensor::activation::{leaky_relu, relu};

use crate::unet::{bn, conv4};

/// Normalisation of a discriminator layer.
#[derive(Module, Debug)]
pub enum Norm {
    Batch(BatchNorm),
    Instance(InstanceNorm),
}

impl Norm {
    pub fn new(instance: bool, c: usize, device: &Device) -> Norm {
        if instance {
            Norm::Instance(InstanceNormConfig::new(c).init(device))
        } else {
            Norm::Batch(bn(c, device))
        }
    }
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        match self {
            Norm::Batch(n) => n.forward(x),
            Norm::Instance(n) => n.forward(x),
        }
    }
}

#[derive(Module, Debug)]
pub struct DiscLayer {
    conv: Conv2d,
    norm: Option<Norm>,
}

/// A PatchGAN discriminator returning logits.
#[derive(Module, Debug)]
pub struct PatchGan {
    layers: Vec<DiscLayer>,
}

impl PatchGan {
    /// `n_layers` stride-2 layers (3 gives the 70x70 receptive field), then a stride-1 layer and the
    /// one-channel output.
    pub fn new(
        in_channels: usize,
        ndf: usize,
        n_layers: usize,
        instance_norm: bool,
        device: &Device,
    ) -> Self {
        let mut layers = vec![DiscLayer {
            conv: conv4(in_channels, ndf, 2, device),
            norm: None,
        }];
        let mut c = ndf;
        for k in 1..=n_layers {
            let stride = if k == n_layers { 1 } else { 2 };
            let out = ndf * (1usize << k.min(3));
            layers.push(DiscLayer {
                conv: conv4(c, out, stride, device),
                norm: Some(Norm::new(instance_norm, out, device)),
            });
            c = out;
        }
        layers.push(DiscLayer {
            conv: conv4(c, 1, 1, device),
            norm: None,
        });
        PatchGan { layers }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let last = self.layers.len() - 1;
        let mut x = x;
        for (k, layer) in self.layers.iter().enumerate() {
            x = layer.conv.forward(x);
            if let Some(norm) = &layer.norm {
                x = norm.forward(x);
            }
            if k != last {
                x = leaky_relu(x, 0.2);
            }
        }
        x
    }
}

fn conv3(cin: usize, cout: usize, stride: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([cin, cout], [3, 3])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .init(device)
}

/// Number of classes of the feature CNN's proxy task (the four maps).
pub const PROXY_CLASSES: usize = 4;

/// The feature extractor `F`: depth `[b, 1, s, s]` to features `[b, 4w, s/4, s/4]`.
#[derive(Module, Debug)]
pub struct FeatureCnn {
    convs: Vec<Conv2d>,
    head: Linear,
}

impl FeatureCnn {
    pub fn new(width: usize, device: &Device) -> Self {
        let convs = vec![
            conv3(1, width, 1, device),
            conv3(width, 2 * width, 2, device),
            conv3(2 * width, 2 * width, 1, device),
            conv3(2 * width, 4 * width, 2, device),
        ];
        FeatureCnn {
            convs,
            head: LinearConfig::new(4 * width, PROXY_CLASSES).init(device),
        }
    }

    pub fn feature_channels(&self) -> usize {
        self.head.weight.dims()[0]
    }

    pub fn features(&self, depth: Tensor<4>) -> Tensor<4> {
        let mut x = depth;
        for conv in &self.convs {
            x = relu(conv.forward(x));
        }
        x
    }

    /// Proxy-task logits `[b, 4]`: global average of the features, then a linear layer.
    pub fn classify(&self, depth: Tensor<4>) -> Tensor<2> {
        let f = self.features(depth);
        let [b, c, _, _] = f.dims();
        let pooled = f.mean_dim(3).mean_dim(2).reshape([b, c]);
        self.head.forward(pooled)
    }
}

/// `D_p`: a PatchGAN with one stride-2 level on the feature CNN's output (which is already at 1/4
/// resolution; inputs from 24x24 up keep a non-empty patch map).
#[derive(Module, Debug)]
pub struct PerceptualDisc {
    net: PatchGan,
}

impl PerceptualDisc {
    pub fn new(feature_channels: usize, ndf: usize, device: &Device) -> Self {
        PerceptualDisc {
            net: PatchGan::new(feature_channels, ndf, 1, false, device),
        }
    }
    pub fn forward(&self, features: Tensor<4>) -> Tensor<4> {
        self.net.forward(features)
    }
}
