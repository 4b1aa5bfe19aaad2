//! Reductions over particles that stay on the calling thread for small cases: a tiny FMU
//! stepped thousands of times a second would otherwise spend its time waking rayon workers.

use rayon::prelude::*;

/// Particles per parallel task: below one chunk a pass stays on the calling thread.
pub const CHUNK: usize = 4096;

/// Pair sums kept per lane by the passes that run over whole runs of neighbour candidates
/// (`CellList::runs`): eight lanes fill an AVX-512 register of f64, two of AVX2.
pub const LANES: usize = 8;

/// The lanes' sums added pairwise in one fixed order, so a pass gives the same bits whatever
/// vector width it was compiled for.
#[inline(always)]
pub fn lane_sum(acc: &[f64; LANES]) -> f64 {
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// Walks the candidates `range` (of arrays `len` long) [`LANES`] at a time: `chunk(acc, j,
/// live)` for each whole chunk from `j`, the last one with only `live` lanes in the run (the
/// lanes past its end read the next particles, to be switched off), and `tail(acc, lane, j)`
/// one candidate at a time where a chunk would pass the arrays' end.
///
/// Used by the wall pass only: the closures must be inlined into the calling pass, which is
/// compiled for the processor's vector units, and one the inliner leaves out of line is built
/// for the baseline. Continuity's chunk loop put through this helper ran three times slower so
/// (and as a macro 5 to 10 % slower, by layout), which is why the continuity, force and energy
/// passes keep their own copies of this loop.
#[inline(always)]
pub fn over_run<A>(
    acc: &mut A,
    range: std::ops::Range<usize>,
    len: usize,
    mut chunk: impl FnMut(&mut A, usize, usize),
    mut tail: impl FnMut(&mut A, usize, usize),
) {
    let mut j = range.start;
    while j < range.end && j + LANES <= len {
        chunk(acc, j, range.end - j);
        j += LANES;
    }
    for (l, j) in (j..range.end).enumerate() {
        tail(acc, l, j);
    }
}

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
