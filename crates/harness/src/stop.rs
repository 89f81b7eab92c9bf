//! Stopping long work cleanly: a [`Stop`] is shared by whoever asks for a stop (the command line's
//! signal handler) and the work that honours it at its own checkpoints (a run launches no new
//! flight, a dataset commits its batch, training writes its checkpoint), which then ends with
//! [`Stopped`]: what is kept, and where, for the caller's message.
//!
//! Nothing here knows about signals: a stop carries the asker's reason as a number (the command line
//! stores the signal's), and work that is never stopped is given [`Stop::never`].

use std::path::PathBuf;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// A stop asked of long work, shared by clones. Work checks [`Stop::asked`] where it can end and
/// still resume (before a flight is launched, after a batch is committed); writes that must not be
/// cut in half hold [`Stop::writing`], which an asker that ends the process at once waits for
/// ([`Stop::quiesce`]).
#[derive(Clone, Debug, Default)]
pub struct Stop {
    inner: Arc<Inner>,
}

#[derive(Debug, Default)]
struct Inner {
    /// 0: not asked; else the first asker's reason.
    reason: AtomicI32,
    writing: Mutex<()>,
}

impl Stop {
    /// A stop nobody has asked for yet.
    pub fn new() -> Stop {
        Stop::default()
    }

    /// A stop that nobody else holds, so it is never asked: for work that runs to its end (a
    /// library call, the Python package, a rerun).
    pub fn never() -> Stop {
        Stop::default()
    }

    /// Ask for the stop, for `reason` (a nonzero number of the asker's choosing: the command line
    /// gives the signal's). Returns whether this was the first ask; the first reason is kept.
    pub fn ask(&self, reason: i32) -> bool {
        let reason = if reason == 0 { -1 } else { reason };
        self.inner
            .reason
            .compare_exchange(0, reason, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    }

    /// Whether a stop has been asked.
    pub fn asked(&self) -> bool {
        self.inner.reason.load(Ordering::SeqCst) != 0
    }

    /// The first asker's reason, once asked.
    pub fn reason(&self) -> Option<i32> {
        Some(self.inner.reason.load(Ordering::SeqCst)).filter(|&r| r != 0)
    }

    /// Held while writing what must not be cut in half by the process ending (a journal line): an
    /// asker that ends the process at once first takes it ([`Stop::quiesce`]).
    pub fn writing(&self) -> MutexGuard<'_, ()> {
        self.inner.writing.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Wait until no write holds [`Stop::writing`] (at most `timeout`: a write stuck on a dead disk
    /// must not keep the process alive), then hold it so that none begins: for an asker about to
    /// end the process. `None` when the timeout passed first.
    pub fn quiesce(&self, timeout: Duration) -> Option<MutexGuard<'_, ()>> {
        let t0 = Instant::now();
        loop {
            match self.inner.writing.try_lock() {
                Ok(g) => return Some(g),
                Err(std::sync::TryLockError::Poisoned(p)) => return Some(p.into_inner()),
                Err(std::sync::TryLockError::WouldBlock) if t0.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(std::sync::TryLockError::WouldBlock) => return None,
            }
        }
    }
}

/// Work that ended early because a stop was asked, at a point it resumes from: what it keeps and
/// where. Returned as the work's error, so that callers that do not stop anything need not know it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("stopped on request: {kept} kept{}", .path.as_ref().map(|p| format!(" in {}", p.display())).unwrap_or_default())]
pub struct Stopped {
    /// What is kept, counted in the work's own unit: `7 of 40 flights`, `120 of 500 samples`.
    pub kept: String,
    /// Where it is kept (a journal, a dataset directory, a checkpoint); `None`: nowhere (work that
    /// writes no journal).
    pub path: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_reason_is_kept_and_clones_share_the_stop() {
        let stop = Stop::new();
        let other = stop.clone();
        assert!(!other.asked() && other.reason().is_none());
        assert!(stop.ask(15));
        assert!(!other.ask(2), "a second ask is not the first");
        assert_eq!(other.reason(), Some(15));
        assert!(!Stop::never().asked());
    }

    #[test]
    fn quiescing_waits_for_a_write_and_gives_up_on_a_stuck_one() {
        let stop = Stop::new();
        let held = stop.writing();
        assert!(stop.quiesce(Duration::from_millis(20)).is_none());
        drop(held);
        let g = stop.quiesce(Duration::from_millis(20));
        assert!(g.is_some());
    }
}
