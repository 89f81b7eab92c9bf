//! The KITTI reader and the evaluation protocol on the synthetic fixture of `tools/make_fixture.py`
//! (KITTI's on-disk layout, known geometry): projected depth and metrics against values computed by
//! hand, and bad input naming its file.

use std::path::{Path, PathBuf};

use simrun_kitti::calib::Calib;
use simrun_kitti::eval::{Protocol, evaluate, garg_crop, resize_bilinear, summarize};
use simrun_kitti::split::{EIGEN_TEST, parse};
use simrun_kitti::{DepthMap, GroundTruth, KittiError, load_sample};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixture")
}

fn entries() -> Vec<simrun_kitti::split::Entry> {
    let path = fixture().join("split.txt");
    parse(&std::fs::read_to_string(&path).unwrap(), &path).unwrap()
}

fn constant(m: &DepthMap, v: f32) -> DepthMap {
    DepthMap {
        data: vec![v; m.data.len()],
        ..m.clone()
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn the_eigen_split_has_697_frames_of_28_drives() {
    let e = parse(EIGEN_TEST, Path::new("eigen")).unwrap();
    assert_eq!(e.len(), 697);
    let mut drives: Vec<&str> = e.iter().map(|x| x.drive.as_str()).collect();
    drives.sort();
    drives.dedup();
    assert_eq!(drives.len(), 28);
    assert!(e.iter().all(|x| x.camera == 2));
    assert_eq!(
        e[0].label(),
        "2011_09_26/2011_09_26_drive_0002_sync 0000000069"
    );
    assert_eq!(
        e[0].image(Path::new("K")),
        Path::new("K/2011_09_26/2011_09_26_drive_0002_sync/image_02/data/0000000069.png")
    );
}

#[test]
fn a_bad_list_line_is_named_with_its_number() {
    let err = parse(
        "# x\n2011_09_26/2011_09_26_drive_0002_sync 69 l\nfoo 12\n",
        Path::new("my.txt"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.starts_with("my.txt: line 3: three fields expected"),
        "{err}"
    );
    let err = parse(
        "2011_09_26/2011_09_26_drive_0002_sync 69 x\n",
        Path::new("l.txt"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("line 1: the side is not `l` or `r`"), "{err}");
    assert!(parse("\n# nothing\n", Path::new("e.txt")).is_err());
}

#[test]
fn the_calibration_composes_to_the_hand_computed_matrix() {
    let c = Calib::read(&fixture().join("2011_09_26"), 2).unwrap();
    assert_eq!(c.size, (64, 32));
    // P_rect_02 * R_rect_00 * [R T] with P = [[32,0,33,0],[0,32,17,0],[0,0,1,0]] and R mapping
    // (forward, left, up) to (-left, -up, forward).
    let want = [
        [33.0, -32.0, 0.0, 0.0],
        [17.0, 0.0, -32.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
    ];
    assert_eq!(c.velo_to_image, want);
}

#[test]
fn velodyne_points_land_where_the_geometry_says() {
    let e = entries();
    let s = load_sample(&fixture(), &e[0], GroundTruth::Velodyne).unwrap();
    let t = &s.truth;
    assert_eq!((t.width, t.height), (64, 32));
    // One point per pixel at 10 m; the nearer 5 m point on (40, 20) wins; the point behind the
    // scanner and the one far to the side land nowhere.
    for y in 0..32 {
        for x in 0..64 {
            let want = if (x, y) == (40, 20) { 5.0 } else { 10.0 };
            assert!(
                (t.at(x, y) - want).abs() < 1e-5,
                "({x}, {y}): {}",
                t.at(x, y)
            );
        }
    }
    assert!(s.previous.is_some(), "frame 0 is the previous image");
    let s2 = load_sample(&fixture(), &e[1], GroundTruth::Velodyne).unwrap();
    assert!((s2.truth.at(5, 27) - 20.0).abs() < 1e-5);
    assert!((s2.truth.at(5, 28) - 100.0).abs() < 1e-4);
}

#[test]
fn metrics_match_the_hand_computed_values() {
    let e = entries();
    let p = Protocol::default();
    // Garg's crop of 64x32: rows 13..31, columns 2..61: 18 x 59 = 1062 pixels.
    assert_eq!(garg_crop(64, 32), (13, 31, 2, 61));
    let s = load_sample(&fixture(), &e[0], GroundTruth::Velodyne).unwrap();
    // 9 m everywhere: 1061 pixels at 10 m are off by 1 (ratio 1.11), the 5 m one by 4 (ratio 1.8).
    let r = evaluate(&constant(&s.truth, 9.0), &s.truth, &p).unwrap();
    assert_eq!(r.pixels, 1062);
    let n = 1062.0;
    let m = r.metrics;
    assert!(close(m.rmse, ((1061.0f64 + 16.0) / n).sqrt()), "{m:?}");
    assert!(close(m.abs_rel, (1061.0 * 0.1 + 0.8) / n), "{m:?}");
    assert!(close(m.sq_rel, (1061.0 * 0.1 + 16.0 / 5.0) / n), "{m:?}");
    assert!(close(m.delta1, 1061.0 / n) && close(m.delta2, 1061.0 / n) && close(m.delta3, 1.0));
    // Drive 2: rows 28 and below are at 100 m, beyond the 80 m cap: 15 x 59 pixels at 20 m.
    let s2 = load_sample(&fixture(), &e[1], GroundTruth::Velodyne).unwrap();
    let r2 = evaluate(&constant(&s2.truth, 25.0), &s2.truth, &p).unwrap();
    assert_eq!(r2.pixels, 15 * 59);
    assert!(close(r2.metrics.rmse, 5.0) && close(r2.metrics.abs_rel, 0.25));
    assert!(close(r2.metrics.delta1, 0.0) && close(r2.metrics.delta2, 1.0));
    // The table's numbers are the mean over images.
    let sum = summarize(&[r, r2]);
    assert_eq!(sum.images, 2);
    assert!(close(sum.mean.rmse, (m.rmse + 5.0) / 2.0));
    // Predictions beyond the cap are clamped to it: 200 m counts as 80 m.
    let r3 = evaluate(&constant(&s2.truth, 200.0), &s2.truth, &p).unwrap();
    assert!(close(r3.metrics.rmse, 60.0), "{:?}", r3.metrics);
}

#[test]
fn median_scaling_takes_the_ratio_of_medians() {
    let e = entries();
    let s = load_sample(&fixture(), &e[0], GroundTruth::Velodyne).unwrap();
    let p = Protocol {
        median_scaling: true,
        ..Protocol::default()
    };
    // Median truth 10 m, median prediction 5 m: scaled by 2, every 10 m pixel is exact.
    let r = evaluate(&constant(&s.truth, 5.0), &s.truth, &p).unwrap();
    assert_eq!(r.ratio, Some(2.0));
    assert!(
        close(r.metrics.rmse, (25.0 / 1062.0f64).sqrt()),
        "{:?}",
        r.metrics
    );
    let sum = summarize(&[r, r]);
    assert_eq!(sum.ratio, Some((2.0, 0.0)));
}

#[test]
fn annotated_maps_are_read_in_metres_with_holes() {
    let e = entries();
    let s = load_sample(&fixture(), &e[1], GroundTruth::Annotated).unwrap();
    assert_eq!(s.truth.at(9, 20), 0.0);
    assert_eq!(s.truth.at(10, 20), 20.0);
    // Holes (columns 0-9) do not count: columns 10..61 of the crop, 51 x 18 pixels.
    let r = evaluate(&constant(&s.truth, 20.0), &s.truth, &Protocol::default()).unwrap();
    assert_eq!(r.pixels, 51 * 18);
    assert!(close(r.metrics.rmse, 0.0) && close(r.metrics.delta1, 1.0));
    // Drive 1 has no annotated map: the error names the file.
    let err = load_sample(&fixture(), &e[0], GroundTruth::Annotated).unwrap_err();
    assert!(
        err.to_string()
            .contains("proj_depth/groundtruth/image_02/0000000001.png"),
        "{err}"
    );
}

#[test]
fn bilinear_resizing_keeps_linear_ramps_and_constants() {
    let src: Vec<f32> = (0..4 * 2).map(|i| (i % 4) as f32).collect();
    // (A constant stays constant to rounding: a (1 - f) + a f need not be a in floats.)
    // Doubling a ramp 0..3 in x: interior samples at (x + 0.5) / 2 - 0.5.
    let out = resize_bilinear(&src, 4, 2, 8, 4);
    let row: Vec<f32> = out[..8].to_vec();
    assert_eq!(row, vec![0.0, 0.25, 0.75, 1.25, 1.75, 2.25, 2.75, 3.0]);
    assert_eq!(resize_bilinear(&src, 4, 2, 4, 2), src);
    assert!(
        resize_bilinear(&[7.0; 6], 3, 2, 5, 9)
            .iter()
            .all(|&v| (v - 7.0).abs() < 1e-5)
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("simrun-kitti-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    copy_dir(&fixture(), &d);
    d
}

#[test]
fn bad_input_names_the_file() {
    let e = entries();
    // A missing calibration file.
    let root = scratch("calib");
    std::fs::remove_file(root.join("2011_09_26/calib_cam_to_cam.txt")).unwrap();
    let err = load_sample(&root, &e[0], GroundTruth::Velodyne).unwrap_err();
    assert!(matches!(err, KittiError::Io { .. }));
    assert!(
        err.to_string().contains("2011_09_26/calib_cam_to_cam.txt"),
        "{err}"
    );
    // A calibration entry missing.
    std::fs::write(
        root.join("2011_09_26/calib_cam_to_cam.txt"),
        "S_rect_02: 64 32\n",
    )
    .unwrap();
    let err = load_sample(&root, &e[0], GroundTruth::Velodyne)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("calib_cam_to_cam.txt: no `P_rect_02` entry"),
        "{err}"
    );
    // A truncated velodyne scan.
    let root = scratch("velo");
    let scan =
        root.join("2011_09_26/2011_09_26_drive_0001_sync/velodyne_points/data/0000000001.bin");
    let bytes = std::fs::read(&scan).unwrap();
    std::fs::write(&scan, &bytes[..bytes.len() - 7]).unwrap();
    let err = load_sample(&root, &e[0], GroundTruth::Velodyne)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("0000000001.bin: truncated velodyne scan"),
        "{err}"
    );
    // A list entry without its image.
    let root = scratch("image");
    std::fs::remove_file(
        root.join("2011_09_26/2011_09_26_drive_0002_sync/image_02/data/0000000001.png"),
    )
    .unwrap();
    let err = load_sample(&root, &e[1], GroundTruth::Velodyne)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("image_02/data/0000000001.png: list entry `2011_09_26/2011_09_26_drive_0002_sync 0000000001` has no image here"),
        "{err}"
    );
    // A corrupt image.
    let root = scratch("png");
    let img = root.join("2011_09_26/2011_09_26_drive_0001_sync/image_02/data/0000000001.png");
    std::fs::write(&img, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let err = load_sample(&root, &e[0], GroundTruth::Velodyne)
        .unwrap_err()
        .to_string();
    assert!(err.contains("0000000001.png: not a readable PNG"), "{err}");
    for n in ["calib", "velo", "image", "png"] {
        let _ = std::fs::remove_dir_all(
            std::env::temp_dir().join(format!("simrun-kitti-{n}-{}", std::process::id())),
        );
    }
}

#[test]
fn a_frame_listed_twice_is_an_error_naming_both_lines() {
    let line = "2011_09_26/2011_09_26_drive_0002_sync 69 l";
    let text = format!("{line}\n2011_09_26/2011_09_26_drive_0002_sync 70 l\n{line}\n");
    let err = parse(&text, Path::new("dup.txt")).unwrap_err().to_string();
    assert!(
        err.starts_with("dup.txt: line 3: the frame of line 1 again"),
        "{err}"
    );
    // The same frame from the other camera is another frame.
    let text = format!("{line}\n2011_09_26/2011_09_26_drive_0002_sync 69 r\n");
    assert_eq!(parse(&text, Path::new("lr.txt")).unwrap().len(), 2);
}
