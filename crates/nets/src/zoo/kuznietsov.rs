//! Kuznietsov, Stückler and Leibe 2017 [18]: a ResNet-50 encoder and a decoder of up-convolutions
//! with skip connections from the encoder, predicting (inverse) depth.
//!
//! Its decoder's exact layers were not available to us here, so we decided: four decoder stages,
//! each a 4x4 transposed convolution with stride 2 (ReLU), the encoder's feature map of that
//! resolution concatenated, and a 3x3 convolution (ReLU); widths 512, 256, 128, 64 from the 1/32
//! bottleneck up to 1/2 resolution, where a 3x3 convolution gives the one-channel output (the
//! prediction at half resolution).

use burn::nn::conv::{Conv2d, ConvTranspose2d, ConvTranspose2dConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::cost::Cost;
use super::resnet::{Depth, Encoder, conv, encoder_cost};

const WIDTHS: [usize; 4] = [512, 256, 128, 64];

#[derive(Module, Debug)]
pub struct Stage {
    up: ConvTranspose2d,
    conv: Conv2d,
}

#[derive(Module, Debug)]
pub struct Kuznietsov {
    encoder: Encoder,
    stages: Vec<Stage>,
    out: Conv2d,
}

pub(crate) fn up4(cin: usize, cout: usize, device: &Device) -> ConvTranspose2d {
    ConvTranspose2dConfig::new([cin, cout], [4, 4])
        .with_stride([2, 2])
        .with_padding([1, 1])
        .init(device)
}

impl Kuznietsov {
    pub fn new(device: &Device) -> Kuznietsov {
        let ch = Depth::R50.channels();
        let mut cin = ch[4];
        let stages = WIDTHS
            .iter()
            .enumerate()
            .map(|(k, &w)| {
                // Stage k doubles 1/2^(5-k) to 1/2^(4-k) and concatenates encoder map 3-k.
                let skip = ch[3 - k];
                let s = Stage {
                    up: up4(cin, w, device),
                    conv: conv(w + skip, w, 3, 1, true, device),
                };
                cin = w;
                s
            })
            .collect();
        Kuznietsov {
            encoder: Encoder::new(Depth::R50, 3, device),
            stages,
            out: conv(WIDTHS[3], 1, 3, 1, true, device),
        }
    }

    /// Depth at 1/2 resolution, `[batch, 1, h/2, w/2]`, from `[batch, 3, h, w]` (`h`, `w` divisible
    /// by 32).
    pub fn forward(&self, image: Tensor<4>) -> Tensor<4> {
        let feats = self.encoder.forward(image);
        let mut x = feats[4].clone();
        for (k, stage) in self.stages.iter().enumerate() {
            x = relu(stage.up.forward(x));
            x = Tensor::cat(vec![x, feats[3 - k].clone()], 1);
            x = relu(stage.conv.forward(x));
        }
        self.out.forward(x)
    }
}

/// [`Kuznietsov`]'s cost on an `h x w` image.
pub fn cost(h: usize, w: usize) -> Cost {
    let mut c = Cost::default();
    let ch = Depth::R50.channels();
    let sizes = encoder_cost(&mut c, Depth::R50, 3, (h, w));
    let (mut cin, mut s) = (ch[4], sizes[4]);
    for (k, &wd) in WIDTHS.iter().enumerate() {
        s = c.convt(cin, wd, 4, 2, 1, 0, s);
        s = c.conv(wd + ch[3 - k], wd, 3, 1, 1, true, s);
        cin = wd;
    }
    c.conv(cin, 1, 3, 1, 1, true, s);
    c
}
