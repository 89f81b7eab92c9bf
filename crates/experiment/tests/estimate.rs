//! `simrun estimate`'s library: one frame pair through a method from PNG files gives what the
//! method gives the planner in a flight, and the raw output is the network's own.

use simrun_camera::Frame;
use simrun_experiment::estimate::{estimate, write};
use simrun_experiment::gym::{Action, Session};
use simrun_experiment::spec::RunSpec;
use simrun_methods::learned::relative_0_255;
use std::path::PathBuf;

fn ours() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../results/models/ours.bin"
    ))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("simrun-estimate-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn two_frames() -> (Frame, Frame) {
    let s = Session::new(&RunSpec {
        map: "city".into(),
        flights: Some(2),
        ..Default::default()
    })
    .unwrap();
    let a = s.reset(1).unwrap();
    let b = s.step(Action::Section(144)).unwrap();
    let f = |o: simrun_experiment::gym::Obs| Frame {
        width: o.width,
        height: o.height,
        rgb: o.rgb,
        depth: o.depth,
        has_rgb: true,
    };
    (f(a), f(b))
}

#[test]
fn a_frame_pair_from_png_gives_what_the_method_gives_in_flight() {
    let d = dir("ours");
    let (a, b) = two_frames();
    let (pa, pb) = (d.join("prev.png"), d.join("rgb.png"));
    simrun_flow::vis::write_png_rgb(&pa, a.width, a.height, &a.rgb).unwrap();
    simrun_flow::vis::write_png_rgb(&pb, b.width, b.height, &b.rgb).unwrap();

    let e = estimate("ours", Some(&ours()), &pa, &pb).unwrap();
    let (factory, _) = simrun_methods::factory("ours", Some(&ours())).unwrap();
    let mut m = factory().unwrap();
    m.begin_flight(0);
    let mut in_flight = Vec::new();
    m.estimate(&a, &mut in_flight).unwrap();
    m.estimate(&b, &mut in_flight).unwrap();
    assert_eq!(e.planner, in_flight);

    // The raw output is the network's depth at its size, and the planner's image is its relative
    // 0-255 rescaling, resized.
    let (w, h, raw, _) = e.raw.clone().unwrap();
    assert_eq!((w, h), (128, 128));
    let mut rel = raw.clone();
    relative_0_255(&mut rel);
    let mut resized = Vec::new();
    simrun_nets::input::resize_nearest(&rel, 128, 256, 256, &mut resized);
    assert_eq!(resized, e.planner);

    // An output stem whose files would overwrite an input frame is refused, and the frame kept.
    let before = std::fs::read(&pb).unwrap();
    let err = write(&e, &d.join("rgb"), true, &[&pa, &pb])
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("rgb.png is the input"), "{err}");
    assert_eq!(std::fs::read(&pb).unwrap(), before);
    let files = write(&e, &d.join("depth"), true, &[&pa, &pb]).unwrap();
    let npy = std::fs::read(&files.npy).unwrap();
    assert_eq!(
        npy.len() % 64,
        0,
        "header and 128x128x4 bytes are both 64-aligned"
    );
    let grey = simrun_flow::vis::read_png_gray(&files.png).unwrap();
    assert_eq!((grey.width, grey.height), (256, 256));
    assert!(files.color.unwrap().exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_inputs_are_errors_naming_the_problem() {
    let d = dir("bad");
    let (a, _) = two_frames();
    let pa = d.join("a.png");
    simrun_flow::vis::write_png_rgb(&pa, a.width, a.height, &a.rgb).unwrap();
    let small = d.join("small.png");
    simrun_flow::vis::write_png_rgb(&small, 2, 2, &[0; 12]).unwrap();
    let e = estimate("depth255", None, &pa, &pa)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("does not read colour images"), "{e}");
    let e = estimate("ours", Some(&ours()), &pa, &small)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("small.png is 2x2") || e.contains("is 256x256 but"),
        "{e}"
    );
    let e = format!(
        "{:#}",
        estimate("ours", Some(&ours()), &pa, &d.join("none.png"))
            .err()
            .unwrap()
    );
    assert!(e.contains("none.png"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}
