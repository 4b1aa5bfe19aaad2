//! Filling a lattice from a distance function, block by block: a block of lattice points
//! whose centre lies farther from the surface than the block's half-diagonal is wholly on one
//! side of it, so one query decides all its points. Only blocks the surface passes through are
//! split, down to single points: a fill costs about as many queries as there are lattice
//! points near the surface, not in the volume.

/// The part of the domain's lattice a region covers: points `lo + (i + 1/2) dx`, indices
/// `range[a].0 .. range[a].1` per axis of `n`.
pub struct Lattice {
    pub n: [usize; 3],
    pub range: [(usize, usize); 3],
    pub dx: f64,
    pub lo: [f64; 3],
}

/// Blocks at most this many points are split on one thread (below it rayon's task cost shows).
const SERIAL: usize = 4096;

impl Lattice {
    /// Linear indices of the points whose `depth` lies in `(above, below)`. `depth` must be a
    /// distance (1-Lipschitz: it changes by at most the distance moved), signed.
    pub fn fill(
        &self,
        depth: &(dyn Fn([f64; 3]) -> f64 + Sync),
        above: f64,
        below: f64,
    ) -> Vec<u64> {
        let b = [self.range[0], self.range[1], self.range[2]];
        let mut out = Vec::new();
        self.block(depth, above, below, b, &mut out);
        out
    }

    fn point(&self, i: [usize; 3]) -> [f64; 3] {
        std::array::from_fn(|a| self.lo[a] + (i[a] as f64 + 0.5) * self.dx)
    }

    fn push_all(&self, b: [(usize, usize); 3], out: &mut Vec<u64>) {
        let n = self.n;
        for k in b[2].0..b[2].1 {
            for j in b[1].0..b[1].1 {
                let row = n[0] as u64 * (j as u64 + n[1] as u64 * k as u64);
                out.extend((b[0].0..b[0].1).map(|i| i as u64 + row));
            }
        }
    }

    fn block(
        &self,
        depth: &(dyn Fn([f64; 3]) -> f64 + Sync),
        above: f64,
        below: f64,
        b: [(usize, usize); 3],
        out: &mut Vec<u64>,
    ) {
        let len: [usize; 3] = std::array::from_fn(|a| b[a].1.saturating_sub(b[a].0));
        let count = len[0] * len[1] * len[2];
        if count == 0 {
            return;
        }
        // Centre of the block's points and the farthest point from it.
        let centre: [f64; 3] =
            std::array::from_fn(|a| self.lo[a] + (0.5 * (b[a].0 + b[a].1) as f64) * self.dx);
        let half = 0.5
            * self.dx
            * (0..3)
                .map(|a| ((len[a] - 1) as f64).powi(2))
                .sum::<f64>()
                .sqrt();
        if count == 1 {
            let d = depth(self.point([b[0].0, b[1].0, b[2].0]));
            if d > above && d < below {
                self.push_all(b, out);
            }
            return;
        }
        let d = depth(centre);
        if d - half > above && d + half < below {
            return self.push_all(b, out);
        }
        if d + half <= above || d - half >= below {
            return;
        }
        // Split along the longest axis.
        let a = (0..3).max_by_key(|&a| len[a]).expect("three axes");
        let mid = b[a].0 + len[a] / 2;
        let (mut first, mut second) = (b, b);
        first[a].1 = mid;
        second[a].0 = mid;
        if count > SERIAL {
            let (mut x, mut y) = (Vec::new(), Vec::new());
            rayon::join(
                || self.block(depth, above, below, first, &mut x),
                || self.block(depth, above, below, second, &mut y),
            );
            out.append(&mut x);
            out.append(&mut y);
        } else {
            self.block(depth, above, below, first, out);
            self.block(depth, above, below, second, out);
        }
    }
}
