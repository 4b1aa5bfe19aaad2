//! Cell-list neighbour search with periodic axes and the spatial sort that puts particles of
//! one cell next to each other in memory. Moving particles stay in the cells they were sorted
//! into until some particle has moved half a skin: the cells are a skin wider than the
//! radius needs, so the search around a particle's sorted cell still finds every neighbour,
//! and no list of neighbours is stored (DualSPHysics' cell-linked traversal, which keeps
//! memory near 200 bytes a particle).

use rayon::prelude::*;

use crate::case::Domain;
use crate::parallel::LANES;
use crate::particles::Particles;

/// Cells per interaction radius along each axis.
const SUB: usize = 2;

/// Skin of the cells, as a fraction of the radius: cells are sized for `radius (1 + SKIN)`, so
/// the search around the cell a particle was sorted into stays complete until some particle
/// has moved half the skin, and the particles are re-sorted only then.
const SKIN: f64 = 0.05;

/// Hits a pass collects with [`CellList::for_each_hits`] before its pair term runs over them
/// (a particle of a 3D case at h = sqrt(3) dx has about 170 within the radius).
pub const HITS: usize = 256;

/// For each mask of [`LANES`] bits, the set bits' positions in order (the rest zero): the
/// radius test's hits appended as one vector store instead of one store per lane.
const COMPACT: [[u8; LANES]; 1 << LANES] = {
    let mut t = [[0u8; LANES]; 1 << LANES];
    let mut m = 0;
    while m < 1 << LANES {
        let (mut k, mut l) = (0, 0);
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m][k] = l as u8;
                k += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

/// Set bits of each mask of [`LANES`] bits (a table: the baseline instruction set the passes
/// are also compiled for has no population count).
const COUNT: [u8; 1 << LANES] = {
    let mut t = [0u8; 1 << LANES];
    let mut m = 0;
    while m < 1 << LANES {
        t[m] = (m as u32).count_ones() as u8;
        m += 1;
    }
    t
};

/// Whether the processor has AVX2 (detected once; then a load and a branch that always goes
/// one way).
#[inline(always)]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The radius test of the [`LANES`] candidates `j..j + LANES`: bit `l` of the result is set
/// where `r2min < |q - x_{j+l}|^2 < r2max`, the squares summed as `(dx^2 + dy^2) + dz^2`
/// without fused multiply-adds, so every version gives the same bits. Requires
/// `j + LANES <= pos[0].len()` and the three slices of one length. With `avx2`
/// (the processor has it), two 4-wide compares and their sign masks: written so, it is about
/// 30 instructions; the compiler's own vectorisation of the lane loop mixed widths and
/// scalar compares (about 90).
#[inline(always)]
fn within_lanes(
    avx2: bool,
    q: [f64; 3],
    pos: [&[f64]; 3],
    j: usize,
    r2max: f64,
    r2min: f64,
) -> usize {
    let [xs, ys, zs] = pos;
    assert!(j + LANES <= xs.len() && ys.len() == xs.len() && zs.len() == xs.len());
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the processor has AVX2, and the assert above bounds the loads.
        return unsafe { within_lanes_avx2(q, pos, j, r2max, r2min) };
    }
    let _ = avx2;
    let mut mask = 0usize;
    for l in 0..LANES {
        let d = [q[0] - xs[j + l], q[1] - ys[j + l], q[2] - zs[j + l]];
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        mask |= usize::from((r2 < r2max) & (r2 > r2min)) << l;
    }
    mask
}

/// Bit `l` set where `keep[j + l]` (requires `j + LANES <= keep.len()`): the eight flags
/// read as one word, whose bytes are 0 or 1, and their low bits gathered into the top byte
/// by one multiply (each byte's bit lands on its own place; no two partial products meet).
#[inline(always)]
fn marked_lanes(keep: &[bool], j: usize) -> usize {
    let bytes: [u8; LANES] = std::array::from_fn(|l| u8::from(keep[j + l]));
    ((u64::from_le_bytes(bytes).wrapping_mul(0x0102_0408_1020_4080)) >> 56) as usize
}

/// [`within_lanes`] in AVX2 (inlined into the passes' AVX2 and AVX-512 versions).
///
/// # Safety
/// The processor has AVX2, and `j + LANES <= len` for all three slices.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn within_lanes_avx2(
    q: [f64; 3],
    pos: [&[f64]; 3],
    j: usize,
    r2max: f64,
    r2min: f64,
) -> usize {
    use std::arch::x86_64::*;
    let [xs, ys, zs] = pos;
    let (qx, qy, qz) = (
        _mm256_set1_pd(q[0]),
        _mm256_set1_pd(q[1]),
        _mm256_set1_pd(q[2]),
    );
    let (hi, lo) = (_mm256_set1_pd(r2max), _mm256_set1_pd(r2min));
    let mut mask = 0usize;
    for half in 0..LANES / 4 {
        let at = j + 4 * half;
        // SAFETY: at + 4 <= j + LANES <= len (the caller's).
        let (x, y, z) = unsafe {
            (
                _mm256_loadu_pd(xs.as_ptr().add(at)),
                _mm256_loadu_pd(ys.as_ptr().add(at)),
                _mm256_loadu_pd(zs.as_ptr().add(at)),
            )
        };
        let (dx, dy, dz) = (
            _mm256_sub_pd(qx, x),
            _mm256_sub_pd(qy, y),
            _mm256_sub_pd(qz, z),
        );
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        );
        let m = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(r2, hi),
            _mm256_cmp_pd::<_CMP_GT_OQ>(r2, lo),
        );
        mask |= (_mm256_movemask_pd(m) as usize) << (4 * half);
    }
    mask
}

/// Colours of [`CellList::forward_blocks`]: planes `SUB + 1` apart times bands of rows 3
/// apart.
pub const COLOURS: usize = (SUB + 1) * 3;

/// The grid is stored densely (a start offset for every cell) while it has at most this many
/// cells per particle; a sparser grid (a small part in a large domain) stores only its
/// occupied cells, found by hashing, so memory follows the particles, not the domain's volume.
const DENSE_CELLS_PER_PARTICLE: usize = 8;

/// How the particles of a cell are found after a sort.
#[derive(Debug, Clone)]
enum Cells {
    /// Particles of cell `c` are `start[c]..start[c + 1]`, for every cell of the grid.
    Dense { start: Vec<u32> },
    /// Only occupied cells: `slot[key]` indexes `start`, whose entries `start[s]..start[s +
    /// 1]` hold that cell's particles.
    Sparse {
        slot: rustc_hash::FxHashMap<u64, u32>,
        start: Vec<u32>,
        /// The key of each slot.
        keys: Vec<u64>,
    },
}

/// How far the cells reach: the radius plus the skin.
fn cell_reach(radius: f64) -> f64 {
    radius * (1.0 + SKIN)
}

/// A uniform grid of cells at least half a kernel support wide over the domain.
#[derive(Debug, Clone)]
pub struct CellList {
    dim: usize,
    origin: [f64; 3],
    cell: [f64; 3],
    n: [usize; 3],
    periodic: [bool; 3],
    length: [f64; 3],
    radius: f64,
    /// Where each cell's particles are (after [`CellList::sort`]).
    cells: Cells,
    /// Whether the per-cell shifts give the minimum image (more than `2 SUB` cells on every
    /// periodic axis); otherwise each pair is wrapped on its own.
    shifts_exact: bool,
    /// Whether particles move between sorts (moving cases): the sort then records the
    /// positions it binned them at, and which particles have another phase within reach.
    track: bool,
    /// Positions at the last sort, in particle order: how far particles have moved since
    /// (tracked cells only).
    reference: Vec<[f64; 3]>,
    /// Sorts so far (benchmarks report how often moving particles were re-sorted).
    sorts: u64,
    /// Per particle, whether a particle of another phase lies within the radius plus the skin
    /// (tracked cells only).
    mixed: Vec<bool>,
    /// Cell of each particle at the last sort: the search starts from it.
    /// (Its index in a dense grid, its slot in a sparse one: 4 bytes a particle, not a key's 8.)
    cell_of_particle: Vec<u32>,
    /// [`Self::forward_blocks`] of the last sort (empty with a periodic axis).
    blocks: Vec<Vec<std::ops::Range<usize>>>,
}

/// The distinct neighbour cell coordinates of cell coordinate `c` along one axis of `n`
/// cells (within `SUB` cells, wrapped on a periodic axis), each with the periodic image shift
/// to add to a position in that cell. Returns the entries and how many there are.
#[inline]
fn around(c: usize, n: usize, periodic: bool, length: f64) -> ([(usize, f64); 2 * SUB + 1], usize) {
    let mut cs = [(0usize, 0.0f64); 2 * SUB + 1];
    let mut len = 0;
    if !periodic {
        // Distinct by construction: the cells within SUB that the axis has.
        for k in c.saturating_sub(SUB)..=(c + SUB).min(n - 1) {
            cs[len] = (k, 0.0);
            len += 1;
        }
        return (cs, len);
    }
    let span = SUB as i64;
    for off in -span..=span {
        let k = c as i64 + off;
        let (k, shift) = if periodic {
            let w = k.rem_euclid(n as i64);
            // A cell reached across the boundary is seen one period away.
            (w, ((k - w) / n as i64) as f64 * length)
        } else if k < 0 || k >= n as i64 {
            continue;
        } else {
            (k, 0.0)
        };
        if !cs[..len].iter().any(|&(q, _)| q == k as usize) {
            cs[len] = (k as usize, shift);
            len += 1;
        }
    }
    (cs, len)
}

/// Runs of contiguous candidates around one particle: [`CellList::runs`].
pub struct Runs<'a> {
    cells: &'a CellList,
    /// Cells along y and z around the particle's cell, with their image shifts.
    axes: [([(usize, f64); 2 * SUB + 1], usize); 2],
    /// The x cells as segments of consecutive cells with one shift (first, last, shift): one
    /// segment unless a periodic x axis wraps.
    segments: [(usize, usize, f64); 2 * SUB + 1],
    nseg: usize,
    /// Position in the walk: plane `z`, row `y`, next segment `x` along the row.
    z: usize,
    y: usize,
    x: usize,
}

impl Iterator for Runs<'_> {
    type Item = (std::ops::Range<usize>, [f64; 3]);

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        let [ay, az] = &self.axes;
        loop {
            if self.x == self.nseg {
                self.x = 0;
                self.y += 1;
            }
            if self.y == ay.1 {
                self.y = 0;
                self.z += 1;
            }
            if self.z >= az.1 {
                return None;
            }
            let ((cy, sy), (cz, sz)) = (ay.0[self.y], az.0[self.z]);
            let (first, last, sx) = self.segments[self.x];
            self.x += 1;
            let c = self.cells;
            let range = c.particles_in_run(c.key([first, cy, cz]), c.key([last, cy, cz]));
            if !range.is_empty() {
                return Some((range, [sx, sy, sz]));
            }
        }
    }
}

impl CellList {
    /// A grid for interaction radius `radius` over `domain`.
    pub fn new(domain: &Domain, dim: usize, radius: f64) -> Self {
        let mut n = [1usize; 3];
        let mut cell = [1.0; 3];
        let mut length = [0.0; 3];
        for a in 0..dim {
            length[a] = domain.length(a);
            // Cells of 1 / SUB of the reach: with SUB = 2 the 5^d block around a particle
            // covers (2.5 r)^d instead of the (3 r)^d of 3^d cells of one radius. Since the
            // pair terms run over the radius test's hits only, the walk's rows cost more than
            // the candidates: SUB = 3 ((2.33 r)^3, 49 rows instead of 25) timed 5 % slower on
            // the dam break, SUB = 4 15 %.
            let cells = (length[a] * SUB as f64 / cell_reach(radius))
                .floor()
                .max(1.0) as usize;
            n[a] = cells;
            cell[a] = length[a] / cells as f64;
        }
        CellList {
            dim,
            origin: domain.lo,
            cell,
            n,
            periodic: domain.periodic,
            length,
            radius,
            cells: Cells::Dense { start: Vec::new() },
            shifts_exact: (0..dim).all(|a| !domain.periodic[a] || n[a] > 2 * SUB),
            track: false,
            reference: Vec::new(),
            sorts: 0,
            mixed: Vec::new(),
            cell_of_particle: Vec::new(),
            blocks: Vec::new(),
        }
    }

    /// Bytes the cells of `particles` particles would hold (the cell starts, dense or
    /// sparse as [`Self::sort`] would choose, and the particles' sorted cells), for estimates
    /// made before anything is built.
    pub fn estimated_bytes(domain: &Domain, dim: usize, radius: f64, particles: f64) -> f64 {
        let grid = Self::new(domain, dim, radius).grid_cells();
        let cells = if grid <= DENSE_CELLS_PER_PARTICLE as f64 * particles + 4096.0 {
            4.0 * grid
        } else {
            // Occupied cells only: key, slot and control byte, and a start each.
            17.0 * grid.min(particles)
        };
        cells + 8.0 * particles
    }

    fn coord(&self, a: usize, x: f64) -> usize {
        let c = ((x - self.origin[a]) / self.cell[a]).floor();
        (c.max(0.0) as usize).min(self.n[a] - 1)
    }

    /// The cell index of coordinates `c` (below 2^63: the domain's extent is bounded in
    /// spacings, `crate::limits::MAX_SPACINGS_PER_AXIS`).
    fn key(&self, c: [usize; 3]) -> u64 {
        c[0] as u64 + self.n[0] as u64 * (c[1] as u64 + self.n[1] as u64 * c[2] as u64)
    }

    fn cell_of(&self, p: [f64; 3]) -> u64 {
        self.key([
            self.coord(0, p[0]),
            self.coord(1, p[1]),
            self.coord(2, p[2]),
        ])
    }

    /// Cells in the grid, counted in floating point (a sparse grid's count may pass usize).
    fn grid_cells(&self) -> f64 {
        self.n.iter().map(|&n| n as f64).product()
    }

    /// Particles of the cell with index `key`, after a sort.
    #[inline]
    fn particles_in(&self, key: u64) -> std::ops::Range<usize> {
        match &self.cells {
            Cells::Dense { start } => {
                start[key as usize] as usize..start[key as usize + 1] as usize
            }
            Cells::Sparse { slot, start, .. } => match slot.get(&key) {
                Some(&s) => start[s as usize] as usize..start[s as usize + 1] as usize,
                None => 0..0,
            },
        }
    }

    /// Sorts the particles by cell (so a cell's particles are contiguous and neighbours are
    /// close in memory) and records where each cell starts; when tracking motion, also the
    /// positions it binned them at and which particles meet another phase.
    pub fn sort(&mut self, parts: &mut Particles) {
        let cells = self.grid_cells();
        let dense = cells <= (DENSE_CELLS_PER_PARTICLE * parts.len() + 4096) as f64
            && cells <= u32::MAX as f64;
        self.sort_as(parts, dense);
    }

    /// [`Self::sort`] with the cell storage chosen by the caller (both give the same order
    /// and the same neighbours).
    fn sort_as(&mut self, parts: &mut Particles, dense: bool) {
        self.sorts += 1;
        let mut cells: Vec<u64> = (0..parts.len())
            .map(|i| self.cell_of(parts.position(i)))
            .collect();
        let mut of_particle = std::mem::take(&mut self.cell_of_particle);
        of_particle.clear();
        // Moving particles seldom change cells from one step to the next: most re-sorts find
        // the order as it is and move nothing.
        let sorted = cells.windows(2).all(|w| w[0] <= w[1]);
        if dense {
            let ncells = self.n[0] * self.n[1] * self.n[2];
            let mut start = match std::mem::replace(&mut self.cells, Cells::Dense { start: vec![] })
            {
                Cells::Dense { start } => start,
                Cells::Sparse { .. } => Vec::new(),
            };
            start.clear();
            start.resize(ncells + 1, 0);
            for &c in &cells {
                start[c as usize + 1] += 1;
            }
            for c in 0..ncells {
                start[c + 1] += start[c];
            }
            if !sorted {
                // Counting sort, stable: particles keep their order within a cell.
                let mut next: Vec<u32> = start[..ncells].to_vec();
                let mut order = vec![0usize; parts.len()];
                for (i, &c) in cells.iter().enumerate() {
                    order[next[c as usize] as usize] = i;
                    next[c as usize] += 1;
                }
                parts.permute(&order);
                cells.sort_unstable();
            }
            // A dense grid has at most u32::MAX cells (see `sort`).
            of_particle.extend(cells.iter().map(|&c| c as u32));
            self.cells = Cells::Dense { start };
        } else {
            if !sorted {
                // Stable, so the order is the dense grid's: by cell, then as before.
                let mut order: Vec<usize> = (0..parts.len()).collect();
                order.sort_by_key(|&i| cells[i]);
                parts.permute(&order);
                cells.sort_unstable();
            }
            let mut slot = rustc_hash::FxHashMap::default();
            let (mut start, mut keys) = (Vec::new(), Vec::new());
            for (i, &c) in cells.iter().enumerate() {
                if i == 0 || cells[i - 1] != c {
                    slot.insert(c, start.len() as u32);
                    start.push(i as u32);
                    keys.push(c);
                }
                of_particle.push(keys.len() as u32 - 1);
            }
            start.push(cells.len() as u32);
            self.cells = Cells::Sparse { slot, start, keys };
        }
        drop(cells);
        self.cell_of_particle = of_particle;
        self.blocks = self.find_blocks();
        self.mixed.clear();
        self.reference.clear();
        if self.track {
            self.reference
                .extend((0..parts.len()).map(|i| parts.position(i)));
            self.find_mixed(parts);
        }
    }

    /// Re-sorts when the search around the sorted cells may have gone incomplete, that is
    /// when some particle moved more than half the skin since the last sort; without
    /// tracking, always. Returns whether it re-sorted.
    pub fn refresh(&mut self, parts: &mut Particles) -> bool {
        if self.track && self.reference.len() == parts.len() {
            let half_skin = 0.5 * SKIN * self.radius;
            let limit = half_skin * half_skin;
            let moved_far = (0..parts.len()).into_par_iter().any(|i| {
                let d = self.displacement(parts.position(i), self.reference[i]);
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > limit
            });
            if !moved_far {
                return false;
            }
        }
        self.sort(parts);
        true
    }

    /// Sorts since this cell list was made.
    pub fn sorts(&self) -> u64 {
        self.sorts
    }

    /// Positions at the last sort (empty without tracking), for snapshots.
    pub fn reference(&self) -> &[[f64; 3]] {
        &self.reference
    }

    /// Rebuilds the cells as the last sort built them at `reference` (positions in the
    /// current particle order, from [`Self::reference`]), so that a restored state finds the
    /// same candidates in the same order and continues bit for bit. Falls back to a plain
    /// sort where `reference` cannot be that (wrong length, or not in cell order).
    pub fn restore_reference(&mut self, parts: &mut Particles, reference: &[[f64; 3]]) {
        let usable = self.track
            && reference.len() == parts.len()
            && reference
                .windows(2)
                .all(|w| self.cell_of(w[0]) <= self.cell_of(w[1]));
        if !usable {
            self.sort(parts);
            return;
        }
        let current: Vec<[f64; 3]> = (0..parts.len()).map(|i| parts.position(i)).collect();
        for (i, r) in reference.iter().enumerate() {
            (parts.x[i], parts.y[i], parts.z[i]) = (r[0], r[1], r[2]);
        }
        // In cell order already: this sort moves nothing.
        self.sort(parts);
        for (i, c) in current.iter().enumerate() {
            (parts.x[i], parts.y[i], parts.z[i]) = (c[0], c[1], c[2]);
        }
    }

    /// Track moving particles: each sort records where it binned them, and
    /// [`Self::refresh`] re-sorts only once one has moved half the skin.
    pub fn track_motion(&mut self, track: bool) {
        self.track = track;
    }

    /// Which particles have another phase within the radius plus the skin.
    fn find_mixed(&mut self, parts: &Particles) {
        let reach = cell_reach(self.radius);
        let n = parts.len();
        // In the sorted order, the first index from k on with another phase than k's: a run
        // of candidates a..b holds only phase p when phase[a] = p and next_other[a] >= b. Such
        // runs are skipped (all of them for a particle deep in a wall or away from the
        // fluid: most of a housing's), and the search stops at the first other phase within
        // reach. (A full search of every particle at every re-sort was a fifth of the
        // oil-jet drive cycle's time: its jets re-sort every step or two.)
        let phase = &parts.phase;
        // Scratch, freed after the search: a re-sort finds the held faces dropped (they are
        // found again at the new positions), so it peaks below a step's energy pass, where
        // keeping this would have added 4 bytes a particle.
        let mut next_other = vec![n as u32; n];
        for k in (0..n.saturating_sub(1)).rev() {
            next_other[k] = if phase[k + 1] != phase[k] {
                (k + 1) as u32
            } else {
                next_other[k + 1]
            };
        }
        let mut mixed = std::mem::take(&mut self.mixed);
        mixed.clear();
        mixed.resize(n, false);
        let r2max = reach * reach;
        let per_pair = !self.runs_exact();
        let (xs, ys, zs) = (&parts.x[..], &parts.y[..], &parts.z[..]);
        mixed.par_iter_mut().enumerate().for_each(|(i, m)| {
            let (own, p) = (phase[i], parts.position(i));
            *m = self.walk(i).any(|(range, [sx, sy, sz])| {
                if phase[range.start] == own && next_other[range.start] as usize >= range.end {
                    return false;
                }
                range.into_iter().any(|j| {
                    let d = if per_pair {
                        self.displacement(p, [xs[j], ys[j], zs[j]])
                    } else {
                        [p[0] - sx - xs[j], p[1] - sy - ys[j], p[2] - sz - zs[j]]
                    };
                    phase[j] != own && d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2max
                })
            });
        });
        self.mixed = mixed;
    }

    /// Whether particle `i` may have neighbours of another phase: false only when the last
    /// sort found none within the radius plus the skin (a wall deep inside a wall, or away
    /// from the fluid), so passes that only act across phases can skip it.
    #[inline]
    pub fn meets_other_phases(&self, i: usize) -> bool {
        self.mixed.get(i).copied().unwrap_or(true)
    }

    /// Displacement `p - q` under the minimum-image convention on periodic axes.
    /// Positions lie in the domain on periodic axes (the drift wraps them), so |p - q| < L and
    /// one period at most is taken off: a compare instead of a `round` per pair.
    #[inline]
    pub fn displacement(&self, p: [f64; 3], q: [f64; 3]) -> [f64; 3] {
        let mut d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        for (a, da) in d.iter_mut().enumerate().take(self.dim) {
            if self.periodic[a] {
                let half = 0.5 * self.length[a];
                if *da > half {
                    *da -= self.length[a];
                } else if *da < -half {
                    *da += self.length[a];
                }
            }
        }
        d
    }

    /// Calls `f(j, r_ij, |r_ij|^2)` for every particle `j != i` closer than the radius.
    /// Requires [`CellList::sort`] to have been called on these particles (and, when
    /// tracking, no particle to have moved half the skin since: [`CellList::refresh`]).
    #[inline]
    pub fn for_each_neighbour(
        &self,
        parts: &Particles,
        i: usize,
        f: impl FnMut(usize, [f64; 3], f64),
    ) {
        self.search_within(parts, i, self.radius * self.radius, f)
    }

    /// Key of particle `i`'s cell at the last sort (ascending with `i`: the sort orders the
    /// particles by it).
    #[inline]
    fn sorted_key(&self, i: usize) -> u64 {
        self.key_of(self.cell_of_particle[i])
    }

    /// The key of a `cell_of_particle` entry: the cell's index in a dense grid, its slot's
    /// key in a sparse one.
    #[inline]
    fn key_of(&self, cell: u32) -> u64 {
        match &self.cells {
            Cells::Dense { .. } => cell as u64,
            Cells::Sparse { keys, .. } => keys[cell as usize],
        }
    }

    /// Cell coordinates of particle `i`'s cell at the last sort.
    #[inline]
    fn sorted_cell(&self, i: usize) -> [usize; 3] {
        let key = self.sorted_key(i);
        let (nx, ny) = (self.n[0] as u64, self.n[1] as u64);
        [
            (key % nx) as usize,
            ((key / nx) % ny) as usize,
            (key / (nx * ny)) as usize,
        ]
    }

    /// Calls `f(j, r_ij, |r_ij|^2)` for the particles closer than `sqrt(r2max)` (at most the
    /// radius plus the skin, which the cells still cover: 2 SUB cells of radius / SUB),
    /// searching the cells around the one particle `i` was sorted into, in the order of the
    /// sorted particles, so the pair sums are the same in every pass and every run. Where the
    /// cells' image shifts are exact the candidates come from [`Self::for_each_hits_in`]'s
    /// vectorised radius test; otherwise each pair takes the minimum image on its own.
    #[inline]
    fn search_within(
        &self,
        parts: &Particles,
        i: usize,
        r2max: f64,
        mut f: impl FnMut(usize, [f64; 3], f64),
    ) {
        // The 2 SUB + 1 cells around a particle reach the radius, or span the whole axis (a
        // domain narrower than the kernel support has a single cell on that axis).
        debug_assert!((0..self.dim).all(|a| {
            r2max.sqrt() <= SUB as f64 * self.cell[a] * (1.0 + 1e-12)
                || (!self.periodic[a] && self.n[a] <= 2 * SUB + 1)
        }));
        let p = parts.position(i);
        let (xs, ys, zs) = (&parts.x[..], &parts.y[..], &parts.z[..]);
        if self.runs_exact() {
            // The radius test over whole runs, vectorised; the same displacements, in the
            // same order, as the loop below.
            self.for_each_hits_in(
                i,
                p,
                [xs, ys, zs],
                r2max,
                |r| r,
                -1.0,
                |hits, q| {
                    for &j in hits {
                        let j = j as usize;
                        if j != i {
                            let d = [q[0] - xs[j], q[1] - ys[j], q[2] - zs[j]];
                            f(j, d, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                        }
                    }
                },
            );
            return;
        }
        // Moving particles may have crossed a periodic boundary since the sort, which the
        // per-cell image shifts do not know: they take the minimum image per pair.
        for (range, _) in self.walk(i) {
            for j in range {
                let d = self.displacement(p, [xs[j], ys[j], zs[j]]);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if r2 < r2max && j != i {
                    f(j, d, r2);
                }
            }
        }
    }

    /// Calls `flush(hits, q)` with particle `i`'s candidates closer than `sqrt(r2max)` (itself
    /// left out), at most [`HITS`] at a time, in the order of the runs (so every pass and run
    /// sees them in the same order), where `q` is `p` minus the candidates' image shift: a
    /// hit `j`'s displacement is `q - x_j`, and every hit is below `pos[0].len()`. The radius
    /// test runs [`LANES`] candidates at a time without branches and appends the hits'
    /// indices; a pair term then runs over hits only (about a quarter of the candidates in 3D)
    /// instead of over whole runs with the misses switched off. Inlined into the calling pass,
    /// so it is compiled for that pass's vector units. Requires [`Self::runs_exact`].
    #[inline(always)]
    pub fn for_each_hits(
        &self,
        i: usize,
        p: [f64; 3],
        pos: [&[f64]; 3],
        r2max: f64,
        flush: impl FnMut(&[u32], [f64; 3]),
    ) {
        self.for_each_hits_in(i, p, pos, r2max, |r| r, 0.0, flush)
    }

    /// [`Self::for_each_hits`] over a selection of the particles kept in arrays of their own:
    /// `select` maps a run of sorted particles to the run of selected ones, and `pos` and the
    /// hits index the selection. Hits have `r^2 > r2min`: 0 leaves out the particle itself
    /// (and any at its very position), -1 keeps those at its position (a selection that
    /// does not hold the particle).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn for_each_hits_in(
        &self,
        i: usize,
        p: [f64; 3],
        pos: [&[f64]; 3],
        r2max: f64,
        select: impl Fn(std::ops::Range<usize>) -> std::ops::Range<usize>,
        r2min: f64,
        flush: impl FnMut(&[u32], [f64; 3]),
    ) {
        self.hits_walk(i, p, pos, r2max, select, r2min, false, None, flush)
    }

    /// [`Self::for_each_hits`] over the candidates after `i` only (`j > i`), and with `keep`
    /// only those it marks: each pair of [`Self::forward_blocks`]' passes is then found once,
    /// from its first particle, and both particles' terms come from it. Requires
    /// `forward_blocks` to be `Some` (no image shifts: the candidates after `i` in the sorted
    /// order are then exactly those of the later cells, and of its own cell after it).
    #[inline(always)]
    pub fn for_each_hits_after(
        &self,
        i: usize,
        p: [f64; 3],
        pos: [&[f64]; 3],
        r2max: f64,
        keep: Option<&[bool]>,
        flush: impl FnMut(&[u32], [f64; 3]),
    ) {
        self.hits_walk(i, p, pos, r2max, |r| r, 0.0, true, keep, flush)
    }

    /// The walk of [`Self::for_each_hits_in`], with `after` over the candidates after `i`
    /// only (before the selection map), and of those only the ones `keep` marks.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn hits_walk(
        &self,
        i: usize,
        p: [f64; 3],
        pos: [&[f64]; 3],
        r2max: f64,
        select: impl Fn(std::ops::Range<usize>) -> std::ops::Range<usize>,
        r2min: f64,
        after: bool,
        keep: Option<&[bool]>,
        mut flush: impl FnMut(&[u32], [f64; 3]),
    ) {
        let [xs, ys, zs] = pos;
        let n = xs.len();
        let (ys, zs) = (&ys[..n], &zs[..n]);
        let mut hits = [0u32; HITS];
        let mut len = 0;
        let mut shift = [0.0f64; 3];
        let avx2 = has_avx2();
        if let Some(k) = keep {
            assert_eq!(k.len(), xs.len());
        }
        let mut runs = self.runs(i);
        let from = if after { i + 1 } else { 0 };
        if after {
            // The rows before the particle's own hold only candidates before it (no image
            // shifts: `for_each_hits_after`): the walk starts at its own row.
            let c = self.sorted_cell(i);
            (runs.y, runs.z) = (c[1].min(SUB), c[2].min(SUB));
        }
        for (range, sh) in runs {
            if range.end <= from {
                continue;
            }
            let range = select(range.start.max(from)..range.end);
            if sh != shift {
                if len > 0 {
                    flush(
                        &hits[..len],
                        [p[0] - shift[0], p[1] - shift[1], p[2] - shift[2]],
                    );
                    len = 0;
                }
                shift = sh;
            }
            let q = [p[0] - sh[0], p[1] - sh[1], p[2] - sh[2]];
            let mut j = range.start;
            while j < range.end {
                if len + LANES > HITS {
                    flush(&hits[..len], q);
                    len = 0;
                }
                if j + LANES <= n {
                    let live = range.end - j;
                    let mut mask = within_lanes(avx2, q, [xs, ys, zs], j, r2max, r2min);
                    // Lanes past the run's end switched off.
                    if live < LANES {
                        mask &= (1 << live) - 1;
                    }
                    if let Some(k) = keep {
                        mask &= marked_lanes(k, j);
                    }
                    // The hits' lanes, first to last, written as one vector.
                    let lanes = &COMPACT[mask];
                    let out: &mut [u32; LANES] = (&mut hits[len..len + LANES]).try_into().unwrap();
                    for (o, &l) in out.iter_mut().zip(lanes) {
                        *o = j as u32 + l as u32;
                    }
                    len += COUNT[mask] as usize;
                    j += LANES;
                } else {
                    let d = [q[0] - xs[j], q[1] - ys[j], q[2] - zs[j]];
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    hits[len] = j as u32;
                    let kept = keep.is_none_or(|k| k[j]);
                    len += usize::from((r2 < r2max) & (r2 > r2min) & kept);
                    j += 1;
                }
            }
        }
        if len > 0 {
            flush(
                &hits[..len],
                [p[0] - shift[0], p[1] - shift[1], p[2] - shift[2]],
            );
        }
    }

    /// Particles in blocks for passes that add each pair's terms to both particles
    /// ([`Self::for_each_hits_after`]), grouped in [`COLOURS`] colours: rows of one block run
    /// in order on one thread, blocks of one colour in parallel, colours one after another.
    /// A block is the particles of `SUB` rows of cells (along y) in one plane of cells
    /// (along z, the slowest axis of the sorted order; a 2D grid is one plane), contiguous
    /// in the sorted order. A pair is found from its first particle, whose cell comes first in
    /// the order: its second lies at most `SUB` planes further and `SUB` rows either way
    /// (the same plane: rows after). So a block's terms land in planes `z..=z + SUB` and in
    /// its own band of rows and the two beside it, and blocks of one colour (planes `SUB + 1`
    /// apart, or bands 3 apart) never write the same particle: each particle's sums are
    /// added in one order, whatever the thread count. Found once per sort (the cells the
    /// blocks follow change only there). `None` where candidates carry image shifts (a
    /// periodic axis) or [`Self::runs_exact`] does not hold.
    pub fn forward_blocks(&self) -> Option<&[Vec<std::ops::Range<usize>>]> {
        (self.runs_exact() && !self.periodic.iter().any(|&p| p)).then_some(&self.blocks[..])
    }

    /// The blocks of [`Self::forward_blocks`] for the cells of the sort just done, from
    /// occupied block to occupied block (a sparse grid may have far more planes and rows than
    /// particles): each ends before the next band's first cell (the next plane's after the
    /// last band).
    fn find_blocks(&self) -> Vec<Vec<std::ops::Range<usize>>> {
        if self.periodic.iter().any(|&p| p) {
            return Vec::new();
        }
        let (n, ny) = (self.cell_of_particle.len(), self.n[1]);
        let mut colours = vec![Vec::new(); COLOURS];
        let mut lo = 0;
        while lo < n {
            let [_, y, z] = self.sorted_cell(lo);
            let b = y / SUB;
            let next = self.key([0, ((b + 1) * SUB).min(ny), z]);
            // Keys ascend with the sorted index.
            let hi = self
                .cell_of_particle
                .partition_point(|&c| self.key_of(c) < next);
            colours[(z % (SUB + 1)) * 3 + b % 3].push(lo..hi);
            lo = hi;
        }
        colours
    }

    /// Whether [`Self::runs`] may be used: each candidate's displacement is then
    /// `p_i - (p_j + shift)` with the run's shift (false where pairs need the minimum image
    /// one by one: moving particles on a periodic axis, or too few cells across one).
    #[inline]
    pub fn runs_exact(&self) -> bool {
        self.shifts_exact && !(self.track && self.periodic.iter().any(|&p| p))
    }

    /// The runs of contiguous candidates around particle `i` (itself included), in the order
    /// [`Self::for_each_neighbour`] visits them, each with the image shift that makes
    /// `p_i - (p_j + shift)` candidate `j`'s displacement; the caller tests the radius itself,
    /// which lets a pair term run over a whole run without branches. The iterator's `next` is
    /// inlined where it is called, so a caller compiled for wider vector units keeps its loop
    /// in them. Requires [`Self::runs_exact`].
    #[inline(always)]
    pub fn runs(&self, i: usize) -> Runs<'_> {
        debug_assert!(self.runs_exact());
        self.walk(i)
    }

    /// The runs of contiguous particles in the cells around particle `i`'s sorted cell:
    /// consecutive cells along x with one image shift (cells are numbered along x first),
    /// rows in y, then planes in z.
    #[inline(always)]
    fn walk(&self, i: usize) -> Runs<'_> {
        let c = self.sorted_cell(i);
        let (ax, nx) = around(c[0], self.n[0], self.periodic[0], self.length[0]);
        let mut segments = [(0usize, 0usize, 0.0f64); 2 * SUB + 1];
        let mut nseg = 0;
        for &(k, shift) in &ax[..nx] {
            match segments[..nseg].last_mut() {
                Some((_, last, s)) if *last + 1 == k && *s == shift => *last = k,
                _ => {
                    segments[nseg] = (k, k, shift);
                    nseg += 1;
                }
            }
        }
        Runs {
            cells: self,
            axes: [1, 2].map(|a| around(c[a], self.n[a], self.periodic[a], self.length[a])),
            segments,
            nseg,
            y: 0,
            z: 0,
            x: 0,
        }
    }

    /// The interaction radius the cells were built for.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Particles of the cells with indices `first..=last` (consecutive along x), after a
    /// sort: contiguous, as the sort orders them by cell index.
    #[inline(always)]
    fn particles_in_run(&self, first: u64, last: u64) -> std::ops::Range<usize> {
        match &self.cells {
            Cells::Dense { start } => {
                start[first as usize] as usize..start[last as usize + 1] as usize
            }
            Cells::Sparse { .. } => self.sparse_run(first, last),
        }
    }

    /// [`Self::particles_in_run`] over occupied cells only: the run starts at its first
    /// occupied cell and ends after its last (out of line: the dense grid is the common case).
    #[inline(never)]
    fn sparse_run(&self, first: u64, last: u64) -> std::ops::Range<usize> {
        let mut lo = None;
        let mut hi = 0..0;
        for key in first..=last {
            let r = self.particles_in(key);
            if !r.is_empty() {
                lo.get_or_insert(r.start);
                hi = r;
            }
        }
        lo.map_or(0..0, |lo| lo..hi.end)
    }

    /// Pairs within the radius, each counted from both sides.
    pub fn pair_count(&self, parts: &Particles) -> usize {
        (0..parts.len())
            .into_par_iter()
            .map(|i| {
                let mut c = 0;
                self.for_each_neighbour(parts, i, |_, _, _| c += 1);
                c
            })
            .sum()
    }

    pub fn bytes(&self) -> usize {
        let cells = match &self.cells {
            Cells::Dense { start } => start.capacity() * 4,
            // hashbrown: key, value and a control byte per bucket.
            Cells::Sparse { slot, start, keys } => {
                slot.capacity() * 13 + start.capacity() * 4 + keys.capacity() * 8
            }
        };
        cells
            + self.cell_of_particle.capacity() * 4
            + self.reference.capacity() * 24
            + self.mixed.capacity()
            + self.blocks.iter().map(|c| c.capacity() * 16).sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radius_test_in_avx2_sets_the_same_bits_as_the_lane_loop() {
        if !has_avx2() {
            return;
        }
        let mut rng = fastrand::Rng::with_seed(7);
        let n = 64;
        for round in 0..2000 {
            let q = [rng.f64(), rng.f64(), rng.f64()];
            let mut pos = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            for i in 0..n {
                for (a, s) in pos.iter_mut().enumerate() {
                    s[i] = match rng.u8(0..10) {
                        // At the particle itself, and a NaN (never a hit).
                        0 => q[a],
                        1 if round % 7 == 0 => f64::NAN,
                        _ => q[a] + 0.3 * (rng.f64() - 0.5),
                    };
                }
            }
            let j = rng.usize(0..=n - LANES);
            // A radius at one candidate's own distance: the strict compare shows.
            let d = [0, 1, 2].map(|a| q[a] - pos[a][j + 3]);
            let at = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let r2max = if round % 2 == 0 { at } else { 0.02 };
            let r2min = if round % 3 == 0 { -1.0 } else { 0.0 };
            let view = [&pos[0][..], &pos[1][..], &pos[2][..]];
            let wide = within_lanes(true, q, view, j, r2max, r2min);
            let lanes = within_lanes(false, q, view, j, r2max, r2min);
            assert_eq!(wide, lanes, "round {round}");
        }
    }

    #[test]
    fn marked_lanes_gathers_the_flags_in_order() {
        let mut rng = fastrand::Rng::with_seed(3);
        for _ in 0..1000 {
            let keep: Vec<bool> = (0..11).map(|_| rng.bool()).collect();
            let j = rng.usize(0..=3);
            let expect = (0..LANES).fold(0, |m, l| m | (usize::from(keep[j + l]) << l));
            assert_eq!(marked_lanes(&keep, j), expect);
        }
    }

    #[test]
    fn forward_blocks_find_each_pair_once_and_a_colour_never_writes_one_particle_twice() {
        // A jittered 3D cloud (and a 2D one), moved within half the skin after the sort, as
        // a moving case's particles are between sorts.
        // The cloud alone in a domain 30 times as wide: a sparse grid, whose planes and rows
        // are mostly empty.
        for (dim, sparse) in [(3, false), (2, false), (3, true)] {
            let mut rng = fastrand::Rng::with_seed(11 + dim as u64);
            let (dx, n) = (0.1, if dim == 3 { 12 } else { 40 });
            let wide = if sparse { 30.0 } else { 1.0 } * n as f64 * dx;
            let domain = Domain {
                lo: [0.0; 3],
                hi: [wide, wide, if dim == 3 { wide } else { 0.0 }],
                periodic: [false; 3],
            };
            let mut p = Particles {
                dimension: dim,
                ..Default::default()
            };
            let nz = if dim == 3 { n } else { 1 };
            for k in 0..nz {
                for j in 0..n {
                    for i in 0..n {
                        let mut at = |c: usize| (c as f64 + 0.2 + 0.6 * rng.f64()) * dx;
                        let z = if dim == 3 { at(k) } else { 0.0 };
                        p.push([at(i), at(j), z], 0, 1.0, 1.0, 1.0, 1.0, 1.0, true);
                    }
                }
            }
            let radius = 2.6 * dx;
            let mut cells = CellList::new(&domain, dim, radius);
            cells.track_motion(true);
            cells.sort(&mut p);
            let step = 0.45 * SKIN * radius / 3f64.sqrt();
            for i in 0..p.len() {
                p.x[i] += step * (2.0 * rng.f64() - 1.0);
                p.y[i] += step * (2.0 * rng.f64() - 1.0);
                if dim == 3 {
                    p.z[i] += step * (2.0 * rng.f64() - 1.0);
                }
            }
            assert!(!cells.refresh(&mut p));
            assert_eq!(matches!(cells.cells, Cells::Sparse { .. }), sparse);
            let blocks = cells.forward_blocks().unwrap();
            let mut row_of = vec![usize::MAX; p.len()];
            let mut found = std::collections::HashSet::new();
            for (c, colour) in blocks.iter().enumerate() {
                // Particles written by this colour's blocks: each by one block at most.
                let mut writer = vec![usize::MAX; p.len()];
                for (b, block) in colour.iter().enumerate() {
                    for i in block.clone() {
                        assert_eq!(row_of[i], usize::MAX, "particle {i} in two blocks");
                        row_of[i] = c;
                        let mut written = vec![i];
                        cells.for_each_hits_after(
                            i,
                            p.position(i),
                            [&p.x, &p.y, &p.z],
                            radius * radius,
                            None,
                            |hits, _| {
                                for &j in hits {
                                    assert!(j as usize > i);
                                    assert!(found.insert((i, j as usize)), "pair found twice");
                                    written.push(j as usize);
                                }
                            },
                        );
                        for w in written {
                            assert!(writer[w] == usize::MAX || writer[w] == b, "colour {c}");
                            writer[w] = b;
                        }
                    }
                }
            }
            assert!(
                row_of.iter().all(|&c| c != usize::MAX),
                "every particle has a row"
            );
            // Every pair within the radius, by brute force, once.
            let mut pairs = 0;
            for i in 0..p.len() {
                for j in i + 1..p.len() {
                    let d = [p.x[i] - p.x[j], p.y[i] - p.y[j], p.z[i] - p.z[j]];
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < radius * radius {
                        assert!(found.contains(&(i, j)), "pair {i} {j} missed");
                        pairs += 1;
                    }
                }
            }
            assert_eq!(pairs, found.len());
            assert!(pairs > 5 * p.len(), "{pairs} pairs");
        }
    }

    fn lattice(n: usize, dx: f64) -> Particles {
        let mut p = Particles {
            dimension: 2,
            ..Default::default()
        };
        for j in 0..n {
            for i in 0..n {
                let pos = [(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx, 0.0];
                p.push(pos, 0, 1.0, 1.0, 1.0, 1.0, 1.0, true);
            }
        }
        p
    }

    /// The square 2D domain of an `n` x `n` lattice of spacing `dx`.
    fn square(n: usize, dx: f64, periodic: [bool; 2]) -> Domain {
        Domain {
            lo: [0.0; 3],
            hi: [n as f64 * dx, n as f64 * dx, 0.0],
            periodic: [periodic[0], periodic[1], false],
        }
    }

    /// Particles within `radius` of particle `i` (minimum image), by brute force, in order.
    fn brute_neighbours(cells: &CellList, parts: &Particles, i: usize, radius: f64) -> Vec<usize> {
        (0..parts.len())
            .filter(|&j| {
                let d = cells.displacement(parts.position(i), parts.position(j));
                j != i && d[0] * d[0] + d[1] * d[1] < radius * radius
            })
            .collect()
    }

    /// What `for_each_neighbour` gives particle `i`, in order.
    fn found_neighbours(cells: &CellList, parts: &Particles, i: usize) -> Vec<usize> {
        let mut found: Vec<usize> = Vec::new();
        cells.for_each_neighbour(parts, i, |j, _, _| found.push(j));
        found.sort();
        found
    }

    #[test]
    fn matches_brute_force_with_periodic_axes() {
        let n = 12;
        let dx = 0.1;
        let domain = square(n, dx, [true, false]);
        let mut parts = lattice(n, dx);
        let radius = 0.26;
        let mut cells = CellList::new(&domain, 2, radius);
        cells.sort(&mut parts);
        // Tracked cells (moving particles) take the minimum image per pair instead of the
        // per-cell shifts: the same neighbours and displacements.
        let mut tracked = cells.clone();
        tracked.track_motion(true);
        tracked.sort(&mut parts.clone());
        for i in 0..parts.len() {
            let found = found_neighbours(&cells, &parts, i);
            let mut per_pair: Vec<(usize, [f64; 3])> = Vec::new();
            tracked.for_each_neighbour(&parts, i, |j, d, _| per_pair.push((j, d)));
            let mut from_cells: Vec<(usize, [f64; 3])> = Vec::new();
            cells.for_each_neighbour(&parts, i, |j, d, _| from_cells.push((j, d)));
            per_pair.sort_by_key(|e| e.0);
            from_cells.sort_by_key(|e| e.0);
            assert_eq!(per_pair.len(), from_cells.len());
            for (a, b) in per_pair.iter().zip(&from_cells) {
                assert_eq!(a.0, b.0);
                assert!(
                    (0..3).all(|k| (a.1[k] - b.1[k]).abs() < 1e-12),
                    "{a:?} {b:?}"
                );
            }
            assert_eq!(
                found,
                brute_neighbours(&cells, &parts, i, radius),
                "particle {i}"
            );
            // periodic in x, so every particle has the full x-neighbourhood
            let x_row = found.iter().filter(|&&j| parts.y[j] == parts.y[i]).count();
            assert_eq!(x_row, 4, "particle {i} at {:?}", parts.position(i));
        }
    }

    #[test]
    fn tracked_cells_stay_complete_within_their_skin_and_restore_as_sorted() {
        let (n, dx) = (16, 0.1);
        let domain = square(n, dx, [true, false]);
        let radius = 0.26;
        let mut parts = lattice(n, dx);
        let mut cells = CellList::new(&domain, 2, radius);
        cells.track_motion(true);
        cells.sort(&mut parts);
        let sorts = cells.sorts();
        // Every particle moves by up to just under half the skin, in varied directions.
        let half_skin = 0.5 * SKIN * radius;
        for i in 0..parts.len() {
            let a = i as f64 * 2.399;
            let d = 0.999 * half_skin * ((i * 7) % 10) as f64 / 9.0;
            parts.x[i] = domain.wrap(0, parts.x[i] + d * a.cos());
            parts.y[i] += d * a.sin();
        }
        assert!(!cells.refresh(&mut parts), "moved less than half the skin");
        assert_eq!(cells.sorts(), sorts);
        for i in 0..parts.len() {
            assert_eq!(
                found_neighbours(&cells, &parts, i),
                brute_neighbours(&cells, &parts, i, radius),
                "particle {i}"
            );
        }
        // A state restored from these positions rebuilds the cells of the last sort, so the
        // search finds the same candidates in the same order.
        let mut restored = CellList::new(&domain, 2, radius);
        restored.track_motion(true);
        let mut copy = parts.clone();
        restored.restore_reference(&mut copy, cells.reference());
        assert_eq!(copy.x, parts.x);
        assert_eq!(restored.cell_of_particle, cells.cell_of_particle);
        assert_eq!(restored.reference, cells.reference);
        assert_eq!(restored.mixed, cells.mixed);
        for i in 0..parts.len() {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            cells.for_each_neighbour(&parts, i, |j, d, _| a.push((j, d)));
            restored.for_each_neighbour(&copy, i, |j, d, _| b.push((j, d)));
            assert_eq!(a, b, "particle {i}");
        }
        // A reference that cannot be the last sort's (here: not in cell order) gives a plain
        // sort at the current positions instead, which is still complete.
        let mut scrambled = cells.reference().to_vec();
        scrambled.reverse();
        let mut fallback = CellList::new(&domain, 2, radius);
        fallback.track_motion(true);
        let mut copy = parts.clone();
        fallback.restore_reference(&mut copy, &scrambled);
        assert_eq!(fallback.reference.len(), copy.len());
        assert!((0..copy.len()).all(|i| fallback.reference[i] == copy.position(i)));
        // Half the skin once exceeded, the particles are re-sorted.
        parts.y[0] += 1.002 * half_skin; // particle 0 had not moved
        assert!(cells.refresh(&mut parts));
        assert_eq!(cells.sorts(), sorts + 1);
    }

    #[test]
    fn tracked_cells_know_which_particles_meet_another_phase() {
        let (n, dx) = (16, 0.1);
        let domain = square(n, dx, [false, false]);
        let radius = 0.26;
        let mut parts = lattice(n, dx);
        for i in 0..parts.len() {
            parts.phase[i] = u16::from(parts.y[i] > 0.8);
        }
        let mut cells = CellList::new(&domain, 2, radius);
        // Untracked, every particle may meet another phase.
        cells.sort(&mut parts);
        assert!((0..parts.len()).all(|i| cells.meets_other_phases(i)));
        cells.track_motion(true);
        cells.sort(&mut parts);
        let reach = cell_reach(radius);
        for i in 0..parts.len() {
            let brute = (0..parts.len()).any(|j| {
                let d = cells.displacement(parts.position(i), parts.position(j));
                parts.phase[j] != parts.phase[i] && d[0] * d[0] + d[1] * d[1] < reach * reach
            });
            assert_eq!(cells.meets_other_phases(i), brute, "particle {i}");
        }
        // Rows far from the interface (y = 0.8) meet nothing else; the rows next to it do.
        assert!((0..parts.len()).any(|i| !cells.meets_other_phases(i)));
        assert!((0..parts.len()).any(|i| cells.meets_other_phases(i)));
    }

    #[test]
    fn a_few_particles_in_a_vast_domain_keep_only_their_cells() {
        // 256 particles in a 100 m x 100 m domain: half a million cells of 2.7 cm, of which
        // the particles occupy a few dozen. Memory follows the particles.
        let (n, dx, radius) = (16, 0.1, 0.26);
        let domain = Domain {
            lo: [0.0; 3],
            hi: [100.0, 100.0, 0.0],
            periodic: [false; 3],
        };
        let mut parts = lattice(n, dx);
        let mut cells = CellList::new(&domain, 2, radius);
        assert!(cells.grid_cells() > 5e5);
        cells.track_motion(true);
        cells.sort(&mut parts);
        assert!(matches!(cells.cells, Cells::Sparse { .. }));
        let per_particle = cells.bytes() as f64 / parts.len() as f64;
        println!("sparse cells: {per_particle:.0} bytes per particle for 256 particles");
        assert!(per_particle < 200.0, "{per_particle}");
        for i in 0..parts.len() {
            assert_eq!(
                found_neighbours(&cells, &parts, i),
                brute_neighbours(&cells, &parts, i, radius),
                "particle {i}"
            );
        }
        // The same particles in a snug domain sort densely, and a dense and a sparse grid of
        // the same cells give the same order: by cell, then as before.
        let snug = square(n, dx, [false, false]);
        let mut dense = CellList::new(&snug, 2, radius);
        let mut p2 = lattice(n, dx);
        dense.sort(&mut p2);
        assert!(matches!(dense.cells, Cells::Dense { .. }));
        let mut sparse = dense.clone();
        let mut p3 = lattice(n, dx);
        // Scrambled, then sorted both ways.
        p3.permute(&(0..p3.len()).rev().collect::<Vec<_>>());
        let mut p4 = p3.clone();
        dense.sort(&mut p4);
        sparse.sort_as(&mut p3, false);
        assert!(matches!(sparse.cells, Cells::Sparse { .. }));
        assert_eq!(p3.id, p4.id);
        for i in 0..p3.len() {
            assert_eq!(
                found_neighbours(&sparse, &p3, i),
                found_neighbours(&dense, &p4, i)
            );
        }
    }

    #[test]
    fn few_cells_on_a_periodic_axis_fall_back_to_the_minimum_image_per_pair() {
        // 4 cells across x: the per-cell shifts would see a cell twice, so pairs are wrapped
        // one by one.
        let (n, dx, radius) = (4, 0.1, 0.19);
        let domain = square(n, dx, [true, true]);
        let mut parts = lattice(n, dx);
        let mut cells = CellList::new(&domain, 2, radius);
        assert!(!cells.shifts_exact);
        cells.track_motion(true);
        cells.sort(&mut parts);
        for i in 0..parts.len() {
            let found = found_neighbours(&cells, &parts, i);
            // Periodic both ways: each particle sees its 8 lattice neighbours (dx and dx sqrt 2).
            assert_eq!(found.len(), 8, "particle {i}: {found:?}");
        }
    }
}
