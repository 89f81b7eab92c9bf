//! CycleGAN's ResNet generator [46]: `c7s1-ngf, d(2ngf), d(4ngf), R(4ngf) x n, u(2ngf), u(ngf),
//! c7s1-out`, instance norm and ReLU, `tanh` output. Padding is zero padding (the original uses
//! reflection padding, which burn's convolutions do not offer).

use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{InstanceNorm, InstanceNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{relu, tanh};

fn conv(cin: usize, cout: usize, k: usize, stride: usize, device: &Device) -> Conv2d {
    let p = k / 2;
    Conv2dConfig::new([cin, cout], [k, k])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_initializer(burn::nn::Initializer::Normal {
            mean: 0.0,
            std: 0.02,
        })
        .init(device)
}

fn inorm(c: usize, device: &Device) -> InstanceNorm {
    InstanceNormConfig::new(c).init(device)
}

#[derive(Module, Debug)]
pub struct ResBlock {
    conv1: Conv2d,
    norm1: InstanceNorm,
    conv2: Conv2d,
    norm2: InstanceNorm,
}

impl ResBlock {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = relu(self.norm1.forward(self.conv1.forward(x.clone())));
        let y = self.norm2.forward(self.conv2.forward(y));
        x + y
    }
}

#[derive(Module, Debug)]
pub struct ConvNorm {
    conv: Conv2d,
    norm: InstanceNorm,
}

#[derive(Module, Debug)]
pub struct UpNorm {
    conv: ConvTranspose2d,
    norm: InstanceNorm,
}

/// A ResNet generator's layers by reference.
pub(crate) struct ResnetParts<'a> {
    pub head: (&'a Conv2d, &'a InstanceNorm),
    pub downs: Vec<(&'a Conv2d, &'a InstanceNorm)>,
    pub blocks: Vec<(&'a Conv2d, &'a InstanceNorm, &'a Conv2d, &'a InstanceNorm)>,
    pub ups: Vec<(&'a ConvTranspose2d, &'a InstanceNorm)>,
    pub out: &'a Conv2d,
}

/// A ResNet generator from `in_channels` to `out_channels`.
#[derive(Module, Debug)]
pub struct ResnetGen {
    head: ConvNorm,
    downs: Vec<ConvNorm>,
    blocks: Vec<ResBlock>,
    ups: Vec<UpNorm>,
    out: Conv2d,
}

impl ResnetGen {
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        ngf: usize,
        blocks: usize,
        device: &Device,
    ) -> Self {
        let head = ConvNorm {
            conv: conv(in_channels, ngf, 7, 1, device),
            norm: inorm(ngf, device),
        };
        let downs = (0..2)
            .map(|k| ConvNorm {
                conv: conv(ngf << k, ngf << (k + 1), 3, 2, device),
                norm: inorm(ngf << (k + 1), device),
            })
            .collect();
        let w = ngf * 4;
        let blocks = (0..blocks)
            .map(|_| ResBlock {
                conv1: conv(w, w, 3, 1, device),
                norm1: inorm(w, device),
                conv2: conv(w, w, 3, 1, device),
                norm2: inorm(w, device),
            })
            .collect();
        let ups = (0..2)
            .rev()
            .map(|k| UpNorm {
                conv: ConvTranspose2dConfig::new([ngf << (k + 1), ngf << k], [3, 3])
                    .with_stride([2, 2])
                    .with_padding([1, 1])
                    .with_padding_out([1, 1])
                    .init(device),
                norm: inorm(ngf << k, device),
            })
            .collect();
        ResnetGen {
            head,
            downs,
            blocks,
            ups,
            out: conv(ngf, out_channels, 7, 1, device),
        }
    }

    /// The layers, for [`crate::fast::FastNet`].
    pub(crate) fn parts(&self) -> ResnetParts<'_> {
        ResnetParts {
            head: (&self.head.conv, &self.head.norm),
            downs: self.downs.iter().map(|d| (&d.conv, &d.norm)).collect(),
            blocks: self
                .blocks
                .iter()
                .map(|b| (&b.conv1, &b.norm1, &b.conv2, &b.norm2))
                .collect(),
            ups: self.ups.iter().map(|u| (&u.conv, &u.norm)).collect(),
            out: &self.out,
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut x = relu(self.head.norm.forward(self.head.conv.forward(x)));
        for d in &self.downs {
            x = relu(d.norm.forward(d.conv.forward(x)));
        }
        for b in &self.blocks {
            x = b.forward(x);
        }
        for u in &self.ups {
            x = relu(u.norm.forward(u.conv.forward(x)));
        }
        tanh(self.out.forward(x))
    }
}
