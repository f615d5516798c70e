//! Admission control and scheduling for solver work: at most `workers` pieces of work on
//! the blocking pool at once, at most `queue` more waiting, an immediate refusal past
//! that, and short work never stuck behind long work.
//!
//! Work is admitted with [`Workers::try_admit_in`] (never waits), then waits its turn with
//! [`Ticket::start`], and runs on the blocking pool holding the [`Running`] slot (or, for
//! an exact solve of at most 4 contacts, inline on the runtime thread that received it,
//! holding a slot all the same), so the number of busy cores stays bounded.
//!
//! # Fairness
//!
//! Work comes in two [`Lane`]s. *Short* work is an exact solve (on `/v1/solve`, and the
//! optimum of a load update) or an EP solve on `/v1/solve` whose generations the cost
//! model ([`crate::ep::Cost`]) estimates cheap ([`crate::intake::lane_of_ep`]); *long* work is a job's
//! evolution, or an EP solve with expensive generations. Under the default policy,
//! [`Fairness::Reserve`], `workers` slots take any work and `workers` more are kept for
//! short work: short work never waits for long work, only (rarely) for other short
//! work, and the operating system shares the cores between its thread and the long
//! runs' for the millisecond it takes. So there are at most `workers` long runs and
//! `2 workers` solver threads at once; long work pays nothing while nobody waits.
//!
//! Under [`Fairness::Yield`] there are no reserved slots: a free worker goes to the
//! oldest waiting short work first, then to long work that gave its worker back, then to
//! the oldest new long work; and long work gives its worker back between two
//! generations whenever short work waits ([`Running::should_yield`]), queueing again
//! ahead of the long work not yet started ([`Running::yield_slot`]). That keeps the
//! solver threads at `workers`, but short work waits for the end of a generation, which
//! at 48 contacts (null space, a population of 2 d) is tens of milliseconds: measured
//! side by side (BENCHMARKS.md, "Fair workers") it misses the few-milliseconds target
//! that reserved slots meet, which is why they are the default.
//!
//! Under both, a slice is at least one generation (so yielding work always progresses),
//! and a short EP solve still running after [`SHORT_WORK_BUDGET`] gives its slot to
//! waiting short work between generations and queues again behind it, so a short
//! solve the cost model misjudged cannot hold short work up. [`Fairness::Off`] is the
//! first-come-first-served pool without yields, for the comparison in
//! `benches/fairness.rs`. A job's wall-time limit keeps counting while it waits.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use prometheus_client::metrics::counter::Counter;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, oneshot};

use super::config::Fairness;
/// Which kind of work a piece of solver work is, for the scheduler: decided by the
/// intake of the request ([`crate::intake::Admitted::lane`]).
pub use crate::intake::Lane;

/// A short EP solve that has held its worker this long (its stop criterion not met yet)
/// gives it to waiting short work between generations, and queues again behind it.
pub const SHORT_WORK_BUDGET: Duration = Duration::from_millis(5);

/// How many nice levels the solver threads run above the process's own (a lower
/// priority: Linux weighs 5 levels at about a third of the CPU share).
const SOLVER_NICENESS: i32 = 5;

/// Runs solver work on the blocking pool, on a thread that yields its core to the async
/// runtime's threads. They read bodies and write answers and streams, in microseconds;
/// at the same priority a runtime thread woken on a core where a solver runs waited
/// for the rest of the solver's time slice, which held a batch's first result 2-4 ms
/// (BENCHMARKS.md, "Batches over HTTP"). The pool's solver threads compete with each
/// other as before, all at the same lower priority. The exact solves of at most 4
/// contacts that run inline on a runtime thread ([`super::handlers`]) keep its priority:
/// under a flood of them, long work gets about a quarter of a contended core instead of
/// half, which is short work first, as the lanes intend.
///
/// Nothing in the server calls `tokio::task::block_in_place`, which would hand a
/// runtime core to a blocking-pool thread, possibly one lowered here: keep it so.
pub fn spawn_solver<T: Send + 'static>(
    work: impl FnOnce() -> T + Send + 'static,
) -> tokio::task::JoinHandle<T> {
    tokio::task::spawn_blocking(move || {
        lower_this_threads_priority();
        work()
    })
}

/// Once per blocking-pool thread (Linux's nice value is per thread; a thread cannot
/// raise it back without privilege, and needs not: it stays a solver thread).
fn lower_this_threads_priority() {
    thread_local! {
        static LOWERED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }
    if LOWERED.get() {
        return;
    }
    LOWERED.set(true);
    #[cfg(target_os = "linux")]
    {
        // SAFETY: nice reads only its argument. It adds to the calling thread's nice
        // value on Linux (a server started at nice 10 runs its solvers at 15), and a
        // refusal (a sandbox's filter) leaves the priority as it was.
        unsafe {
            libc::nice(SOLVER_NICENESS);
        }
    }
}

/// The worker pool: its bounds, its queue and its policy.
#[derive(Debug, Clone)]
pub struct Workers {
    pool: Arc<Pool>,
}

#[derive(Debug)]
struct Pool {
    /// One permit per admitted piece of work, running or waiting.
    admitted: Arc<Semaphore>,
    /// One permit per admitted piece of long work: `workers + queue`, so that long work
    /// never takes the admission places of the reserved slots, and short work is still
    /// admitted when jobs fill the queue.
    long_admitted: Arc<Semaphore>,
    slots: Mutex<Slots>,
    /// Short work waiting for a slot: what long work reads before each generation.
    short_waiting: AtomicUsize,
    /// Times long work gave its worker back (`grasp_force_worker_yields_total`).
    yields: Counter,
    workers: usize,
    /// Slots only short work may take ([`Fairness::Reserve`]); zero otherwise.
    reserved: usize,
    queue: usize,
    fairness: Fairness,
    /// The `--debug-stall-ms` test hook.
    #[cfg(feature = "test-hooks")]
    stall: Duration,
}

#[derive(Debug)]
struct Slots {
    free: usize,
    reserved_free: usize,
    /// Oldest first; which one a freed slot goes to is [`Slots::next_waiter`]'s choice.
    waiters: VecDeque<Waiter>,
    next_id: u64,
}

#[derive(Debug)]
struct Waiter {
    id: u64,
    lane: Lane,
    /// Long work that gave its worker back and waits to resume.
    resuming: bool,
    grant: oneshot::Sender<Slot>,
}

/// One worker slot, given back to the pool (to the next waiter) when dropped.
#[derive(Debug)]
struct Slot {
    pool: Arc<Pool>,
    reserved: bool,
    /// False for a slot that never reached its waiter (it is handed on instead).
    armed: bool,
}

/// The admission places a piece of work holds: one of all, and for long work one of the
/// long work's.
#[derive(Debug)]
struct Admission {
    _all: OwnedSemaphorePermit,
    _long: Option<OwnedSemaphorePermit>,
}

/// Admitted work waiting for a worker.
#[derive(Debug)]
pub struct Ticket {
    admitted: Admission,
    pool: Arc<Pool>,
    lane: Lane,
    resuming: bool,
}

/// Work holding a worker; dropping it frees the worker and the admission.
#[derive(Debug)]
pub struct Running {
    _admitted: Admission,
    _slot: Slot,
    pool: Arc<Pool>,
    lane: Lane,
    /// When this slice got its worker.
    started: Instant,
    /// A slice after the first (the work gave its worker back and has it again).
    #[cfg(feature = "test-hooks")]
    resumed: bool,
}

impl Workers {
    /// A pool of `workers` (at least one) and `queue` waiting places under `fairness`.
    pub fn with_fairness(workers: usize, queue: usize, fairness: Fairness) -> Workers {
        let workers = workers.max(1);
        let reserved = if fairness.reserves_slots() {
            workers
        } else {
            0
        };
        Workers {
            pool: Arc::new(Pool {
                admitted: Arc::new(Semaphore::new(workers + reserved + queue)),
                long_admitted: Arc::new(Semaphore::new(workers + queue)),
                slots: Mutex::new(Slots {
                    free: workers,
                    reserved_free: reserved,
                    waiters: VecDeque::new(),
                    next_id: 0,
                }),
                short_waiting: AtomicUsize::new(0),
                yields: Counter::default(),
                workers,
                reserved,
                queue,
                fairness,
                #[cfg(feature = "test-hooks")]
                stall: Duration::ZERO,
            }),
        }
    }

    /// With the `--debug-stall-ms` test hook: see [`Running::debug_stall`].
    #[cfg(feature = "test-hooks")]
    pub fn with_stall(self, stall: Duration) -> Workers {
        self.set_up(|pool| Pool { stall, ..pool })
    }

    /// Counting its yields in `yields` (the metrics registry's counter).
    pub fn counting_yields(self, yields: Counter) -> Workers {
        self.set_up(|pool| Pool { yields, ..pool })
    }

    fn set_up(self, change: impl FnOnce(Pool) -> Pool) -> Workers {
        let pool = Arc::try_unwrap(self.pool).expect("set up before the pool is shared");
        Workers {
            pool: Arc::new(change(pool)),
        }
    }

    /// Admits long work (a job) if a worker or a queue place is free; `None` means
    /// answer 503 now.
    pub fn try_admit(&self) -> Option<Ticket> {
        self.try_admit_in(Lane::Long)
    }

    /// Admits work of `lane` if a worker or a queue place is free; `None` means answer
    /// 503 now.
    pub fn try_admit_in(&self, lane: Lane) -> Option<Ticket> {
        let long = match lane {
            Lane::Long => Some(self.pool.long_admitted.clone().try_acquire_owned().ok()?),
            Lane::Short => None,
        };
        let all = self.pool.admitted.clone().try_acquire_owned().ok()?;
        Some(self.ticket(
            Admission {
                _all: all,
                _long: long,
            },
            lane,
        ))
    }

    /// Admits long work, waiting for a place: only for work already accepted from a
    /// client whose admission was lost, never for new requests.
    pub async fn admit(&self) -> Ticket {
        let long = self
            .pool
            .long_admitted
            .clone()
            .acquire_owned()
            .await
            .expect("the admission semaphore is never closed");
        let all = self
            .pool
            .admitted
            .clone()
            .acquire_owned()
            .await
            .expect("the admission semaphore is never closed");
        self.ticket(
            Admission {
                _all: all,
                _long: Some(long),
            },
            Lane::Long,
        )
    }

    fn ticket(&self, admitted: Admission, lane: Lane) -> Ticket {
        Ticket {
            admitted,
            pool: self.pool.clone(),
            lane,
            resuming: false,
        }
    }

    pub fn capacity(&self) -> usize {
        self.pool.workers
    }

    pub fn queue_capacity(&self) -> usize {
        self.pool.queue
    }

    /// Workers running solver code now (reserved short-work slots included).
    pub fn busy(&self) -> usize {
        let slots = self.pool.lock();
        self.pool.workers + self.pool.reserved - slots.free - slots.reserved_free
    }

    /// Admitted work waiting for a worker (long work that gave its worker back included).
    pub fn queued(&self) -> usize {
        let pool = &self.pool;
        let admitted =
            pool.workers + pool.reserved + pool.queue - pool.admitted.available_permits();
        admitted.saturating_sub(self.busy())
    }

    /// Short work waiting for a worker.
    pub fn short_queued(&self) -> usize {
        self.pool.short_waiting.load(Ordering::Relaxed)
    }

    /// Times long work has given its worker back to short work.
    #[cfg(test)]
    fn yields(&self) -> u64 {
        self.pool.yields.get()
    }
}

impl Pool {
    fn lock(&self) -> MutexGuard<'_, Slots> {
        // The scheduler's state stays consistent at every step a panic could interrupt.
        self.slots
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn prioritises_short(&self) -> bool {
        self.fairness.serves_short_first()
    }

    /// A slot back from work that stopped: to the next waiter allowed on it, or free.
    fn release(self: &Arc<Self>, reserved: bool) {
        let mut slots = self.lock();
        loop {
            let Some(index) = slots.next_waiter(reserved, self.prioritises_short()) else {
                if reserved {
                    slots.reserved_free += 1;
                } else {
                    slots.free += 1;
                }
                return;
            };
            let waiter = slots.waiters.remove(index).expect("the index is in range");
            if waiter.lane == Lane::Short {
                self.short_waiting.fetch_sub(1, Ordering::Relaxed);
            }
            let slot = Slot {
                pool: self.clone(),
                reserved,
                armed: true,
            };
            match waiter.grant.send(slot) {
                Ok(()) => return,
                // Its waiter has gone (and is removing itself): hand the slot on.
                Err(mut slot) => slot.armed = false,
            }
        }
    }

    /// Takes a free slot for `lane` at once, if one is free.
    fn try_take(self: &Arc<Self>, slots: &mut Slots, lane: Lane) -> Option<Slot> {
        // A free general slot means nobody waits for one (a freed slot goes to a waiter
        // first); a free reserved slot may coexist with long waiters, which cannot take it.
        let reserved = if lane == Lane::Short && slots.reserved_free > 0 {
            slots.reserved_free -= 1;
            true
        } else if slots.free > 0 {
            slots.free -= 1;
            false
        } else {
            return None;
        };
        Some(Slot {
            pool: self.clone(),
            reserved,
            armed: true,
        })
    }

    /// Waits for a slot for `lane`.
    async fn acquire(self: &Arc<Self>, lane: Lane, resuming: bool) -> Slot {
        let (id, granted) = {
            let mut slots = self.lock();
            if let Some(slot) = self.try_take(&mut slots, lane) {
                return slot;
            }
            let (grant, granted) = oneshot::channel();
            let id = slots.next_id;
            slots.next_id += 1;
            slots.waiters.push_back(Waiter {
                id,
                lane,
                resuming,
                grant,
            });
            if lane == Lane::Short {
                self.short_waiting.fetch_add(1, Ordering::Relaxed);
            }
            (id, granted)
        };
        // If this future is dropped while waiting, the waiter leaves the queue; a slot
        // already granted to it is dropped with the channel, which gives it back.
        let leave = LeaveQueue { pool: self, id };
        let slot = granted
            .await
            .expect("a waiter's channel is dropped only by granting it a slot");
        std::mem::forget(leave);
        slot
    }

    /// A waiter whose future was dropped leaves the queue.
    fn leave(&self, id: u64) {
        let mut slots = self.lock();
        if let Some(index) = slots.waiters.iter().position(|waiter| waiter.id == id) {
            let waiter = slots.waiters.remove(index).expect("the index is in range");
            if waiter.lane == Lane::Short {
                self.short_waiting.fetch_sub(1, Ordering::Relaxed);
            }
        }
    }
}

impl Slots {
    /// Which waiter a freed slot goes to: with priority, the oldest short work, then the
    /// oldest resuming long work, then the oldest long work; without, the oldest. A
    /// reserved slot goes to short work only.
    fn next_waiter(&self, reserved: bool, prioritise: bool) -> Option<usize> {
        let short = || {
            self.waiters
                .iter()
                .position(|waiter| waiter.lane == Lane::Short)
        };
        if reserved {
            return short();
        }
        if !prioritise {
            return (!self.waiters.is_empty()).then_some(0);
        }
        short()
            .or_else(|| self.waiters.iter().position(|waiter| waiter.resuming))
            .or_else(|| (!self.waiters.is_empty()).then_some(0))
    }
}

/// Removes a waiter from the queue when its future is dropped.
struct LeaveQueue<'a> {
    pool: &'a Pool,
    id: u64,
}

impl Drop for LeaveQueue<'_> {
    fn drop(&mut self) {
        self.pool.leave(self.id);
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        if self.armed {
            self.pool.release(self.reserved);
        }
    }
}

impl Ticket {
    /// Waits for a free worker.
    pub async fn start(self) -> Running {
        let slot = self.pool.acquire(self.lane, self.resuming).await;
        Running {
            _admitted: self.admitted,
            _slot: slot,
            pool: self.pool,
            lane: self.lane,
            started: Instant::now(),
            #[cfg(feature = "test-hooks")]
            resumed: self.resuming,
        }
    }
}

impl Running {
    /// The test hook: on the blocking thread, before the solver starts its first
    /// slice, sleep for the configured stall (nothing when it is zero), ignoring every
    /// cancellation, as solver code stuck in a long step would. Work on the blocking
    /// pool only: an exact solve small enough to run on its runtime thread is never
    /// stalled (a stall there would stall the runtime).
    #[cfg(feature = "test-hooks")]
    pub fn debug_stall(&self) {
        if !self.resumed && !self.pool.stall.is_zero() {
            std::thread::sleep(self.pool.stall);
        }
    }

    /// Whether this work should give its worker back now, between two generations:
    /// short work is waiting, and this is long work under [`Fairness::Yield`], or short
    /// work past its [`SHORT_WORK_BUDGET`]. One atomic load while nobody waits.
    pub fn should_yield(&self) -> bool {
        let fairness = self.pool.fairness;
        if !fairness.serves_short_first() || self.pool.short_waiting.load(Ordering::Relaxed) == 0 {
            return false;
        }
        match self.lane {
            Lane::Long => fairness.long_work_yields(),
            Lane::Short => self.started.elapsed() >= SHORT_WORK_BUDGET,
        }
    }

    /// Gives the worker back (to the waiting short work) and keeps the admission: the
    /// ticket waits for a worker again in its lane, long work ahead of long work not yet
    /// started, short work behind the short work waiting.
    pub fn yield_slot(self) -> Ticket {
        self.pool.yields.inc();
        let Running {
            _admitted: admitted,
            _slot: slot,
            pool,
            lane,
            ..
        } = self;
        drop(slot);
        Ticket {
            admitted,
            pool,
            lane,
            resuming: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether `future` is still pending after the runtime has had a chance to run it.
    async fn pending<T>(future: &mut (impl Future<Output = T> + Unpin)) -> bool {
        tokio::select! {
            biased;
            _ = future => false,
            () = tokio::task::yield_now() => true,
        }
    }

    impl Workers {
        fn new(workers: usize, queue: usize) -> Workers {
            Workers::with_fairness(workers, queue, Fairness::Yield)
        }
    }

    #[tokio::test]
    async fn refuses_work_past_workers_and_queue() {
        let workers = Workers::new(1, 1);
        let first = workers.try_admit().expect("a worker is free").start().await;
        let second = workers.try_admit().expect("the queue has room");
        assert_eq!((workers.busy(), workers.queued()), (1, 1));
        assert!(workers.try_admit().is_none(), "both full: refused at once");
        drop(first);
        let _second = second.start().await;
        assert_eq!((workers.busy(), workers.queued()), (1, 0));
        assert!(workers.try_admit().is_some());
    }

    #[tokio::test]
    async fn a_freed_worker_goes_to_short_work_before_older_long_work() {
        let workers = Workers::new(1, 4);
        let job = workers.try_admit().expect("free").start().await;
        let mut queued_job = Box::pin(workers.try_admit().expect("room").start());
        assert!(pending(&mut queued_job).await);
        let mut solve = Box::pin(workers.try_admit_in(Lane::Short).expect("room").start());
        assert!(pending(&mut solve).await);
        assert_eq!((workers.queued(), workers.short_queued()), (2, 1));
        drop(job);
        let solve = solve.await;
        assert!(pending(&mut queued_job).await, "the long work still waits");
        drop(solve);
        let _job = queued_job.await;
        assert_eq!((workers.busy(), workers.queued()), (1, 0));
    }

    #[tokio::test]
    async fn long_work_yields_to_short_work_and_resumes_before_new_long_work() {
        let workers = Workers::new(1, 4);
        let job = workers.try_admit().expect("free").start().await;
        assert!(!job.should_yield(), "nobody waits");
        let mut newer_job = Box::pin(workers.try_admit().expect("room").start());
        assert!(pending(&mut newer_job).await);
        assert!(!job.should_yield(), "long work does not yield to long work");
        let mut solve = Box::pin(workers.try_admit_in(Lane::Short).expect("room").start());
        assert!(pending(&mut solve).await);
        assert!(job.should_yield());
        let mut resumed = Box::pin(job.yield_slot().start());
        let solve = solve.await;
        assert_eq!(workers.yields(), 1);
        assert!(
            !solve.should_yield(),
            "short work within its budget keeps its worker"
        );
        assert!(pending(&mut resumed).await);
        drop(solve);
        let _resumed = resumed.await;
        assert!(pending(&mut newer_job).await, "the yielded job came first");
    }

    #[tokio::test]
    async fn a_waiter_that_gives_up_leaves_the_queue() {
        let workers = Workers::new(1, 4);
        let job = workers.try_admit().expect("free").start().await;
        let mut solve = Box::pin(workers.try_admit_in(Lane::Short).expect("room").start());
        assert!(pending(&mut solve).await);
        assert!(job.should_yield());
        drop(solve);
        assert_eq!((workers.queued(), workers.short_queued()), (0, 0));
        assert!(!job.should_yield(), "nobody waits any more");
        drop(job);
        assert_eq!(workers.busy(), 0);
        // Every slot came back: a full pool again.
        let _again = workers.try_admit().expect("free").start().await;
        assert_eq!(workers.busy(), 1);
    }

    #[tokio::test]
    async fn without_fairness_work_is_served_in_order_and_never_yields() {
        let workers = Workers::with_fairness(1, 4, Fairness::Off);
        let job = workers.try_admit().expect("free").start().await;
        let mut queued_job = Box::pin(workers.try_admit().expect("room").start());
        assert!(pending(&mut queued_job).await);
        let mut solve = Box::pin(workers.try_admit_in(Lane::Short).expect("room").start());
        assert!(pending(&mut solve).await);
        assert!(!job.should_yield());
        drop(job);
        let _job = queued_job.await;
        assert!(pending(&mut solve).await, "first come, first served");
    }

    #[tokio::test]
    async fn short_work_past_its_budget_gives_way_to_waiting_short_work() {
        let workers = Workers::with_fairness(1, 4, Fairness::Reserve);
        let first = workers
            .try_admit_in(Lane::Short)
            .expect("free")
            .start()
            .await;
        let second = workers
            .try_admit_in(Lane::Short)
            .expect("free")
            .start()
            .await;
        let mut third = Box::pin(workers.try_admit_in(Lane::Short).expect("room").start());
        assert!(
            pending(&mut third).await,
            "the reserved slot and the worker are taken"
        );
        std::thread::sleep(SHORT_WORK_BUDGET);
        assert!(first.should_yield(), "past its budget, short work waits");
        let mut again = Box::pin(first.yield_slot().start());
        let third = third.await;
        assert!(pending(&mut again).await);
        drop(third);
        let again = again.await;
        assert!(!again.should_yield(), "a fresh slice, nobody waiting");
        drop((again, second));
        assert_eq!(workers.busy(), 0);
    }

    #[tokio::test]
    async fn reserved_slots_take_short_work_while_long_work_holds_every_worker() {
        let workers = Workers::with_fairness(1, 1, Fairness::Reserve);
        let _job = workers.try_admit().expect("free").start().await;
        let mut queued_job = Box::pin(workers.try_admit().expect("room").start());
        assert!(
            pending(&mut queued_job).await,
            "long work cannot take a reserved slot"
        );
        let solve = workers
            .try_admit_in(Lane::Short)
            .expect("room")
            .start()
            .await;
        assert!(!_job.should_yield(), "no yields under reservation");
        assert_eq!(workers.busy(), 2);
        assert!(workers.try_admit_in(Lane::Short).is_none(), "queue full");
        drop(solve);
        assert!(pending(&mut queued_job).await);
    }

    #[tokio::test]
    async fn long_work_never_takes_the_admission_places_of_the_reserved_slots() {
        let workers = Workers::with_fairness(2, 3, Fairness::Reserve);
        let long: Vec<Ticket> = (0..5)
            .map(|_| workers.try_admit().expect("workers + queue places"))
            .collect();
        assert!(
            workers.try_admit().is_none(),
            "long work is bounded by workers + queue"
        );
        // Short work is still admitted, into the places the reserved slots keep.
        let short = workers.try_admit_in(Lane::Short).expect("a reserved place");
        drop(short);
        drop(long);
        assert!(workers.try_admit().is_some());
    }
}
