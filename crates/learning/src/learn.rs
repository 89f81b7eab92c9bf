//! Training sessions and evaluation of the learned estimators (`simrun train`, `simrun eval`): a network
//! trained on a dataset directory with checkpoints every epoch and resume (a stop asked, Ctrl-C,
//! writes one at the next batch boundary, and resuming goes on from that batch), and weights files
//! judged on a split (paper eq. 7-9), with the paper's Tables 1 and 5 beside ours.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use simrun_dataset::{Dataset, SampleInfo, Split};
use simrun_harness::{Stop, Stopped};
use simrun_nets::burn::module::Module;
use simrun_nets::input::{
    Encoder, NetInput, depth_target, resize_depth_min, resize_nearest, resize_rgb, stack, to_metres,
};
use simrun_nets::io::Container;
use simrun_nets::model::{Generator, load_generator, save_generator};
use simrun_nets::train::{Schedule, TrainSet, Trainer, epoch_batches, pretrain_features};
use simrun_nets::{DepthEncoding, DepthMetrics, MetricsAcc, ModelKind, NetConfig};

// The feature CNN's proxy task has one class per map: a new map needs a new network head (and new
// weights), so the build stops here rather than train a head that cannot name it.
const _: () = assert!(
    simrun_maps::MAPS.len() == simrun_nets::disc::PROXY_CLASSES,
    "the feature CNN's proxy classes are the maps: update simrun_nets::disc::PROXY_CLASSES"
);

/// What to train, and how. With the `cli` feature it is also the command line's `simrun train`
/// arguments (the doc comments are their help).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct TrainSpec {
    /// Network: ours, pix2pix, pix2pix-flow or cyclegan.
    #[cfg_attr(feature = "cli", arg(long))]
    pub model: String,
    /// Dataset directory written by `simrun dataset`.
    #[cfg_attr(feature = "cli", arg(long))]
    pub data: PathBuf,
    /// More datasets whose training samples join --data's, in order (DAgger's aggregate: each
    /// round's recording added to the data); validation stays --data's, and --limit spreads over
    /// the whole. Repeat it for each.
    #[cfg_attr(feature = "cli", arg(long = "also-data", value_name = "DIR"))]
    pub also_data: Vec<PathBuf>,
    /// Run directory: checkpoint.bin (every epoch), log.jsonl, and the final weights.bin.
    #[cfg_attr(feature = "cli", arg(long))]
    pub out: Option<PathBuf>,
    /// Also copy the final weights here (e.g. results/models/ours.bin).
    #[cfg_attr(feature = "cli", arg(long))]
    pub weights: Option<PathBuf>,
    /// Network input size (square, power of two). Camera frames are resized to it.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 128))]
    pub size: usize,
    /// Generator base width.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 16))]
    pub ngf: usize,
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 10))]
    pub epochs: usize,
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 8))]
    pub batch: usize,
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 2e-4))]
    pub lr: f64,
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Use only N training samples, spread evenly over the split (all maps).
    #[cfg_attr(feature = "cli", arg(long))]
    pub limit: Option<usize>,
    /// Validation samples evaluated after each epoch (0: none).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 200))]
    pub val_limit: usize,
    /// Epochs of the perceptual discriminator's feature-CNN pretraining.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 2))]
    pub feature_epochs: usize,
    /// `ours` ablation: without the optical-flow attention block.
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_attention: bool,
    /// `ours` ablation: without skip connections.
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_skips: bool,
    /// `ours` ablation: without the perceptual discriminator.
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_perceptual: bool,
    /// Continue from the run directory's checkpoint (an epoch's, or the batch an interrupted
    /// epoch stopped at).
    #[cfg_attr(feature = "cli", arg(long))]
    pub resume: bool,
    /// Warm start from this weights file's network (e.g. results/models/ours.bin): its generator's
    /// parameters, with fresh discriminators, feature CNN and optimiser states. Epochs count on from
    /// the file's `epochs_done`, so --epochs is the total. Its target encoding may differ from
    /// --encoding (recorded in the header's `init`): the network then learns the new targets. With
    /// --resume and a checkpoint in --out, the checkpoint is continued; it must have been started
    /// from the same file.
    #[cfg_attr(feature = "cli", arg(long, value_name = "W.bin"))]
    pub init: Option<PathBuf>,
    /// Stop early once the best validation RMSE has improved by less than --plateau-min (a
    /// fraction of it) over the last N epochs (0: train all --epochs). Needs --val-limit > 0.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0, value_name = "N"))]
    pub plateau_epochs: usize,
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.02))]
    pub plateau_min: f64,
    /// Target encoding: `linear` (metres 0-255 mapped to [-1, 1], the paper's) or `log` (ln of
    /// metres 0.5-255 mapped to [-1, 1]). Recorded in the weights file; a resumed run must keep it.
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value = "linear", value_name = "linear|log")
    )]
    pub encoding: DepthEncoding,
}

impl TrainSpec {
    /// The network asked for: the model's, with the ablation switches, checked.
    pub fn network(&self) -> Result<NetConfig> {
        let kind = ModelKind::from_name(&self.model).with_context(|| {
            format!(
                "unknown network `{}`: one of pix2pix, pix2pix-flow, cyclegan, ours",
                self.model
            )
        })?;
        let mut cfg = NetConfig::new(kind, self.size, self.ngf);
        if self.no_attention || self.no_skips || self.no_perceptual {
            if kind != ModelKind::Ours {
                bail!("--no-attention, --no-skips and --no-perceptual are ablations of `ours`");
            }
            cfg.attention = !self.no_attention;
            cfg.skips = !self.no_skips;
            cfg.perceptual = !self.no_perceptual;
        }
        cfg.encoding = self.encoding;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The run directory: `--out`, else `runs/<network>` (`runs/ours-PA` for an ablation,
    /// `runs/ours-log` under the log encoding).
    pub fn run_dir(&self) -> Result<PathBuf> {
        if let Some(out) = &self.out {
            return Ok(out.clone());
        }
        let cfg = self.network()?;
        let tag = if cfg.kind == ModelKind::Ours && cfg.ablation_label() != "P+A+S" {
            format!("-{}", cfg.ablation_label().replace('+', ""))
        } else {
            String::new()
        };
        let enc = if cfg.encoding.is_linear() {
            String::new()
        } else {
            format!("-{}", cfg.encoding)
        };
        Ok(PathBuf::from(format!("runs/{}{tag}{enc}", cfg.kind.name())))
    }
}

/// Where a run stands on the plateau rule: `history` holds (epoch, validation RMSE), in epoch
/// order. The rule holds after the last epoch `e` when some epoch at or before `e - window` exists
/// and the best RMSE up to `e` is less than `min` (a fraction) below the best up to `e - window`.
pub fn plateaued(history: &[(usize, f64)], window: usize, min: f64) -> bool {
    let Some(&(last, _)) = history.last() else {
        return false;
    };
    if window == 0 || last < window {
        return false;
    }
    let best = |upto: usize| {
        history
            .iter()
            .filter(|(e, _)| *e <= upto)
            .map(|(_, r)| *r)
            .fold(None, |b: Option<f64>, r| Some(b.map_or(r, |b| b.min(r))))
    };
    match (best(last - window), best(last)) {
        (Some(then), Some(now)) => then - now < min * then,
        _ => false,
    }
}

/// The (epoch, validation RMSE) pairs of a run's `log.jsonl` (lines without validation skipped).
fn val_history(log: &Path) -> Result<Vec<(usize, f64)>> {
    let text = match std::fs::read_to_string(log) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", log.display())),
    };
    let mut out = vec![];
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{} line {}: not a JSON object", log.display(), i + 1))?;
        if let (Some(e), Some(r)) = (v["epoch"].as_u64(), v["val"]["rmse"].as_f64()) {
            out.push((e as usize, r));
        }
    }
    Ok(out)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum TableKind {
    /// One row per weights file, labelled by method (the paper's Table 1).
    Table1,
    /// One row per weights file, labelled by its ablation switches (Table 5).
    Table5,
}

/// How training and evaluation show their progress (the command line draws bars).
pub trait TrainProgress: Sync {
    /// A phase of `total` units (`unit`: "samples", "steps") starts.
    fn phase(&self, _label: &str, _total: usize, _unit: &str) {}
    /// One unit is done; `message`, when given, replaces the phase's label (running losses).
    fn advance(&self, _message: Option<&str>) {}
    /// The phase has ended.
    fn end_phase(&self) {}
    /// Something the user should read.
    fn note(&self, _message: &str) {}
}

/// Shows nothing.
pub struct Quiet;

impl TrainProgress for Quiet {}

/// What [`train`] made.
#[derive(Clone, Debug)]
pub struct Trained {
    pub config: NetConfig,
    pub epochs: usize,
    pub steps: u64,
    /// Seconds of training (over all sessions of a resumed run).
    pub wall_s: f64,
    /// The final weights file (the copy, when one was asked for).
    pub weights: PathBuf,
}

/// A sample encoded for a network, with its full-resolution ground truth for evaluation.
struct Encoded {
    input: NetInput,
    target: Vec<f32>,
    class: usize,
    /// Full-resolution ground truth and its width (kept for evaluation only).
    truth: Option<(Vec<f32>, usize)>,
}

/// Load and encode samples in parallel (PNG decoding and optical flow dominate).
fn encode_samples(
    data: &Dataset,
    infos: &[&SampleInfo],
    cfg: &NetConfig,
    keep_truth: bool,
    progress: &dyn TrainProgress,
    what: &str,
) -> Result<Vec<Encoded>> {
    progress.phase(&format!("loading {what}"), infos.len(), "samples");
    let out: Result<Vec<Encoded>> = infos
        .par_iter()
        .map_init(
            || Encoder::new(cfg),
            |enc, info| {
                let s = data.load(info)?;
                let small = |rgb: &[u8]| resize_rgb(rgb, s.width, s.height, cfg.size);
                let input = enc.encode(Some(&small(&s.prev_rgb)), &small(&s.rgb))?;
                let target = depth_target(
                    &resize_depth_min(&s.depth, s.width, s.height, cfg.size),
                    cfg.encoding,
                );
                // The proxy task's class is the map's place in the one map list; a sample of a map
                // simrun does not know is an error, never silently class 0.
                let class = simrun_maps::index_of(&info.map)
                    .with_context(|| format!("dataset sample of map `{}`", info.map))?;
                progress.advance(None);
                Ok(Encoded {
                    input,
                    target,
                    class,
                    truth: keep_truth.then_some((s.depth, s.width)),
                })
            },
        )
        .collect();
    progress.end_phase();
    out
}

/// The samples of `split`; with a `limit`, that many spread evenly over the split (the manifest lists
/// samples map by map, so its first N would all be Blocks).
pub(crate) fn take(data: &Dataset, split: Split, limit: Option<usize>) -> Vec<&SampleInfo> {
    spread(data.samples(split), limit)
}

/// With a `limit` below its length, that many of `v` spread evenly over it; else all of it.
fn spread<T: Copy>(v: Vec<T>, limit: Option<usize>) -> Vec<T> {
    match limit {
        Some(n) if n < v.len() => (0..n).map(|i| v[i * v.len() / n]).collect(),
        _ => v,
    }
}

/// Metrics of `net` on encoded samples, at the camera's full resolution (the estimate is resized back
/// with nearest neighbour, as in the closed loop).
fn evaluate(net: &Generator, cfg: &NetConfig, samples: &[Encoded]) -> DepthMetrics {
    let device = simrun_nets::cpu();
    let net = net.valid();
    let s = cfg.size;
    let mut acc = MetricsAcc::default();
    let mut full = Vec::new();
    for chunk in samples.chunks(8) {
        let images: Vec<&[f32]> = chunk.iter().map(|e| e.input.image.as_slice()).collect();
        let flows: Vec<&[f32]> = chunk.iter().map(|e| e.input.flow.as_slice()).collect();
        let flow = (!chunk[0].input.flow.is_empty()).then(|| stack(&flows, 2, s, &device));
        let out = net
            .forward(stack(&images, 3, s, &device), flow)
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 output");
        for (k, e) in chunk.iter().enumerate() {
            let metres: Vec<f32> = out[k * s * s..(k + 1) * s * s]
                .iter()
                .map(|&v| to_metres(v, cfg.encoding))
                .collect();
            let (truth, width) = e
                .truth
                .as_ref()
                .expect("evaluation samples keep their ground truth");
            resize_nearest(&metres, s, *width, truth.len() / width, &mut full);
            acc.add(&full, truth);
        }
    }
    acc.finish()
}

pub fn metrics_line(m: &DepthMetrics) -> String {
    format!(
        "RMSE {:.3} m  Rel {:.3}  d1 {:.3}  d2 {:.3}  d3 {:.3}  ({} px)",
        m.rmse, m.rel, m.delta1, m.delta2, m.delta3, m.pixels
    )
}

/// How far an epoch stopped part way had gone: what a checkpoint written at a batch boundary
/// records (its meta's `partial`, beside `epoch`, the epochs finished before it).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Partial {
    /// Batches of the epoch taken.
    batches: usize,
    /// The epoch's loss sums over those batches, by name in the trainer's order.
    sums: Vec<(String, f64)>,
    /// Seconds spent on the epoch so far.
    epoch_s: f64,
}

impl Partial {
    /// The `partial` of a checkpoint's meta (`None`: the checkpoint is an epoch's).
    fn of(meta: &serde_json::Value) -> Result<Option<Partial>> {
        match meta.get("partial") {
            None | Some(serde_json::Value::Null) => Ok(None),
            Some(v) => Ok(Some(serde_json::from_value(v.clone())?)),
        }
    }
}

/// Train the network of `a` (or continue its run with `resume`). Once `stop` is asked, the step
/// being taken finishes, a checkpoint of the batch reached is written, and the error is a
/// [`Stopped`] naming it: `resume` then takes the epoch up at its next batch, to the same weights as
/// an uninterrupted run (the steps are deterministic and the checkpoint holds every optimiser state
/// and the epoch's running loss sums).
pub fn train(a: &TrainSpec, progress: &dyn TrainProgress, stop: &Stop) -> Result<Trained> {
    let cfg = a.network()?;
    let kind = cfg.kind;
    let schedule = Schedule {
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        feature_epochs: a.feature_epochs,
        ..Schedule::default()
    };
    let out = a.run_dir()?;
    let ckpt_path = out.join("checkpoint.bin");
    let log_path = out.join("log.jsonl");
    if ckpt_path.exists() && !a.resume {
        bail!(
            "{} exists: pass --resume to continue that run, or choose another --out",
            ckpt_path.display()
        );
    }
    if a.plateau_epochs > 0 && a.val_limit == 0 {
        bail!("--plateau-epochs needs validation samples (--val-limit > 0)");
    }
    if !(a.plateau_min > 0.0 && a.plateau_min < 1.0) {
        bail!(
            "--plateau-min {}: a fraction between 0 and 1 (0.02 is 2 %)",
            a.plateau_min
        );
    }
    // The warm start's file, read (and checked against the network asked for) before any data.
    let init = match &a.init {
        None => None,
        Some(path) => {
            let bytes =
                std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            let file = Container::from_bytes(&bytes, path)?;
            // The target encoding may change (issue 50's log arms start from linear weights: the
            // generator's parameters are the warm start, and its output learns the new targets);
            // the init's is recorded. Everything else must be the network asked for.
            let mut same = file.config.clone();
            same.encoding = cfg.encoding;
            if same != cfg {
                bail!(
                    "{}: --init holds another network ({:?}) than the one asked for ({:?})",
                    path.display(),
                    file.config,
                    cfg
                );
            }
            let count = |keys: [&str; 2]| keys.iter().find_map(|k| file.meta[*k].as_u64());
            let epochs = count(["epochs_done", "epoch"]).unwrap_or(0) as usize;
            if epochs >= schedule.epochs {
                bail!(
                    "{}: --init has already been trained {epochs} epochs; --epochs is the total, so ask for more than {epochs}",
                    path.display()
                );
            }
            let mut stamp = serde_json::json!({
                "path": path, "digest": format!("{:016x}", simrun_hash::fnv1a64(&bytes)),
                "epochs": epochs,
            });
            if file.config.encoding != cfg.encoding {
                stamp["encoding"] = file.config.encoding.name().into();
            }
            let steps = count(["steps", "step"]).unwrap_or(0);
            let wall = file.meta["wall_s"].as_f64().unwrap_or(0.0);
            Some((file, stamp, epochs, steps, wall))
        }
    };
    // The checkpoint a resumed run continues, read (and its network checked) before any data: a
    // network trained on one target encoding cannot go on learning another.
    let resumed = if a.resume && ckpt_path.exists() {
        let file = Container::read(&ckpt_path)?;
        if file.config.encoding != cfg.encoding {
            bail!(
                "{}: the checkpoint was trained with --encoding {}, not {}; resume it with --encoding {}, or choose another --out",
                ckpt_path.display(),
                file.config.encoding,
                cfg.encoding,
                file.config.encoding
            );
        }
        if file.config != cfg {
            bail!(
                "{}: the checkpoint's network ({:?}) is not the one asked for ({:?})",
                ckpt_path.display(),
                file.config,
                cfg
            );
        }
        Some(file)
    } else {
        None
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let data = Dataset::open(&a.data)?;
    let also = a
        .also_data
        .iter()
        .map(|d| Dataset::open(d).map_err(anyhow::Error::from))
        .collect::<Result<Vec<_>>>()?;
    let t0 = Instant::now();
    // The training samples of --data, then of each --also-data, spread over the whole by --limit.
    let every: Vec<&Dataset> = std::iter::once(&data).chain(&also).collect();
    let all: Vec<(usize, &SampleInfo)> = every
        .iter()
        .enumerate()
        .flat_map(|(k, d)| d.samples(Split::Train).into_iter().map(move |i| (k, i)))
        .collect();
    let train_infos = spread(all, a.limit);
    if train_infos.is_empty() {
        bail!("{}: the train split is empty", a.data.display());
    }
    let val_infos = take(&data, Split::Val, Some(a.val_limit));
    let mut encoded = Vec::with_capacity(train_infos.len());
    for (k, d) in every.iter().enumerate() {
        let mine: Vec<&SampleInfo> = train_infos
            .iter()
            .filter(|(j, _)| *j == k)
            .map(|(_, i)| *i)
            .collect();
        if !mine.is_empty() {
            encoded.extend(encode_samples(d, &mine, &cfg, false, progress, "train")?);
        }
    }
    let val = encode_samples(&data, &val_infos, &cfg, true, progress, "val")?;
    let mut set = TrainSet {
        size: cfg.size,
        ..TrainSet::default()
    };
    for e in encoded {
        set.inputs.push(e.input);
        set.targets.push(e.target);
        set.classes.push(e.class);
    }
    progress.note(&format!(
        "{}: {} training samples, {} validation samples at {}x{} (loaded in {:.1} s)",
        cfg.kind,
        set.len(),
        val.len(),
        cfg.size,
        cfg.size,
        t0.elapsed().as_secs_f64()
    ));
    // What a resumed run must train on again (the dataset is a function of its recipe).
    let recipe_of = |m: &simrun_dataset::Manifest| {
        serde_json::json!({
            "seed": m.seed, "every": m.every, "max_per_flight": m.max_per_flight,
            "requested": m.requested, "maps": m.maps, "method": m.method, "camera": [m.width, m.height],
        })
    };
    let mut recipe = recipe_of(&data.manifest);
    if !also.is_empty() {
        recipe["also"] = also.iter().map(|d| recipe_of(&d.manifest)).collect();
    }
    let device = simrun_nets::cpu().autodiff();
    // `init_stamp`: the warm start's file (path, digest, epochs) the run began from, if any; a
    // resumed run keeps its checkpoint's.
    // Where a stopped epoch stopped (a checkpoint written at a batch boundary).
    let mut partial: Option<Partial> = None;
    let (mut trainer, start_epoch, mut step, mut wall, init_stamp) = if let Some(file) = resumed {
        let saved: Schedule = serde_json::from_value(file.meta["schedule"].clone())
            .with_context(|| format!("{}: no schedule in the checkpoint", ckpt_path.display()))?;
        if (Schedule {
            epochs: schedule.epochs,
            ..saved.clone()
        }) != schedule
        {
            bail!(
                "{}: the checkpoint was trained with another schedule ({saved:?}); only --epochs may change on resume",
                ckpt_path.display()
            );
        }
        let saved_recipe = &file.meta["dataset"];
        if !saved_recipe.is_null() && *saved_recipe != recipe {
            bail!(
                "{}: the checkpoint was trained on another dataset ({saved_recipe}); {} is {recipe}",
                ckpt_path.display(),
                a.data.display()
            );
        }
        if let Some((_, stamp, ..)) = &init
            && file.meta["init"]["digest"] != stamp["digest"]
        {
            bail!(
                "{}: the checkpoint was not started from --init {} (it records {})",
                ckpt_path.display(),
                stamp["path"],
                file.meta["init"]
            );
        }
        let epoch = file.meta["epoch"].as_u64().unwrap_or(0) as usize;
        let step = file.meta["step"].as_u64().unwrap_or(0);
        let wall = file.meta["wall_s"].as_f64().unwrap_or(0.0);
        partial = Partial::of(&file.meta).with_context(|| {
            format!(
                "{}: the interrupted epoch's record (`partial`) is damaged",
                ckpt_path.display()
            )
        })?;
        match &partial {
            Some(p) => progress.note(&format!(
                "resuming {} in epoch {}, after {} of its batches",
                ckpt_path.display(),
                epoch + 1,
                p.batches
            )),
            None => progress.note(&format!(
                "resuming {} after epoch {epoch}",
                ckpt_path.display()
            )),
        }
        let stamp = Some(file.meta["init"].clone()).filter(|v| !v.is_null());
        (
            Trainer::resume(&file, &schedule, &ckpt_path, &device)?,
            epoch,
            step,
            wall,
            stamp,
        )
    } else {
        let features = if kind == ModelKind::Ours && cfg.perceptual {
            let t = Instant::now();
            progress.phase(
                "feature CNN (proxy task: which map)",
                schedule.feature_epochs * set.len().div_ceil(schedule.batch),
                "steps",
            );
            let (f, acc) =
                pretrain_features(&set, &schedule, &device, |_, _, _| progress.advance(None));
            progress.end_phase();
            progress.note(&format!(
                "feature CNN pretrained: proxy-task accuracy {:.3} on the training set ({:.0} s)",
                acc,
                t.elapsed().as_secs_f64()
            ));
            Some(f)
        } else {
            None
        };
        std::fs::write(&log_path, "")
            .with_context(|| format!("cannot write {}", log_path.display()))?;
        let mut trainer = Trainer::new(&cfg, &schedule, features, &device)?;
        match &init {
            None => (trainer, 0, 0, 0.0, None),
            Some((file, stamp, epochs, steps, wall)) => {
                let path = a.init.as_deref().expect("init is read from --init");
                trainer.warm_start(file, path)?;
                // The curve's first point: the warm start's weights on this run's validation samples.
                let val_m = (!val.is_empty()).then(|| evaluate(&trainer.generator(), &cfg, &val));
                let line = serde_json::json!({
                    "epoch": epochs, "step": steps, "init": stamp, "val": val_m,
                });
                append_line(&log_path, &line)?;
                progress.note(&format!(
                    "warm start from {} after its {epochs} epochs | val {}",
                    path.display(),
                    val_m.as_ref().map_or("-".into(), metrics_line)
                ));
                (trainer, *epochs, *steps, *wall, Some(stamp.clone()))
            }
        }
    };
    if partial.is_some() && start_epoch >= schedule.epochs {
        bail!(
            "{}: the checkpoint stopped part way through epoch {}; --epochs must be at least {} to finish it",
            ckpt_path.display(),
            start_epoch + 1,
            start_epoch + 1
        );
    }
    let mut history = val_history(&log_path)?;
    let mut epochs_done = start_epoch;
    let mut stopped = "epochs";
    if a.plateau_epochs > 0 && plateaued(&history, a.plateau_epochs, a.plateau_min) {
        stopped = "plateau";
    }
    let mut last_val = None;
    for epoch in start_epoch..schedule.epochs {
        if stopped == "plateau" {
            break;
        }
        let t = Instant::now();
        let batches = epoch_batches(set.len(), schedule.batch, schedule.seed, epoch);
        progress.phase(
            &format!("epoch {}/{}", epoch + 1, schedule.epochs),
            batches.len(),
            "steps",
        );
        // An epoch stopped part way goes on at its next batch, with its losses summed so far.
        let Partial {
            batches: skip,
            sums: mut carried,
            epoch_s: before,
        } = partial.take().unwrap_or_default();
        if skip > batches.len() {
            bail!(
                "{}: the checkpoint stopped after batch {skip} of epoch {}, which has {} batches",
                ckpt_path.display(),
                epoch + 1,
                batches.len()
            );
        }
        let mut sums: Vec<(&'static str, f64)> = vec![];
        for (done, idx) in batches.iter().enumerate() {
            if done < skip {
                progress.advance(None);
                continue;
            }
            if stop.asked() {
                // A batch boundary: everything up to here goes into the checkpoint.
                let at = Partial {
                    batches: done,
                    sums: if sums.is_empty() {
                        carried
                    } else {
                        sums.iter().map(|(n, v)| (n.to_string(), *v)).collect()
                    },
                    epoch_s: before + t.elapsed().as_secs_f64(),
                };
                let meta = serde_json::json!({
                    "epoch": epoch, "step": step, "schedule": schedule,
                    "wall_s": wall + t.elapsed().as_secs_f64(),
                    "git_revision": simrun_revision::GIT_REVISION, "init": init_stamp,
                    "dataset": recipe, "partial": at,
                });
                trainer.checkpoint(meta)?.write(&ckpt_path)?;
                progress.end_phase();
                return Err(Stopped {
                    kept: format!(
                        "{epoch} of {} epochs and {done} of the {} batches of epoch {}",
                        schedule.epochs,
                        batches.len(),
                        epoch + 1
                    ),
                    path: Some(ckpt_path),
                }
                .into());
            }
            let losses = trainer.step(&set, idx, step);
            step += 1;
            if let Some((name, v)) = losses.iter().find(|(_, v)| !v.is_finite()) {
                bail!(
                    "training diverged at epoch {} step {step}: loss `{name}` is {v}; the checkpoint of the last finished epoch is kept in {}",
                    epoch + 1,
                    ckpt_path.display()
                );
            }
            if sums.is_empty() {
                sums = losses.iter().map(|(n, _)| (*n, 0.0)).collect();
                if !carried.is_empty() {
                    let names: Vec<&str> = carried.iter().map(|(n, _)| n.as_str()).collect();
                    if names != sums.iter().map(|(n, _)| *n).collect::<Vec<_>>() {
                        bail!(
                            "{}: the interrupted epoch's losses ({}) are not this network's",
                            ckpt_path.display(),
                            names.join(", ")
                        );
                    }
                    for (s, (_, v)) in sums.iter_mut().zip(carried.drain(..)) {
                        s.1 = v;
                    }
                }
            }
            for (s, (_, v)) in sums.iter_mut().zip(&losses) {
                s.1 += v;
            }
            let k = (done + 1) as f64;
            progress.advance(Some(&format!(
                "epoch {}/{} {}",
                epoch + 1,
                schedule.epochs,
                sums.iter()
                    .map(|(n, v)| format!("{n} {:.3}", v / k))
                    .collect::<Vec<_>>()
                    .join(" ")
            )));
        }
        progress.end_phase();
        let n = batches.len().max(1) as f64;
        let means: serde_json::Map<String, serde_json::Value> = sums
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::json!(v / n)))
            .collect();
        let val_m = (!val.is_empty()).then(|| evaluate(&trainer.generator(), &cfg, &val));
        wall += t.elapsed().as_secs_f64();
        let line = serde_json::json!({
            "epoch": epoch + 1, "step": step, "losses": means, "val": val_m, "epoch_s": before + t.elapsed().as_secs_f64(),
        });
        let meta = serde_json::json!({
            "epoch": epoch + 1, "step": step, "schedule": schedule, "wall_s": wall,
            "git_revision": simrun_revision::GIT_REVISION, "init": init_stamp, "dataset": recipe,
        });
        trainer.checkpoint(meta)?.write(&ckpt_path)?;
        append_line(&log_path, &line)?;
        epochs_done = epoch + 1;
        if let Some(m) = &val_m {
            history.push((epoch + 1, m.rmse));
        }
        progress.note(&format!(
            "epoch {}/{}: {} | val {} ({:.0} s)",
            epoch + 1,
            schedule.epochs,
            sums.iter()
                .map(|(k, v)| format!("{k} {:.4}", v / n))
                .collect::<Vec<_>>()
                .join(" "),
            val_m.as_ref().map_or("-".into(), metrics_line),
            t.elapsed().as_secs_f64()
        ));
        last_val = val_m;
        if a.plateau_epochs > 0 && plateaued(&history, a.plateau_epochs, a.plateau_min) {
            progress.note(&format!(
                "plateau after epoch {}: the best validation RMSE improved by less than {} % over the last {} epochs",
                epoch + 1,
                a.plateau_min * 100.0,
                a.plateau_epochs
            ));
            stopped = "plateau";
        }
        if stop.asked() && epoch + 1 < schedule.epochs && stopped != "plateau" {
            // The epoch's checkpoint is written: nothing more to keep.
            return Err(Stopped {
                kept: format!("{} of {} epochs", epoch + 1, schedule.epochs),
                path: Some(ckpt_path),
            }
            .into());
        }
    }
    if last_val.is_none() && !val.is_empty() {
        // Nothing trained in this session (a finished or plateaued run): the weights' own metrics.
        last_val = Some(evaluate(&trainer.generator(), &cfg, &val));
    }
    let manifest = &data.manifest;
    let mut dataset_meta = serde_json::json!({
        "dir": a.data, "seed": manifest.seed, "train_samples_used": set.len(),
        "counts": manifest.counts(), "camera": [manifest.width, manifest.height],
    });
    if !also.is_empty() {
        dataset_meta["also"] = a
            .also_data
            .iter()
            .zip(&also)
            .map(|(dir, d)| serde_json::json!({"dir": dir, "seed": d.manifest.seed, "counts": d.manifest.counts()}))
            .collect();
    }
    let meta = serde_json::json!({
        "dataset": dataset_meta,
        "schedule": schedule,
        "epochs_done": epochs_done,
        "stopped": stopped,
        "plateau": (a.plateau_epochs > 0).then(|| serde_json::json!({
            "epochs": a.plateau_epochs, "min": a.plateau_min,
        })),
        "init": init_stamp,
        "steps": step,
        "wall_s": wall,
        "threads": rayon::current_num_threads(),
        "git_revision": simrun_revision::GIT_REVISION,
        "val": last_val,
    });
    let weights = out.join("weights.bin");
    save_generator(&weights, &cfg, &trainer.generator(), meta)?;
    if let Some(dst) = &a.weights {
        if let Some(dir) = dst.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::copy(&weights, dst)
            .with_context(|| format!("cannot copy the weights to {}", dst.display()))?;
    }
    Ok(Trained {
        config: cfg,
        epochs: epochs_done,
        steps: step,
        wall_s: wall,
        weights: a.weights.clone().unwrap_or(weights),
    })
}

fn append_line(path: &Path, line: &serde_json::Value) -> Result<()> {
    let mut log = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .with_context(|| format!("cannot append to {}", path.display()))?;
    writeln!(log, "{line}").with_context(|| format!("cannot append to {}", path.display()))?;
    Ok(())
}

fn cells(m: &[f64; 5]) -> String {
    format!(
        "{:.3} | {:.3} | {:.3} | {:.3} | {:.3}",
        m[0], m[1], m[2], m[3], m[4]
    )
}

fn ours_cells(m: &DepthMetrics) -> String {
    cells(&[m.rmse, m.rel, m.delta1, m.delta2, m.delta3])
}

/// Weights files evaluated on one split of a dataset, with the constant predictor as a floor.
pub struct Evaluation {
    pub split: Split,
    pub samples: usize,
    /// Each weights file's network, path, FNV-1a digest, header metadata and metrics.
    pub rows: Vec<(NetConfig, PathBuf, u64, serde_json::Value, DepthMetrics)>,
    pub constant: DepthMetrics,
    /// The constant predictor's depth: the training split's median valid depth.
    pub median: f32,
}

impl Evaluation {
    /// The text `simrun eval` prints: one line per weights file, the constant predictor's, and what
    /// was evaluated.
    pub fn report(&self) -> String {
        let mut s = String::new();
        for (cfg, path, _, _, m) in &self.rows {
            s += &format!(
                "{:<14} {:<7} {}  {}\n",
                cfg.kind.name(),
                cfg.ablation_label(),
                metrics_line(m),
                path.display()
            );
        }
        s += &format!(
            "{:<14} {:<7} {}  (the training median, {:.2} m, everywhere)\n",
            "constant",
            "-",
            metrics_line(&self.constant),
            self.median
        );
        s += &format!(
            "{} split: {} samples, valid pixels: finite ground truth in [{}, {}) m\n",
            self.split,
            self.samples,
            simrun_nets::metrics::EVAL_MIN_M,
            simrun_nets::metrics::EVAL_MAX_M
        );
        s
    }
}

/// Evaluate weights files on `split` of the dataset in `data_dir` (eq. 7-9 at full camera resolution).
pub fn evaluate_files(
    data_dir: &Path,
    split: Split,
    limit: Option<usize>,
    weights: &[PathBuf],
    progress: &dyn TrainProgress,
) -> Result<Evaluation> {
    let data = Dataset::open(data_dir)?;
    let infos = take(&data, split, limit);
    if infos.is_empty() {
        bail!("{}: the {split} split is empty", data_dir.display());
    }
    // The constant predictor: the median of the training split's valid ground truth (up to 200
    // samples), the best single depth under an absolute error.
    let mut train_depths: Vec<f32> = vec![];
    for info in take(&data, Split::Train, Some(200)) {
        train_depths.extend(
            data.load(info)?
                .depth
                .into_iter()
                .filter(|&d| MetricsAcc::valid(d)),
        );
    }
    train_depths.sort_by(f32::total_cmp);
    let median = train_depths
        .get(train_depths.len() / 2)
        .copied()
        .unwrap_or(10.0);
    let mut constant = MetricsAcc::default();
    let mut rows = vec![];
    let device = simrun_nets::cpu();
    let mut cached: Option<(NetConfig, Vec<Encoded>)> = None;
    for path in weights {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let digest = simrun_hash::fnv1a64(&bytes);
        let (cfg, net, meta) = load_generator(path, &device)?;
        // Encodings depend only on the input side of the configuration.
        let same_input = cached.as_ref().is_some_and(|(c, _)| {
            c.size == cfg.size
                && simrun_nets::input::needs_flow(c) == simrun_nets::input::needs_flow(&cfg)
                && (c.kind == ModelKind::Pix2pixFlow) == (cfg.kind == ModelKind::Pix2pixFlow)
        });
        if !same_input {
            cached = Some((
                cfg.clone(),
                encode_samples(&data, &infos, &cfg, true, progress, &split.to_string())?,
            ));
        }
        let samples = &cached.as_ref().unwrap().1;
        if rows.is_empty() {
            for e in samples {
                let (truth, _) = e.truth.as_ref().unwrap();
                constant.add(&vec![median; truth.len()], truth);
            }
        }
        let m = evaluate(&net, &cfg, samples);
        rows.push((cfg, path.clone(), digest, meta, m));
    }
    Ok(Evaluation {
        split,
        samples: infos.len(),
        rows,
        constant: constant.finish(),
        median,
    })
}

/// `simrun eval --markdown FILE`: with `kind`, FILE becomes the whole table; without, the rows are
/// appended to it.
pub fn write_markdown(path: &Path, kind: Option<TableKind>, ev: &Evaluation) -> Result<()> {
    let text = table_markdown(kind, ev);
    if kind.is_some() {
        std::fs::write(path, &text)
    } else {
        std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(path)
            .and_then(|mut f| f.write_all(text.as_bytes()))
    }
    .with_context(|| format!("cannot write {}", path.display()))
}

/// The paper's table `kind` (or bare rows) in Markdown, with the paper's numbers beside ours.
/// Row `i`'s label: the method's name, with its epochs (from the header's `epochs_done`) when
/// another row has the same method (e.g. the 2-epoch weights beside longer-trained ones), and its
/// width first when those rows differ in width (CycleGAN at ngf 8 and at ngf 16).
fn row_label(ev: &Evaluation, i: usize) -> String {
    let (cfg, _, _, meta, _) = &ev.rows[i];
    let name = cfg.kind.name();
    let twins: Vec<_> = ev.rows.iter().filter(|r| r.0.kind == cfg.kind).collect();
    let widths = twins.iter().any(|r| r.0.ngf != cfg.ngf);
    match meta["epochs_done"].as_u64() {
        Some(e) if widths => format!("{name} (ngf {}, {e} epochs)", cfg.ngf),
        Some(e) if twins.len() > 1 => format!("{name} ({e} epochs)"),
        _ => name.to_string(),
    }
}

pub fn table_markdown(kind: Option<TableKind>, ev: &Evaluation) -> String {
    let (rows, c, median) = (&ev.rows, &ev.constant, ev.median);
    match kind {
        None => rows
            .iter()
            .enumerate()
            .map(|(i, (_, _, _, _, m))| format!("| {} | {} |\n", row_label(ev, i), ours_cells(m)))
            .collect::<String>(),
        Some(TableKind::Table1) => {
            let mut t = String::from(
                "| Method | RMSE | Rel. | δ1 | δ2 | δ3 | paper RMSE | paper Rel. | paper δ1 | paper δ2 | paper δ3 |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
            );
            for (i, (cfg, _, _, _, m)) in rows.iter().enumerate() {
                let paper = simrun_paper::table1(cfg.kind.name())
                    .map_or("- | - | - | - | -".into(), |p| cells(&p));
                t.push_str(&format!(
                    "| {} | {} | {paper} |\n",
                    row_label(ev, i),
                    ours_cells(m)
                ));
            }
            t.push_str(&format!(
                "| constant ({median:.1} m) | {} | | | | | |\n",
                ours_cells(c)
            ));
            t
        }
        Some(TableKind::Table5) => {
            let mut t = String::from(
                "| Perceptual Discriminator | Optical Flow Attention | Skip Connection | RMSE | Rel. | δ1 | δ2 | δ3 | paper RMSE | paper Rel. | paper δ1 | paper δ2 | paper δ3 |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
            );
            let tick = |b: bool| if b { "✓" } else { "" };
            for (cfg, _, _, _, m) in rows {
                let key = (cfg.perceptual, cfg.attention, cfg.skips);
                let paper =
                    simrun_paper::table5(key).map_or("- | - | - | - | -".into(), |p| cells(&p));
                t.push_str(&format!(
                    "| {} | {} | {} | {} | {paper} |\n",
                    tick(key.0),
                    tick(key.1),
                    tick(key.2),
                    ours_cells(m)
                ));
            }
            t
        }
    }
}

/// Write Table 1 or 5 to `out`: the `weights` files that exist evaluated on `data`'s test split, the
/// missing ones listed as not trained yet. Returns a line saying what was written.
pub fn write_table(
    kind: TableKind,
    data: &Path,
    weights: &[PathBuf],
    out: &Path,
    progress: &dyn TrainProgress,
) -> Result<String> {
    use std::fmt::Write as _;
    let (have, missing): (Vec<&PathBuf>, Vec<&PathBuf>) = weights.iter().partition(|p| p.exists());
    if have.is_empty() {
        return Ok(format!("{} not written: no weights found", out.display()));
    }
    let have: Vec<PathBuf> = have.into_iter().cloned().collect();
    let ev = evaluate_files(data, Split::Test, None, &have, progress)?;
    let mut md = format!(
        "{}\n\nOur {} split: {} samples of `{}` (dataset seed {}), valid pixels: finite ground truth in [{}, {}) m, \
         metrics at the camera's full 256x256 resolution. Paper columns: its AirSim dataset.\n\n",
        if kind == TableKind::Table1 {
            "# Table 1: depth estimation on the test split"
        } else {
            "# Table 5: ablations of ours (equal short schedule, see results/models/README.md)"
        },
        ev.split,
        ev.samples,
        data.display(),
        Dataset::open(data)?.manifest.seed,
        simrun_nets::metrics::EVAL_MIN_M,
        simrun_nets::metrics::EVAL_MAX_M
    );
    md.push_str(&table_markdown(Some(kind), &ev));
    md.push_str("\nWeights:\n\n");
    for (cfg, p, digest, meta, m) in &ev.rows {
        let sched = &meta["schedule"];
        let _ = writeln!(
            md,
            "- `{}` ({}, {}, {}x{}, ngf {}; {} epochs, {} steps of batch {} on {} training samples, {:.0} min of training; git {}): digest {digest:016x}; {}",
            p.display(),
            cfg.kind.name(),
            cfg.ablation_label(),
            cfg.size,
            cfg.size,
            cfg.ngf,
            meta["epochs_done"],
            meta["steps"],
            sched["batch"],
            meta["dataset"]["train_samples_used"],
            meta["wall_s"].as_f64().unwrap_or(f64::NAN) / 60.0,
            meta["git_revision"].as_str().unwrap_or("?"),
            metrics_line(m)
        );
    }
    for p in &missing {
        let _ = writeln!(md, "- `{}`: not trained yet", p.display());
    }
    std::fs::write(out, md).with_context(|| format!("cannot write {}", out.display()))?;
    Ok(format!(
        "{} written: {} rows{}",
        out.display(),
        ev.rows.len(),
        if missing.is_empty() {
            String::new()
        } else {
            format!(", {} weights files missing", missing.len())
        }
    ))
}

#[cfg(test)]
mod tests {
    use super::{Evaluation, TableKind, plateaued, table_markdown};
    use simrun_dataset::Split;
    use simrun_nets::{DepthMetrics, ModelKind, NetConfig};

    #[test]
    fn rows_of_one_method_are_told_apart_by_their_epochs() {
        let row_ngf = |kind, epochs: u64, ngf| {
            (
                NetConfig::new(kind, 128, ngf),
                std::path::PathBuf::from("w.bin"),
                0,
                serde_json::json!({ "epochs_done": epochs }),
                DepthMetrics::default(),
            )
        };
        let row = |kind, epochs: u64| row_ngf(kind, epochs, 16);
        let ev = Evaluation {
            split: Split::Test,
            samples: 1,
            rows: vec![
                row(ModelKind::Ours, 2),
                row(ModelKind::Ours, 14),
                row(ModelKind::Pix2pix, 2),
                row_ngf(ModelKind::Cyclegan, 1, 8),
                row_ngf(ModelKind::Cyclegan, 7, 16),
            ],
            constant: DepthMetrics::default(),
            median: 13.6,
        };
        let t = table_markdown(Some(TableKind::Table1), &ev);
        assert!(t.contains("| ours (2 epochs) | 0.000"), "{t}");
        assert!(t.contains("| ours (14 epochs) | 0.000"), "{t}");
        assert!(t.contains("| pix2pix | 0.000"), "{t}");
        assert!(t.contains("| cyclegan (ngf 8, 1 epochs) | 0.000"), "{t}");
        assert!(t.contains("| cyclegan (ngf 16, 7 epochs) | 0.000"), "{t}");
        let plain = table_markdown(None, &ev);
        assert!(plain.starts_with("| ours (2 epochs) |"), "{plain}");
    }

    #[test]
    fn plateau_rule_compares_the_best_rmse_a_window_apart() {
        // Needs an epoch at or before `last - window`.
        assert!(!plateaued(&[], 3, 0.02));
        assert!(!plateaued(&[(2, 10.0), (3, 10.0), (4, 10.0)], 3, 0.02));
        // 10.0 at epoch 2, best 9.81 by epoch 5: 1.9 % better, under 2 %: a plateau.
        assert!(plateaued(
            &[(2, 10.0), (3, 9.9), (4, 9.85), (5, 9.81)],
            3,
            0.02
        ));
        // 2.1 % better: not yet.
        assert!(!plateaued(
            &[(2, 10.0), (3, 9.9), (4, 9.85), (5, 9.79)],
            3,
            0.02
        ));
        // Bests, not last values: a good epoch 3 followed by worse ones is a plateau at epoch 6
        // (best up to 3 is 9.0, best up to 6 is 8.9: 1.1 %).
        let h = [(2, 10.0), (3, 9.0), (4, 9.5), (5, 8.9), (6, 9.6)];
        assert!(!plateaued(&h[..4], 3, 0.02));
        assert!(plateaued(&h, 3, 0.02));
        // A window of 0 never stops.
        assert!(!plateaued(&[(1, 1.0), (2, 1.0)], 0, 0.02));
    }
}
