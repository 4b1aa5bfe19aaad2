//! Reductions over particles that stay on the calling thread for small cases: a tiny FMU
//! stepped thousands of times a second would otherwise spend its time waking rayon workers.

use rayon::prelude::*;

/// Particles per parallel task: below one chunk a pass stays on the calling thread.
pub const CHUNK: usize = 4096;

/// Pair sums kept per lane by the passes that gather their neighbours' fields a chunk of
/// hits at a time (`CellList::for_each_hits`): eight lanes fill an AVX-512 register of f64,
/// two of AVX2.
pub const LANES: usize = 8;

/// The lanes' sums added pairwise in one fixed order, so a pass gives the same bits whatever
/// vector width it was compiled for.
#[inline(always)]
pub fn lane_sum(acc: &[f64; LANES]) -> f64 {
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// A chunk of at most [`LANES`] hits as lane indices, the last hit repeated in the lanes past
/// the chunk's end (they are switched off, and read a particle that exists).
#[inline(always)]
pub fn chunk_lanes(chunk: &[u32]) -> [usize; LANES] {
    let last = chunk.len() - 1;
    let mut js = [0usize; LANES];
    for (l, j) in js.iter_mut().enumerate() {
        *j = chunk[l.min(last)] as usize;
    }
    js
}

/// The hits [`LANES`] at a time: each chunk's lane indices ([`chunk_lanes`]) and how many of
/// its lanes are live.
#[inline(always)]
pub fn hit_chunks(hits: &[u32]) -> impl Iterator<Item = ([usize; LANES], usize)> + '_ {
    hits.chunks(LANES).map(|c| (chunk_lanes(c), c.len()))
}

/// The lanes' values of one single-precision field, widened.
///
/// # Safety
/// As [`gather`].
#[inline(always)]
pub unsafe fn gather_wide(s: &[f32], js: &[usize; LANES]) -> [f64; LANES] {
    debug_assert!(js.iter().all(|&j| j < s.len()));
    let mut out = [0.0; LANES];
    for (o, &j) in out.iter_mut().zip(js) {
        // SAFETY: the caller's.
        *o = unsafe { *s.get_unchecked(j) } as f64;
    }
    out
}

/// The lanes' values of one field.
///
/// # Safety
/// Every index in `js` is below `s.len()`. The passes gather hits of
/// `CellList::for_each_hits`, which are below the length of the positions it tested, from
/// fields cut to that length: a bounds check per field and lane (88 compares and branches a
/// chunk in the force pass) would cost more than the loads.
#[inline(always)]
pub unsafe fn gather<T: Copy + Default>(s: &[T], js: &[usize; LANES]) -> [T; LANES] {
    debug_assert!(js.iter().all(|&j| j < s.len()));
    let mut out = [T::default(); LANES];
    for (o, &j) in out.iter_mut().zip(js) {
        // SAFETY: the caller's.
        *o = unsafe { *s.get_unchecked(j) };
    }
    out
}

/// A pass's per-particle sums, written from several threads by passes that add each pair's
/// terms to both particles ([`coloured_rows`]): rows of blocks of one colour never write the
/// same particle (see `CellList::forward_blocks`).
pub struct Scatter<'a, T> {
    ptr: *mut T,
    len: usize,
    _out: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: elements are only reached through `add`, whose callers guarantee that no two
// threads touch one element at a time.
unsafe impl<T: Send> Sync for Scatter<'_, T> {}
unsafe impl<T: Send> Send for Scatter<'_, T> {}

impl<'a, T> Scatter<'a, T> {
    pub fn new(out: &'a mut [T]) -> Self {
        Scatter {
            ptr: out.as_mut_ptr(),
            len: out.len(),
            _out: std::marker::PhantomData,
        }
    }

    /// Applies `f` to element `i`.
    ///
    /// # Safety
    /// `i` is in bounds, and no other thread reads or writes element `i` meanwhile: the
    /// caller is a row of a block of [`coloured_rows`], and `i` a particle its block's rows
    /// may write.
    #[inline(always)]
    pub unsafe fn add(&self, i: usize, f: impl FnOnce(&mut T)) {
        debug_assert!(i < self.len);
        // SAFETY: in bounds, and exclusive by the caller's guarantee.
        f(unsafe { &mut *self.ptr.add(i) })
    }
}

/// Runs `row(i)` for every particle of the blocks: colour after colour, the blocks of one
/// colour in parallel (in order on the calling thread when there are at most [`CHUNK`]
/// particles in all), each block's rows in order on one thread. So every particle's sums
/// are added in one order whatever the thread count.
pub fn coloured_rows(colours: &[Vec<std::ops::Range<usize>>], row: impl Fn(usize) + Sync) {
    let total: usize = colours.iter().flatten().map(|r| r.len()).sum();
    for blocks in colours {
        if total <= CHUNK {
            blocks.iter().flat_map(|r| r.clone()).for_each(&row);
        } else {
            blocks.par_iter().for_each(|r| r.clone().for_each(&row));
        }
    }
}

/// `reduce` over `map(i)` for `i in 0..n`; parallel in chunks of [`CHUNK`] when `n` is larger.
/// Each chunk is folded in index order and the chunks' results are reduced in chunk order, so a
/// floating-point sum has the same bits whatever the thread count (rayon's own `reduce` splits
/// by the work stealing, which changed the last digit of a total from run to run).
pub fn map_reduce<T, M, R>(n: usize, identity: T, map: M, reduce: R) -> T
where
    T: Send + Sync + Copy,
    M: Fn(usize) -> T + Sync + Send,
    R: Fn(T, T) -> T + Sync + Send,
{
    if n <= CHUNK {
        return (0..n).map(&map).fold(identity, &reduce);
    }
    let chunk = |c: usize| {
        (c * CHUNK..n.min((c + 1) * CHUNK))
            .map(&map)
            .fold(identity, &reduce)
    };
    let partial: Vec<T> = (0..n.div_ceil(CHUNK)).into_par_iter().map(chunk).collect();
    partial.into_iter().fold(identity, &reduce)
}

#[cfg(test)]
mod tests {
    use super::{map_reduce, CHUNK};

    #[test]
    fn map_reduce_gives_the_same_bits_whatever_the_thread_count() {
        // Terms of many magnitudes, so the order of the additions shows in the last bits.
        let n = 37 * CHUNK + 123;
        let term = |i: usize| ((i * 7919) % 1000) as f64 * 10f64.powi((i % 17) as i32 - 8);
        let sum = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| map_reduce(n, 0.0, term, |a, b| a + b))
        };
        let one = sum(1);
        for threads in [2, 3, 5, 8] {
            assert_eq!(sum(threads).to_bits(), one.to_bits(), "{threads} threads");
        }
        // And it is the sum (to round-off).
        let exact: f64 = (0..n).map(term).sum();
        assert!(
            (one - exact).abs() <= 1e-12 * exact.abs(),
            "{one} vs {exact}"
        );
    }
}
