//! `simrun slurm --shards N [run arguments] --out RUN.json`: fly a run as a Slurm job array of N
//! shards, wait for it and merge the shards into RUN.json (or, with `--no-wait`, leave the merge to a
//! dependent job). Submitting the same command again continues from the shards' journals.

use crate::cmd::run::{RunArgs, plan_from_args};
use crate::progress::Bar;
use anyhow::{Context, Result, bail};
use clap::Args;
use simrun_experiment::run::Progress;
use simrun_experiment::slurm::Job;
use simrun_harness::summary_table;

#[derive(Args, Debug)]
pub struct SlurmArgs {
    /// Number of shards: tasks of the job array.
    #[arg(long)]
    pub shards: usize,
    /// Slurm partition (default: the cluster's).
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit of each task, in Slurm's notation (e.g. 30 or 2:00:00).
    #[arg(long)]
    pub time: Option<String>,
    /// CPUs per task; each shard flies on that many threads.
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: usize,
    /// Submit and return: a job that depends on the array (afterok) merges the shards.
    #[arg(long)]
    pub no_wait: bool,
    /// Seconds between two looks at the queue while waiting.
    #[arg(long, default_value_t = 2.0)]
    pub poll: f64,
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(a: SlurmArgs) -> Result<()> {
    let r = &a.run;
    let Some(out) = r.out.clone() else {
        bail!("simrun slurm needs --out RUN.json: the merged result file");
    };
    if r.shard.is_some() || r.resume || r.common.threads.is_some() {
        bail!(
            "--shard, --resume and --threads are set per task by simrun slurm (threads: --cpus-per-task)"
        );
    }
    if a.shards == 0 {
        bail!("--shards must be at least 1");
    }
    if !(a.poll.is_finite() && a.poll > 0.0) {
        bail!("--poll must be a positive number of seconds");
    }
    // Every run argument is checked here, before anything is submitted. An ONNX model's latency is
    // measured once, here, so that every shard flies with the same.
    let words: Vec<String> = std::env::args()
        .skip_while(|w| w != "slurm")
        .skip(1)
        .collect();
    let mut run_args = task_args(&words);
    if let (Some(ms), None) = (
        plan_from_args(r)?.sharded(0, a.shards)?.measured_latency_ms,
        r.spec.latency_ms,
    ) {
        run_args.extend(["--latency-ms".to_string(), ms.to_string()]);
    }
    let cwd = std::env::current_dir().context("cannot read the current folder")?;
    let job = Job {
        simrun: std::env::current_exe().context("cannot find the simrun binary")?,
        run_args,
        shards: a.shards,
        out: if out.is_absolute() {
            out
        } else {
            cwd.join(out)
        },
        partition: a.partition.clone(),
        time: a.time.clone(),
        cpus_per_task: a.cpus_per_task,
        workdir: cwd,
    };
    let bar = Bar::new(r.common.quiet);
    let Some((id, submitted)) = job.submit()? else {
        bar.note("every shard is already complete; merging");
        return merge(&job);
    };
    bar.note(&format!(
        "submitted job array {id}: shards {} of {}, logs in {}",
        simrun_experiment::slurm::array_spec(&submitted),
        a.shards,
        job.dir().display()
    ));
    if a.no_wait {
        let m = job.submit_merge(&id)?;
        println!("array {id}, merge job {m} (runs when every shard has succeeded)");
        return Ok(());
    }
    job.wait(&id, &bar, std::time::Duration::from_secs_f64(a.poll))?;
    let failed = job.failures();
    if !failed.is_empty() {
        for f in &failed {
            eprintln!("simrun: {f}");
        }
        bail!(
            "{} of {} shards did not finish; run the same command again to resubmit them (they continue from their journals)",
            failed.len(),
            a.shards
        );
    }
    merge(&job)
}

fn merge(job: &Job) -> Result<()> {
    let merged = job.merge()?;
    print!("{}", summary_table(&merged.runs));
    eprintln!("merged {} shards into {}", job.shards, job.out.display());
    Ok(())
}

/// What each task passes to `simrun run`: the words after `simrun slurm` without the options of
/// `slurm` itself and without those the job sets per task (`--out`, `--shard`, `--threads`,
/// `--resume`, `--quiet`).
fn task_args(words: &[String]) -> Vec<String> {
    const WITH_VALUE: [&str; 8] = [
        "--shards",
        "--partition",
        "--time",
        "--cpus-per-task",
        "--poll",
        "--out",
        "--shard",
        "--threads",
    ];
    const FLAGS: [&str; 4] = ["--no-wait", "--resume", "--quiet", "-q"];
    let mut out = vec![];
    let mut it = words.iter();
    while let Some(w) = it.next() {
        let (name, inline) = w
            .split_once('=')
            .map_or((w.as_str(), false), |(n, _)| (n, true));
        if WITH_VALUE.contains(&name) {
            if !inline {
                it.next();
            }
        } else if !FLAGS.contains(&w.as_str()) {
            out.push(w.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    #[derive(Parser)]
    struct SlurmCli {
        #[command(flatten)]
        slurm: SlurmArgs,
    }

    /// Every task flies the run the `simrun slurm` command line describes.
    #[test]
    fn each_task_gets_the_run_arguments_and_nothing_else() {
        let words: Vec<String> =
            "--shards 4 --partition=cpu --time 30 --cpus-per-task 2 --no-wait \
             --poll 0.5 --map all --method ours --weights w.bin --flights 12 --seed 7 --suite ci \
             --worlds my_worlds --latency-profile xavier --renderer auto --planner perez \
             --threat-distance 7.5 --altitude-mode hold --canopy true --physics-hz 400 \
             --record-flights 1,2 --record-collisions --out=run.json -q"
                .split_whitespace()
                .map(String::from)
                .collect();
        let slurm = SlurmCli::parse_from(std::iter::once("simrun".into()).chain(words.clone()));
        let mut whole = slurm.slurm.run;
        let task = Cli::parse_from(std::iter::once("simrun".into()).chain(task_args(&words))).run;
        assert_eq!(task.out, None);
        assert!(!task.common.quiet);
        (whole.out, whole.common.quiet) = (None, false);
        assert_eq!(format!("{task:?}"), format!("{whole:?}"));
    }
}
