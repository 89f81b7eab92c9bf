//! Record a tiny synthetic flight, read it back with the `mcap` crate and decode every message against
//! its schema; `inspect` on good and damaged files; picture and plot writers.

mod synthetic;

use foxglove::messages as fx;
use prost::Message as _;
use simrun_record::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("simrun-record-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const W: usize = 32;
const H: usize = 24;
const TICKS: usize = 9;

/// Record TICKS ticks: RGB on even ticks, flow on ticks divisible by 3.
fn record(path: &Path, options: RecordOptions, finish: bool) {
    let world = synthetic::world();
    let meta = serde_json::json!({"method": "ground_truth", "flight": 3, "settings": {"hz": 10}});
    let mut rec = FlightRecorder::create_with(
        path,
        &world,
        synthetic::START,
        synthetic::GOAL,
        meta,
        options,
    )
    .unwrap();
    for i in 0..TICKS {
        let s = synthetic::state(i);
        let f = synthetic::frame(W, H, i, i % 2 == 0);
        let e = synthetic::estimate(&f);
        let (d, sec) = synthetic::decision(W, H, i);
        let flow = (i % 3 == 0).then(|| synthetic::flow(W, H, i));
        rec.tick(
            &s,
            &synthetic::pose(&s),
            &f,
            &e,
            &d,
            sec,
            flow.as_deref().map(|rgb| FlowImage {
                width: W,
                height: H,
                rgb,
            }),
        )
        .unwrap();
    }
    if finish {
        rec.finish(&synthetic::outcome(TICKS)).unwrap();
    }
}

/// Check that the protobuf schema's FileDescriptorSet defines the named message.
fn check_descriptor(name: &str, data: &[u8]) {
    let set = prost_types::FileDescriptorSet::decode(data).expect("descriptor set decodes");
    let found = set.file.iter().any(|f| {
        f.message_type
            .iter()
            .any(|m| format!("{}.{}", f.package(), m.name()) == name)
    });
    assert!(found, "{name} not in its FileDescriptorSet");
}

/// Decode a protobuf message by schema name and sanity-check it; returns a short description.
fn decode_protobuf(name: &str, data: &[u8]) -> String {
    match name {
        "foxglove.RawImage" => {
            let m = fx::RawImage::decode(data).unwrap();
            assert_eq!((m.width, m.height), (W as u32, H as u32));
            assert_eq!(m.data.len(), (m.step * m.height) as usize);
            assert!(m.timestamp.is_some() && m.frame_id == "camera");
            m.encoding
        }
        "foxglove.ImageAnnotations" => {
            let m = fx::ImageAnnotations::decode(data).unwrap();
            assert_eq!(m.points[0].points.len(), 4);
            "ann".into()
        }
        "foxglove.FrameTransform" => {
            let m = fx::FrameTransform::decode(data).unwrap();
            let q = m.rotation.unwrap();
            let n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
            assert!((n - 1.0).abs() < 1e-4);
            format!("{}->{}", m.parent_frame_id, m.child_frame_id)
        }
        "foxglove.PoseInFrame" => {
            let m = fx::PoseInFrame::decode(data).unwrap();
            assert_eq!(m.frame_id, "world");
            "pose".into()
        }
        "foxglove.SceneUpdate" => {
            let m = fx::SceneUpdate::decode(data).unwrap();
            assert!(!m.entities.is_empty());
            m.entities
                .iter()
                .map(|e| e.id.clone())
                .collect::<Vec<_>>()
                .join(",")
        }
        "foxglove.CameraCalibration" => {
            let m = fx::CameraCalibration::decode(data).unwrap();
            assert_eq!(m.k.len(), 9);
            assert_eq!(m.p.len(), 12);
            "calib".into()
        }
        other => panic!("unexpected protobuf schema {other}"),
    }
}

#[test]
fn round_trip_every_message_decodes_against_its_schema() {
    let path = tmp("roundtrip.mcap");
    for options in [
        RecordOptions::default(),
        RecordOptions {
            background: false,
            compression: Compression::Lz4,
            raw_depth: true,
            path_every: 4,
            ..RecordOptions::default()
        },
    ] {
        record(&path, options.clone(), true);
        let bytes = std::fs::read(&path).unwrap();
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut scene_ids = Vec::new();
        let mut last_time = 0;
        let mut encodings = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            *counts.entry(m.channel.topic.clone()).or_default() += 1;
            assert!(m.log_time >= last_time || m.log_time == 0);
            last_time = last_time.max(m.log_time);
            assert_eq!(m.log_time, m.publish_time);
            match schema.encoding.as_str() {
                "protobuf" => {
                    assert_eq!(m.channel.message_encoding, "protobuf");
                    check_descriptor(&schema.name, &schema.data);
                    let what = decode_protobuf(&schema.name, &m.data);
                    if schema.name == "foxglove.SceneUpdate" {
                        scene_ids.push(what);
                    } else if schema.name == "foxglove.RawImage" {
                        encodings.insert(m.channel.topic.clone(), what);
                    }
                }
                "jsonschema" => {
                    assert_eq!(m.channel.message_encoding, "json");
                    let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
                    let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                    assert!(v.is_object());
                    for req in s["required"].as_array().unwrap() {
                        let k = req.as_str().unwrap();
                        assert!(v.get(k).is_some(), "{}: missing {k}", schema.name);
                    }
                    for (k, p) in s["properties"].as_object().unwrap() {
                        if let (Some(val), Some(ty)) =
                            (v.get(k), p.get("type").and_then(|t| t.as_str()))
                        {
                            let ok = match ty {
                                "number" => val.is_number(),
                                "integer" => val.is_u64() || val.is_i64(),
                                "boolean" => val.is_boolean(),
                                "string" => val.is_string(),
                                "array" => val.is_array(),
                                "object" => val.is_object(),
                                _ => true,
                            };
                            assert!(ok, "{}: {k} should be {ty}, is {val}", schema.name);
                        }
                    }
                }
                other => panic!("unexpected schema encoding {other}"),
            }
        }
        let c = |t: &str| counts.get(t).copied().unwrap_or(0);
        assert_eq!(c(topics::RGB), TICKS.div_ceil(2));
        assert_eq!(c(topics::FLOW), TICKS.div_ceil(3));
        for t in [
            topics::DEPTH,
            topics::ESTIMATE,
            topics::ANNOTATIONS,
            topics::POSE,
            topics::STATE,
            topics::DECISION,
            topics::SCENE_DECISION,
        ] {
            assert_eq!(c(t), TICKS, "{t}");
        }
        assert_eq!(c(topics::TF), 2 * TICKS);
        assert_eq!(c(topics::CALIBRATION), 1);
        assert_eq!(c(topics::SCENE_WORLD), 1);
        assert_eq!(
            c(topics::SCENE_MARKERS),
            2,
            "start/goal, then the collision"
        );
        assert_eq!(c(topics::OUTCOME), 1);
        let raw = if options.raw_depth { TICKS } else { 0 };
        assert_eq!(c(topics::DEPTH_RAW), raw);
        assert_eq!(c(topics::ESTIMATE_RAW), raw);
        let path_updates = if options.path_every == 1 { TICKS } else { 3 };
        assert_eq!(c(topics::SCENE_PATH), path_updates);
        assert_eq!(encodings[topics::DEPTH], "rgb8");
        if options.raw_depth {
            assert_eq!(encodings[topics::DEPTH_RAW], "32FC1");
        }
        let world_ids = &scene_ids[0];
        for id in [
            "ground",
            "obstacles/building",
            "obstacles/mesh",
            "obstacles/tree",
        ] {
            assert!(world_ids.contains(id), "{world_ids}");
        }

        // inspect agrees.
        let s = inspect(&path).unwrap();
        assert_eq!(s.messages as usize, counts.values().sum::<usize>());
        for t in &s.topics {
            assert_eq!(t.messages as usize, counts[&t.topic], "{}", t.topic);
            assert!(!t.schema.is_empty());
        }
        assert_eq!(
            s.end_ns,
            (synthetic::state(TICKS).time * 1e9).round() as u64
        );
        assert!((s.duration_s - TICKS as f64 * 0.1).abs() < 1e-6);
        let o = s.outcome.as_ref().unwrap();
        assert_eq!(o["outcome"], "collision");
        assert_eq!(s.metadata["method"], "ground_truth");
        assert_eq!(s.metadata["world"], "synthetic");
        let text = s.to_string();
        assert!(
            text.contains("/camera/rgb") && text.contains("collision"),
            "{text}"
        );
    }
}

#[test]
fn dropped_recorder_still_closes_the_file() {
    let path = tmp("unfinished.mcap");
    record(&path, RecordOptions::default(), false);
    let s = inspect(&path).unwrap();
    assert!(s.outcome.is_none());
    assert!(s.messages > 0);
}

#[test]
fn bad_input_is_an_error() {
    let path = tmp("bad_input.mcap");
    let world = synthetic::world();
    let mut rec = FlightRecorder::create(
        &path,
        &world,
        synthetic::START,
        synthetic::GOAL,
        serde_json::Value::Null,
    )
    .unwrap();
    let s = synthetic::state(3);
    let f = synthetic::frame(W, H, 0, true);
    let (d, sec) = synthetic::decision(W, H, 0);
    let err = rec
        .tick(&s, &synthetic::pose(&s), &f, &[1.0; 5], &d, sec, None)
        .unwrap_err();
    assert!(err.to_string().contains("estimate"), "{err}");
    let e = synthetic::estimate(&f);
    rec.tick(&s, &synthetic::pose(&s), &f, &e, &d, sec, None)
        .unwrap();
    let s0 = synthetic::state(1);
    let err = rec
        .tick(&s0, &synthetic::pose(&s0), &f, &e, &d, sec, None)
        .unwrap_err();
    assert!(err.to_string().contains("backwards"), "{err}");
    let err = rec.finish(&serde_json::json!({"no": 1})).unwrap_err();
    assert!(err.to_string().contains("bad_input.mcap"), "{err}");
}

#[test]
fn truncated_and_corrupt_files_are_errors_naming_the_file() {
    let good = tmp("good.mcap");
    record(&good, RecordOptions::default(), true);
    let bytes = std::fs::read(&good).unwrap();
    let bad = tmp("damaged.mcap");
    let check = |data: &[u8], what: &str| {
        std::fs::write(&bad, data).unwrap();
        match inspect(&bad) {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains("damaged.mcap"), "{what}: {msg}");
            }
        }
    };
    let n = bytes.len();
    let mut cuts: Vec<usize> = vec![0, 1, 7, 8, 9, 16, 40, n - 1, n - 8, n - 9, n - 30];
    cuts.extend((1..60).map(|k| k * n / 60));
    for cut in cuts {
        check(&bytes[..cut], &format!("truncated at {cut}/{n}"));
    }
    let mut flips = 0;
    for k in 0..400 {
        let pos = (k * 7919 + 13) % n;
        let mut data = bytes.clone();
        data[pos] ^= 0x5a;
        check(&data, &format!("byte {pos}/{n} flipped"));
        flips += 1;
    }
    assert_eq!(flips, 400);
    check(b"not an mcap file at all", "text");
    let err = inspect(&tmp("missing.mcap")).unwrap_err();
    assert!(err.to_string().contains("missing.mcap"));
}

/// Pixels of a PNG (RGB8) with its width.
fn png_rgb(path: &Path) -> (Vec<u8>, usize) {
    let d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = d.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (buf, info.width as usize)
}

/// Dark pixels in rows `y0..y1`: text drawn with the embedded font (no system fonts involved).
fn dark_pixels(path: &Path, y0: usize, y1: usize) -> usize {
    let (buf, w) = png_rgb(path);
    buf[y0 * w * 3..y1 * w * 3]
        .chunks_exact(3)
        .filter(|p| p.iter().all(|&c| c < 90))
        .count()
}

fn png_size(path: &Path) -> (u32, u32) {
    let d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let r = d.read_info().unwrap();
    let info = r.info();
    (info.width, info.height)
}

#[test]
fn contact_sheet_has_one_row_per_tick() {
    let ticks: Vec<SheetTick> = (0..3)
        .map(|i| {
            let f = synthetic::frame(W, H, i, i != 1);
            let e = synthetic::estimate(&f);
            let (d, sec) = synthetic::decision(W, H, i);
            let flow = (i == 0).then(|| synthetic::flow(W, H, i));
            SheetTick::capture(
                i as f64 * 0.1,
                &f,
                &e,
                flow.as_deref(),
                sec,
                format!("score {:.0}", d.score),
            )
        })
        .collect();
    let path = tmp("sheet.png");
    contact_sheet(&path, &ticks).unwrap();
    let (w, h) = contact_sheet_size(W, H, 3);
    assert_eq!(png_size(&path), (w as u32, h as u32));
    // The column titles were drawn (white header band, black text).
    assert!(dark_pixels(&path, 0, 20) > 50);
    assert!(contact_sheet(&path, &[]).is_err());
    let mut odd = ticks[0].clone();
    odd.estimate.pop();
    assert!(contact_sheet(&path, &[odd]).is_err());
}

#[test]
fn top_down_map_and_rate_plot_render() {
    let world = synthetic::world();
    let flights: Vec<MapPath> = (0..3)
        .map(|k| {
            let pts = (0..50)
                .map(|i| {
                    let p = synthetic::state(i).position;
                    [p.x, p.y + k as f32 * 4.0]
                })
                .collect();
            MapPath {
                points: pts,
                start: [synthetic::START.x, synthetic::START.y + k as f32 * 4.0],
                goal: [synthetic::GOAL.x, synthetic::GOAL.y + k as f32 * 4.0],
                collision: (k == 1).then_some([5.0, 3.0]),
            }
        })
        .collect();
    let path = tmp("map.png");
    top_down_map(&path, &world, &flights).unwrap();
    let (w, h) = top_down_map_size();
    assert_eq!(png_size(&path), (w as u32, h as u32));

    let rows: Vec<RateRow> = ["blocks", "city", "coastline"]
        .iter()
        .flat_map(|map| {
            ["ground_truth", "depth_anything", "flow"]
                .iter()
                .enumerate()
                .map(move |(j, m)| RateRow {
                    map: map.to_string(),
                    method: m.to_string(),
                    rate: 0.1 + 0.15 * j as f64,
                    lo: 0.05 + 0.1 * j as f64,
                    hi: 0.2 + 0.2 * j as f64,
                })
        })
        .collect();
    let (svg, png) = (tmp("rates.svg"), tmp("rates.png"));
    rate_plot(&svg, &png, &rows).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("<svg") && text.contains("depth_anything") && text.contains("coastline"));
    assert_eq!(png_size(&png), (1000, 560));
    // The caption is text: only the embedded font can have drawn it.
    assert!(
        dark_pixels(&png, 0, 40) > 200,
        "no caption text in the PNG plot"
    );
    assert!(dark_pixels(&path, 0, 30) > 100, "no title text on the map");
    assert!(rate_plot(&svg, &png, &[]).is_err());
}
