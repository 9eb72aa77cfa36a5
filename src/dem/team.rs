//! A team of threads that stays awake between the phases of a step.
//!
//! A DEM step is four short parallel phases (kick and drift, pairs, walls,
//! gather), 50-600 us each on the impact bench, ten thousand times over. A
//! work-stealing pool puts its idle workers to sleep between phases, and
//! waking them costs about as much as a phase (measured: 2 threads used 82%
//! of 2 cores, the rest waiting for wake-ups). The team's workers spin for a
//! while after each phase, then yield, then park, so back-to-back phases
//! start at once and an idle world costs nothing.
//!
//! Work is handed out as owned jobs in a fixed list; whichever thread takes
//! a job, its result lands in that job's place, so results never depend on
//! the number of threads or on who ran what. Each thread starts on its own
//! contiguous segment of the list, so in phase after phase the same grains
//! go to the same core and stay in its cache (measured on the 20k impact
//! bench, 2 threads: 3.05 -> 2.63 s, medians of 7 interleaved 3000-step
//! runs, against one shared counter); a thread done early helps the others.

use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::*};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle worker spins, then yields, before it parks.
const SPIN: Duration = Duration::from_micros(50);
const YIELD: Duration = Duration::from_millis(2);

/// The task of an epoch, called once on every thread with its index (0 = the caller).
type Task = dyn Fn(usize) + Sync;

struct Shared {
    /// the task of the current epoch: valid from the epoch's bump until
    /// `running` is back at zero (the dispatcher waits for that)
    task: Mutex<Option<&'static Task>>,
    epoch: AtomicUsize,
    running: AtomicUsize,
    sleepers: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
    park: Mutex<()>,
    wake: Condvar,
}

/// The caller's thread plus `threads - 1` workers.
pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl Team {
    /// A team of `threads` (at least 1; 1 runs everything on the caller's thread).
    pub fn new(threads: usize) -> Team {
        let shared = Arc::new(Shared {
            task: Mutex::new(None),
            epoch: AtomicUsize::new(0),
            running: AtomicUsize::new(0),
            sleepers: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            park: Mutex::new(()),
            wake: Condvar::new(),
        });
        let workers = (1..threads.max(1))
            .map(|k| {
                let s = shared.clone();
                std::thread::Builder::new()
                    .name(format!("dem-{k}"))
                    .spawn(move || worker(&s, k))
                    .expect("could not start a DEM worker thread")
            })
            .collect();
        Team { shared, workers }
    }

    /// Threads in the team, the caller's included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Run `f` on every thread of the team at once; returns when all are done.
    /// A panic in any of them is raised here, after all have finished.
    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        let s = &*self.shared;
        // SAFETY: the reference is only used by workers between the epoch
        // bump below and their decrement of `running`, and this function does
        // not return (nor unwind) before `running` is zero, so `f` outlives
        // every use.
        let task: &'static Task =
            unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync + '_), &'static Task>(f) };
        *s.task.lock().unwrap() = Some(task);
        s.running.store(self.workers.len(), SeqCst);
        s.epoch.fetch_add(1, SeqCst);
        if s.sleepers.load(SeqCst) > 0 {
            let _g = s.park.lock().unwrap();
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| f(0)));
        let t0 = Instant::now();
        while s.running.load(Acquire) != 0 {
            if t0.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        *s.task.lock().unwrap() = None;
        if let Err(e) = mine {
            resume_unwind(e);
        }
        if s.panicked.swap(false, SeqCst) {
            panic!("a DEM worker thread panicked");
        }
    }

    /// Apply `f` to every job, spread over the team; results in job order.
    pub fn map<J: Send, R: Send>(&self, jobs: Vec<J>, f: impl Fn(J) -> R + Sync) -> Vec<R> {
        if self.workers.is_empty() || jobs.len() <= 1 {
            return jobs.into_iter().map(f).collect();
        }
        let n = jobs.len();
        let slots: Vec<Mutex<Option<J>>> = jobs.into_iter().map(|j| Mutex::new(Some(j))).collect();
        let out: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
        // each thread owns one contiguous segment of the jobs and starts
        // there, so the same data stays in the same core's cache from phase
        // to phase; a thread done with its own segment helps with the others
        let t = self.threads();
        let seg = |s: usize| (s * n / t, (s + 1) * n / t);
        let next: Vec<AtomicUsize> = (0..t).map(|s| AtomicUsize::new(seg(s).0)).collect();
        self.run(&|me| {
            for s in (0..t).map(|d| (me + d) % t) {
                let end = seg(s).1;
                loop {
                    let k = next[s].fetch_add(1, Relaxed);
                    if k >= end {
                        break;
                    }
                    let job = slots[k]
                        .lock()
                        .unwrap()
                        .take()
                        .expect("each job is taken once");
                    let r = f(job);
                    *out[k].lock().unwrap() = Some(r);
                }
            }
        });
        out.into_iter()
            .map(|m| m.into_inner().unwrap().expect("every job ran"))
            .collect()
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, SeqCst);
        {
            let _g = self.shared.park.lock().unwrap();
            self.shared.wake.notify_all();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Team({} threads)", self.threads())
    }
}

fn worker(s: &Shared, me: usize) {
    let mut seen = 0;
    loop {
        let t0 = Instant::now();
        loop {
            if s.stop.load(Acquire) {
                return;
            }
            let e = s.epoch.load(Acquire);
            if e != seen {
                seen = e;
                break;
            }
            let idle = t0.elapsed();
            if idle < SPIN {
                std::hint::spin_loop();
            } else if idle < YIELD {
                std::thread::yield_now();
            } else {
                let g = s.park.lock().unwrap();
                s.sleepers.fetch_add(1, SeqCst);
                let g = if s.epoch.load(SeqCst) == seen && !s.stop.load(SeqCst) {
                    s.wake.wait(g).unwrap()
                } else {
                    g
                };
                s.sleepers.fetch_sub(1, SeqCst);
                drop(g);
            }
        }
        let task = s
            .task
            .lock()
            .unwrap()
            .expect("a task is set for every epoch");
        if catch_unwind(AssertUnwindSafe(|| task(me))).is_err() {
            s.panicked.store(true, SeqCst);
        }
        s.running.fetch_sub(1, Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_keeps_job_order_and_reuses_the_team() {
        for threads in [1, 2, 3] {
            let team = Team::new(threads);
            for round in 0..200 {
                let jobs: Vec<u64> = (0..37).map(|k| k * 1000 + round).collect();
                let out = team.map(jobs, |x| x * 2 + 1);
                let want: Vec<u64> = (0..37).map(|k| (k * 1000 + round) * 2 + 1).collect();
                assert_eq!(out, want);
            }
        }
    }

    #[test]
    fn parked_workers_wake_up() {
        let team = Team::new(2);
        assert_eq!(team.map(vec![1, 2, 3], |x| x + 1), vec![2, 3, 4]);
        std::thread::sleep(YIELD + Duration::from_millis(20)); // the worker parks
        assert_eq!(team.map(vec![4, 5, 6], |x| x + 1), vec![5, 6, 7]);
    }

    #[test]
    fn a_panic_in_a_job_reaches_the_caller() {
        let team = Team::new(2);
        let r = catch_unwind(AssertUnwindSafe(|| {
            team.map((0..64).collect::<Vec<i32>>(), |x| {
                if x == 40 {
                    panic!("job 40");
                }
                x
            })
        }));
        assert!(r.is_err());
        // and the team still works
        assert_eq!(team.map(vec![1, 2], |x| x * 3), vec![3, 6]);
    }
}
