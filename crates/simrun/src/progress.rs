//! Progress on the terminal: the command line's [`Progress`] for runs.

use simrun_experiment::run::Progress;
use std::io::IsTerminal;

/// Progress bar on stderr (indicatif) with rate and ETA; hidden with `--quiet` or when stdout is not a
/// terminal (logs and pipes get only the results). Notes go to stderr unless `--quiet`.
pub struct Bar {
    quiet: bool,
    bar: std::sync::Mutex<Option<(indicatif::ProgressBar, std::sync::Once)>>,
}

impl Bar {
    pub fn new(quiet: bool) -> Self {
        Bar {
            quiet,
            bar: std::sync::Mutex::new(None),
        }
    }
}

/// A progress bar on stderr drawn with indicatif `template`, of `total` units when known; hidden with
/// `quiet` or when stdout is not a terminal (logs and pipes get only the results). Every bar of the
/// command line is made here.
pub fn bar(total: Option<usize>, template: &str, quiet: bool) -> indicatif::ProgressBar {
    if quiet || !std::io::stdout().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::with_draw_target(
        total.map(|t| t as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(template) {
        b.set_style(style.progress_chars("=> "));
    }
    b
}

impl Progress for Bar {
    fn start(&self, label: &str) {
        let bar = bar(
            None,
            "{msg} [{bar:30}] {pos}/{len} flights, {per_sec}, ETA {eta}",
            self.quiet,
        );
        bar.set_message(label.to_string());
        *self.bar.lock().unwrap() = Some((bar, std::sync::Once::new()));
    }

    fn update(&self, done: usize, total: usize) {
        if let Some((bar, first)) = &*self.bar.lock().unwrap() {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            // Flights taken over from a journal arrive at once: rate and ETA count from here on.
            first.call_once(|| bar.reset_eta());
        }
    }

    fn finish(&self) {
        if let Some((bar, _)) = self.bar.lock().unwrap().take() {
            bar.finish();
        }
    }

    fn note(&self, message: &str) {
        if !self.quiet {
            match &*self.bar.lock().unwrap() {
                Some((bar, _)) => bar.suspend(|| eprintln!("simrun: {message}")),
                None => eprintln!("simrun: {message}"),
            }
        }
    }
}
