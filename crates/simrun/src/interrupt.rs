//! Ctrl-C (SIGINT) and SIGTERM (`kill`'s default, and what Slurm sends at a job's time limit) for the
//! commands that stop cleanly: `run` and `bench`, `sweep`, `envelope`, `dataset`, `train` and
//! `openloop`. Other commands keep the default: a signal ends them.
//!
//! The first signal asks the command's [`Stop`], and the library ends the work at its next point to
//! resume from (a run launches no new flight and lets the flights in the air finish and reach the
//! journal; a dataset commits the batch in flight; training writes a checkpoint at the next batch;
//! openloop journals the estimator it is on) with a [`Stopped`] error. [`stopped_line`] turns it into
//! one line on stderr, what is kept where and the command that goes on, and the exit status
//! `128 + signal`: 130 for SIGINT, 143 for SIGTERM. A second signal ends the process at once, once a
//! journal line being written is whole, with the same line made from what is on disk then.
//!
//! The signals are read by a thread from signal-hook's self-pipe: nothing but signal-hook's own
//! write runs inside a signal handler.

use simrun_harness::{Stop, Stopped};
use simrun_progress::Bar;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// How a stopped command goes on.
pub enum GoOn {
    /// The same command with `--resume` (added unless it is there).
    Resume,
    /// The same command again (a sweep takes its unfinished cells up by itself).
    Again,
}

/// What the command keeps right now, read from disk: the line of a second signal, which does not
/// wait for the library to say.
pub type KeptNow = Box<dyn Fn() -> Stopped + Send>;

/// The stop of this process's command and the command that goes on.
struct Installed {
    stop: Stop,
    go_on: String,
}

static INSTALLED: OnceLock<Installed> = OnceLock::new();

/// Catch SIGINT and SIGTERM for this command: the first asks the returned [`Stop`] and notes on
/// the progress bar what the command still does (`finishing`), a second ends the process at once
/// with the line of `kept_now`. Where the handlers cannot be installed the command runs on with the
/// default (a signal ends it), after a warning.
pub fn install(go_on: GoOn, finishing: &'static str, bar: Arc<Bar>, kept_now: KeptNow) -> Stop {
    let stop = Stop::new();
    let mut words: Vec<String> = std::iter::once("simrun".to_string())
        .chain(std::env::args().skip(1))
        .collect();
    if matches!(go_on, GoOn::Resume) && !words.iter().any(|w| w == "--resume") {
        words.push("--resume".into());
    }
    let go_on = words
        .iter()
        .map(|w| shell_word(w))
        .collect::<Vec<_>>()
        .join(" ");
    if INSTALLED
        .set(Installed {
            stop: stop.clone(),
            go_on,
        })
        .is_err()
    {
        return stop;
    }
    if let Err(e) = listen(stop.clone(), finishing, bar, kept_now) {
        eprintln!(
            "simrun: warning: cannot catch Ctrl-C and SIGTERM ({e}): a signal ends the run at once"
        );
    }
    stop
}

#[cfg(unix)]
fn listen(
    stop: Stop,
    finishing: &'static str,
    bar: Arc<Bar>,
    kept_now: KeptNow,
) -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for sig in signals.forever() {
                if stop.ask(sig) {
                    bar.line(&format!(
                        "{}: stopping: {finishing} (a second signal stops at once)",
                        signal_name(sig)
                    ));
                    continue;
                }
                // The second: whatever is being written to a journal is finished first (a stuck
                // disk is not waited for long), and none begins after.
                let _no_writes = stop.quiesce(std::time::Duration::from_secs(2));
                let go_on = INSTALLED.get().map_or("", |i| i.go_on.as_str());
                eprintln!("{}", line(sig, &kept_now(), go_on, true));
                std::process::exit(128 + sig);
            }
        })?;
    Ok(())
}

#[cfg(not(unix))]
fn listen(_: Stop, _: &'static str, _: Arc<Bar>, _: KeptNow) -> std::io::Result<()> {
    Err(std::io::Error::other("not on this platform"))
}

/// The line and exit status of a command that ended with `e` because of a signal: `None` unless
/// `e` is (or is caused by) a [`Stopped`] after a signal was caught.
pub fn stopped_line(e: &anyhow::Error) -> Option<(String, i32)> {
    let installed = INSTALLED.get()?;
    let kept = e.chain().find_map(|c| c.downcast_ref::<Stopped>())?;
    let sig = installed.stop.reason()?;
    Some((line(sig, kept, &installed.go_on, false), 128 + sig))
}

/// `simrun: stopped by SIGINT: 7 of 40 flights kept in out/x.jsonl; to go on: simrun ... --resume`.
fn line(sig: i32, kept: &Stopped, go_on: &str, at_once: bool) -> String {
    let by = if at_once {
        format!(
            "stopped at once by a second {} (the work in progress is lost)",
            signal_name(sig)
        )
    } else {
        format!("stopped by {}", signal_name(sig))
    };
    let place = kept
        .path
        .as_ref()
        .map(|p| format!(" in {}", p.display()))
        .unwrap_or_default();
    format!("simrun: {by}: {} kept{place}; to go on: {go_on}", kept.kept)
}

fn signal_name(sig: i32) -> String {
    match sig {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// `w` as one word of a POSIX shell command: as it is when plain, else in single quotes.
fn shell_word(w: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-./:=,@%+".contains(c);
    if !w.is_empty() && w.chars().all(plain) {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', r"'\''"))
    }
}

/// The complete lines of a file (0 when it cannot be read).
fn lines_of(path: &Path) -> usize {
    std::fs::read(path).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
}

/// A run's journal (a header line, then a flight a line) of a run of `total` flights.
pub fn journal_kept(journal: PathBuf, total: usize) -> KeptNow {
    Box::new(move || Stopped {
        kept: format!(
            "{} of {total} flights",
            lines_of(&journal).saturating_sub(1)
        ),
        path: Some(journal.clone()),
    })
}

/// The journals of a grid's cells under `dir` (a sweep's or an envelope's), and its finished cells.
pub fn cell_journals_kept(dir: PathBuf) -> KeptNow {
    fn walk(dir: &Path, flights: &mut usize, depth: usize) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            match e.file_type() {
                Ok(t) if t.is_dir() && depth < 4 => walk(&p, flights, depth + 1),
                Ok(t) if t.is_file() && p.extension().is_some_and(|x| x == "jsonl") => {
                    *flights += lines_of(&p).saturating_sub(1);
                }
                _ => {}
            }
        }
    }
    Box::new(move || {
        let mut flights = 0;
        walk(&dir, &mut flights, 0);
        Stopped {
            kept: format!("the finished cells and {flights} journalled flights of the others"),
            path: Some(dir.clone()),
        }
    })
}

/// A dataset's committed samples (its manifest) of `total`.
pub fn dataset_kept(dir: PathBuf, total: usize) -> KeptNow {
    Box::new(move || {
        let n =
            simrun_dataset::Dataset::open_incomplete(&dir).map_or(0, |d| d.manifest.samples.len());
        Stopped {
            kept: format!("{n} of {total} samples"),
            path: Some(dir.clone()),
        }
    })
}

/// A training run's last checkpoint.
pub fn checkpoint_kept(checkpoint: PathBuf) -> KeptNow {
    Box::new(move || Stopped {
        kept: "the last checkpoint (of an epoch, or of the batch a first signal stopped at)".into(),
        path: Some(checkpoint.clone()),
    })
}

/// An open-loop run's journal (an estimator a line) of `total` estimators; `None`: no journal.
pub fn estimators_kept(journal: Option<PathBuf>, total: usize) -> KeptNow {
    Box::new(move || match &journal {
        Some(j) => Stopped {
            kept: format!("{} of {total} estimators", lines_of(j)),
            path: Some(j.clone()),
        },
        None => Stopped {
            kept: "nothing (without --out no estimator is journalled)".into(),
            path: None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_that_a_shell_would_split_are_quoted() {
        assert_eq!(shell_word("--out"), "--out");
        assert_eq!(shell_word("out/a b.json"), "'out/a b.json'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
        assert_eq!(shell_word(""), "''");
    }

    #[test]
    fn the_line_says_what_is_kept_where_and_how_to_go_on() {
        let kept = Stopped {
            kept: "7 of 40 flights".into(),
            path: Some("out/x.jsonl".into()),
        };
        assert_eq!(
            line(2, &kept, "simrun --out out/x.json --resume", false),
            "simrun: stopped by SIGINT: 7 of 40 flights kept in out/x.jsonl; to go on: simrun --out out/x.json --resume"
        );
        assert!(
            line(15, &kept, "", true).starts_with("simrun: stopped at once by a second SIGTERM")
        );
    }
}
