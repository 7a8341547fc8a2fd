//! The step's thread team: a fixed set of helper threads that wait *awake* between the
//! parallel loops of consecutive steps.
//!
//! A step runs two to four short parallel loops (0.1-1 ms each on the paper's run) with
//! serial parts between them. A rayon worker that finds no work yields for about 20 us and
//! then sleeps, and waking it costs 30-140 us on the 2-core build machine; a loop's last
//! task alone leaves one worker idle for longer than that, so at two threads the step paid
//! 4.3 thread switches per step (docs/performance_history.md). The team's helpers instead keep
//! polling (yielding the core to any other runnable thread) for [`AWAKE`] after each loop,
//! and only then sleep: the busy-wait policy of OpenMP runtimes.
//!
//! Work is handed out in items, each thread claiming from its own contiguous segment of the
//! items first (so that consecutive loops give a thread the same particles) and then from
//! the others', and every result is stored by item index, so results never depend on the
//! number of threads or on who ran what.
//! A loop run from inside a team's task runs serially on that thread.

use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Segments of a job (threads beyond this many share them), inline: a job is made for
/// every loop.
const MAX_SEGMENTS: usize = 16;
/// Items per thread from which a loop is split into segments.
const SEGMENT_MIN_ITEMS: usize = 8;

/// How long a helper keeps polling for the next loop before it sleeps.
pub const AWAKE: Duration = Duration::from_millis(2);

/// A team of `threads` threads: the caller of [`Team::run`] and `threads - 1` helpers.
pub struct Team {
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
    /// Held by the [`Team::run`] in progress: one job at a time (a second caller, from
    /// another thread, runs its loop serially instead of waiting).
    busy: Mutex<()>,
}

/// One loop: items `0..n` in one contiguous segment per thread, each claimed through its
/// own counter.
struct Job {
    /// The loop body, its lifetime erased: [`Team::run`] does not return before every
    /// helper has checked out of the job, so the closure outlives every call.
    body: *const (dyn Fn(usize) + Sync),
    /// The first `parts` of these.
    segments: [Segment; MAX_SEGMENTS],
    parts: usize,
    /// Helpers that have not checked out yet.
    pending: AtomicUsize,
    panicked: AtomicBool,
}

/// Items `next..end` of a job, not claimed yet. Thread w claims from segment w first, in
/// ascending order, then from the segments after it: every loop hands the same part of the
/// particle arrays to the same thread (a step's gather and the pass after it, and one step
/// and the next, so the data a thread reads stays in its core's cache), and the threads
/// that finish first take the rest of the others' segments. Two threads claiming from one
/// counter alternated through the arrays instead (docs/performance_history.md).
#[repr(align(128))]
#[derive(Default)]
struct Segment {
    next: AtomicUsize,
    end: usize,
}

struct Shared {
    /// Bumped once per job (and once to stop).
    epoch: AtomicUsize,
    job: AtomicPtr<Job>,
    stop: AtomicBool,
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

thread_local! {
    /// Set while this thread runs a team's item: a loop inside it runs serially.
    static IN_TASK: Cell<bool> = const { Cell::new(false) };
}

impl Team {
    /// A team of `threads` (at least 1; 1 runs every loop on the caller).
    pub fn new(threads: usize) -> Team {
        let shared = Arc::new(Shared {
            epoch: AtomicUsize::new(0),
            job: AtomicPtr::new(std::ptr::null_mut()),
            stop: AtomicBool::new(false),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut helpers = Vec::new();
        for k in 1..threads.max(1) {
            let s = Arc::clone(&shared);
            let spawned = std::thread::Builder::new()
                .name(format!("lavascape-team-{k}"))
                .stack_size(8 << 20)
                .spawn(move || helper(&s, k));
            // Without a helper the loops still run, on fewer threads.
            match spawned {
                Ok(h) => helpers.push(h),
                Err(_) => break,
            }
        }
        Team {
            shared,
            helpers,
            busy: Mutex::new(()),
        }
    }

    /// The team for the current rayon pool's thread count (`--threads`).
    pub fn for_current_pool() -> Team {
        Team::new(rayon::current_num_threads())
    }

    /// Threads that run a loop, the caller included.
    pub fn threads(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Calls `body(i)` once for every i in `0..n`, spread over the team; returns when all
    /// calls have returned. A panic in any call is raised again here once the others end.
    pub fn run(&self, n: usize, body: &(dyn Fn(usize) + Sync)) {
        if n == 0 {
            return;
        }
        let busy = match self.busy.try_lock() {
            Ok(guard) => Some(guard),
            Err(std::sync::TryLockError::Poisoned(e)) => Some(e.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => None,
        };
        if self.helpers.is_empty() || n == 1 || IN_TASK.get() || busy.is_none() {
            (0..n).for_each(body);
            return;
        }
        // SAFETY: the erased lifetime is never used past this call (see `Job::body`).
        let body: *const (dyn Fn(usize) + Sync) = unsafe { std::mem::transmute(body) };
        // A short loop is one segment: its data fit in the caches anyway, and with a few
        // items per thread the segments' split balanced worse (the paper scene's `--quick`
        // run, 4 items per loop, took 4 % longer at two threads).
        let parts = if n >= SEGMENT_MIN_ITEMS * self.threads() {
            self.threads().min(MAX_SEGMENTS)
        } else {
            1
        };
        let mut segments: [Segment; MAX_SEGMENTS] = Default::default();
        for (w, seg) in segments.iter_mut().take(parts).enumerate() {
            *seg = Segment {
                next: AtomicUsize::new(n * w / parts),
                end: n * (w + 1) / parts,
            };
        }
        let job = Job {
            body,
            segments,
            parts,
            pending: AtomicUsize::new(self.helpers.len()),
            panicked: AtomicBool::new(false),
        };
        let s = &self.shared;
        s.job
            .store(&job as *const Job as *mut Job, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        if s.sleepers.load(Ordering::SeqCst) > 0 {
            let _g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| work(&job, 0)));
        // Every helper checks in and out of every job, so none reads `job` after this.
        while job.pending.load(Ordering::Acquire) > 0 {
            std::thread::yield_now();
        }
        s.job.store(std::ptr::null_mut(), Ordering::SeqCst);
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if job.panicked.load(Ordering::Acquire) {
            panic!("a parallel task of the step panicked");
        }
    }

    /// `f(i)` for every i in `0..n`, in index order.
    pub fn map<O: Send>(&self, n: usize, f: impl Fn(usize) -> O + Sync) -> Vec<O> {
        let out: Vec<Mutex<Option<O>>> = (0..n).map(|_| Mutex::new(None)).collect();
        self.run(n, &|i| {
            let o = f(i);
            *out[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(o);
        });
        out.into_iter()
            .map(|m| {
                m.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .expect("Team::run calls every item")
            })
            .collect()
    }

    /// `f(i, items[i])` for every item, in index order (items such as disjoint `&mut`
    /// slices of the particle arrays).
    pub fn map_items<I: Send, O: Send>(
        &self,
        items: Vec<I>,
        f: impl Fn(usize, I) -> O + Sync,
    ) -> Vec<O> {
        let items: Vec<Mutex<Option<I>>> = items.into_iter().map(|x| Mutex::new(Some(x))).collect();
        self.map(items.len(), |i| {
            let item = items[i]
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
                .expect("each item is taken once");
            f(i, item)
        })
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        let s = &self.shared;
        s.stop.store(true, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        {
            let _g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

/// Claims and runs items until none is left, as worker `w` (the caller is 0).
fn work(job: &Job, w: usize) {
    /// Restores the thread's flag, also when an item panics.
    struct InTask(bool);
    impl Drop for InTask {
        fn drop(&mut self) {
            IN_TASK.set(self.0);
        }
    }
    let _flag = InTask(IN_TASK.replace(true));
    // SAFETY: `Team::run` keeps the closure alive until every helper has checked out.
    let body = unsafe { &*job.body };
    let t = job.parts;
    for k in 0..t {
        let seg = &job.segments[(w + k) % t];
        loop {
            let i = seg.next.fetch_add(1, Ordering::Relaxed);
            if i >= seg.end {
                break;
            }
            body(i);
        }
    }
}

fn helper(s: &Shared, w: usize) {
    let mut seen = 0;
    loop {
        let epoch = wait_for_epoch(s, seen);
        seen = epoch;
        if s.stop.load(Ordering::SeqCst) {
            return;
        }
        let job = s.job.load(Ordering::SeqCst);
        // SAFETY: a new epoch other than the stop one comes with a job that stays alive
        // until this helper decrements `pending`.
        let job = unsafe { &*job };
        if catch_unwind(AssertUnwindSafe(|| work(job, w))).is_err() {
            job.panicked.store(true, Ordering::Release);
        }
        job.pending.fetch_sub(1, Ordering::Release);
    }
}

/// Polls for an epoch other than `seen` for [`AWAKE`], then sleeps until one comes.
fn wait_for_epoch(s: &Shared, seen: usize) -> usize {
    let start = Instant::now();
    loop {
        for _ in 0..32 {
            let e = s.epoch.load(Ordering::SeqCst);
            if e != seen {
                return e;
            }
            std::hint::spin_loop();
        }
        if start.elapsed() > AWAKE {
            break;
        }
        std::thread::yield_now();
    }
    let mut g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
    s.sleepers.fetch_add(1, Ordering::SeqCst);
    loop {
        let e = s.epoch.load(Ordering::SeqCst);
        if e != seen {
            s.sleepers.fetch_sub(1, Ordering::SeqCst);
            return e;
        }
        g = s.wake.wait(g).unwrap_or_else(|e| e.into_inner());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_runs_once_and_results_keep_their_order() {
        for threads in [1, 2, 3] {
            let team = Team::new(threads);
            assert_eq!(team.threads(), threads);
            for n in [0, 1, 7, 1000] {
                let calls: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
                let squares = team.map(n, |i| {
                    calls[i].fetch_add(1, Ordering::Relaxed);
                    i * i
                });
                assert!(calls.iter().all(|c| c.load(Ordering::Relaxed) == 1));
                assert_eq!(squares, (0..n).map(|i| i * i).collect::<Vec<_>>());
            }
        }
    }

    #[test]
    fn items_are_moved_in_and_a_nested_loop_runs_serially() {
        let team = Team::new(2);
        let mut data = vec![0u32; 100];
        let slices: Vec<&mut [u32]> = data.chunks_mut(8).collect();
        let sums = team.map_items(slices, |k, s| {
            for (j, x) in s.iter_mut().enumerate() {
                *x = (k * 8 + j) as u32;
            }
            // Nested: runs on this thread, no deadlock.
            team.map(3, |i| i).iter().sum::<usize>() + k
        });
        assert_eq!(data, (0..100).collect::<Vec<u32>>());
        assert_eq!(sums, (0..13).map(|k| 3 + k).collect::<Vec<_>>());
    }

    #[test]
    fn a_panic_in_a_task_reaches_the_caller_and_the_team_goes_on() {
        let team = Team::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.run(64, &|i| {
                if i == 37 {
                    panic!("task 37");
                }
            })
        }));
        assert!(r.is_err());
        assert_eq!(team.map(4, |i| i + 1), vec![1, 2, 3, 4]);
    }

    #[test]
    fn two_callers_at_once_both_get_every_item() {
        let team = Team::new(2);
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| team.map(2000, |i| i * 2));
            let b = s.spawn(|| team.map(2000, |i| i * 3));
            (a.join(), b.join())
        });
        assert_eq!(a.ok(), Some((0..2000).map(|i| i * 2).collect::<Vec<_>>()));
        assert_eq!(b.ok(), Some((0..2000).map(|i| i * 3).collect::<Vec<_>>()));
    }

    #[test]
    fn each_thread_starts_on_its_own_segment() {
        let team = Team::new(2);
        // Items of 250 us: the caller needs 25 ms for its half, far longer than the helper
        // takes to join, so the helper's first item is the start of the second half (at the
        // end it may take the last items of the first).
        let first_of_helper = AtomicUsize::new(usize::MAX);
        let who: Vec<bool> = team.map(200, |i| {
            std::thread::sleep(Duration::from_micros(250));
            let helper = std::thread::current().name() == Some("lavascape-team-1");
            if helper {
                let _ = first_of_helper.compare_exchange(
                    usize::MAX,
                    i,
                    Ordering::Relaxed,
                    Ordering::Relaxed,
                );
            }
            helper
        });
        assert!(!who[0], "the caller starts at item 0");
        assert_eq!(first_of_helper.load(Ordering::Relaxed), 100);
        assert!(who[100], "the helper starts at item 100");
    }

    #[test]
    fn a_sleeping_helper_wakes_for_the_next_loop() {
        let team = Team::new(2);
        assert_eq!(team.map(10, |i| i).len(), 10);
        // The helper falls asleep once it has polled for AWAKE (later on a loaded machine).
        let start = Instant::now();
        while team.shared.sleepers.load(Ordering::SeqCst) == 0 {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "the helper never slept"
            );
            std::thread::sleep(AWAKE);
        }
        let seen: Vec<String> = team.map(200, |_| {
            std::thread::sleep(Duration::from_micros(50));
            std::thread::current()
                .name()
                .unwrap_or("caller")
                .to_string()
        });
        assert!(
            seen.iter().any(|n| n == "lavascape-team-1"),
            "the helper took part"
        );
    }
}
