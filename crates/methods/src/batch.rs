//! Batched estimation across flights: the rendezvous of a lockstep run.
//!
//! A batched run flies up to `B` flights at once, one per *slot*, each slot on its own thread. Each
//! control tick every flight's method does its per-flight part (resizing, optical flow, a Python
//! estimator's previous frame) and hands its input to a shared [`Lockstep`], which waits until every
//! slot still flying has handed one in, runs the method's batched [`Core`] once on all of them (one
//! Python call, one tract run of a `B`-frame tensor, one pass of a network over `B` inputs), and
//! gives each flight its own output back. Each output depends only on its own input, so a flight's
//! estimates, and so its outcome, are those of the unbatched run at any `B` and any thread count.
//!
//! The [`Lockstep`] also holds the run's thread tokens: a slot renders, steps physics and plans only
//! while it holds one of `threads` tokens, and gives it back while it waits for a batch. So
//! `--threads T` bounds the CPU work as in an unbatched run, however many slots fly.
//!
//! The harness sees only [`Slots`]: it sets how many slots fly ([`Slots::begin`]), and a slot enters
//! when it starts and leaves when no flight is left for it, so that later batches do not wait for
//! it. This module knows nothing about flights beyond that.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// A method's batched computation: inputs are copied into places `0..n` of the next batch, the batch
/// runs once, and each place's output is copied out.
pub trait Core: Send {
    /// What one flight hands in.
    type Item<'a>: ?Sized;
    /// Copy `item` into place `k` of the next batch (`k` below the batch size).
    fn put(&mut self, k: usize, item: &Self::Item<'_>) -> Result<(), String>;
    /// Run the batch of places `0..n`.
    fn run(&mut self, n: usize) -> Result<(), String>;
    /// Copy place `k`'s output of the last run into `out`.
    fn take(&mut self, k: usize, out: &mut Vec<f32>);
}

/// What the harness's lockstep scheduler drives: slots that fly and the run's thread tokens.
pub trait Slots: Send + Sync {
    /// The most flights in one batch (`B`).
    fn size(&self) -> usize;
    /// A map's flights start on `slots` slots (at most [`Slots::size`]); `threads` of them compute
    /// at once.
    fn begin(&self, slots: usize, threads: usize);
    /// A slot starts: it waits for a thread token.
    fn enter(&self);
    /// A slot has no flight left: it gives its token back and batches stop waiting for it.
    fn leave(&self);
    /// Batches run and items estimated since [`Slots::begin`] (for the run's performance figures).
    fn counts(&self) -> (u64, u64);
}

struct State<C> {
    core: C,
    /// Slots still flying.
    live: usize,
    /// Places of the batch being gathered.
    filled: usize,
    /// Batches run so far: a waiter's batch has run once this moves on.
    generation: u64,
    /// The last batch's outcome.
    outcome: Result<(), String>,
    /// Thread tokens not held.
    free: usize,
    items: u64,
}

/// The rendezvous of a batched run over one method's [`Core`].
pub struct Lockstep<C: Core> {
    size: usize,
    state: Mutex<State<C>>,
    /// Signalled when a batch has run (every waiter of it wakes).
    turn: Condvar,
    /// Signalled when a thread token comes free (one waiter wakes: a batch of many slots must not
    /// wake them all for each of a few tokens).
    token: Condvar,
}

impl<C: Core> Lockstep<C> {
    /// A rendezvous of batches of at most `size` (at least 1) over `core`.
    pub fn new(core: C, size: usize) -> Arc<Lockstep<C>> {
        Arc::new(Lockstep {
            size: size.max(1),
            state: Mutex::new(State {
                core,
                live: 0,
                filled: 0,
                generation: 0,
                outcome: Ok(()),
                free: 1,
                items: 0,
            }),
            turn: Condvar::new(),
            token: Condvar::new(),
        })
    }

    fn lock(&self) -> MutexGuard<'_, State<C>> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn wait<'g>(&self, g: MutexGuard<'g, State<C>>) -> MutexGuard<'g, State<C>> {
        self.turn.wait(g).unwrap_or_else(|p| p.into_inner())
    }

    /// Take a thread token, waiting for one to come free.
    fn take_token<'g>(&self, mut g: MutexGuard<'g, State<C>>) -> MutexGuard<'g, State<C>> {
        while g.free == 0 {
            g = self.token.wait(g).unwrap_or_else(|p| p.into_inner());
        }
        g.free -= 1;
        g
    }

    /// Give a thread token back.
    fn give_token(&self, s: &mut State<C>) {
        s.free += 1;
        self.token.notify_one();
    }

    /// Run the gathered batch (every live slot has handed its input in, or it is full).
    fn fire(&self, s: &mut State<C>) {
        let n = s.filled;
        // A panic in a core is a bug, but it must not leave the other slots waiting forever.
        let core = &mut s.core;
        s.outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| core.run(n)))
            .unwrap_or_else(|_| Err("the batched estimate panicked".into()));
        s.items += n as u64;
        s.filled = 0;
        s.generation += 1;
        self.turn.notify_all();
    }

    /// One flight's estimate: hand `item` in, wait for the batch, and copy this flight's output into
    /// `out`. Called from a slot's thread, holding a token (given back while it waits).
    pub fn estimate(&self, item: &C::Item<'_>, out: &mut Vec<f32>) -> Result<(), String> {
        let mut s = self.lock();
        self.give_token(&mut s);
        let k = s.filled;
        let mut r = s.core.put(k, item);
        if r.is_ok() {
            s.filled += 1;
            let g = s.generation;
            if s.filled >= s.live.min(self.size) {
                self.fire(&mut s);
            } else {
                while s.generation == g {
                    s = self.wait(s);
                }
            }
            r = s.outcome.clone();
            if r.is_ok() {
                s.core.take(k, out);
            }
        }
        drop(self.take_token(s));
        r
    }
}

impl<C: Core> Slots for Lockstep<C> {
    fn size(&self) -> usize {
        self.size
    }
    fn begin(&self, slots: usize, threads: usize) {
        let mut s = self.lock();
        s.live = slots.min(self.size);
        s.filled = 0;
        s.free = threads.max(1);
        s.items = 0;
        s.generation = 0;
    }
    fn enter(&self) {
        drop(self.take_token(self.lock()));
    }
    fn leave(&self) {
        let mut s = self.lock();
        s.live = s.live.saturating_sub(1);
        self.give_token(&mut s);
        if s.filled > 0 && s.filled >= s.live {
            self.fire(&mut s);
        }
    }
    fn counts(&self) -> (u64, u64) {
        let s = self.lock();
        (s.generation, s.items)
    }
}

/// A batchable method built for a batched run: per-flight methods that share one [`Lockstep`],
/// and that lockstep for the scheduler.
pub struct Batched {
    pub factory: crate::Factory,
    pub slots: Arc<dyn Slots>,
}

impl Batched {
    /// The batched method over `core` in batches of `size`: `make` builds one flight's method
    /// around the shared lockstep.
    pub fn over<C: Core + 'static>(
        core: C,
        size: usize,
        make: impl Fn(Arc<Lockstep<C>>) -> Box<dyn crate::DepthMethod> + Send + Sync + 'static,
    ) -> Batched {
        let ls = Lockstep::new(core, size);
        let shared = ls.clone();
        let factory: crate::Factory = Arc::new(move || Ok(make(shared.clone())));
        Batched { factory, slots: ls }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Doubles each input; records the batch sizes it ran.
    struct Double {
        input: Vec<f32>,
        output: Vec<f32>,
        sizes: Arc<Mutex<Vec<usize>>>,
    }

    impl Core for Double {
        type Item<'a> = f32;
        fn put(&mut self, k: usize, item: &f32) -> Result<(), String> {
            if item.is_nan() {
                return Err("NaN in".into());
            }
            self.input[k] = *item;
            Ok(())
        }
        fn run(&mut self, n: usize) -> Result<(), String> {
            self.sizes.lock().unwrap().push(n);
            if self.input[..n].contains(&-1.0) {
                return Err("minus one".into());
            }
            for k in 0..n {
                self.output[k] = 2.0 * self.input[k];
            }
            Ok(())
        }
        fn take(&mut self, k: usize, out: &mut Vec<f32>) {
            out.clear();
            out.push(self.output[k]);
        }
    }

    fn double(b: usize) -> (Arc<Lockstep<Double>>, Arc<Mutex<Vec<usize>>>) {
        let sizes = Arc::new(Mutex::new(Vec::new()));
        let core = Double {
            input: vec![0.0; b],
            output: vec![0.0; b],
            sizes: sizes.clone(),
        };
        (Lockstep::new(core, b), sizes)
    }

    /// Slots of `ticks[i]` ticks each on their own threads: every slot gets its own doubled value
    /// back each tick, and the batches hold every slot still flying.
    #[test]
    fn every_slot_gets_its_own_output_and_batches_hold_every_live_slot() {
        let (ls, sizes) = double(3);
        let ticks = [4usize, 2, 3];
        ls.begin(3, 2);
        std::thread::scope(|sc| {
            for (slot, &n) in ticks.iter().enumerate() {
                let ls = ls.clone();
                sc.spawn(move || {
                    ls.enter();
                    let mut out = Vec::new();
                    for t in 0..n {
                        let x = (10 * slot + t) as f32;
                        ls.estimate(&x, &mut out).unwrap();
                        assert_eq!(out, vec![2.0 * x]);
                    }
                    ls.leave();
                });
            }
        });
        assert_eq!(*sizes.lock().unwrap(), vec![3, 3, 2, 1]);
        assert_eq!(ls.counts(), (4, 9));
    }

    #[test]
    fn a_failed_batch_fails_every_flight_in_it_and_a_bad_input_only_its_own() {
        let (ls, _) = double(2);
        ls.begin(2, 1);
        let results = std::thread::scope(|sc| {
            let hs: Vec<_> = [-1.0f32, 5.0]
                .into_iter()
                .map(|x| {
                    let ls = ls.clone();
                    sc.spawn(move || {
                        ls.enter();
                        let r = ls.estimate(&x, &mut Vec::new());
                        ls.leave();
                        r
                    })
                })
                .collect();
            hs.into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<_>>()
        });
        assert!(
            results
                .iter()
                .all(|r| r.as_ref().unwrap_err() == "minus one")
        );
        let (ls, _) = double(2);
        ls.begin(1, 1);
        ls.enter();
        assert_eq!(
            ls.estimate(&f32::NAN, &mut Vec::new()).unwrap_err(),
            "NaN in"
        );
        let mut out = Vec::new();
        ls.estimate(&1.5, &mut out).unwrap();
        assert_eq!(out, vec![3.0]);
        ls.leave();
    }
}
