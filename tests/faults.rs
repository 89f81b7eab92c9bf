//! End-to-end: faults a cluster and a tired user produce (issue 52): two writers on one run, a lock
//! left by a killed process, output stems that are directories, a shard that holds no flights, and
//! Ctrl-C or SIGTERM (a run, a dataset) sent from the test.

mod common;

use common::{journal_lines, json, simrun, stderr, tmp, without_perf};

use std::io::BufRead;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A result file without `perf` (wall times differ from run to run).
fn flights_of(path: &Path) -> serde_json::Value {
    without_perf(json(path))
}

/// `fixed`, then `--out OUT`, then `more`, as owned arguments.
fn with_out(fixed: &[&str], out: &Path, more: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = fixed.iter().map(|s| s.to_string()).collect();
    a.push("--out".into());
    a.push(out.to_str().unwrap().into());
    a.extend(more.iter().map(|s| s.to_string()));
    a
}

/// A small run: 40 flights of the ideal camera over coastline on one thread (a few seconds).
fn run_args(out: &Path, more: &[&str]) -> Vec<String> {
    let fixed = [
        "--map",
        "coastline",
        "--method",
        "depth255",
        "--flights",
        "40",
        "--threads",
        "1",
        "-q",
    ];
    with_out(&fixed, out, more)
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

/// Send `signal` (`INT`, `TERM`) to a child process, as Ctrl-C or Slurm would.
fn signal(child: &Child, signal: &str) {
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success(), "kill -{signal} failed");
}

/// The number `N` of the stop line's `N of M <unit> kept`.
fn kept_count(stderr: &str, unit: &str) -> usize {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("simrun: stopped"))
        .unwrap_or_else(|| panic!("no stop line: {stderr}"));
    let (before, _) = line
        .split_once(&format!(" {unit} kept in "))
        .unwrap_or_else(|| panic!("{line}"));
    let words: Vec<&str> = before.split(' ').collect();
    assert_eq!(words[words.len() - 2], "of", "{line}");
    words[words.len() - 3].parse().unwrap()
}

#[test]
fn ctrl_c_lets_the_flights_in_the_air_finish_says_what_is_kept_and_resume_completes_the_run() {
    let full = uninterrupted();
    let out = tmp("interrupted.json");
    let journal = out.with_extension("jsonl");
    let child = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(run_args(&out, &[]))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_journal(&out, 2);
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(
        o.status.signal(),
        None,
        "it exits, not killed by the signal: {e}"
    );
    assert_eq!(o.status.code(), Some(130), "{e}");
    // One line: how many flights are kept, where, and the command that goes on.
    let kept = kept_count(&e, "flights");
    assert!(
        e.contains(&format!(
            "simrun: stopped by SIGINT: {kept} of 40 flights kept in {}; to go on: simrun ",
            journal.display()
        )) && e.trim_end().ends_with(" --resume"),
        "{e}"
    );
    // The journal holds exactly those flights, fewer than the run's; no result file was written.
    assert!((1..40).contains(&kept), "{e}");
    assert_eq!(journal_lines(&journal), kept + 1, "{e}");
    assert!(!out.exists(), "no result file for an interrupted map");
    let o = simrun(
        &run_args(&out, &["--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(flights_of(&out), flights_of(&full));
    assert!(!journal.exists());
}

#[test]
fn a_second_sigterm_ends_a_run_at_once_keeping_the_journalled_flights() {
    // Two long flights (the physics at 20 kHz): the second is in the air when both signals come.
    let out = tmp("terminated.json");
    let journal = out.with_extension("jsonl");
    let args = |more: &[&str]| {
        let mut a = vec![
            "--map",
            "coastline",
            "--method",
            "depth255",
            "--flights",
            "2",
            "--threads",
            "1",
            "--physics-hz",
            "20000",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(more);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(args(&[]))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_journal(&out, 2);
    signal(&child, "TERM");
    // The first is taken (it says so) before the second is sent.
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    while !seen.contains("SIGTERM: stopping") {
        let mut l = String::new();
        assert!(err.read_line(&mut l).unwrap() > 0, "{seen}");
        seen.push_str(&l);
    }
    signal(&child, "TERM");
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    let status = child.wait().unwrap();
    let e = seen + &rest;
    assert_eq!(status.signal(), None, "{e}");
    assert_eq!(status.code(), Some(143), "{e}");
    assert!(
        e.contains(&format!(
            "stopped at once by a second SIGTERM (the work in progress is lost): 1 of 2 flights kept in {}",
            journal.display()
        )) && e.trim_end().ends_with(" --resume"),
        "{e}"
    );
    assert_eq!(journal_lines(&journal), 2, "the header and flight 0");
    let o = simrun(
        &args(&["--resume", "-q"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        json(&out)["runs"][0]["flights"].as_array().unwrap().len(),
        2
    );
    assert!(!journal.exists());
}

/// Every file under `dir` and its bytes.
fn tree(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    listing(dir)
        .into_iter()
        .filter(|p| dir.join(p).is_file())
        .map(|p| {
            let bytes = std::fs::read(dir.join(&p)).unwrap();
            (p, bytes)
        })
        .collect()
}

#[test]
fn sigterm_ends_a_dataset_after_its_batch_and_resume_ends_with_the_same_bytes() {
    let root = tmp("dataset-term");
    let _ = std::fs::remove_dir_all(&root);
    let (whole, part) = (root.join("whole"), root.join("part"));
    // Flights of 8 s (4 samples 20 ticks apart), a batch of 1 to 4 of them at a time on one thread.
    let args = |out: &Path, more: &[&str]| {
        let fixed = [
            "dataset",
            "--train",
            "24",
            "--val",
            "4",
            "--test",
            "4",
            "--max-per-flight",
            "4",
            "--every",
            "20",
            "--threads",
            "1",
            "-q",
        ];
        with_out(&fixed, out, more)
    };
    let o = simrun(
        &args(&whole, &[])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let child = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(args(&part, &[]))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once a batch is committed.
    let manifest = part.join("manifest.json");
    let committed = || {
        std::fs::read_to_string(&manifest)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|m| m["samples"].as_array().is_some_and(|s| !s.is_empty()))
    };
    let t0 = Instant::now();
    while !committed() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(2));
    }
    signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.signal(), None, "{e}");
    assert_eq!(o.status.code(), Some(143), "{e}");
    let kept = kept_count(&e, "samples");
    assert!(
        e.contains(&format!(
            "simrun: stopped by SIGTERM: {kept} of 32 samples kept in {}; to go on: simrun dataset ",
            part.display()
        )) && e.trim_end().ends_with(" --resume"),
        "{e}"
    );
    let m = json(&manifest);
    assert_eq!(m["complete"], false);
    assert_eq!(m["samples"].as_array().unwrap().len(), kept);
    assert!((1..32).contains(&kept), "{e}");
    let o = simrun(
        &args(&part, &["--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(tree(&whole) == tree(&part), "the resumed dataset differs");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn ctrl_c_stops_training_at_a_batch_and_resume_trains_to_the_same_epoch() {
    let root = tmp("train-int");
    let _ = std::fs::remove_dir_all(&root);
    let data = root.join("data");
    let o = simrun(&[
        "dataset",
        "--train",
        "16",
        "--val",
        "4",
        "--test",
        "4",
        "--max-per-flight",
        "1",
        "-q",
        "--out",
        data.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // One epoch of 16 steps (batch 1) at 64x64: long enough to be stopped in the middle.
    let args = |out: &Path, more: &[&str]| {
        let fixed = [
            "train",
            "--model",
            "ours",
            "--data",
            data.to_str().unwrap(),
            "--size",
            "64",
            "--ngf",
            "8",
            "--batch",
            "1",
            "--feature-epochs",
            "1",
            "--val-limit",
            "4",
            "--epochs",
            "1",
        ];
        with_out(&fixed, out, more)
    };
    let (whole, part) = (root.join("whole"), root.join("part"));
    let o = simrun(
        &args(&whole, &["-q"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // A progress line per step; Ctrl-C once the second step is taken.
    let mut child = Command::new(env!("CARGO_BIN_EXE_simrun"))
        .args(args(&part, &[]))
        .env("SIMRUN_PROGRESS_SECS", "0")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    while !seen.contains("epoch 1/1: 2/16 steps") {
        let mut l = String::new();
        assert!(err.read_line(&mut l).unwrap() > 0, "{seen}");
        seen.push_str(&l);
    }
    signal(&child, "INT");
    std::io::Read::read_to_string(&mut err, &mut seen).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{seen}");
    let checkpoint = part.join("checkpoint.bin");
    assert!(
        seen.contains("simrun: stopped by SIGINT: 0 of 1 epochs and ")
            && seen.contains(&format!(
                " of the 16 batches of epoch 1 kept in {}; to go on: simrun train ",
                checkpoint.display()
            ))
            && seen.trim_end().ends_with(" --resume"),
        "{seen}"
    );
    assert!(checkpoint.exists() && !part.join("weights.bin").exists());
    let o = simrun(
        &args(&part, &["--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("in epoch 1, after "), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("for 1 epochs, 16 steps"));
    // The epoch's losses and validation metrics are the uninterrupted run's (its time is not).
    let log = |dir: &Path| {
        let mut v = json(&dir.join("log.jsonl"));
        v.as_object_mut().unwrap().remove("epoch_s");
        v
    };
    assert_eq!(log(&part), log(&whole));
    std::fs::remove_dir_all(&root).unwrap();
}
