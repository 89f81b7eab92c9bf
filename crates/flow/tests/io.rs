//! `.flo` and PNG round trips, visualisation.

use simrun_flow::{FlowField, GrayImage, flo, vis};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("simrun-flow-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn flo_round_trip_and_format() {
    let (w, h) = (7, 3);
    let data: Vec<f32> = (0..2 * w * h).map(|i| i as f32 * 0.25 - 3.0).collect();
    let mut f = FlowField::from_data(w, h, data).unwrap();
    f.data[5] = f32::NAN;
    let p = tmp("a.flo");
    flo::write_flo(&p, &f).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(&bytes[..4], b"PIEH");
    assert_eq!(bytes.len(), 12 + 8 * w * h);
    assert_eq!(i32::from_le_bytes(bytes[4..8].try_into().unwrap()), 7);
    let g = flo::read_flo(&p).unwrap();
    assert_eq!((g.width, g.height), (w, h));
    assert!(g.data[5].is_nan());
    for (i, (a, b)) in f.data.iter().zip(&g.data).enumerate() {
        if i != 5 {
            assert_eq!(a, b);
        }
    }
    // Truncated and foreign files are clear errors.
    std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
    assert!(
        flo::read_flo(&p)
            .unwrap_err()
            .to_string()
            .contains("expected")
    );
    std::fs::write(&p, b"not a flow file at all").unwrap();
    assert!(flo::read_flo(&p).unwrap_err().to_string().contains("PIEH"));
}

#[test]
fn opencv_written_flo_is_readable() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let f = flo::read_flo(dir.join("translation_camera_cv_box.flo")).unwrap();
    assert_eq!((f.width, f.height), (128, 128));
    assert!(f.is_finite());
}

#[test]
fn png_grey_round_trip_and_rgb_conversion() {
    let (w, h) = (5, 4);
    let g: Vec<u8> = (0..w * h).map(|i| (i * 12) as u8).collect();
    let p = tmp("g.png");
    vis::write_png_gray(&p, w, h, &g).unwrap();
    let img = vis::read_png_gray(&p).unwrap();
    assert_eq!(img, GrayImage::from_u8(w, h, &g).unwrap());
    // RGB: OpenCV's weights, rounded.
    let rgb: Vec<u8> = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 200, 30]]
        .iter()
        .flatten()
        .copied()
        .collect();
    let p = tmp("c.png");
    vis::write_png_rgb(&p, 4, 1, &rgb).unwrap();
    let img = vis::read_png_gray(&p).unwrap();
    assert_eq!(img.data, vec![76.0, 150.0, 29.0, 124.0]);
}

#[test]
fn colour_wheel_and_magnitude() {
    let f = FlowField::from_data(4, 1, vec![0.0, 0.0, 2.0, 0.0, -2.0, 0.0, f32::NAN, 0.0]).unwrap();
    let rgb = vis::flow_to_rgb(&f, None);
    assert_eq!(&rgb[..3], &[255, 255, 255]); // zero motion is white
    assert_ne!(&rgb[3..6], &rgb[6..9]); // opposite directions differ in hue
    assert_eq!(&rgb[9..12], &[0, 0, 0]); // unknown is black
    let mag = vis::magnitude_to_gray(&f, Some(4.0));
    assert_eq!(mag, vec![0, 128, 128, 0]);
    assert_eq!(f.magnitude()[1], 2.0);
    let p = tmp("v.png");
    vis::write_flow_png(&p, &f, None).unwrap();
    vis::write_magnitude_png(tmp("m.png"), &f, None).unwrap();
    assert!(std::fs::metadata(&p).unwrap().len() > 0);
}

/// A tiny PNG whose header claims 60000 x 60000 pixels is refused from the header, before any
/// allocation of its size.
#[test]
fn an_oversized_png_header_is_refused_before_decoding() {
    let mut header = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut header, 60_000, 60_000);
        // 16-bit RGBA: decoding would need 28.8 GB, more than the machine has.
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Sixteen);
        drop(enc.write_header().unwrap());
    }
    // Signature and IHDR, then an IDAT of a few bytes and IEND.
    let mut bytes = header[..33].to_vec();
    let chunk = |bytes: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]| {
        bytes.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut h = crc32fast::Hasher::new();
        h.update(kind);
        h.update(data);
        bytes.extend_from_slice(kind);
        bytes.extend_from_slice(data);
        bytes.extend_from_slice(&h.finalize().to_be_bytes());
    };
    chunk(&mut bytes, b"IDAT", &[0x78, 0x9c, 0x03, 0x00]);
    chunk(&mut bytes, b"IEND", &[]);
    assert!(bytes.len() < 100, "{} bytes", bytes.len());
    let p = std::env::temp_dir().join(format!("simrun-huge-{}.png", std::process::id()));
    std::fs::write(&p, &bytes).unwrap();
    let e = vis::read_png_gray(&p).unwrap_err().to_string();
    assert!(e.contains(&p.display().to_string()), "{e}");
    assert!(e.contains("60000x60000") && e.contains("limit"), "{e}");
    let _ = std::fs::remove_file(&p);
}
