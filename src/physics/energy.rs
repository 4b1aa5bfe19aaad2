//! The SPH energy equation in the Cleary–Monaghan form (physics.md §1):
//!
//! ```text
//! m_i cp_i dT_i/dt = sum_j a_ij (T_j - T_i),
//! a_ij = 4 m_i m_j / (rho_i rho_j) * k_i k_j / (k_i + k_j) * (-F_ij) * c,
//! F_ij = (r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2)
//! ```
//!
//! `a_ij` is built from symmetric sub-expressions only, so `a_ij == a_ji` bit for bit and the
//! heat one particle gains is exactly what its partner loses. `c` is the optional lattice
//! correction (see [`laplacian_scale`]); it is one number for the whole case, so it keeps the
//! symmetry.
//!
//! For particles at rest the pair coefficients are built once into a CSR list. Each row holds
//! first the neighbours of the particle's own phase, then those of other phases (the "cross"
//! segment): the cross sums give the heat flow between phases (wall heat flow) for free. For
//! moving particles, whose pairs change every step, [`MovingConduction`] computes the same
//! coefficients from the neighbour search as the sweep meets them.

use rayon::prelude::*;

use crate::kernel::Kernel;
use crate::neighbours::CellList;
use crate::parallel::{gather, hit_chunks, lane_sum, CHUNK, LANES};
use crate::particles::Particles;

/// Pair coefficients of the energy equation, row by particle.
#[derive(Debug, Clone, Default)]
pub struct Conduction {
    /// Row `i` is `offset[i]..offset[i + 1]`.
    offset: Vec<usize>,
    /// Start of row `i`'s cross-phase segment.
    split: Vec<usize>,
    neighbour: Vec<u32>,
    coef: Vec<f64>,
    /// 1 / (m cp) for particles that evolve, 0 for fixed ones.
    inv_capacity: Vec<f64>,
}

/// `F(r) = r dW/dr / (r^2 + eta^2)`: the scalar in the pair term, negative inside the support.
#[inline]
pub fn pair_factor(kernel: &(impl Kernel + ?Sized), r2: f64, eta2: f64) -> f64 {
    let r = r2.sqrt();
    r2 * kernel.dw_dr_over_r(r) / (r2 + eta2)
}

/// The factor that makes the discrete operator exact for a quadratic temperature field on the
/// initial lattice (spacing `dx`) in the interior: `c = -1 / sum_j V_j x_j^2 F(r_j)`.
///
/// On a lattice the second moment of the kernel term differs from its continuum value (-1) by
/// a few per cent that depend on `h/dx` and `eta` but not on `dx`, so without it the error
/// stalls at a diffusivity error of that size under refinement at fixed `h/dx`.
pub fn laplacian_scale(kernel: &(impl Kernel + ?Sized), dx: f64, dim: usize, eta2: f64) -> f64 {
    -1.0 / lattice_sum(kernel, dx, dim, |vol, x, r2| {
        vol * x * x * pair_factor(kernel, r2, eta2)
    })
}

/// `sum_j V_j (-F(r_j))` over a full lattice of spacing `dx` around a particle (volumes
/// `dx^dim`): with `a_ij = 4 V_i V_j k_ij (-F) c`, a particle surrounded by neighbours of
/// harmonic conductivity `k_ij` exchanges `4 V_i k_ij c` times this per kelvin of difference,
/// the most its pairs can carry.
pub fn lattice_pair_sum(kernel: &(impl Kernel + ?Sized), dx: f64, dim: usize, eta2: f64) -> f64 {
    lattice_sum(kernel, dx, dim, |vol, _, r2| {
        -(vol * pair_factor(kernel, r2, eta2))
    })
}

/// `sum_j f(V_j, x_j, r_j^2)` over the lattice points of spacing `dx` within the kernel's
/// support around the origin (not the origin itself), `V_j = dx^dim`.
fn lattice_sum(
    kernel: &(impl Kernel + ?Sized),
    dx: f64,
    dim: usize,
    f: impl Fn(f64, f64, f64) -> f64,
) -> f64 {
    let n = (kernel.support() / dx).ceil() as i64 + 1;
    let vol = dx.powi(dim as i32);
    let kz = if dim == 3 { n } else { 0 };
    let mut m = 0.0;
    for k in -kz..=kz {
        for j in -n..=n {
            for i in -n..=n {
                let x = i as f64 * dx;
                let r2 = x * x + (j as f64 * dx).powi(2) + (k as f64 * dx).powi(2);
                if r2 == 0.0 || r2 >= kernel.support().powi(2) {
                    continue;
                }
                m += f(vol, x, r2);
            }
        }
    }
    m
}

/// What particle `i`'s counted neighbours (`counted(j)`) say of a face beyond it, each pair
/// taken as if `j` were of `i`'s material (the ghosts beyond a face are the body continued):
/// the pairs' first moment `sum_j a_ij (x_j - x_i)` (the neighbourhood's geometry only: it
/// cancels in a full neighbourhood, whatever materials fill it), its scale `sum_j a_ij |r_ij|`,
/// the colour of the counted particles with `i` itself, and whether a neighbour was left out.
struct FaceSums {
    moment: [f64; 3],
    scale: f64,
    colour: f64,
    left_out: bool,
}

impl FaceSums {
    fn of(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        eta2: f64,
        scale: f64,
        i: usize,
        counted: impl Fn(usize) -> bool,
    ) -> Self {
        let (vi, ki) = (parts.volume(i), parts.heat_cond(i));
        let mut s = FaceSums {
            moment: [0.0; 3],
            scale: 0.0,
            colour: vi * kernel.w(0.0),
            left_out: false,
        };
        cells.for_each_neighbour(parts, i, |j, r, r2| {
            if r2 == 0.0 {
                return;
            }
            if !counted(j) {
                s.left_out = true;
                return;
            }
            let a = 2.0 * vi * parts.volume(j) * ki * (-pair_factor(kernel, r2, eta2)) * scale;
            for (m, r) in s.moment.iter_mut().zip(r) {
                *m -= a * r;
            }
            s.scale += a * r2.sqrt();
            s.colour += parts.volume(j) * kernel.w(r2.sqrt());
        });
        s
    }

    fn moment_norm(&self) -> f64 {
        let m = self.moment;
        (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt()
    }

    /// Whether the moment stands above round-off (it cancels to round-off inside a body and
    /// along faces that touch other particles).
    fn meets_face(&self) -> bool {
        self.moment_norm() > 1e-6 * self.scale
    }
}

/// The evolving particles next to held ones, each with the direction into its body away from
/// them (unit) and its depth below the held surface [m]: what the pairs between them and the
/// held particles need to place the held surface where the geometry is (see
/// [`held_face_factor`]). Kept for the particles of a face only, with a slot per particle.
#[derive(Debug, Clone, Default)]
pub struct HeldFaces {
    /// Per particle, its entry in `face` plus one (0: none).
    slot: Vec<u32>,
    face: Vec<([f64; 3], f64)>,
}

impl HeldFaces {
    /// The faces at the particles' current positions, looked for among the evolving
    /// particles `near` selects (all that could have a held neighbour; the rest get none);
    /// `None` in a case whose particles all evolve or are all held.
    ///
    /// The [`FaceSums`] moment of the non-held neighbours points away from the held particles,
    /// and their colour gives the depth by the half-space profile, corrected for the face's
    /// curvature (see [`face_curvatures`]).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        eta2: f64,
        scale: f64,
        profile: &HalfSpaceColour,
        dim: usize,
        near: impl Fn(usize) -> bool + Sync,
    ) -> Option<Self> {
        if !parts.holds_and_evolves() {
            return None;
        }
        let (ids, mut face): (Vec<u32>, Vec<([f64; 3], f64)>) = (0..parts.len())
            .into_par_iter()
            .filter(|&i| parts.evolve[i] && near(i))
            .filter_map(|i| {
                let f = FaceSums::of(parts, cells, kernel, eta2, scale, i, |j| parts.evolve[j]);
                let norm = f.moment_norm();
                (f.left_out && f.meets_face()).then(|| {
                    let m = f.moment;
                    (
                        i as u32,
                        ([m[0] / norm, m[1] / norm, m[2] / norm], f.colour),
                    )
                })
            })
            .unzip();
        let mut slot = vec![0u32; parts.len()];
        for (k, &i) in ids.iter().enumerate() {
            slot[i as usize] = k as u32 + 1;
        }
        // Each entry holds (normal, colour) until the colour becomes the depth, in place.
        let bend = face_curvatures(parts, cells, kernel, dim, &ids, &slot, &face);
        face.par_iter_mut()
            .zip(bend)
            .for_each(|((_, chi), div)| *chi = profile.depth_bent(*chi, div, dim));
        Some(HeldFaces { slot, face })
    }

    /// Particle `i`'s face: the direction into its body and its depth.
    #[inline]
    pub fn get(&self, i: usize) -> Option<([f64; 3], f64)> {
        match self.slot[i] {
            0 => None,
            k => Some(self.face[k as usize - 1]),
        }
    }

    /// The particles of the faces.
    pub fn len(&self) -> usize {
        self.face.len()
    }

    pub fn is_empty(&self) -> bool {
        self.face.is_empty()
    }
}

/// The divergence of the face normals (into the body) at each face particle, `-(k1 + k2)` of
/// a face with principal curvatures `k1`, `k2` (positive where the body is convex): from the
/// face particles' normals by the first-order-consistent gradient (`sum_j V_j (n_j - n_i) x
/// grad W_ij` times the inverse of the same sum over `x_j - x_i`, exact for a linear field,
/// one-sided as the face band is), then averaged over the face neighbours by the kernel, as a
/// staircase's normals scatter by about a tenth of a radian from particle to particle.
fn face_curvatures(
    parts: &Particles,
    cells: &CellList,
    kernel: &(impl Kernel + ?Sized),
    dim: usize,
    ids: &[u32],
    slot: &[u32],
    faces: &[([f64; 3], f64)],
) -> Vec<f64> {
    use nalgebra::Matrix3;
    let normal = |j: usize| match slot[j] {
        0 => None,
        k => Some(faces[k as usize - 1].0),
    };
    // NaN at a corner or edge of the face (a neighbour's normal more than 45 degrees from
    // the particle's): the face is not smoothly curved there, and the expansion does not hold.
    let raw: Vec<f64> = ids
        .par_iter()
        .zip(faces)
        .map(|(&i, &(ni, _))| {
            let i = i as usize;
            let (mut g, mut m) = (Matrix3::<f64>::zeros(), Matrix3::<f64>::zeros());
            let mut smooth = true;
            cells.for_each_neighbour(parts, i, |j, r, r2| {
                let Some(nj) = normal(j) else { return };
                if r2 == 0.0 {
                    return;
                }
                smooth &= ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2] > SMOOTH_FACE;
                // grad_i W_ij = r dW/dr / |r| with r = x_i - x_j.
                let f = parts.volume(j) * kernel.dw_dr_over_r(r2.sqrt());
                for a in 0..dim {
                    for b in 0..dim {
                        g[(a, b)] += (nj[a] - ni[a]) * r[b] * f;
                        m[(a, b)] -= r[a] * r[b] * f;
                    }
                }
            });
            if dim == 2 {
                m[(2, 2)] = 1.0;
            }
            if smooth {
                m.try_inverse().map_or(0.0, |inv| (g * inv).trace())
            } else {
                f64::NAN
            }
        })
        .collect();
    ids.par_iter()
        .zip(&raw)
        .map(|(&i, own)| {
            let own = *own;
            if own.is_nan() {
                return 0.0;
            }
            let (mut w, mut wd) = (kernel.w(0.0), kernel.w(0.0) * own);
            cells.for_each_neighbour(parts, i as usize, |j, _, r2| {
                if r2 == 0.0 || slot[j] == 0 {
                    return;
                }
                let d = raw[slot[j] as usize - 1];
                if !d.is_nan() {
                    let k = kernel.w(r2.sqrt());
                    w += k;
                    wd += k * d;
                }
            });
            wd / w
        })
        .collect()
}

/// Face normals closer than this (cosine, 45 degrees) count as one smoothly curved face.
const SMOOTH_FACE: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// For the pair of `i` and `j` when one (`e`) evolves next to held particles and the other is
/// held: `e` and the factor on its own material's pair coefficient. The held particle's
/// temperature stands at the held surface, not at its own position: the temperature is
/// continued linearly from `e` (depth `d` below the surface) through the surface, so over the
/// pair's span `(x_e - x_h) . n = d + s` it differs from `T_e` by `(T_w - T_e)(d + s) / d`, a
/// factor `(d + s) / d` (at least 1, at most 8; a full-support continuation of `e`'s
/// material, which replaces the harmonic mean with the wall's conductivity). The same for
/// both rows, so the pair stays symmetric.
#[inline]
fn held_face_factor(
    parts: &Particles,
    faces: &HeldFaces,
    i: usize,
    j: usize,
    r: [f64; 3],
) -> Option<(usize, f64)> {
    let (e, sign) = match (parts.evolve[i], parts.evolve[j]) {
        (true, false) => (i, 1.0),
        (false, true) => (j, -1.0),
        _ => return None,
    };
    let (n, d) = faces.get(e)?;
    if d <= 0.0 {
        return None;
    }
    // r = x_i - x_j: x_e - x_h is r for e = i, -r for e = j.
    let span = sign * (r[0] * n[0] + r[1] * n[1] + r[2] * n[2]);
    Some((e, (span / d).clamp(1.0, 8.0)))
}

/// The coefficient of a pair that [`held_face_factor`] places (`e` evolves, `factor` from it):
/// `e`'s own material continued to the held surface (no wall material in series: the wall is
/// held), the same bits in both rows.
#[inline]
fn held_pair_coefficient(
    parts: &Particles,
    e: usize,
    h: usize,
    pf: f64,
    scale: f64,
    factor: f64,
) -> f64 {
    2.0 * parts.volume(e) * parts.volume(h) * parts.heat_cond(e) * (-pf) * scale * factor
}

/// A particle near a phase's free face (no particle of any phase beyond it: the outside a
/// Robin interface couples to), with what its missing neighbours would have carried.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceParticle {
    pub id: u32,
    /// `|sum_j a_ij (x_j - x_i)|` over all its neighbours [W m/K], each pair taken in the
    /// particle's own material: in a full neighbourhood the pairs' first moment cancels
    /// (whatever phases fill it), so this is the moment of the missing pairs, the
    /// conductance they would give per unit of temperature gradient across the face. Over a
    /// plane face it sums to `k A` (the lattice correction makes a full lattice's flux exact).
    pub moment: f64,
    /// Distance from the face [m], from the particle's colour (all particles, itself
    /// included) by the kernel's half-space profile, anchored to the lattice's sums at the
    /// layers' half-integer depths.
    pub depth: f64,
    /// The particle's conductivity [W/m/K].
    pub heat_cond: f64,
}

/// The particles of `phase` near its free face, as [`FaceParticle`]s.
#[allow(clippy::too_many_arguments)]
pub fn free_face(
    parts: &Particles,
    cells: &CellList,
    kernel: &(impl Kernel + ?Sized),
    eta2: f64,
    scale: f64,
    dx: f64,
    dim: usize,
    phase: u16,
) -> Vec<FaceParticle> {
    let profile = HalfSpaceColour::new(kernel, dx, dim);
    (0..parts.len())
        .into_par_iter()
        .filter(|&i| parts.phase[i] == phase)
        .filter_map(|i| {
            let f = FaceSums::of(parts, cells, kernel, eta2, scale, i, |_| true);
            f.meets_face().then(|| FaceParticle {
                id: parts.id[i],
                moment: f.moment_norm(),
                depth: profile.depth(f.colour),
                heat_cond: parts.heat_cond(i),
            })
        })
        .collect()
}

/// The colour (`sum V_j W`, itself included) of a lattice particle at `depth` below a plane
/// face its lattice (spacing `dx`, aligned with the face) fills.
fn lattice_colour(kernel: &(impl Kernel + ?Sized), dx: f64, dim: usize, depth: f64) -> f64 {
    let n = (kernel.support() / dx).ceil() as i64 + 1;
    let vol = dx.powi(dim as i32);
    let lateral = if dim == 3 { n } else { 0 };
    let mut chi = 0.0;
    // Layers at depth + k dx inside the body (k from the shallowest one down).
    let first = -((depth / dx - 1e-9).floor() as i64);
    for k in first..=n {
        for a in -n..=n {
            for b in -lateral..=lateral {
                let r2 = ((k * k + a * a + b * b) as f64) * dx * dx;
                chi += vol * kernel.w(r2.sqrt());
            }
        }
    }
    chi
}

/// The colour `chi(d)` of a point at depth `d` inside a half-space filled at unit density
/// (the fraction of the kernel's weight inside), tabulated from the kernel's radial profile,
/// and its inverse.
pub struct HalfSpaceColour {
    support: f64,
    /// chi at depths `k * support / (len - 1)` (1/2 to 1).
    table: Vec<f64>,
    /// At the same depths, the second lateral moment of the kernel over the face's plane,
    /// `int W rho^2 dA` (2D: `int W u^2 du`): a face bent by principal curvatures `k1`, `k2`
    /// (convex positive) leaves out a shell `(k1 x^2 + k2 y^2) / 2` thick between it and its
    /// tangent plane, so the colour reads `(k1 + k2) / (2 (dim - 1))` times this less.
    bend: Vec<f64>,
}

impl HalfSpaceColour {
    pub fn new(kernel: &(impl Kernel + ?Sized), dx: f64, dim: usize) -> Self {
        let support = kernel.support();
        // The kernel over the plane at height z, weighted by `f` of the squared lateral
        // distance rho^2: 3D int_{|z|}^{s} W(r) f(r^2 - z^2) 2 pi r dr (rings r^2 = z^2 +
        // rho^2), 2D 2 int_0^{u} W(sqrt(z^2 + u^2)) f(u^2) du; midpoint rules.
        let n_r = 1000;
        let over_plane = |z: f64, f: &dyn Fn(f64) -> f64| -> f64 {
            let z = z.abs();
            if dim == 3 {
                let dr = (support - z) / n_r as f64;
                (0..n_r)
                    .map(|k| {
                        let r = z + (k as f64 + 0.5) * dr;
                        kernel.w(r) * f(r * r - z * z) * 2.0 * std::f64::consts::PI * r * dr
                    })
                    .sum()
            } else {
                let du = (support * support - z * z).max(0.0).sqrt() / n_r as f64;
                (0..n_r)
                    .map(|k| {
                        let u = (k as f64 + 0.5) * du;
                        2.0 * kernel.w((z * z + u * u).sqrt()) * f(u * u) * du
                    })
                    .sum()
            }
        };
        let slab = |z: f64| over_plane(z, &|_| 1.0);
        // chi(d) = 1/2 + int_0^d slab(z) dz (the slab profile integrates to 1).
        let n = 1000;
        let h = support / n as f64;
        let mut table = Vec::with_capacity(n + 1);
        table.push(0.5);
        for m in 0..n {
            let last = table[m];
            table.push(last + slab((m as f64 + 0.5) * h) * h);
        }
        // A lattice's layers sit at half-integer depths below a face it fills (cell-centred),
        // and their colours are the lattice's sums, not the continuum's (0.753 against 0.735
        // at half a spacing in 3D, h = 1.5 dx): through those points the table is corrected
        // by the difference, linear in between (0 on the face, where both are 1/2), so a
        // plane face's layers read their depths exactly and a staircase's particles between.
        let mut anchors = vec![(0.0, 0.0)];
        let mut layer = 0.5 * dx;
        while layer < support {
            let k = (layer / h).round() as usize;
            anchors.push((layer, lattice_colour(kernel, dx, dim, layer) - table[k]));
            layer += dx;
        }
        for (m, chi) in table.iter_mut().enumerate() {
            let d = m as f64 * h;
            let k = anchors.partition_point(|a| a.0 <= d);
            *chi += if k == anchors.len() {
                anchors[k - 1].1
            } else {
                let (a, b) = (anchors[k - 1], anchors[k]);
                a.1 + (b.1 - a.1) * (d - a.0) / (b.0 - a.0)
            };
        }
        let bend = (0..=n)
            .map(|m| over_plane(m as f64 * h, &|rho2| rho2))
            .collect();
        HalfSpaceColour {
            support,
            table,
            bend,
        }
    }

    /// The depth of a point whose colour is `chi` below a face whose normals (into the body)
    /// diverge by `div` (`-(k1 + k2)`): the plane's depth of the colour the tangent plane would
    /// give, `chi - div I(d) / (2 (dim - 1))`, two fixed-point steps (the correction is a few
    /// per cent of the colour).
    fn depth_bent(&self, chi: f64, div: f64, dim: usize) -> f64 {
        let mut d = self.depth(chi);
        let c = div / (2.0 * (dim as f64 - 1.0));
        for _ in 0..2 {
            let k = ((d / self.support) * (self.bend.len() - 1) as f64).round() as usize;
            d = self.depth(chi - c * self.bend[k.min(self.bend.len() - 1)]);
        }
        d
    }

    /// The depth whose colour is `chi` (0 at or below 1/2, the support at or above the
    /// table's end), linear between the table's points.
    fn depth(&self, chi: f64) -> f64 {
        let t = &self.table;
        if chi <= t[0] {
            return 0.0;
        }
        let n = t.len();
        if chi >= t[n - 1] {
            return self.support;
        }
        let k = t.partition_point(|&c| c < chi).clamp(1, n - 1);
        let f = (chi - t[k - 1]) / (t[k] - t[k - 1]);
        (k as f64 - 1.0 + f) * self.support / (n - 1) as f64
    }
}

/// What [`static_rows`] reads: the stored pairs and the step's inputs.
struct StaticRows<'a> {
    conduction: &'a Conduction,
    temp: &'a [f64],
    phase: &'a [u16],
    source: &'a [f64],
    dt: f64,
}

/// [`Conduction::sweep`] over the rows from `base` on (as many as `rate` holds), compiled per
/// instruction set (chosen at run time, once a chunk), every version with the same bits (no
/// fused multiply-adds).
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn static_rows(s: &StaticRows, base: usize, rate: &mut [f64], cross: &mut [f64], next: &mut [f64]) {
    let c = s.conduction;
    let temp = s.temp;
    // Every neighbour index is below the row count (see `row_flow`).
    assert!(
        temp.len() >= c.inv_capacity.len(),
        "temperatures for every row"
    );
    for k in 0..rate.len() {
        let i = base + k;
        let ti = temp[i];
        let (start, split, end) = (c.offset[i], c.split[i], c.offset[i + 1]);
        // SAFETY: the neighbours are below the row count, checked against temp.len() above.
        let x = unsafe { row_flow(&c.coef[split..end], &c.neighbour[split..end], temp, ti) };
        let inv_c = c.inv_capacity[i];
        let r = if inv_c == 0.0 {
            0.0
        } else {
            // SAFETY: as for `x`.
            let own =
                unsafe { row_flow(&c.coef[start..split], &c.neighbour[start..split], temp, ti) };
            (x + own) * inv_c + s.source[s.phase[i] as usize]
        };
        rate[k] = r;
        cross[k] = x;
        next[k] = ti + s.dt * r;
    }
}

/// Accumulators of [`row_flow`]: one sum over a row chains every addition on the last (four
/// cycles each), which bounded the sweep at rest; four independent sums overlap.
const ROW_SUMS: usize = 4;

/// `sum_k coef[k] (temp[neighbour[k]] - ti)` in [`ROW_SUMS`] interleaved partial sums, added in
/// one fixed order (the same bits whatever the thread count).
///
/// # Safety
/// Every `neighbour[k]` is below `temp.len()`: the temperatures are read without a bounds check
/// each (a compare and branch per pair was a quarter of the sweep at rest). A [`Conduction`]'s
/// neighbours are particle indices below its row count ([`Conduction::build`]), so callers
/// check `temp.len()` against that once.
#[inline(always)]
unsafe fn row_flow(coef: &[f64], neighbour: &[u32], temp: &[f64], ti: f64) -> f64 {
    debug_assert!(neighbour.iter().all(|&j| (j as usize) < temp.len()));
    let t = |j: u32| unsafe { *temp.get_unchecked(j as usize) };
    let mut sums = [0.0f64; ROW_SUMS];
    let (coef_blocks, nb_blocks) = (
        coef.chunks_exact(ROW_SUMS),
        neighbour.chunks_exact(ROW_SUMS),
    );
    let (coef_rest, nb_rest) = (coef_blocks.remainder(), nb_blocks.remainder());
    for (a, j) in coef_blocks.zip(nb_blocks) {
        for l in 0..ROW_SUMS {
            sums[l] += a[l] * (t(j[l]) - ti);
        }
    }
    for (l, (a, &j)) in coef_rest.iter().zip(nb_rest).enumerate() {
        sums[l] += a * (t(j) - ti);
    }
    (sums[0] + sums[1]) + (sums[2] + sums[3])
}

/// Fills `rate`, `cross` and `next = temp + dt rate` from `row(i) = (rate_i, cross_i)`, in
/// parallel chunks of [`CHUNK`] particles; a case smaller than one chunk runs on the calling
/// thread, so tiny cases (an FMU in a system model) pay no threading overhead.
fn sweep_rows(
    temp: &[f64],
    dt: f64,
    rate: &mut [f64],
    cross: &mut [f64],
    next: &mut [f64],
    row: impl Fn(usize) -> (f64, f64) + Sync,
) {
    let chunk = |base: usize, rate: &mut [f64], cross: &mut [f64], next: &mut [f64]| {
        for k in 0..rate.len() {
            let i = base + k;
            let (r, c) = row(i);
            rate[k] = r;
            cross[k] = c;
            next[k] = temp[i] + dt * r;
        }
    };
    sweep_chunks(temp.len(), rate, cross, next, chunk);
}

/// Runs `chunk(first particle, rate, cross, next)` over [`CHUNK`]-particle pieces of the three
/// outputs, in parallel; one piece on the calling thread when the case is no larger.
fn sweep_chunks(
    n: usize,
    rate: &mut [f64],
    cross: &mut [f64],
    next: &mut [f64],
    chunk: impl Fn(usize, &mut [f64], &mut [f64], &mut [f64]) + Sync,
) {
    if n <= CHUNK {
        chunk(0, rate, cross, next);
    } else {
        rate.par_chunks_mut(CHUNK)
            .zip(cross.par_chunks_mut(CHUNK))
            .zip(next.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, ((r, x), n))| chunk(c * CHUNK, r, x, n));
    }
}

/// The pair coefficient `a_ij` (symmetric in i and j, bit for bit).
#[inline]
pub fn pair_coefficient(parts: &Particles, i: usize, j: usize, factor: f64, scale: f64) -> f64 {
    let (ki, kj) = (parts.heat_cond(i), parts.heat_cond(j));
    let masses = parts.mass[i] * parts.mass[j];
    let densities = parts.rho[i] * parts.rho[j];
    // The harmonic mean, k / 2 between particles of one material (one division less for
    // most pairs; symmetric either way).
    let conductivity = if ki == kj {
        0.5 * ki
    } else {
        (ki * kj) / (ki + kj)
    };
    4.0 * (masses / densities) * conductivity * (-factor) * scale
}

/// A particle's exchange with other phases: the heat flowing in [W] (as
/// [`Conduction::cross_flow`]), the conductance `sum_j a_ij` over those pairs [W/K], and the
/// direction its partners lie in, `sum_j a_ij (x_j - x_i)` [W m/K] (the side of a wall its
/// heat crosses).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CrossExchange {
    pub heat_in: f64,
    pub conductance: f64,
    pub toward: [f64; 3],
}

impl CrossExchange {
    #[inline]
    fn add(&mut self, a: f64, difference: f64, toward: [f64; 3]) {
        self.heat_in += a * difference;
        self.conductance += a;
        for (t, x) in self.toward.iter_mut().zip(toward) {
            *t += a * x;
        }
    }
}

impl Conduction {
    /// Builds the pair list of every particle from the cell list (particles sorted by it).
    ///
    /// With `held_faces = Some((dx, dimension))`, the pairs between an evolving particle and a held one
    /// place the held surface where the geometry is: see [`held_face_factor`].
    pub fn build(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        eta2: f64,
        scale: f64,
        held_faces: Option<(f64, usize)>,
    ) -> Self {
        let n = parts.len();
        let faces = held_faces.and_then(|(dx, dim)| {
            let profile = HalfSpaceColour::new(kernel, dx, dim);
            HeldFaces::build(parts, cells, kernel, eta2, scale, &profile, dim, |_| true)
        });
        // Pass 1: row lengths, to size the CSR arrays exactly.
        let counts: Vec<usize> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut c = 0;
                cells.for_each_neighbour(parts, i, |_, _, _| c += 1);
                c
            })
            .collect();
        let mut offset = Vec::with_capacity(n + 1);
        offset.push(0);
        for c in &counts {
            offset.push(offset.last().unwrap() + c);
        }
        let total = offset[n];
        let mut neighbour = vec![0u32; total];
        let mut coef = vec![0.0f64; total];
        let mut split = vec![0usize; n];

        // Pass 2: fill each row in place, own phase first.
        let mut rows: Vec<(&mut [u32], &mut [f64])> = Vec::with_capacity(n);
        {
            let (mut nb, mut cf) = (&mut neighbour[..], &mut coef[..]);
            for c in &counts {
                let (a, rest_nb) = nb.split_at_mut(*c);
                let (b, rest_cf) = cf.split_at_mut(*c);
                rows.push((a, b));
                nb = rest_nb;
                cf = rest_cf;
            }
        }
        rows.into_par_iter()
            .zip(split.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((nb, cf), sp))| {
                let mut same = 0;
                let mut other = nb.len();
                cells.for_each_neighbour(parts, i, |j, r, r2| {
                    let factor = pair_factor(kernel, r2, eta2);
                    let a = match faces
                        .as_ref()
                        .and_then(|f| held_face_factor(parts, f, i, j, r))
                    {
                        Some((e, f)) => {
                            held_pair_coefficient(parts, e, i + j - e, factor, scale, f)
                        }
                        None => pair_coefficient(parts, i, j, factor, scale),
                    };
                    if parts.phase[j] == parts.phase[i] {
                        nb[same] = j as u32;
                        cf[same] = a;
                        same += 1;
                    } else {
                        other -= 1;
                        nb[other] = j as u32;
                        cf[other] = a;
                    }
                });
                debug_assert_eq!(same, other);
                *sp = offset[i] + same;
            });

        let inv_capacity = (0..n)
            .map(|i| {
                if parts.evolve[i] {
                    1.0 / parts.capacity(i)
                } else {
                    0.0
                }
            })
            .collect();
        Conduction {
            offset,
            split,
            neighbour,
            coef,
            inv_capacity,
        }
    }

    pub fn pairs(&self) -> usize {
        self.neighbour.len()
    }

    /// Row `i`: (neighbour, a_ij) of the own phase, then of other phases.
    pub fn row(&self, i: usize) -> (&[u32], &[f64], usize) {
        let r = self.offset[i]..self.offset[i + 1];
        (
            &self.neighbour[r.clone()],
            &self.coef[r.clone()],
            self.split[i] - self.offset[i],
        )
    }

    /// Heat flowing into particle `i` from other phases, `sum_{j not in phase(i)} a_ij (T_j - T_i)` [W].
    #[inline]
    pub fn cross_flow(&self, temp: &[f64], i: usize) -> f64 {
        let r = self.split[i]..self.offset[i + 1];
        assert!(
            temp.len() >= self.inv_capacity.len(),
            "temperatures for every row"
        );
        // SAFETY: the neighbours are below the row count, checked against temp.len() above.
        unsafe { row_flow(&self.coef[r.clone()], &self.neighbour[r], temp, temp[i]) }
    }

    /// [`CrossExchange`] of particle `i`; `toward(j)` is `x_j - x_i` (the minimum image).
    pub fn cross_exchange(
        &self,
        temp: &[f64],
        i: usize,
        toward: impl Fn(usize) -> [f64; 3],
    ) -> CrossExchange {
        let ti = temp[i];
        let mut e = CrossExchange::default();
        for k in self.split[i]..self.offset[i + 1] {
            let (j, a) = (self.neighbour[k] as usize, self.coef[k]);
            e.add(a, temp[j] - ti, toward(j));
        }
        e
    }

    /// One sweep over all particles from the temperatures `temp`: `rate` gets dT/dt (zero for
    /// fixed particles), `cross` the heat flowing in from other phases [W] (what wall heat flow
    /// is summed from), and `next` the forward-Euler temperature after `dt`.
    ///
    /// Chunks of [`CHUNK`] particles go to rayon; a case smaller than one chunk runs on the
    /// calling thread, so tiny cases (an FMU in a system model) pay no threading overhead.
    ///
    /// `source[p]` is a heating rate [K/s] added to every evolving particle of phase `p`
    /// (internal heat generation spread over the phase by mass).
    #[allow(clippy::too_many_arguments)]
    pub fn sweep(
        &self,
        temp: &[f64],
        phase: &[u16],
        source: &[f64],
        dt: f64,
        rate: &mut [f64],
        cross: &mut [f64],
        next: &mut [f64],
    ) {
        let chunk = |base: usize, rate: &mut [f64], cross: &mut [f64], next: &mut [f64]| {
            let rows = StaticRows {
                conduction: self,
                temp,
                phase,
                source,
                dt,
            };
            static_rows(&rows, base, rate, cross, next);
        };
        sweep_chunks(temp.len(), rate, cross, next, chunk);
    }

    /// dT/dt of every particle from conduction alone (zero for fixed ones).
    pub fn rates(&self, temp: &[f64], rate: &mut [f64]) {
        let n = temp.len();
        let (mut cross, mut next) = (vec![0.0; n], vec![0.0; n]);
        let phase = vec![0u16; n];
        self.sweep(temp, &phase, &[0.0], 0.0, rate, &mut cross, &mut next);
    }

    /// Largest `sum_j a_ij / (m_i cp_i)` over evolving particles [1/s]. Forward Euler keeps
    /// every new temperature a convex combination of old ones (a discrete maximum principle)
    /// while `dt` stays below its inverse.
    pub fn max_row_rate(&self) -> f64 {
        (0..self.inv_capacity.len())
            .into_par_iter()
            .map(|i| {
                let s: f64 = self.coef[self.offset[i]..self.offset[i + 1]].iter().sum();
                s * self.inv_capacity[i]
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Largest eigenvalue of the conduction operator (dT/dt = -L T, fixed particles held), by
    /// power iteration. Forward Euler is stable for `dt < 2 / lambda_max`.
    pub fn max_eigenvalue(&self, iterations: usize) -> f64 {
        let n = self.inv_capacity.len();
        // A checkerboard-like start has a component along the highest mode.
        let mut v: Vec<f64> = (0..n)
            .map(|i| {
                if self.inv_capacity[i] > 0.0 {
                    1.0 + ((i * 7919) % 13) as f64
                } else {
                    0.0
                }
            })
            .collect();
        let mut w = vec![0.0; n];
        let mut lambda = 0.0;
        for _ in 0..iterations {
            self.rates(&v, &mut w); // w = -L v
            let num: f64 = w.par_iter().map(|x| x * x).sum::<f64>().sqrt();
            let den: f64 = v.par_iter().map(|x| x * x).sum::<f64>().sqrt();
            if den == 0.0 || num == 0.0 {
                return 0.0;
            }
            lambda = num / den;
            v.par_iter_mut().zip(&w).for_each(|(a, b)| *a = -b / num);
        }
        lambda
    }

    pub fn bytes(&self) -> usize {
        self.offset.capacity() * 8
            + self.split.capacity() * 8
            + self.neighbour.capacity() * 4
            + self.coef.capacity() * 8
            + self.inv_capacity.capacity() * 8
    }
}

/// The pairs among walls around the evolving walls, for subcycling them within one energy
/// step (thermal acceleration divides an evolving wall's heat capacity by `S`, so its own
/// conduction step falls by `S` while the fluid's does not). Rows are the evolving wall
/// particles; their neighbours are the wall particles around them (evolving or held). The
/// pairs with fluid are not here: their flows are held over the energy step, as explicit
/// terms.
#[derive(Debug, Clone, Default)]
pub struct SolidPairs {
    rows: Vec<u32>,
    offset: Vec<usize>,
    neighbour: Vec<u32>,
    coef: Vec<f64>,
    /// Whether the pair joins two phases (its flow counts in the walls' heat flows).
    crosses: Vec<bool>,
    /// The pairs whose neighbour is held (its temperature fixed), by position in the list.
    held: Vec<usize>,
}

impl SolidPairs {
    /// The pairs of every evolving, non-fluid particle with the non-fluid particles around it.
    pub fn build(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        eta2: f64,
        scale: f64,
        is_fluid: impl Fn(u16) -> bool + Sync,
    ) -> Self {
        let rows: Vec<u32> = (0..parts.len())
            .filter(|&i| parts.evolve[i] && !is_fluid(parts.phase[i]))
            .map(|i| i as u32)
            .collect();
        let lists: Vec<Vec<(u32, f64, bool)>> = rows
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let mut row = Vec::new();
                cells.for_each_neighbour(parts, i, |j, _, r2| {
                    if is_fluid(parts.phase[j]) {
                        return;
                    }
                    let a = pair_coefficient(parts, i, j, pair_factor(kernel, r2, eta2), scale);
                    row.push((j as u32, a, parts.phase[j] != parts.phase[i]));
                });
                row
            })
            .collect();
        let mut out = SolidPairs {
            rows,
            offset: vec![0],
            ..SolidPairs::default()
        };
        for row in lists {
            for (j, a, c) in row {
                if !parts.evolve[j as usize] {
                    out.held.push(out.neighbour.len());
                }
                out.neighbour.push(j);
                out.coef.push(a);
                out.crosses.push(c);
            }
            out.offset.push(out.neighbour.len());
        }
        out
    }

    /// Largest `sum_j a_ij g_i` over the rows [1/s], with `gain[i]` the heating rate per watt
    /// of particle `i` (its speedup over its capacity): the subcycle's positivity bound.
    pub fn max_row_rate(&self, gain: impl Fn(usize) -> f64 + Sync) -> f64 {
        (0..self.rows.len())
            .into_par_iter()
            .map(|k| {
                let s: f64 = self.coef[self.offset[k]..self.offset[k + 1]].iter().sum();
                s * gain(self.rows[k] as usize)
            })
            .reduce(|| 0.0, f64::max)
    }

    /// `(all, cross-phase)` flows into row `k` from its wall neighbours at `temp` [W].
    #[inline]
    fn flows(&self, temp: &[f64], k: usize) -> (f64, f64) {
        let ti = temp[self.rows[k] as usize];
        let (mut all, mut cross) = (0.0, 0.0);
        for p in self.offset[k]..self.offset[k + 1] {
            let q = self.coef[p] * (temp[self.neighbour[p] as usize] - ti);
            all += q;
            if self.crosses[p] {
                cross += q;
            }
        }
        (all, cross)
    }

    /// Re-integrates the wall-wall part of an energy step of `dt` in `n` substeps. On entry
    /// `rate`, `cross` and `next` hold the full sweep from `temp` (every pair explicit over
    /// `dt`); on return the rows' `next` hold their temperatures with the wall-wall pairs
    /// advanced in `n` forward-Euler substeps and the other pairs' flows (with fluid) and the
    /// sources held, and `cross` (rows and the held walls they touch) the flows averaged over
    /// the substeps, so the walls' energies stay what their temperatures gained.
    #[allow(clippy::too_many_arguments)]
    pub fn subcycle(
        &self,
        temp: &[f64],
        gain: impl Fn(usize) -> f64 + Sync,
        dt: f64,
        n: usize,
        rate: &[f64],
        cross: &mut [f64],
        next: &mut [f64],
    ) {
        let m = self.rows.len();
        let h = dt / n as f64;
        let mut work = temp.to_vec();
        let first: Vec<(f64, f64)> = (0..m)
            .into_par_iter()
            .map(|k| self.flows(temp, k))
            .collect();
        // The rows' rates from everything but the wall-wall pairs (fluid pairs, sources).
        let held_rate: Vec<f64> = (0..m)
            .map(|k| {
                let i = self.rows[k] as usize;
                rate[i] - first[k].0 * gain(i)
            })
            .collect();
        let mut sum_cross = vec![0.0; m];
        let mut sum_held = vec![0.0; self.held.len()];
        let mut flows = first.clone();
        let row_of = |p: usize| self.offset.partition_point(|&o| o <= p) - 1;
        let held_rows: Vec<usize> = self.held.iter().map(|&p| row_of(p)).collect();
        for step in 0..n {
            if step > 0 {
                flows = (0..m)
                    .into_par_iter()
                    .map(|k| self.flows(&work, k))
                    .collect();
            }
            for ((s, &p), &k) in sum_held.iter_mut().zip(&self.held).zip(&held_rows) {
                // Into the held neighbour from the row: the pair's flow, seen from it.
                let i = self.rows[k] as usize;
                *s += self.coef[p] * (work[i] - work[self.neighbour[p] as usize]);
            }
            for k in 0..m {
                sum_cross[k] += flows[k].1;
                let i = self.rows[k] as usize;
                work[i] += h * (held_rate[k] + flows[k].0 * gain(i));
            }
        }
        let inv_n = 1.0 / n as f64;
        for k in 0..m {
            let i = self.rows[k] as usize;
            next[i] = work[i];
            cross[i] += sum_cross[k] * inv_n - first[k].1;
        }
        for ((s, &p), &k) in sum_held.iter().zip(&self.held).zip(&held_rows) {
            let (i, j) = (self.rows[k] as usize, self.neighbour[p] as usize);
            cross[j] += s * inv_n - self.coef[p] * (temp[i] - temp[j]);
        }
    }

    pub fn bytes(&self) -> usize {
        self.rows.capacity() * 4
            + self.offset.capacity() * 8
            + self.neighbour.capacity() * 4
            + self.coef.capacity() * 8
            + self.crosses.capacity()
            + self.held.capacity() * 8
    }
}

/// The pair sums' constants of the vectorised flows: `eta^2`, the lattice correction and the
/// squared radius (the radius test's).
struct FlowConstants {
    eta2: f64,
    scale: f64,
    r2max: f64,
}

/// The particle whose flows are summed.
struct FlowParticle {
    p: [f64; 3],
    temp: f64,
    phase: u16,
    heat_cond: f64,
    mass: f64,
    rho: f64,
}

/// `(in own phase, from other phases)`: one neighbour's `a_ij (T_j - T_i)` (a hit of the
/// radius test: within the radius, not at `i`'s position). `a_ij` is [`pair_coefficient`]'s
/// with its four divisions (the kernel's, the `eta` regularisation's, masses over densities
/// and the harmonic mean of the conductivities) as one, `4 m_i m_j k_i k_j (-r^2 dW/dr / r) c / (rho_i rho_j (k_i + k_j)
/// (r^2 + eta^2))`: the same to round-off, and still symmetric in i and j bit for bit (every
/// factor is).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn flow_term<K: Kernel + ?Sized>(
    kernel: &K,
    k: &FlowConstants,
    me: &FlowParticle,
    d: [f64; 3],
    temp: f64,
    phase: u16,
    heat_cond: f64,
    mass: f64,
    rho: f64,
) -> (f64, f64) {
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let (gn, gd) = kernel.dw_dr_over_r_parts(r2.sqrt());
    let num = 4.0 * (me.mass * mass) * (me.heat_cond * heat_cond) * (-(r2 * gn)) * k.scale;
    let den = (me.rho * rho) * (me.heat_cond + heat_cond) * (gd * (r2 + k.eta2));
    let q = num / den * (temp - me.temp);
    if phase == me.phase {
        (q, 0.0)
    } else {
        (0.0, q)
    }
}

/// Per lane, the value of its particle's phase in `table` (a property kept per phase).
#[inline(always)]
fn lanes_of_phase(phases: &[u16; LANES], table: &[f64]) -> [f64; LANES] {
    std::array::from_fn(|l| table[phases[l] as usize])
}

/// [`MovingConduction::flows`] over `i`'s neighbours, the hits of the radius test
/// ([`CellList::for_each_hits`]) gathered [`LANES`] at a time, each lane with its own sums
/// added in a fixed order; compiled per instruction set (chosen at run time), every version
/// with the same bits (no fused multiply-adds).
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn flows_of<K: Kernel + ?Sized>(
    cells: &CellList,
    kernel: &K,
    p: &Particles,
    k: &FlowConstants,
    i: usize,
    me: &FlowParticle,
) -> (f64, f64) {
    let (mut own, mut cross) = ([0.0f64; LANES], [0.0f64; LANES]);
    let n = p.x.len();
    let (temp, mass, rho, phase) = (&p.temp[..n], &p.mass[..n], &p.rho[..n], &p.phase[..n]);
    cells.for_each_hits(i, me.p, [&p.x, &p.y, &p.z], k.r2max, |hits, q| {
        for (js, live) in hit_chunks(hits) {
            // SAFETY: the hits are below the positions' length, and every field is cut to it.
            let g = |s: &[f64]| unsafe { gather(s, &js) };
            let (xj, yj, zj) = (g(&p.x[..n]), g(&p.y[..n]), g(&p.z[..n]));
            let (tj, mj, rj) = (g(temp), g(mass), g(rho));
            // SAFETY: as for `g`.
            let phj = unsafe { gather(phase, &js) };
            let kj = lanes_of_phase(&phj, &p.phase_heat_cond);
            for l in 0..LANES {
                let (o, c) = flow_term(
                    kernel,
                    k,
                    me,
                    [q[0] - xj[l], q[1] - yj[l], q[2] - zj[l]],
                    tj[l],
                    phj[l],
                    kj[l],
                    mj[l],
                    rj[l],
                );
                let on = l < live;
                own[l] += if on { o } else { 0.0 };
                cross[l] += if on { c } else { 0.0 };
            }
        }
    });
    (lane_sum(&own), lane_sum(&cross))
}

/// The energy equation for particles that move: the pairs change with every step, so a stored
/// coefficient list would be written once and read once. The coefficients are computed from
/// the neighbour search as the sweep goes instead (same `a_ij`, symmetric bit for bit), which
/// saves a neighbour pass and 12 bytes per pair.
pub struct MovingConduction<'a, K: Kernel + ?Sized> {
    pub parts: &'a Particles,
    pub cells: &'a CellList,
    pub kernel: &'a K,
    pub eta2: f64,
    pub scale: f64,
    /// Per phase, the factor on an evolving particle's heating rate: its heat capacity over
    /// it (thermal acceleration's `S` for evolving walls; 1 otherwise, or empty for all 1).
    pub speedup: &'a [f64],
    /// The held faces at the current positions, when some particles are held and some
    /// evolve: their pairs place the held surface where the geometry is, as
    /// [`Conduction::build`]'s do (`None`: the harmonic mean everywhere).
    pub faces: Option<&'a HeldFaces>,
}

impl<K: Kernel + ?Sized> MovingConduction<'_, K> {
    /// `(own, cross)`: heat into particle `i` from its own phase (only for an evolving
    /// particle; 0 otherwise) and from other phases [W].
    #[inline]
    fn flows(&self, i: usize) -> (f64, f64) {
        let p = self.parts;
        let (ti, phase, evolve) = (p.temp[i], p.phase[i], p.evolve[i]);
        let (mut own, mut cross) = (0.0, 0.0);
        if !evolve && !self.cells.meets_other_phases(i) {
            // A fixed particle with only its own phase around: nothing flows in or out.
            return (own, cross);
        }
        // A held particle beside other phases, or an evolving one with a held face: pair by
        // pair, as the pairs between them are placed by the face.
        let near_held = self.faces.is_some_and(|f| !evolve || f.get(i).is_some());
        if self.cells.runs_exact() && !near_held {
            let me = FlowParticle {
                p: p.position(i),
                temp: ti,
                phase,
                heat_cond: p.heat_cond(i),
                mass: p.mass[i],
                rho: p.rho[i],
            };
            let k = FlowConstants {
                eta2: self.eta2,
                scale: self.scale,
                r2max: self.cells.radius() * self.cells.radius(),
            };
            return flows_of(self.cells, self.kernel, p, &k, i, &me);
        }
        self.cells.for_each_neighbour(p, i, |j, r, r2| {
            let same = p.phase[j] == phase;
            if same && !evolve {
                return;
            }
            let q = self.coefficient(i, j, r, r2) * (p.temp[j] - ti);
            if same {
                own += q;
            } else {
                cross += q;
            }
        });
        (own, cross)
    }

    /// `a_ij` of a pair the neighbour search met (`r = x_i - x_j`), as [`Conduction::build`]
    /// stores it.
    #[inline]
    fn coefficient(&self, i: usize, j: usize, r: [f64; 3], r2: f64) -> f64 {
        let p = self.parts;
        let pf = pair_factor(self.kernel, r2, self.eta2);
        match self.faces.and_then(|f| held_face_factor(p, f, i, j, r)) {
            Some((e, f)) => held_pair_coefficient(p, e, i + j - e, pf, self.scale, f),
            None => pair_coefficient(p, i, j, pf, self.scale),
        }
    }

    /// Heat flowing into particle `i` from other phases [W], as [`Conduction::cross_flow`].
    pub fn cross_flow(&self, i: usize) -> f64 {
        self.flows(i).1
    }

    /// [`Conduction::cross_exchange`] from the neighbour search.
    pub fn cross_exchange(&self, i: usize) -> CrossExchange {
        let p = self.parts;
        let (ti, phase) = (p.temp[i], p.phase[i]);
        let mut e = CrossExchange::default();
        if !self.cells.meets_other_phases(i) {
            return e;
        }
        self.cells.for_each_neighbour(p, i, |j, r, r2| {
            if p.phase[j] == phase {
                return;
            }
            let a = self.coefficient(i, j, r, r2);
            // r = x_i - x_j.
            e.add(a, p.temp[j] - ti, [-r[0], -r[1], -r[2]]);
        });
        e
    }

    /// [`Conduction::max_row_rate`] from the neighbour search, without storing the pairs (a
    /// stored list would hold 12 bytes for each of some 200 pairs a particle in 3D, ten times
    /// what a moving particle otherwise needs, for one use at set-up).
    pub fn max_row_rate(&self) -> f64 {
        self.max_row_rate_where(|_, _| true)
    }

    /// [`Self::max_row_rate`] over the pairs `keep` selects.
    pub fn max_row_rate_where(&self, keep: impl Fn(usize, usize) -> bool + Sync) -> f64 {
        let p = self.parts;
        (0..p.len())
            .into_par_iter()
            .filter(|&i| p.evolve[i])
            .map(|i| {
                let mut s = 0.0;
                self.cells.for_each_neighbour(p, i, |j, r, r2| {
                    if keep(i, j) {
                        s += self.coefficient(i, j, r, r2);
                    }
                });
                s * (1.0 / p.capacity(i)) * self.speedup_of(p.phase[i])
            })
            .reduce(|| 0.0, f64::max)
    }

    /// The factor on the heating rate of a particle of `phase`.
    #[inline]
    fn speedup_of(&self, phase: u16) -> f64 {
        self.speedup.get(phase as usize).copied().unwrap_or(1.0)
    }

    /// [`Conduction::sweep`] from the particles' temperatures.
    pub fn sweep(
        &self,
        source: &[f64],
        dt: f64,
        rate: &mut [f64],
        cross: &mut [f64],
        next: &mut [f64],
    ) {
        let p = self.parts;
        sweep_rows(&p.temp, dt, rate, cross, next, |i| {
            let (own, c) = self.flows(i);
            if p.evolve[i] {
                let ph = p.phase[i];
                (
                    (c + own) / p.capacity(i) * self.speedup_of(ph) + source[ph as usize],
                    c,
                )
            } else {
                (0.0, c)
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::case::Case;
    use crate::kernel;

    #[test]
    fn moving_sweep_matches_the_stored_pairs() {
        // Hot fluid between a fixed wall and an evolving wall: own-phase and cross pairs, a
        // fixed particle (no rate, cross flow only) and a periodic axis.
        let src = "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nenergy_transport = true\n\
             [domain]\nlo = [0.0, -0.04]\nhi = [0.1, 0.14]\nperiodic = [true, false]\n\
             [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 350.0\nheat_cap = 2000.0\nheat_cond = 0.13\n\
             [[phase]]\nname = \"cold\"\ntype = \"WALL\"\nrho_0 = 7800.0\ntemp_0 = 300.0\nheat_cap = 500.0\nheat_cond = 40.0\n\
             [[phase]]\nname = \"warm\"\ntype = \"WALL\"\nevolve_temp = true\nrho_0 = 2700.0\ntemp_0 = 320.0\nheat_cap = 900.0\nheat_cond = 200.0\n\
             [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.1, 0.1]\n\
             [[region]]\nphase = \"cold\"\nshape = \"box\"\nlo = [0.0, -0.04]\nhi = [0.1, 0.0]\n\
             [[region]]\nphase = \"warm\"\nshape = \"box\"\nlo = [0.0, 0.1]\nhi = [0.1, 0.14]\n";
        let case = Case::from_toml(src, "case.toml", Path::new(".")).unwrap();
        let sim = &case.simulation;
        let k = kernel::make(sim.kernel, sim.h(), 2);
        let eta2 = sim.eta2();
        let mut parts = crate::geometry::generate(&case).unwrap();
        // A temperature field that varies along both axes, so every pair carries heat.
        for i in 0..parts.len() {
            parts.temp[i] += 5.0 * (40.0 * parts.x[i]).sin() + 100.0 * parts.y[i];
        }
        let n = parts.len();
        let warm = case.phase_index("warm").unwrap() as u16;
        assert!((0..n).any(|i| parts.phase[i] == warm && parts.evolve[i]));
        assert!(parts.evolve.iter().any(|e| !e));
        let source = [0.0, 0.0, 2.0];
        type Sweep<'a> = &'a dyn Fn(&mut [f64], &mut [f64], &mut [f64]);
        let sweep = |c: Sweep| {
            let (mut r, mut x, mut t) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            c(&mut r, &mut x, &mut t);
            (r, x, t)
        };
        let profile = HalfSpaceColour::new(&k, 0.01, 2);
        let mut cold_flow = [0.0; 2];
        for (keep, placed) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut cells = CellList::new(&case.domain, 2, k.support());
            cells.track_motion(keep);
            cells.sort(&mut parts);
            let stored =
                Conduction::build(&parts, &cells, &k, eta2, 1.1, placed.then_some((0.01, 2)));
            // The moving sweep looks for faces only beside other phases: the same faces.
            let faces = placed
                .then(|| {
                    HeldFaces::build(&parts, &cells, &k, eta2, 1.1, &profile, 2, |i| {
                        cells.meets_other_phases(i)
                    })
                })
                .flatten();
            assert_eq!(faces.is_some(), placed);
            let moving = MovingConduction {
                parts: &parts,
                cells: &cells,
                kernel: &k,
                eta2,
                scale: 1.1,
                speedup: &[],
                faces: faces.as_ref(),
            };
            let cold = case.phase_index("cold").unwrap() as u16;
            cold_flow[placed as usize] = (0..n)
                .filter(|&i| parts.phase[i] == cold)
                .map(|i| moving.cross_flow(i))
                .sum();
            let a =
                sweep(&|r, x, t| stored.sweep(&parts.temp, &parts.phase, &source, 0.1, r, x, t));
            let b = sweep(&|r, x, t| moving.sweep(&source, 0.1, r, x, t));
            let scale = a.0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let qscale = a.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(scale > 0.0 && qscale > 0.0);
            for i in 0..n {
                assert!(
                    (a.0[i] - b.0[i]).abs() <= 1e-12 * scale,
                    "rate {i}: {} {}",
                    a.0[i],
                    b.0[i]
                );
                assert!((a.1[i] - b.1[i]).abs() <= 1e-12 * qscale, "cross {i}");
                assert!((a.2[i] - b.2[i]).abs() <= 1e-12 * parts.temp[i], "next {i}");
                assert!(
                    (moving.cross_flow(i) - stored.cross_flow(&parts.temp, i)).abs()
                        <= 1e-12 * qscale
                );
                if i == 0 {
                    let (a, b) = (moving.max_row_rate(), stored.max_row_rate());
                    assert!(a > 0.0 && (a - b).abs() <= 1e-12 * b, "{a} {b}");
                }
                if !parts.evolve[i] {
                    assert_eq!(b.0[i], 0.0);
                }
            }
        }
        // The held surface placed: the cold wall takes more heat from the oil (its surface
        // is half a spacing nearer than its first layer), and 40 W/mK or 1 W/mK in the held
        // wall make no difference (a held wall is a surface at its temperature).
        assert!(cold_flow[1] > 1.05 * cold_flow[0], "{cold_flow:?}");
        let mut cells = CellList::new(&case.domain, 2, k.support());
        cells.sort(&mut parts);
        let cold = case.phase_index("cold").unwrap() as u16;
        let sweep_with = |parts: &Particles| {
            let faces = HeldFaces::build(parts, &cells, &k, eta2, 1.1, &profile, 2, |_| true);
            let moving = MovingConduction {
                parts,
                cells: &cells,
                kernel: &k,
                eta2,
                scale: 1.1,
                speedup: &[],
                faces: faces.as_ref(),
            };
            sweep(&|r, x, t| moving.sweep(&source, 0.1, r, x, t))
        };
        let before = sweep_with(&parts);
        parts.phase_heat_cond[cold as usize] = 1.0;
        assert_eq!(before, sweep_with(&parts));
    }
}
