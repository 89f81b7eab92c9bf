//! End-to-end: `simrun envelope` on a tiny suite (two maps, two flights a map, two speeds).

mod common;

use common::{json, simrun, stderr};

use std::path::{Path, PathBuf};

/// The result files under `dir`, relative to it, sorted.
fn cells(dir: &Path) -> Vec<String> {
    let mut out = vec![];
    for d in std::fs::read_dir(dir).unwrap().flatten() {
        if d.path().is_dir() {
            for f in std::fs::read_dir(d.path()).unwrap().flatten() {
                let p = f.path();
                if p.extension().is_some_and(|e| e == "json") {
                    out.push(p.strip_prefix(dir).unwrap().display().to_string());
                }
            }
        }
    }
    out.sort();
    out
}

/// Outcomes of every flight of a result file, maps in order, as (map, index, reached).
fn outcomes(v: &serde_json::Value) -> Vec<(String, u64, bool)> {
    let mut out = vec![];
    for r in v["runs"].as_array().unwrap() {
        for f in r["flights"].as_array().unwrap() {
            out.push((
                r["map"].as_str().unwrap().to_string(),
                f["index"].as_u64().unwrap(),
                f["outcome"] == "reached",
            ));
        }
    }
    out
}

fn setup(name: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("simrun-envelope-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The measuring protocol on two maps of the ci routes.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/measuring-ci.toml"),
    )
    .unwrap()
    .replace("name = \"measuring-ci\"", "name = \"envelope-tiny\"")
    .replace(
        "maps = [\"blocks\", \"city\", \"coastline\", \"neighborhood\"]",
        "maps = [\"blocks\", \"city\"]",
    );
    assert!(text.contains("maps = [\"blocks\", \"city\"]"));
    let suite = dir.join("tiny.toml");
    std::fs::write(&suite, text).unwrap();
    (dir, suite)
}

#[test]
fn an_envelope_flies_each_speed_once_pairs_with_the_reference_and_resumes() {
    let (dir, suite) = setup("fly");
    let out = dir.join("cells");
    let (s, o) = (suite.to_str().unwrap(), out.to_str().unwrap());
    let args = |extra: &[&'static str]| {
        let mut v = vec![
            "envelope",
            "--method",
            "constant",
            "--speeds",
            "5,3",
            "--suite",
            s,
            "--flights",
            "2",
            "--out",
            o,
            "--threads",
            "2",
        ];
        v.extend_from_slice(extra);
        v
    };
    let run = simrun(&args(&[]));
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(stderr(&run).contains("4 cells flown"), "{}", stderr(&run));
    // The reference once per speed, beside the method.
    assert_eq!(
        cells(&out),
        [
            "v3/constant.json",
            "v3/depth255.json",
            "v5/constant.json",
            "v5/depth255.json"
        ]
    );
    let report = out.join("envelope.md");
    let md = std::fs::read_to_string(&report).unwrap();
    for speed in ["3", "5"] {
        let r = json(&out.join(format!("v{speed}/depth255.json")));
        let m = json(&out.join(format!("v{speed}/constant.json")));
        assert_eq!(
            r["suite"]["cruise_speed"].as_f64().unwrap(),
            speed.parse::<f64>().unwrap()
        );
        assert_eq!(m["suite"], r["suite"]);
        assert_eq!(r["settings"]["depth_units"], "metric");
        // The same flights: the same routes, paired by map and index.
        let (ro, mo) = (outcomes(&r), outcomes(&m));
        assert_eq!(ro.len(), 4);
        for (a, b) in r["runs"]
            .as_array()
            .unwrap()
            .iter()
            .zip(m["runs"].as_array().unwrap())
        {
            for (x, y) in a["flights"]
                .as_array()
                .unwrap()
                .iter()
                .zip(b["flights"].as_array().unwrap())
            {
                assert_eq!(
                    (x["index"].clone(), x["distance"].clone()),
                    (y["index"].clone(), y["distance"].clone())
                );
            }
        }
        let only_ref = ro.iter().zip(&mo).filter(|(a, b)| !a.2 && b.2).count();
        let only_m = ro.iter().zip(&mo).filter(|(a, b)| a.2 && !b.2).count();
        let p = simrun_harness_p(only_ref, only_m);
        let row = format!("| `constant` | {speed} | 4 |");
        let line = md
            .lines()
            .find(|l| l.starts_with(&row))
            .unwrap_or_else(|| panic!("{row}\n{md}"));
        assert!(
            line.contains(&format!("| {only_ref} | {only_m} | {p:.2e} |")),
            "{line}"
        );
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| `depth255` | {speed} | 4 |")))
            .unwrap_or_else(|| panic!("{md}"));
        assert!(line.ends_with("| | | reference |"), "{line}");
    }
    assert!(md.contains("4 of 4 cells finished"), "{md}");
    assert!(md.contains("| `depth255` (reference) | - | - |"), "{md}");
    let summary = md
        .lines()
        .find(|l| l.starts_with("| `constant` | "))
        .unwrap();
    assert!(
        summary.contains("3: ") && summary.contains("5: "),
        "{summary}"
    );
    assert!(report.with_extension("svg").exists() && report.with_extension("png").exists());
    let svg = std::fs::read_to_string(report.with_extension("svg")).unwrap();
    assert!(
        svg.contains("depth255 (reference)") && svg.contains("constant"),
        "{svg}"
    );

    // Again without --resume: refused, nothing flown.
    let again = simrun(&args(&["-q"]));
    assert!(!again.status.success());
    assert!(
        stderr(&again).contains("pass --resume"),
        "{}",
        stderr(&again)
    );
    // With --resume: nothing new to fly, the same report; --report-only: the same.
    let before = std::fs::read(out.join("v3/constant.json")).unwrap();
    let resumed = simrun(&args(&["--resume"]));
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert!(
        stderr(&resumed).contains("0 cells flown"),
        "{}",
        stderr(&resumed)
    );
    assert_eq!(std::fs::read(out.join("v3/constant.json")).unwrap(), before);
    assert_eq!(std::fs::read_to_string(&report).unwrap(), md);
    let only = simrun(&args(&["--report-only", "-q"]));
    assert!(only.status.success(), "{}", stderr(&only));
    assert_eq!(std::fs::read_to_string(&report).unwrap(), md);

    // A Python callable's cells (as simrun.envelope writes them: the plan of depth255 at 0 ms,
    // renamed) are reported beside the others; the command line never flies them, and says so.
    let pyreport = dir.join("py.md");
    let py_args = |extra: &'static str| {
        vec![
            "envelope",
            "--method",
            "python:toy",
            "--method",
            "constant",
            "--speeds",
            "3,5",
            "--suite",
            s,
            "--flights",
            "2",
            "--out",
            o,
            "--report",
            pyreport.to_str().unwrap(),
            extra,
        ]
    };
    let py = simrun(&py_args("--resume"));
    assert!(py.status.success(), "{}", stderr(&py));
    assert!(
        stderr(&py).contains("python_toy.json is not flown")
            && stderr(&py).contains("simrun.envelope"),
        "{}",
        stderr(&py)
    );
    let md = std::fs::read_to_string(&pyreport).unwrap();
    assert!(
        md.contains("| `python:toy` | 3 | not flown |") && md.contains("4 of 6 cells"),
        "{md}"
    );
    assert!(
        md.contains("| `python:toy` | waits for the cell at 3 m/s |"),
        "{md}"
    );
    for speed in ["3", "5"] {
        let mut v = json(&out.join(format!("v{speed}/depth255.json")));
        v["method"] = "python:toy".into();
        for r in v["runs"].as_array_mut().unwrap() {
            if r.get("method").is_some() {
                r["method"] = "python:toy".into();
            }
        }
        std::fs::write(out.join(format!("v{speed}/python_toy.json")), v.to_string()).unwrap();
    }
    let py = simrun(&py_args("--report-only"));
    assert!(py.status.success(), "{}", stderr(&py));
    let md = std::fs::read_to_string(&pyreport).unwrap();
    assert!(md.contains("6 of 6 cells"), "{md}");
    assert!(
        md.contains(
            "| `python:toy` | **5 m/s** (every speed flown passes) | 3: passes, 5: passes |"
        ),
        "{md}"
    );
    assert!(
        md.contains("| `python:toy` | 3 | 4 |") && md.contains("| 0 | 0 | 1.00e0 | passes |"),
        "{md}"
    );
    assert!(dir.join("py.svg").exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// McNemar's one-sided exact p, computed here from its definition: P(X >= c), X ~ Bin(b + c, 1/2).
fn simrun_harness_p(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 || c == 0 {
        return 1.0;
    }
    let choose = |n: usize, k: usize| (0..k).fold(1.0, |a, i| a * (n - i) as f64 / (i + 1) as f64);
    (c..=n).map(|k| choose(n, k)).sum::<f64>() / 2f64.powi(n as i32)
}

#[test]
fn bad_envelopes_are_clear_errors_before_any_flight() {
    let (dir, suite) = setup("bad");
    let out = dir.join("bad");
    let (s, o) = (suite.to_str().unwrap(), out.to_str().unwrap());
    for (method, speeds, needle) in [
        ("vfh-cam", "3", "vfh-cam"),
        ("depth255:nose=0.5", "3", "nose"),
        ("constant", "0", "above 0"),
        ("constant", "-2", "above 0"),
        (
            "constant",
            "3,12",
            "exceeds the velocity controller's 10 m/s",
        ),
        ("constant", "", "not a speed"),
        ("constant", "3,fast", "`fast` is not a speed"),
        ("depth255", "3", "at least one --method"),
    ] {
        let e = simrun(&[
            "envelope",
            "--method",
            method,
            "--speeds",
            speeds,
            "--suite",
            s,
            "--flights",
            "1",
            "--out",
            o,
            "-q",
        ]);
        assert!(!e.status.success(), "{method} {speeds}");
        assert!(stderr(&e).contains(needle), "{needle}: {}", stderr(&e));
        assert!(!out.exists(), "{method} {speeds}: flew something");
    }
    let e = simrun(&["envelope", "--suite", s]);
    assert!(
        !e.status.success() && stderr(&e).contains("--method"),
        "{}",
        stderr(&e)
    );
    // An ONNX model needs a fixed latency.
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/onnx/mono_unet.onnx");
    if model.exists() {
        let m = format!("onnx:{}", model.display());
        let e = simrun(&[
            "envelope", "--method", &m, "--speeds", "3", "--suite", s, "--out", o, "-q",
        ]);
        assert!(stderr(&e).contains("--latency-ms"), "{}", stderr(&e));
    }
    std::fs::remove_dir_all(&dir).ok();
}
