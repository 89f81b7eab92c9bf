//! Eigen, Puhrsch and Fergus 2014 [19]: the coarse network (five convolutions, two fully connected
//! layers predicting a 1/4-resolution depth map from the whole image) and the fine network (one
//! convolution and pool on the image, the coarse prediction concatenated as a 64th channel, two
//! more convolutions), output at 1/4 resolution, as in their Figure 1.
//!
//! Decided where the paper is tied to its 304x228 input: the coarse network pools by 32 in all
//! (conv 1 has stride 4; 2x2 max pools after conv 1, conv 2 and conv 5), so its fully connected
//! layers see `256 (h/32) (w/32)` inputs and `full 7` has one output per pixel of the `h/4 x w/4`
//! map. The fully connected layers therefore grow with the input (at 256x1024, 268 M weights in
//! `full 6`), as they must for a network whose coarse layers see the whole image. Dropout (training
//! only) is left out.

use burn::nn::conv::Conv2d;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::cost::{Cost, pool};
use super::resnet::{conv, max_pool};

#[derive(Module, Debug)]
pub struct Eigen {
    coarse: Vec<Conv2d>,
    full6: Linear,
    full7: Linear,
    fine1: Conv2d,
    fine2: Conv2d,
    fine3: Conv2d,
}

/// Coarse convolutions: (in, out, kernel, stride), and whether a 2x2 max pool follows.
const COARSE: [(usize, usize, usize, usize, bool); 5] = [
    (3, 96, 11, 4, true),
    (96, 256, 5, 1, true),
    (256, 384, 3, 1, false),
    (384, 384, 3, 1, false),
    (384, 256, 3, 1, true),
];

fn check(h: usize, w: usize) {
    assert!(
        h.is_multiple_of(32) && w.is_multiple_of(32) && h > 0 && w > 0,
        "Eigen et al.'s network needs a size divisible by 32, not {h}x{w}"
    );
}

impl Eigen {
    pub fn new(h: usize, w: usize, device: &Device) -> Eigen {
        check(h, w);
        let coarse = COARSE
            .iter()
            .map(|&(i, o, k, s, _)| conv(i, o, k, s, true, device))
            .collect();
        let flat = 256 * (h / 32) * (w / 32);
        Eigen {
            coarse,
            full6: LinearConfig::new(flat, 4096).init(device),
            full7: LinearConfig::new(4096, (h / 4) * (w / 4)).init(device),
            fine1: conv(3, 63, 9, 2, true, device),
            fine2: conv(64, 64, 5, 1, true, device),
            fine3: conv(64, 1, 5, 1, true, device),
        }
    }

    /// Log-depth at 1/4 resolution, `[batch, 1, h/4, w/4]`, from `[batch, 3, h, w]`.
    pub fn forward(&self, image: Tensor<4>) -> Tensor<4> {
        let [b, _, h, w] = image.dims();
        let mut x = image.clone();
        for (layer, &(_, _, _, _, pooled)) in self.coarse.iter().zip(COARSE.iter()) {
            x = relu(layer.forward(x));
            if pooled {
                x = max_pool(x, 2);
            }
        }
        let x: Tensor<2> = x.flatten(1, 3);
        let x = relu(self.full6.forward(x));
        let coarse = self.full7.forward(x).reshape([b, 1, h / 4, w / 4]);
        let f = max_pool(relu(self.fine1.forward(image)), 2);
        let f = Tensor::cat(vec![f, coarse], 1);
        let f = relu(self.fine2.forward(f));
        self.fine3.forward(f)
    }
}

/// [`Eigen`]'s cost on an `h x w` image.
pub fn cost(h: usize, w: usize) -> Cost {
    check(h, w);
    let mut c = Cost::default();
    let mut s = (h, w);
    for &(i, o, k, st, pooled) in &COARSE {
        s = c.conv(i, o, k, st, k / 2, true, s);
        if pooled {
            s = pool(2, 2, 0, s);
        }
    }
    c.linear(256 * s.0 * s.1, 4096);
    c.linear(4096, (h / 4) * (w / 4));
    let f = pool(2, 2, 0, c.conv(3, 63, 9, 2, 4, true, (h, w)));
    let f = c.conv(64, 64, 5, 1, 2, true, f);
    c.conv(64, 1, 5, 1, 2, true, f);
    c
}
