//! The comparison networks of Tables 3 and 4: their layer-by-layer counts agree with the built
//! modules and with published figures, their outputs have the documented shapes, and the timing
//! protocol and the table do what they say.

use simrun_nets::burn::module::Module;
use simrun_nets::cpu;
use simrun_nets::zoo::bench::{Protocol, Timing, time};
use simrun_nets::zoo::cost::Cost;
use simrun_nets::zoo::resnet::{Depth, encoder_cost};
use simrun_nets::zoo::table::{Claim, Meta, Row, markdown};
use simrun_nets::zoo::{Network, ZooNet, cost, inputs};

#[test]
fn a_convolution_is_counted_by_hand() {
    let mut c = Cost::default();
    // 3 -> 8 channels, 3x3, stride 1, padding 1 on 4x4: 216 weights + 8 biases, 216 MACs per pixel.
    assert_eq!(c.conv(3, 8, 3, 1, 1, true, (4, 4)), (4, 4));
    assert_eq!(
        c,
        Cost {
            params: 224,
            macs: 216 * 16,
            buffers: 0
        }
    );
    // Stride 2 without padding, 5x5 -> 2x2, no bias.
    let mut c = Cost::default();
    assert_eq!(c.conv(2, 4, 3, 2, 0, false, (5, 5)), (2, 2));
    assert_eq!(
        c,
        Cost {
            params: 72,
            macs: 72 * 4,
            buffers: 0
        }
    );
    // A 4x4 transposed convolution with stride 2 and padding 1 doubles 3x3 to 6x6; every input pixel
    // meets the whole kernel.
    let mut c = Cost::default();
    assert_eq!(c.convt(2, 1, 4, 2, 1, 0, (3, 3)), (6, 6));
    assert_eq!(
        c,
        Cost {
            params: 33,
            macs: 32 * 9,
            buffers: 0
        }
    );
}

#[test]
fn resnet_encoders_match_the_published_counts() {
    // torchvision's resnet50 has 25,557,032 parameters, 2,049,000 of them in the classifier;
    // resnet18 11,689,512, with 513,000 in the classifier.
    let mut c = Cost::default();
    encoder_cost(&mut c, Depth::R50, 3, (224, 224));
    assert_eq!(c.params, 25_557_032 - 2_049_000);
    // 4.09 G multiply-accumulates at 224x224 (torchvision's "GFLOPS"), 2.05 M of them the classifier's.
    let g = c.macs as f64 / 1e9;
    assert!((g - 4.087).abs() < 0.02, "ResNet-50 encoder {g} GMACs");
    let mut c = Cost::default();
    encoder_cost(&mut c, Depth::R18, 3, (224, 224));
    assert_eq!(c.params, 11_689_512 - 513_000);
    let g = c.macs as f64 / 1e9;
    assert!((g - 1.814).abs() < 0.01, "ResNet-18 encoder {g} GMACs");
}

#[test]
fn pix2pix_at_its_published_width_matches_its_published_size() {
    // Pix2Pix's unet_256 generator at ngf 64 has 54.414 M parameters (its code prints it). Ours has
    // biases before batch norm and one output channel instead of three: within 0.05 %.
    let c = cost(Network::Pix2pix, 256, 256, 64);
    let rel = (c.params as f64 - 54.414e6).abs() / 54.414e6;
    assert!(rel < 5e-4, "{} parameters", c.params);
}

#[test]
fn counts_agree_with_the_built_networks_and_outputs_have_their_shapes() {
    let device = cpu();
    for (h, w) in [(64, 64), (64, 128)] {
        for net in Network::ALL {
            let built = ZooNet::new(net, h, w, 8, &device);
            let c = cost(net, h, w, 8);
            assert_eq!(
                built.num_params() as u64,
                c.params + c.buffers,
                "{} at {h}x{w}",
                net.name()
            );
            let out = built.forward(&inputs(net, h, w, &device));
            let want = match net {
                Network::Eigen => [1, 1, h / 4, w / 4],
                Network::Kuznietsov => [1, 1, h / 2, w / 2],
                Network::Xin => [1, 2, h / 2, w / 2],
                _ => [1, 1, h, w],
            };
            assert_eq!(out.dims(), want, "{} at {h}x{w}", net.name());
            let v: Vec<f32> = out.into_data().try_to_vec::<f32>().unwrap();
            assert!(v.iter().all(|x| x.is_finite()), "{}", net.name());
        }
    }
}

#[test]
fn eigen_fully_connected_layers_grow_with_the_input() {
    // full 6 sees 256 (h/32)(w/32) inputs, full 7 gives (h/4)(w/4) outputs.
    let fc = |h: usize, w: usize| {
        let flat = 256 * (h / 32) * (w / 32);
        (flat * 4096 + 4096 + 4096 * (h / 4) * (w / 4) + (h / 4) * (w / 4)) as u64
    };
    let convs = cost(Network::Eigen, 64, 64, 8).params - fc(64, 64);
    for (h, w) in [(256, 256), (256, 1024)] {
        assert_eq!(cost(Network::Eigen, h, w, 8).params, convs + fc(h, w));
    }
}

#[test]
fn timing_statistics_and_the_budget() {
    let t = Timing::of(&[3.0, 1.0, 2.0, 10.0]);
    assert_eq!(
        (t.runs, t.mean_ms, t.median_ms, t.min_ms, t.max_ms),
        (4, 4.0, 2.5, 1.0, 10.0)
    );
    let device = cpu();
    let net = ZooNet::new(Network::Ours, 32, 32, 4, &device);
    let x = inputs(Network::Ours, 32, 32, &device);
    let mut seen = 0;
    let full = Protocol {
        warmup: 1,
        runs: 5,
        budget: None,
        min_runs: 1,
    };
    let t = time(&net, &x, 1, &full, |k| seen = k);
    assert_eq!((t.runs, seen), (5, 5));
    // A zero budget stops after the minimum number of runs.
    let capped = Protocol {
        warmup: 0,
        runs: 50,
        budget: Some(std::time::Duration::ZERO),
        min_runs: 3,
    };
    assert_eq!(time(&net, &x, 2, &capped, |_| {}).runs, 3);
}

#[test]
fn the_table_ranks_and_checks_the_papers_claim() {
    let t = |ms: f64| Timing {
        runs: 10,
        mean_ms: ms,
        median_ms: ms,
        min_ms: ms,
        max_ms: ms,
    };
    let rows: Vec<Row> = Network::ALL
        .iter()
        .enumerate()
        .map(|(k, &net)| Row {
            net,
            cost: cost(net, 256, 256, 64),
            // Ours (last) fastest, then Eigen, then the rest in the paper's order.
            timings: vec![(
                1,
                t(if net == Network::Ours {
                    1.0
                } else {
                    2.0 + k as f64
                }),
            )],
        })
        .collect();
    let meta = Meta {
        table: 3,
        h: 256,
        w: 256,
        ngf: 64,
        machine: "test".into(),
        command: "simrun bench-nets".into(),
        protocol: Protocol {
            warmup: 1,
            runs: 10,
            budget: None,
            min_runs: 1,
        },
    };
    let md = markdown(&meta, &rows);
    assert!(
        md.contains("Ranking here, 1 thread (mean): `ours` < `eigen` < `pix2pix`"),
        "{md}"
    );
    assert!(
        md.contains("Here, 1 thread: Eigen et al. 2nd, ours 1st of 7 (1st among the other groups' networks and ours); the claim as written does not hold."),
        "{md}"
    );
    // Eigen's row: 2 ms against ours' 1 ms, and the paper's 8.8 / 23.8 on the Nano.
    assert!(md.contains("| Eigen et al. [19] |"), "{md}");
    assert!(
        md.contains("| 2.0 / 2.0 | 10 | 2.00 | 8.8 | 5.1 | 1.4 | 0.37 |"),
        "{md}"
    );
    assert!(Claim::of(&[Network::Eigen, Network::Ours, Network::Pix2pix]).holds());
    assert!(!Claim::of(&[Network::Ours, Network::Eigen]).holds());
    // The paper's own Table 3 puts its Pix2Pix networks ahead of ours: the claim holds only without
    // them.
    assert!(
        md.contains("Ranking in the paper (Jetson Nano): `eigen` < `pix2pix-flow` < `pix2pix` < `ours` < `cyclegan` < `xin` < `kuznietsov`."),
        "{md}"
    );
    assert!(
        md.contains("In the paper's own table: Eigen et al. 1st, ours 4th of 7 (2nd among the other groups' networks and ours), so the claim holds only"),
        "{md}"
    );
}
