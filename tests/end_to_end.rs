//! End-to-end: the `simrun` binary on small suites.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn simrun(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(args)
        .output()
        .expect("run simrun")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("simrun-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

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
            vec!["--method", "ours", "--flights", "1"],
            "not available yet",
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
