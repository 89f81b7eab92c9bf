//! Edge cases: constant and tiny images, odd sizes, mismatched sizes,
//! invalid parameters, NaN-free output, initial flow, determinism.

use simrun_flow::{Farneback, FarnebackParams, FlowError, FlowField, GrayImage};

/// A smooth but textured test pattern shifted by (dx, dy).
fn pattern(w: usize, h: usize, dx: f32, dy: f32) -> GrayImage {
    let f = |x: f32, y: f32| {
        128.0
            + 40.0 * (0.31 * x + 0.5).sin() * (0.23 * y).cos()
            + 30.0 * (0.17 * x - 0.29 * y).sin()
            + 20.0 * (0.41 * y + 0.13 * x).cos()
    };
    let data = (0..w * h)
        .map(|i| f((i % w) as f32 - dx, (i / w) as f32 - dy))
        .collect();
    GrayImage::from_f32(w, h, data).unwrap()
}

fn calc(p: FarnebackParams, a: &GrayImage, b: &GrayImage) -> FlowField {
    let mut fb = Farneback::new(p).unwrap();
    let mut out = FlowField::default();
    fb.calc(a, b, &mut out).unwrap();
    out
}

#[test]
fn constant_images_give_zero_flow() {
    for (w, h) in [(64, 64), (33, 17), (1, 1)] {
        let a = GrayImage::from_f32(w, h, vec![77.0; w * h]).unwrap();
        let b = GrayImage::from_f32(w, h, vec![77.0; w * h]).unwrap();
        let f = calc(FarnebackParams::default(), &a, &b);
        assert!(f.data.iter().all(|&v| v == 0.0), "{w}x{h}");
        // Different constants: still no structure, so no motion.
        let c = GrayImage::from_f32(w, h, vec![200.0; w * h]).unwrap();
        let f = calc(FarnebackParams::default(), &a, &c);
        assert!(f.is_finite());
        assert!(f.max_magnitude() < 1e-3, "{w}x{h}: {}", f.max_magnitude());
    }
}

#[test]
fn tiny_images_are_finite() {
    for (w, h) in [
        (1, 1),
        (2, 1),
        (1, 7),
        (3, 3),
        (5, 4),
        (9, 13),
        (14, 14),
        (31, 40),
    ] {
        for gaussian in [false, true] {
            for poly_n in [5, 7] {
                let p = FarnebackParams {
                    gaussian,
                    poly_n,
                    ..FarnebackParams::default()
                };
                let f = calc(p, &pattern(w, h, 0.0, 0.0), &pattern(w, h, 0.6, -0.4));
                assert_eq!((f.width, f.height, f.data.len()), (w, h, 2 * w * h));
                assert!(f.is_finite(), "{w}x{h} gaussian={gaussian} poly_n={poly_n}");
            }
        }
    }
}

#[test]
fn recovers_subpixel_translation_on_odd_sizes() {
    for (w, h, dx, dy) in [
        (97, 61, 0.7, -0.4),
        (128, 96, 2.3, 1.6),
        (75, 75, -1.2, 0.3),
    ] {
        for gaussian in [false, true] {
            let p = FarnebackParams {
                gaussian,
                ..FarnebackParams::default()
            };
            let f = calc(p, &pattern(w, h, 0.0, 0.0), &pattern(w, h, dx, dy));
            // Mean over the interior (the window needs support).
            let (mut su, mut sv, mut n) = (0.0f64, 0.0f64, 0.0f64);
            for y in 12..h - 12 {
                for x in 12..w - 12 {
                    let (u, v) = f.get(x, y);
                    su += f64::from(u);
                    sv += f64::from(v);
                    n += 1.0;
                }
            }
            let (mu, mv) = (su / n, sv / n);
            assert!(
                (mu - f64::from(dx)).abs() < 0.05 && (mv - f64::from(dy)).abs() < 0.05,
                "{w}x{h} gaussian={gaussian}: got ({mu:.3}, {mv:.3}) want ({dx}, {dy})"
            );
        }
    }
}

#[test]
fn mismatched_sizes_are_an_error() {
    let mut fb = Farneback::new(FarnebackParams::default()).unwrap();
    let mut out = FlowField::default();
    let err = fb
        .calc(
            &pattern(64, 48, 0.0, 0.0),
            &pattern(64, 47, 0.0, 0.0),
            &mut out,
        )
        .unwrap_err();
    assert!(matches!(err, FlowError::SizeMismatch { .. }), "{err}");
    assert!(err.to_string().contains("64x47"), "{err}");
    // Raw slices with different lengths.
    let a = vec![0u8; 64 * 48];
    let b = vec![0u8; 64 * 48 - 1];
    assert!(fb.calc_slices(64, 48, &a, &b, &mut out).is_err());
    // A buffer that does not match its stated size.
    assert!(GrayImage::from_f32(10, 10, vec![0.0; 99]).is_err());
    // Empty images.
    assert!(matches!(
        fb.calc_slices::<u8>(0, 5, &[], &[], &mut out),
        Err(FlowError::Empty { .. })
    ));
    // Initial flow of the wrong size.
    let mut fb = Farneback::new(FarnebackParams {
        use_initial_flow: true,
        ..FarnebackParams::default()
    })
    .unwrap();
    let mut wrong = FlowField::new(10, 10);
    let img = pattern(64, 48, 0.0, 0.0);
    assert!(matches!(
        fb.calc(&img, &img, &mut wrong),
        Err(FlowError::SizeMismatch { .. })
    ));
}

#[test]
fn invalid_parameters_are_rejected() {
    let d = FarnebackParams::default();
    for p in [
        FarnebackParams {
            pyr_scale: 1.0,
            ..d
        },
        FarnebackParams {
            pyr_scale: 0.0,
            ..d
        },
        FarnebackParams { poly_n: 6, ..d },
        FarnebackParams { winsize: 0, ..d },
        FarnebackParams {
            poly_sigma: f64::NAN,
            ..d
        },
    ] {
        assert!(
            matches!(Farneback::new(p), Err(FlowError::InvalidParam(_))),
            "{p:?}"
        );
    }
}

#[test]
fn nan_and_infinite_input_samples_give_finite_output() {
    let a = pattern(48, 40, 0.0, 0.0);
    let mut b = pattern(48, 40, 1.0, 0.5);
    b.data[100] = f32::NAN;
    b.data[200] = f32::INFINITY;
    b.data[300] = f32::NEG_INFINITY;
    let f = calc(FarnebackParams::default(), &a, &b);
    assert!(f.is_finite());
    // Extreme but finite contrast.
    let big: Vec<f32> = a.data.iter().map(|v| v * 1e15).collect();
    let big = GrayImage::from_f32(48, 40, big).unwrap();
    let f = calc(FarnebackParams::default(), &big, &b);
    assert!(f.is_finite());
}

#[test]
fn u8_and_f32_inputs_agree() {
    let (w, h) = (80, 60);
    let a = pattern(w, h, 0.0, 0.0);
    let b = pattern(w, h, 1.3, -0.8);
    let a8: Vec<u8> = a.data.iter().map(|v| v.round() as u8).collect();
    let b8: Vec<u8> = b.data.iter().map(|v| v.round() as u8).collect();
    let mut fb = Farneback::new(FarnebackParams::default()).unwrap();
    let mut f8 = FlowField::default();
    fb.calc_slices(w, h, &a8, &b8, &mut f8).unwrap();
    let af = GrayImage::from_u8(w, h, &a8).unwrap();
    let bf = GrayImage::from_u8(w, h, &b8).unwrap();
    let mut ff = FlowField::default();
    fb.calc(&af, &bf, &mut ff).unwrap();
    assert_eq!(f8, ff);
}

#[test]
fn deterministic_and_buffer_reuse_is_clean() {
    let a = pattern(96, 64, 0.0, 0.0);
    let b = pattern(96, 64, 1.7, 0.9);
    let small_a = pattern(40, 36, 0.0, 0.0);
    let small_b = pattern(40, 36, 0.5, 0.5);
    let mut fb = Farneback::new(FarnebackParams::default()).unwrap();
    let mut f1 = FlowField::default();
    fb.calc(&a, &b, &mut f1).unwrap();
    // A different size in between must not leak into the next result.
    let mut tmp = FlowField::default();
    fb.calc(&small_a, &small_b, &mut tmp).unwrap();
    let mut f2 = FlowField::new(3, 3);
    fb.calc(&a, &b, &mut f2).unwrap();
    assert_eq!(f1, f2);
    // A fresh estimator gives the same bits.
    assert_eq!(f1, calc(FarnebackParams::default(), &a, &b));
}

#[test]
fn initial_flow_is_used() {
    // A large shift the pyramid-free estimator cannot find on its own, but
    // can refine from a good initial estimate.
    let (w, h) = (96, 96);
    let a = pattern(w, h, 0.0, 0.0);
    let b = pattern(w, h, 6.3, -4.2);
    let p = FarnebackParams {
        levels: 0,
        ..FarnebackParams::default()
    };
    let interior = |f: &FlowField| {
        let mut e = 0.0f64;
        let mut n = 0.0;
        for y in 20..h - 20 {
            for x in 20..w - 20 {
                let (u, v) = f.get(x, y);
                e += (f64::from(u) - 6.3).hypot(f64::from(v) + 4.2);
                n += 1.0;
            }
        }
        e / n
    };
    let without = calc(p, &a, &b);
    let mut fb = Farneback::new(FarnebackParams {
        use_initial_flow: true,
        ..p
    })
    .unwrap();
    let mut with = FlowField::new(w, h);
    for px in with.data.chunks_exact_mut(2) {
        px[0] = 6.0;
        px[1] = -4.0;
    }
    fb.calc(&a, &b, &mut with).unwrap();
    let (e0, e1) = (interior(&without), interior(&with));
    assert!(e1 < 0.05, "with initial flow: EPE {e1}");
    assert!(e0 > 4.0 * e1, "without {e0} vs with {e1}");
    // With a pyramid, the initial flow is resampled to the coarsest level.
    let mut fb = Farneback::new(FarnebackParams {
        use_initial_flow: true,
        ..FarnebackParams::default()
    })
    .unwrap();
    let mut with = FlowField::new(w, h);
    for px in with.data.chunks_exact_mut(2) {
        px[0] = 6.0;
        px[1] = -4.0;
    }
    fb.calc(&a, &b, &mut with).unwrap();
    assert!(
        interior(&with) < 0.05,
        "pyramid + initial: {}",
        interior(&with)
    );
}

#[test]
fn network_scaling_helper() {
    let f = FlowField::from_data(2, 1, vec![8.0, -4.0, 40.0, f32::NAN]).unwrap();
    let mut planar = Vec::new();
    f.normalized_planar_into(16.0, &mut planar);
    assert_eq!(planar, vec![0.5, 1.0, -0.25, 0.0]);
    let mut inter = Vec::new();
    f.normalized_interleaved_into(16.0, &mut inter);
    assert_eq!(inter, vec![0.5, -0.25, 1.0, 0.0]);
}
