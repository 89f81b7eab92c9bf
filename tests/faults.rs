//! End-to-end: faults a cluster and a tired user produce (issue 52): two writers on one run, a lock
//! left by a killed process, output stems that are directories, a shard that holds no flights.

mod common;

use common::{journal_lines, json, simrun, stderr, tmp, without_perf};

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// A result file without `perf` (wall times differ from run to run).
fn flights_of(path: &Path) -> serde_json::Value {
    without_perf(json(path))
}

/// A small run: 40 flights of the ideal camera over coastline on one thread (a few seconds).
fn run_args(out: &Path, more: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "--map",
        "coastline",
        "--method",
        "depth255",
        "--flights",
        "40",
        "--threads",
        "1",
        "-q",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.push(out.to_str().unwrap().into());
    a.extend(more.iter().map(|s| s.to_string()));
    a
}

fn spawn_run(out: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(run_args(out, &[]))
        .spawn()
        .unwrap()
}

/// Wait until the journal beside `out` has `lines` lines (its header and flights).
fn wait_for_journal(out: &Path, lines: usize) {
    let journal = out.with_extension("jsonl");
    let t0 = Instant::now();
    while journal_lines(&journal) < lines && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(journal_lines(&journal) >= lines, "the run never journalled");
}

/// The run flown without interruption, once for all tests.
fn uninterrupted() -> PathBuf {
    static ONCE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one = ONCE.lock().unwrap_or_else(|p| p.into_inner());
    let full = tmp("uninterrupted.json");
    if !full.exists() {
        let o = simrun(
            &run_args(&full, &[])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    full
}

#[test]
fn a_second_writer_on_a_run_is_refused_and_the_first_finishes_as_if_alone() {
    let full = uninterrupted();
    let out = tmp("two-writers.json");
    let lock = tmp("two-writers.jsonl.lock");
    let mut first = spawn_run(&out);
    // The lock is taken before the journal is made: once it has a flight, the run holds it.
    wait_for_journal(&out, 2);
    assert!(lock.exists());
    for more in [&["--resume"][..], &[]] {
        let t0 = Instant::now();
        let o = simrun(
            &run_args(&out, more)
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{more:?}: {e}");
        assert!(
            e.contains("two-writers.jsonl is being written by another process (pid ")
                && e.contains(&format!("pid {}@", first.id()))
                && e.contains("one writer at a time"),
            "{more:?}: {e}"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "refused at once, before any flight"
        );
    }
    // The refusals came while the first run was flying, and it finishes as if alone.
    assert!(
        first.try_wait().unwrap().is_none(),
        "the first run ended too soon for the test"
    );
    assert!(first.wait().unwrap().success());
    assert_eq!(flights_of(&out), flights_of(&full));
    assert!(!out.with_extension("jsonl").exists() && !lock.exists());
}

#[test]
fn a_lock_left_by_a_killed_run_is_no_obstacle_to_resume() {
    let full = uninterrupted();
    let out = tmp("killed.json");
    let lock = tmp("killed.jsonl.lock");
    let mut first = spawn_run(&out);
    wait_for_journal(&out, 4);
    first.kill().unwrap(); // SIGKILL: the lock file stays, the kernel lets go of the lock
    first.wait().unwrap();
    let left = std::fs::read_to_string(&lock).unwrap();
    assert!(left.starts_with(&format!("pid {}@", first.id())), "{left}");
    let o = simrun(
        &run_args(&out, &["--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(flights_of(&out), flights_of(&full));
    assert!(!out.with_extension("jsonl").exists() && !lock.exists());
}

/// Every file under `dir`, as paths relative to it.
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut v = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
            }
            v.push(p.strip_prefix(dir).unwrap().to_path_buf());
        }
    }
    v.sort();
    v
}

#[test]
fn an_output_stem_that_is_a_directory_is_an_error_naming_it() {
    let root = tmp("stems");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("d")).unwrap();
    let before = listing(&root);
    let in_root = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_simrun"))
            .args(args)
            .current_dir(&root)
            .output()
            .unwrap()
    };
    let estimate = |out: &str| {
        in_root(&[
            "estimate", "--method", "pix2pix", "prev.png", "rgb.png", "--out", out,
        ])
    };
    for (out, says) in [
        (
            "d/",
            "--out d/: is a directory; give a file stem inside it (e.g. d/depth)",
        ),
        (
            "d",
            "--out d: is a directory; give a file stem inside it (e.g. d/depth)",
        ),
        (
            ".",
            "--out .: is a directory; give a file stem inside it (e.g. ./depth)",
        ),
        (
            "new/",
            "--out new/: names a directory (it ends in a slash); give a file stem inside it (e.g. new/depth)",
        ),
    ] {
        let o = estimate(out);
        assert_eq!(o.status.code(), Some(1), "{out}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{out}: {}", stderr(&o));
    }
    // The other commands that derive file names from the path they are given.
    let shard = tmp("stems-shard.json");
    let shard = shard.to_str().unwrap();
    for (args, says) in [
        (
            vec!["table", shard, "--markdown", "d/"],
            "--markdown d/: is a directory; give the Markdown file's path inside it (e.g. d/table.md)",
        ),
        (
            vec!["merge", shard, "--out", "d/"],
            "--out d/: is a directory; give the merged result file's path inside it (e.g. d/run.json)",
        ),
        (
            vec!["--map", "blocks", "--flights", "1", "--out", "new/"],
            "output path new/ names a directory, not a file; give the result file's path (e.g. new/run.json)",
        ),
        (
            vec!["--map", "blocks", "--flights", "1", "--out", "d/"],
            "output path d/ is a directory; give the result file's path (e.g. d/run.json)",
        ),
    ] {
        let o = in_root(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
    // Nothing was written, inside the directory or beside it.
    assert_eq!(listing(&root), before);
}

#[test]
fn a_table_of_a_shard_that_holds_no_flights_says_so() {
    // Shard 3 of 4 of a run of 2 flights per map has none of them.
    let empty = tmp("empty-shard.json");
    let o = simrun(&[
        "--map",
        "blocks",
        "--flights",
        "2",
        "--shard",
        "3/4",
        "--out",
        empty.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = simrun(&["table", empty.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(o.stdout.is_empty(), "no table printed");
    assert!(
        stderr(&o).contains(&format!(
            "{}: the file holds no flights, so there is nothing to tabulate: it is shard 3 of 4 of a run of 2 flights per map, and none of them falls to this shard; tabulate the merged run (simrun merge) instead",
            empty.display()
        )),
        "{}",
        stderr(&o)
    );
}
