//! ResNet encoders (He et al. 2016) as the comparison networks use them: ResNet-50 for Kuznietsov et
//! al., ResNet-18 for our reading of Yang et al. The torchvision layout ("v1.5": a bottleneck's stride
//! on its 3x3 convolution), without the average pool and the classifier. Convolutions have no bias
//! (batch norm follows each).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::MaxPool2dConfig;
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::cost::{Cost, pool};

pub(crate) fn conv(
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    bias: bool,
    device: &Device,
) -> Conv2d {
    let p = k / 2;
    Conv2dConfig::new([cin, cout], [k, k])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_bias(bias)
        .init(device)
}

pub(crate) fn bn(c: usize, device: &Device) -> BatchNorm {
    BatchNormConfig::new(c).init(device)
}

/// 3x3 max pooling with stride 2 and padding 1 (the ResNet stem's), or 2x2 with stride 2.
pub(crate) fn max_pool(x: Tensor<4>, k: usize) -> Tensor<4> {
    let cfg = if k == 3 {
        MaxPool2dConfig::new([3, 3])
            .with_strides([2, 2])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
    } else {
        MaxPool2dConfig::new([k, k])
    };
    cfg.init().forward(x)
}

/// A basic block (two 3x3 convolutions) or, with `conv3`, a bottleneck (1x1, 3x3, 1x1 x4).
#[derive(Module, Debug)]
pub struct Block {
    conv1: Conv2d,
    bn1: BatchNorm,
    conv2: Conv2d,
    bn2: BatchNorm,
    conv3: Option<Conv2d>,
    bn3: Option<BatchNorm>,
    down: Option<Conv2d>,
    down_bn: Option<BatchNorm>,
}

impl Block {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut y = relu(self.bn1.forward(self.conv1.forward(x.clone())));
        y = self.bn2.forward(self.conv2.forward(y));
        if let (Some(c3), Some(b3)) = (&self.conv3, &self.bn3) {
            y = b3.forward(c3.forward(relu(y)));
        }
        let id = match (&self.down, &self.down_bn) {
            (Some(d), Some(b)) => b.forward(d.forward(x)),
            _ => x,
        };
        relu(y + id)
    }
}

/// ResNet depth: blocks per stage and whether blocks are bottlenecks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Depth {
    R18,
    R50,
}

impl Depth {
    fn blocks(self) -> [usize; 4] {
        match self {
            Depth::R18 => [2, 2, 2, 2],
            Depth::R50 => [3, 4, 6, 3],
        }
    }
    fn expansion(self) -> usize {
        match self {
            Depth::R18 => 1,
            Depth::R50 => 4,
        }
    }
    /// Channels of the stem and of each stage's output.
    pub fn channels(self) -> [usize; 5] {
        let e = self.expansion();
        [64, 64 * e, 128 * e, 256 * e, 512 * e]
    }
}

/// The encoder: stem (7x7 stride 2, batch norm, ReLU), 3x3 max pool, four stages.
#[derive(Module, Debug)]
pub struct Encoder {
    stem: Conv2d,
    stem_bn: BatchNorm,
    stages: Vec<Vec<Block>>,
}

impl Encoder {
    pub fn new(depth: Depth, in_channels: usize, device: &Device) -> Encoder {
        let e = depth.expansion();
        let mut cin = 64;
        let stages = depth
            .blocks()
            .iter()
            .enumerate()
            .map(|(s, &n)| {
                let width = 64 << s;
                let cout = width * e;
                (0..n)
                    .map(|b| {
                        let stride = if b == 0 && s > 0 { 2 } else { 1 };
                        let needs_down = b == 0 && (stride != 1 || cin != cout);
                        let block = if e == 1 {
                            Block {
                                conv1: conv(cin, width, 3, stride, false, device),
                                bn1: bn(width, device),
                                conv2: conv(width, width, 3, 1, false, device),
                                bn2: bn(width, device),
                                conv3: None,
                                bn3: None,
                                down: needs_down.then(|| conv(cin, cout, 1, stride, false, device)),
                                down_bn: needs_down.then(|| bn(cout, device)),
                            }
                        } else {
                            Block {
                                conv1: conv(cin, width, 1, 1, false, device),
                                bn1: bn(width, device),
                                conv2: conv(width, width, 3, stride, false, device),
                                bn2: bn(width, device),
                                conv3: Some(conv(width, cout, 1, 1, false, device)),
                                bn3: Some(bn(cout, device)),
                                down: needs_down.then(|| conv(cin, cout, 1, stride, false, device)),
                                down_bn: needs_down.then(|| bn(cout, device)),
                            }
                        };
                        cin = cout;
                        block
                    })
                    .collect()
            })
            .collect();
        Encoder {
            stem: conv(in_channels, 64, 7, 2, false, device),
            stem_bn: bn(64, device),
            stages,
        }
    }

    /// The stem's output (1/2 resolution) and each stage's (1/4, 1/8, 1/16, 1/32).
    pub fn forward(&self, x: Tensor<4>) -> Vec<Tensor<4>> {
        let x = relu(self.stem_bn.forward(self.stem.forward(x)));
        let mut feats = vec![x.clone()];
        let mut x = max_pool(x, 3);
        for stage in &self.stages {
            for block in stage {
                x = block.forward(x);
            }
            feats.push(x.clone());
        }
        feats
    }
}

/// [`Encoder`]'s cost on an `h x w` input; returns the sizes of the five feature maps.
pub fn encoder_cost(
    cost: &mut Cost,
    depth: Depth,
    in_channels: usize,
    hw: (usize, usize),
) -> Vec<(usize, usize)> {
    let e = depth.expansion();
    let mut s = cost.conv(in_channels, 64, 7, 2, 3, false, hw);
    cost.batch_norm(64);
    let mut sizes = vec![s];
    s = pool(3, 2, 1, s);
    let mut cin = 64;
    for (st, &n) in depth.blocks().iter().enumerate() {
        let width = 64 << st;
        let cout = width * e;
        for b in 0..n {
            let stride = if b == 0 && st > 0 { 2 } else { 1 };
            let needs_down = b == 0 && (stride != 1 || cin != cout);
            let out = if e == 1 {
                let o = cost.conv(cin, width, 3, stride, 1, false, s);
                cost.batch_norm(width);
                cost.conv(width, width, 3, 1, 1, false, o);
                cost.batch_norm(width);
                o
            } else {
                cost.conv(cin, width, 1, 1, 0, false, s);
                cost.batch_norm(width);
                let o = cost.conv(width, width, 3, stride, 1, false, s);
                cost.batch_norm(width);
                cost.conv(width, cout, 1, 1, 0, false, o);
                cost.batch_norm(cout);
                o
            };
            if needs_down {
                cost.conv(cin, cout, 1, stride, 0, false, s);
                cost.batch_norm(cout);
            }
            s = out;
            cin = cout;
        }
        sizes.push(s);
    }
    sizes
}
