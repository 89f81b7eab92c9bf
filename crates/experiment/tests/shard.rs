//! Shards: a run split into shards and merged is the unsharded run, and every way a set of shard
//! files can be wrong is a clear error naming the files or flights.

use simrun_experiment::record::RecordOpts;
use simrun_experiment::results::write_json;
use simrun_experiment::run::{Plan, Silent};
use simrun_experiment::shard::{MergeError, gaps, merge, merge_files, parse_spec};
use simrun_harness::{Perf, ResultFile, Settings, Suite};
use std::path::PathBuf;

fn plan(method: &str, flights: usize, seed: u64) -> Plan {
    let mut suite = Suite::paper();
    suite.flights = flights;
    suite.seed = seed;
    Plan::new(
        suite,
        Settings::default(),
        (method, None),
        &["coastline".to_string(), "blocks".to_string()],
        None,
        Some(2),
    )
    .unwrap()
}

fn without_perf(mut f: ResultFile) -> ResultFile {
    for r in &mut f.runs {
        r.perf = Perf::default();
    }
    f
}

fn fly_shards(base: fn() -> Plan, n: usize) -> Vec<(PathBuf, ResultFile)> {
    (0..n)
        .map(|k| {
            let p = base().sharded(k, n).unwrap();
            let f = p
                .execute(None, false, &RecordOpts::default(), &Silent)
                .unwrap();
            (PathBuf::from(format!("shard-{k}-of-{n}.json")), f)
        })
        .collect()
}

fn nine() -> Plan {
    plan("depth255", 9, 2023)
}

#[test]
fn merged_shards_are_the_unsharded_run_for_1_2_3_and_7_shards() {
    let whole = nine()
        .execute(None, false, &RecordOpts::default(), &Silent)
        .unwrap();
    assert_eq!(whole.runs.len(), 2);
    for n in [1, 2, 3, 7] {
        let shards = fly_shards(nine, n);
        // Each shard holds its own flights only: i % n == k.
        for (k, (_, f)) in shards.iter().enumerate() {
            let s = f.shard.as_ref().unwrap();
            assert_eq!((s.index, s.count), (k, n));
            for r in &f.runs {
                assert!(r.flights.iter().all(|x| x.index % n == k));
            }
        }
        let merged = merge_files(shards.clone()).unwrap();
        assert!(merged.shard.is_none());
        assert_eq!(
            without_perf(merged.clone()),
            without_perf(whole.clone()),
            "{n} shards"
        );
        // Perf is summed over the shards.
        let ticks: u64 = shards
            .iter()
            .map(|(_, f)| f.runs[0].perf.stages.ticks)
            .sum();
        assert_eq!(merged.runs[0].perf.stages.ticks, ticks);
        // The order of the files does not matter, and merging again gives the same bytes.
        let mut reversed = shards.clone();
        reversed.reverse();
        let again = merge_files(reversed).unwrap();
        assert_eq!(
            serde_json::to_string_pretty(&again).unwrap(),
            serde_json::to_string_pretty(&merged).unwrap()
        );
    }
}

#[test]
fn every_merge_error_names_what_is_wrong() {
    let dir = std::env::temp_dir().join(format!("simrun-shard-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let four = || plan("depth255", 6, 2023);
    let shards = fly_shards(four, 4);
    let paths: Vec<PathBuf> = shards
        .iter()
        .map(|(p, f)| {
            let path = dir.join(p);
            write_json(&path, f).unwrap();
            path
        })
        .collect();
    // Through files: the same as in memory.
    let merged = merge(&paths).unwrap();
    assert_eq!(merged, merge_files(shards.clone()).unwrap());

    // A missing shard: its index and the flights it held.
    let e = merge(&paths[..3]).unwrap_err();
    assert!(
        matches!(&e, MergeError::Missing { missing, .. } if missing == &[3]),
        "{e}"
    );
    assert!(e.to_string().contains("flights 3 of each map"), "{e}");
    // A duplicate.
    let e = merge(&[paths.clone(), vec![paths[1].clone()]].concat()).unwrap_err();
    assert!(matches!(&e, MergeError::Duplicate { index: 1, .. }), "{e}");
    assert!(e.to_string().contains("shard-1-of-4.json"), "{e}");
    // A shard of another run (another seed; another method).
    for (name, other) in [
        ("seed", plan("depth255", 6, 7).sharded(2, 4).unwrap()),
        ("method", plan("depth10", 6, 2023).sharded(2, 4).unwrap()),
    ] {
        let f = other
            .execute(None, false, &RecordOpts::default(), &Silent)
            .unwrap();
        let p = dir.join(format!("foreign-{name}.json"));
        write_json(&p, &f).unwrap();
        let set = vec![
            paths[0].clone(),
            paths[1].clone(),
            p.clone(),
            paths[3].clone(),
        ];
        let e = merge(&set).unwrap_err();
        assert!(matches!(&e, MergeError::Foreign { .. }), "{e}");
        assert!(e.to_string().contains(&p.display().to_string()), "{e}");
    }
    // A shard of another simulator fingerprint.
    let mut f = shards[2].1.clone();
    f.fingerprint = f
        .fingerprint
        .replacen(&f.fingerprint[..16], "0000000000000000", 1);
    let p = dir.join("old-build.json");
    write_json(&p, &f).unwrap();
    let e = merge(&[
        paths[0].clone(),
        paths[1].clone(),
        p.clone(),
        paths[3].clone(),
    ])
    .unwrap_err();
    assert!(matches!(&e, MergeError::OtherFingerprint { .. }), "{e}");
    assert!(e.to_string().contains("old-build.json"), "{e}");
    // A shard split another way (of 3, not 4).
    let three = fly_shards(four, 3);
    let p = dir.join("of-three.json");
    write_json(&p, &three[0].1).unwrap();
    let e = merge(&[
        p.clone(),
        paths[1].clone(),
        paths[2].clone(),
        paths[3].clone(),
    ])
    .unwrap_err();
    assert!(e.to_string().contains("of-three.json"), "{e}");
    // A shard whose index is not below its count (a hand-edited file).
    let mut f = shards[3].1.clone();
    f.shard.as_mut().unwrap().index = 9;
    let p = dir.join("index-9.json");
    write_json(&p, &f).unwrap();
    let e = merge(&[
        paths[0].clone(),
        paths[1].clone(),
        paths[2].clone(),
        p.clone(),
    ])
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("index-9.json: shard.index 9 is not below shard.count 4"),
        "{e}"
    );
    // A whole run's file is not a shard.
    let whole = four()
        .execute(None, false, &RecordOpts::default(), &Silent)
        .unwrap();
    let p = dir.join("whole.json");
    write_json(&p, &whole).unwrap();
    let e = merge(&[paths.clone(), vec![p.clone()]].concat()).unwrap_err();
    assert!(
        matches!(&e, MergeError::NotShards(v) if v == std::slice::from_ref(&p)),
        "{e}"
    );
    // A shard still being flown: its second map is missing. (A map is written only whole, so a map
    // short of a flight is no shard simrun wrote: the reader refuses it, naming the map.)
    let mut f = shards[1].1.clone();
    f.runs.truncate(1);
    let p = dir.join("half.json");
    write_json(&p, &f).unwrap();
    let e = merge(&[
        paths[0].clone(),
        p.clone(),
        paths[2].clone(),
        paths[3].clone(),
    ])
    .unwrap_err();
    assert!(matches!(&e, MergeError::Incomplete { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("half.json (no run of map blocks yet)"),
        "{e}"
    );
    let mut f = shards[1].1.clone();
    f.runs[0].flights.pop();
    write_json(&p, &f).unwrap();
    let e = merge(&[
        paths[0].clone(),
        p.clone(),
        paths[2].clone(),
        paths[3].clone(),
    ])
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("half.json: coastline: 1 flights where the shard holds 2"),
        "{e}"
    );
    assert!(matches!(merge(&[]), Err(MergeError::Empty)));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `simrun merge --missing`: every shard that cannot be merged yet is named with why, a shard
/// still in the air with the flights its journal holds, and a complete set lists nothing.
#[test]
fn missing_lists_what_each_shard_lacks() {
    let dir = std::env::temp_dir().join(format!("simrun-gaps-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let four = || plan("depth255", 6, 2023);
    let shards = fly_shards(four, 4);
    let paths: Vec<PathBuf> = (0..4)
        .map(|k| dir.join(format!("shard-{k}.json")))
        .collect();
    for (p, (_, f)) in paths.iter().zip(&shards) {
        write_json(p, f).unwrap();
    }
    assert_eq!(gaps(&paths), Vec::<String>::new());
    // Shard 1 has flown its first map only; shard 3 is in the air: no file yet, 1 flight in its
    // journal (a header naming its run, then the flight); shard 2 is not given at all.
    let mut half = shards[1].1.clone();
    half.runs.truncate(1);
    write_json(&paths[1], &half).unwrap();
    std::fs::remove_file(&paths[3]).unwrap();
    let run = four().sharded(3, 4).unwrap().identity();
    let flight = &shards[3].1.runs[0].flights[0];
    let journal = format!(
        "{}\n{}\n{{\"map\": \"torn",
        serde_json::json!({"journal": "simrun-flights/1", "run": run}),
        serde_json::json!({"map": "coastline", "flight": flight})
    );
    std::fs::write(dir.join("shard-3.jsonl"), journal).unwrap();
    let given = [paths[0].clone(), paths[1].clone(), paths[3].clone()];
    let lines = gaps(&given);
    let d = dir.display();
    assert_eq!(
        lines,
        vec![
            format!("{d}/shard-1.json (shard 1 of 4): no run of map blocks yet"),
            format!(
                "{d}/shard-3.json (shard 3 of 4): not written yet; its journal {d}/shard-3.jsonl holds 1 flights (--resume continues it)"
            ),
            "shard 2 of 4: in none of the files given (its flights: 2 of each map)".to_string(),
        ]
    );
    // A file that is not there and has no journal: the shard has not started.
    std::fs::remove_file(dir.join("shard-3.jsonl")).unwrap();
    assert!(gaps(&given)[1].ends_with("no journal beside it: the shard has not started"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shard_specs_are_checked() {
    assert_eq!(parse_spec("0/4"), Ok((0, 4)));
    assert_eq!(parse_spec("3/4"), Ok((3, 4)));
    for bad in ["4/4", "1/0", "-1/4", "a/b", "2", "1/4/5", ""] {
        let e = parse_spec(bad).unwrap_err();
        assert!(e.contains(bad) && e.contains("K/N"), "{bad}: {e}");
    }
    assert!(parse_spec("0/1000000").unwrap_err().contains("limit"));
    assert!(plan("depth255", 3, 1).sharded(2, 2).is_err());
}
