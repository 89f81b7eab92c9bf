//! End-to-end: the `simrun` binary on small suites.

mod common;

use common::{journal_lines, json, simrun, stderr, tmp, without_perf};

use std::path::{Path, PathBuf};
use std::process::Command;

#[test]
fn small_run_writes_every_flight_and_a_summary() {
    let out = tmp("small.json");
    let o = simrun(&[
        "--map",
        "neighborhood",
        "--method",
        "depth255",
        "--flights",
        "6",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("neighborhood") && table.contains("95% CI"),
        "{table}"
    );
    let v = json(&out);
    let run = &v["runs"][0];
    let flights = run["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 6);
    let mut counted = 0;
    for (i, f) in flights.iter().enumerate() {
        assert_eq!(f["index"].as_u64().unwrap() as usize, i);
        let outcome = f["outcome"].as_str().unwrap();
        assert!(["reached", "collision", "timeout"].contains(&outcome));
        if outcome == "collision" {
            counted += 1;
            assert!(f["collision"]["kind"].is_string());
            assert_eq!(f["min_clearance"].as_f64().unwrap(), 0.0);
        } else {
            assert!(f["collision"].is_null());
        }
        let d = f["distance"].as_f64().unwrap();
        assert!((40.0..=150.0).contains(&d), "distance {d}");
        assert!(f["time"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(run["summary"]["collisions"].as_u64().unwrap(), counted);
    assert!(v["git_revision"].is_string());
    assert_eq!(v["suite"]["flights"].as_u64().unwrap(), 6);
}

#[test]
fn a_run_logged_to_a_file_gets_progress_lines_and_quiet_gets_none() {
    // stderr is a pipe here, as in a log file or a Slurm job: lines instead of a bar, every
    // SIMRUN_PROGRESS_SECS (0: each update); the results on stdout are the same either way.
    let run = |quiet: bool| {
        let out = tmp(&format!("logged-{quiet}.json"));
        let _ = std::fs::remove_file(&out);
        let out = out.to_str().unwrap().to_string();
        let mut args = vec!["--map", "blocks", "--method", "depth255", "--flights", "3"];
        args.extend(["--out", &out]);
        if quiet {
            args.push("--quiet");
        }
        let o = Command::new(env!("CARGO_BIN_EXE_simrun"))
            .args(&args)
            .env("SIMRUN_PROGRESS_SECS", "0")
            .output()
            .expect("run simrun");
        assert!(o.status.success(), "{}", stderr(&o));
        (stderr(&o), String::from_utf8_lossy(&o.stdout).into_owned())
    };
    let (logged, table) = run(false);
    let lines: Vec<&str> = logged
        .lines()
        .filter(|l| l.starts_with("simrun: blocks / depth255: "))
        .collect();
    assert!(!lines.is_empty(), "{logged}");
    for l in &lines {
        assert!(
            l.contains("/3 flights, ") && l.contains(" so far, ETA "),
            "{l}"
        );
    }
    assert!(
        lines.iter().any(|l| l.contains(": 3/3 flights")),
        "{logged}"
    );
    let (quiet, quiet_table) = run(true);
    assert!(!quiet.contains("flights, "), "{quiet}");
    assert_eq!(table, quiet_table);
}

#[test]
fn outcomes_do_not_depend_on_the_thread_count() {
    let (a, b) = (tmp("t1.json"), tmp("t2.json"));
    for (threads, out) in [("1", &a), ("2", &b)] {
        let o = simrun(&[
            "--map",
            "city",
            "--method",
            "depth255",
            "--flights",
            "6",
            "--seed",
            "11",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (va, vb) = (json(&a), json(&b));
    assert_eq!(va["runs"][0]["flights"], vb["runs"][0]["flights"]);
    assert_eq!(va["runs"][0]["summary"], vb["runs"][0]["summary"]);
}

#[test]
fn same_flights_for_every_method_and_compare_pairs_them() {
    let (a, b) = (tmp("m255.json"), tmp("m10.json"));
    for (m, out) in [("depth255", &a), ("depth10", &b)] {
        let o = simrun(&[
            "--map",
            "blocks",
            "--method",
            m,
            "--flights",
            "5",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (va, vb) = (json(&a), json(&b));
    for (x, y) in va["runs"][0]["flights"]
        .as_array()
        .unwrap()
        .iter()
        .zip(vb["runs"][0]["flights"].as_array().unwrap())
    {
        assert_eq!(x["start"], y["start"]);
        assert_eq!(x["goal"], y["goal"]);
        assert_eq!(x["world_seed"], y["world_seed"]);
    }
    let o = simrun(&["compare", a.to_str().unwrap(), b.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("McNemar") && s.contains("blocks"), "{s}");

    // `simrun table` puts both in one Markdown table with the rate plot embedded.
    let md = tmp("table/rates.md");
    let _ = std::fs::remove_dir_all(md.parent().unwrap());
    std::fs::create_dir_all(md.parent().unwrap()).unwrap();
    let o = simrun(&[
        "table",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--markdown",
        md.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&md).unwrap();
    let rate =
        |v: &serde_json::Value| 100.0 * v["runs"][0]["summary"]["collision_rate"].as_f64().unwrap();
    assert!(
        text.contains("| Map | depth255 | depth10 |")
            && text.contains(&format!("| Blocks | {:.2} [", rate(&va)))
            && text.contains(&format!(" {:.2} [", rate(&vb)))
            && text.contains("![Collision rate per map and method](rates.svg)"),
        "{text}"
    );
    assert!(md.with_extension("svg").exists() && md.with_extension("png").exists());

    // `table --paper` builds Table 6 from a results directory: cells found, cells missing named with
    // the command that makes them, and the paired tests of ours against the others.
    let results = tmp("table/results");
    std::fs::create_dir_all(results.join("table6")).unwrap();
    for (m, f) in [("depth255", &a), ("ours", &b)] {
        // Stand-in: the depth10 run relabelled as `ours`, to exercise the pairing.
        let text = std::fs::read_to_string(f)
            .unwrap()
            .replace("\"method\": \"depth10\"", &format!("\"method\": \"{m}\""));
        std::fs::write(results.join(format!("table6/{m}_blocks.json")), text).unwrap();
    }
    // A README beside the results directory gets its marked Table 6 block rewritten, and only that.
    let readme = results.parent().unwrap().join("README.md");
    std::fs::write(
        &readme,
        "# top\n<!-- table6 begin: written by `simrun table --paper`, do not edit -->\nstale\n<!-- table6 end -->\nbottom\n",
    )
    .unwrap();
    // So does a chapter of the guide beside it (docs/src/*.md).
    let chapter = results.parent().unwrap().join("docs/src/results.md");
    std::fs::create_dir_all(chapter.parent().unwrap()).unwrap();
    std::fs::write(
        &chapter,
        "# Results\n<!-- table6 begin: written by `simrun table --paper`, do not edit -->\nstale\n<!-- table6 end -->\n",
    )
    .unwrap();
    let o = simrun(&["table", "--paper", "--results", results.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ch = std::fs::read_to_string(&chapter).unwrap();
    assert!(
        !ch.contains("stale") && ch.contains("| *paper (AirSim)* |"),
        "{ch}"
    );
    let rd = std::fs::read_to_string(&readme).unwrap();
    assert!(
        rd.starts_with("# top\n")
            && rd.ends_with("<!-- table6 end -->\nbottom\n")
            && !rd.contains("stale")
            && rd.contains(&format!("| Blocks | not run | {:.2} [", rate(&va)))
            && rd.contains("| *paper (AirSim)* | *58.75 / 73.50 / 70.50 / 82.00* |"),
        "{rd}"
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("2 of 24 cells (0 extra) from 2 result files"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let t6 = std::fs::read_to_string(results.join("table6.md")).unwrap();
    assert!(
        t6.contains(&format!("| Blocks | not run | {:.2} [", rate(&va)))
            && t6.contains("| City | not run |")
            && t6.contains("58.75")
            && t6.contains("simrun --map city --method ours --out")
            && t6.contains("(table6.svg)"),
        "{t6}"
    );
    let o = simrun(&["table", a.to_str().unwrap(), "--paper"]);
    assert!(!o.status.success() && stderr(&o).contains("--paper"));
}

#[test]
fn a_ladder_rung_flies_the_same_at_any_thread_count_under_its_canonical_name() {
    // Noisy depth is drawn from each flight's own seed: the outcomes do not depend on which worker
    // flew which flight. The settings of the suite are stamped into the result file.
    let (a, b) = (tmp("rung1.json"), tmp("rung2.json"));
    for (threads, out) in [("1", &a), ("2", &b)] {
        let o = simrun(&[
            "--map",
            "blocks",
            "--method",
            "depth255-rel:holes=0.50,noise=1",
            "--altitude-mode",
            "hold",
            "--canopy",
            "false",
            "--flights",
            "4",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (va, vb) = (json(&a), json(&b));
    assert_eq!(va["runs"][0]["flights"], vb["runs"][0]["flights"]);
    assert_eq!(va["method"], "depth255-rel:noise=1,holes=0.5");
    assert_eq!(va["suite"]["altitude_mode"], "hold");
    assert_eq!(va["suite"]["canopy"], false);
    let o = simrun(&["--method", "depth255-rel:blur=x", "--flights", "1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("`blur=x`"), "{}", stderr(&o));
    let o = simrun(&["--altitude-mode", "up", "--flights", "1"]);
    assert!(!o.status.success() && stderr(&o).contains("hold, ceiling, free"));
}

#[test]
fn unknown_map_method_and_suite_are_clear_errors() {
    for (args, needle) in [
        (
            vec!["--map", "mars", "--flights", "1"],
            "unknown map `mars`",
        ),
        (
            vec!["--method", "sonar", "--flights", "1"],
            "unknown method `sonar`",
        ),
        (
            vec!["--suite", "nope", "--flights", "1"],
            "unknown suite `nope`",
        ),
        (
            vec![
                "--method",
                "ours",
                "--weights",
                "/no/such/ours.bin",
                "--flights",
                "1",
            ],
            "cannot read weights file /no/such/ours.bin",
        ),
    ] {
        let o = simrun(&args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = stderr(&o);
        assert!(e.contains(needle), "{args:?}: {e}");
    }
}

#[test]
fn malformed_world_and_suite_files_name_the_file() {
    let dir = tmp("worlds");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("city.toml"),
        "name = \"city\"\nstyle = \"city\"\nhalf_extent = 100.0\naltitude = [3.0, 6.0]\nground = { color = [1, 2, 3], pattern = { type = \"plain\" } }\nbuilding_heigth = 3\n",
    )
    .unwrap();
    let o = simrun(&[
        "--map",
        "city",
        "--worlds",
        dir.to_str().unwrap(),
        "--flights",
        "1",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("city.toml") && e.contains("building_heigth"),
        "{e}"
    );

    let suite = tmp("bad_suite.toml");
    std::fs::write(&suite, "name = \"x\"\nflights = \"many\"\n").unwrap();
    let o = simrun(&["--suite", suite.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("bad_suite.toml"), "{}", stderr(&o));
}

#[test]
fn a_world_directory_with_an_obj_mesh_flies() {
    let dir = tmp("objworld");
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(
        dir.join("meshes/arch.obj"),
        "v -3 0 -1\nv 3 0 -1\nv 3 8 -1\nv -3 8 -1\nv -3 0 1\nv 3 0 1\nv 3 8 1\nv -3 8 1\nf 1 2 3 4\nf 5 8 7 6\nf 1 5 6 2\nf 2 6 7 3\nf 3 7 8 4\nf 4 8 5 1\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("plaza.toml"),
        "name = \"plaza\"\nstyle = \"blocks\"\nhalf_extent = 60.0\naltitude = [3.0, 5.0]\nground = { color = [90, 90, 90], pattern = { type = \"plain\" } }\n[blocks]\ncubes = 5\ntowers = 2\nspheres = 0\ncones = 0\npoles = 2\n[[place]]\nshape = { type = \"mesh\", file = \"meshes/arch.obj\" }\nkind = \"mesh\"\ncount = 20\n",
    )
    .unwrap();
    let out = tmp("plaza.json");
    let o = simrun(&[
        "--map",
        "plaza",
        "--worlds",
        dir.to_str().unwrap(),
        "--flights",
        "3",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        json(&out)["runs"][0]["flights"].as_array().unwrap().len(),
        3
    );

    // A broken OBJ is a clear error naming it.
    std::fs::write(dir.join("meshes/arch.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    let o = simrun(&[
        "--map",
        "plaza",
        "--worlds",
        dir.to_str().unwrap(),
        "--flights",
        "1",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("arch.obj"), "{}", stderr(&o));
}

#[test]
fn killed_run_resumes_to_identical_results() {
    let full = tmp("uninterrupted.json");
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "24",
        "--threads",
        "1",
        "--out",
        full.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !full.with_extension("jsonl").exists(),
        "journal removed after a finished run"
    );

    let out = tmp("killed.json");
    let journal = out.with_extension("jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args([
            "--map",
            "coastline",
            "--flights",
            "24",
            "--threads",
            "1",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ])
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while journal_lines(&journal) < 6 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let kept = journal_lines(&journal);
    assert!((6..25).contains(&kept), "journal has {kept} lines");
    // A torn last line, as if killed mid-write.
    let mut text = std::fs::read_to_string(&journal).unwrap();
    text.push_str("{\"map\":\"coastline\",\"flight\":{\"ind");
    std::fs::write(&journal, text).unwrap();

    // Without --resume the journal is in the way.
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "24",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    // A different run may not resume it.
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "25",
        "--out",
        out.to_str().unwrap(),
        "--resume",
        "-q",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("different run"), "{}", stderr(&o));

    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "24",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--resume",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        json(&full)["runs"][0]["flights"],
        json(&out)["runs"][0]["flights"]
    );
    assert!(!journal.exists());
}

#[test]
fn foreign_journal_is_a_clear_error() {
    let out = tmp("foreign.json");
    std::fs::write(out.with_extension("jsonl"), "hello\nworld\n").unwrap();
    let o = simrun(&[
        "--map",
        "blocks",
        "--flights",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--resume",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("foreign.jsonl"), "{}", stderr(&o));
}

#[test]
fn rerun_reproduces_a_result_file() {
    let out = tmp("rerun.json");
    let o = simrun(&[
        "--map",
        "blocks",
        "--flights",
        "4",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = simrun(&["rerun", out.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("all 4 flights identical"));
    // Tamper with one outcome: rerun must notice.
    let mut v = json(&out);
    let f = &mut v["runs"][0]["flights"][0];
    f["time"] = serde_json::json!(f["time"].as_f64().unwrap() + 1.0);
    std::fs::write(&out, serde_json::to_string(&v).unwrap()).unwrap();
    let o = simrun(&["rerun", out.to_str().unwrap(), "-q"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("1 of 4 flights differ"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn gate_passes_unchanged_and_fails_a_worse_method_flown_under_the_real_flags() {
    let suite = tmp("gate_suite.toml");
    std::fs::write(
        &suite,
        "name = \"gatetest\"\nseed = 5\nflights = 16\nmaps = [\"city\", \"blocks\"]\n",
    )
    .unwrap();
    let base = tmp("baseline");
    let common = [
        "gate",
        "--suite",
        suite.to_str().unwrap(),
        "--methods",
        "depth255",
        "--baseline",
        base.to_str().unwrap(),
        "-q",
    ];
    let with = |extra: &[&str]| {
        let mut a: Vec<&str> = common.to_vec();
        a.extend_from_slice(extra);
        simrun(&a)
    };
    let o = with(&["--update"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(base.join("gatetest_depth255.json").exists());

    let o = with(&[]);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(&o)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("gate passed"));

    // A worse method in the baseline's place, under the flags a user has: `straight` ignores the
    // depth image and flies at the goal. Gated against depth255's baseline on the same flights
    // (McNemar alone, as the outcomes are meant to change), it must fail.
    let baseline_file = base.join("gatetest_depth255.json");
    let o = simrun(&[
        "gate",
        "--method",
        "straight",
        "--against",
        baseline_file.to_str().unwrap(),
        "-q",
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success(), "{out}{}", stderr(&o));
    assert!(out.contains("FAIL straight against depth255"), "{out}");
}

#[test]
fn wgpu_renderer_flies_when_an_adapter_exists() {
    let out = tmp("wgpu.json");
    let o = simrun(&[
        "--map",
        "blocks",
        "--flights",
        "3",
        "--renderer",
        "wgpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    if !o.status.success() && stderr(&o).contains("no wgpu adapter") {
        assert!(
            std::env::var("SIMRUN_REQUIRE_WGPU").as_deref() != Ok("1"),
            "SIMRUN_REQUIRE_WGPU=1 but: {}",
            stderr(&o)
        );
        eprintln!("skipped: no wgpu adapter");
        return;
    }
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&out);
    assert_eq!(v["settings"]["renderer"], "wgpu");
    assert_eq!(v["runs"][0]["flights"].as_array().unwrap().len(), 3);
}

#[test]
fn recording_writes_mcap_pictures_and_plots() {
    let dir = tmp("rec");
    let out = dir.join("run.json");
    let (mcap, frames) = (dir.join("mcap"), dir.join("frames"));
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "3",
        "--record",
        mcap.to_str().unwrap(),
        "--frames",
        frames.to_str().unwrap(),
        "--record-flights",
        "1",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let file = mcap.join("coastline-depth255-0001.mcap");
    assert!(file.exists());
    assert_eq!(
        std::fs::read_dir(&mcap).unwrap().count(),
        1,
        "only the chosen flight"
    );
    for f in [
        "coastline-depth255-0001-sheet.png",
        "coastline-depth255-0001-map.png",
    ] {
        assert!(frames.join(f).exists(), "{f}");
    }
    assert!(out.with_extension("svg").exists() && out.with_extension("png").exists());

    let o = simrun(&["replay", file.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    for topic in [
        "/camera/rgb",
        "/camera/depth",
        "/estimate/depth",
        "/tf",
        "/drone/pose",
        "/scene/world",
        "/planner/decision",
        "/outcome",
    ] {
        assert!(s.contains(topic), "{topic} missing from:\n{s}");
    }
    // The recorded flight is the same flight as in the result file.
    let v = json(&out);
    let outcome = v["runs"][0]["flights"][1]["outcome"].as_str().unwrap();
    assert!(s.contains(&format!("\"outcome\":\"{outcome}\"")), "{s}");

    // A truncated recording is a clear error.
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = simrun(&["replay", cut.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cut.mcap"), "{}", stderr(&o));

    // Recording options without a destination are refused.
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "1",
        "--record-collisions",
    ]);
    assert!(!o.status.success());
}

/// Every file under `dir` (relative path -> bytes).
fn tree(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut std::collections::BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_owned(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

#[test]
fn dataset_is_split_by_flight_deterministic_and_resumable() {
    use simrun_dataset::{Dataset, Split};
    let root = tmp("dataset");
    let _ = std::fs::remove_dir_all(&root);
    let (a, b, c) = (root.join("a"), root.join("b"), root.join("c"));
    let recipe = [
        "dataset",
        "--train",
        "8",
        "--val",
        "4",
        "--test",
        "4",
        "--max-per-flight",
        "1",
        "-q",
        "--out",
    ];
    let with = |out: &Path, more: &[&str]| {
        let mut v: Vec<&str> = recipe.to_vec();
        v.push(out.to_str().unwrap());
        v.extend_from_slice(more);
        simrun(&v)
    };
    let o = with(&a, &["--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("16 samples from 16 flights"), "{summary}");

    let ds = Dataset::open(&a).unwrap();
    let m = &ds.manifest;
    assert!(m.complete);
    assert_eq!((m.width, m.height, m.seed), (256, 256, 4242));
    assert_eq!(
        [Split::Train, Split::Val, Split::Test].map(|s| ds.samples(s).len()),
        [8, 4, 4]
    );
    // Equal shares per map, one split per flight, following the flight-index rule.
    let mut split_of = std::collections::BTreeMap::new();
    for (map, c) in m.counts_by_map() {
        assert_eq!((c.train, c.val, c.test), (2, 1, 1), "{map}");
    }
    for s in &m.samples {
        let prev = split_of.insert((s.map.clone(), s.flight), s.split);
        assert!(
            prev.is_none_or(|p| p == s.split),
            "{} flight {}",
            s.map,
            s.flight
        );
        let rule = match s.flight % 10 {
            8 => Split::Val,
            9 => Split::Test,
            _ => Split::Train,
        };
        assert_eq!(s.split, rule);
        assert_eq!(s.tick, 5);
    }
    // The images decode to the manifest's size; depth is metres with inf for sky.
    for s in &m.samples {
        let x = ds.load(s).unwrap();
        assert_eq!(x.rgb.len(), 256 * 256 * 3);
        assert_eq!(x.depth.len(), 256 * 256);
        assert_ne!(x.rgb, x.prev_rgb, "{}: the previous frame differs", s.stem);
        assert!(
            x.depth
                .iter()
                .all(|&d| d > 0.0 && (d < 256.0 || d.is_infinite()))
        );
        assert!(x.depth.iter().any(|d| d.is_finite()), "{}", s.stem);
    }

    // Any thread count gives the same bytes.
    let o = with(&b, &["--threads", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let full = tree(&a);
    assert!(full.len() == 1 + 3 * 16, "{:?}", full.keys());
    assert!(full == tree(&b), "--threads 1 and 2 differ");

    // Killed (SIGKILL) once its first batch is committed; the rest after --resume. (The whole
    // dataset takes a fraction of a second: should it finish before the kill lands, it is begun
    // again.)
    let mut args: Vec<&str> = recipe.to_vec();
    args.extend_from_slice(&[c.to_str().unwrap(), "--threads", "1"]);
    let committed = || Dataset::open_incomplete(&c).is_ok_and(|d| !d.manifest.samples.is_empty());
    let mut killed = false;
    for _ in 0..10 {
        let _ = std::fs::remove_dir_all(&c);
        let mut child = Command::new(env!("CARGO_BIN_EXE_simrun"))
            .args(&args)
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        while !committed() && t0.elapsed().as_secs() < 120 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        child.kill().unwrap();
        let status = child.wait().unwrap();
        if !status.success() && Dataset::open_incomplete(&c).is_ok_and(|d| !d.manifest.complete) {
            killed = true;
            break;
        }
    }
    assert!(killed, "the dataset finished before every kill");
    let part = Dataset::open_incomplete(&c).unwrap();
    assert!(!part.manifest.complete && part.manifest.samples.len() < 16);
    assert!(!part.manifest.samples.is_empty());
    let e = Dataset::open(&c).unwrap_err().to_string();
    assert!(e.contains("incomplete"), "{e}");
    // Without --resume the directory is refused; with a different recipe too.
    let o = with(&c, &["--threads", "2"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("not empty") && stderr(&o).contains("--resume"),
        "{}",
        stderr(&o)
    );
    let o = with(&c, &["--seed", "5", "--resume"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("seed"), "{}", stderr(&o));
    let o = with(&c, &["--threads", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(full == tree(&c), "the resumed dataset differs");
    std::fs::remove_dir_all(&root).unwrap();
}

/// FNV-1a 64 of a dataset directory: every file's relative path and bytes in path order, the
/// manifest without its `git_revision` line (the binary's revision).
fn dataset_digest(dir: &Path) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (path, mut bytes) in tree(dir) {
        if path == Path::new("manifest.json") {
            let text = String::from_utf8(bytes).unwrap();
            bytes = text
                .split_inclusive('\n')
                .filter(|l| !l.contains("\"git_revision\""))
                .collect::<String>()
                .into_bytes();
        }
        feed(path.to_str().unwrap().as_bytes());
        feed(&[0]);
        feed(&bytes);
        feed(&[0]);
    }
    h
}

#[test]
fn dataset_with_todays_arguments_is_byte_identical_to_the_recording_before_run_options() {
    // The digest of this recipe's directory as written by the binary of commit 7496a52, before
    // `simrun dataset` took a run (samples, images and manifest but for its git revision).
    const BEFORE: u64 = 0x052c_95d4_0a35_8246;
    let out = tmp("dataset-default");
    let _ = std::fs::remove_dir_all(&out);
    let o = simrun(&[
        "dataset",
        "--train",
        "8",
        "--val",
        "4",
        "--test",
        "4",
        "--max-per-flight",
        "3",
        "--threads",
        "1",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = simrun_dataset::Dataset::open(&out).unwrap().manifest;
    assert!(m.run.is_none() && !m.takeover && m.flight_ends.is_empty());
    assert_eq!(dataset_digest(&out), BEFORE, "the default dataset changed");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn dataset_refuses_an_evaluation_suites_seed() {
    let out = tmp("dataset-seed");
    let _ = std::fs::remove_dir_all(&out);
    for (seed, named) in [
        ("2023", "paper"),
        ("7", "scenarios/ci.toml"),
        ("911", "primitives-dev"),
    ] {
        let o = simrun(&[
            "dataset",
            "--seed",
            seed,
            "-q",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(
            e.contains(&format!("--seed {seed} is an evaluation suite's seed"))
                && e.contains(named),
            "{e}"
        );
        assert!(!out.exists(), "a refused seed wrote {}", out.display());
    }
}

#[test]
fn dataset_flown_by_a_bad_method_crashes_and_with_takeover_flies_on() {
    use simrun_dataset::Dataset;
    let root = tmp("dataset-takeover");
    let _ = std::fs::remove_dir_all(&root);
    let (plain, taken) = (root.join("plain"), root.join("taken"));
    // `constant` (a uniform far image) flies the ci suite's protocol straight at the goal.
    let recipe = |out: &Path, more: &[&str]| {
        let mut v = vec![
            "dataset",
            "--suite",
            "ci",
            "--method",
            "constant",
            "--map",
            "city",
            "--train",
            "24",
            "--val",
            "0",
            "--test",
            "0",
            "--max-per-flight",
            "24",
            "-q",
            "--out",
            out.to_str().unwrap(),
        ];
        v.extend_from_slice(more);
        simrun(&v)
    };
    let o = recipe(&plain, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p = Dataset::open(&plain).unwrap().manifest;
    assert_eq!(
        (p.method.as_str(), p.takeover, p.maps.clone()),
        ("constant", false, vec!["city".to_string()])
    );
    assert!(p.samples.iter().all(|s| !s.taken_over));
    let o = recipe(&taken, &["--takeover"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("with takeover"));
    let t = Dataset::open(&taken).unwrap().manifest;
    assert!(t.takeover);
    assert!(t.samples.iter().any(|s| s.taken_over), "no tick taken over");
    assert!(
        t.samples.iter().any(|s| !s.taken_over),
        "every tick taken over"
    );
    // A flight that `constant` crashed goes on past its crash under takeover, and its ticks
    // before the first takeover are the same frames.
    let (&crashed, end) = p.flight_ends["city"]
        .iter()
        .find(|(f, e)| e.outcome == "collision" && t.flight_ends["city"].contains_key(f))
        .expect("constant crashes a flight that takeover records too");
    let last = |m: &simrun_dataset::Manifest, f: usize| {
        m.samples
            .iter()
            .filter(|s| s.flight == f)
            .map(|s| s.time)
            .fold(0.0, f64::max)
    };
    assert!(last(&p, crashed) <= end.time);
    let te = &t.flight_ends["city"][&crashed];
    assert!(te.taken_over_ticks > 0);
    assert!(te.time > end.time, "{te:?} against {end:?}");
    assert!(
        last(&t, crashed) > end.time,
        "no sample after the crash at {} s",
        end.time
    );
    let first_taken = t
        .samples
        .iter()
        .filter(|s| s.flight == crashed && s.taken_over)
        .map(|s| s.tick)
        .min()
        .unwrap_or(usize::MAX);
    for s in p
        .samples
        .iter()
        .filter(|s| s.flight == crashed && s.tick < first_taken)
    {
        let twin = t
            .samples
            .iter()
            .find(|x| x.flight == crashed && x.tick == s.tick)
            .unwrap();
        assert_eq!((twin.time, twin.pose), (s.time, s.pose));
    }

    // The manifest stores the run, which reads back as the run flown; resuming under another run
    // is refused, naming the difference; the same run resumes (complete: nothing to fly).
    let run =
        simrun_experiment::spec::RunSpec::from_json(&t.run.clone().unwrap().to_string()).unwrap();
    assert_eq!(
        (
            run.suite.as_str(),
            run.method.as_str(),
            run.map.as_str(),
            run.seed
        ),
        ("ci", "constant", "city", Some(4242))
    );
    assert_eq!(serde_json::to_value(&run).unwrap(), t.run.clone().unwrap());
    let o = recipe(&taken, &["--takeover", "--cruise-speed", "4", "--resume"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("run.cruise_speed is null there, 4.0 here"),
        "{}",
        stderr(&o)
    );
    let o = recipe(&taken, &["--resume"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("takeover"), "{}", stderr(&o));
    let o = recipe(&taken, &["--takeover", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn learned_method_trains_evaluates_and_flies() {
    // A tiny dataset, one short epoch of `ours` at 32x32, its evaluation, and two closed-loop flights
    // with the weights: the whole learned-method pipeline through the binary.
    let root = tmp("learned");
    let _ = std::fs::remove_dir_all(&root);
    // A tiny dataset (16 train, 4 val, 4 test samples) taking at most `per_flight` from a flight.
    let dataset = |out: &Path, per_flight: &str| {
        let o = simrun(&[
            "dataset",
            "--train",
            "16",
            "--val",
            "4",
            "--test",
            "4",
            "--max-per-flight",
            per_flight,
            "-q",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    let data = root.join("data");
    dataset(&data, "4");
    let run = root.join("run");
    let weights = root.join("models/ours.bin");
    let train_into = |out: &Path, w: &Path, more: &[&str]| {
        let mut args = vec![
            "train",
            "--model",
            "ours",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--size",
            "32",
            "--ngf",
            "4",
            "--batch",
            "4",
            "--feature-epochs",
            "1",
            "--val-limit",
            "4",
            "-q",
            "--weights",
            w.to_str().unwrap(),
        ];
        args.extend_from_slice(more);
        simrun(&args)
    };
    let train = |more: &[&str]| train_into(&run, &weights, more);
    let o = train(&["--epochs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("trained ours (P+A+S, 32x32, ngf 4) for 1 epochs")
    );
    assert!(run.join("checkpoint.bin").exists() && weights.exists());
    // A second run into the same directory needs --resume; with it, training continues to epoch 2.
    let o = train(&["--epochs", "2"]);
    assert!(
        !o.status.success() && stderr(&o).contains("--resume"),
        "{}",
        stderr(&o)
    );
    let o = train(&["--epochs", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 2, "{log}");

    // A warm start from those weights (`--init`): the log's first line is their validation metrics
    // on the same samples, so the 2-epoch run's own last line; epochs count on from 2; and a plateau
    // rule no run can escape (a 99 % better RMSE within one epoch) stops it after epoch 3.
    let warm = root.join("warm");
    let warm_weights = root.join("models/warm.bin");
    let warm_train = |more: &[&str]| {
        let mut args = vec![
            "--epochs",
            "6",
            "--plateau-epochs",
            "1",
            "--plateau-min",
            "0.99",
            "--resume",
        ];
        args.extend_from_slice(more);
        train_into(&warm, &warm_weights, &args)
    };
    let o = warm_train(&["--init", weights.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("for 3 epochs"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let lines = |path: &std::path::Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let cold = lines(&run.join("log.jsonl"));
    let warm_log = lines(&warm.join("log.jsonl"));
    assert_eq!(warm_log.len(), 2, "{warm_log:?}");
    assert_eq!(warm_log[0]["epoch"], 2);
    assert_eq!(warm_log[0]["init"]["epochs"], 2);
    assert_eq!(
        warm_log[0]["val"], cold[1]["val"],
        "the warm start's weights differ"
    );
    assert_eq!(warm_log[1]["epoch"], 3);
    // Resuming the plateaued run trains nothing more; a checkpoint started from other weights is
    // refused.
    let o = warm_train(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("for 3 epochs"));
    assert_eq!(lines(&warm.join("log.jsonl")).len(), 2);
    let o = warm_train(&["--init", warm_weights.to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("not started from --init"),
        "{}",
        stderr(&o)
    );
    // Resuming on another dataset (another recipe) is refused, naming both.
    let other = root.join("data-other");
    dataset(&other, "3");
    let o = simrun(&[
        "train",
        "--model",
        "ours",
        "--data",
        other.to_str().unwrap(),
        "--out",
        warm.to_str().unwrap(),
        "--size",
        "32",
        "--ngf",
        "4",
        "--batch",
        "4",
        "--feature-epochs",
        "1",
        "--val-limit",
        "4",
        "--epochs",
        "6",
        "--resume",
        "-q",
    ]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("another dataset")
            && stderr(&o).contains("\"max_per_flight\":3"),
        "{}",
        stderr(&o)
    );
    // Another dataset's training samples join --data's with --also-data (DAgger's aggregate): 16 +
    // 16 samples are 8 steps of 4 an epoch, and --limit spreads over both; resuming without it is
    // training on another dataset, refused.
    let agg = root.join("agg");
    let also = ["--also-data", other.to_str().unwrap()];
    let o = train_into(
        &agg,
        &root.join("agg.bin"),
        &[&["--epochs", "1"][..], &also].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("for 1 epochs, 8 steps"), "{out}");
    let o = train_into(&agg, &root.join("agg.bin"), &["--epochs", "2", "--resume"]);
    assert!(
        !o.status.success() && stderr(&o).contains("another dataset"),
        "{}",
        stderr(&o)
    );
    let o = train_into(
        &root.join("agg-limit"),
        &root.join("agg-limit.bin"),
        &[&["--epochs", "1", "--limit", "16"][..], &also].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("for 1 epochs, 4 steps"));
    // --epochs is the total: a warm start must ask for more than the file has done.
    let o = train_into(
        &root.join("warm-short"),
        &root.join("warm-short.bin"),
        &["--epochs", "2", "--init", weights.to_str().unwrap()],
    );
    assert!(
        !o.status.success() && stderr(&o).contains("--epochs is the total"),
        "{}",
        stderr(&o)
    );
    // The target encoding may change in a warm start (issue 50's log arms start from linear
    // weights): the header's `init` records the file's.
    let warm_log_dir = root.join("warm-log");
    let o = train_into(
        &warm_log_dir,
        &root.join("warm-log.bin"),
        &[
            "--epochs",
            "3",
            "--init",
            weights.to_str().unwrap(),
            "--encoding",
            "log",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let relog = lines(&warm_log_dir.join("log.jsonl"));
    assert_eq!(relog[0]["init"]["encoding"], "linear", "{relog:?}");
    assert_eq!(relog.last().unwrap()["epoch"], 3, "{relog:?}");

    let md = root.join("row.md");
    let o = simrun(&[
        "eval",
        "--weights",
        weights.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
        "--markdown",
        md.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("ours") && out.contains("RMSE") && out.contains("constant"),
        "{out}"
    );
    assert!(
        std::fs::read_to_string(&md)
            .unwrap()
            .starts_with("| ours |")
    );

    let result = root.join("flights.json");
    let o = simrun(&[
        "--map",
        "blocks",
        "--method",
        "ours",
        "--weights",
        weights.to_str().unwrap(),
        "--flights",
        "2",
        "--out",
        result.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&result);
    assert_eq!(v["method"], "ours");
    assert_eq!(v["runs"][0]["flights"].as_array().unwrap().len(), 2);
    // The result names its weights by path and digest, and flies with ours' modelled latency.
    let w = v["weights"].as_str().unwrap();
    assert!(
        w.starts_with(weights.to_str().unwrap()) && w.contains('#'),
        "{w}"
    );
    assert!((v["settings"]["latency"].as_f64().unwrap() - 0.012).abs() < 1e-6);
    // `rerun` flies it again with those weights; other weights in their place are an error.
    let o = simrun(&["rerun", result.to_str().unwrap(), "--map", "blocks", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("reproduced: all 2 flights"));
    let o = simrun(&["rerun", result.to_str().unwrap(), "--map", "city", "-q"]);
    assert!(
        !o.status.success() && stderr(&o).contains("no run of map `city`"),
        "{}",
        stderr(&o)
    );
    let (digest, _) = w.rsplit_once('#').map(|(p, d)| (d, p)).unwrap();
    let forged = root.join("forged.json");
    std::fs::write(
        &forged,
        std::fs::read_to_string(&result)
            .unwrap()
            .replace(digest, "0123456789abcdef"),
    )
    .unwrap();
    let o = simrun(&["rerun", forged.to_str().unwrap(), "-q"]);
    assert!(
        !o.status.success() && stderr(&o).contains("now holds other weights"),
        "{}",
        stderr(&o)
    );
    // Recording a flow method's flight carries its optical flow as a topic and on the contact sheet.
    let rec = root.join("rec");
    let o = simrun(&[
        "--map",
        "blocks",
        "--method",
        "ours",
        "--weights",
        weights.to_str().unwrap(),
        "--flights",
        "1",
        "--out",
        root.join("rec.json").to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
        "--record-flights",
        "0",
        "--frames",
        rec.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = simrun(&[
        "replay",
        rec.join("blocks-ours-0000.mcap").to_str().unwrap(),
    ]);
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && summary.contains("/estimate/flow"),
        "{summary}"
    );

    // The other three learned methods train and fly through the same path.
    for model in ["pix2pix", "pix2pix-flow", "cyclegan"] {
        let w = root.join(format!("models/{model}.bin"));
        let o = simrun(&[
            "train",
            "--model",
            model,
            "--data",
            data.to_str().unwrap(),
            "--out",
            root.join(format!("run-{model}")).to_str().unwrap(),
            "--size",
            "32",
            "--ngf",
            "4",
            "--batch",
            "4",
            "--epochs",
            "1",
            "--val-limit",
            "0",
            "--limit",
            "8",
            "-q",
            "--weights",
            w.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        let r = root.join(format!("{model}.json"));
        let o = simrun(&[
            "--map",
            "coastline",
            "--method",
            model,
            "--weights",
            w.to_str().unwrap(),
            "--flights",
            "1",
            "--out",
            r.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        assert_eq!(json(&r)["method"], model);
    }
    // Another network's weights as --init are an error naming the file, before any data is read.
    let p2p = root.join("models/pix2pix.bin");
    let o = simrun(&[
        "train",
        "--model",
        "ours",
        "--data",
        "/nonexistent",
        "--out",
        root.join("warm-wrong").to_str().unwrap(),
        "--size",
        "32",
        "--ngf",
        "4",
        "--init",
        p2p.to_str().unwrap(),
        "-q",
    ]);
    assert!(
        !o.status.success()
            && stderr(&o).contains(p2p.to_str().unwrap())
            && stderr(&o).contains("another network"),
        "{}",
        stderr(&o)
    );

    // Missing, truncated and mismatched weights are errors naming the file, before any flight.
    let o = simrun(&[
        "--map",
        "blocks",
        "--method",
        "ours",
        "--weights",
        "/nonexistent.bin",
        "--quiet",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("/nonexistent.bin"),
        "{}",
        stderr(&o)
    );
    let bytes = std::fs::read(&weights).unwrap();
    let cut = root.join("cut.bin");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = simrun(&[
        "--map",
        "blocks",
        "--method",
        "ours",
        "--weights",
        cut.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("cut.bin") && stderr(&o).contains("truncated"),
        "{}",
        stderr(&o)
    );
    let o = simrun(&[
        "--map",
        "blocks",
        "--method",
        "pix2pix",
        "--weights",
        weights.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("not `pix2pix`"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_recording_that_cannot_be_written_fails_the_run() {
    // `--record` naming an existing file: the run must exit non-zero with the path in the message,
    // not print a warning and succeed.
    let file = tmp("not_a_directory");
    std::fs::write(&file, "x").unwrap();
    let out = tmp("failed_recording.json");
    let _ = std::fs::remove_file(out.with_extension("jsonl"));
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "3",
        "--record",
        file.to_str().unwrap(),
        "--record-flights",
        "2",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("--record")
            && e.contains(file.to_str().unwrap())
            && e.contains("not a directory"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "one line: {e}");
    // Refused before any flight: no journal was started.
    assert!(!out.with_extension("jsonl").exists(), "{e}");
    // A recording directory that cannot be created is refused the same way.
    let o = simrun(&[
        "--map",
        "coastline",
        "--flights",
        "1",
        "--frames",
        file.join("sub").to_str().unwrap(),
        "--record-flights",
        "0",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("--frames") && e.contains("cannot create the directory"),
        "{e}"
    );
    assert!(!out.with_extension("jsonl").exists(), "{e}");
}

#[test]
fn arguments_outside_their_limits_are_one_clear_error_before_any_flight() {
    let out = tmp("limits.json");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["--flights", "0"], "flights must be at least 1"),
        (&["--flights", "-1"], "invalid value '-1' for '--flights"),
        (&["--flights", "1000000000000"], "limit of 1000000 per map"),
        (&["--physics-hz", "1e12"], "limit of 20000 Hz"),
        (
            &["--weights", "results/models/ours.bin"],
            "--weights applies to learned methods only",
        ),
        (
            &[
                "--flights",
                "1",
                "--record",
                "rec",
                "--record-flights",
                "99",
            ],
            "--record-flights 99: the run has flights 0 to 0 only",
        ),
    ];
    for (extra, want) in cases {
        let mut args = vec![
            "--map",
            "coastline",
            "--method",
            "depth255",
            "--out",
            o,
            "-q",
        ];
        args.extend_from_slice(extra);
        let r = simrun(&args);
        assert!(!r.status.success(), "{extra:?} succeeded");
        let e = stderr(&r);
        assert!(e.contains(want), "{extra:?}: {e}");
        assert!(!out.exists(), "{extra:?} wrote a result");
        assert!(
            !out.with_extension("jsonl").exists(),
            "{extra:?} left a journal"
        );
    }
    // Suite values a result file could not hold, and an --out that is a directory.
    let nan = tmp("nan_clearance.toml");
    std::fs::write(
        &nan,
        "name = \"nanc\"\nseed = 1\nflights = 1\nmaps = [\"coastline\"]\nstart_clearance = nan\n",
    )
    .unwrap();
    let inf = tmp("inf_route.toml");
    std::fs::write(
        &inf,
        "name = \"infr\"\nseed = 1\nflights = 1\nmaps = [\"coastline\"]\n[[routes]]\nstart = [0.0, 0.0, inf]\ngoal = [10.0, 0.0, 3.0]\n",
    )
    .unwrap();
    let dir = tmp("an_out_dir");
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(Vec<&str>, &str); 3] = [
        (
            vec!["--suite", nan.to_str().unwrap(), "--out", o],
            "start_clearance must be a finite number",
        ),
        (
            vec!["--suite", inf.to_str().unwrap(), "--out", o],
            "route 0 has a non-finite coordinate",
        ),
        (vec!["--out", dir.to_str().unwrap()], "is a directory"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["--map", "coastline", "-q"];
        args.extend_from_slice(&extra);
        let r = simrun(&args);
        assert!(!r.status.success(), "{extra:?} succeeded");
        assert!(stderr(&r).contains(want), "{extra:?}: {}", stderr(&r));
        assert!(!out.exists(), "{extra:?} wrote a result");
    }
}

#[test]
fn a_killed_shard_resumes_and_the_merged_shards_are_the_whole_run() {
    let run = |extra: &[&str]| {
        let mut a = vec![
            "--map",
            "coastline",
            "--flights",
            "40",
            "--threads",
            "1",
            "-q",
        ];
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let whole = tmp("shard-whole.json");
    let o = simrun(
        &run(&["--out", whole.to_str().unwrap()])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (s0, s1) = (tmp("shard-0.json"), tmp("shard-1.json"));
    let o = simrun(
        &run(&["--shard", "0/2", "--out", s0.to_str().unwrap()])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Shard 1 killed with SIGKILL part way, then resumed.
    let journal = s1.with_extension("jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(run(&["--shard", "1/2", "--out", s1.to_str().unwrap()]))
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while journal_lines(&journal) < 4 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = journal_lines(&journal);
    assert!((4..21).contains(&kept), "journal has {kept} lines");
    // Another shard may not resume this shard's journal.
    let o = simrun(
        &run(&["--shard", "0/2", "--out", s1.to_str().unwrap(), "--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("different run"), "{}", stderr(&o));
    let o = simrun(
        &run(&["--shard", "1/2", "--out", s1.to_str().unwrap(), "--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let shard1 = json(&s1);
    assert_eq!(shard1["shard"]["index"], 1);
    assert_eq!(shard1["runs"][0]["flights"].as_array().unwrap().len(), 20);
    // Merged (in any order), the shards are the whole run apart from perf.
    let merged = tmp("shard-merged.json");
    let o = simrun(&[
        "merge",
        s1.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(without_perf(json(&merged)), without_perf(json(&whole)));
    // One shard alone is a clear error naming the missing one.
    let o = simrun(&[
        "merge",
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("missing shards 1 of 2"),
        "{}",
        stderr(&o)
    );
    // Without Slurm, `simrun slurm` says so before anything else.
    let o = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args([
            "slurm",
            "--shards",
            "2",
            "--map",
            "coastline",
            "--flights",
            "2",
            "--out",
            tmp("slurm.json").to_str().unwrap(),
            "-q",
        ])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot run sbatch"), "{}", stderr(&o));
}

#[test]
fn worlds_that_cannot_hold_the_routes_are_errors_before_any_flight() {
    let base = std::fs::read_to_string("../../worlds/blocks.toml").unwrap();
    let cases = [
        (
            "half_extent = 120.0",
            "half_extent = 20.0",
            "cannot hold suite `paper`'s routes: starts and goals lie in a 30 m square, shorter than the shortest route distance 40 m",
        ),
        (
            "half_extent = 120.0",
            "half_extent = 1e6",
            "half_extent must be a finite number from 20 to 2000 m, got 1000000",
        ),
        (
            "altitude = [2.0, 6.0]",
            "altitude = [2.0, 1e30]",
            "blocks.toml: altitude must be [min, max] with 0.5 <= min <= max <= 500 m, got [2, 1000000000000000000000000000000]",
        ),
    ];
    for (i, (from, to, want)) in cases.iter().enumerate() {
        assert!(base.contains(from));
        let dir = tmp(&format!("geometry-{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("blocks.toml"), base.replace(from, to)).unwrap();
        let out = dir.join("run.json");
        let mut args = vec!["--worlds", dir.to_str().unwrap(), "--map", "blocks"];
        args.extend(["--flights", "1", "--out", out.to_str().unwrap(), "-q"]);
        // Refused when the world is read, even where the suite's altitudes would be flown.
        let o = simrun(&args);
        assert!(!o.status.success(), "{to}: succeeded");
        assert!(stderr(&o).contains(want), "{to}: {}", stderr(&o));
        assert!(!out.exists() && !out.with_extension("jsonl").exists());
    }
}

#[test]
fn an_onnx_model_flies_deterministically_and_reruns_with_its_stamped_latency() {
    let model = "onnx:../../tests/onnx/flow_net.onnx";
    let (a, b) = (tmp("onnx-1.json"), tmp("onnx-2.json"));
    for (out, threads) in [(&a, "1"), (&b, "2")] {
        let o = simrun(&[
            "--map",
            "coastline",
            "--method",
            model,
            "--flights",
            "3",
            "--threads",
            threads,
            "--latency-ms",
            "12",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (ja, jb) = (json(&a), json(&b));
    assert_eq!(ja["runs"][0]["flights"], jb["runs"][0]["flights"]);
    assert_eq!(ja["method"], model);
    assert!(
        ja["weights"]
            .as_str()
            .unwrap()
            .starts_with("../../tests/onnx/flow_net.onnx#")
    );
    assert!((ja["settings"]["latency"].as_f64().unwrap() - 0.012).abs() < 1e-9);
    // Without --latency-ms the measured median inference time is the latency, stamped, and a rerun
    // flies with the stamped value.
    let c = tmp("onnx-measured.json");
    let o = simrun(&[
        "--map",
        "coastline",
        "--method",
        "onnx:../../tests/onnx/mono_unet.onnx",
        "--flights",
        "2",
        "--out",
        c.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("median inference"), "{}", stderr(&o));
    assert!(json(&c)["settings"]["latency"].as_f64().unwrap() > 0.0);
    let o = simrun(&["rerun", c.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("reproduced: all 2 flights"));
    // A sharded ONNX run must be told its latency.
    let o = simrun(&[
        "--map",
        "coastline",
        "--method",
        model,
        "--flights",
        "2",
        "--shard",
        "0/2",
        "--out",
        tmp("onnx-shard.json").to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("needs --latency-ms"), "{}", stderr(&o));
    // A model without its sidecar is an error naming the sidecar, before any flight.
    let lone = tmp("lone.onnx");
    std::fs::copy("../../tests/onnx/mono_unet.onnx", &lone).unwrap();
    let spec = format!("onnx:{}", lone.display());
    let o = simrun(&[
        "--map",
        "coastline",
        "--method",
        &spec,
        "--flights",
        "1",
        "-q",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("lone.toml"), "{}", stderr(&o));
}

/// Run from any directory, the default weights and the named suites are found in the repository the
/// binary was built from (or `$SIMRUN_HOME`), and the run is the one the repository root would fly.
#[test]
fn default_weights_and_suites_are_found_from_any_directory() {
    let elsewhere = tmp("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let run = |cwd: &Path, out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_simrun"))
            .args(["--map", "coastline", "--method", "ours", "--suite", "ci"])
            .args(["--flights", "1", "--threads", "1", "-q", "--out"])
            .arg(out)
            .current_dir(cwd)
            .env_remove("SIMRUN_HOME")
            .output()
            .unwrap()
    };
    let a = tmp("from-elsewhere.json");
    let o = run(&elsewhere, &a);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = tmp("from-root.json");
    let o = run(Path::new("../.."), &b);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (json(&a), json(&b));
    assert_eq!(a["runs"][0]["flights"], b["runs"][0]["flights"]);
    let digest = |v: &serde_json::Value| {
        v["weights"]
            .as_str()
            .unwrap()
            .rsplit('#')
            .next()
            .map(String::from)
    };
    assert_eq!(digest(&a), digest(&b));
    // Weights that are nowhere: the error lists every place looked in.
    let o = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args([
            "--map",
            "coastline",
            "--suite",
            "nonexistent-suite",
            "--flights",
            "1",
            "-q",
        ])
        .current_dir(&elsewhere)
        .env("SIMRUN_HOME", "/no/such/home")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("looked in scenarios/nonexistent-suite.toml, /no/such/home/scenarios/nonexistent-suite.toml"),
        "{e}"
    );
}

/// A suite may list worlds of a `--worlds` directory, as `--map` may; a map that is nowhere is an
/// error naming the suite and the map, before any flight.
#[test]
fn a_suite_may_list_maps_of_a_worlds_directory() {
    let dir = tmp("suite-maps");
    std::fs::create_dir_all(&dir).unwrap();
    let blocks = std::fs::read_to_string("../../worlds/blocks.toml").unwrap();
    std::fs::write(
        dir.join("myworld.toml"),
        blocks.replace("name = \"blocks\"", "name = \"myworld\""),
    )
    .unwrap();
    let suite = dir.join("mine.toml");
    std::fs::write(
        &suite,
        "name = \"mine\"\nseed = 1\nflights = 1\nmaps = [\"myworld\"]\n",
    )
    .unwrap();
    let out = dir.join("r.json");
    let (d, s, o) = (
        dir.to_str().unwrap(),
        suite.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let r = simrun(&[
        "--worlds", d, "--map", "all", "--suite", s, "--out", o, "-q",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(json(&out)["runs"][0]["map"], "myworld");
    // Without the directory the map is nowhere.
    let r = simrun(&["--map", "all", "--suite", s, "--out", o, "-q"]);
    assert!(!r.status.success());
    assert!(
        stderr(&r).contains("suite `mine` lists map `myworld`: unknown map `myworld`"),
        "{}",
        stderr(&r)
    );
}

fn repo(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
        .to_str()
        .unwrap()
        .to_string()
}

#[test]
fn eval_kitti_writes_table_2_on_the_synthetic_fixture() {
    let fixture = repo("crates/kitti/tests/fixture");
    let split = repo("crates/kitti/tests/fixture/split.txt");
    let out = tmp("table2.md");
    let o = simrun(&[
        "eval-kitti",
        "--kitti",
        &fixture,
        "--split",
        &split,
        "--weights",
        &repo("results/models/ours.bin"),
        &repo("results/models/pix2pix.bin"),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(report.contains("2 frames of `"), "{report}");
    assert!(report.contains("Garg's crop, cap 80 m"), "{report}");
    let md = std::fs::read_to_string(&out).unwrap();
    assert!(md.starts_with("# Table 2: KITTI, Eigen split"), "{md}");
    assert!(
        md.contains("| Kuznietsov et al. [18] | 4.621 | 0.113 | 0.862 | 0.960 | 0.986 | - | - |"),
        "{md}"
    );
    let ours: Vec<&str> = md.lines().filter(|l| l.starts_with("| simrun `")).collect();
    assert_eq!(ours.len(), 2, "{md}");
    for line in ours {
        let nums: Vec<f64> = line
            .split('|')
            .skip(2)
            .filter_map(|c| c.trim().parse().ok())
            .collect();
        assert_eq!(nums.len(), 7, "{line}");
        assert!(nums.iter().all(|v| v.is_finite() && *v >= 0.0), "{line}");
        assert!(
            nums[2] <= 1.0 && nums[2] <= nums[3] && nums[3] <= nums[4],
            "{line}"
        );
    }
    // Annotated maps exist for the second frame only: the first's missing map is named.
    let o = simrun(&[
        "eval-kitti",
        "--kitti",
        &fixture,
        "--split",
        &split,
        "--gt",
        "annotated",
        "--weights",
        &repo("results/models/ours.bin"),
        "--out",
        tmp("t2b.md").to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("proj_depth/groundtruth/image_02/0000000001.png: list entry"),
        "{err}"
    );
    assert!(!tmp("t2b.md").exists(), "no table from a failed evaluation");
    // Not a KITTI folder.
    let o = simrun(&[
        "eval-kitti",
        "--kitti",
        &repo("no-such-kitti"),
        "--weights",
        &repo("results/models/ours.bin"),
        "--out",
        tmp("t2c.md").to_str().unwrap(),
        "-q",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no-such-kitti: not a folder"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bench_nets_writes_a_table_of_the_networks_it_timed() {
    let dir = tmp("bench-nets");
    let o = simrun(&[
        "bench-nets",
        "--tables",
        "3",
        "--nets",
        "eigen,ours",
        "--runs",
        "2",
        "--warmup",
        "0",
        "--threads",
        "1",
        "--out",
        dir.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(dir.join("table3.md")).unwrap();
    assert!(md.contains("| Eigen et al. [19] | 87.76 | 2.33 |"), "{md}");
    assert!(md.contains("| Ours | 54.55 | 6.55 |"), "{md}");
    assert!(md.contains("then 2 consecutive timed runs"), "{md}");
    assert!(!dir.join("table4.md").exists());
    assert!(
        !dir.join("bench-nets.jsonl").exists(),
        "the journal goes once the tables are written"
    );
    // An interrupted run: its journal holds Eigen's cell (and a line cut short by the interruption).
    // Without --resume that is an error; with it, Eigen's timing comes from the journal and only
    // ours is timed.
    let dir2 = tmp("bench-nets-resume");
    std::fs::create_dir_all(&dir2).unwrap();
    let cell = r#"{"table":3,"net":"eigen","threads":1,"ngf":64,"warmup":0,"runs":2,"budget_s":null,"min_runs":2,"timing":{"runs":2,"mean_ms":12345.0,"median_ms":12344.0,"min_ms":1.0,"max_ms":2.0}}"#;
    std::fs::write(
        dir2.join("bench-nets.jsonl"),
        format!("{cell}\n{{\"table\":3,\"net\":\"ou"),
    )
    .unwrap();
    let args = [
        "bench-nets",
        "--tables",
        "3",
        "--nets",
        "eigen,ours",
        "--runs",
        "2",
        "--warmup",
        "0",
        "--threads",
        "1",
        "--out",
        dir2.to_str().unwrap(),
    ];
    let o = simrun(&args);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("pass --resume to reuse its cells"),
        "{}",
        stderr(&o)
    );
    let o = simrun(&[&args[..], &["--resume"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("(2 runs) (from the journal)"),
        "{}",
        stderr(&o)
    );
    let md = std::fs::read_to_string(dir2.join("table3.md")).unwrap();
    assert!(
        md.contains("| Eigen et al. [19] | 87.76 | 2.33 | 12345.0 / 12344.0 | 2 |"),
        "{md}"
    );
    assert!(!dir2.join("bench-nets.jsonl").exists());
    let o = simrun(&[
        "bench-nets",
        "--nets",
        "eigen,resnet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown network `resnet`"),
        "{}",
        stderr(&o)
    );
    // A table the paper does not have is refused before anything is timed.
    let o = simrun(&[
        "bench-nets",
        "--tables",
        "3,5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--tables 5: the paper's inference tables are 3 and 4"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("bench-nets.jsonl").exists());
}

#[test]
fn a_sweep_flies_every_cell_once_resumes_and_reports_the_selection() {
    let dir = tmp("sweep");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let grid = dir.join("grid.toml");
    let cells = dir.join("cells");
    let report = dir.join("report.md");
    std::fs::write(
        &grid,
        format!(
            r#"name = "tiny"
suite = "ci"
flights = 2
out = "{}"
report = "{}"
methods = ["depth255", "depth255:noise=0.5", "constant", "flat=constant"]
reference = "depth255"
also_against = ["constant"]
per_map = true
[fixed]
depth_units = "metric"
[[axis]]
name = "rule"
values = [{{ label = "clearance", planner = "clearance", altitude_mode = "hold" }}, {{ label = "maxsum", planner = "paper" }}]
[select]
min_success = 0.9
fallback_min_success = 0.0
floor = "constant"
min_floor_failure = 0.0
target = "depth255:noise=0.5"
tie = "constant"
[ladder]
sigmas = [0.0, 0.5]
methods = ["depth255", "depth255:noise=0.5"]
"#,
            cells.display(),
            report.display()
        ),
    )
    .unwrap();
    let g = grid.to_str().unwrap();
    let o = simrun(&["sweep", g, "--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("8 cells flown"), "{}", stderr(&o));
    // Each cell is the run the command line flies with the same settings.
    let cell = cells.join("clearance/depth255_noise_0.5.json");
    let v = json(&cell);
    assert_eq!(v["method"], "depth255:noise=0.5");
    assert_eq!(v["settings"]["depth_units"], "metric");
    assert_eq!(v["runs"].as_array().unwrap().len(), 4);
    let single = tmp("sweep-single.json");
    let o = simrun(&[
        "--map",
        "all",
        "--suite",
        "ci",
        "--flights",
        "2",
        "--method",
        "depth255:noise=0.5",
        "--planner",
        "clearance",
        "--depth-units",
        "metric",
        "--altitude-mode",
        "hold",
        "--out",
        single.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let w = json(&single);
    for (a, b) in v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(w["runs"].as_array().unwrap())
    {
        assert_eq!(a["flights"], b["flights"]);
    }
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(md.contains("8 of 8 cells"), "{md}");
    // A labelled estimator's cell is named by its label, not by its method, in every table.
    assert!(cells.join("clearance/flat.json").exists());
    assert!(md.contains("| clearance | `flat` | 8 |"), "{md}");
    assert!(md.contains("| maxsum | `flat` | blocks |"), "{md}");
    assert!(
        md.contains("| clearance") && md.contains("| maxsum"),
        "{md}"
    );
    assert!(
        md.contains("**Chosen:**") || md.contains("No design is admissible"),
        "{md}"
    );
    assert!(report.with_extension("svg").exists() && report.with_extension("png").exists());
    // Again: nothing to fly, the same report.
    let o = simrun(&["sweep", g, "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&report).unwrap(), md);
    // A cell removed is flown again; --report-only flies nothing and says what is missing.
    std::fs::remove_file(&cell).unwrap();
    let o = simrun(&["sweep", g, "--report-only", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let partial = std::fs::read_to_string(&report).unwrap();
    assert!(
        partial.contains("7 of 8 cells") && partial.contains("not flown"),
        "{partial}"
    );
    assert!(partial.contains("waits until every cell"), "{partial}");
    // --only flies just the cells of the methods named; an unknown one is refused.
    let o = simrun(&["sweep", g, "--only", "constant"]);
    assert!(stderr(&o).contains("0 cells flown"), "{}", stderr(&o));
    assert!(!cell.exists());
    let o = simrun(&["sweep", g, "--only", "depth255:noise=0.3"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--only depth255:noise=0.3: not a method of grid `tiny`"),
        "{}",
        stderr(&o)
    );
    let o = simrun(&["sweep", g, "--only", "constant,depth255:noise=0.5"]);
    assert!(stderr(&o).contains("1 cells flown"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&report).unwrap(), md);
    // A cell's file holding only some of its maps, with no journal (a checkout of a run killed
    // between maps), is not finished: it is flown again, to the same result.
    let mut part = json(&cell);
    part["runs"].as_array_mut().unwrap().truncate(2);
    std::fs::write(&cell, serde_json::to_string(&part).unwrap()).unwrap();
    let o = simrun(&["sweep", g]);
    assert!(stderr(&o).contains("1 cells flown"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&report).unwrap(), md);
    // The grid edited after its flights (the clearance design now at 3 m/s): its finished cells
    // were flown otherwise, and are refused by name, not reported as the new design.
    let text = std::fs::read_to_string(&grid).unwrap();
    std::fs::write(
        &grid,
        text.replace(
            "altitude_mode = \"hold\" }",
            "altitude_mode = \"hold\", cruise_speed = 3.0 }",
        ),
    )
    .unwrap();
    let o = simrun(&["sweep", g, "--report-only", "-q"]);
    assert!(
        !o.status.success()
            && stderr(&o).contains("clearance/depth255.json")
            && stderr(&o).contains("another suite"),
        "{}",
        stderr(&o)
    );
    // A bad grid names the file and the key.
    std::fs::write(&grid, "name = \"x\"\nsuite = \"ci\"\nmethods = []\n").unwrap();
    let o = simrun(&["sweep", g]);
    assert!(
        !o.status.success() && stderr(&o).contains("grid.toml"),
        "{}",
        stderr(&o)
    );
}

/// A detection ladder with `stop_at_first` flies no magnitude above the smallest detected, says
/// so, and the report names the smallest detected.
#[test]
fn a_detection_ladder_stops_at_its_smallest_detected_magnitude() {
    let dir = tmp("sweep-detect");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let grid = dir.join("grid.toml");
    let (cells, report) = (dir.join("cells"), dir.join("report.md"));
    std::fs::write(
        &grid,
        format!(
            r#"name = "detect"
suite = "measuring-ci"
flights = 6
out = "{}"
report = "{}"
methods = ["depth255", "constant", "depth255:noise=2"]
reference = "depth255"
[[detection]]
error = "blindness"
methods = ["constant", "depth255:noise=2"]
stop_at_first = true
"#,
            cells.display(),
            report.display()
        ),
    )
    .unwrap();
    let o = simrun(&["sweep", grid.to_str().unwrap(), "--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(
            "cell 3/3: default / depth255:noise=2 not flown: the smaller magnitude `constant` is detected (stop_at_first)"
        ) && stderr(&o).contains("2 cells flown"),
        "{}",
        stderr(&o)
    );
    assert!(cells.join("default/constant.json").exists());
    assert!(!cells.join("default/depth255_noise_2.json").exists());
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(md.contains("| blindness * | **`constant`** |"), "{md}");
    assert!(
        md.contains("| blindness | `depth255:noise=2` | - |"),
        "{md}"
    );
}

#[test]
fn a_model_is_gated_against_a_result_file_under_its_protocol() {
    let base = tmp("against/base.json");
    let o = simrun(&[
        "--map",
        "all",
        "--suite",
        "ci",
        "--flights",
        "6",
        "--method",
        "depth255",
        "--planner",
        "clearance",
        "--depth-units",
        "metric",
        "--altitude-mode",
        "hold",
        "--out",
        base.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = base.to_str().unwrap();
    // The same method passes: the same flights, the same outcomes.
    let o = simrun(&["gate", "--method", "depth255", "--against", b, "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("gate passed") && out.contains("(all maps)"),
        "{out}"
    );
    // A constant image (no obstacle ever seen) fails more on the same 24 flights.
    let o = simrun(&["gate", "--method", "constant", "--against", b, "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(out.contains("FAIL constant against depth255"), "{out}");
    // A relative-only method is refused under the file's metric protocol, before any flight.
    let o = simrun(&["gate", "--method", "depth255-rel", "--against", b, "-q"]);
    assert!(
        !o.status.success() && stderr(&o).contains("metric"),
        "{}",
        stderr(&o)
    );
    let o = simrun(&["gate", "--against", b, "-q"]);
    assert!(
        !o.status.success() && stderr(&o).contains("--method"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_measuring_suite_alone_selects_the_protocol_the_study_confirmed() {
    let a = tmp("measuring/suite.json");
    let b = tmp("measuring/flags.json");
    let o = simrun(&[
        "--map",
        "neighborhood",
        "--suite",
        "measuring-ci",
        "--flights",
        "3",
        "--out",
        a.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The confirmation's cells: the ci suite with the chosen design's overrides.
    let o = simrun(&[
        "--map",
        "neighborhood",
        "--suite",
        "ci",
        "--flights",
        "3",
        "--planner",
        "clearance",
        "--depth-units",
        "metric",
        "--altitude-mode",
        "ceiling",
        "--cruise-speed",
        "3",
        "--out",
        b.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (va, vb) = (json(&a), json(&b));
    assert_eq!(va["settings"], vb["settings"]);
    assert_eq!(va["runs"][0]["flights"], vb["runs"][0]["flights"]);
    assert_eq!(va["settings"]["planner"]["rule"]["rule"], "clearance");
    let v = json(&a);
    assert_eq!(
        (
            v["suite"]["cruise_speed"].as_f64(),
            v["suite"]["altitude_mode"].as_str()
        ),
        (Some(3.0), Some("ceiling"))
    );
    // The paper-route suite: the paper's seed and 400 flights per map.
    let p = repo("scenarios/measuring.toml");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(
        text.contains("seed = 2023") && text.contains("flights = 400"),
        "{text}"
    );
}

#[test]
fn power_gives_the_generic_table_and_a_paired_files_power() {
    // The generic table: with no churn, 600 paired flights catch 1.15 points with 80 % power (five
    // new failures and none fixed give p = 1/32 < 0.05).
    let o = simrun(&["power", "--flights", "600", "--churn", "0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(out.contains("| 600 | 0.0 | 1.15 |"), "{out}");
    // Two paired files: the ideal camera and a constant image on the same 8 Blocks flights.
    let (a, b) = (tmp("power/a.json"), tmp("power/b.json"));
    for (method, out) in [("depth255", &a), ("constant", &b)] {
        let o = simrun(&[
            "--map",
            "blocks",
            "--suite",
            "measuring-ci",
            "--flights",
            "8",
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
            "-q",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (ra, rb) = (json(&a), json(&b));
    let failed = |v: &serde_json::Value| -> Vec<bool> {
        v["runs"][0]["flights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["outcome"] != "reached")
            .collect()
    };
    let (fa, fb) = (failed(&ra), failed(&rb));
    let only = |x: &[bool], y: &[bool], n: usize| (0..n).filter(|&i| x[i] && !y[i]).count();
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    let o = simrun(&[
        "power",
        "--reference",
        a_s,
        "--new",
        b_s,
        "--flights",
        "4,8,16",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    for n in [4, 8] {
        let want = format!("| {n} | {n} | ");
        let row = out.lines().find(|l| l.starts_with(&want)).expect(&out);
        let counts = format!("{} / {},", only(&fa, &fb, n), only(&fb, &fa, n));
        assert!(row.contains(&counts), "{row} lacks {counts}");
    }
    assert!(out.contains("(the files hold fewer)"), "{out}");
    // A map the files lack, and a bad count, are refused by name.
    let o = simrun(&["power", "--reference", a_s, "--new", b_s, "--maps", "city"]);
    assert!(
        !o.status.success() && stderr(&o).contains("map city"),
        "{}",
        stderr(&o)
    );
    let o = simrun(&["power", "--flights", "0"]);
    assert!(
        !o.status.success() && stderr(&o).contains("--flights"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn output_paths_and_thread_counts_are_checked_before_any_flight() {
    let dir = tmp("outpaths");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fly = |out: &Path, extra: &[&str]| {
        let mut a = vec![
            "--map",
            "blocks",
            "--flights",
            "1",
            "-q",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        simrun(&a)
    };
    // The run's own derived files cannot be the result file, nor can a directory: refused before
    // any flight, nothing written.
    for (out, needle) in [
        (dir.clone(), "is a directory"),
        (dir.join("r.jsonl"), "cannot be a .jsonl"),
        (dir.join("r.svg"), "cannot be a .svg"),
        (dir.join("r.png"), "cannot be a .png"),
    ] {
        let o = fly(&out, &[]);
        assert!(
            !o.status.success() && stderr(&o).contains(needle),
            "{}: {}",
            out.display(),
            stderr(&o)
        );
    }
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "nothing written"
    );
    // --resume onto another run's finished result is refused, and the result is kept; onto its
    // own run's, it is the same run again.
    let a = dir.join("a.json");
    assert!(fly(&a, &[]).status.success());
    let before = std::fs::read(&a).unwrap();
    let o = fly(&a, &["--method", "depth10", "--resume"]);
    assert!(
        !o.status.success() && stderr(&o).contains("another run (depth255 on blocks)"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read(&a).unwrap(),
        before,
        "the other run's result is kept"
    );
    let o = fly(&a, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Nor onto another shard's file.
    // (With one flight, shard 1/2 holds none: its file says so, and reads back; a table of it
    // says that it holds no flights rather than showing a 0.00 % cell.)
    let s = dir.join("s.json");
    assert!(fly(&s, &["--shard", "1/2"]).status.success());
    let o = simrun(&["table", s.to_str().unwrap()]);
    assert!(
        !o.status.success() && stderr(&o).contains("s.json: the file holds no flights"),
        "{}",
        stderr(&o)
    );
    let o = fly(&s, &["--shard", "0/2", "--resume"]);
    assert!(
        !o.status.success() && stderr(&o).contains("another run"),
        "{}",
        stderr(&o)
    );
    // Thread counts outside 1 to 1024.
    for t in ["0", "100000"] {
        let o = fly(&dir.join("t.json"), &["--threads", t]);
        assert!(
            !o.status.success() && stderr(&o).contains("give 1 to 1024 worker threads"),
            "{t}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn result_files_that_cannot_be_simruns_are_refused_by_every_reader() {
    let dir = tmp("badresults");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.json");
    let o = simrun(&[
        "--map",
        "blocks",
        "--suite",
        "ci",
        "--flights",
        "4",
        "--out",
        good.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&good);
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 7] = [
        (
            "dup",
            |v| v["runs"][0]["flights"][1]["index"] = 0.into(),
            "flight 0 appears twice",
        ),
        (
            "beyond",
            |v| v["runs"][0]["flights"][3]["index"] = 7.into(),
            "flight index 7 is not below",
        ),
        (
            "huge",
            |v| v["suite"]["flights"] = serde_json::json!(1_000_000_000_000u64),
            "suite.flights 1000000000000 is outside",
        ),
        (
            "shardcount",
            |v| v["shard"] = serde_json::json!({"index": 0, "count": u64::MAX, "maps": ["blocks"]}),
            "shard.count",
        ),
        (
            "othershard",
            |v| v["shard"] = serde_json::json!({"index": 1, "count": 2, "maps": ["blocks"]}),
            "is not of shard 1/2",
        ),
        (
            "empty",
            |v| v["runs"][0]["flights"] = serde_json::json!([]),
            "has no flights",
        ),
        (
            "summary",
            |v| {
                let n = v["runs"][0]["summary"]["reached"].as_u64().unwrap();
                v["runs"][0]["summary"]["reached"] = (n + 1).into();
            },
            "stored summary",
        ),
    ];
    let g = good.to_str().unwrap();
    for (name, edit, needle) in cases {
        let mut bad = v.clone();
        edit(&mut bad);
        let path = dir.join(format!("{name}.json"));
        std::fs::write(&path, serde_json::to_string(&bad).unwrap()).unwrap();
        let p = path.to_str().unwrap();
        for args in [
            vec!["table", p],
            vec!["compare", g, p],
            vec!["rerun", p],
            vec!["merge", p, "--out", "/dev/null"],
            vec!["gate", "--method", "depth255", "--against", p, "-q"],
        ] {
            let o = simrun(&args);
            let e = stderr(&o);
            assert!(
                !o.status.success() && e.contains(&format!("{name}.json")) && e.contains(needle),
                "{args:?}: {e}"
            );
        }
    }
}

#[test]
fn a_markdown_table_never_replaces_the_result_files_it_reads() {
    let dir = tmp("mdout");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let r = dir.join("r.json");
    let o = simrun(&[
        "--map",
        "blocks",
        "--flights",
        "1",
        "--out",
        r.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(&r).unwrap();
    let rs = r.to_str().unwrap();
    let o = simrun(&["table", rs, "--markdown", rs]);
    assert!(
        !o.status.success() && stderr(&o).contains("is the input"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(&r).unwrap(), before, "the result is kept");
    // A Markdown path of its own is written, with the plot beside it.
    let md = dir.join("r.md");
    let o = simrun(&["table", rs, "--markdown", md.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(md.exists() && dir.join("r.svg").exists());
}

/// Issue 50: `simrun train --encoding log` trains on log-depth targets and says so in the weights
/// file's header; the run cannot be resumed under another encoding; the weights' estimates decode
/// to metres in the log encoding's range through `simrun estimate`, `eval` and `openloop`, whose
/// report has the error-by-distance profile.
#[test]
fn training_with_the_log_encoding_writes_log_weights_that_decode_to_metres() {
    let root = tmp("log-encoding");
    let _ = std::fs::remove_dir_all(&root);
    let data = root.join("data");
    let d = data.to_str().unwrap();
    let o = simrun(&[
        "dataset",
        "--train",
        "4",
        "--val",
        "2",
        "--test",
        "2",
        "--max-per-flight",
        "2",
        "-q",
        "--out",
        d,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let run = root.join("run");
    let weights = root.join("log.bin");
    let train = |encoding: &str, more: &[&str]| {
        let mut a = vec![
            "train",
            "--model",
            "pix2pix",
            "--data",
            d,
            "--out",
            run.to_str().unwrap(),
            "--weights",
            weights.to_str().unwrap(),
            "--size",
            "32",
            "--ngf",
            "4",
            "--batch",
            "2",
            "--val-limit",
            "2",
            "--encoding",
            encoding,
            "-q",
        ];
        a.extend_from_slice(more);
        simrun(&a)
    };
    let o = train("log", &["--epochs", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        out.contains("(-, 32x32, ngf 4, log targets) for 1 epochs"),
        "{out}"
    );
    // The header: the configuration's `encoding` is "log", in the weights and the checkpoint.
    let header = |path: &Path| -> serde_json::Value {
        let bytes = std::fs::read(path).unwrap();
        let n = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        serde_json::from_slice(&bytes[16..16 + n]).unwrap()
    };
    assert_eq!(header(&weights)["config"]["encoding"], "log");
    assert_eq!(
        header(&run.join("checkpoint.bin"))["config"]["encoding"],
        "log"
    );
    // Resuming under the linear encoding (the default, or named) is refused, naming the file and
    // both encodings, before any sample is loaded; under log it goes on.
    for asked in ["linear", "log"] {
        let o = train(asked, &["--epochs", "2", "--resume"]);
        if asked == "log" {
            assert!(o.status.success(), "{}", stderr(&o));
            continue;
        }
        let e = stderr(&o);
        assert!(!o.status.success(), "{e}");
        assert!(
            e.contains("checkpoint.bin") && e.contains("--encoding log, not linear"),
            "{e}"
        );
    }
    let o = train("cubic", &["--epochs", "2"]);
    assert!(
        !o.status.success() && stderr(&o).contains("linear or log"),
        "{}",
        stderr(&o)
    );
    // One frame pair through `simrun estimate`: the raw output (float32 .npy) is metres within
    // [0.5, 255].
    let frames = repo("crates/flow/tests/data");
    let stem = root.join("depth");
    let o = simrun(&[
        "estimate",
        "--method",
        "pix2pix",
        "--weights",
        weights.to_str().unwrap(),
        &format!("{frames}/affine256_camera_prev.png"),
        &format!("{frames}/affine256_camera_next.png"),
        "--out",
        stem.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let npy = std::fs::read(root.join("depth.npy")).unwrap();
    let n = u16::from_le_bytes([npy[8], npy[9]]) as usize;
    let depth: Vec<f32> = npy[10 + n..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    assert_eq!(depth.len(), 32 * 32);
    assert!(
        depth.iter().all(|v| (0.5..=255.0).contains(v)),
        "log metres out of range: {:?}",
        depth
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)))
    );
    // `eval` and `openloop` decode by the header: finite metrics, and openloop's RMSE is eval's.
    let o = simrun(&[
        "eval",
        "--weights",
        weights.to_str().unwrap(),
        "--data",
        d,
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let eval = String::from_utf8_lossy(&o.stdout).to_string();
    let line = eval.lines().find(|l| l.starts_with("pix2pix")).unwrap();
    let rmse: f64 = line
        .split_whitespace()
        .skip_while(|w| *w != "RMSE")
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(rmse.is_finite() && rmse > 0.0, "{line}");
    let ol = root.join("openloop.json");
    let md = root.join("openloop.md");
    let o = simrun(&[
        "openloop",
        "--data",
        d,
        "--estimators",
        "depth255",
        &format!("log=pix2pix@{}", weights.display()),
        "--out",
        ol.to_str().unwrap(),
        "--markdown",
        md.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = json(&ol);
    let summary = &rows[1]["summary"];
    let ours = summary["all"]["rmse"].as_f64().unwrap();
    assert!(
        (ours - rmse).abs() <= 1e-3 * rmse.max(1.0),
        "openloop {ours} vs eval {rmse}"
    );
    let bins = summary["by_distance"].as_array().unwrap();
    assert_eq!(bins.len(), 6);
    let pixels: u64 = bins.iter().map(|b| b["pixels"].as_u64().unwrap()).sum();
    assert_eq!(pixels, summary["all"]["pixels"].as_u64().unwrap());
    for b in bins {
        // A bin with pixels has numbers; one without has none (null), never 0 or NaN.
        assert_eq!(b["rmse"].is_null(), b["pixels"] == 0, "{b}");
        assert_eq!(b["abs_rel"].is_null(), b["pixels"] == 0, "{b}");
    }
    // The ideal camera has no error in any bin it has pixels in.
    for b in rows[0]["summary"]["by_distance"].as_array().unwrap() {
        assert!(b["rmse"].is_null() || b["rmse"] == 0.0, "{b}");
    }
    let table = std::fs::read_to_string(&md).unwrap();
    assert!(
        table.contains("Error by true depth") && table.contains("| AbsRel 50-255 m |"),
        "{table}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn openloop_metrics_of_the_ideal_camera_are_perfect_and_a_network_matches_eval() {
    // A tiny dataset (6 test samples); the ideal camera against itself, a noisy rung, and the
    // committed `ours` weights, whose RMSE through the methods' path must be `simrun eval`'s.
    let root = tmp("openloop");
    let _ = std::fs::remove_dir_all(&root);
    let data = root.join("data");
    let d = data.to_str().unwrap();
    let o = simrun(&[
        "dataset",
        "--train",
        "2",
        "--val",
        "2",
        "--test",
        "6",
        "--max-per-flight",
        "3",
        "-q",
        "--out",
        d,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = root.join("openloop.json");
    let weights = repo("results/models/ours.bin");
    let with_weights = format!("ours@{weights}");
    // `simrun openloop` on the dataset: the ideal camera, the noisy rung, then `more`.
    let openloop = |out: &Path, more: &[&str], extra: &[&str]| {
        let mut a = vec!["openloop", "--data", d, "--estimators"];
        a.extend_from_slice(&["depth255", "noisy=depth255:noise=2"]);
        a.extend_from_slice(more);
        a.extend_from_slice(&["--out", out.to_str().unwrap(), "-q"]);
        a.extend_from_slice(extra);
        simrun(&a)
    };
    let o = openloop(&out, &[&with_weights], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        table.contains("| ours@ours |") && table.contains("| noisy |"),
        "{table}"
    );
    let v = json(&out);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    let summary = |i: usize| &rows[i]["summary"];
    let f = |x: &serde_json::Value| x.as_f64().unwrap();
    // The ideal camera against itself: no error, every rule agrees on every frame.
    let ideal = summary(0);
    assert_eq!(ideal["samples"], 6);
    assert_eq!(rows[0]["scores"].as_array().unwrap().len(), 6);
    assert_eq!(f(&ideal["all"]["rmse"]), 0.0, "{ideal}");
    assert_eq!(f(&ideal["all"]["delta1"]), 1.0);
    assert_eq!(ideal["agree"], serde_json::json!([1.0, 1.0, 1.0]));
    assert_eq!(f(&ideal["section_error_m"]), 0.0);
    // Noise of sigma 2 (errors of x7.4): large depth and section errors.
    let noisy = summary(1);
    assert!(f(&noisy["all"]["rmse"]) > 1.0, "{noisy}");
    assert!(f(&noisy["all"]["delta1"]) < 0.5, "{noisy}");
    assert!(f(&noisy["section_error_m"]) > 0.5, "{noisy}");
    // The network through the methods' path gives `simrun eval`'s metrics on the same split.
    let o = simrun(&["eval", "--weights", &weights, "--data", d, "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let eval = String::from_utf8_lossy(&o.stdout).to_string();
    let line = eval.lines().find(|l| l.starts_with("ours")).unwrap();
    let rmse: f64 = line
        .split_whitespace()
        .skip_while(|w| *w != "RMSE")
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let ours = f(&summary(2)["all"]["rmse"]);
    assert!(
        (ours - rmse).abs() <= 1e-3 * rmse.max(1.0),
        "openloop {ours} vs eval {rmse}: {line}"
    );
    // The journal went once the file was written.
    let journal = root.join("openloop.json.jsonl");
    assert!(!journal.exists());
    // Interrupted at its third estimator (a missing weights file), a run keeps the first two in
    // its journal; resumed, it takes them from there (a journalled value altered by hand comes
    // through), unless the planner settings differ.
    let out2 = root.join("resumed.json");
    let journal = root.join("resumed.json.jsonl");
    let o = openloop(&out2, &["ours@/nonexistent/ours.bin"], &[]);
    assert!(!o.status.success() && stderr(&o).contains("/nonexistent/ours.bin does not exist"));
    assert_eq!(std::fs::read_to_string(&journal).unwrap_or_default(), "");
    let torn = root.join("torn.bin");
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&torn, &bytes[..bytes.len() / 2]).unwrap();
    let o = openloop(&out2, &[&format!("ours@{}", torn.display())], &[]);
    assert!(!o.status.success() && stderr(&o).contains("torn.bin"));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&journal)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    let mut altered = lines.clone();
    altered[1]["summary"]["section_error_m"] = serde_json::json!(123.0);
    let text: Vec<String> = altered.iter().map(|v| v.to_string()).collect();
    std::fs::write(&journal, text.join("\n") + "\n").unwrap();
    let o = openloop(&out2, &[&with_weights], &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&out2);
    assert_eq!(f(&v[1]["summary"]["section_error_m"]), 123.0);
    assert_eq!(v[2]["summary"], rows[2]["summary"]);
    assert!(!journal.exists());
    // A finished run (no journal) extended by two estimators, a ladder rung and an ONNX model
    // (any model passed on the command line joins the population), takes the others from its
    // file: the altered value comes through again, the new rows are computed, and the file keeps
    // the order given.
    let mono = format!("mono=onnx:{}", repo("tests/onnx/mono_unet.onnx"));
    let o = openloop(
        &out2,
        &[&with_weights, "half=depth255:noise=0.5", &mono],
        &["--resume"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&out2);
    assert_eq!(v.as_array().unwrap().len(), 5);
    assert_eq!(f(&v[1]["summary"]["section_error_m"]), 123.0);
    assert_eq!(v[2]["summary"], rows[2]["summary"]);
    for (i, label) in [(3, "half"), (4, "mono")] {
        assert_eq!(v[i]["estimator"]["label"], label);
        assert_eq!(v[i]["summary"]["samples"], 6);
        let rmse = f(&v[i]["summary"]["all"]["rmse"]);
        assert!(rmse.is_finite() && rmse > 0.0, "{label}: {rmse}");
    }
    assert!(!journal.exists());
    std::fs::write(&journal, text.join("\n") + "\n").unwrap();
    let o = openloop(
        &out2,
        &[&with_weights],
        &["--resume", "--cruise-speed", "4"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(f(&json(&out2)[1]["summary"]["section_error_m"]), 123.0);
    std::fs::remove_dir_all(&root).unwrap();
}

/// Issue 37: a batched run (`--batch B`, flights in lockstep, one batch of estimates a tick) gives
/// the unbatched run's result file apart from `perf`, at any batch and thread count, for a built-in
/// learned network and for an ONNX model with a dynamic batch dimension; `perf` says how full the
/// batches were. (The Python callable's test is in python/tests/test_batch.py.)
#[test]
fn batched_runs_give_the_unbatched_flights_at_any_batch_and_thread_count() {
    let onnx = format!(
        "onnx:{}",
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/onnx/mono_unet_batch.onnx")
            .display()
    );
    // The ci suite with short routes (15-30 m), so that the fourteen runs stay short.
    let suite = tmp("batch-suite.toml");
    let ci = std::fs::read_to_string(repo("scenarios/ci.toml")).unwrap();
    std::fs::write(
        &suite,
        ci.replace("distance = [40.0, 150.0]", "distance = [15.0, 30.0]")
            .replace("name = \"ci\"", "name = \"ci-short\""),
    )
    .unwrap();
    let suite = suite.to_str().unwrap();
    // The network is the slow one: 3 flights (batches of 1 and 3); the ONNX model 6, so that a
    // batch of 3 refills its slots from the flights left.
    for (method, flights) in [("pix2pix", "3"), (onnx.as_str(), "6")] {
        let run = |extra: &[&str], name: &str| {
            let out = tmp(&format!("batch-{}-{name}.json", method.len()));
            let mut args = vec![
                "--map",
                "coastline",
                "--suite",
                suite,
                "--method",
                method,
                "--flights",
                flights,
                "--latency-ms",
                "10",
                "-q",
                "--out",
                out.to_str().unwrap(),
            ];
            args.extend_from_slice(extra);
            let o = simrun(&args);
            assert!(o.status.success(), "{method} {extra:?}: {}", stderr(&o));
            json(&out)
        };
        let plain = run(&["--threads", "1"], "plain");
        assert!(plain["runs"][0]["perf"].get("batch").is_none());
        for b in ["1", "3", "16"] {
            for t in ["1", "2"] {
                let r = run(&["--batch", b, "--threads", t], &format!("{b}-{t}"));
                let perf = &r["runs"][0]["perf"];
                assert_eq!(perf["batch"].as_u64().unwrap().to_string(), b);
                let mean = perf["mean_batch"].as_f64().unwrap();
                let most = b.parse::<f64>().unwrap().min(flights.parse().unwrap());
                assert!(mean >= 1.0 && mean <= most, "{mean}");
                assert_eq!(
                    without_perf(r),
                    without_perf(plain.clone()),
                    "{method} at batch {b}, {t} threads"
                );
            }
        }
    }
    // A method with nothing to batch is refused, naming the ones that batch.
    let o = simrun(&["--map", "coastline", "--flights", "1", "--batch", "4", "-q"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("does not run batched") && stderr(&o).contains("onnx:MODEL.onnx"),
        "{}",
        stderr(&o)
    );
}

/// `simrun nets-report` reads real cells: a tiny stand-in for issue 50's grids (stage labels on
/// cheap methods, 2 flights per map), the stages paired with each other and the final weights'
/// verdict written from the flown files; a stage not flown reads so.
#[test]
fn the_nets_report_pairs_the_flown_stages() {
    let dir = tmp("nets-report");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("training")).unwrap();
    let cells = dir.join("cells");
    let grid = |name: &str, methods: &str| {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(
            &path,
            format!(
                "name = \"{name}\"\nsuite = \"ci\"\nflights = 2\nout = \"{}\"\nreport = \"{}\"\nmethods = [{methods}]\nreference = \"depth255\"\nalso_against = [\"ours\"]\n[ladder]\nsigmas = [0.0, 0.5]\nmethods = [\"depth255\", \"depth255:noise=0.5\"]\n",
                cells.display(),
                dir.join(format!("{name}.md")).display()
            ),
        )
        .unwrap();
        path
    };
    let rounds = grid(
        "rounds",
        "\"depth255\", \"ours=constant\", \"arm-A=straight\", \"arm-B=depth255:noise=1\", \"depth255:noise=0.5\"",
    );
    let fin = grid(
        "final",
        "\"depth255\", \"ours=constant\", \"ours-final=depth255:noise=1\", \"depth255:noise=0.5\"",
    );
    for g in [&rounds, &fin] {
        let o = simrun(&["sweep", g.to_str().unwrap(), "-q"]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let out = dir.join("flying-nets.md");
    let o = simrun(&[
        "nets-report",
        "--grid",
        rounds.to_str().unwrap(),
        "--final-grid",
        fin.to_str().unwrap(),
        "--training",
        dir.join("training").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(&out).unwrap();
    // Pooled failures straight from the cells, and each arm paired with `ours`.
    let failed = |file: &str| -> usize {
        let v = json(&cells.join("default").join(file));
        v["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                (r["summary"]["flights"].as_u64().unwrap()
                    - r["summary"]["reached"].as_u64().unwrap()) as usize
            })
            .sum()
    };
    let row = md
        .lines()
        .find(|l| l.starts_with("| `arm-A` |"))
        .unwrap_or_else(|| panic!("{md}"));
    assert!(row.contains("| 8 |"), "{row}");
    assert!(
        row.contains(&format!(
            "{:.1} [",
            100.0 * failed("arm-A.json") as f64 / 8.0
        )),
        "{row}"
    );
    assert!(
        md.contains("| `arm-C` | max-sum | log | not flown |"),
        "{md}"
    );
    // H1's first test pairs arm-B with arm-A; H1's second waits for arm-C and arm-D.
    assert!(
        md.lines().any(
            |l| l.starts_with("- H1, data: `arm-B` fails less than `arm-A` (")
                && (l.contains("**holds**") || l.contains("**does not hold**"))
        ),
        "{md}"
    );
    assert!(
        md.contains("`arm-D` fails less than `arm-C` (waits for its cells)"),
        "{md}"
    );
    // The final weights: 8 flights, with today's `ours` on the same flights.
    assert!(md.contains("- `ours-final`: 8 flights"), "{md}");
    assert!(
        md.contains("- today's `ours` on the same flights: failure %"),
        "{md}"
    );
    assert!(
        dir.join("flying-nets.svg").exists(),
        "the figure is drawn once a stage is flown"
    );
}
