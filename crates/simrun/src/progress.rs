//! Progress on the terminal: one [`Bar`] for runs, dataset generation and training.

use simrun_experiment::dataset::DatasetProgress;
use simrun_experiment::learn::TrainProgress;
use simrun_experiment::run::Progress;
use std::io::IsTerminal;
use std::sync::{Mutex, Once};

/// A progress bar on stderr (indicatif) with rate and ETA, one at a time; hidden with `--quiet` or
/// when stdout is not a terminal (logs and pipes get only the results). Notes go to stderr unless
/// `--quiet`; warnings always do.
pub struct Bar {
    quiet: bool,
    bar: Mutex<Option<(indicatif::ProgressBar, Once)>>,
}

impl Bar {
    pub fn new(quiet: bool) -> Self {
        Bar {
            quiet,
            bar: Mutex::new(None),
        }
    }

    /// Show a new bar of `total` units (when known) drawn with indicatif `template`.
    fn show(&self, total: Option<usize>, template: &str, label: &str) {
        let b = if self.quiet || !std::io::stdout().is_terminal() {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::with_draw_target(
                total.map(|t| t as u64),
                indicatif::ProgressDrawTarget::stderr(),
            )
        };
        if let Ok(style) = indicatif::ProgressStyle::with_template(template) {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message(label.to_string());
        *self.bar.lock().unwrap() = Some((b, Once::new()));
    }

    fn with(&self, f: impl FnOnce(&indicatif::ProgressBar, &Once)) {
        if let Some((b, first)) = &*self.bar.lock().unwrap() {
            f(b, first);
        }
    }

    /// End the bar: kept on screen (`keep`), cleared, or abandoned where it stopped (`!ok`).
    fn end(&self, keep: bool, ok: bool) {
        if let Some((b, _)) = self.bar.lock().unwrap().take() {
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
                Some((b, _)) => b.suspend(line),
                None => line(),
            }
        }
    }
}

impl Bar {
    /// A bar of `total` `unit`s for a job outside the run/dataset/training traits (`bench-nets`).
    pub fn begin(&self, label: &str, total: usize, unit: &str) {
        let t = format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}, ETA {{eta}}");
        self.show(Some(total), &t, label);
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
        self.show(None, t, label);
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
        self.show(Some(total), t, "");
        self.with(|b, _| {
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
        self.show(Some(total), &t, label);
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
