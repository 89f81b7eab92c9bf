//! Training: the Pix2Pix-style adversarial step (used by `pix2pix`, `pix2pix-flow` and `ours`, with
//! the perceptual discriminator for `ours`), the CycleGAN step, the feature CNN's proxy-task
//! pretraining, and checkpoints that resume bit-for-bit.
//!
//! Optimiser: Adam with Pix2Pix's settings (learning rate 2e-4, beta1 0.5, beta2 0.999), constant
//! learning rate. The generator and every discriminator have their own optimiser. One step on a batch
//! updates the discriminators first (on the detached estimate), then the generator against the
//! updated discriminators, as Pix2Pix does. Models are built directly on the autodiff device, so batch
//! norm trains with batch statistics.

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Bytes, Distribution};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::NetError;
use crate::config::{ModelKind, NetConfig};
use crate::cycle::ResnetGen;
use crate::disc::{FeatureCnn, PROXY_CLASSES, PatchGan, PerceptualDisc};
use crate::input::{NetInput, has_flow_map, stack};
use crate::io::Container;
use crate::loss::{self, LossWeights};
use crate::model::{Generator, module_from_blob, module_to_blob};

/// How long and how to train.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub beta1: f32,
    pub beta2: f32,
    /// Seed of the weight initialisation and of the batch order.
    pub seed: u64,
    pub weights: LossWeights,
    /// Width of the perceptual discriminator's feature CNN.
    pub feature_width: usize,
    /// Epochs of the feature CNN's proxy-task pretraining.
    pub feature_epochs: usize,
    /// CycleGAN's cycle-consistency and identity weights (its paper: 10 and 5).
    pub cycle_weight: f32,
    pub identity_weight: f32,
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule {
            epochs: 10,
            batch: 8,
            lr: 2e-4,
            beta1: 0.5,
            beta2: 0.999,
            seed: 1,
            weights: LossWeights::default(),
            feature_width: 16,
            feature_epochs: 2,
            cycle_weight: 10.0,
            identity_weight: 5.0,
        }
    }
}

/// Encoded training samples in memory.
#[derive(Clone, Debug, Default)]
pub struct TrainSet {
    pub size: usize,
    pub inputs: Vec<NetInput>,
    /// Depth targets in the network's encoding (`input::depth_target`), `size * size` each.
    pub targets: Vec<Vec<f32>>,
    /// Proxy-task class of each sample (its map, `0..4`).
    pub classes: Vec<usize>,
}

impl TrainSet {
    pub fn len(&self) -> usize {
        self.inputs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }

    /// `(image, flow, target)` tensors of the samples `idx`.
    pub fn batch(
        &self,
        idx: &[usize],
        with_flow: bool,
        device: &Device,
    ) -> (Tensor<4>, Option<Tensor<4>>, Tensor<4>) {
        let s = self.size;
        let image = stack(
            &idx.iter()
                .map(|&i| self.inputs[i].image.as_slice())
                .collect::<Vec<_>>(),
            3,
            s,
            device,
        );
        let flow = with_flow.then(|| {
            stack(
                &idx.iter()
                    .map(|&i| self.inputs[i].flow.as_slice())
                    .collect::<Vec<_>>(),
                2,
                s,
                device,
            )
        });
        let target = stack(
            &idx.iter()
                .map(|&i| self.targets[i].as_slice())
                .collect::<Vec<_>>(),
            1,
            s,
            device,
        );
        (image, flow, target)
    }
}

/// The batches of one epoch: a seeded shuffle (seed, epoch), the last partial batch dropped when it
/// is smaller than half a batch.
pub fn epoch_batches(n: usize, batch: usize, seed: u64, epoch: usize) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng =
        ChaCha8Rng::seed_from_u64(seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    order.shuffle(&mut rng);
    order
        .chunks(batch.max(1))
        .filter(|c| c.len() * 2 >= batch.min(n).max(1))
        .map(|c| c.to_vec())
        .collect()
}

/// A second, independent permutation for CycleGAN's unpaired depth samples.
pub fn unpaired_partners(batch: &[usize], n: usize, seed: u64, step: u64) -> Vec<usize> {
    let mut rng =
        ChaCha8Rng::seed_from_u64(seed ^ 0x5eed ^ step.wrapping_mul(0xa076_1d64_78bd_642f));
    batch.iter().map(|_| rng.random_range(0..n)).collect()
}

/// Named scalar losses of one step.
pub type Losses = Vec<(&'static str, f64)>;

fn scalar(t: &Tensor<1>) -> f64 {
    t.clone().into_scalar::<f32>() as f64
}

fn adam(s: &Schedule) -> ModuleOptimizer {
    AdamConfig::new()
        .with_beta_1(s.beta1)
        .with_beta_2(s.beta2)
        .init()
}

fn opt_to_blob(o: &ModuleOptimizer) -> Result<Vec<u8>, NetError> {
    o.into_bytes()
        .map(|b| b.to_vec())
        .map_err(|e| NetError::Burn(format!("cannot serialise an optimiser: {e}")))
}

fn opt_from_blob(
    s: &Schedule,
    blob: &[u8],
    path: &std::path::Path,
    name: &str,
) -> Result<ModuleOptimizer, NetError> {
    adam(s)
        .from_bytes(Bytes::from_bytes_vec(blob.to_vec()))
        .map_err(|e| NetError::Weights {
            path: path.to_path_buf(),
            problem: format!("optimiser state `{name}` is not valid: {e}"),
        })
}

/// The perceptual discriminator with its frozen feature CNN.
pub struct Perceptual {
    pub features: FeatureCnn,
    pub disc: PerceptualDisc,
    opt: ModuleOptimizer,
}

/// Pix2Pix-style training of a U-Net generator (`pix2pix`, `pix2pix-flow`, `ours`).
pub struct GanTrainer {
    pub cfg: NetConfig,
    pub schedule: Schedule,
    pub generator: Generator,
    pub disc: PatchGan,
    pub perceptual: Option<Perceptual>,
    opt_g: ModuleOptimizer,
    opt_d: ModuleOptimizer,
    device: Device,
}

#[derive(Module, Debug)]
pub struct CyclePair {
    /// RGB -> depth (the estimator).
    pub ab: Generator,
    /// Depth -> RGB.
    pub ba: ResnetGen,
}

#[derive(Module, Debug)]
pub struct DiscPair {
    /// Judges RGB images.
    pub a: PatchGan,
    /// Judges depth images.
    pub b: PatchGan,
}

/// CycleGAN training: two generators, two discriminators, least-squares adversarial losses.
pub struct CycleTrainer {
    pub cfg: NetConfig,
    pub schedule: Schedule,
    pub gens: CyclePair,
    pub discs: DiscPair,
    opt_g: ModuleOptimizer,
    opt_d: ModuleOptimizer,
    device: Device,
}

/// Either trainer, with the epoch/step counters a checkpoint stores.
pub enum Trainer {
    Gan(Box<GanTrainer>),
    Cycle(Box<CycleTrainer>),
}

impl GanTrainer {
    fn new(
        cfg: &NetConfig,
        schedule: &Schedule,
        features: Option<FeatureCnn>,
        device: &Device,
    ) -> Self {
        let perceptual = features.map(|f| {
            let f = f.freeze();
            Perceptual {
                disc: PerceptualDisc::new(f.feature_channels(), cfg.ndf, device),
                features: f,
                opt: adam(schedule),
            }
        });
        GanTrainer {
            cfg: cfg.clone(),
            schedule: schedule.clone(),
            generator: Generator::new(cfg, device),
            disc: PatchGan::new(4, cfg.ndf, 3, false, device),
            perceptual,
            opt_g: adam(schedule),
            opt_d: adam(schedule),
            device: device.clone(),
        }
    }

    fn step(&mut self, set: &TrainSet, idx: &[usize]) -> Losses {
        let lr = self.schedule.lr;
        let (x, flow, y) = set.batch(idx, has_flow_map(&self.cfg), &self.device);
        let fake = self.generator.forward(x.clone(), flow);

        let d_real = self
            .disc
            .forward(Tensor::cat(vec![x.clone(), y.clone()], 1));
        let d_fake = self
            .disc
            .forward(Tensor::cat(vec![x.clone(), fake.clone().detach()], 1));
        let loss_d = loss::discriminator(d_real, d_fake);
        let grads = GradientsParams::from_grads(loss_d.backward(), &self.disc);
        self.disc = self.opt_d.step(lr, self.disc.clone(), grads);
        let mut out: Losses = vec![("d", scalar(&loss_d))];

        if let Some(p) = &mut self.perceptual {
            let real = p.disc.forward(p.features.features(y.clone()));
            let fake_p = p.disc.forward(p.features.features(fake.clone().detach()));
            let loss_p = loss::discriminator(real, fake_p);
            let grads = GradientsParams::from_grads(loss_p.backward(), &p.disc);
            p.disc = p.opt.step(lr, p.disc.clone(), grads);
            out.push(("d_p", scalar(&loss_p)));
        }

        let g_fake = self.disc.forward(Tensor::cat(vec![x, fake.clone()], 1));
        let p_fake = self
            .perceptual
            .as_ref()
            .map(|p| p.disc.forward(p.features.features(fake.clone())));
        let (total, cgan, lp, l1) =
            loss::generator_total(self.schedule.weights, g_fake, p_fake, fake, y);
        let grads = GradientsParams::from_grads(total.backward(), &self.generator);
        self.generator = self.opt_g.step(lr, self.generator.clone(), grads);
        out.push(("g", scalar(&total)));
        out.push(("g_cgan", scalar(&cgan)));
        if let Some(lp) = &lp {
            out.push(("g_p", scalar(lp)));
        }
        out.push(("l1", scalar(&l1)));
        out
    }
}

impl CycleTrainer {
    fn new(cfg: &NetConfig, schedule: &Schedule, device: &Device) -> Self {
        CycleTrainer {
            cfg: cfg.clone(),
            schedule: schedule.clone(),
            gens: CyclePair {
                ab: Generator::new(cfg, device),
                ba: ResnetGen::new(1, 3, cfg.ngf, cfg.resnet_blocks, device),
            },
            discs: DiscPair {
                a: PatchGan::new(3, cfg.ndf, 3, true, device),
                b: PatchGan::new(1, cfg.ndf, 3, true, device),
            },
            opt_g: adam(schedule),
            opt_d: adam(schedule),
            device: device.clone(),
        }
    }

    /// One step on RGB images `idx` and the unpaired depth maps `partners`.
    fn step(&mut self, set: &TrainSet, idx: &[usize], partners: &[usize]) -> Losses {
        let lr = self.schedule.lr;
        let s = &self.schedule;
        let (a, _, _) = set.batch(idx, false, &self.device);
        let (_, _, b) = set.batch(partners, false, &self.device);
        let g = &self.gens;
        let fake_b = g.ab.forward(a.clone(), None);
        let rec_a = g.ba.forward(fake_b.clone());
        let fake_a = g.ba.forward(b.clone());
        let rec_b = g.ab.forward(fake_a.clone(), None);
        let idt_b = g.ab.forward(b.clone().repeat_dim(1, 3), None);
        let idt_a = g.ba.forward(a.clone().mean_dim(1));

        let adv = loss::mse_to(self.discs.b.forward(fake_b.clone()), 1.0)
            + loss::mse_to(self.discs.a.forward(fake_a.clone()), 1.0);
        let cycle = loss::l1(rec_a, a.clone()) + loss::l1(rec_b, b.clone());
        let idt = loss::l1(idt_b, b.clone()) + loss::l1(idt_a, a.clone());
        let total = adv.clone()
            + cycle.clone().mul_scalar(s.cycle_weight)
            + idt.clone().mul_scalar(s.identity_weight);
        let grads = GradientsParams::from_grads(total.backward(), &self.gens);
        self.gens = self.opt_g.step(lr, self.gens.clone(), grads);

        let d = &self.discs;
        let loss_d = (loss::mse_to(d.b.forward(b), 1.0)
            + loss::mse_to(d.b.forward(fake_b.detach()), 0.0)
            + loss::mse_to(d.a.forward(a), 1.0)
            + loss::mse_to(d.a.forward(fake_a.detach()), 0.0))
        .mul_scalar(0.5);
        let grads = GradientsParams::from_grads(loss_d.backward(), &self.discs);
        self.discs = self.opt_d.step(lr, self.discs.clone(), grads);
        vec![
            ("g", scalar(&total)),
            ("g_adv", scalar(&adv)),
            ("cycle", scalar(&cycle)),
            ("idt", scalar(&idt)),
            ("d", scalar(&loss_d)),
        ]
    }
}

impl Trainer {
    /// A fresh trainer. `features` is the pretrained feature CNN, required exactly when the
    /// configuration trains with the perceptual discriminator.
    pub fn new(
        cfg: &NetConfig,
        schedule: &Schedule,
        features: Option<FeatureCnn>,
        device: &Device,
    ) -> Result<Trainer, NetError> {
        cfg.validate()?;
        if schedule.batch == 0 || schedule.epochs == 0 {
            return Err(NetError::Config(
                "batch size and epochs must be at least 1".into(),
            ));
        }
        device.seed(schedule.seed);
        match cfg.kind {
            ModelKind::Cyclegan => Ok(Trainer::Cycle(Box::new(CycleTrainer::new(
                cfg, schedule, device,
            )))),
            _ => {
                let perceptual = cfg.kind == ModelKind::Ours && cfg.perceptual;
                if perceptual != features.is_some() {
                    return Err(NetError::Config(
                        "the feature CNN is needed exactly when training with the perceptual discriminator"
                            .into(),
                    ));
                }
                Ok(Trainer::Gan(Box::new(GanTrainer::new(
                    cfg, schedule, features, device,
                ))))
            }
        }
    }

    pub fn config(&self) -> &NetConfig {
        match self {
            Trainer::Gan(t) => &t.cfg,
            Trainer::Cycle(t) => &t.cfg,
        }
    }

    /// One optimisation step on the samples `idx`; `step` numbers it (CycleGAN's unpaired sampling).
    pub fn step(&mut self, set: &TrainSet, idx: &[usize], step: u64) -> Losses {
        match self {
            Trainer::Gan(t) => t.step(set, idx),
            Trainer::Cycle(t) => {
                let partners = unpaired_partners(idx, set.len(), t.schedule.seed, step);
                t.step(set, idx, &partners)
            }
        }
    }

    /// The estimator network as it is now.
    pub fn generator(&self) -> Generator {
        match self {
            Trainer::Gan(t) => t.generator.clone(),
            Trainer::Cycle(t) => t.gens.ab.clone(),
        }
    }

    /// A warm start: the estimator's parameters are replaced by the `generator` blob of `file` (a
    /// weights file or a checkpoint, read from `path`, which labels errors); the discriminators, the
    /// other CycleGAN generator and every optimiser state stay as [`Trainer::new`] made them. The
    /// file's target encoding may differ from the trainer's (the parameters do not depend on it).
    pub fn warm_start(&mut self, file: &Container, path: &std::path::Path) -> Result<(), NetError> {
        let mut same = file.config.clone();
        same.encoding = self.config().encoding;
        if &same != self.config() {
            return Err(NetError::Weights {
                path: path.to_path_buf(),
                problem: format!(
                    "its network ({:?}) is not the one being trained ({:?})",
                    file.config,
                    self.config()
                ),
            });
        }
        let blob = file.blob("generator").ok_or_else(|| NetError::Weights {
            path: path.to_path_buf(),
            problem: "holds no `generator` blob".into(),
        })?;
        match self {
            Trainer::Gan(t) => {
                t.generator = module_from_blob(t.generator.clone(), blob, path, "generator")?;
            }
            Trainer::Cycle(t) => {
                t.gens.ab = module_from_blob(t.gens.ab.clone(), blob, path, "generator")?;
            }
        }
        Ok(())
    }

    /// Everything needed to resume: networks and optimiser states, plus `meta`.
    pub fn checkpoint(&self, meta: serde_json::Value) -> Result<Container, NetError> {
        let mut blobs = vec![("generator".to_string(), module_to_blob(self.generator())?)];
        match self {
            Trainer::Gan(t) => {
                blobs.push(("disc".into(), module_to_blob(t.disc.clone())?));
                blobs.push(("opt_g".into(), opt_to_blob(&t.opt_g)?));
                blobs.push(("opt_d".into(), opt_to_blob(&t.opt_d)?));
                if let Some(p) = &t.perceptual {
                    blobs.push(("features".into(), module_to_blob(p.features.clone())?));
                    blobs.push(("pdisc".into(), module_to_blob(p.disc.clone())?));
                    blobs.push(("opt_p".into(), opt_to_blob(&p.opt)?));
                }
            }
            Trainer::Cycle(t) => {
                blobs.push(("gen_ba".into(), module_to_blob(t.gens.ba.clone())?));
                blobs.push(("discs".into(), module_to_blob(t.discs.clone())?));
                blobs.push(("opt_g".into(), opt_to_blob(&t.opt_g)?));
                blobs.push(("opt_d".into(), opt_to_blob(&t.opt_d)?));
            }
        }
        Ok(Container {
            config: self.config().clone(),
            meta,
            blobs,
        })
    }

    /// Rebuild a trainer from [`Trainer::checkpoint`]'s container (read from `path`).
    pub fn resume(
        file: &Container,
        schedule: &Schedule,
        path: &std::path::Path,
        device: &Device,
    ) -> Result<Trainer, NetError> {
        let cfg = &file.config;
        let blob = |name: &str| {
            file.blob(name).ok_or_else(|| NetError::Weights {
                path: path.to_path_buf(),
                problem: format!("checkpoint holds no `{name}`"),
            })
        };
        match cfg.kind {
            ModelKind::Cyclegan => {
                let mut t = CycleTrainer::new(cfg, schedule, device);
                t.gens.ab = module_from_blob(t.gens.ab, blob("generator")?, path, "generator")?;
                t.gens.ba = module_from_blob(t.gens.ba, blob("gen_ba")?, path, "gen_ba")?;
                t.discs = module_from_blob(t.discs, blob("discs")?, path, "discs")?;
                t.opt_g = opt_from_blob(schedule, blob("opt_g")?, path, "opt_g")?;
                t.opt_d = opt_from_blob(schedule, blob("opt_d")?, path, "opt_d")?;
                Ok(Trainer::Cycle(Box::new(t)))
            }
            _ => {
                let features = match file.blob("features") {
                    Some(b) => Some(module_from_blob(
                        FeatureCnn::new(schedule.feature_width, device),
                        b,
                        path,
                        "features",
                    )?),
                    None => None,
                };
                let mut t = GanTrainer::new(cfg, schedule, features, device);
                t.generator = module_from_blob(t.generator, blob("generator")?, path, "generator")?;
                t.disc = module_from_blob(t.disc, blob("disc")?, path, "disc")?;
                t.opt_g = opt_from_blob(schedule, blob("opt_g")?, path, "opt_g")?;
                t.opt_d = opt_from_blob(schedule, blob("opt_d")?, path, "opt_d")?;
                if let Some(p) = &mut t.perceptual {
                    p.disc = module_from_blob(p.disc.clone(), blob("pdisc")?, path, "pdisc")?;
                    p.opt = opt_from_blob(schedule, blob("opt_p")?, path, "opt_p")?;
                }
                Ok(Trainer::Gan(Box::new(t)))
            }
        }
    }
}

/// Pretrain the perceptual discriminator's feature CNN on the proxy task (which map a depth image
/// comes from), with cross-entropy and Adam. Returns the network and the last epoch's accuracy.
pub fn pretrain_features(
    set: &TrainSet,
    schedule: &Schedule,
    device: &Device,
    mut progress: impl FnMut(usize, usize, f64),
) -> (FeatureCnn, f64) {
    device.seed(schedule.seed ^ 0xfea7);
    let mut net = FeatureCnn::new(schedule.feature_width, device);
    let mut opt = AdamConfig::new().init();
    let mut accuracy = 0.0;
    for epoch in 0..schedule.feature_epochs {
        let batches = epoch_batches(set.len(), schedule.batch, schedule.seed ^ 0xfea7, epoch);
        let (mut right, mut seen) = (0usize, 0usize);
        for (k, idx) in batches.iter().enumerate() {
            let (_, _, depth) = set.batch(idx, false, device);
            let classes: Vec<i64> = idx.iter().map(|&i| set.classes[i] as i64).collect();
            let onehot = Tensor::<2>::from_data(
                burn::tensor::TensorData::new(
                    classes
                        .iter()
                        .flat_map(|&c| {
                            (0..PROXY_CLASSES as i64).map(move |j| (j == c) as u8 as f32)
                        })
                        .collect::<Vec<f32>>(),
                    [idx.len(), PROXY_CLASSES],
                ),
                device,
            );
            let logits = net.classify(depth);
            let pred: Vec<i64> = logits
                .clone()
                .argmax(1)
                .into_data()
                .convert::<i64>()
                .try_into_vec::<i64>()
                .unwrap_or_default();
            right += pred.iter().zip(&classes).filter(|(p, c)| p == c).count();
            seen += idx.len();
            let loss = (log_softmax(logits, 1) * onehot).sum_dim(1).mean().neg();
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = opt.step(1e-3, net, grads);
            progress(epoch, k, scalar(&loss));
        }
        accuracy = right as f64 / seen.max(1) as f64;
    }
    (net, accuracy)
}

/// A tensor of uniform noise, for tests and benchmarks.
pub fn random_input(shape: [usize; 4], device: &Device) -> Tensor<4> {
    Tensor::random(shape, Distribution::Uniform(-1.0, 1.0), device)
}
