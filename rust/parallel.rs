//! The thread pool of the core's parallel work (the pairs of a sequence, the rows of a warp).
//!
//! A process forked after a rayon pool started inherits the pool's bookkeeping but none of its
//! threads, so work sent to it would wait forever. The pool is therefore keyed by the process id:
//! a forked child builds its own on first use, and parallel work never hangs after `fork`.

use std::sync::{Arc, Mutex};

use rayon::{ThreadPool, ThreadPoolBuilder};

static POOL: Mutex<Option<(u32, Arc<ThreadPool>)>> = Mutex::new(None);

/// This process's pool (`RAYON_NUM_THREADS` threads, or one per core), built on first use.
fn pool() -> Option<Arc<ThreadPool>> {
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((owner, pool)) = slot.as_ref() {
        if *owner == pid {
            return Some(Arc::clone(pool));
        }
    }
    let pool = Arc::new(ThreadPoolBuilder::new().build().ok()?);
    if let Some(inherited) = slot.replace((pid, Arc::clone(&pool))) {
        // The parent's pool has no threads in this process: dropping it would signal threads that
        // do not exist here, so it is left alone.
        std::mem::forget(inherited);
    }
    Some(pool)
}

/// This process's pool, if one can be built and it has more than one thread; run parallel work
/// in it (`install`, so that its `par_iter`s use it). Otherwise the work is better done serially
/// on the caller's thread: a one-thread pool only adds a hand-over, and makes the callers of
/// several threads (two Python threads, say) wait for each other's work.
pub fn several() -> Option<Arc<ThreadPool>> {
    pool().filter(|pool| pool.current_num_threads() > 1)
}
