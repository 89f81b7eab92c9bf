//! Behaviour of the networks, losses, training steps and weights files on tiny configurations.

use simrun_nets::burn::prelude::*;
use simrun_nets::burn::tensor::TensorData;
use simrun_nets::disc::{FeatureCnn, PatchGan, PerceptualDisc};
use simrun_nets::input::{Encoder, NetInput, depth_target, stack};
use simrun_nets::io::Container;
use simrun_nets::loss;
use simrun_nets::model::{load_generator, save_generator};
use simrun_nets::train::{Schedule, TrainSet, Trainer, pretrain_features, random_input};
use simrun_nets::unet::FlowAttention;
use simrun_nets::{DepthEncoding, Generator, MetricsAcc, ModelKind, NetConfig, NetError, cpu};

fn vec4(t: Tensor<4>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn tiny(kind: ModelKind) -> NetConfig {
    let mut c = NetConfig::new(kind, 32, 4);
    c.resnet_blocks = 2;
    c
}

/// All eight ablation variants of `ours` (perceptual x attention x skips).
fn ablations() -> Vec<NetConfig> {
    let mut out = vec![];
    for p in [false, true] {
        for a in [false, true] {
            for s in [false, true] {
                let mut c = tiny(ModelKind::Ours);
                c.perceptual = p;
                c.attention = a;
                c.skips = s;
                out.push(c);
            }
        }
    }
    out
}

#[test]
fn every_network_and_ablation_has_the_documented_shapes() {
    let device = cpu().autodiff();
    let mut cfgs: Vec<NetConfig> = [
        ModelKind::Pix2pix,
        ModelKind::Pix2pixFlow,
        ModelKind::Cyclegan,
    ]
    .into_iter()
    .map(tiny)
    .collect();
    cfgs.extend(ablations());
    for cfg in cfgs {
        cfg.validate().unwrap();
        let g = Generator::new(&cfg, &device);
        let x = random_input([2, 3, 32, 32], &device);
        let f = random_input([2, 2, 32, 32], &device);
        let y = g.forward(x, Some(f));
        assert_eq!(y.dims(), [2, 1, 32, 32], "{cfg:?}");
        let v = vec4(y);
        assert!(v.iter().all(|v| v.abs() <= 1.0), "tanh output range");
    }
    // Ablation switches change the parameter count the way they should.
    let params = |c: &NetConfig| Generator::new(c, &device).num_params();
    let mut full = tiny(ModelKind::Ours);
    let base = params(&full);
    full.attention = false;
    assert!(
        params(&full) < base,
        "no attention removes the attention block"
    );
    full.attention = true;
    full.skips = false;
    assert!(params(&full) < base, "no skips narrows the decoder");

    // Conditional PatchGAN: 4 x 32 x 32 -> 1 x 2 x 2 patch logits (32 / 8 - 1 - 1 + 1 ... per layer).
    let d = PatchGan::new(4, 4, 3, false, &device);
    let out = d.forward(random_input([2, 4, 32, 32], &device));
    assert_eq!(out.dims()[..2], [2, 1]);
    assert_eq!(out.dims()[2], out.dims()[3]);
    assert!(out.dims()[2] >= 1);
    let f = FeatureCnn::new(4, &device);
    let feats = f.features(random_input([2, 1, 32, 32], &device));
    assert_eq!(feats.dims(), [2, 16, 8, 8]);
    assert_eq!(
        f.classify(random_input([2, 1, 32, 32], &device)).dims(),
        [2, 4]
    );
    let p = PerceptualDisc::new(16, 4, &device);
    assert_eq!(p.forward(feats).dims()[..2], [2, 1]);
    let (cyc_d_rgb, cyc_d_depth) = (
        PatchGan::new(3, 4, 3, true, &device),
        PatchGan::new(1, 4, 3, true, &device),
    );
    assert_eq!(
        cyc_d_rgb
            .forward(random_input([1, 3, 32, 32], &device))
            .dims()[1],
        1
    );
    assert_eq!(
        cyc_d_depth
            .forward(random_input([1, 1, 32, 32], &device))
            .dims()[1],
        1
    );
}

#[test]
fn attention_gradient_matches_finite_differences() {
    // The block in training mode (batch-norm batch statistics) is a deterministic function of its
    // input; compare autodiff's input gradient of sum(w * attention(flow)) with central differences.
    let device = cpu().autodiff();
    device.seed(3);
    let att = FlowAttention::new(4, 4, &device);
    let flow: Vec<f32> = (0..2 * 16 * 16)
        .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
        .collect();
    let weights: Vec<f32> = (0..4 * 4 * 4)
        .map(|i| ((i * 13 % 17) as f32 / 8.0) - 1.0)
        .collect();
    let w = || Tensor::<4>::from_data(TensorData::new(weights.clone(), [1, 4, 4, 4]), &device);
    let x =
        |v: &[f32]| Tensor::<4>::from_data(TensorData::new(v.to_vec(), [1, 2, 16, 16]), &device);
    let f = |v: &[f32]| -> f64 { (att.forward(x(v)) * w()).sum().into_scalar::<f32>() as f64 };

    let input = x(&flow).require_grad();
    let grads = (att.forward(input.clone()) * w()).sum().backward();
    let g: Vec<f32> = input
        .grad(&grads)
        .expect("input gradient")
        .into_data()
        .try_into_vec::<f32>()
        .unwrap();
    let central = |i: usize, eps: f32| {
        let (mut a, mut b) = (flow.clone(), flow.clone());
        a[i] += eps;
        b[i] -= eps;
        (f(&a) - f(&b)) / (2.0 * eps as f64)
    };
    let close = |x: f64, y: f64| (x - y).abs() <= 2e-3 + 3e-2 * x.abs().max(y.abs());
    // Where a ReLU switches within eps of the input, the central difference straddles the kink
    // and autodiff takes one side: such an element is skipped, told by two step sizes disagreeing.
    // (Which elements lie near a kink depends on the random weights, which burn's global RNG gives
    // this test differently when other tests draw from it at the same time.)
    let (mut checked, mut kinks) = (0, 0);
    for i in (0..flow.len()).step_by(37) {
        let (num, fine) = (central(i, 1e-2), central(i, 2.5e-3));
        if !close(num, fine) {
            kinks += 1;
            continue;
        }
        let ana = g[i] as f64;
        assert!(
            close(num, ana),
            "element {i}: finite difference {num}, autodiff {ana}"
        );
        checked += 1;
    }
    eprintln!("attention gradient: {checked} elements checked, {kinks} at kinks");
    assert!(
        checked > 10 && kinks * 4 <= checked,
        "{checked} checked, {kinks} at kinks"
    );
    assert!(
        g.iter().any(|v| v.abs() > 1e-4),
        "the gradient is not all zero"
    );
}

#[test]
fn losses_match_hand_computed_values() {
    let d = cpu();
    let t = |v: Vec<f32>| Tensor::<4>::from_data(TensorData::new(v, [1, 1, 1, 2]), &d);
    let s = |x: Tensor<1>| x.into_scalar::<f32>() as f64;
    // -log(sigmoid(0)) = ln 2, -log(sigmoid(2)) = ln(1 + e^-2).
    let real = (2f64.ln() + (1.0 + (-2f64).exp()).ln()) / 2.0;
    let fake = (2f64.ln() + (1.0 + 2f64.exp()).ln()) / 2.0;
    assert!((s(loss::bce_logits(t(vec![0.0, 2.0]), true)) - real).abs() < 1e-6);
    assert!((s(loss::bce_logits(t(vec![0.0, 2.0]), false)) - fake).abs() < 1e-6);
    // Large logits stay finite (the stable softplus).
    assert!((s(loss::bce_logits(t(vec![200.0, -200.0]), true)) - 100.0).abs() < 1e-3);
    assert!((s(loss::l1(t(vec![1.0, -1.0]), t(vec![0.5, 0.5]))) - 1.0).abs() < 1e-7);
    assert!((s(loss::mse_to(t(vec![1.0, 3.0]), 1.0)) - 2.0).abs() < 1e-7);
    assert!(
        (s(loss::discriminator(t(vec![0.0, 2.0]), t(vec![0.0, 2.0]))) - 0.5 * (real + fake)).abs()
            < 1e-6
    );
    // Eq. 6 with the paper's weights: 0.5 L_CGAN + 0.5 L_p + 100 L1.
    let w = loss::LossWeights::default();
    let (total, cgan, p, l1) = loss::generator_total(
        w,
        t(vec![0.0, 2.0]),
        Some(t(vec![0.0, 0.0])),
        t(vec![0.1, 0.2]),
        t(vec![0.0, 0.0]),
    );
    let want = 0.5 * real + 0.5 * 2f64.ln() + 100.0 * 0.15;
    assert!((s(total) - want).abs() < 1e-4, "total");
    assert!((s(cgan) - real).abs() < 1e-6);
    assert!((s(p.unwrap()) - 2f64.ln()).abs() < 1e-6);
    assert!((s(l1) - 0.15).abs() < 1e-6);
    let (total, _, p, _) = loss::generator_total(
        w,
        t(vec![0.0, 2.0]),
        None,
        t(vec![0.1, 0.2]),
        t(vec![0.0, 0.0]),
    );
    assert!(p.is_none());
    assert!(
        (s(total) - (0.5 * real + 15.0)).abs() < 1e-4,
        "no perceptual term"
    );
}

#[test]
fn metrics_match_hand_computed_values() {
    let mut acc = MetricsAcc::default();
    // Valid pixels: (10, 10), (12, 10), (5, 10); sky and a 300 m pixel are left out.
    acc.add(
        &[10.0, 12.0, 5.0, 50.0, 3.0],
        &[10.0, 10.0, 10.0, f32::INFINITY, 300.0],
    );
    let m = acc.finish();
    assert_eq!(m.pixels, 3);
    assert!((m.rmse - ((0.0 + 4.0 + 25.0) / 3.0f64).sqrt()).abs() < 1e-9);
    assert!((m.rel - (0.0 + 0.2 + 0.5) / 3.0).abs() < 1e-9);
    // ratios 1, 1.2, 2: delta1 counts 2 (< 1.25), delta2 2 (< 1.5625), delta3 3 (< 1.953)? 2 > 1.953.
    assert!((m.delta1 - 2.0 / 3.0).abs() < 1e-9);
    assert!((m.delta2 - 2.0 / 3.0).abs() < 1e-9);
    assert!((m.delta3 - 2.0 / 3.0).abs() < 1e-9);
    let mut acc = MetricsAcc::default();
    acc.add(&[15.0], &[10.0]);
    assert_eq!(acc.finish().delta2, 1.0, "ratio 1.5 < 1.5625");
    assert_eq!(acc.finish().delta1, 0.0);
}

/// A tiny synthetic training set: depth is a smooth function of the image, flow is structured.
fn synthetic_set(n: usize, s: usize) -> TrainSet {
    let mut set = TrainSet {
        size: s,
        ..Default::default()
    };
    for k in 0..n {
        let mut image = vec![0f32; 3 * s * s];
        let mut depth_m = vec![0f32; s * s];
        let mut flow = vec![0f32; 2 * s * s];
        for y in 0..s {
            for x in 0..s {
                let i = y * s + x;
                let v = ((x + k * 3) as f32 / s as f32).fract();
                image[i] = 2.0 * v - 1.0;
                image[s * s + i] = (y as f32 / s as f32) * 2.0 - 1.0;
                image[2 * s * s + i] = if (x / 4 + y / 4 + k) % 2 == 0 {
                    0.5
                } else {
                    -0.5
                };
                depth_m[i] = 20.0 + 150.0 * v;
                flow[i] = 1.0 - v;
                flow[s * s + i] = 0.1 * v;
            }
        }
        set.inputs.push(NetInput { image, flow });
        set.targets
            .push(depth_target(&depth_m, DepthEncoding::Linear));
        set.classes.push(k % 4);
    }
    set
}

type Losses = Vec<(&'static str, f64)>;

fn overfit(cfg: NetConfig, steps: usize) -> (Losses, Losses) {
    let device = cpu().autodiff();
    let mut set = synthetic_set(4, cfg.size);
    if cfg.kind == ModelKind::Cyclegan {
        // CycleGAN maps RGB through a one-channel depth map and back, and its identity loss maps the
        // grey image back to RGB: only a grey image can be reconstructed exactly.
        let n = cfg.size * cfg.size;
        for input in &mut set.inputs {
            let (r, gb) = input.image.split_at_mut(n);
            gb[..n].copy_from_slice(r);
            gb[n..].copy_from_slice(r);
        }
    }
    let schedule = Schedule {
        batch: 4,
        lr: 2e-3,
        feature_epochs: 3,
        feature_width: 4,
        ..Schedule::default()
    };
    let features = (cfg.kind == ModelKind::Ours && cfg.perceptual)
        .then(|| pretrain_features(&set, &schedule, &device, |_, _, _| {}).0);
    let mut trainer = Trainer::new(&cfg, &schedule, features, &device).unwrap();
    let idx = [0, 1, 2, 3];
    let first = trainer.step(&set, &idx, 0);
    let mut last = first.clone();
    for k in 1..steps {
        last = trainer.step(&set, &idx, k as u64);
    }
    (first, last)
}

fn get(l: &[(&str, f64)], name: &str) -> f64 {
    l.iter().find(|(n, _)| *n == name).unwrap().1
}

#[test]
fn ours_overfits_one_batch() {
    let (first, last) = overfit(tiny(ModelKind::Ours), 150);
    let (a, b) = (get(&first, "g"), get(&last, "g"));
    assert!(
        b * 10.0 < a,
        "generator loss (eq. 6) {a} -> {b}: not a 10x fall"
    );
    assert!(last.iter().all(|(_, v)| v.is_finite()), "{last:?}");
}

#[test]
fn cyclegan_overfits_one_batch() {
    // The adversarial terms stay near their equilibrium; the reconstruction losses (cycle 10 and
    // identity 5, the part that can be overfitted) must fall 10x.
    let mut cfg = tiny(ModelKind::Cyclegan);
    cfg.ngf = 8;
    let (first, last) = overfit(cfg, 250);
    let rec = |l: &[(&str, f64)]| 10.0 * get(l, "cycle") + 5.0 * get(l, "idt");
    let (a, b) = (rec(&first), rec(&last));
    assert!(
        b * 10.0 < a,
        "cycle + identity loss {a} -> {b}: not a 10x fall ({last:?})"
    );
    assert!(get(&last, "g") < get(&first, "g"));
}

#[test]
fn weights_round_trip_bit_exactly_and_bad_files_are_named() {
    let dir = std::env::temp_dir().join(format!("simrun-nets-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let device = cpu();
    for cfg in [
        tiny(ModelKind::Ours),
        tiny(ModelKind::Cyclegan),
        tiny(ModelKind::Pix2pixFlow),
    ] {
        device.seed(9);
        let g = Generator::new(&cfg, &device).valid();
        let x = random_input([1, 3, 32, 32], &device);
        let f = random_input([1, 2, 32, 32], &device);
        let before = vec4(g.forward(x.clone(), Some(f.clone())));
        let path = dir.join(format!("{}.bin", cfg.kind));
        save_generator(&path, &cfg, &g, serde_json::json!({"note": "test"})).unwrap();
        let (cfg2, g2, meta) = load_generator(&path, &device).unwrap();
        assert_eq!(cfg2, cfg);
        assert_eq!(meta["note"], "test");
        let after = vec4(g2.valid().forward(x, Some(f)));
        assert_eq!(
            before.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            after.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{}: outputs differ after save + load",
            cfg.kind
        );
        // Truncated, altered and foreign files: clear errors naming the file.
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.join("cut.bin");
        std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
        let e = load_generator(&cut, &device).unwrap_err().to_string();
        assert!(e.contains("cut.bin") && e.contains("truncated"), "{e}");
        let mut bent = bytes.clone();
        let k = bent.len() - 50;
        bent[k] ^= 0x40;
        std::fs::write(&cut, &bent).unwrap();
        let e = load_generator(&cut, &device).unwrap_err().to_string();
        assert!(e.contains("checksum"), "{e}");
        std::fs::write(&cut, b"GIF89a not weights at all, certainly not").unwrap();
        let e = load_generator(&cut, &device).unwrap_err().to_string();
        assert!(e.contains("not a simrun weights file"), "{e}");
        let e = load_generator(&dir.join("missing.bin"), &device).unwrap_err();
        assert!(matches!(e, NetError::Weights { .. }) && e.to_string().contains("missing.bin"));
    }
    // A generator after training steps: batch-norm running statistics must survive the file too.
    let ad = cpu().autodiff();
    let cfg = tiny(ModelKind::Pix2pix);
    let set = synthetic_set(2, 32);
    let mut trainer = Trainer::new(
        &cfg,
        &Schedule {
            batch: 2,
            ..Schedule::default()
        },
        None,
        &ad,
    )
    .unwrap();
    for k in 0..3 {
        trainer.step(&set, &[0, 1], k);
    }
    let path = dir.join("trained.bin");
    save_generator(&path, &cfg, &trainer.generator(), serde_json::json!({})).unwrap();
    let (_, loaded, _) = load_generator(&path, &device).unwrap();
    let x = stack(&[set.inputs[0].image.as_slice()], 3, 32, &device);
    let a = vec4(trainer.generator().valid().forward(x.clone(), None));
    let b = vec4(loaded.valid().forward(x, None));
    assert!(
        a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()),
        "trained generator changed in the file"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_resumed_checkpoint_continues_exactly() {
    let device = cpu().autodiff();
    let cfg = tiny(ModelKind::Ours);
    let set = synthetic_set(4, 32);
    let schedule = Schedule {
        batch: 2,
        feature_epochs: 1,
        feature_width: 4,
        ..Schedule::default()
    };
    let features = pretrain_features(&set, &schedule, &device, |_, _, _| {}).0;
    let mut a = Trainer::new(&cfg, &schedule, Some(features), &device).unwrap();
    a.step(&set, &[0, 1], 0);
    let file = a.checkpoint(serde_json::json!({"epoch": 1})).unwrap();
    let path = std::path::Path::new("checkpoint.bin");
    let file = Container::from_bytes(&file.to_bytes(), path).unwrap();
    let mut b = Trainer::resume(&file, &schedule, path, &device).unwrap();
    let la = a.step(&set, &[2, 3], 1);
    let lb = b.step(&set, &[2, 3], 1);
    assert_eq!(la, lb, "losses of the next step");
    let x = stack(&[set.inputs[0].image.as_slice()], 3, 32, &cpu());
    let f = stack(&[set.inputs[0].flow.as_slice()], 2, 32, &cpu());
    let ga = vec4(a.generator().valid().forward(x.clone(), Some(f.clone())));
    let gb = vec4(b.generator().valid().forward(x, Some(f)));
    let differ = ga
        .iter()
        .zip(&gb)
        .filter(|(p, q)| p.to_bits() != q.to_bits())
        .count();
    assert_eq!(
        differ, 0,
        "generators (with batch-norm running statistics) after the next step"
    );
}

#[test]
fn inference_is_identical_on_one_and_two_threads() {
    let cfg = NetConfig::new(ModelKind::Ours, 64, 8);
    let device = cpu();
    device.seed(5);
    let g = Generator::new(&cfg, &device).valid();
    let mut enc = Encoder::new(&cfg);
    let prev: Vec<u8> = (0..64 * 64 * 3).map(|i| (i * 5 % 253) as u8).collect();
    let cur: Vec<u8> = (0..64 * 64 * 3)
        .map(|i| ((i + 9) * 5 % 253) as u8)
        .collect();
    let input = enc.encode(Some(&prev), &cur).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let x = stack(&[input.image.as_slice()], 3, 64, &device);
            let f = stack(&[input.flow.as_slice()], 2, 64, &device);
            vec4(g.forward(x, Some(f)))
        })
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(
        one.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        two.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn rgb_resize_is_a_box_filter_at_any_ratio() {
    use simrun_nets::input::resize_rgb_to;
    // A grey ramp: pixel (x, y) has value 10 x + y in every channel.
    let (w, h) = (6, 4);
    let rgb: Vec<u8> = (0..h)
        .flat_map(|y| (0..w).flat_map(move |x| [(10 * x + y) as u8; 3]))
        .collect();
    let grey = |v: &[u8]| v.chunks(3).map(|p| p[0]).collect::<Vec<_>>();
    // Sizes that divide: the mean of each 2x2 block (rounded half up).
    // Block (0, 0) holds 0, 10, 1, 11: mean 5.5 -> 6.
    assert_eq!(
        grey(&resize_rgb_to(&rgb, w, h, 3, 2)),
        [6, 26, 46, 8, 28, 48]
    );
    // 6 -> 4 columns (spans 0..1, 1..3, 3..4, 4..6) and 4 -> 3 rows (0..1, 1..2, 2..4):
    // pixel (1, 2) covers columns 1-2 and rows 2-3: (12 + 22 + 13 + 23) / 4 = 17.5 -> 18.
    let out = grey(&resize_rgb_to(&rgb, w, h, 4, 3));
    assert_eq!(out, [0, 15, 30, 45, 1, 16, 31, 46, 3, 18, 33, 48]);
    // Enlarging takes the source pixel x * w / ow (here every pixel twice in x, as is in y).
    assert_eq!(
        grey(&resize_rgb_to(&rgb, w, h, 12, 4))[..12],
        [0, 0, 10, 10, 20, 20, 30, 30, 40, 40, 50, 50]
    );
    // The same size is a copy.
    assert_eq!(resize_rgb_to(&rgb, w, h, w, h), rgb);
}

/// The target encoding is part of the weights file's header: a `log` network's file says so (and
/// reads back as log, and its estimates are metres in the log encoding's range), a `linear`
/// network's header has no field, as files before it existed; an unknown encoding is an error
/// naming the file.
#[test]
fn the_encoding_is_written_in_the_header_and_read_back() {
    let dir = std::env::temp_dir().join(format!("simrun-nets-enc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let device = cpu();
    let header = |path: &std::path::Path| -> serde_json::Value {
        let bytes = std::fs::read(path).unwrap();
        let n = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        serde_json::from_slice(&bytes[16..16 + n]).unwrap()
    };
    for kind in [ModelKind::Pix2pix, ModelKind::Ours] {
        let mut cfg = tiny(kind);
        device.seed(3);
        let g = Generator::new(&cfg, &device);
        let linear = dir.join(format!("{kind}-linear.bin"));
        save_generator(&linear, &cfg, &g, serde_json::json!({})).unwrap();
        assert!(header(&linear)["config"].get("encoding").is_none());
        assert_eq!(
            Container::read(&linear).unwrap().config.encoding,
            DepthEncoding::Linear
        );
        cfg.encoding = DepthEncoding::Log;
        let log = dir.join(format!("{kind}-log.bin"));
        save_generator(&log, &cfg, &g, serde_json::json!({})).unwrap();
        assert_eq!(header(&log)["config"]["encoding"], "log");
        let (back, ..) = load_generator(&log, &device).unwrap();
        assert_eq!(back, cfg);
        // The same network's raw output, decoded by each file's encoding.
        let frame: Vec<u8> = (0..64 * 48 * 3).map(|i| (i * 7 % 251) as u8).collect();
        let mut est_lin = simrun_nets::Estimator::load(&linear, device.clone()).unwrap();
        let mut est_log = simrun_nets::Estimator::load(&log, device.clone()).unwrap();
        let a = est_lin.estimate(&frame, 64, 48).unwrap();
        let b = est_log.estimate(&frame, 64, 48).unwrap();
        assert!(
            b.iter().all(|d| (0.5..=255.0).contains(d)),
            "{kind}: log metres out of range"
        );
        let input = NetInput {
            image: vec![0.0; 3 * 32 * 32],
            flow: if kind == ModelKind::Ours {
                vec![0.0; 2 * 32 * 32]
            } else {
                vec![]
            },
        };
        let (ra, rb) = (est_lin.run(&input), est_log.run(&input));
        for (p, q) in ra.iter().zip(&rb) {
            let t = DepthEncoding::Linear.encode(*p);
            let want = DepthEncoding::Log.decode(t);
            assert!(
                (q - want).abs() <= 1e-3 * want,
                "{kind}: {p} m linear, {q} m log, want {want}"
            );
        }
        // The reference path decodes by the header too.
        let reference = est_log.run_reference(&input);
        assert!(reference.iter().all(|d| (0.5..=255.0).contains(d)));
        assert_ne!(a, b);
    }
    // A header naming an encoding this build does not know: an error naming the file.
    let path = dir.join("pix2pix-log.bin");
    let file = Container::read(&path).unwrap();
    let bytes = file.to_bytes();
    let n = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = String::from_utf8(bytes[16..16 + n].to_vec()).unwrap();
    let cubic = json.replace("\"encoding\":\"log\"", "\"encoding\":\"cubic\"");
    assert_ne!(cubic, json);
    let mut forged = Vec::new();
    forged.extend_from_slice(&bytes[..12]);
    forged.extend_from_slice(&(cubic.len() as u32).to_le_bytes());
    forged.extend_from_slice(cubic.as_bytes());
    forged.extend_from_slice(&bytes[16 + n..bytes.len() - 8]);
    let sum = simrun_hash::fnv1a64(&forged);
    forged.extend_from_slice(&sum.to_le_bytes());
    let bad = dir.join("cubic.bin");
    std::fs::write(&bad, &forged).unwrap();
    let e = Container::read(&bad).unwrap_err().to_string();
    assert!(e.contains("cubic.bin") && e.contains("cubic"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
