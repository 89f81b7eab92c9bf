//! A whole `bench-nets` run: every cell of the requested tables timed (or taken from the journal
//! of an interrupted run), each table written as Markdown once its networks are timed.

use std::path::{Path, PathBuf};

use super::bench::{Cell, CellKey, Journal, Protocol, time};
use super::table::{Meta, Row, markdown};
use super::{Inputs, Network, ZooNet, cost, inputs};

/// What to time.
#[derive(Clone, Debug)]
pub struct Spec {
    /// 3 (256x256) and/or 4 (256x1024).
    pub tables: Vec<u8>,
    pub nets: Vec<Network>,
    /// Thread counts, each a column.
    pub threads: Vec<usize>,
    /// Width of the flown methods' networks.
    pub ngf: usize,
    pub protocol: Protocol,
    /// The command line, for the tables.
    pub command: String,
}

impl Spec {
    /// Thread counts as asked for (0: all cores), repeats in a row dropped.
    pub fn thread_counts(asked: &[usize]) -> Vec<usize> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut threads: Vec<usize> = asked
            .iter()
            .map(|&t| if t == 0 { cores } else { t })
            .collect();
        threads.dedup();
        threads
    }

    /// Reject settings no table can be made with, before anything is timed.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(t) = self.tables.iter().find(|t| !matches!(t, 3 | 4)) {
            return Err(format!(
                "--tables {t}: the paper's inference tables are 3 and 4"
            ));
        }
        if self.protocol.runs == 0 {
            return Err("--runs must be at least 1".into());
        }
        if !(1..=256).contains(&self.ngf) {
            return Err(format!("--ngf {} must be 1..=256", self.ngf));
        }
        Ok(())
    }
}

/// How a run shows its progress.
pub trait Progress: Sync {
    /// A cell of `runs` timed runs starts.
    fn cell(&self, _label: &str, _runs: usize) {}
    /// `done` timed runs of the cell are done.
    fn runs_done(&self, _done: usize) {}
    /// The cell has ended; `line` says its result.
    fn cell_done(&self, _line: &str) {}
}

/// The CPU's model name and the number of cores, as words for the tables.
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    format!("{model}, {cores} cores")
}

/// Time every cell of `spec` and write `out/table3.md` and/or `out/table4.md`; returns each
/// table's path and text. Cells are journalled in `out/bench-nets.jsonl` as they are timed; with
/// `resume`, cells already there are reused, and the journal is removed once every table is written.
pub fn run(
    spec: &Spec,
    out: &Path,
    resume: bool,
    progress: &dyn Progress,
) -> Result<Vec<(PathBuf, String)>, String> {
    spec.validate()?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut journal = Journal::open(&out.join("bench-nets.jsonl"), resume)?;
    let device = crate::cpu();
    let machine = machine();
    let p = &spec.protocol;
    let mut written = Vec::new();
    for &table in &spec.tables {
        let (h, w) = if table == 3 { (256, 256) } else { (256, 1024) };
        let mut rows = Vec::new();
        for &net in &spec.nets {
            // Built only when a cell is not in the journal already.
            let mut built: Option<(ZooNet, Inputs)> = None;
            let mut timings = Vec::new();
            for &t in &spec.threads {
                let key = CellKey {
                    table,
                    net: net.name().to_string(),
                    threads: t,
                    ngf: spec.ngf,
                    warmup: p.warmup,
                    runs: p.runs,
                    budget_s: p.budget.map(|b| b.as_secs_f64()),
                    min_runs: p.min_runs,
                };
                let (timing, from) = match journal.find(&key) {
                    Some(timing) => (timing, " (from the journal)"),
                    None => {
                        progress.cell(
                            &format!("table {table} {} {t} thread(s)", net.name()),
                            p.runs,
                        );
                        let (model, x) = built.get_or_insert_with(|| {
                            (
                                ZooNet::new(net, h, w, spec.ngf, &device),
                                inputs(net, h, w, &device),
                            )
                        });
                        let timing = time(model, x, t, p, |k| progress.runs_done(k));
                        journal.append(Cell { key, timing })?;
                        (timing, "")
                    }
                };
                progress.cell_done(&format!(
                    "table {table} {:<13} {t} thread(s): mean {:.2} ms, median {:.2} ms ({} runs){from}",
                    net.name(),
                    timing.mean_ms,
                    timing.median_ms,
                    timing.runs
                ));
                timings.push((t, timing));
            }
            rows.push(Row {
                net,
                cost: cost(net, h, w, spec.ngf),
                timings,
            });
        }
        let meta = Meta {
            table,
            h,
            w,
            ngf: spec.ngf,
            machine: machine.clone(),
            command: spec.command.clone(),
            protocol: p.clone(),
        };
        let md = markdown(&meta, &rows);
        let path = out.join(format!("table{table}.md"));
        std::fs::write(&path, &md).map_err(|e| format!("writing {}: {e}", path.display()))?;
        written.push((path, md));
    }
    journal.finish()?;
    Ok(written)
}
