//! `simrun slurm --shards N [run arguments] --out RUN.json`: fly a run as a Slurm job array of N
//! shards, wait for it, submit the shards that did not finish again (`--retries`, from their
//! journals) and merge the shards into RUN.json (or, with `--no-wait`, leave all that to a follow-up
//! job, the hidden `simrun slurm-next`). Submitting the same command again continues from the
//! shards' journals.

use crate::cmd::run::RunArgs;
use anyhow::{Result, bail};
use clap::Args;
use simrun_experiment::slurm::{Done, Job, Next, Submit};
use simrun_harness::summary_table;
use simrun_progress::Bar;

#[derive(Args, Debug)]
pub struct SlurmArgs {
    #[command(flatten)]
    pub submit: Submit,
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(a: SlurmArgs) -> Result<()> {
    let r = &a.run;
    let Some(out) = r.out.clone() else {
        bail!("simrun slurm needs --out RUN.json: the merged result file");
    };
    // The shards go to RUN.shards/ beside it: a directory would put them outside the path given.
    simrun_experiment::results::check_not_directory(
        &out,
        "--out",
        "the merged result file's path",
        "run.json",
    )?;
    if r.shard.is_some() || r.resume || r.common.threads.is_some() {
        bail!(
            "--shard, --resume and --threads are set per task by simrun slurm (threads: --cpus-per-task)"
        );
    }
    let spec = r.spec()?;
    let given = spec.latency_ms.is_some() || spec.latency_profile.is_some();
    let job = a.submit.job(spec, &out, r.record.args())?;
    if let (false, Some(ms), false) = (given, job.spec.latency_ms, r.common.quiet) {
        eprintln!("simrun: median inference {ms:.2} ms, flown as every shard's latency");
    }
    let poll = std::time::Duration::from_secs_f64(a.submit.poll);
    match job.run(a.submit.no_wait, poll, &Bar::new(r.common.quiet))? {
        Done::Merged(merged) => {
            print!("{}", summary_table(&merged.runs));
            eprintln!("merged {} shards into {}", job.shards, job.out.display());
        }
        Done::Submitted { array, merge } => println!(
            "array {array}, merge job {merge} (once the array has left the queue it merges the shards, or submits those that did not finish again, up to {} times; its log: {})",
            job.retries,
            job.merge_log().display()
        ),
    }
    Ok(())
}

/// `simrun slurm-next JOB.json --retry K`: the follow-up job `simrun slurm --no-wait` submits
/// after the array; not meant to be typed.
#[derive(Args, Debug)]
pub struct NextArgs {
    /// The job file, `RUN.shards/job.json`.
    pub job: std::path::PathBuf,
    /// The retry this follow-up would submit (from 1).
    #[arg(long)]
    pub retry: usize,
}

pub fn next(a: NextArgs) -> Result<()> {
    let job = Job::load(&a.job)?;
    match job.next(a.retry)? {
        Next::Merged(merged) => {
            print!("{}", summary_table(&merged.runs));
            println!("merged {} shards into {}", job.shards, job.out.display());
        }
        Next::Resubmitted {
            failed,
            array,
            next,
        } => {
            for f in &failed {
                println!("{f}");
            }
            println!(
                "submitted {} shards again as job array {array} (retry {} of {}); follow-up job {next}",
                failed.len(),
                a.retry,
                job.retries
            );
        }
    }
    Ok(())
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
        let words = "--shards 4 --partition=cpu --time 30 --cpus-per-task 2 --no-wait --poll 0.5 \
             --map all --method depth255:noise=0.5 --weights w.bin --flights 12 --seed 7 --suite ci \
             --latency-profile xavier --planner perez --threat-distance 7.5 --altitude-mode hold \
             --canopy true --physics-hz 400 --record rec --record-flights 1,2 --out=run.json -q";
        let whole = SlurmCli::parse_from(["simrun"].into_iter().chain(words.split_whitespace()))
            .slurm
            .run;
        let file = std::env::temp_dir().join(format!("simrun-slurm-{}.json", std::process::id()));
        std::fs::write(&file, whole.spec().unwrap().to_json()).unwrap();
        let task_words = ["simrun", "--spec", file.to_str().unwrap(), "--threads", "2"]
            .map(String::from)
            .into_iter()
            .chain(whole.record.args());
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
        assert_eq!(format!("{:?}", task.record), format!("{:?}", whole.record));
        assert!(task.out.is_none() && !task.common.quiet);
        // A run given as a file takes no run options beside it.
        assert!(Cli::try_parse_from(["simrun", "--spec", "r.json", "--map", "blocks"]).is_err());
        std::fs::remove_file(&file).ok();
    }
}
