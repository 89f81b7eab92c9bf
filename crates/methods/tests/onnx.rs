//! ONNX models through tract: outputs equal onnxruntime's on the committed reference inputs, the
//! method turns a frame into the planner's 0-255 map, and every bad file or sidecar is an error naming
//! it, before any flight.

use simrun_camera::Frame;
use simrun_methods::DepthMethod;
use simrun_methods::onnx::OnnxModel;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/onnx")
}

#[derive(serde::Deserialize)]
struct Reference {
    input_shape: Vec<usize>,
    input: Vec<f32>,
    output_shape: Vec<usize>,
    output: Vec<f32>,
}

#[test]
fn tract_matches_onnxruntime_on_the_committed_models() {
    for name in ["mono_unet", "flow_net"] {
        let model = OnnxModel::load(&format!(
            "onnx:{}",
            dir().join(format!("{name}.onnx")).display()
        ))
        .unwrap();
        let r: Reference = serde_json::from_str(
            &std::fs::read_to_string(dir().join(format!("{name}.ref.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(r.input_shape, model.sidecar.input_shape().to_vec());
        let got = model.infer(&r.input).unwrap();
        assert_eq!(got.len(), r.output_shape.iter().product::<usize>());
        let scale = r.output.iter().fold(0f32, |m, v| m.max(v.abs()));
        let worst = got
            .iter()
            .zip(&r.output)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()))
            / scale;
        println!("{name}: worst relative difference to onnxruntime {worst:.2e}");
        assert!(worst <= 1e-4, "{name}: {worst}");
        assert!(model.latency_ms > 0.0);
    }
}

fn frame(w: usize, h: usize, t: usize) -> Frame {
    let rgb = (0..w * h)
        .flat_map(|i| {
            let (x, y) = (i % w + t, i / w);
            [
                (x * 5 % 256) as u8,
                (y * 3 % 256) as u8,
                ((x + y) % 256) as u8,
            ]
        })
        .collect();
    Frame {
        width: w,
        height: h,
        rgb,
        depth: vec![1.0; w * h],
        has_rgb: true,
    }
}

#[test]
fn an_onnx_method_gives_the_planner_a_relative_map_at_the_camera_size() {
    for name in ["mono_unet", "flow_net"] {
        let model = Arc::new(
            OnnxModel::load(dir().join(format!("{name}.onnx")).to_str().unwrap()).unwrap(),
        );
        let mut m = model.method();
        assert_eq!(m.needs_previous(), name == "flow_net");
        m.begin_flight(0);
        let mut out = Vec::new();
        for t in 0..3 {
            m.estimate(&frame(64, 48, t), &mut out).unwrap();
            assert_eq!(out.len(), 64 * 48);
            let (lo, hi) = out
                .iter()
                .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            assert_eq!((lo, hi), (0.0, 255.0), "{name}");
        }
        // The flow method saw flow from the second frame on.
        assert_eq!(m.flow().is_some(), name == "flow_net");
        // Deterministic: a new flight on the same frames gives the same maps.
        let mut again = model.method();
        let mut out2 = Vec::new();
        for t in 0..3 {
            again.estimate(&frame(64, 48, t), &mut out2).unwrap();
        }
        assert_eq!(out, out2);
    }
}

#[test]
fn bad_models_and_sidecars_are_errors_naming_the_file() {
    let tmp = std::env::temp_dir().join(format!("simrun-onnx-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let model = std::fs::read(dir().join("mono_unet.onnx")).unwrap();
    let sidecar = std::fs::read_to_string(dir().join("mono_unet.toml")).unwrap();
    let case = |name: &str, onnx: Option<&[u8]>, side: Option<&str>| -> String {
        let p = tmp.join(format!("{name}.onnx"));
        if let Some(b) = onnx {
            std::fs::write(&p, b).unwrap();
        }
        if let Some(t) = side {
            std::fs::write(p.with_extension("toml"), t).unwrap();
        }
        OnnxModel::load(&format!("onnx:{}", p.display()))
            .unwrap_err()
            .to_string()
    };
    let e = case("missing", None, None);
    assert!(
        e.contains("missing.onnx") && e.contains("cannot read model file"),
        "{e}"
    );
    let e = case("no_sidecar", Some(&model), None);
    assert!(
        e.contains("no_sidecar.toml") && e.contains("sidecar"),
        "{e}"
    );
    let e = case(
        "bad_key",
        Some(&model),
        Some(&sidecar.replace("layout", "layuot")),
    );
    assert!(e.contains("bad_key.toml") && e.contains("layuot"), "{e}");
    let e = case(
        "bad_kind",
        Some(&model),
        Some(&sidecar.replace("\"metric\"", "\"depthish\"")),
    );
    assert!(e.contains("bad_kind.toml") && e.contains("depthish"), "{e}");
    let e = case(
        "no_image",
        Some(&model),
        Some(&sidecar.replace("[\"image\"]", "[\"flow\"]")),
    );
    assert!(e.contains("must contain \"image\""), "{e}");
    // Fixed-length arrays take exactly their length: a third size or a fourth mean is an error
    // naming the key, not silently dropped.
    for (name, from, to, key) in [
        ("long_size", "[32, 32]", "[32, 32, 3]", "size"),
        (
            "long_mean",
            "[0.0, 0.0, 0.0]",
            "[0.0, 0.0, 0.0, 0.0]",
            "mean",
        ),
        ("short_std", "[1.0, 1.0, 1.0]", "[1.0, 1.0]", "std"),
    ] {
        let e = case(name, Some(&model), Some(&sidecar.replace(from, to)));
        assert!(
            e.contains(&format!("{name}.toml")) && e.contains(key) && e.contains("values, got"),
            "{e}"
        );
    }
    // The sidecar's size or layout does not fit the model: tract says so, with the shape.
    let e = case(
        "wrong_size",
        Some(&model),
        Some(&sidecar.replace("[32, 32]", "[32, 31]")),
    );
    assert!(
        e.contains("wrong_size.onnx") && e.contains("[1, 3, 32, 31]"),
        "{e}"
    );
    let e = case(
        "wrong_layout",
        Some(&model),
        Some(&sidecar.replace("\"nchw\"", "\"nhwc\"")),
    );
    assert!(e.contains("wrong_layout.onnx"), "{e}");
    let e = case("not_onnx", Some(b"this is not a model"), Some(&sidecar));
    assert!(
        e.contains("not_onnx.onnx") && e.contains("not an ONNX model"),
        "{e}"
    );
    let e = case("truncated", Some(&model[..model.len() / 2]), Some(&sidecar));
    assert!(e.contains("truncated.onnx"), "{e}");
    let _ = std::fs::remove_dir_all(&tmp);
}

/// `onnx:MODEL.onnx,config=FILE` (`--onnx-config`) reads the sidecar from FILE instead of beside
/// the model, and names both in the method.
#[test]
fn a_sidecar_from_elsewhere_is_read_and_named() {
    let tmp = std::env::temp_dir().join(format!("simrun-onnx-config-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let lone = tmp.join("lone.onnx");
    std::fs::copy(dir().join("mono_unet.onnx"), &lone).unwrap();
    let side = tmp.join("elsewhere.toml");
    std::fs::copy(dir().join("mono_unet.toml"), &side).unwrap();
    let spec = format!("onnx:{},config={}", lone.display(), side.display());
    let m = OnnxModel::load(&spec).unwrap();
    assert_eq!(m.name, spec);
    assert_eq!(
        m.sidecar.input_shape(),
        OnnxModel::load(&format!("onnx:{}", dir().join("mono_unet.onnx").display()))
            .unwrap()
            .sidecar
            .input_shape()
    );
    // The digest covers the sidecar: the same model with an edited sidecar is another model.
    let edited = tmp.join("edited.toml");
    let text = std::fs::read_to_string(&side).unwrap();
    std::fs::write(&edited, text.replace("scale = 1.0", "scale = 2.0")).unwrap();
    assert_ne!(
        text,
        std::fs::read_to_string(&edited).unwrap(),
        "the edit took"
    );
    let other = OnnxModel::load(&format!(
        "onnx:{},config={}",
        lone.display(),
        edited.display()
    ))
    .unwrap();
    assert_ne!(other.digest, m.digest);
    let missing = format!(
        "onnx:{},config={}",
        lone.display(),
        tmp.join("nope.toml").display()
    );
    let e = OnnxModel::load(&missing).unwrap_err().to_string();
    assert!(e.contains("nope.toml") && e.contains("sidecar"), "{e}");
    std::fs::remove_dir_all(&tmp).unwrap();
}

/// Issue 37: a model's batch dimension is read from its input (mono_unet's is 1, mono_unet_batch's
/// dynamic); the batched pass matches onnxruntime on the committed batch-of-2 reference, and each
/// frame of a batch, padded or not, gets the output it gets alone.
#[test]
fn a_dynamic_batch_runs_stacked_frames_as_it_runs_each_alone() {
    use simrun_methods::batch::Core;
    use simrun_methods::onnx::BatchDim;
    let spec = |name: &str| format!("onnx:{}", dir().join(format!("{name}.onnx")).display());
    let single = OnnxModel::load(&spec("mono_unet")).unwrap();
    assert_eq!(single.batch_dim, BatchDim::None);
    let (b, note) = single.batch_for(Some(4)).unwrap();
    assert!(b.is_none() && note.unwrap().contains("one frame at a time"));
    assert_eq!(single.batch_for(None).unwrap(), (None, None));
    let model = Arc::new(OnnxModel::load(&spec("mono_unet_batch")).unwrap());
    assert_eq!(model.batch_dim, BatchDim::Dynamic);
    assert_eq!(model.batch_for(Some(3)).unwrap(), (Some(3), None));
    let r: Reference = serde_json::from_str(
        &std::fs::read_to_string(dir().join("mono_unet_batch.ref.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(r.input_shape, [2, 3, 32, 32]);
    let per = 3 * 32 * 32;
    // A run of batch 4 has plans for 1, 2 and 4 frames: three frames run on the plan of 4, the
    // fourth place padding.
    let mut core = model.core(4).unwrap();
    for k in 0..3 {
        let j = k % 2;
        core.put(k, &r.input[j * per..(j + 1) * per]).unwrap();
    }
    core.run(3).unwrap();
    let scale = r.output.iter().fold(0f32, |m, v| m.max(v.abs()));
    for place in 0..3 {
        let k = place % 2;
        let mut out = Vec::new();
        core.take(place, &mut out);
        let want = &r.output[k * 1024..(k + 1) * 1024];
        let worst = out
            .iter()
            .zip(want)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()))
            / scale;
        assert!(worst <= 1e-4, "place {place}: {worst}");
        // Exactly what the frame gives alone.
        assert_eq!(out, model.infer(&r.input[k * per..(k + 1) * per]).unwrap());
    }
    assert!(core.put(0, &r.input[..10]).is_err());
    // A sidecar's batch: its default batch, refused out of range or on a model with a batch of 1.
    let tmp = std::env::temp_dir().join(format!("simrun-onnx-batch-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let side = std::fs::read_to_string(dir().join("mono_unet.toml")).unwrap();
    for (name, batch, want) in [
        ("mono_unet_batch", "batch = 5\n", None),
        (
            "mono_unet_batch",
            "batch = 0\n",
            Some("batch = 0: give 1 to"),
        ),
        ("mono_unet", "batch = 5\n", Some("has a batch of 1")),
    ] {
        let p = tmp.join(format!("{name}.onnx"));
        std::fs::copy(dir().join(format!("{name}.onnx")), &p).unwrap();
        std::fs::write(p.with_extension("toml"), format!("{batch}{side}")).unwrap();
        let got = OnnxModel::load(&format!("onnx:{}", p.display()));
        match want {
            None => assert_eq!(got.unwrap().batch_for(None).unwrap(), (Some(5), None)),
            Some(w) => {
                let e = got.unwrap_err().to_string();
                assert!(e.contains(w) && e.contains(name), "{e}");
            }
        }
    }
    std::fs::remove_dir_all(&tmp).ok();
}
