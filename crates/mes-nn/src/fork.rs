//! A two-lane fork-join: [`join`] runs two closures, the second on one
//! persistent helper thread when it is free.
//!
//! Why not `rayon::join`: SAC's batch-256 update forks dozens of times, each
//! fork worth 10-250 us of work, and on the project's 2-vCPU VM a rayon
//! join pays a thread wake-up on most of them (the caller sleeps on a latch,
//! the idle worker has gone to sleep). Measured (`PERFORMANCE.md`): the
//! two-thread twin-Q update takes 7.1-7.6 ms with `rayon::join` here and
//! 4.5-4.7 ms with this; one 256^3 product in halves (example
//! `fork_vs_rayon`) 167-187 us under rayon, 131-147 us here, 238-244 us
//! one after the other. The helper spins for [`SPIN_FOR`] after each job
//! before parking, so back-to-back forks find it awake, and the caller takes
//! the job back and runs it itself whenever the helper has not started it
//! by the time the first closure is done: a fork never waits on a sleeping
//! thread.
//!
//! A second caller (another thread, or a nested `join` inside either
//! closure) finds the lane busy and runs both closures in order on its own
//! thread, so `join` never blocks on another `join` and results never
//! depend on which thread ran what.

use std::cell::UnsafeCell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU8, Ordering};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

/// How long the helper stays awake, spinning, after its last job.
pub const SPIN_FOR: Duration = Duration::from_micros(200);

const EMPTY: u8 = 0;
const POSTED: u8 = 1;
const TAKEN: u8 = 2;
const DONE: u8 = 3;

/// The type-erased job: `run(data)` runs the closure stored at `data`.
struct JobRef {
    data: *const (),
    run: unsafe fn(*const ()),
}

struct Lane {
    /// A caller owns the lane from posting until its job is settled.
    busy: AtomicBool,
    /// `EMPTY -> POSTED` (caller), then `POSTED -> TAKEN -> DONE` (helper)
    /// or `POSTED -> EMPTY` (the caller took it back).
    state: AtomicU8,
    job: AtomicPtr<JobRef>,
    /// The helper is about to park or parked: the poster must unpark it.
    sleeping: AtomicBool,
    helper: Option<Thread>,
}

static LANE: OnceLock<Lane> = OnceLock::new();

fn lane() -> &'static Lane {
    LANE.get_or_init(|| {
        let spawned = thread::Builder::new().name("mes-nn-fork".into()).spawn(|| helper_loop(LANE.wait()));
        Lane {
            busy: AtomicBool::new(false),
            state: AtomicU8::new(EMPTY),
            job: AtomicPtr::new(std::ptr::null_mut()),
            sleeping: AtomicBool::new(false),
            helper: spawned.ok().map(|h| h.thread().clone()),
        }
    })
}

fn helper_loop(lane: &'static Lane) {
    loop {
        let mut since = Instant::now();
        let mut spins = 0u32;
        while lane.state.load(Ordering::Acquire) != POSTED {
            std::hint::spin_loop();
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) && since.elapsed() > SPIN_FOR {
                lane.sleeping.store(true, Ordering::SeqCst);
                if lane.state.load(Ordering::SeqCst) != POSTED {
                    thread::park();
                }
                lane.sleeping.store(false, Ordering::SeqCst);
                since = Instant::now();
            }
        }
        if lane.state.compare_exchange(POSTED, TAKEN, Ordering::AcqRel, Ordering::Acquire).is_ok() {
            let job = lane.job.load(Ordering::Acquire);
            // SAFETY: the poster keeps `*job` and its data alive until it
            // sees DONE, and posted it before setting POSTED (acquired above).
            unsafe { ((*job).run)((*job).data) };
            lane.state.store(DONE, Ordering::Release);
        }
    }
}

/// A closure and the slot for its result, on the caller's stack.
struct Job<F, R> {
    f: UnsafeCell<Option<F>>,
    result: UnsafeCell<Option<thread::Result<R>>>,
}

/// # Safety
/// `data` points to a live `Job<F, R>` that no other thread touches until
/// the lane's state says DONE.
unsafe fn run_job<F: FnOnce() -> R, R>(data: *const ()) {
    // SAFETY: as the function's contract says.
    let job = unsafe { &*data.cast::<Job<F, R>>() };
    // SAFETY: only this thread touches the job until DONE.
    let f = unsafe { (*job.f.get()).take() };
    if let Some(f) = f {
        let r = catch_unwind(AssertUnwindSafe(f));
        // SAFETY: as above.
        unsafe { *job.result.get() = Some(r) };
    }
}

/// A posted job; dropping it (also while unwinding from the first closure)
/// takes the job back or waits until the helper has finished it, then
/// frees the lane. The job's closure and result outlive this guard.
struct Posted {
    lane: &'static Lane,
    settled: bool,
    /// Whether the helper ran the job (set by `settle`).
    helper_ran: bool,
}

impl Posted {
    fn settle(&mut self) {
        self.settled = true;
        let lane = self.lane;
        if lane.state.compare_exchange(POSTED, EMPTY, Ordering::AcqRel, Ordering::Acquire).is_err() {
            let mut spins = 0u32;
            while lane.state.load(Ordering::Acquire) != DONE {
                std::hint::spin_loop();
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(4096) {
                    // The helper may be descheduled on a busy machine.
                    thread::yield_now();
                }
            }
            self.helper_ran = true;
            lane.state.store(EMPTY, Ordering::Relaxed);
        }
        lane.busy.store(false, Ordering::Release);
    }
}

impl Drop for Posted {
    fn drop(&mut self) {
        if !self.settled {
            self.settle();
        }
    }
}

/// Runs `a` on this thread and `b` on the helper thread if the lane is
/// free (else after `a`, on this thread), and returns both results. A
/// panic in either closure reaches the caller after both have stopped.
pub fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA,
    B: FnOnce() -> RB + Send,
    RB: Send,
{
    // The helper runs `b` in the caller's product precision.
    let precision = crate::precision();
    join_raw(a, move || crate::with_precision(precision, b))
}

fn join_raw<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA,
    B: FnOnce() -> RB + Send,
    RB: Send,
{
    let lane = lane();
    if lane.helper.is_none() || lane.busy.compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed).is_err() {
        let ra = a();
        return (ra, b());
    }
    let job = Job { f: UnsafeCell::new(Some(b)), result: UnsafeCell::new(None) };
    let job_ref = JobRef { data: std::ptr::from_ref(&job).cast(), run: run_job::<B, RB> };
    lane.job.store(std::ptr::from_ref(&job_ref).cast_mut(), Ordering::Relaxed);
    let mut posted = Posted { lane, settled: false, helper_ran: false };
    lane.state.store(POSTED, Ordering::SeqCst);
    if lane.sleeping.load(Ordering::SeqCst)
        && let Some(helper) = &lane.helper
    {
        helper.unpark();
    }
    let ra = a();
    posted.settle();
    let rb = if posted.helper_ran {
        match job.result.into_inner() {
            Some(Ok(rb)) => rb,
            Some(Err(panic)) => resume_unwind(panic),
            None => unreachable!("the helper ran the job, so it left a result"),
        }
    } else {
        let b = job.f.into_inner().expect("a job taken back was never run");
        b()
    };
    (ra, rb)
}

/// Where to cut a run of pieces of these lengths in two for the two lanes
/// of an element-wise pass: piece `k` at element `at`, `at` a multiple of
/// 16 (one AVX-512 register of f32; it may be 0 or the piece's length), so
/// that about half of all elements come before the cut.
pub(crate) fn half_of(lens: impl IntoIterator<Item = usize> + Clone) -> (usize, usize) {
    let total: usize = lens.clone().into_iter().sum();
    let mut left = total / 32 * 16;
    let mut last = (0, 0);
    for (k, len) in lens.into_iter().enumerate() {
        if left <= len {
            return (k, left);
        }
        left -= len;
        last = (k, len);
    }
    last
}

/// The piece [`half_of`] cuts and the pieces after it (a list it cut
/// holds one at least).
pub(crate) fn split_first<X>(xs: &mut [X]) -> (&mut X, &mut [X]) {
    xs.split_first_mut().expect("a cut falls inside the list")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_half_cut_falls_in_the_piece_that_holds_the_middle() {
        assert_eq!(half_of([100usize]), (0, 48));
        assert_eq!(half_of([10usize, 20, 100]), (2, 34));
        assert_eq!(half_of([64usize, 64]), (0, 64));
        // The twin critics: the cut ends Q1's last weight, a multiple of 16 short of the middle.
        assert_eq!(half_of([15360usize, 256, 65536, 256, 256, 1, 15360, 256, 65536, 256, 256, 1]), (4, 256));
        assert_eq!(half_of(Vec::<usize>::new()), (0, 0));
    }

    #[test]
    fn both_results_come_back_in_order() {
        for i in 0..2000u64 {
            let (x, y) = join(|| i * 2, || i * 3);
            assert_eq!((x, y), (i * 2, i * 3));
        }
    }

    #[test]
    fn the_second_closure_runs_on_the_helper_when_the_first_takes_long() {
        // Other tests may hold the lane for a while (a panic's backtrace is
        // slow to print), so try for up to two seconds.
        let me = thread::current().id();
        let start = Instant::now();
        let mut elsewhere = false;
        while !elsewhere && start.elapsed() < Duration::from_secs(2) {
            let (_, id) = join(|| thread::sleep(Duration::from_millis(2)), || thread::current().id());
            elsewhere = id != me;
        }
        assert!(elsewhere, "the helper never took a job in two seconds");
    }

    #[test]
    fn closures_write_to_disjoint_borrows() {
        let mut left = vec![0u32; 1000];
        let mut right = vec![0u32; 1000];
        for round in 1..100u32 {
            join(|| left.iter_mut().for_each(|v| *v += round), || right.iter_mut().for_each(|v| *v += 2 * round));
        }
        assert!(left.iter().all(|&v| v == 4950) && right.iter().all(|&v| v == 9900));
    }

    #[test]
    fn nested_and_concurrent_joins_run_everything_once() {
        let total: u64 = thread::scope(|s| {
            let handles: Vec<_> = (0..4u64)
                .map(|t| {
                    s.spawn(move || {
                        (0..500u64)
                            .map(|i| {
                                let ((a, b), (c, d)) = join(|| join(|| i, || t), || join(|| 1u64, || 2u64));
                                a + b + c + d
                            })
                            .sum::<u64>()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).sum()
        });
        let expect: u64 = (0..4u64).map(|t| (0..500u64).map(|i| i + t + 3).sum::<u64>()).sum();
        assert_eq!(total, expect);
    }

    #[test]
    fn a_panic_in_the_second_closure_reaches_the_caller_and_frees_the_lane() {
        for _ in 0..10 {
            let caught = catch_unwind(|| join(|| thread::sleep(Duration::from_millis(1)), || panic!("boom")));
            assert!(caught.is_err());
        }
        let caught = catch_unwind(|| join(|| panic!("first"), || 5));
        assert!(caught.is_err());
        assert_eq!(join(|| 1, || 2), (1, 2));
    }
}
