//! Reductions over particles that stay on the calling thread for small cases: a tiny FMU
//! stepped thousands of times a second would otherwise spend its time waking rayon workers.

use rayon::prelude::*;

/// Particles per parallel task: below one chunk a pass stays on the calling thread.
pub const CHUNK: usize = 4096;

/// `reduce` over `map(i)` for `i in 0..n`; parallel in chunks of [`CHUNK`] when `n` is larger.
pub fn map_reduce<T, M, R>(n: usize, identity: T, map: M, reduce: R) -> T
where
    T: Send + Sync + Copy,
    M: Fn(usize) -> T + Sync + Send,
    R: Fn(T, T) -> T + Sync + Send,
{
    if n <= CHUNK {
        (0..n).map(&map).fold(identity, &reduce)
    } else {
        (0..n)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(&map)
            .reduce(|| identity, &reduce)
    }
}
