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
    // The run is checked here, before anything is submitted, and written once for every task. An
    // ONNX model's latency is measured once, here, so that every shard flies with the same.
    let (mut spec, plan) = plan_from_args(r)?;
    let plan = plan.sharded(0, a.shards)?;
    if let (Some(ms), None, None) = (
        plan.measured_latency_ms,
        spec.latency_ms,
        spec.latency_profile,
    ) {
        spec.latency_ms = Some(ms);
    }
    let cwd = std::env::current_dir().context("cannot read the current folder")?;
    let job = Job {
        simrun: std::env::current_exe().context("cannot find the simrun binary")?,
        spec,
        task_args: task_args(r),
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

/// The output options each task passes to `simrun run` beside the run itself: recording.
fn task_args(r: &RunArgs) -> Vec<String> {
    let path = |flag: &str, p: &Option<std::path::PathBuf>| {
        p.iter()
            .flat_map(|p| [flag.to_string(), p.display().to_string()])
            .collect::<Vec<_>>()
    };
    let mut v = path("--record", &r.record);
    v.extend(path("--frames", &r.frames));
    if !r.record_flights.is_empty() {
        let list: Vec<String> = r.record_flights.iter().map(|i| i.to_string()).collect();
        v.extend(["--record-flights".into(), list.join(",")]);
    }
    if r.record_collisions {
        v.push("--record-collisions".into());
    }
    let compression = clap::ValueEnum::to_possible_value(&r.record_compression)
        .expect("every compression has a name");
    v.extend(["--record-compression".into(), compression.get_name().into()]);
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use simrun_experiment::spec::RunSpec;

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

    /// Every task flies the run the `simrun slurm` command line describes: the spec it reads
    /// back from the job's file, with the recording options, and nothing of `slurm`'s own.
    #[test]
    fn each_task_flies_the_run_and_nothing_else() {
        let words: Vec<String> =
            "--shards 4 --partition=cpu --time 30 --cpus-per-task 2 --no-wait \
             --poll 0.5 --map all --method depth255:noise=0.5 --weights w.bin --flights 12 --seed 7 \
             --suite ci --latency-profile xavier --planner perez \
             --threat-distance 7.5 --altitude-mode hold --canopy true --physics-hz 400 \
             --record rec --record-flights 1,2 --record-collisions --out=run.json -q"
                .split_whitespace()
                .map(String::from)
                .collect();
        let slurm = SlurmCli::parse_from(std::iter::once("simrun".into()).chain(words));
        let whole = slurm.slurm.run;
        let file =
            std::env::temp_dir().join(format!("simrun-slurm-spec-{}.json", std::process::id()));
        std::fs::write(&file, whole.spec().unwrap().to_json()).unwrap();
        let task_words = [
            "simrun".to_string(),
            "--spec".into(),
            file.display().to_string(),
        ]
        .into_iter()
        .chain(task_args(&whole))
        .chain(["--threads".into(), "2".into()]);
        let task = Cli::parse_from(task_words).run;
        let (flown, wanted) = (task.spec().unwrap(), whole.spec().unwrap());
        assert_eq!(flown.threads, Some(2));
        assert_eq!(
            format!(
                "{:?}",
                RunSpec {
                    threads: None,
                    ..flown
                }
            ),
            format!("{wanted:?}")
        );
        assert_eq!(
            (task.record, task.record_flights, task.record_collisions),
            (whole.record, whole.record_flights, whole.record_collisions)
        );
        assert_eq!(task.out, None);
        assert!(!task.common.quiet);
        // A run given as a file takes no run options beside it.
        let both = Cli::try_parse_from(["simrun", "--spec", "r.json", "--map", "blocks"]);
        assert!(both.is_err());
        std::fs::remove_file(&file).ok();
    }
}
