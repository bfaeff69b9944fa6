//! The one parallel helper of the crate: a batch cut into contiguous parts, run on a pool
//! of worker threads that lives as long as the process. Every batch operation (stroke
//! averages, vehicle stepping, the RL batch) goes through [`map_parts`]; each row of a batch
//! is independent of the others, so the results do not depend on the thread count.
//!
//! The pool is started on first use with one thread fewer than the cores (the calling
//! thread takes a part too), so that a call costs a wake-up, not a thread spawn: at a batch
//! of 16 a spawn would cost as much as the physics. A process forked after the pool started
//! (multiprocessing's fork) gets a pool of its own on its first call.

use std::collections::VecDeque;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock};

/// The number of threads to use for a request of `requested` (0: all cores). The core
/// count is read once: asking the system costs file reads (cgroup limits) on every call.
pub fn thread_count(requested: usize) -> usize {
    match requested {
        0 => cores(),
        t => t,
    }
}

fn cores() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |t| t.get()))
}

/// A unit of work for the pool. Its borrows are erased to `'static` by [`map_parts`],
/// which does not return before every job it queued has finished.
type Job = Box<dyn FnOnce() + Send + 'static>;

/// The worker threads and their queue.
struct Pool {
    /// The threads that started (none if the system refused them all).
    workers: AtomicUsize,
    queue: Mutex<Queue>,
    ready: Condvar,
    /// Jobs queued and not yet taken, read by workers that poll before they sleep and by
    /// callers that take their own jobs back.
    pending: AtomicUsize,
}

/// The jobs waiting for a worker, and how many workers sleep (a job for workers that poll
/// needs no wake-up call).
struct Queue {
    /// Each job with the address of its call's latch, by which the caller finds its own.
    jobs: VecDeque<(usize, Job)>,
    sleeping: usize,
}

/// How long an idle worker polls for the next job before it sleeps, and only if its last
/// wait was shorter than this; it yields its core between polls. Waking a sleeping thread
/// took some 90 us on the Intel VM where this pool was first tuned, as long as stepping 16
/// vehicles, so a worker that polled for 2 ms caught every call of a training loop (SB3
/// PPO's policy forward included) and cut the environment's share of PPO's wall time from
/// 12.5 % to 9 % with torch on one thread. But torch at its default thread count (two on
/// this machine: AMD EPYC, 2 vCPU) wants both cores between two steps, and the polling
/// worker held one: PPO on the hover config (16 environments) ran at 2,300 to 2,600
/// steps/s with every default, the environment taking 45 to 50 % of the wall time, against
/// 4,700 to 6,100 with torch or the environment on one thread. Between two steps of that
/// loop a worker waits some 700 us (the policy, VecNormalize, VecMonitor); between two calls
/// of a stepping loop at batch 256 and more, or two stroke cycles of one call, less than
/// this. So a worker polls only while the calls come that quickly, and otherwise sleeps at
/// once; a caller runs the parts that no worker has started yet itself ([`Pool::take_back`]),
/// so a late or crowded-out worker costs a call at most its time on one thread. In one
/// quiet round PPO then ran at 6,245 steps/s with every default, 5,966 with the environment
/// on one thread, 5,371 with torch on one and 4,985 with both; with another process busy on
/// one core, torch on one thread and the environment at its default went from 2,424-2,490
/// to 5,736-5,798 (paired rounds), and the stepping loops at batch 256 to 4096 sped up by a
/// median 7 to 55 %.
const SPIN: std::time::Duration = std::time::Duration::from_micros(250);

/// How long a caller polls (yielding the core) for the parts that workers are running
/// before it sleeps: the parts of a batch end within microseconds of each other unless a
/// worker lost its core, and a sleeping caller costs a wake-up more.
const WAIT_SPIN: std::time::Duration = std::time::Duration::from_millis(2);

/// Polls `done` for up to `limit`, yielding the core between polls (to another thread of
/// the process, torch's, or of another): whether it came true.
fn poll(done: impl Fn() -> bool, limit: std::time::Duration) -> bool {
    let start = std::time::Instant::now();
    while !done() {
        if start.elapsed() >= limit {
            return false;
        }
        std::thread::yield_now();
    }
    true
}

thread_local! {
    /// Whether this thread is one of the pool's: a part run there that calls
    /// [`map_parts`] again runs its parts itself rather than wait on its own pool.
    static IN_POOL: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

impl Pool {
    /// Starts up to `workers` threads; one that the system refuses is left out (with none,
    /// the callers run every part themselves).
    fn start(workers: usize) -> Arc<Self> {
        let pool = Arc::new(Pool {
            workers: AtomicUsize::new(0),
            queue: Mutex::new(Queue { jobs: VecDeque::new(), sleeping: 0 }),
            ready: Condvar::new(),
            pending: AtomicUsize::new(0),
        });
        for i in 0..workers {
            let worker = Arc::clone(&pool);
            let started = std::thread::Builder::new().name(format!("flapmav-{i}")).spawn(move || {
                IN_POOL.with(|p| p.set(true));
                let mut waited = std::time::Duration::ZERO;
                loop {
                    let idle = std::time::Instant::now();
                    let job = worker.take(waited);
                    waited = idle.elapsed();
                    job();
                }
            });
            if started.is_ok() {
                pool.workers.fetch_add(1, Ordering::Relaxed);
            }
        }
        pool
    }

    /// The process's pool (a new one after a fork: the parent's threads are not in the child).
    fn get() -> Arc<Self> {
        static POOL: Mutex<Option<(u32, Arc<Pool>)>> = Mutex::new(None);
        let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
        let pid = std::process::id();
        match &*pool {
            Some((owner, p)) if *owner == pid => Arc::clone(p),
            _ => {
                let p = Pool::start(cores().saturating_sub(1).max(1));
                *pool = Some((pid, Arc::clone(&p)));
                p
            }
        }
    }

    fn push(&self, tag: usize, jobs: Vec<Job>) {
        let n = jobs.len();
        let mut queue = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        queue.jobs.extend(jobs.into_iter().map(|j| (tag, j)));
        self.pending.fetch_add(n, Ordering::Release);
        if queue.sleeping > 0 {
            self.ready.notify_all();
        }
    }

    /// One of the jobs of the call tagged `tag` (the address of its latch) that no worker
    /// has taken yet, for the caller to run itself.
    fn take_back(&self, tag: usize) -> Option<Job> {
        if self.pending.load(Ordering::Acquire) == 0 {
            return None;
        }
        let mut queue = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        let at = queue.jobs.iter().position(|(t, _)| *t == tag)?;
        let (_, job) = queue.jobs.remove(at)?;
        self.pending.fetch_sub(1, Ordering::Release);
        Some(job)
    }

    /// The next job, for a worker whose last wait for one lasted `waited` (polling only
    /// after a short wait: see [`SPIN`]).
    fn take(&self, waited: std::time::Duration) -> Job {
        if waited < SPIN {
            poll(|| self.pending.load(Ordering::Acquire) > 0, SPIN);
        }
        let mut queue = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some((_, job)) = queue.jobs.pop_front() {
                self.pending.fetch_sub(1, Ordering::Release);
                return job;
            }
            queue.sleeping += 1;
            queue = self.ready.wait(queue).unwrap_or_else(|e| e.into_inner());
            queue.sleeping -= 1;
        }
    }
}

/// Work that can be cut in two at a row: slices, tuples of them, and output buffers that
/// hold rows.
pub trait Split: Sized + Send {
    /// The number of rows.
    fn rows(&self) -> usize;
    /// The rows before `row`, and the rest.
    fn split_at(self, row: usize) -> (Self, Self);
}

impl<T: Send> Split for &mut [T] {
    fn rows(&self) -> usize {
        self.len()
    }
    fn split_at(self, row: usize) -> (Self, Self) {
        self.split_at_mut(row)
    }
}

impl<T: Sync> Split for &[T] {
    fn rows(&self) -> usize {
        self.len()
    }
    fn split_at(self, row: usize) -> (Self, Self) {
        <[T]>::split_at(self, row)
    }
}

impl<A: Split, B: Split> Split for (A, B) {
    fn rows(&self) -> usize {
        self.0.rows()
    }
    fn split_at(self, row: usize) -> (Self, Self) {
        let (a0, a1) = self.0.split_at(row);
        let (b0, b1) = self.1.split_at(row);
        ((a0, b0), (a1, b1))
    }
}

/// Cuts `work` into at most `threads` (0: all cores) contiguous parts, each a whole
/// multiple of `align` rows but the last, runs `f` on every part, the first on this thread
/// and the others on the pool, and returns the results in row order. A panic in `f` is
/// propagated once every part has finished.
pub fn map_parts<S: Split, R: Send>(work: S, threads: usize, align: usize, f: impl Fn(S) -> R + Sync) -> Vec<R> {
    let align = align.max(1);
    let part = (work.rows().div_ceil(align).div_ceil(thread_count(threads)) * align).max(1);
    let mut parts = Vec::new();
    let mut rest = work;
    while rest.rows() > part {
        let (head, tail) = rest.split_at(part);
        parts.push(head);
        rest = tail;
    }
    parts.push(rest);
    if parts.len() == 1 || IN_POOL.with(|p| p.get()) {
        return parts.into_iter().map(f).collect();
    }
    let pool = Pool::get();
    if pool.workers.load(Ordering::Relaxed) == 0 {
        return parts.into_iter().map(f).collect();
    }
    let mut parts = parts.into_iter();
    let first = parts.next().expect("at least one part");
    let f = &f;
    let queued = parts.len();
    // Each job stores its result in its slot and then counts itself done: its last act.
    let slots: Arc<Mutex<Vec<Option<std::thread::Result<R>>>>> =
        Arc::new(Mutex::new((0..queued).map(|_| None).collect()));
    let latch = Arc::new(Latch::new(queued));
    let jobs: Vec<Job> = parts
        .enumerate()
        .map(|(i, part)| {
            let (slots, latch) = (Arc::clone(&slots), Arc::clone(&latch));
            let job: Box<dyn FnOnce() + Send + '_> = Box::new(move || {
                let result = panic::catch_unwind(AssertUnwindSafe(|| f(part)));
                slots.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(result);
                latch.count_down();
            });
            // SAFETY: the job borrows `f` and its part of `work`, which outlive this call.
            // The call does not return (nor unwind) before every job has counted itself
            // done, after its last use of them; what a job drops later (its handles on the
            // latch and the slots, emptied by then) borrows nothing.
            #[allow(unsafe_code)]
            unsafe {
                std::mem::transmute::<Box<dyn FnOnce() + Send + '_>, Job>(job)
            }
        })
        .collect();
    let tag = Arc::as_ptr(&latch) as usize;
    pool.push(tag, jobs);
    let mine = panic::catch_unwind(AssertUnwindSafe(|| f(first)));
    // Parts that no worker has started yet are run here (a worker may be asleep or without
    // a core); only the running ones are waited for.
    while let Some(job) = pool.take_back(tag) {
        job();
    }
    latch.wait();
    let theirs = std::mem::take(&mut *slots.lock().unwrap_or_else(|e| e.into_inner()));
    std::iter::once(Some(mine))
        .chain(theirs)
        .map(|r| match r.expect("every part reported") {
            Ok(value) => value,
            Err(payload) => panic::resume_unwind(payload),
        })
        .collect()
}

/// A count of jobs still running, which the caller waits on: polling first (the parts of a
/// batch end within microseconds of each other), then asleep (see [`WAIT_SPIN`]).
struct Latch {
    left: AtomicUsize,
    /// Whether the caller sleeps (the last job then wakes it).
    sleeping: Mutex<bool>,
    done: Condvar,
}

impl Latch {
    fn new(jobs: usize) -> Self {
        Latch { left: AtomicUsize::new(jobs), sleeping: Mutex::new(false), done: Condvar::new() }
    }

    fn count_down(&self) {
        if self.left.fetch_sub(1, Ordering::AcqRel) == 1 && *self.sleeping.lock().unwrap_or_else(|e| e.into_inner()) {
            self.done.notify_all();
        }
    }

    fn wait(&self) {
        poll(|| self.left.load(Ordering::Acquire) == 0, WAIT_SPIN);
        let mut sleeping = self.sleeping.lock().unwrap_or_else(|e| e.into_inner());
        while self.left.load(Ordering::Acquire) > 0 {
            *sleeping = true;
            sleeping = self.done.wait(sleeping).unwrap_or_else(|e| e.into_inner());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_cover_the_rows_in_order_and_respect_the_alignment() {
        for (rows, threads, align) in [(0, 3, 1), (1, 4, 1), (10, 3, 1), (17, 2, 8), (64, 3, 8), (5, 0, 1)] {
            let mut data: Vec<usize> = (0..rows).collect();
            let parts = map_parts(&mut data[..], threads, align, |p: &mut [usize]| {
                p.iter_mut().for_each(|x| *x *= 2);
                p.len()
            });
            assert_eq!(parts.iter().sum::<usize>(), rows);
            assert!(parts.len() <= thread_count(threads).max(1));
            assert!(parts[..parts.len() - 1].iter().all(|&n| n % align == 0), "{parts:?}");
            assert_eq!(data, (0..rows).map(|x| 2 * x).collect::<Vec<_>>());
        }
    }

    #[test]
    fn a_panic_in_a_part_reaches_the_caller_after_every_part_has_run() {
        // Four parts of 16 rows; the second, which a worker runs, fails.
        let mut rows: Vec<(usize, bool)> = (0..64).map(|i| (i, false)).collect();
        let caught = panic::catch_unwind(AssertUnwindSafe(|| {
            map_parts(&mut rows[..], 4, 1, |part: &mut [(usize, bool)]| {
                part.iter_mut().for_each(|row| row.1 = true);
                assert!(part[0].0 != 16, "a part failed");
            })
        }));
        assert!(caught.is_err());
        assert!(rows.iter().all(|row| row.1), "every part ran before the panic was passed on");
        // The pool still works.
        let sums = map_parts(&mut rows[..], 2, 1, |part: &mut [(usize, bool)]| part.iter().map(|r| r.0).sum::<usize>());
        assert_eq!(sums.iter().sum::<usize>(), (0..64).sum::<usize>());
    }

    #[test]
    fn a_part_may_call_map_parts_again() {
        let mut data: Vec<usize> = (0..40).collect();
        let sums = map_parts(&mut data[..], 2, 1, |p: &mut [usize]| {
            map_parts(&mut p[..], 2, 1, |q: &mut [usize]| q.iter().sum::<usize>()).iter().sum::<usize>()
        });
        assert_eq!(sums.iter().sum::<usize>(), (0..40).sum::<usize>());
    }

    #[test]
    fn callers_on_several_threads_get_their_own_parts_back() {
        // Four callers share the pool; each may run queued parts itself, but only its own.
        std::thread::scope(|scope| {
            for caller in 0..4usize {
                scope.spawn(move || {
                    for round in 0..500usize {
                        let mut data: Vec<usize> = (0..64).map(|i| i + caller + round).collect();
                        let sums = map_parts(&mut data[..], 4, 1, |p: &mut [usize]| {
                            p.iter_mut().for_each(|x| *x += 1);
                            p.iter().sum::<usize>()
                        });
                        assert_eq!(sums.len(), 4);
                        assert_eq!(sums.iter().sum::<usize>(), (0..64).map(|i| i + caller + round + 1).sum::<usize>());
                        assert_eq!(data, (0..64).map(|i| i + caller + round + 1).collect::<Vec<_>>());
                    }
                });
            }
        });
    }

    #[test]
    fn tuples_split_together() {
        let (mut a, b) = (vec![0; 7], (0..7).collect::<Vec<i32>>());
        map_parts((&mut a[..], &b[..]), 3, 1, |(a, b): (&mut [i32], &[i32])| {
            a.iter_mut().zip(b).for_each(|(x, y)| *x = -y);
        });
        assert_eq!(a, vec![0, -1, -2, -3, -4, -5, -6]);
    }
}
