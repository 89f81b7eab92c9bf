//! The seven networks of the paper's inference-time comparison (Tables 3 and 4), behind one type,
//! with parameter and MAC counts and a timing protocol.
//!
//! Four are the learned methods simrun flies (built here at their published widths, not the flown
//! ones); three exist only for the comparison and are never trained or flown: Eigen et al. 2014
//! ([`eigen`]), Kuznietsov et al. 2017 ([`kuznietsov`]) and Yang (Xin) et al. 2019 ([`xin`]). Each
//! file says what its paper fixes and what we decided. Timing does not depend on the weights, so all
//! seven run with freshly initialised ones. [`run`] is a whole `simrun bench-nets` run.

pub mod bench;
pub mod cost;
pub mod eigen;
pub mod kuznietsov;
pub mod resnet;
pub mod run;
pub mod table;
pub mod xin;

use burn::prelude::*;

use crate::config::{ModelKind, NetConfig};
use crate::model::Generator;
use crate::unet::level_channels;
use cost::Cost;

/// A row of Tables 3 and 4, in the paper's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Network {
    Eigen,
    Pix2pix,
    Pix2pixFlow,
    Cyclegan,
    Xin,
    Kuznietsov,
    Ours,
}

/// The paper's inference times, ms: Jetson Nano, Jetson Xavier NX, RTX 2070 SUPER.
pub type PaperTimes = simrun_paper::Times;

impl Network {
    pub const ALL: [Network; 7] = [
        Network::Eigen,
        Network::Pix2pix,
        Network::Pix2pixFlow,
        Network::Cyclegan,
        Network::Xin,
        Network::Kuznietsov,
        Network::Ours,
    ];

    /// Short name (`--nets`).
    pub fn name(self) -> &'static str {
        match self {
            Network::Eigen => "eigen",
            Network::Pix2pix => "pix2pix",
            Network::Pix2pixFlow => "pix2pix-flow",
            Network::Cyclegan => "cyclegan",
            Network::Xin => "xin",
            Network::Kuznietsov => "kuznietsov",
            Network::Ours => "ours",
        }
    }

    pub fn from_name(name: &str) -> Option<Network> {
        Network::ALL.into_iter().find(|n| n.name() == name)
    }

    /// Networks by name (all of them for an empty list); an unknown name is an error listing them.
    pub fn parse_list(names: &[String]) -> Result<Vec<Network>, String> {
        if names.is_empty() {
            return Ok(Network::ALL.to_vec());
        }
        names
            .iter()
            .map(|n| {
                Network::from_name(n).ok_or_else(|| {
                    let known = Network::ALL.map(|n| n.name()).join(", ");
                    format!("unknown network `{n}` (one of: {known})")
                })
            })
            .collect()
    }

    /// The row's label in the paper's tables.
    pub fn paper_label(self) -> &'static str {
        match self {
            Network::Eigen => "Eigen et al. [19]",
            Network::Pix2pix => "Shimada et al. [33] (`pix2pix`)",
            Network::Pix2pixFlow => "Shimada et al. [34] (`pix2pix-flow`)",
            Network::Cyclegan => "CycleGAN [46]",
            Network::Xin => "Xin et al. [36]",
            Network::Kuznietsov => "Kuznietsov et al. [18]",
            Network::Ours => "Ours",
        }
    }

    /// The learned method this network is, if simrun flies it.
    pub fn kind(self) -> Option<ModelKind> {
        match self {
            Network::Pix2pix => Some(ModelKind::Pix2pix),
            Network::Pix2pixFlow => Some(ModelKind::Pix2pixFlow),
            Network::Cyclegan => Some(ModelKind::Cyclegan),
            Network::Ours => Some(ModelKind::Ours),
            _ => None,
        }
    }

    /// The row of a learned method simrun flies.
    pub const fn of_kind(kind: ModelKind) -> Network {
        match kind {
            ModelKind::Pix2pix => Network::Pix2pix,
            ModelKind::Pix2pixFlow => Network::Pix2pixFlow,
            ModelKind::Cyclegan => Network::Cyclegan,
            ModelKind::Ours => Network::Ours,
        }
    }

    /// Table 3 (AirSim, 256x256) of the paper ([`simrun_paper::TABLE3`]). The methods'
    /// `--latency-profile` reads it too.
    pub fn paper_table3(self) -> PaperTimes {
        simrun_paper::table3(self.name())
            .expect("the paper's Table 3 has every network of the comparison")
    }

    /// Table 4 (KITTI, 256x1024) of the paper ([`simrun_paper::TABLE4`]).
    pub fn paper_table4(self) -> PaperTimes {
        simrun_paper::table4(self.name())
            .expect("the paper's Table 4 has every network of the comparison")
    }

    /// The configuration of a flown method's network at an `h x w` input (`h <= w`, powers of two):
    /// the U-Net gets `log2(h)` levels, so its bottleneck is `1 x w/h`.
    pub fn config(self, h: usize, ngf: usize) -> Option<NetConfig> {
        self.kind().map(|k| NetConfig::new(k, h, ngf))
    }
}

/// Widths of the flown methods' networks in the comparison: Pix2Pix's and CycleGAN's published 64
/// (the paper reproduces "the networks from published papers"). simrun flies them at 16.
pub const PUBLISHED_NGF: usize = 64;

/// One built network of the comparison (one at a time: the variants' sizes do not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum ZooNet {
    Generator(Generator),
    Eigen(eigen::Eigen),
    Kuznietsov(kuznietsov::Kuznietsov),
    Xin(xin::Xin),
}

impl ZooNet {
    /// Build `net` for `h x w` inputs (powers of two, `32 <= h <= w`: the U-Nets halve `h` down to 1,
    /// Eigen et al.'s coarse net needs both divisible by 32); the flown methods at width `ngf`.
    pub fn new(net: Network, h: usize, w: usize, ngf: usize, device: &Device) -> ZooNet {
        match net {
            Network::Eigen => ZooNet::Eigen(eigen::Eigen::new(h, w, device)),
            Network::Kuznietsov => ZooNet::Kuznietsov(kuznietsov::Kuznietsov::new(device)),
            Network::Xin => ZooNet::Xin(xin::Xin::new(device)),
            _ => ZooNet::Generator(Generator::new(
                &net.config(h, ngf).expect("a flown method"),
                device,
            )),
        }
    }

    /// One forward pass on the inputs [`inputs`] made for `net`.
    pub fn forward(&self, inputs: &Inputs) -> Tensor<4> {
        match self {
            ZooNet::Generator(g) => g.forward(inputs.image.clone(), inputs.extra.clone()),
            ZooNet::Eigen(n) => n.forward(inputs.image.clone()),
            ZooNet::Kuznietsov(n) => n.forward(inputs.image.clone()),
            ZooNet::Xin(n) => n.forward(
                inputs.image.clone(),
                inputs.extra.clone().expect("sparse depth"),
            ),
        }
    }
}

/// A network's inputs: the image `[1, 3, h, w]` and, for `ours` the flow map `[1, 2, h, w]`, for
/// Xin et al. the sparse depth `[1, 1, h, w]`.
#[derive(Clone, Debug)]
pub struct Inputs {
    pub image: Tensor<4>,
    pub extra: Option<Tensor<4>>,
}

/// Deterministic inputs in the networks' value ranges (image and flow in `[-1, 1]`; sparse depth on
/// about 1 % of the pixels). Timing does not depend on the values.
pub fn inputs(net: Network, h: usize, w: usize, device: &Device) -> Inputs {
    let wave = |c: usize| -> Vec<f32> {
        (0..c * h * w)
            .map(|i| ((i as f32 * 0.618).fract() * 2.0 - 1.0) * 0.9)
            .collect()
    };
    let t =
        |v: Vec<f32>, c: usize| Tensor::<4>::from_data(TensorData::new(v, [1, c, h, w]), device);
    let extra = match net {
        Network::Ours => Some(t(wave(2), 2)),
        Network::Xin => Some(t(
            (0..h * w)
                .map(|i| if i % 97 == 0 { 0.3 } else { 0.0 })
                .collect(),
            1,
        )),
        _ => None,
    };
    Inputs {
        image: t(wave(3), 3),
        extra,
    }
}

/// Parameters and MACs of `net` at `h x w` (the flown methods at width `ngf`).
pub fn cost(net: Network, h: usize, w: usize, ngf: usize) -> Cost {
    match net {
        Network::Eigen => eigen::cost(h, w),
        Network::Kuznietsov => kuznietsov::cost(h, w),
        Network::Xin => xin::cost(h, w),
        Network::Cyclegan => resnet_gen_cost(&net.config(h, ngf).unwrap(), h, w),
        _ => unet_cost(&net.config(h, ngf).unwrap(), h, w),
    }
}

/// Mirrors [`crate::unet::UNet::new`] and its forward pass.
fn unet_cost(cfg: &NetConfig, h: usize, w: usize) -> Cost {
    let mut c = Cost::default();
    let n = cfg.levels();
    let ch = |i: usize| level_channels(cfg.ngf, i);
    let mut s = (h, w);
    let mut sizes = Vec::new();
    for i in 1..=n {
        let cin = if i == 1 { cfg.in_channels() } else { ch(i - 1) };
        s = c.conv(cin, ch(i), 4, 2, 1, true, s);
        if i != 1 && i != n {
            c.batch_norm(ch(i));
        }
        sizes.push(s);
    }
    if cfg.kind == ModelKind::Ours && cfg.attention {
        let a = c.conv(2, cfg.ngf, 4, 2, 1, true, (h, w));
        c.batch_norm(cfg.ngf);
        c.conv(cfg.ngf, ch(crate::unet::ATTENTION_LEVEL), 4, 2, 1, true, a);
    }
    for i in (1..=n).rev() {
        let cin = if i == n || !cfg.skips {
            ch(i)
        } else {
            2 * ch(i)
        };
        let cout = if i == 1 { 1 } else { ch(i - 1) };
        s = c.convt(cin, cout, 4, 2, 1, 0, s);
        if i != 1 {
            c.batch_norm(cout);
        }
    }
    debug_assert_eq!(s, (h, w));
    c
}

/// Mirrors [`crate::cycle::ResnetGen::new`] (3 channels in, 1 out).
fn resnet_gen_cost(cfg: &NetConfig, h: usize, w: usize) -> Cost {
    let mut c = Cost::default();
    let ngf = cfg.ngf;
    let mut s = c.conv(3, ngf, 7, 1, 3, true, (h, w));
    c.instance_norm(ngf);
    for k in 0..2 {
        s = c.conv(ngf << k, ngf << (k + 1), 3, 2, 1, true, s);
        c.instance_norm(ngf << (k + 1));
    }
    let wd = ngf * 4;
    for _ in 0..cfg.resnet_blocks {
        for _ in 0..2 {
            c.conv(wd, wd, 3, 1, 1, true, s);
            c.instance_norm(wd);
        }
    }
    for k in (0..2).rev() {
        s = c.convt(ngf << (k + 1), ngf << k, 3, 2, 1, 1, s);
        c.instance_norm(ngf << k);
    }
    c.conv(ngf, 1, 7, 1, 3, true, s);
    c
}
