//! The timing protocol of Tables 3 and 4: batch 1, warm-up runs, then consecutive timed runs, mean
//! and median, on a pool of a given number of threads.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::{Inputs, ZooNet};

/// How many runs, and when to stop early.
#[derive(Clone, Debug)]
pub struct Protocol {
    /// Untimed runs first (allocator, caches, lazily built kernels).
    pub warmup: usize,
    /// Timed runs (the paper: 1000).
    pub runs: usize,
    /// Stop a cell's timed runs once they have taken this long (after at least `min_runs`); `None`:
    /// always `runs`. The table says how many runs each cell had.
    pub budget: Option<Duration>,
    pub min_runs: usize,
}

/// One cell: how many timed runs it had and their statistics, ms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub runs: usize,
    pub mean_ms: f64,
    pub median_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

impl Timing {
    /// Statistics of per-run times in ms (at least one).
    pub fn of(times: &[f64]) -> Timing {
        assert!(!times.is_empty(), "no timed runs");
        let mut sorted = times.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Timing {
            runs: n,
            mean_ms: times.iter().sum::<f64>() / n as f64,
            median_ms: median,
            min_ms: sorted[0],
            max_ms: sorted[n - 1],
        }
    }
}

/// Flush subnormal floats to zero on this thread (x86 MXCSR FTZ and DAZ). Freshly initialised
/// networks shrink activations layer by layer into subnormals, which x86 cores handle far more
/// slowly than normal floats; trained networks rarely do. The tables time what a trained network
/// would cost, so the timing threads flush them.
pub fn flush_subnormals() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: reads and writes this thread's MXCSR register only; FTZ (bit 15) and DAZ (bit 6)
    // change how subnormal floats are rounded, nothing else.
    unsafe {
        let mut csr: u32 = 0;
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
        csr |= (1 << 15) | (1 << 6);
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
    }
}

/// Time `net` on `inputs` on a pool of `threads` threads. `progress` gets the number of timed runs
/// done after each.
pub fn time(
    net: &ZooNet,
    inputs: &Inputs,
    threads: usize,
    protocol: &Protocol,
    mut progress: impl FnMut(usize) + Send,
) -> Timing {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .start_handler(|_| flush_subnormals())
        .build()
        .expect("a thread pool");
    pool.install(|| {
        flush_subnormals();
        let run = || {
            let out = net.forward(inputs).into_data();
            std::hint::black_box(out);
        };
        for _ in 0..protocol.warmup {
            run();
        }
        let mut times = Vec::with_capacity(protocol.runs);
        let start = Instant::now();
        for k in 0..protocol.runs.max(1) {
            let t0 = Instant::now();
            run();
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            progress(k + 1);
            if let Some(b) = protocol.budget
                && k + 1 >= protocol.min_runs
                && start.elapsed() >= b
            {
                break;
            }
        }
        Timing::of(&times)
    })
}

/// What a cell times: the network, table, threads, width and protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellKey {
    pub table: u8,
    pub net: String,
    pub threads: usize,
    pub ngf: usize,
    pub warmup: usize,
    pub runs: usize,
    pub budget_s: Option<f64>,
    pub min_runs: usize,
}

/// A timed cell as the journal keeps it (one flat JSON object per line).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    #[serde(flatten)]
    pub key: CellKey,
    pub timing: Timing,
}

/// The cells timed so far, one JSON line each, so that an interrupted `bench-nets` resumes where
/// it stopped (cells are only reused for the same network, table, threads, width and protocol).
pub struct Journal {
    path: PathBuf,
    cells: Vec<Cell>,
}

impl Journal {
    /// Open `path`: with `resume`, read the cells already timed (a missing file is an empty
    /// journal); without, the file must not exist.
    pub fn open(path: &Path, resume: bool) -> Result<Journal, String> {
        if !path.exists() {
            return Ok(Journal {
                path: path.to_path_buf(),
                cells: Vec::new(),
            });
        }
        if !resume {
            return Err(format!(
                "{}: an interrupted run's journal: pass --resume to reuse its cells, or delete it",
                path.display()
            ));
        }
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut cells = Vec::new();
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<Cell>(line) {
                Ok(c) => cells.push(c),
                // The last line may be cut short by the interruption; anything else is damage.
                Err(_) if k + 1 == text.lines().count() => {}
                Err(e) => return Err(format!("{}: line {}: {e}", path.display(), k + 1)),
            }
        }
        Ok(Journal {
            path: path.to_path_buf(),
            cells,
        })
    }

    /// The timing of a cell with these settings, if already timed.
    pub fn find(&self, key: &CellKey) -> Option<Timing> {
        self.cells.iter().find(|c| c.key == *key).map(|c| c.timing)
    }

    /// Append a timed cell (written and flushed at once).
    pub fn append(&mut self, cell: Cell) -> Result<(), String> {
        let err = |e: std::io::Error| format!("{}: {e}", self.path.display());
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .map_err(err)?;
        let line = serde_json::to_string(&cell).expect("a cell serialises");
        writeln!(f, "{line}").map_err(err)?;
        f.flush().map_err(err)?;
        self.cells.push(cell);
        Ok(())
    }

    /// Remove the journal (the run finished and its tables are written).
    pub fn finish(self) -> Result<(), String> {
        match std::fs::remove_file(&self.path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(format!("{}: {e}", self.path.display())),
        }
    }
}
