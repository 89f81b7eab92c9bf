//! Yang (Xin) et al. 2019 [36]: a lightweight probabilistic CNN that reads the image together with a
//! sparse depth map from visual odometry (ORB-SLAM in their system) and predicts dense depth and its
//! confidence.
//!
//! Their paper's layers were not available to us (only its abstract, and the Shimada paper's one-line
//! description), so this is our reading, said as such: the sparse-to-dense design such networks start
//! from (Ma and Karaman 2018), a ResNet-18 encoder on the four-channel input (RGB and sparse depth),
//! a 1x1 convolution to 256 channels, four 4x4 transposed convolutions with stride 2 (batch norm,
//! ReLU; widths 128, 64, 32, 16) up to 1/2 resolution, and a 3x3 convolution to two channels: depth
//! and its log-variance (the confidence). The visual odometry that makes the sparse depth is not part
//! of the network and is not timed.

use burn::nn::BatchNorm;
use burn::nn::conv::{Conv2d, ConvTranspose2d};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::cost::Cost;
use super::kuznietsov::up4;
use super::resnet::{Depth, Encoder, bn, conv, encoder_cost};

const WIDTHS: [usize; 4] = [128, 64, 32, 16];

#[derive(Module, Debug)]
pub struct Up {
    conv: ConvTranspose2d,
    norm: BatchNorm,
}

#[derive(Module, Debug)]
pub struct Xin {
    encoder: Encoder,
    reduce: Conv2d,
    reduce_bn: BatchNorm,
    ups: Vec<Up>,
    out: Conv2d,
}

impl Xin {
    pub fn new(device: &Device) -> Xin {
        let mut cin = 256;
        let ups = WIDTHS
            .iter()
            .map(|&w| {
                let u = Up {
                    conv: up4(cin, w, device),
                    norm: bn(w, device),
                };
                cin = w;
                u
            })
            .collect();
        Xin {
            encoder: Encoder::new(Depth::R18, 4, device),
            reduce: conv(Depth::R18.channels()[4], 256, 1, 1, false, device),
            reduce_bn: bn(256, device),
            ups,
            out: conv(WIDTHS[3], 2, 3, 1, true, device),
        }
    }

    /// Depth and log-variance at 1/2 resolution, `[batch, 2, h/2, w/2]`, from the image
    /// `[batch, 3, h, w]` and the sparse depth `[batch, 1, h, w]` (zero where there is no point).
    pub fn forward(&self, image: Tensor<4>, sparse: Tensor<4>) -> Tensor<4> {
        let x = Tensor::cat(vec![image, sparse], 1);
        let feats = self.encoder.forward(x);
        let mut x = relu(
            self.reduce_bn
                .forward(self.reduce.forward(feats[4].clone())),
        );
        for u in &self.ups {
            x = relu(u.norm.forward(u.conv.forward(x)));
        }
        self.out.forward(x)
    }
}

/// [`Xin`]'s cost on an `h x w` image.
pub fn cost(h: usize, w: usize) -> Cost {
    let mut c = Cost::default();
    let sizes = encoder_cost(&mut c, Depth::R18, 4, (h, w));
    let mut s = c.conv(Depth::R18.channels()[4], 256, 1, 1, 0, false, sizes[4]);
    c.batch_norm(256);
    let mut cin = 256;
    for &wd in &WIDTHS {
        s = c.convt(cin, wd, 4, 2, 1, 0, s);
        c.batch_norm(wd);
        cin = wd;
    }
    c.conv(cin, 2, 3, 1, 1, true, s);
    c
}
