//! The library's own worker threads, for when it is loaded into someone else's process (an FMU,
//! the native C API).
//!
//! A host may unload the library (`FreeLibrary`, `dlclose`) at any time after the last
//! `fmi2FreeInstance`. rayon's global pool never ends its threads, so they would still be
//! running, or spinning before they sleep, in an image that is gone: under Wine the host
//! crashed after `FreeLibrary` in 4 of 6 runs. So the exported functions never use the global
//! pool. The first instance starts a pool of the library's own ([`acquire`]), every exported
//! call runs in it ([`run`]), and freeing the last instance ([`release`]) ends the pool and
//! joins every one of its threads before it returns: when the host unloads the library, none of
//! its threads is left.
//!
//! Joining is done with the threads' own handles (rayon's `ThreadPool` drop only asks the
//! workers to stop, and an exit handler runs while the worker is still inside the library).
//! Pinning the library in memory instead would keep the global pool's threads alive forever,
//! one set for every copy a host loads (fmpy unpacks each simulation into a new folder).
//!
//! The pool has as many threads as rayon's global pool would (`RAYON_NUM_THREADS`, else one per
//! core), and results never depend on the number of threads. Code used from Rust (the CLI, the
//! tests) takes no lease and runs on rayon's global pool as before.

use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

/// The pool while any instance holds a lease on it.
struct Pool {
    pool: Arc<rayon::ThreadPool>,
    threads: Vec<JoinHandle<()>>,
    leases: usize,
}

static POOL: Mutex<Option<Pool>> = Mutex::new(None);

/// Prefix of the pool's thread names (`sph-thermal-0`, ...): tests count the threads by it.
pub const THREAD_NAME: &str = "sph-thermal-";

fn slot() -> MutexGuard<'static, Option<Pool>> {
    // Nothing runs under the lock that could leave the pool half changed.
    POOL.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Takes a lease on the library's pool, starting it if no instance holds one. Every lease is
/// given back with [`release`].
pub fn acquire() -> Result<(), String> {
    let mut slot = slot();
    if let Some(p) = slot.as_mut() {
        p.leases += 1;
        return Ok(());
    }
    let mut threads = Vec::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("{THREAD_NAME}{i}"))
        .spawn_handler(|worker| {
            let mut b = std::thread::Builder::new();
            if let Some(name) = worker.name() {
                b = b.name(name.to_owned());
            }
            if let Some(size) = worker.stack_size() {
                b = b.stack_size(size);
            }
            threads.push(b.spawn(move || worker.run())?);
            Ok(())
        })
        .build()
        .map_err(|e| format!("cannot start the solver's worker threads: {e}"))?;
    *slot = Some(Pool {
        pool: Arc::new(pool),
        threads,
        leases: 1,
    });
    Ok(())
}

/// Gives back a lease. The last one ends the pool and returns only after every one of its
/// threads has exited. Never called from inside [`run`].
pub fn release() {
    let ended = {
        let mut slot = slot();
        match slot.as_mut() {
            Some(p) if p.leases > 1 => {
                p.leases -= 1;
                None
            }
            Some(_) => slot.take(),
            None => None,
        }
    };
    if let Some(Pool { pool, threads, .. }) = ended {
        // The last reference (a call still running on another thread holds its own until it
        // returns): dropping it tells the workers to exit, and they do once idle.
        drop(pool);
        for t in threads {
            let _ = t.join();
        }
    }
}

/// Runs `f` in the library's pool (the calling thread waits), or in place when no instance
/// holds a lease. A panic in `f` comes back to the caller.
pub fn run<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let pool = slot().as_ref().map(|p| Arc::clone(&p.pool));
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// A value taken to a worker thread by [`run_unsend`].
struct Handover<T>(T);

// SAFETY: see `run_unsend`: only one thread touches the value at a time.
unsafe impl<T> Send for Handover<T> {}

impl<T> Handover<T> {
    fn into_inner(self) -> T {
        self.0
    }
}

/// [`run`] for a closure and result that are not `Send` (an FMI instance holds the importer's
/// pointers).
///
/// # Safety
/// The calling thread waits in this function until `f` has finished, so `f` and its result
/// are used by one thread at a time, as if the caller had made the call from the worker; what
/// the caller must guarantee is that `f` depends on no thread-local state of the calling thread
/// (the importer's logger is called on its own thread: the FMI layer holds messages until the
/// call returns).
pub unsafe fn run_unsend<R>(f: impl FnOnce() -> R) -> R {
    let f = Handover(f);
    run(move || Handover(f.into_inner()())).into_inner()
}

/// Whether the library's pool is running (an instance holds a lease).
pub fn pool_running() -> bool {
    slot().is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pool's threads by name, from the kernel's list of this process's threads.
    #[cfg(target_os = "linux")]
    fn pool_threads() -> usize {
        std::fs::read_dir("/proc/self/task")
            .expect("/proc/self/task lists this process's threads")
            .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
            .filter(|name| name.starts_with(THREAD_NAME))
            .count()
    }

    /// [`pool_threads`] once it reaches `want`, or after 5 s what it is: a new worker names
    /// itself from its own thread, so the count can trail the pool's start for a moment.
    #[cfg(target_os = "linux")]
    fn pool_threads_settled(want: usize) -> usize {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        loop {
            let n = pool_threads();
            if n == want || std::time::Instant::now() > until {
                return n;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// One test drives the pool (it is process-wide): leases count, calls run on its workers,
    /// and the last release leaves no thread behind.
    #[test]
    fn the_last_release_joins_every_thread() {
        assert!(!pool_running());
        assert_eq!(run(rayon::current_thread_index), None, "no lease: in place");
        acquire().unwrap();
        acquire().unwrap();
        let n = run(rayon::current_num_threads);
        assert!(n >= 1);
        assert!(run(rayon::current_thread_index).is_some(), "on a worker");
        // A parallel sum inside gives the same as in place.
        let sum: u64 = run(|| {
            use rayon::prelude::*;
            (0..100_000u64).into_par_iter().sum()
        });
        assert_eq!(sum, (0..100_000u64).sum());
        #[cfg(target_os = "linux")]
        assert_eq!(pool_threads_settled(n), n);
        release();
        assert!(pool_running(), "one lease left");
        release();
        assert!(!pool_running());
        #[cfg(target_os = "linux")]
        assert_eq!(pool_threads(), 0, "threads left after the last release");
        // A new lease starts a new pool.
        acquire().unwrap();
        assert!(run(rayon::current_thread_index).is_some());
        release();
        #[cfg(target_os = "linux")]
        assert_eq!(pool_threads(), 0);
    }
}
