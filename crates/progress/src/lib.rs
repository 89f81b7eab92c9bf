//! # simrun-progress
//!
//! Progress of long jobs on the terminal: one [`Bar`] for runs, dataset generation, training and
//! the networks' timing, implementing each job's progress trait (`simrun_experiment::run::Progress`,
//! `simrun_learning`'s dataset and training traits, `simrun_nets::zoo::run::Progress`). With a
//! terminal it draws a bar; in a log, a line at most once a minute.
//!
//! It knows terminals and those traits, nothing of what the jobs do; the libraries that report
//! progress must not know it (they take the traits).

use simrun_experiment::run::Progress;
use simrun_learning::dataset::DatasetProgress;
use simrun_learning::learn::TrainProgress;
use std::io::IsTerminal;
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

/// How often a log (stderr not a terminal) gets a progress line, in seconds, unless the environment
/// variable `SIMRUN_PROGRESS_SECS` says otherwise.
const LINE_EVERY_SECS: u64 = 60;

/// Progress on stderr, one job at a time: with a terminal, a bar (indicatif) with rate and ETA;
/// without one (a log file, `nohup`, a Slurm job's output), a plain line at most once a minute
/// (`SIMRUN_PROGRESS_SECS` sets the interval), `simrun: <label>: <done>/<total> <unit>, <rate>,
/// <elapsed> so far, ETA <eta>`, so a long job in the background still says how far it is.
/// Nothing with `--quiet`. Notes go to stderr unless `--quiet`; warnings always do. Results go to
/// stdout either way.
pub struct Bar {
    quiet: bool,
    /// `Some(interval)`: stderr is not a terminal, progress goes as lines.
    lines: Option<Duration>,
    bar: Mutex<Option<Shown>>,
}

/// The job being shown.
struct Shown {
    bar: indicatif::ProgressBar,
    /// Rate and ETA restart once, on the first update (flights taken over from a journal).
    first: Once,
    label: String,
    unit: String,
    /// The lines' clock: when the last line went out (or the job started).
    last_line: Instant,
    /// When and at what position the lines' average rate starts: the first update (after the
    /// work taken over from a journal or a resumed dataset).
    base: Option<(Instant, u64)>,
}

impl Bar {
    pub fn new(quiet: bool) -> Self {
        let every = std::env::var("SIMRUN_PROGRESS_SECS")
            .ok()
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(LINE_EVERY_SECS);
        let lines =
            (!quiet && !std::io::stderr().is_terminal()).then(|| Duration::from_secs(every));
        Bar {
            quiet,
            lines,
            bar: Mutex::new(None),
        }
    }

    /// Show a new job of `total` `unit`s (when known), drawn on a terminal with indicatif `template`.
    fn show(&self, total: Option<usize>, template: &str, label: &str, unit: &str) {
        // A hidden bar still counts, so the lines can quote indicatif's rate and ETA.
        let target = if self.quiet || self.lines.is_some() {
            indicatif::ProgressDrawTarget::hidden()
        } else {
            indicatif::ProgressDrawTarget::stderr()
        };
        let b = indicatif::ProgressBar::with_draw_target(total.map(|t| t as u64), target);
        if let Ok(style) = indicatif::ProgressStyle::with_template(template) {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message(label.to_string());
        *self.bar.lock().unwrap() = Some(Shown {
            bar: b,
            first: Once::new(),
            label: label.to_string(),
            unit: unit.to_string(),
            last_line: Instant::now(),
            base: None,
        });
    }

    /// Update the job with `f`; without a terminal, then write a line if one is due.
    fn with(&self, f: impl FnOnce(&indicatif::ProgressBar, &Once)) {
        if let Some(s) = &mut *self.bar.lock().unwrap() {
            f(&s.bar, &s.first);
            let now = Instant::now();
            let base = *s.base.get_or_insert((now, s.bar.position()));
            if let Some(every) = self.lines
                && now.duration_since(s.last_line) >= every
            {
                s.last_line = now;
                let b = &s.bar;
                let l = line(&s.label, &s.unit, b.position(), b.length(), &b.message());
                let (per_sec, eta) = average(base, (now, b.position()), b.length())
                    .unwrap_or((b.per_sec(), b.eta()));
                eprintln!("simrun: {l}, {}", timing(per_sec, b.elapsed(), eta));
            }
        }
    }

    /// End the bar: kept on screen (`keep`), cleared, or abandoned where it stopped (`!ok`).
    fn end(&self, keep: bool, ok: bool) {
        if let Some(Shown { bar: b, .. }) = self.bar.lock().unwrap().take() {
            match (ok, keep) {
                (false, _) => b.abandon(),
                (true, true) => b.finish(),
                (true, false) => b.finish_and_clear(),
            }
        }
    }

    fn say(&self, message: &str) {
        if !self.quiet || message.starts_with("warning") {
            let line = || eprintln!("simrun: {message}");
            match &*self.bar.lock().unwrap() {
                Some(s) => s.bar.suspend(line),
                None => line(),
            }
        }
    }
}

/// A progress line's first part: `<label>: <done>/<total> <unit>`, with the message in brackets
/// when it says more than the label (running losses, the dataset's current flight). A message
/// that starts with the label (training's, which replaces the label on a terminal) loses it here.
fn line(label: &str, unit: &str, done: u64, total: Option<u64>, message: &str) -> String {
    let of = total.map(|t| format!("/{t}")).unwrap_or_default();
    let message = message.strip_prefix(label).unwrap_or(message).trim_start();
    let more = if message.is_empty() {
        String::new()
    } else {
        format!(" ({message})")
    };
    format!("{label}: {done}{of} {unit}{more}")
}

/// The average rate from `base` to `now` (time, position) and the time left at it to `total`;
/// `None` before anything moved (then indicatif's own estimate is quoted). The lines quote the
/// average, not indicatif's recent-rate estimate, because some work moves in bursts (a dataset
/// commits a batch of flights' samples at once) and a recent rate falls to 0 between them.
fn average(
    base: (Instant, u64),
    now: (Instant, u64),
    total: Option<u64>,
) -> Option<(f64, Duration)> {
    let secs = now.0.duration_since(base.0).as_secs_f64();
    let done = now.1.checked_sub(base.1).filter(|&d| d > 0)? as f64;
    if secs <= 0.0 {
        return None;
    }
    let per_sec = done / secs;
    let left = total.map_or(0, |t| t.saturating_sub(now.1)) as f64;
    Some((per_sec, Duration::from_secs_f64(left / per_sec)))
}

/// A progress line's second part: rate, time so far and time left.
fn timing(per_sec: f64, elapsed: Duration, eta: Duration) -> String {
    format!("{per_sec:.3}/s, {} so far, ETA {}", hms(elapsed), hms(eta))
}

/// `1h 02m`, `12m 05s`, `45s`.
fn hms(d: Duration) -> String {
    let s = d.as_secs();
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m {s:02}s"),
        (h, m, _) => format!("{h}h {m:02}m"),
    }
}

impl Bar {
    /// A bar of `total` `unit`s for a job outside the run/dataset/training traits (`bench-nets`).
    pub fn begin(&self, label: &str, total: usize, unit: &str) {
        let t = format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}, ETA {{eta}}");
        self.show(Some(total), &t, label, unit);
    }
    pub fn set(&self, done: usize) {
        self.with(|b, _| b.set_position(done as u64));
    }
    pub fn done(&self) {
        self.end(false, true);
    }
    /// A line on stderr (not with `--quiet`), above the bar.
    pub fn line(&self, message: &str) {
        self.say(message);
    }
}

impl Progress for Bar {
    fn start(&self, label: &str) {
        let t = "{msg} [{bar:30}] {pos}/{len} flights, {per_sec}, ETA {eta}";
        self.show(None, t, label, "flights");
    }
    fn update(&self, done: usize, total: usize) {
        self.with(|b, first| {
            b.set_length(total as u64);
            b.set_position(done as u64);
            // Flights taken over from a journal arrive at once: rate and ETA count from here on.
            first.call_once(|| b.reset_eta());
        });
    }
    fn finish(&self) {
        self.end(true, true);
    }
    fn note(&self, message: &str) {
        self.say(message);
    }
}

impl DatasetProgress for Bar {
    fn start(&self, total: usize, done: usize) {
        let t = "dataset [{bar:30}] {pos}/{len} samples, {per_sec}, ETA {eta} ({msg})";
        self.show(Some(total), t, "dataset", "samples");
        self.with(|b, _| {
            b.set_message("");
            b.set_position(done as u64);
            b.reset_eta();
        });
    }
    fn message(&self, message: &str) {
        self.with(|b, _| b.set_message(message.to_string()));
    }
    fn position(&self, done: usize) {
        self.with(|b, _| b.set_position(done as u64));
    }
    fn finish(&self, ok: bool) {
        self.end(false, ok);
    }
    fn note(&self, message: &str) {
        self.say(message);
    }
}

impl TrainProgress for Bar {
    fn phase(&self, label: &str, total: usize, unit: &str) {
        let t = format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}}");
        self.show(Some(total), &t, label, unit);
    }
    fn advance(&self, message: Option<&str>) {
        self.with(|b, _| {
            if let Some(m) = message {
                b.set_message(m.to_string());
            }
            b.inc(1);
        });
    }
    fn end_phase(&self) {
        self.end(false, true);
    }
    fn note(&self, message: &str) {
        self.say(message);
    }
}

impl simrun_nets::zoo::run::Progress for Bar {
    fn cell(&self, label: &str, runs: usize) {
        self.begin(label, runs, "runs");
    }
    fn runs_done(&self, done: usize) {
        self.set(done);
    }
    fn cell_done(&self, line: &str) {
        self.done();
        self.line(line);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_line_says_how_far_how_fast_and_how_long() {
        let l = line("epoch 10/24", "steps", 300, Some(1125), "d 0.53 g 2.91");
        assert_eq!(l, "epoch 10/24: 300/1125 steps (d 0.53 g 2.91)");
        // Training's message repeats the label (it replaces it on a terminal): said once.
        let l = line("epoch 5/24", "steps", 901, Some(1125), "epoch 5/24 d 0.518");
        assert_eq!(l, "epoch 5/24: 901/1125 steps (d 0.518)");
        assert_eq!(
            line("city / ours", "flights", 7, None, "city / ours"),
            "city / ours: 7 flights"
        );
        let t = timing(1.25, Duration::from_secs(240), Duration::from_secs(660));
        assert_eq!(t, "1.250/s, 4m 00s so far, ETA 11m 00s");
        // Bursts: 500 samples in 200 s since the base, 500 left, whatever the last seconds did.
        let t0 = Instant::now();
        let (r, eta) = average((t0, 0), (t0 + Duration::from_secs(200), 500), Some(1000)).unwrap();
        assert!(
            (r - 2.5).abs() < 1e-9 && eta == Duration::from_secs(200),
            "{r} {eta:?}"
        );
        // Counted from the base (work taken over from a journal is not a rate).
        let (r, _) = average((t0, 300), (t0 + Duration::from_secs(100), 500), Some(1000)).unwrap();
        assert!((r - 2.0).abs() < 1e-9);
        assert_eq!(
            average((t0, 300), (t0 + Duration::from_secs(100), 300), Some(1000)),
            None
        );
        assert_eq!(hms(Duration::from_secs(45)), "45s");
        assert_eq!(hms(Duration::from_secs(3725)), "1h 02m");
    }
}
