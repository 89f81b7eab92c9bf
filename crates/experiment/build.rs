//! Stamp the binary with the simulator's fingerprint (results carry it; the git revision is
//! `simrun-revision`'s).

fn main() {
    let root = std::path::Path::new("../..");
    println!(
        "cargo:rustc-env=SIMRUN_SIM_FINGERPRINT={}",
        fingerprint(root)
    );
    // The physics part alone: restamping compares it, with each flight's world and route, between
    // two binaries (see src/restamp.rs).
    let mut physics = vec![];
    collect(&root.join("crates/physics/src"), &mut physics);
    physics.sort();
    println!(
        "cargo:rustc-env=SIMRUN_PHYSICS_FINGERPRINT={}",
        digest(root, &physics)
    );
}

/// The crates whose sources define the simulated flights, and the world files. Whatever else a flight
/// goes through (camera, method, planner, harness) is left out on purpose: the gate's check "outcomes
/// changed although the definition is the same" is what catches a change there.
const DEFINING: [&str; 5] = [
    "crates/world/src",
    "crates/scenario/src",
    "crates/physics/src",
    "crates/hash/src",
    "worlds",
];

/// FNV-1a over every file under [`DEFINING`], so that result files can tell whether outcomes must be
/// identical to a baseline's. A folder that is missing or empty fails the build: moving a crate must
/// not quietly change what the gate means.
fn fingerprint(root: &std::path::Path) -> String {
    let mut files = Vec::new();
    for dir in DEFINING {
        let before = files.len();
        collect(&root.join(dir), &mut files);
        assert!(
            files.len() > before,
            "the simulator fingerprint hashes {dir}, which has no files: update crates/experiment/build.rs"
        );
    }
    files.sort();
    digest(root, &files)
}

/// FNV-1a over each file's path (relative to `root`, with `/`) followed by its bytes.
fn digest(root: &std::path::Path, files: &[std::path::PathBuf]) -> String {
    let mut h = simrun_hash::Fnv1a::new();
    for f in files {
        println!("cargo:rerun-if-changed={}", f.display());
        let rel = f
            .strip_prefix(root)
            .unwrap_or(f)
            .to_string_lossy()
            .replace('\\', "/");
        let bytes = std::fs::read(f).unwrap_or_else(|e| {
            panic!(
                "the simulator fingerprint cannot read {}: {e}; update crates/experiment/build.rs",
                f.display()
            )
        });
        h.write(rel.as_bytes());
        h.write(&bytes);
    }
    format!("{:016x}", h.finish())
}

fn collect(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    let rd = std::fs::read_dir(dir).unwrap_or_else(|e| {
        panic!(
            "the simulator fingerprint cannot read the folder {}: {e}; update crates/experiment/build.rs",
            dir.display()
        )
    });
    println!("cargo:rerun-if-changed={}", dir.display());
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            collect(&p, out);
        } else {
            out.push(p);
        }
    }
}
