//! A persistent pool of worker threads for the solve, so a frame costs no allocation
//! (Bevy's `par_iter` allocates its scope's tasks every frame) and no thread spawn.
//!
//! The pool runs one job at a time: `run(parts, f)` calls `f(part)` once for every part
//! in `0..parts`, on the workers and the calling thread, and returns when all are done.
//! Threads wait on a condition variable between jobs (futex-based on Linux: no
//! allocation); after `prepare` they spin for at most half a millisecond instead, so the
//! next job starts on all threads at once.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A job's function with its lifetime erased. It is only called while [`Workers::run`]
/// (which holds the real reference) waits for every worker to let go of it.
#[derive(Clone, Copy)]
struct Job {
    run: *const (dyn Fn(usize) + Sync),
    parts: usize,
}

// SAFETY: the pointee is `Sync`, and `Workers::run` keeps it alive while any worker
// holds the pointer (see `State::active`).
unsafe impl Send for Job {}

#[derive(Default)]
struct State {
    /// Bumped for every job.
    generation: u64,
    /// Bumped by `prepare`: workers wake and spin briefly for the coming job.
    ready: u64,
    /// The job being run, `None` between jobs.
    job: Option<Job>,
    /// Workers that hold the job's pointer.
    active: usize,
    /// The pool is being dropped.
    exit: bool,
}

struct Shared {
    state: Mutex<State>,
    /// Wakes the workers for a job (or for exit).
    wake: Condvar,
    /// Wakes the caller when the last part or worker is done.
    done: Condvar,
    /// The next part to hand out.
    next: AtomicUsize,
    /// Parts not finished yet (atomic, so finishing a part takes no lock).
    pending: AtomicUsize,
    /// A part panicked.
    panicked: AtomicBool,
    /// `State::generation`, readable without the lock (for spinning).
    published: AtomicU64,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panicking part is caught, so the lock is never poisoned by one; recover
        // anyway rather than cascade.
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Takes parts of `job` until none is left.
    fn work(&self, job: Job) {
        loop {
            let part = self.next.fetch_add(1, Ordering::Relaxed);
            if part >= job.parts {
                return;
            }
            // SAFETY: `run` waits for `pending == 0 && active == 0` before the
            // reference behind `job.run` ends.
            let f = unsafe { &*job.run };
            if catch_unwind(AssertUnwindSafe(|| f(part))).is_err() {
                self.panicked.store(true, Ordering::Relaxed);
            }
            if self.pending.fetch_sub(1, Ordering::AcqRel) == 1 {
                // The last part: wake the caller (under the lock, so the wake-up is not
                // lost between its check and its wait).
                let _state = self.lock();
                self.done.notify_all();
            }
        }
    }
}

/// The pool: `threads - 1` workers plus the calling thread.
pub(crate) struct Workers {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl Workers {
    /// A pool that runs jobs on `threads` threads in all (the caller included).
    pub fn new(threads: usize) -> Self {
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            wake: Condvar::new(),
            done: Condvar::new(),
            next: AtomicUsize::new(0),
            pending: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            published: AtomicU64::new(0),
        });
        let handles = (1..threads.max(1))
            .filter_map(|index| {
                let shared = Arc::clone(&shared);
                std::thread::Builder::new()
                    .name(format!("ik worker {index}"))
                    .spawn(move || worker(&shared))
                    .ok()
            })
            .collect();
        Self { shared, handles }
    }

    /// Threads that run a job, the caller included.
    #[cfg(test)]
    pub fn threads(&self) -> usize {
        self.handles.len() + 1
    }

    /// Wakes the workers ahead of a [`Workers::run`] that follows shortly: they spin
    /// (for at most `SPIN`) instead of sleeping, so the job starts on all threads at once.
    /// Waking a sleeping thread can take a good part of a millisecond on a virtual
    /// machine.
    pub fn prepare(&self) {
        if self.handles.is_empty() {
            return;
        }
        {
            let mut state = self.shared.lock();
            state.ready = state.ready.wrapping_add(1);
        }
        self.shared.wake.notify_all();
    }

    /// Calls `f(part)` for every part in `0..parts` across the pool; returns when all
    /// have returned. Panics (after all parts are done) if one of them panicked.
    /// `&mut self`: one job at a time.
    pub fn run(&mut self, parts: usize, f: &(dyn Fn(usize) + Sync)) {
        if self.handles.is_empty() || parts <= 1 {
            (0..parts).for_each(f);
            return;
        }
        // SAFETY: only the lifetime is erased; this function does not return before
        // every worker has dropped the pointer (the wait below).
        let run: *const (dyn Fn(usize) + Sync) = unsafe {
            core::mem::transmute::<&(dyn Fn(usize) + Sync), &'static (dyn Fn(usize) + Sync)>(f)
        };
        let job = Job { run, parts };
        {
            let mut state = self.shared.lock();
            self.shared.next.store(0, Ordering::Relaxed);
            self.shared.pending.store(parts, Ordering::Relaxed);
            self.shared.panicked.store(false, Ordering::Relaxed);
            state.generation = state.generation.wrapping_add(1);
            state.job = Some(job);
            self.shared
                .published
                .store(state.generation, Ordering::Release);
        }
        self.shared.wake.notify_all();
        self.shared.work(job);
        let mut state = self.shared.lock();
        while self.shared.pending.load(Ordering::Acquire) > 0 || state.active > 0 {
            state = self
                .shared
                .done
                .wait(state)
                .unwrap_or_else(|poisoned| poisoned.into_inner());
        }
        state.job = None;
        drop(state);
        let panicked = self.shared.panicked.load(Ordering::Relaxed);
        assert!(!panicked, "an IK solve panicked on a worker thread");
    }
}

/// How long a prepared worker spins for the job before sleeping again.
const SPIN: Duration = Duration::from_micros(500);

fn worker(shared: &Shared) {
    let (mut seen, mut seen_ready) = (0, 0);
    loop {
        let job = {
            let mut state = shared.lock();
            while state.generation == seen && state.ready == seen_ready && !state.exit {
                state = shared
                    .wake
                    .wait(state)
                    .unwrap_or_else(|poisoned| poisoned.into_inner());
            }
            if state.exit {
                return;
            }
            seen_ready = state.ready;
            if state.generation == seen {
                // Prepared: spin until the job is published (or give up).
                drop(state);
                let start = Instant::now();
                while shared.published.load(Ordering::Acquire) == seen && start.elapsed() < SPIN {
                    core::hint::spin_loop();
                }
                continue;
            }
            seen = state.generation;
            // The job may already be over (the others finished it): wait for the next.
            let Some(job) = state.job else { continue };
            state.active += 1;
            job
        };
        shared.work(job);
        let mut state = shared.lock();
        state.active -= 1;
        if state.active == 0 {
            shared.done.notify_all();
        }
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        self.shared.lock().exit = true;
        self.shared.wake.notify_all();
        for handle in self.handles.drain(..) {
            let _ = handle.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_part_runs_once_per_job() {
        let mut workers = Workers::new(3);
        assert_eq!(workers.threads(), 3);
        for parts in [0, 1, 2, 7, 64] {
            let counts: Vec<AtomicU64> = (0..parts).map(|_| AtomicU64::new(0)).collect();
            for round in 0..50 {
                if round % 2 == 0 {
                    workers.prepare();
                }
                workers.run(parts, &|part| {
                    counts[part].fetch_add(1, Ordering::Relaxed);
                });
            }
            assert!(counts.iter().all(|c| c.load(Ordering::Relaxed) == 50));
        }
    }

    #[test]
    fn a_panicking_part_is_reported_and_the_pool_still_works() {
        let mut workers = Workers::new(2);
        let result = catch_unwind(AssertUnwindSafe(|| {
            workers.run(4, &|part| assert_ne!(part, 2, "part 2 fails"));
        }));
        assert!(result.is_err());
        let sum = AtomicU64::new(0);
        workers.run(8, &|part| {
            sum.fetch_add(part as u64, Ordering::Relaxed);
        });
        assert_eq!(sum.load(Ordering::Relaxed), 28);
    }
}
