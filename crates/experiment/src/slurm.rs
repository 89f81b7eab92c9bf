//! Slurm: a run flown as one job array of shards, then merged into the run's result file.
//!
//! A [`Job`] owns a folder beside the result file (`RUN.shards/`) holding, per shard `K`, its result
//! file `shard-K.json`, its journal `shard-K.jsonl`, its log `shard-K.log` and the exit status its
//! task wrote, `shard-K.status`. [`Job::submit`] writes the array's batch script and submits it with
//! `sbatch --array`; only the shards whose file is not complete are submitted, so submitting the same
//! job again continues a failed or cancelled run from the shards' journals. [`Job::wait`] polls
//! `squeue` until the array has left the queue, [`Job::failures`] names each failed task by index
//! with its log, and [`Job::merge`] writes the run's file (see [`crate::shard`]). [`Job::run`]
//! submits the shards that did not finish again, up to [`Job::retries`] times, before it fails:
//! a node that died, a task killed at its time limit or cancelled with `scancel` costs only the
//! flights that were in the air. Without waiting, a follow-up job (`--dependency=afterany`) does the
//! same from the cluster: [`Job::next`] merges, or resubmits what is pending together with the next
//! follow-up, reading the job back from `RUN.shards/job.json`. Every task flies the
//! same run, the job's [`RunSpec`] written once to `RUN.shards/run.json` and read back by each task's
//! `simrun run --spec`; besides it the caller gives only the output options tasks pass on
//! (recording).

use crate::run::Progress;
use crate::spec::RunSpec;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use simrun_harness::ResultFile;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A run as a Slurm job array.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Job {
    /// The simrun binary every task runs (it must be reachable from the compute nodes).
    pub simrun: PathBuf,
    /// The run every shard flies (its `threads` is set per task, from `--cpus-per-task`). Relative
    /// paths in it are relative to `workdir`.
    pub spec: RunSpec,
    /// Further `simrun run` options every task passes (recording), beside the job's own `--spec`,
    /// `--out`, `--shard`, `--threads` and `--resume`.
    pub task_args: Vec<String>,
    pub shards: usize,
    /// The merged result file.
    pub out: PathBuf,
    pub partition: Option<String>,
    /// Each task's time limit, in Slurm's notation (`30`, `2:00:00`).
    pub time: Option<String>,
    pub cpus_per_task: usize,
    /// The folder the tasks start in (relative paths in `spec` and `task_args` are relative to it).
    pub workdir: PathBuf,
    /// How many times the shards that did not finish are submitted again before the run fails.
    #[serde(default)]
    pub retries: usize,
}

/// The job array's own options (with the `cli` feature, `simrun slurm`'s).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct Submit {
    /// Number of shards: tasks of the job array.
    #[cfg_attr(feature = "cli", arg(long))]
    pub shards: usize,
    /// Slurm partition (default: the cluster's).
    #[cfg_attr(feature = "cli", arg(long))]
    pub partition: Option<String>,
    /// Time limit of each task, in Slurm's notation (e.g. 30 or 2:00:00).
    #[cfg_attr(feature = "cli", arg(long))]
    pub time: Option<String>,
    /// CPUs per task; each shard flies on that many threads.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub cpus_per_task: usize,
    /// Submit and return: a follow-up job that runs once the array has left the queue
    /// (afterany) merges the shards, or submits those that did not finish again.
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_wait: bool,
    /// How many times the shards that did not finish (a dead node, a task cancelled or out of
    /// time) are submitted again, continuing from their journals, before the run fails.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 2))]
    pub retries: usize,
    /// Seconds between two looks at the queue while waiting.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 2.0))]
    pub poll: f64,
}

impl Submit {
    /// The job of `spec`, merged into `out` (relative to the current folder), each task also
    /// passing `task_args`. The run is checked here, before anything is submitted (its plan is
    /// built), and an ONNX model's latency is measured once, here, so that every shard flies
    /// with the same.
    pub fn job(&self, mut spec: RunSpec, out: &Path, task_args: Vec<String>) -> Result<Job> {
        if self.shards == 0 {
            bail!("--shards must be at least 1");
        }
        if !(self.poll.is_finite() && self.poll > 0.0) {
            bail!("--poll must be a positive number of seconds");
        }
        let plan = spec.plan()?.sharded(0, self.shards)?;
        if let (Some(ms), None, None) = (
            plan.measured_latency_ms,
            spec.latency_ms,
            spec.latency_profile,
        ) {
            spec.latency_ms = Some(ms);
        }
        let cwd = std::env::current_dir().context("cannot read the current folder")?;
        Ok(Job {
            simrun: std::env::current_exe().context("cannot find the simrun binary")?,
            spec,
            task_args,
            shards: self.shards,
            out: cwd.join(out),
            partition: self.partition.clone(),
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task,
            workdir: cwd,
            retries: self.retries,
        })
    }
}

/// How [`Job::run`] ended.
#[derive(Debug)]
pub enum Done {
    /// Every shard finished and was merged into the job's `out`.
    Merged(Box<ResultFile>),
    /// Submitted without waiting: the array, and the follow-up job that runs once it has left
    /// the queue (it merges, or submits the unfinished shards again with a follow-up of its own).
    Submitted { array: String, merge: String },
}

/// What a follow-up job did ([`Job::next`]).
#[derive(Debug)]
pub enum Next {
    /// Every shard had finished: merged into the job's `out`.
    Merged(Box<ResultFile>),
    /// Some had not: they were submitted again as `array`, followed by the follow-up `next`.
    Resubmitted {
        failed: Vec<Failure>,
        array: String,
        next: String,
    },
}

/// A shard whose task did not finish its file.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    pub index: usize,
    /// The exit status the task wrote; `None` when it wrote none (cancelled, killed at its time
    /// limit, or never started).
    pub status: Option<i32>,
    pub log: PathBuf,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.status {
            Some(s) => write!(f, "shard {} failed with exit status {s}", self.index)?,
            None => write!(
                f,
                "shard {} ended without an exit status (cancelled, out of time, or never started)",
                self.index
            )?,
        }
        write!(f, "; log: {}", self.log.display())
    }
}

/// Quote a word for a POSIX shell.
pub fn sh_quote(word: &str) -> String {
    if !word.is_empty()
        && word
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b))
    {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', "'\\''"))
    }
}

/// Slurm's array notation for a set of indices: `0-3,5,7-9`.
pub fn array_spec(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if j > i {
            format!("{}-{}", indices[i], indices[j])
        } else {
            indices[i].to_string()
        });
        i = j + 1;
    }
    parts.join(",")
}

impl Job {
    /// The folder of the shards' files: `RUN.shards/` beside `RUN.json`.
    pub fn dir(&self) -> PathBuf {
        self.out.with_extension("shards")
    }
    pub fn shard_file(&self, k: usize) -> PathBuf {
        self.dir().join(format!("shard-{k}.json"))
    }
    pub fn log_file(&self, k: usize) -> PathBuf {
        self.dir().join(format!("shard-{k}.log"))
    }
    /// The job itself, which a follow-up job reads back ([`Job::load`]).
    pub fn job_file(&self) -> PathBuf {
        self.dir().join("job.json")
    }
    /// The follow-up jobs' log.
    pub fn merge_log(&self) -> PathBuf {
        self.dir().join("merge.log")
    }
    /// The job a follow-up job continues, as [`Job::submit_next`] wrote it.
    pub fn load(path: &Path) -> Result<Job> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| {
            format!(
                "{}: not a simrun slurm job file (RUN.shards/job.json)",
                path.display()
            )
        })
    }
    /// The run every task reads.
    pub fn spec_file(&self) -> PathBuf {
        self.dir().join("run.json")
    }
    pub fn status_file(&self, k: usize) -> PathBuf {
        self.dir().join(format!("shard-{k}.status"))
    }

    /// The shard's file, when it is complete.
    fn complete(&self, k: usize) -> Option<ResultFile> {
        let f = crate::results::read_results(&self.shard_file(k)).ok()?;
        let s = f.shard.as_ref()?;
        (s.index == k && s.count == self.shards && crate::shard::incomplete(&f).is_none())
            .then_some(f)
    }

    /// The shards whose file is missing or not complete.
    pub fn pending(&self) -> Vec<usize> {
        (0..self.shards)
            .filter(|&k| self.complete(k).is_none())
            .collect()
    }

    /// The batch script of the array: each task flies its shard and writes its exit status.
    pub fn array_script(&self, pending: &[usize]) -> String {
        let dir = self.dir();
        let q = |p: &Path| sh_quote(&p.display().to_string());
        let mut s = String::from("#!/bin/bash\n");
        let stem = self
            .out
            .file_stem()
            .map_or("run".into(), |s| s.to_string_lossy().to_string());
        s += &format!(
            "#SBATCH --job-name={}\n",
            sh_quote(&format!("simrun-{stem}"))
        );
        s += &format!("#SBATCH --array={}\n", array_spec(pending));
        s += &format!("#SBATCH --cpus-per-task={}\n", self.cpus_per_task.max(1));
        s += &format!("#SBATCH --chdir={}\n", q(&self.workdir));
        s += &format!("#SBATCH --output={}\n", q(&dir.join("shard-%a.log")));
        // A retried shard's log follows its earlier tries' instead of replacing them.
        s += "#SBATCH --open-mode=append\n";
        if let Some(p) = &self.partition {
            s += &format!("#SBATCH --partition={}\n", sh_quote(p));
        }
        if let Some(t) = &self.time {
            s += &format!("#SBATCH --time={}\n", sh_quote(t));
        }
        s += "k=$SLURM_ARRAY_TASK_ID\n";
        s += &format!("rm -f {}/shard-$k.status\n", q(&dir));
        let args: String = self
            .task_args
            .iter()
            .map(|a| format!(" {}", sh_quote(a)))
            .collect();
        s += &format!(
            "{} run --spec {}{args} --shard $k/{} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" --out {}/shard-$k.json --resume -q\n",
            q(&self.simrun),
            q(&self.spec_file()),
            self.shards,
            q(&dir)
        );
        s += "rc=$?\n";
        s += &format!("echo $rc > {}/shard-$k.status\n", q(&dir));
        s += "exit $rc\n";
        s
    }

    /// The whole job: submit the pending shards (none pending: merge at once); then, with
    /// `no_wait`, submit a follow-up job (see [`Job::next`]) and return; else wait for the array
    /// (polling every `poll`), submit the shards that did not finish again (they continue from
    /// their journals) up to `retries` times, and merge, or fail naming each shard that did not
    /// finish with its log. Submitting again continues the shards from their journals.
    pub fn run(
        &self,
        no_wait: bool,
        poll: std::time::Duration,
        progress: &dyn Progress,
    ) -> Result<Done> {
        let mut retry = 0;
        loop {
            let Some((id, submitted)) = self.submit()? else {
                progress.note("every shard is already complete; merging");
                return Ok(Done::Merged(Box::new(self.merge()?)));
            };
            let of = if retry > 0 {
                format!(" (retry {retry} of {})", self.retries)
            } else {
                String::new()
            };
            progress.note(&format!(
                "submitted job array {id}: shards {} of {}{of}, logs in {}",
                array_spec(&submitted),
                self.shards,
                self.dir().display()
            ));
            if no_wait {
                let merge = self.submit_next(&id, 1)?;
                return Ok(Done::Submitted { array: id, merge });
            }
            self.wait(&id, progress, poll)?;
            let failed = self.failures();
            if failed.is_empty() {
                return Ok(Done::Merged(Box::new(self.merge()?)));
            }
            if retry == self.retries {
                bail!("{}", self.gave_up(&failed));
            }
            retry += 1;
            progress.note(&format!(
                "{}; submitting them again, continuing from their journals (retry {retry} of {})",
                shards_failed(&failed, self.shards),
                self.retries
            ));
        }
    }

    /// The error once the retries are spent.
    fn gave_up(&self, failed: &[Failure]) -> String {
        format!(
            "{} after {} {}; run the same command again to resubmit them (they continue from their journals)",
            shards_failed(failed, self.shards),
            self.retries,
            if self.retries == 1 {
                "retry"
            } else {
                "retries"
            }
        )
    }

    /// A follow-up job's work, once the array it followed has left the queue (`retry`: the
    /// retry it would submit, from 1): merge when every shard has finished; else submit the
    /// unfinished shards again, with the next follow-up after them, while retries are left; else
    /// fail naming them.
    pub fn next(&self, retry: usize) -> Result<Next> {
        let failed = self.failures();
        if failed.is_empty() {
            return Ok(Next::Merged(Box::new(self.merge()?)));
        }
        if retry > self.retries {
            bail!("{}", self.gave_up(&failed));
        }
        let Some((array, _)) = self.submit()? else {
            // Finished between the two looks.
            return Ok(Next::Merged(Box::new(self.merge()?)));
        };
        let next = self.submit_next(&array, retry + 1)?;
        Ok(Next::Resubmitted {
            failed,
            array,
            next,
        })
    }

    /// Write the array's script and submit the pending shards; returns the job id and the shards
    /// submitted, or `None` when every shard is already complete.
    pub fn submit(&self) -> Result<Option<(String, Vec<usize>)>> {
        let pending = self.pending();
        if pending.is_empty() {
            return Ok(None);
        }
        let dir = self.dir();
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let spec = RunSpec {
            threads: None,
            ..self.spec.clone()
        };
        std::fs::write(self.spec_file(), spec.to_json())
            .with_context(|| format!("cannot write {}", self.spec_file().display()))?;
        let script = dir.join("array.sh");
        std::fs::write(&script, self.array_script(&pending))
            .with_context(|| format!("cannot write {}", script.display()))?;
        let id = sbatch(&[script.display().to_string()])?;
        Ok(Some((id, pending)))
    }

    /// Submit the follow-up of `array` (`--dependency=afterany`: it runs however the array's
    /// tasks ended): `simrun slurm-next RUN.shards/job.json --retry RETRY`, which merges or
    /// resubmits ([`Job::next`]), logging to `RUN.shards/merge.log`. Writes the job file it reads;
    /// returns its job id.
    pub fn submit_next(&self, array: &str, retry: usize) -> Result<String> {
        std::fs::write(
            self.job_file(),
            serde_json::to_string_pretty(self).expect("a job is plain data"),
        )
        .with_context(|| format!("cannot write {}", self.job_file().display()))?;
        let wrap = format!(
            "{} slurm-next {} --retry {retry}",
            sh_quote(&self.simrun.display().to_string()),
            sh_quote(&self.job_file().display().to_string()),
        );
        let mut args = vec![
            format!("--dependency=afterany:{array}"),
            "--job-name=simrun-merge".into(),
            format!("--chdir={}", self.workdir.display()),
            format!("--output={}", self.merge_log().display()),
            "--open-mode=append".into(),
        ];
        if let Some(p) = &self.partition {
            args.push(format!("--partition={p}"));
        }
        args.push(format!("--wrap={wrap}"));
        sbatch(&args)
    }

    /// Wait until job `id` has left the queue, reporting how many shards are complete.
    pub fn wait(&self, id: &str, progress: &dyn Progress, poll: std::time::Duration) -> Result<()> {
        progress.start(&format!("slurm job {id}"));
        loop {
            let out = Command::new("squeue")
                .args(["-h", "-j", id, "-o", "%i"])
                .output()
                .context("cannot run squeue (is Slurm installed and on PATH?)")?;
            let listed = String::from_utf8_lossy(&out.stdout);
            let gone = if out.status.success() {
                listed.trim().is_empty()
            } else {
                // squeue forgets a finished job after MinJobAge and then calls its id invalid.
                let err = String::from_utf8_lossy(&out.stderr);
                if err.contains("Invalid job id") {
                    true
                } else {
                    bail!("squeue -j {id} failed: {}", err.trim());
                }
            };
            let done = self.shards - self.pending().len();
            progress.update(done, self.shards);
            if gone {
                progress.finish();
                return Ok(());
            }
            std::thread::sleep(poll);
        }
    }

    /// The shards whose file is not complete, with the exit status their task wrote.
    pub fn failures(&self) -> Vec<Failure> {
        self.pending()
            .into_iter()
            .map(|k| Failure {
                index: k,
                status: std::fs::read_to_string(self.status_file(k))
                    .ok()
                    .and_then(|s| s.trim().parse().ok()),
                log: self.log_file(k),
            })
            .collect()
    }

    /// Merge every shard's file into the run's result file and write it.
    pub fn merge(&self) -> Result<ResultFile> {
        let files: Vec<PathBuf> = (0..self.shards).map(|k| self.shard_file(k)).collect();
        let merged = crate::shard::merge(&files)?;
        crate::results::write_result(&self.out, &merged)?;
        Ok(merged)
    }
}

/// "2 of 4 shards did not finish (shard 1 ...; shard 3 ...)".
fn shards_failed(failed: &[Failure], shards: usize) -> String {
    let each: Vec<String> = failed.iter().map(|f| f.to_string()).collect();
    format!(
        "{} of {shards} shards did not finish ({})",
        failed.len(),
        each.join("; ")
    )
}

/// Run `sbatch --parsable ARGS`; returns the job id.
fn sbatch(args: &[String]) -> Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .context("cannot run sbatch (is Slurm installed and on PATH?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    // `--parsable` prints `id` or `id;cluster`.
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() {
        bail!("sbatch printed no job id");
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_compress_runs_of_indices() {
        assert_eq!(array_spec(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_spec(&[0, 2, 3, 4, 7]), "0,2-4,7");
        assert_eq!(array_spec(&[5]), "5");
    }

    #[test]
    fn shell_quoting_keeps_words_whole() {
        assert_eq!(sh_quote("depth255"), "depth255");
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), "'it'\\''s'");
        assert_eq!(sh_quote(""), "''");
    }

    #[test]
    fn the_script_flies_each_pending_shard_and_records_its_status() {
        let job = Job {
            simrun: "/opt/simrun bin/simrun".into(),
            spec: RunSpec {
                map: "all".into(),
                flights: Some(12),
                ..Default::default()
            },
            task_args: vec!["--record".into(), "rec dir".into()],
            shards: 4,
            out: "/data/run.json".into(),
            partition: Some("cpu".into()),
            time: Some("30".into()),
            cpus_per_task: 2,
            workdir: "/data".into(),
            retries: 2,
        };
        let s = job.array_script(&[1, 3]);
        assert!(s.contains("#SBATCH --array=1,3\n"), "{s}");
        assert!(s.contains("#SBATCH --partition=cpu\n"));
        assert!(s.contains("#SBATCH --output=/data/run.shards/shard-%a.log\n"));
        assert!(s.contains("#SBATCH --open-mode=append\n"));
        assert!(s.contains(
            "'/opt/simrun bin/simrun' run --spec /data/run.shards/run.json --record 'rec dir' --shard $k/4 --threads \"${SLURM_CPUS_PER_TASK:-1}\" --out /data/run.shards/shard-$k.json --resume -q\n"
        ), "{s}");
        assert!(s.contains("echo $rc > /data/run.shards/shard-$k.status\n"));
        // Nothing on disk: every shard is pending, and each failure names its log.
        assert_eq!(job.pending(), vec![0, 1, 2, 3]);
        let f = job.failures();
        assert_eq!(f[2].index, 2);
        assert_eq!(f[2].status, None);
        assert!(f[2].to_string().contains("/data/run.shards/shard-2.log"));
    }
}
