//! The experiment as a library: plan, execute with a journal, read the result back, fly it again.

use simrun_experiment::record::RecordOpts;
use simrun_experiment::results::read_results;
use simrun_experiment::run::{Plan, Progress, Silent, rerun};
use simrun_harness::{Settings, Suite};
use std::sync::Mutex;

#[derive(Default)]
struct Log(Mutex<Vec<String>>);

impl Progress for Log {
    fn start(&self, label: &str) {
        self.0.lock().unwrap().push(format!("start {label}"));
    }
    fn update(&self, done: usize, total: usize) {
        self.0.lock().unwrap().push(format!("{done}/{total}"));
    }
}

#[test]
fn a_plan_flies_writes_a_readable_result_and_reruns_identically() {
    let dir = std::env::temp_dir().join(format!("simrun-experiment-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run.json");
    let mut suite = Suite::paper();
    suite.flights = 3;
    let plan = Plan::new(
        suite,
        Settings::default(),
        ("depth255", None),
        &["coastline".to_string()],
        None,
        Some(2),
    )
    .unwrap();
    let log = Log::default();
    let file = plan
        .execute(Some(&out), false, &RecordOpts::default(), &log)
        .unwrap();
    assert_eq!(file.runs.len(), 1);
    assert_eq!(file.runs[0].flights.len(), 3);
    let seen = log.0.lock().unwrap().clone();
    assert_eq!(
        seen.first().map(String::as_str),
        Some("start coastline / depth255")
    );
    assert!(seen.iter().any(|s| s == "3/3"), "{seen:?}");
    // The journal is gone once the run is complete, and the file reads back as written.
    assert!(!out.with_extension("jsonl").exists());
    let back = read_results(&out).unwrap();
    assert_eq!(back.runs[0].flights, file.runs[0].flights);
    assert_eq!(back.fingerprint, plan.fingerprint());
    let again = rerun(&out, None, Some(1), None, &Silent).unwrap();
    assert_eq!(again.flights, 3);
    assert!(again.differences.is_empty());
    // An unknown method or map fails before any flight.
    let e = Plan::new(
        Suite::paper(),
        Settings::default(),
        ("lidar", None),
        &[],
        None,
        None,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("lidar"), "{e}");
    let e = Plan::new(
        Suite::paper(),
        Settings::default(),
        ("depth255", None),
        &["atlantis".to_string()],
        None,
        None,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("atlantis"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_result_that_would_not_read_back_is_not_written() {
    use simrun_experiment::results::write_result;
    let dir = std::env::temp_dir().join(format!("simrun-roundtrip-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run.json");
    let mut suite = Suite::paper();
    suite.flights = 1;
    let plan = Plan::new(
        suite,
        Settings::default(),
        ("depth255", None),
        &["coastline".to_string()],
        None,
        Some(1),
    )
    .unwrap();
    let good = plan
        .execute(Some(&out), false, &RecordOpts::default(), &Silent)
        .unwrap();
    let before = std::fs::read(&out).unwrap();
    for poison in [f64::NAN, f64::INFINITY] {
        let mut bad = good.clone();
        bad.runs[0].flights[0].time = poison;
        let e = write_result(&out, &bad).unwrap_err().to_string();
        assert!(
            e.contains("refusing to write") && e.contains("run.json"),
            "{e}"
        );
        // The result already there is untouched.
        assert_eq!(std::fs::read(&out).unwrap(), before);
    }
    write_result(&out, &good).unwrap();
    assert_eq!(read_results(&out).unwrap(), good);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_is_restamped_only_when_its_flights_are_shown_unchanged() {
    use simrun_experiment::restamp::{Cache, Restamped, after_rerun, definition, restamp};
    let dir = std::env::temp_dir().join(format!("simrun-restamp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run.json");
    let mut suite = Suite::paper();
    suite.flights = 3;
    let plan = Plan::new(
        suite,
        Settings::default(),
        ("depth255", None),
        &["blocks".to_string(), "coastline".to_string()],
        None,
        Some(2),
    )
    .unwrap();
    plan.execute(Some(&out), false, &RecordOpts::default(), &Silent)
        .unwrap();
    let current = plan.fingerprint();
    let mut cache = Cache::default();
    let proof = definition(&out, None, &mut cache).unwrap();
    assert_eq!(proof.flights, 6);
    assert_eq!((&proof.recorded, &proof.binary), (&current, &current));
    // Computed again without the cache, the digest is the same: it is a function of the code.
    assert_eq!(
        definition(&out, None, &mut Cache::default()).unwrap(),
        proof
    );
    assert_eq!(
        restamp(&out, &proof, None, &mut cache).unwrap(),
        Restamped::AlreadyCurrent
    );
    // As if an older simulator had flown the file: its fingerprint differs from this binary's.
    let old = format!("0123456789abcdef-{}", current.split('-').nth(1).unwrap());
    let stamp = |fp: &str| {
        let mut f = read_results(&out).unwrap();
        f.fingerprint = fp.into();
        simrun_experiment::results::write_result(&out, &f).unwrap();
    };
    stamp(&old);
    let older = simrun_experiment::restamp::Definition {
        binary: old.clone(),
        recorded: old.clone(),
        ..proof.clone()
    };
    // A proof from a binary the file does not name is refused, and so is another digest; the file
    // keeps its fingerprint.
    let e = restamp(&out, &proof, None, &mut cache).unwrap_err();
    assert!(e.to_string().contains("was flown with"), "{e}");
    let other = simrun_experiment::restamp::Definition {
        digest: "ffffffffffffffff".into(),
        ..older.clone()
    };
    let e = restamp(&out, &other, None, &mut cache).unwrap_err();
    assert!(e.to_string().contains("defined differently"), "{e}");
    assert_eq!(read_results(&out).unwrap().fingerprint, old);
    assert_eq!(
        restamp(&out, &older, None, &mut cache).unwrap(),
        Restamped::Changed {
            from: old.clone(),
            to: current.clone()
        }
    );
    let back = read_results(&out).unwrap();
    assert_eq!(back.fingerprint, current);
    // Flying every flight again is the other way.
    stamp(&old);
    let again = rerun(&out, None, Some(1), None, &Silent).unwrap();
    assert!(matches!(
        after_rerun(&out, &again).unwrap(),
        Restamped::Changed { .. }
    ));
    assert_eq!(read_results(&out).unwrap().runs, back.runs);
    // Not when only some of the flights were flown.
    stamp(&old);
    let part = rerun(&out, Some("blocks"), Some(1), None, &Silent).unwrap();
    assert!(after_rerun(&out, &part).is_err());
    assert_eq!(read_results(&out).unwrap().fingerprint, old);
    let _ = std::fs::remove_dir_all(&dir);
}
