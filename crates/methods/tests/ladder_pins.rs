//! Pins the images of ladder specs that committed results depend on: checksums computed from the
//! code before the ladder grew its estimator-error keys (issue 51 part 3). A change here means
//! every committed run of these methods is stale.

use simrun_camera::Frame;
use simrun_methods::DepthMethod;
use simrun_methods::ladder::{self, RelCamera};

/// A 256 x 256 scene: a floor ramp, two boxes, a pole and sky.
fn scene(t: usize) -> Frame {
    let (w, h) = (256, 256);
    let depth = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if (40 + t..90 + t).contains(&x) && (60..200).contains(&y) {
                6.5 + 0.01 * y as f32
            } else if (150..230).contains(&x) && (100..180).contains(&y) {
                22.0
            } else if (120..124).contains(&x) && y > 30 {
                3.25
            } else if y < 110 {
                f32::INFINITY
            } else {
                300.0 / (y as f32 - 100.0)
            }
        })
        .collect();
    Frame {
        width: w,
        height: h,
        rgb: vec![],
        depth,
        has_rgb: false,
    }
}

/// FNV-1a over the images' bits, three ticks of one flight.
fn checksum(spec: &str, seed: u64) -> u64 {
    let mut m: RelCamera = match ladder::parse(spec) {
        Some(d) => RelCamera::new(d.unwrap()),
        None => RelCamera::metric(ladder::parse_metric(spec).unwrap().unwrap()),
    };
    assert_eq!(m.name(), spec, "the spec is canonical");
    m.begin_flight(seed);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut out = Vec::new();
    for t in 0..3 {
        m.estimate(&scene(t), &mut out).unwrap();
        for v in &out {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

/// Computed from the untouched code of commit c7164ea (seed 7, three ticks).
const PINS: &[(&str, u64)] = &[
    ("depth255-rel", 0xb78a9e440fc17c25),
    ("depth255-rel:noise=0.5", 0x3a925c9725d3784f),
    ("depth255-rel:noise=0.5,holes=0.3", 0x80b0552243453a05),
    ("depth255-rel:blur=2,scale=1.5,lowres=4", 0xb8b4f104af679ead),
    ("depth255:noise=0.25", 0xd9009e85863bb39e),
    ("depth255:noise=0.5,cell=8", 0x4970b7141e057305),
    ("depth255:holes=0.3", 0x426a9d78f6b2ce0f),
    (
        "depth255:noise=0.25,blur=1,scale=0.8,lowres=2,holes=0.1,cell=4",
        0xc551b04e146fefcf,
    ),
    ("depth255:scale=1.25", 0xfdffd0a87c3da15d),
];

#[test]
fn existing_ladder_specs_are_unchanged() {
    let specs = [
        "depth255-rel",
        "depth255-rel:noise=0.5",
        "depth255-rel:noise=0.5,holes=0.3",
        "depth255-rel:blur=2,scale=1.5,lowres=4",
        "depth255:noise=0.25",
        "depth255:noise=0.5,cell=8",
        "depth255:holes=0.3",
        "depth255:noise=0.25,blur=1,scale=0.8,lowres=2,holes=0.1,cell=4",
        "depth255:scale=1.25",
    ];
    let got: Vec<(&str, u64)> = specs.iter().map(|s| (*s, checksum(s, 7))).collect();
    for (s, c) in &got {
        println!("    (\"{s}\", 0x{c:016x}),");
    }
    assert_eq!(got, PINS);
}
