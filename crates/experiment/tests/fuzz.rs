//! Hostile input: every parser on mutated and random input ends in `Ok` or a typed error, never a
//! panic, and within bounded time and memory. Covered: suites (parsed, then planned and their first
//! route drawn), suites with a `[protocol]` table and grid files, world files (parsed, validated, and
//! generated when accepted), result files (the validating reader), ONNX sidecars, OBJ text, PNG
//! headers, weights-file headers, and journals torn at any byte, inside multi-byte characters
//! included.
//!
//! A longer run: `PROPTEST_CASES=100000 cargo test --release --workspace --test fuzz` (with
//! `--workspace`, the build shares the workspace's dependency builds).

use proptest::prelude::*;
use simrun_experiment::journal::Journal;
use simrun_harness::{Settings, Suite};
use std::path::{Path, PathBuf};

/// Values that break careless parsers, put in place of a number.
const NASTY: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "-1",
    "1e30",
    "-1e30",
    "1e-40",
    "1e12",
    "18446744073709551616",
    "4294967296",
    "0.5",
    "3",
    "\"x\"",
    "[]",
    "[1.0]",
    "[nan, nan]",
    "[1e30, 1e30]",
    "[5.0, 2.0]",
    "true",
    "{}",
];

/// One edit of a text: replace a number by a nasty value, or change, insert or delete a byte.
#[derive(Clone, Debug)]
enum Edit {
    Number(usize, usize),
    Byte(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let one = prop_oneof![
        4 => (any::<usize>(), 0..NASTY.len()).prop_map(|(i, k)| Edit::Number(i, k)),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Byte(i, b)),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
        1 => any::<usize>().prop_map(Edit::Delete),
        1 => any::<usize>().prop_map(Edit::Truncate),
    ];
    prop::collection::vec(one, 1..6)
}

/// Where the numbers of a text are: runs of digits, signs, dots and exponents that start with a
/// digit or a sign.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut v = vec![];
    let mut i = 0;
    while i < text.len() {
        let starts = text[i].is_ascii_digit()
            || (text[i] == b'-' && text.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (text[i - 1].is_ascii_alphabetic() || text[i - 1] == b'_');
        if starts && !after_word {
            let j = (i + 1..text.len())
                .find(|&j| !(text[j].is_ascii_digit() || b".eE+-_".contains(&text[j])))
                .unwrap_or(text.len());
            v.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    v
}

/// Numbers a world file could plausibly hold, at and around the edges of the limits.
fn plausible() -> impl Strategy<Value = String> {
    prop_oneof![
        (-300.0f64..3000.0).prop_map(|v| format!("{v:.3}")),
        (0.0f64..20.0).prop_map(|v| format!("{v:.3}")),
        (0u64..300).prop_map(|v| v.to_string()),
        prop::sample::select(vec![
            "0", "0.0", "1", "1.0", "10.0", "1e-3", "2000.0", "100000"
        ])
        .prop_map(String::from),
    ]
}

fn apply(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut t = base.to_vec();
    for e in edits {
        let n = t.len().max(1);
        match *e {
            Edit::Number(i, k) => {
                let nums = numbers(&t);
                if !nums.is_empty() {
                    let (a, b) = nums[i % nums.len()];
                    t.splice(a..b, NASTY[k].bytes());
                }
            }
            Edit::Byte(i, b) if !t.is_empty() => t[i % n] = b,
            Edit::Insert(i, b) => t.insert(i % (t.len() + 1), b),
            Edit::Delete(i) if !t.is_empty() => {
                t.remove(i % n);
            }
            Edit::Truncate(i) => t.truncate(i % (t.len() + 1)),
            _ => {}
        }
    }
    t
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(cases),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

const CUBE_OBJ: &str = "# a cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/1/1\nf 5 6 7\nf -1 -2 -3\no second\nv 2 2 2\n\
v 3 2 2\nv 2 3 2\nf 9 10 11\n";

/// A small real result file (2 flights on Blocks, 2 on Coastline), flown once per test process.
fn small_result() -> &'static [u8] {
    static BASE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BASE.get_or_init(|| {
        let mut suite = Suite::paper();
        suite.flights = 2;
        let maps = ["blocks".to_string(), "coastline".to_string()];
        let plan = simrun_experiment::run::Plan::new(
            suite,
            Settings::default(),
            ("depth255", None),
            &maps,
            None,
            Some(1),
        )
        .unwrap();
        let f = plan
            .execute(
                None,
                false,
                &simrun_experiment::record::RecordOpts::default(),
                &simrun_experiment::run::Silent,
            )
            .unwrap();
        serde_json::to_vec_pretty(&f).unwrap()
    })
}

proptest! {
    #![proptest_config(config(2000))]

    /// Result files: read by the one validating reader every command and Python use; a file it
    /// accepts is one that tabulates, and every error names the file.
    #[test]
    fn result_files(e in edits()) {
        let dir = std::env::temp_dir().join(format!("simrun-fuzz-results-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.json");
        std::fs::write(&path, apply(small_result(), &e)).unwrap();
        match simrun_experiment::results::read_results(&path) {
            Ok(f) => {
                let _ = simrun_harness::summary_table(&f.runs);
                for r in &f.runs {
                    prop_assert!(r.flights.len() <= f.suite.flights);
                }
            }
            Err(err) => prop_assert!(
                simrun_experiment::error_line(&err).contains("r.json"),
                "{}", simrun_experiment::error_line(&err)
            ),
        }
    }

    /// ONNX sidecars: parsed to `Ok` or to one error naming the file.
    #[test]
    fn onnx_sidecars(e in edits()) {
        let base = std::fs::read(repo("tests/onnx/mono_unet.toml")).unwrap();
        let text = String::from_utf8_lossy(&apply(&base, &e)).into_owned();
        if let Err(err) = simrun_methods::onnx::Sidecar::parse(&text, Path::new("side.toml")) {
            prop_assert!(err.contains("side.toml"), "{err}");
        }
    }

    /// Suites: parse, plan (which checks every limit and the geometry against each world), and draw
    /// the first route of each map.
    #[test]
    fn suites(which in 0..2usize, e in edits()) {
        let base = std::fs::read(repo(["scenarios/ci.toml", "scenarios/paper.toml"][which])).unwrap();
        let text = String::from_utf8_lossy(&apply(&base, &e)).into_owned();
        let Ok(suite) = Suite::parse(&text, "fuzz.toml") else { return Ok(()) };
        let maps: Vec<String> = suite.maps.iter().take(2).cloned().collect();
        let Ok(plan) = simrun_experiment::run::Plan::new(
            suite, Settings::default(), ("depth255", None), &maps, None, Some(1),
        ) else { return Ok(()) };
        for (map, cfg) in &plan.maps {
            let seed = simrun_harness::suite::world_seed(&plan.suite, map, 0);
            let world = simrun_world::generate(cfg, seed);
            let _ = simrun_harness::suite::route(&plan.suite, map, 0, &world);
        }
    }

    /// Suite files with a `[protocol]` table and grid files: read (the table split off the suite,
    /// then both checked) and, when accepted, their designs and settings resolved; an error names
    /// the file.
    #[test]
    fn protocol_suites_and_grids(which in 0..6usize, e in edits()) {
        let name = [
            "scenarios/measuring-ci.toml",
            "scenarios/protocol-grid.toml",
            "scenarios/measured-grid.toml",
            "scenarios/study-grid.toml",
            "scenarios/latency-grid.toml",
            "scenarios/ladder-grid.toml",
        ][which];
        let base = std::fs::read(repo(name)).unwrap();
        let dir = std::env::temp_dir().join(format!("simrun-fuzz-protocol-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("f{which}.toml"));
        std::fs::write(&path, apply(&base, &e)).unwrap();
        if which == 0 {
            match simrun_experiment::spec::parse_suite_protocol(&path) {
                Ok((suite, protocol)) => {
                    prop_assert!(suite.validate().is_ok() && protocol.validate().is_ok());
                }
                Err(err) => prop_assert!(
                    simrun_experiment::error_line(&err).contains("f0.toml"),
                    "{}", simrun_experiment::error_line(&err)
                ),
            }
        } else {
            match simrun_experiment::sweep::Grid::load(&path) {
                Ok(g) => {
                    let designs = g.designs();
                    prop_assert!(!designs.is_empty());
                    for m in g.methods.iter().take(2) {
                        let _ = g.spec(&designs[0], m, Some(1)).settings();
                    }
                }
                Err(err) => prop_assert!(
                    simrun_experiment::error_line(&err).contains(&format!("f{which}.toml")),
                    "{}", simrun_experiment::error_line(&err)
                ),
            }
        }
    }

    /// World files: parsed and validated (meshes come from a small cube), and every file that is
    /// accepted generates, within the obstacle limit and with finite positions only.
    #[test]
    fn world_files(which in 0..4usize, e in edits(), seed in any::<u64>()) {
        let name = simrun_maps::MAPS[which];
        let base = std::fs::read(repo(&format!("worlds/{name}.toml"))).unwrap();
        let text = String::from_utf8_lossy(&apply(&base, &e)).into_owned();
        let parsed = simrun_world::WorldConfig::parse_with(
            &text, Path::new("fuzz.toml"), PathBuf::new(),
            &|p, scale, y_up| simrun_world::parse_obj(CUBE_OBJ.as_bytes(), p, scale, y_up),
        );
        if let Ok(cfg) = parsed {
            let world = simrun_world::generate(&cfg, seed);
            prop_assert!(world.obstacles.len() as f64 <= simrun_world::limits::MAX_OBSTACLES);
            for o in &world.obstacles {
                prop_assert!(o.position.is_finite(), "{:?} at {:?}", o.kind, o.position);
            }
        }
    }

    /// The generator: world files whose numbers are replaced by plausible ones (so that most still
    /// parse), generated when accepted, within the obstacle limit and with finite positions only.
    #[test]
    fn world_generator(which in 0..4usize, seed in any::<u64>(),
                       nums in prop::collection::vec((any::<usize>(), plausible()), 1..5)) {
        let name = simrun_maps::MAPS[which];
        let mut text = std::fs::read(repo(&format!("worlds/{name}.toml"))).unwrap();
        for (i, v) in &nums {
            let at = numbers(&text);
            let (a, b) = at[i % at.len()];
            text.splice(a..b, v.bytes());
        }
        let text = String::from_utf8_lossy(&text).into_owned();
        let parsed = simrun_world::WorldConfig::parse_with(
            &text, Path::new("fuzz.toml"), PathBuf::new(),
            &|p, scale, y_up| simrun_world::parse_obj(CUBE_OBJ.as_bytes(), p, scale, y_up),
        );
        if let Ok(cfg) = parsed {
            let world = simrun_world::generate(&cfg, seed);
            prop_assert!(world.obstacles.len() as f64 <= simrun_world::limits::MAX_OBSTACLES);
            for o in &world.obstacles {
                prop_assert!(o.position.is_finite(), "{:?} at {:?}", o.kind, o.position);
            }
        }
    }

    /// OBJ text, mutated from a small valid file or random, at any scale.
    #[test]
    fn obj_text(e in edits(), random in prop::collection::vec(any::<u8>(), 0..200), pick in 0..3u8,
                scale in prop_oneof![Just(1.0f32), Just(f32::NAN), Just(1e30), Just(0.0), -10.0f32..10.0],
                y_up in any::<bool>()) {
        let bytes = match pick {
            0 => apply(CUBE_OBJ.as_bytes(), &e),
            1 => random,
            _ => [CUBE_OBJ.as_bytes(), &random].concat(),
        };
        let _ = simrun_world::parse_obj(&bytes, Path::new("fuzz.obj"), scale, y_up);
    }

    /// PNG: a small valid image with bytes changed (its header's size included, with the CRC fixed
    /// half the time so that the decoder believes it).
    #[test]
    fn png_headers(e in edits(), w in prop_oneof![1u32..64, Just(4096), Just(4097), Just(60_000), Just(u32::MAX)],
                   h in prop_oneof![1u32..64, Just(4096), Just(60_000), Just(u32::MAX)], fix_crc in any::<bool>()) {
        let mut png = small_png();
        png[16..20].copy_from_slice(&w.to_be_bytes());
        png[20..24].copy_from_slice(&h.to_be_bytes());
        if fix_crc {
            let crc = crc(&png[12..29]);
            png[29..33].copy_from_slice(&crc.to_be_bytes());
        }
        let bytes = if e.len() > 2 { apply(&png, &e) } else { png };
        let _ = simrun_flow::vis::decode_png_gray(std::io::Cursor::new(bytes.clone()), Path::new("fuzz.png"));
        let _ = simrun_flow::vis::decode_png_rgb(std::io::Cursor::new(bytes), Path::new("fuzz.png"));
    }

    /// Weights files: a small valid file with bytes changed and, half the time, the checksum
    /// recomputed so that the header is parsed.
    #[test]
    fn weights_headers(e in edits(), fix_sum in any::<bool>()) {
        let mut bytes = apply(&small_weights(), &e);
        if fix_sum && bytes.len() >= 8 {
            let body = bytes.len() - 8;
            let sum = simrun_hash::fnv1a64(&bytes[..body]);
            bytes[body..].copy_from_slice(&sum.to_le_bytes());
        }
        if let Ok(c) = simrun_nets::io::Container::from_bytes(&bytes, Path::new("fuzz.bin")) {
            prop_assert!(c.config.validate().is_ok());
        }
    }

    /// Journals torn at any byte (inside the multi-byte characters of a map's name included), or with
    /// a byte changed: resuming either keeps every complete line or is an error, never a panic.
    #[test]
    fn journals(cut in any::<usize>(), flip in prop::option::of((any::<usize>(), any::<u8>()))) {
        let (dir, full, run, lines) = journal_fixture();
        let mut bytes = full[..cut % (full.len() + 1)].to_vec();
        if let Some((i, b)) = flip && !bytes.is_empty() {
            let n = bytes.len();
            bytes[i % n] = b;
        }
        let path = dir.join(format!("j-{}.jsonl", cut % 100_000));
        std::fs::write(&path, &bytes).unwrap();
        let r = Journal::open(&path, &run, true);
        if flip.is_none() {
            // Untouched but torn: resuming keeps every complete flight line (a torn header is a
            // journal of nothing yet).
            let complete = bytes.iter().filter(|&&b| b == b'\n').count();
            let (_, done) = r.map_err(|e| TestCaseError::fail(format!("{e:#}")))?;
            let kept: usize = done.values().map(|m| m.len()).sum();
            prop_assert_eq!(kept, complete.saturating_sub(1));
            prop_assert!(kept <= lines);
            // And the journal reads back: a second resume sees the same.
            let (_, again) = Journal::open(&path, &run, true).map_err(|e| TestCaseError::fail(format!("{e:#}")))?;
            prop_assert_eq!(again.values().map(|m| m.len()).sum::<usize>(), kept);
        }
        let _ = std::fs::remove_file(&path);
    }
}

fn crc(bytes: &[u8]) -> u32 {
    // CRC-32 (IEEE), bit by bit: the PNG chunk checksum.
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 {
                (c >> 1) ^ 0xedb8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn small_png() -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, 8, 8);
        enc.set_color(png::ColorType::Rgb);
        let mut w = enc.write_header().unwrap();
        let data: Vec<u8> = (0..8 * 8 * 3).map(|i| (i * 7 % 256) as u8).collect();
        w.write_image_data(&data).unwrap();
    }
    out
}

fn small_weights() -> Vec<u8> {
    let config = simrun_nets::NetConfig::new(simrun_nets::ModelKind::Pix2pix, 16, 2);
    simrun_nets::io::Container {
        config,
        meta: serde_json::json!({"note": "fuzz"}),
        blobs: vec![
            ("generator".into(), (0..64u8).collect()),
            ("x".into(), vec![1, 2, 3]),
        ],
    }
    .to_bytes()
}

/// A journal of a real flight under a non-ASCII map name, written through [`Journal`]: (folder,
/// bytes, run identity, flight lines).
fn journal_fixture() -> (PathBuf, Vec<u8>, serde_json::Value, usize) {
    static FIXTURE: std::sync::OnceLock<(PathBuf, Vec<u8>, serde_json::Value, usize)> =
        std::sync::OnceLock::new();
    FIXTURE
        .get_or_init(|| {
            let dir = std::env::temp_dir().join(format!("simrun-fuzz-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let mut suite = Suite::paper();
            suite.flights = 2;
            let plan = simrun_experiment::run::Plan::new(
                suite,
                Settings::default(),
                ("depth255", None),
                &["coastline".into()],
                None,
                Some(1),
            )
            .unwrap();
            let file = plan
                .execute(
                    None,
                    false,
                    &Default::default(),
                    &simrun_experiment::run::Silent,
                )
                .unwrap();
            let run = serde_json::json!({"world": "Küste-東京", "id": plan.identity()});
            let path = dir.join("fixture.jsonl");
            let (j, _) = Journal::open(&path, &run, false).unwrap();
            for f in &file.runs[0].flights {
                j.append("Küste-東京", f).unwrap();
            }
            drop(j);
            let bytes = std::fs::read(&path).unwrap();
            (dir, bytes, run, file.runs[0].flights.len())
        })
        .clone()
}
