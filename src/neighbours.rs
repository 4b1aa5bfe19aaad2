//! Cell-list neighbour search with periodic axes, and the spatial sort that puts particles of
//! one cell next to each other in memory.

use crate::case::Domain;
use crate::particles::Particles;

/// A uniform grid of cells at least one kernel support wide over the domain.
#[derive(Debug, Clone)]
pub struct CellList {
    dim: usize,
    origin: [f64; 3],
    cell: [f64; 3],
    n: [usize; 3],
    periodic: [bool; 3],
    length: [f64; 3],
    radius: f64,
    /// Particles of cell `c` are `start[c]..start[c + 1]` (after [`CellList::sort`]).
    start: Vec<u32>,
    /// Distinct neighbour cell coordinates per axis, for each cell coordinate on that axis.
    around: [Vec<Vec<usize>>; 3],
}

impl CellList {
    /// A grid for interaction radius `radius` over `domain`.
    pub fn new(domain: &Domain, dim: usize, radius: f64) -> Self {
        let mut n = [1usize; 3];
        let mut cell = [1.0; 3];
        let mut length = [0.0; 3];
        for a in 0..dim {
            length[a] = domain.length(a);
            let cells = (length[a] / radius).floor().max(1.0) as usize;
            n[a] = cells;
            cell[a] = length[a] / cells as f64;
        }
        let around = std::array::from_fn(|a| {
            (0..n[a])
                .map(|c| {
                    let mut cs: Vec<usize> = Vec::with_capacity(3);
                    for off in [-1i64, 0, 1] {
                        let k = c as i64 + off;
                        let k = if domain.periodic[a] {
                            k.rem_euclid(n[a] as i64)
                        } else if k < 0 || k >= n[a] as i64 {
                            continue;
                        } else {
                            k
                        } as usize;
                        if !cs.contains(&k) {
                            cs.push(k);
                        }
                    }
                    cs
                })
                .collect()
        });
        CellList {
            dim,
            origin: domain.lo,
            cell,
            n,
            periodic: domain.periodic,
            length,
            radius,
            start: Vec::new(),
            around,
        }
    }

    fn coord(&self, a: usize, x: f64) -> usize {
        let c = ((x - self.origin[a]) / self.cell[a]).floor();
        (c.max(0.0) as usize).min(self.n[a] - 1)
    }

    fn cell_of(&self, p: [f64; 3]) -> usize {
        let c = [
            self.coord(0, p[0]),
            self.coord(1, p[1]),
            self.coord(2, p[2]),
        ];
        c[0] + self.n[0] * (c[1] + self.n[1] * c[2])
    }

    /// Sorts the particles by cell (so a cell's particles are contiguous and neighbours are
    /// close in memory) and records where each cell starts.
    pub fn sort(&mut self, parts: &mut Particles) {
        let ncells = self.n[0] * self.n[1] * self.n[2];
        let cells: Vec<usize> = (0..parts.len())
            .map(|i| self.cell_of(parts.position(i)))
            .collect();
        let mut order: Vec<usize> = (0..parts.len()).collect();
        order.sort_by_key(|&i| cells[i]);
        parts.permute(&order);
        self.start = vec![0; ncells + 1];
        for &c in &cells {
            self.start[c + 1] += 1;
        }
        for c in 0..ncells {
            self.start[c + 1] += self.start[c];
        }
    }

    /// Displacement `p - q` under the minimum-image convention on periodic axes.
    pub fn displacement(&self, p: [f64; 3], q: [f64; 3]) -> [f64; 3] {
        let mut d = [0.0; 3];
        for a in 0..self.dim {
            let mut v = p[a] - q[a];
            if self.periodic[a] {
                v -= self.length[a] * (v / self.length[a]).round();
            }
            d[a] = v;
        }
        d
    }

    /// Calls `f(j, r_ij, |r_ij|^2)` for every particle `j != i` closer than the radius.
    /// Requires [`CellList::sort`] to have been called on these particles.
    #[inline]
    pub fn for_each_neighbour(
        &self,
        parts: &Particles,
        i: usize,
        mut f: impl FnMut(usize, [f64; 3], f64),
    ) {
        let p = parts.position(i);
        let r2max = self.radius * self.radius;
        let c = [
            self.coord(0, p[0]),
            self.coord(1, p[1]),
            self.coord(2, p[2]),
        ];
        for &cz in &self.around[2][c[2]] {
            for &cy in &self.around[1][c[1]] {
                for &cx in &self.around[0][c[0]] {
                    let cell = cx + self.n[0] * (cy + self.n[1] * cz);
                    let range = self.start[cell] as usize..self.start[cell + 1] as usize;
                    for j in range {
                        if j == i {
                            continue;
                        }
                        let d = self.displacement(p, parts.position(j));
                        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        if r2 < r2max {
                            f(j, d, r2);
                        }
                    }
                }
            }
        }
    }

    pub fn bytes(&self) -> usize {
        self.start.capacity() * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn matches_brute_force_with_periodic_axes() {
        let n = 12;
        let dx = 0.1;
        let domain = Domain {
            lo: [0.0; 3],
            hi: [n as f64 * dx, n as f64 * dx, 0.0],
            periodic: [true, false, false],
        };
        let mut parts = lattice(n, dx);
        let radius = 0.26;
        let mut cells = CellList::new(&domain, 2, radius);
        cells.sort(&mut parts);
        for i in 0..parts.len() {
            let mut found: Vec<usize> = Vec::new();
            cells.for_each_neighbour(&parts, i, |j, _, _| found.push(j));
            found.sort();
            let mut brute: Vec<usize> = (0..parts.len())
                .filter(|&j| {
                    let d = cells.displacement(parts.position(i), parts.position(j));
                    j != i && d[0] * d[0] + d[1] * d[1] < radius * radius
                })
                .collect();
            brute.sort();
            assert_eq!(found, brute, "particle {i}");
            // periodic in x, so every particle has the full x-neighbourhood
            let x_row = found.iter().filter(|&&j| parts.y[j] == parts.y[i]).count();
            assert_eq!(x_row, 4, "particle {i} at {:?}", parts.position(i));
        }
    }
}
