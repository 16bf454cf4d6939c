//! Work shared between the calling thread and one worker pool per process: the batch calls
//! of `Vehicle` and the steps of `EnvBatch`, all run without the GIL.

use rayon::ThreadPool;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// Runs `kernel` on every task, on the calling thread and `pool.current_num_threads() − 1`
/// workers, each claiming the next unclaimed task.
///
/// The caller starts at once rather than handing everything to the pool and waiting for its
/// sleeping threads to wake, which on a 2-core VM takes about as long as the workers save on a
/// 1000-row batch; workers that wake late find fewer tasks, or none.
pub fn share<T: Send>(pool: &ThreadPool, tasks: Vec<T>, kernel: &(impl Fn(T) + Sync)) {
    let tasks: Vec<Mutex<Option<T>>> = tasks.into_iter().map(|t| Mutex::new(Some(t))).collect();
    let next = AtomicUsize::new(0);
    let work = || {
        while let Some(slot) = tasks.get(next.fetch_add(1, Ordering::Relaxed)) {
            let task = slot.lock().unwrap_or_else(PoisonError::into_inner).take();
            if let Some(task) = task {
                kernel(task);
            }
        }
    };
    pool.in_place_scope(|scope| {
        for _ in 1..pool.current_num_threads() {
            scope.spawn(|_| work());
        }
        work();
    });
}

/// The worker pool of the batch calls, one per process.
pub mod pool {
    use std::sync::{Arc, Mutex, PoisonError};

    use rayon::{ThreadPool, ThreadPoolBuilder};

    /// (process id, pool): a forked child (`multiprocessing`) inherits the parent's pool
    /// without its threads, and builds its own.
    static POOL: Mutex<Option<(u32, Arc<ThreadPool>)>> = Mutex::new(None);

    /// The pool of this process: `RAYON_NUM_THREADS` threads, default one per core; None if
    /// no thread can be started (the caller then works alone).
    pub fn get() -> Option<Arc<ThreadPool>> {
        let mut slot = POOL.lock().unwrap_or_else(PoisonError::into_inner);
        let pid = std::process::id();
        if let Some((owner, pool)) = slot.as_ref()
            && *owner == pid
        {
            return Some(Arc::clone(pool));
        }
        // The threads of an inherited pool do not exist here: never touch (or drop) it.
        std::mem::forget(slot.take());
        let pool = ThreadPoolBuilder::new()
            .thread_name(|i| format!("drift-rc-{i}"))
            .build()
            .ok()
            .map(Arc::new)?;
        *slot = Some((pid, Arc::clone(&pool)));
        Some(pool)
    }
}
