//! Weakly-compressible SPH (physics.md §4): Tait equation of state, continuity with density
//! diffusion, symmetric pressure gradient, Morris laminar viscosity, body force, and
//! dummy-particle walls with pressure extrapolated from the fluid and no-slip by mirroring
//! the fluid velocity (Adami, Hu & Adams 2012).
//!
//! Particle volumes are `V_j = m_j / rho_j` for fluid particles; wall particles keep their
//! lattice volume (their `rho` and `mass` are the wall material's, used by the energy
//! equation), and take a hydrodynamic pressure and density from the fluid around them.

use rayon::prelude::*;

use crate::case::{Case, PhaseKind, Viscosity};
use crate::kernel::Kernel;
use crate::neighbours::CellList;
use crate::parallel::{coloured_rows, gather, gather_wide, hit_chunks, lane_sum, Scatter, LANES};
use crate::particles::Particles;

const GAMMA: f64 = 7.0;

/// The acoustic step bound `dt <= ACOUSTIC_CFL h / (c0 + |v|max)`, physics.md's 0.25. With
/// the density half-kicked beside the velocity (forward Euler for the acoustic pair) 0.25
/// grew a free-surface instability in the hydrostatic tank and 0.125 was used; with the
/// density advanced beside the positions (`Solver::move_fluid`) every fluid test holds its
/// figures at 0.25 and at 0.4 alike.
pub const ACOUSTIC_CFL: f64 = 0.25;

/// Hydrodynamic state of wall particles, recomputed before each force evaluation.
#[derive(Debug, Clone, Default)]
pub struct WallState {
    /// Extrapolated pressure [Pa] (walls) or the EOS pressure (fluid).
    pub pressure: Vec<f64>,
    /// Hydrodynamic density [kg/m^3]: the EOS inverse of the wall pressure; fluid: rho.
    pub density: Vec<f64>,
    /// Velocity seen by the fluid's viscous term: mirrored for no-slip (walls), own (fluid).
    pub velocity: Vec<[f64; 3]>,
    /// Particle volume m / rho [m^3] and, for fluid particles, the viscosity at their
    /// temperature [Pa s]: read for every pair, so computed once per evaluation.
    pub volume: Vec<f64>,
    pub viscosity: Vec<f64>,
    /// Whether each particle is fluid (the force pass selects a wall's viscosity by it).
    pub fluid: Vec<bool>,
    /// The fluid's fields the wall sums read, then the walls' the wall guard reads, gathered
    /// (one buffer for both, refilled by each pass: the two never overlap in a step).
    gathered: Gathered,
}

/// Rigid-body kinematics of moving wall particles (zero for fixed walls and fluid), in the
/// solver's particle order.
#[derive(Debug, Clone, Default)]
pub struct WallMotion {
    /// Acceleration [m/s^2], for the wall pressure: (g - a_w).
    pub accel: Vec<[f64; 3]>,
    /// Angular velocity [rad/s]: the rigid velocity field differs across the kernel support,
    /// which the no-slip mirror accounts for.
    pub spin: Vec<[f64; 3]>,
}

impl WallMotion {
    fn at(&self, i: usize) -> ([f64; 3], [f64; 3]) {
        (
            self.accel.get(i).copied().unwrap_or([0.0; 3]),
            self.spin.get(i).copied().unwrap_or([0.0; 3]),
        )
    }
}

/// Rates of change from the fluid terms.
#[derive(Debug, Clone, Default)]
pub struct FluidRates {
    pub accel: Vec<[f64; 3]>,
    pub drho: Vec<f64>,
}

impl FluidRates {
    pub fn resize(&mut self, n: usize) {
        self.accel.resize(n, [0.0; 3]);
        self.drho.resize(n, 0.0);
    }
}

/// The moving fluid's stable-step bounds [s] (infinite where a bound does not apply).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepBounds {
    /// `CFL h / (c0 + |v|max)`.
    pub acoustic: f64,
    /// `0.125 h^2 / nu_max`.
    pub viscous: f64,
    /// `0.25 sqrt(h / |a|max)`.
    pub body: f64,
}

impl StepBounds {
    pub fn min(&self) -> f64 {
        self.acoustic.min(self.viscous).min(self.body)
    }
}

/// The wall volume fraction `c_w` past which [`Fluid::guard_walls`] stops an approach: 1/2,
/// the particle's centre on the wall's surface (lattice sums of the Wendland kernel at
/// h = 1.5 dx: 0.500 there, 0.25 at the resting spacing, the same within 0.004 over a
/// lattice square).
pub const WALL_GUARD_LEVEL: f64 = 0.5;

#[derive(Debug, Clone)]
pub struct Fluid {
    pub c0: f64,
    delta: f64,
    /// Monaghan's artificial viscosity alpha (0: off).
    alpha: f64,
    /// Particle shifting coefficient A (0: off).
    pub shifting: f64,
    /// Whether the fluid may go into tension (`false`: density floored at rho_0).
    tension: bool,
    pub gravity: [f64; 3],
    eta2: f64,
    h: f64,
    /// The lattice correction of the second-derivative operator (see `energy::laplacian_scale`),
    /// applied to the viscous term, which has the same form.
    pub laplacian_scale: f64,
    /// Per phase: reference density, Tait B, viscosity, whether it is a fluid.
    rho0: Vec<f64>,
    b: Vec<f64>,
    mu: Vec<Viscosity>,
    is_fluid: Vec<bool>,
    /// The fluid phase whose equation of state the walls use.
    wall_fluid: usize,
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `(1 + x)^(1/7) - 1`, the relative density change of the Tait equation over a pressure
/// step `x B`. Across one kernel support x = rho g r / B is of order 1e-3, where the series
/// [`hydrostatic_series`] is exact and several times cheaper than `powf`, which this pair
/// term would otherwise call for every pair.
fn hydrostatic_ratio(x: f64) -> f64 {
    if x.abs() < SERIES_LIMIT {
        hydrostatic_series(x)
    } else {
        (1.0 + x).max(1e-6).powf(1.0 / GAMMA) - 1.0
    }
}

/// [`hydrostatic_series`] at `x` and at `-x` from one evaluation of its odd and even parts
/// (`S(x) = odd + even`, `S(-x) = even - odd`): the two sides of a pair.
#[inline(always)]
fn hydrostatic_series_pm(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let odd = x * (1.0 / 7.0 + x2 * (13.0 / 343.0 + x2 * (351.0 / 16807.0)));
    let even = x2 * (-3.0 / 49.0 + x2 * (-65.0 / 2401.0 + x2 * (-1989.0 / 117649.0)));
    (even + odd, even - odd)
}

/// `|x|` below which [`hydrostatic_series`] is exact to 1e-13 (relative).
const SERIES_LIMIT: f64 = 1e-2;

/// `(1 + x)^(1/7) - 1` by its binomial series to the sixth power, for `|x| < SERIES_LIMIT`
/// (the next term is below 1e-13 of the first there), without a branch.
#[inline]
fn hydrostatic_series(x: f64) -> f64 {
    x * (1.0 / 7.0
        + x * (-3.0 / 49.0
            + x * (13.0 / 343.0
                + x * (-65.0 / 2401.0 + x * (351.0 / 16807.0 + x * (-1989.0 / 117649.0))))))
}

/// The particle fields the vectorised continuity pass gathers for every hit.
struct RunFields<'a> {
    x: &'a [f64],
    y: &'a [f64],
    z: &'a [f64],
    vx: &'a [f64],
    vy: &'a [f64],
    vz: &'a [f64],
    rho: &'a [f64],
    volume: &'a [f64],
    /// Whether each particle is fluid: only fluid neighbours diffuse density.
    fluid: &'a [bool],
}

impl RunFields<'_> {
    /// The same fields, each cut to the positions' length: the chunk loop's single bound
    /// then covers every field (no bounds check per field and chunk).
    #[inline(always)]
    fn trimmed(&self) -> RunFields<'_> {
        let n = self.x.len();
        RunFields {
            x: self.x,
            y: &self.y[..n],
            z: &self.z[..n],
            vx: &self.vx[..n],
            vy: &self.vy[..n],
            vz: &self.vz[..n],
            rho: &self.rho[..n],
            volume: &self.volume[..n],
            fluid: &self.fluid[..n],
        }
    }
}

/// Continuity terms of one pair for both particles: `rho_i V_j (v_i - v_j) . grad W`,
/// minus the density diffusion `dh V_j psi_ji . grad W` where the neighbour is fluid (see
/// `Fluid::continuity`), for `i` from `j` and for `j` from `i`, with `d = x_i - x_j` within
/// the radius and not zero (`r_ji . grad W = r_ij . grad W`; the hydrostatic part is odd
/// in `d` only to first order, so each side takes its own). `c`: rho_i, v_i (3), rho_0,
/// rho_0 / B (the fluid's: one for all fluid phases), 2 dh, gravity (3), V_i where `i` is
/// fluid (0 for a wall: a wall neighbour does not diffuse), V_i.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn continuity_pair<K: Kernel + ?Sized>(
    k: &K,
    c: [f64; 12],
    d: [f64; 3],
    v: [f64; 3],
    vol: f64,
    fluid_j: bool,
    rho_j: f64,
) -> (f64, f64) {
    let dv = if fluid_j { vol } else { 0.0 };
    let [rho_i, vxi, vyi, vzi, rho0, rob, dh2, gx, gy, gz, dvi, vol_i] = c;
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let g = k.dw_dr_over_r(r2.sqrt());
    let vr = (vxi - v[0]) * d[0] + (vyi - v[1]) * d[1] + (vzi - v[2]) * d[2];
    let gd = gx * d[0] + gy * d[1] + gz * d[2];
    let (si, sj) = hydrostatic_series_pm(-rob * gd);
    let (hydro_i, hydro_j) = (rho0 * si, rho0 * sj);
    (
        g * (rho_i * vol * vr - dh2 * dv * ((rho_j - rho_i) - hydro_i)),
        g * (rho_j * vol_i * vr - dh2 * dvi * ((rho_i - rho_j) - hydro_j)),
    )
}

/// Particle `i`'s continuity terms with its neighbours after it ([`CellList::
/// for_each_hits_after`], `keep` marking the ones that count: all for a fluid `i`, the
/// fluid ones for a wall), gathered [`LANES`] at a time, the k-th hit into lane k mod LANES;
/// each neighbour's own term is added to `out` as its lane comes (lanes in order). Returns
/// `i`'s sum. Compiled for the vector units the processor has (chosen once at run time);
/// every version adds the same terms in the same order (no fused multiply-adds), so all give
/// the same bits.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
#[allow(clippy::too_many_arguments)]
fn continuity_of<K: Kernel + ?Sized>(
    cells: &CellList,
    kernel: &K,
    f: &RunFields,
    i: usize,
    p: [f64; 3],
    c: [f64; 12],
    r2max: f64,
    keep: Option<&[bool]>,
    out: &Scatter<f64>,
) -> f64 {
    let f = &f.trimmed();
    let mut acc = [0.0f64; LANES];
    cells.for_each_hits_after(i, p, [f.x, f.y, f.z], r2max, keep, |hits, q| {
        for (js, live) in hit_chunks(hits) {
            // SAFETY: the hits are below the positions' length, and every field is cut to it.
            let g = |s: &[f64]| unsafe { gather(s, &js) };
            let [xj, yj, zj, vxj, vyj, vzj, volj, rj] = [
                g(f.x),
                g(f.y),
                g(f.z),
                g(f.vx),
                g(f.vy),
                g(f.vz),
                g(f.volume),
                g(f.rho),
            ];
            // SAFETY: as for `g`.
            let fluid = unsafe { gather(f.fluid, &js) };
            let mut mine = [0.0f64; LANES];
            let mut theirs = [0.0f64; LANES];
            for l in 0..LANES {
                (mine[l], theirs[l]) = continuity_pair(
                    kernel,
                    c,
                    [q[0] - xj[l], q[1] - yj[l], q[2] - zj[l]],
                    [vxj[l], vyj[l], vzj[l]],
                    volj[l],
                    fluid[l],
                    rj[l],
                );
            }
            for l in 0..LANES {
                acc[l] += if l < live { mine[l] } else { 0.0 };
            }
            for l in 0..live {
                // SAFETY: a hit is a particle of this row's block or of one its rows may
                // write (`Fluid::continuity_both`), below the fields' length.
                unsafe { out.add(js[l], |d| *d += theirs[l]) };
            }
        }
    });
    lane_sum(&acc)
}

/// One kind of particle's fields gathered in the sorted order, so that a run of candidates
/// a..b holds the selected ones `start[a]..start[b]`: a wall particle's candidates are mostly
/// walls, which add nothing to its fluid sums (a film on a housing had the wall-state pass
/// scan ten wall candidates for each fluid one, a quarter of the oil-jet drive cycle's
/// time), and the wall guard needs only a fluid particle's wall candidates.
///
/// Positions stay in double precision (the pair's distance is their difference); the scalars
/// and velocities are kept in single precision (20 bytes a gathered particle less: 10 a
/// particle on the dam break), as the wall states and the guard read them only as weights of
/// kernel sums, where 6e-8 of a pressure, density or speed is far below the sums' own error.
#[derive(Debug, Clone, Default)]
struct Gathered {
    /// Selected particles before each sorted index (`len + 1` entries).
    start: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// Two scalars per particle: pressure and density (fluid), volume and 0 (walls).
    a: Vec<f32>,
    b: Vec<f32>,
    vx: Vec<f32>,
    vy: Vec<f32>,
    vz: Vec<f32>,
}

/// `x` at the precision [`Gathered`] keeps its scalars and velocities in: the pair-by-pair
/// passes read their neighbours' values so, and give the gathered runs' sums.
#[inline(always)]
fn single(x: f64) -> f64 {
    x as f32 as f64
}

impl Gathered {
    fn gather(
        &mut self,
        parts: &Particles,
        select: impl Fn(usize) -> bool,
        scalars: impl Fn(usize) -> (f64, f64),
    ) {
        self.start.clear();
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.clear();
        }
        for v in [
            &mut self.a,
            &mut self.b,
            &mut self.vx,
            &mut self.vy,
            &mut self.vz,
        ] {
            v.clear();
        }
        self.start.push(0);
        for i in 0..parts.len() {
            if select(i) {
                let (a, b) = scalars(i);
                self.x.push(parts.x[i]);
                self.y.push(parts.y[i]);
                self.z.push(parts.z[i]);
                self.a.push(a as f32);
                self.b.push(b as f32);
                self.vx.push(parts.vx[i] as f32);
                self.vy.push(parts.vy[i] as f32);
                self.vz.push(parts.vz[i] as f32);
            }
            self.start.push(self.x.len() as u32);
        }
    }

    /// The gathered particles among the sorted candidates `range`.
    #[inline(always)]
    fn of(&self, range: std::ops::Range<usize>) -> std::ops::Range<usize> {
        self.start[range.start] as usize..self.start[range.end] as usize
    }
}

/// Kernel-weighted sums over a wall particle's fluid neighbours that its state is
/// extrapolated from (see `Fluid::wall_state`): `w`, `p w`, `rho r w`, `v w`, `r w`.
#[derive(Default)]
struct WallSums {
    w: f64,
    p: f64,
    rho_r: [f64; 3],
    v: [f64; 3],
    r: [f64; 3],
}

impl WallSums {
    fn from_array(s: [f64; 11]) -> Self {
        WallSums {
            w: s[0],
            p: s[1],
            rho_r: [s[2], s[3], s[4]],
            v: [s[5], s[6], s[7]],
            r: [s[8], s[9], s[10]],
        }
    }
}

/// One neighbour's terms of [`WallSums`] (within the radius: a hit or a neighbour of the pair
/// search), in its array order; zero for walls (the wall itself among them).
#[inline(always)]
fn wall_term<K: Kernel + ?Sized>(
    kernel: &K,
    d: [f64; 3],
    fluid: bool,
    p: f64,
    rho: f64,
    v: [f64; 3],
) -> [f64; 11] {
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let w = kernel.w(r2.sqrt());
    let w = if fluid { w } else { 0.0 };
    let rw = rho * w;
    [
        w,
        p * w,
        rw * d[0],
        rw * d[1],
        rw * d[2],
        v[0] * w,
        v[1] * w,
        v[2] * w,
        d[0] * w,
        d[1] * w,
        d[2] * w,
    ]
}

/// `sum term(d, live, a, b, v)` over the gathered particles within `sqrt(r2max)` of particle
/// `i` (`d = p - x_j`, the two scalars and velocity the gather holds, `live` false for the
/// lanes past the last hit), the hits of the radius test [`LANES`] at a time, each lane summed
/// on its own and the lanes added in a fixed order; compiled per instruction set like
/// `continuity_of`, with the same bits from every version. The wall states and the wall guard
/// both sum this way.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn gathered_sums_of<const N: usize, T>(
    cells: &CellList,
    f: &Gathered,
    i: usize,
    p: [f64; 3],
    r2max: f64,
    term: &T,
) -> [f64; N]
where
    T: Fn([f64; 3], bool, f64, f64, [f64; 3]) -> [f64; N],
{
    let n = f.x.len();
    let (x, y, z, sa, sb) = (&f.x[..n], &f.y[..n], &f.z[..n], &f.a[..n], &f.b[..n]);
    let (vx, vy, vz) = (&f.vx[..n], &f.vy[..n], &f.vz[..n]);
    let mut acc = [[0.0f64; LANES]; N];
    let select = |r: std::ops::Range<usize>| f.of(r);
    cells.for_each_hits_in(i, p, [x, y, z], r2max, select, -1.0, |hits, q| {
        for (js, live) in hit_chunks(hits) {
            // SAFETY: the hits are below the positions' length, and every field is cut to it.
            let g = |s: &[f64]| unsafe { gather(s, &js) };
            let w = |s: &[f32]| unsafe { gather_wide(s, &js) };
            let (xj, yj, zj) = (g(x), g(y), g(z));
            let (aj, bj) = (w(sa), w(sb));
            let (vxj, vyj, vzj) = (w(vx), w(vy), w(vz));
            for l in 0..LANES {
                let t = term(
                    [q[0] - xj[l], q[1] - yj[l], q[2] - zj[l]],
                    l < live,
                    aj[l],
                    bj[l],
                    [vxj[l], vyj[l], vzj[l]],
                );
                for (a, t) in acc.iter_mut().zip(t) {
                    a[l] += t;
                }
            }
        }
    });
    acc.map(|a| lane_sum(&a))
}

/// One wall neighbour's terms of the wall guard's sums (within the radius): `V W`,
/// `V grad_i W` and `V W v`; zero for a lane switched off (`live` false). At r = 0 `grad W`
/// vanishes (the particle itself is fluid, never gathered).
#[inline(always)]
fn guard_term<K: Kernel + ?Sized>(
    kernel: &K,
    d: [f64; 3],
    live: bool,
    volume: f64,
    v: [f64; 3],
) -> [f64; 7] {
    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let r = r2.sqrt();
    let w = if live { volume * kernel.w(r) } else { 0.0 };
    let g = if live {
        volume * kernel.dw_dr_over_r(r)
    } else {
        0.0
    };
    [
        w,
        g * d[0],
        g * d[1],
        g * d[2],
        w * v[0],
        w * v[1],
        w * v[2],
    ]
}

/// What the vectorised force pass gathers of every hit.
struct ForceFields<'a> {
    x: &'a [f64],
    y: &'a [f64],
    z: &'a [f64],
    volume: &'a [f64],
    pressure: &'a [f64],
    viscosity: &'a [f64],
    fluid: &'a [bool],
    velocity: &'a [[f64; 3]],
    density: &'a [f64],
}

impl ForceFields<'_> {
    /// The same fields cut to the positions' length (see [`RunFields::trimmed`]).
    #[inline(always)]
    fn trimmed(&self) -> ForceFields<'_> {
        let n = self.x.len();
        ForceFields {
            x: self.x,
            y: &self.y[..n],
            z: &self.z[..n],
            volume: &self.volume[..n],
            pressure: &self.pressure[..n],
            viscosity: &self.viscosity[..n],
            fluid: &self.fluid[..n],
            velocity: &self.velocity[..n],
            density: &self.density[..n],
        }
    }
}

/// The force pass's constants: twice the artificial viscosity `alpha h c0`, `eta^2`, the
/// squared radius and the viscous term's lattice correction.
struct ForceConstants {
    av2: f64,
    eta2: f64,
    r2max: f64,
    laplacian: f64,
}

/// The particle whose row of pairs is summed (fluid, or a wall beside the fluid).
struct ForceParticle {
    p: [f64; 3],
    v: [f64; 3],
    rho: f64,
    /// -1 / rho and the viscous term's lattice correction over rho, divided once per
    /// particle rather than per candidate.
    neg_inv_rho: f64,
    visc_scale: f64,
    pressure: f64,
    mu: f64,
    volume: f64,
    /// 0 for a fluid particle, 1 for a wall, whose viscosity `mu` (0) is its neighbour's.
    other_mu: f64,
}

/// A chunk's gathered neighbours for [`force_pairs`]: displacement `x_i - x_j` (3), volume,
/// pressure, viscosity, density, velocity, and whether each is fluid.
struct ForceLanes {
    d: [[f64; LANES]; 3],
    vol: [f64; LANES],
    p: [f64; LANES],
    mu: [f64; LANES],
    rho: [f64; LANES],
    v: [[f64; 3]; LANES],
    fluid: [bool; LANES],
}

/// The acceleration terms of a chunk of pairs on both particles (see `Fluid::rates_pairs`):
/// symmetric pressure gradient, Morris viscosity (a wall takes the fluid's viscosity),
/// Monaghan's artificial viscosity on approaching pairs; `i`'s from each `j` and each `j`'s
/// from `i`, for displacements within the radius and not zero. Returns (i's, j's) per axis.
/// In three loops over the lanes (the shared factors, then each side): the compiler
/// vectorises each, and left one loop over the whole term scalar.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lane-indexed loops: the shape the vectoriser takes
fn force_pairs<K: Kernel + ?Sized>(
    kernel: &K,
    k: &ForceConstants,
    me: &ForceParticle,
    n: &ForceLanes,
) -> ([[f64; LANES]; 3], [[f64; LANES]; 3]) {
    let [dx, dy, dz] = &n.d;
    let (mut g, mut lap, mut art, mut inv_rho_j) =
        ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let r2 = dx[l] * dx[l] + dy[l] * dy[l] + dz[l] * dz[l];
        // The kernel's division, 1 / (r^2 + eta^2), the mean density's and 1 / rho_j as one
        // (the divider is the busiest unit of the pass): with
        // `x = 1 / (den (r^2 + eta^2) (rho_i + rho_j) rho_j)`, `inv = x rho_j` and so on.
        let (num, den) = kernel.dw_dr_over_r_parts(r2.sqrt());
        let r2e = r2 + k.eta2;
        let rho_sum = me.rho + n.rho[l];
        let x = 1.0 / (den * r2e * rho_sum * n.rho[l]);
        let inv = x * n.rho[l];
        inv_rho_j[l] = x * (den * r2e * rho_sum);
        g[l] = num * (r2e * rho_sum) * inv;
        lap[l] = r2 * (g[l] * (den * rho_sum * inv));
        let v = n.v[l];
        let vr = (me.v[0] - v[0]) * dx[l] + (me.v[1] - v[1]) * dy[l] + (me.v[2] - v[2]) * dz[l];
        // Artificial viscosity's factor: V_j rho_j alpha h c0 min(v_ij . r_ij, 0) /
        // ((r^2 + eta^2) rho_mean) with V_j rho_j taken out (inv_r2e / rho_mean = 2 den inv).
        art[l] = k.av2 * vr.min(0.0) * den * inv;
    }
    // Pressure, -V_j (p_i + p_j) / rho_i, artificial and Morris viscosity on i; on j the
    // same with i and j swapped (r_ji = -r_ij, v_ji = -v_ij: the same products, of the
    // opposite sign). A wall takes the fluid's viscosity (a wall row's `mu` is 0 and
    // `other_mu` 1: exact).
    let mut mine = [[0.0; LANES]; 3];
    for l in 0..LANES {
        let mu_j = if n.fluid[l] { n.mu[l] } else { me.mu };
        let visc = me.visc_scale * (n.vol[l] * (me.mu + mu_j)) * lap[l];
        let pp = me.pressure + n.p[l];
        let s = (n.vol[l] * (pp * me.neg_inv_rho + n.rho[l] * art[l])) * g[l];
        for a in 0..3 {
            mine[a][l] = s * n.d[a][l] + visc * (me.v[a] - n.v[l][a]);
        }
    }
    let mut theirs = [[0.0; LANES]; 3];
    for l in 0..LANES {
        let mu_i = me.mu + me.other_mu * n.mu[l];
        let visc = (k.laplacian * inv_rho_j[l]) * (me.volume * (n.mu[l] + mu_i)) * lap[l];
        let pp = me.pressure + n.p[l];
        let s = (me.volume * (me.rho * art[l] - pp * inv_rho_j[l])) * g[l];
        for a in 0..3 {
            theirs[a][l] = -(s * n.d[a][l] + visc * (me.v[a] - n.v[l][a]));
        }
    }
    (mine, theirs)
}

/// Acceleration terms of particle `i`'s pairs with its neighbours after it (gravity apart),
/// over the hits gathered [`LANES`] at a time as in `continuity_of`, each neighbour's added
/// to `out` as its lane comes; returns `i`'s sum. Compiled per instruction set like it,
/// with the same bits from every version.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
#[allow(clippy::too_many_arguments)]
fn rates_of<K: Kernel + ?Sized>(
    cells: &CellList,
    kernel: &K,
    f: &ForceFields,
    k: &ForceConstants,
    i: usize,
    me: &ForceParticle,
    keep: Option<&[bool]>,
    out: &Scatter<[f64; 3]>,
) -> [f64; 3] {
    let f = &f.trimmed();
    let mut acc = [[0.0f64; LANES]; 3];
    cells.for_each_hits_after(i, me.p, [f.x, f.y, f.z], k.r2max, keep, |hits, q| {
        for (js, live) in hit_chunks(hits) {
            // SAFETY: the hits are below the positions' length, and every field is cut to it.
            let g = |s: &[f64]| unsafe { gather(s, &js) };
            let [xj, yj, zj, volj, pj, muj, rhoj] = [
                g(f.x),
                g(f.y),
                g(f.z),
                g(f.volume),
                g(f.pressure),
                g(f.viscosity),
                g(f.density),
            ];
            // SAFETY: as for `g`.
            let (fl, vj) = unsafe { (gather(f.fluid, &js), gather(f.velocity, &js)) };
            let n = ForceLanes {
                d: [
                    std::array::from_fn(|l| q[0] - xj[l]),
                    std::array::from_fn(|l| q[1] - yj[l]),
                    std::array::from_fn(|l| q[2] - zj[l]),
                ],
                vol: volj,
                p: pj,
                mu: muj,
                rho: rhoj,
                v: vj,
                fluid: fl,
            };
            let (mine, theirs) = force_pairs(kernel, k, me, &n);
            for a in 0..3 {
                for l in 0..LANES {
                    acc[a][l] += if l < live { mine[a][l] } else { 0.0 };
                }
            }
            for l in 0..live {
                // SAFETY: as in `continuity_of` (`Fluid::rates_both`).
                unsafe {
                    out.add(js[l], |a| {
                        for (c, a) in a.iter_mut().enumerate() {
                            *a += theirs[c][l];
                        }
                    })
                };
            }
        }
    });
    [lane_sum(&acc[0]), lane_sum(&acc[1]), lane_sum(&acc[2])]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Fluid {
    /// `None` when the case keeps the fluid at rest.
    pub fn new(case: &Case) -> Option<Self> {
        let params = case.simulation.fluid.as_ref()?;
        let h = case.simulation.h();
        let c0 = params.sound_speed;
        let rho0: Vec<f64> = case.phases.iter().map(|p| p.rho_0).collect();
        let is_fluid: Vec<bool> = case
            .phases
            .iter()
            .map(|p| p.kind == PhaseKind::Fluid)
            .collect();
        let wall_fluid = is_fluid.iter().position(|&f| f).unwrap_or(0);
        Some(Fluid {
            c0,
            delta: params.density_diffusion,
            alpha: params.artificial_viscosity,
            shifting: params.particle_shifting,
            tension: params.negative_pressure,
            gravity: params.gravity,
            eta2: case.simulation.eta2(),
            h,
            laplacian_scale: 1.0,
            b: rho0.iter().map(|r| c0 * c0 * r / GAMMA).collect(),
            mu: case.phases.iter().map(|p| p.dyn_visc.clone()).collect(),
            rho0,
            is_fluid,
            wall_fluid,
        })
    }

    /// Starts each fluid phase in hydrostatic balance: density from the depth below the
    /// phase's highest particle (plus half a spacing, where its free surface sits), along the
    /// part of g on non-periodic axes (along a periodic axis g drives a flow instead).
    pub fn hydrostatic_init(&self, parts: &mut Particles, dx: f64, periodic: [bool; 3]) {
        let gv = self.hydrostatic_gravity(periodic);
        let g = dot(gv, gv).sqrt();
        if g == 0.0 {
            return;
        }
        let up = [-gv[0] / g, -gv[1] / g, -gv[2] / g];
        for phase in (0..self.is_fluid.len()).filter(|&p| self.is_fluid[p]) {
            let height = |i: usize| dot(parts.position(i), up);
            // An inlet's buffer is no part of the resting fluid: it keeps rho_0.
            let resting = |i: usize| parts.phase[i] as usize == phase && parts.buffer[i] == 0;
            let top = (0..parts.len())
                .filter(|&i| resting(i))
                .map(height)
                .fold(f64::NEG_INFINITY, f64::max);
            if !top.is_finite() {
                continue;
            }
            let surface = top + 0.5 * dx;
            for i in 0..parts.len() {
                if !resting(i) {
                    continue;
                }
                let depth = surface - dot(parts.position(i), up);
                let p = self.rho0[phase] * g * depth;
                parts.rho[i] = self.density_of(phase, p);
                parts.mass[i] = parts.rho[i] * dx.powi(parts.dimension as i32);
            }
        }
    }

    /// The part of g a fluid at rest balances: its components on non-periodic axes (along a
    /// periodic axis g drives a flow instead).
    pub fn hydrostatic_gravity(&self, periodic: [bool; 3]) -> [f64; 3] {
        let mut g = self.gravity;
        for (a, v) in g.iter_mut().enumerate() {
            if periodic[a] {
                *v = 0.0;
            }
        }
        g
    }

    /// Tait: `p = B ((rho/rho_0)^7 - 1)`.
    pub fn pressure(&self, phase: usize, rho: f64) -> f64 {
        self.b[phase] * ((rho / self.rho0[phase]).powi(7) - 1.0)
    }

    fn density_of(&self, phase: usize, p: f64) -> f64 {
        self.rho0[phase] * (p / self.b[phase] + 1.0).max(1e-6).powf(1.0 / GAMMA)
    }

    pub fn is_fluid(&self, phase: u16) -> bool {
        self.is_fluid[phase as usize]
    }

    /// Largest stable step from the acoustic, viscous and body-force bounds (physics.md §4).
    /// The largest fluid speed [m/s].
    pub fn max_speed(&self, parts: &Particles) -> f64 {
        (0..parts.len())
            .into_par_iter()
            .filter(|&i| self.is_fluid(parts.phase[i]))
            .map(|i| {
                let v = parts.velocity(i);
                dot(v, v)
            })
            .reduce(|| 0.0, f64::max)
            .sqrt()
    }

    pub fn time_step(&self, parts: &Particles, rates: &FluidRates) -> f64 {
        self.step_bounds(parts, rates).min()
    }

    /// The acoustic, viscous and body-force bounds of [`Self::time_step`], each on its own.
    pub fn step_bounds(&self, parts: &Particles, rates: &FluidRates) -> StepBounds {
        let n = parts.len();
        // Largest speed, acceleration and kinematic viscosity mu(T) / rho_0.
        let (vmax, amax, numax) = (0..n)
            .into_par_iter()
            .filter(|&i| self.is_fluid(parts.phase[i]))
            .map(|i| {
                let v = parts.velocity(i);
                let a = rates.accel[i];
                let ph = parts.phase[i] as usize;
                let nu = self.mu[ph].at(parts.temp[i]) / self.rho0[ph];
                (dot(v, v).sqrt(), dot(a, a).sqrt(), nu)
            })
            .reduce(
                || (0.0, 0.0, 0.0),
                |x, y| (x.0.max(y.0), x.1.max(y.1), x.2.max(y.2)),
            );
        let a = amax.max(dot(self.gravity, self.gravity).sqrt());
        StepBounds {
            acoustic: ACOUSTIC_CFL * self.h / (self.c0 + vmax),
            viscous: if numax > 0.0 {
                0.125 * self.h * self.h / numax
            } else {
                f64::INFINITY
            },
            body: if a > 0.0 {
                0.25 * (self.h / a).sqrt()
            } else {
                f64::INFINITY
            },
        }
    }

    /// Fluid pressures from the equation of state; wall pressures extrapolated from the fluid
    /// and wall velocities mirrored for no-slip.
    pub fn wall_state(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        motion: &WallMotion,
        out: &mut WallState,
    ) {
        self.wall_state_by(parts, cells, kernel, motion, out, cells.runs_exact());
    }

    /// [`Self::wall_state`], the sums over the radius test's hits gathered a chunk at a time
    /// (`runs`, which requires [`CellList::runs_exact`]) or pair by pair.
    fn wall_state_by(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        motion: &WallMotion,
        out: &mut WallState,
        runs: bool,
    ) {
        let n = parts.len();
        out.pressure.resize(n, 0.0);
        out.density.resize(n, 0.0);
        out.velocity.resize(n, [0.0; 3]);
        // EOS pressures of the fluid first (walls 0): the wall extrapolation reads them.
        out.volume.resize(n, 0.0);
        out.viscosity.resize(n, 0.0);
        out.fluid.resize(n, false);
        out.pressure
            .par_iter_mut()
            .zip(out.volume.par_iter_mut())
            .zip(out.viscosity.par_iter_mut())
            .zip(out.fluid.par_iter_mut())
            .enumerate()
            .for_each(|(i, (((p, vol), mu), fluid))| {
                let ph = parts.phase[i] as usize;
                *vol = parts.volume(i);
                *fluid = self.is_fluid[ph];
                (*p, *mu) = if self.is_fluid[ph] {
                    (
                        self.pressure(ph, parts.rho[i]),
                        self.mu[ph].at(parts.temp[i]),
                    )
                } else {
                    (0.0, 0.0)
                };
            });
        let (fluid, fluid_p) = (&out.fluid, &out.pressure);
        if runs {
            out.gathered
                .gather(parts, |i| fluid[i], |i| (fluid_p[i], parts.rho[i]));
        }
        let fields = &out.gathered;
        let r2max = cells.radius() * cells.radius();
        // The walls' pressures go to `density` first (the fluid's are read meanwhile), and
        // take their place below.
        out.density
            .par_iter_mut()
            .zip(out.velocity.par_iter_mut())
            .enumerate()
            .for_each(|(i, (wall_p, v))| {
                let own = parts.velocity(i);
                if fluid[i] {
                    *wall_p = 0.0;
                    *v = own;
                    return;
                }
                // A wall with no other phase near (away from the fluid, or deep inside the
                // wall) has no fluid to extrapolate from: the sums stay 0.
                let s = if !cells.meets_other_phases(i) {
                    WallSums::default()
                } else if runs {
                    let term = |d, live, p, rho, v| wall_term(kernel, d, live, p, rho, v);
                    WallSums::from_array(gathered_sums_of(
                        cells,
                        fields,
                        i,
                        parts.position(i),
                        r2max,
                        &term,
                    ))
                } else {
                    let mut s = [0.0; 11];
                    cells.for_each_neighbour(parts, i, |j, r, _| {
                        let t = wall_term(
                            kernel,
                            r,
                            fluid[j],
                            single(fluid_p[j]),
                            single(parts.rho[j]),
                            parts.velocity(j).map(single),
                        );
                        for (a, t) in s.iter_mut().zip(t) {
                            *a += t;
                        }
                    });
                    WallSums::from_array(s)
                };
                let (sw, sp, srho, sv, sr) = (s.w, s.p, s.rho_r, s.v, s.r);
                if sw > 0.0 {
                    let (aw, spin) = motion.at(i);
                    let ga = [
                        self.gravity[0] - aw[0],
                        self.gravity[1] - aw[1],
                        self.gravity[2] - aw[2],
                    ];
                    // Clamped at zero: a wall under suction would pull free-surface fluid
                    // into it (Adami et al. note the same for free-surface flows).
                    *wall_p = ((sp + dot(ga, srho)) / sw).max(0.0);
                    // No-slip in the wall's frame: the fluid velocity relative to the rigid
                    // field w(x) is mirrored, v = w(x_w) - (mean u_f - mean w(x_f)). Adami's
                    // 2 w - mean u_f plus spin x (mean x_f - x_w) for a turning wall.
                    let back = [-sr[0] / sw, -sr[1] / sw, -sr[2] / sw];
                    let dw = cross(spin, back);
                    for a in 0..3 {
                        v[a] = 2.0 * own[a] - sv[a] / sw + dw[a];
                    }
                } else {
                    *wall_p = 0.0;
                    *v = own;
                }
            });
        let rho0 = self.rho0[self.wall_fluid];
        out.pressure
            .par_iter_mut()
            .zip(out.density.par_iter_mut())
            .zip(out.fluid.par_iter())
            .enumerate()
            .for_each(|(i, ((p, d), &fluid))| {
                if fluid {
                    *d = parts.rho[i];
                } else {
                    // The wall's density: the EOS inverse of its pressure (rho_0 at 0).
                    *p = *d;
                    *d = if *p > 0.0 {
                        self.density_of(self.wall_fluid, *p)
                    } else {
                        rho0
                    };
                }
            });
    }

    /// Half a kick: velocities of fluid particles advance by `half` [s] at the given
    /// accelerations.
    pub fn kick(&self, parts: &mut Particles, rates: &FluidRates, half: f64) {
        for i in 0..parts.len() {
            if !self.is_fluid[parts.phase[i] as usize] {
                continue;
            }
            let a = rates.accel[i];
            parts.vx[i] += half * a[0];
            parts.vy[i] += half * a[1];
            parts.vz[i] += half * a[2];
        }
    }

    /// No fluid particle moves into a wall. A free-surface particle at the pressure floor
    /// (`negative_pressure = false`) feels no push from an Adami wall, whose pressure is the
    /// fluid's around it (zero there), and its continuity density stays on the floor while
    /// the film it leaves recedes: one drifted through a three-layer housing in 40 ms.
    ///
    /// The wall is seen as the fluid's kernel sees it: its volume fraction `c_w = sum_j V_j
    /// W_ij` over the wall particles, the direction into the fluid `n = -sum_j V_j grad_i
    /// W_ij / |.|`, and its smoothed velocity. `c_w` is 1/2 where the particle's centre lies
    /// on a wall's surface (half a spacing outside its first layer: half the kernel's support
    /// is then wall) and about 1/4 a spacing farther out, where the fluid rests; a particle
    /// with `c_w > WALL_GUARD_LEVEL` moving into the wall (relative to its smoothed velocity)
    /// loses the normal part of that approach and keeps its tangential speed. Smoothed, the
    /// wall has no gaps: the nearest wall particle is a leaky guide, since a particle moving
    /// along a lattice axis through the centres of its squares passes every wall particle
    /// at 0.71 dx (the oil-jet housing leaked so where its normal runs along x and z).
    /// Returns how many particles were stopped.
    pub fn guard_walls(
        &self,
        parts: &mut Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        state: &mut WallState,
    ) -> usize {
        let p = &*parts;
        let runs = cells.runs_exact();
        if runs {
            state
                .gathered
                .gather(p, |j| !self.is_fluid(p.phase[j]), |j| (p.volume(j), 0.0));
        }
        let walls = &state.gathered;
        let r2max = cells.radius() * cells.radius();
        let fixes: Vec<(usize, [f64; 3])> = (0..p.len())
            .into_par_iter()
            .filter_map(|i| {
                if !self.is_fluid(p.phase[i]) || p.buffer[i] != 0 || !cells.meets_other_phases(i) {
                    return None;
                }
                let s = if runs {
                    let term = |d, live, vol, _, v| guard_term(kernel, d, live, vol, v);
                    gathered_sums_of(cells, walls, i, p.position(i), r2max, &term)
                } else {
                    let mut s = [0.0; 7];
                    cells.for_each_neighbour(p, i, |j, r, _| {
                        if !self.is_fluid(p.phase[j]) {
                            let t = guard_term(
                                kernel,
                                r,
                                true,
                                single(p.volume(j)),
                                p.velocity(j).map(single),
                            );
                            for (a, t) in s.iter_mut().zip(t) {
                                *a += t;
                            }
                        }
                    });
                    s
                };
                let (c, grad, vw) = (s[0], [s[1], s[2], s[3]], [s[4], s[5], s[6]]);
                let norm = dot(grad, grad).sqrt();
                if c <= WALL_GUARD_LEVEL || norm == 0.0 {
                    return None;
                }
                // grad points into the wall (dW/dr < 0): n = -grad / |grad|.
                let n = [-grad[0] / norm, -grad[1] / norm, -grad[2] / norm];
                let vi = p.velocity(i);
                let rel = [vi[0] - vw[0] / c, vi[1] - vw[1] / c, vi[2] - vw[2] / c];
                let vn = dot(rel, n);
                (vn < 0.0).then(|| (i, [-vn * n[0], -vn * n[1], -vn * n[2]]))
            })
            .collect();
        for &(i, dv) in &fixes {
            parts.vx[i] += dv[0];
            parts.vy[i] += dv[1];
            parts.vz[i] += dv[2];
        }
        fixes.len()
    }

    /// A whole step of the densities at the rates of [`Self::continuity`]. Without tension a
    /// density below rho_0 is floored there (zero pressure): a particle leaving a free
    /// surface carries no suction, and no runaway expansion.
    pub fn advance_density(&self, parts: &mut Particles, rates: &FluidRates, dt: f64) {
        for i in 0..parts.len() {
            let ph = parts.phase[i] as usize;
            if !self.is_fluid[ph] {
                continue;
            }
            parts.rho[i] += dt * rates.drho[i];
            if !self.tension && parts.rho[i] < self.rho0[ph] {
                parts.rho[i] = self.rho0[ph];
            }
        }
    }

    /// Calls `f(j, r_ij, g)` for each neighbour `j` of particle `i` with a non-zero kernel
    /// gradient `grad_i W_ij = g r_ij` (`g = dW/dr / |r_ij|`; coincident particles skipped):
    /// the pair loop of continuity and of the forces.
    #[inline]
    fn for_each_gradient(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        i: usize,
        mut f: impl FnMut(usize, [f64; 3], f64, f64),
    ) {
        cells.for_each_neighbour(parts, i, |j, r, r2| {
            if r2 == 0.0 {
                return;
            }
            let g = kernel.dw_dr_over_r(r2.sqrt());
            if g != 0.0 {
                f(j, r, r2, g);
            }
        });
    }

    /// Density rate of every fluid particle (zero for walls) from continuity with density
    /// diffusion, at the particles' current positions, densities and velocities; `volume`
    /// gets every particle's m / rho on the way (walls: their lattice volume).
    pub fn continuity(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        volume: &mut Vec<f64>,
        fluid: &mut Vec<bool>,
        out: &mut FluidRates,
    ) {
        out.resize(parts.len());
        volume.resize(parts.len(), 0.0);
        fluid.resize(parts.len(), false);
        volume
            .par_iter_mut()
            .zip(fluid.par_iter_mut())
            .enumerate()
            .for_each(|(i, (v, f))| {
                *v = parts.volume(i);
                *f = self.is_fluid(parts.phase[i]);
            });
        let volume = &volume[..];
        if let (Some(blocks), Some((rho0, b))) = (cells.forward_blocks(), self.one_fluid()) {
            if self.series_covers_support(cells.radius()) {
                let w = (volume, &fluid[..], rho0, b);
                self.continuity_both(parts, cells, kernel, w, blocks, &mut out.drho);
                return;
            }
        }
        self.continuity_pairs(parts, cells, kernel, volume, &mut out.drho);
    }

    /// [`Self::continuity`] pair by pair, for cells whose pairs need the minimum image one
    /// by one (and hydrostatic steps beyond the series).
    fn continuity_pairs(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        volume: &[f64],
        drho: &mut [f64],
    ) {
        let dh = self.delta * self.h * self.c0;
        drho.par_iter_mut().enumerate().for_each(|(i, drho)| {
            let pi_phase = parts.phase[i] as usize;
            if !self.is_fluid[pi_phase] {
                *drho = 0.0;
                return;
            }
            let rho_i = parts.rho[i];
            let v_i = parts.velocity(i);
            let rho0 = self.rho0[pi_phase];
            let rho0_over_b = rho0 / self.b[pi_phase];
            let mut d = 0.0;
            Self::for_each_gradient(parts, cells, kernel, i, |j, r, _, g| {
                let vol_j = volume[j];
                let v_j = parts.velocity(j);
                // rho_i sum V_j (v_i - v_j) . grad W (walls with their own velocity).
                let vij = [v_i[0] - v_j[0], v_i[1] - v_j[1], v_i[2] - v_j[2]];
                d += rho_i * vol_j * g * dot(vij, r);
                if self.is_fluid(parts.phase[j]) {
                    // Density diffusion (delta-SPH) minus its hydrostatic part, so a column
                    // at rest under gravity stays at rest:
                    // dh V_j psi_ji . grad W with psi_ji = 2 (rho_j - rho_i - hydro) r_ji / r^2,
                    // and r_ji . grad W = -g r^2.
                    let hydro = rho0 * hydrostatic_ratio(-rho0_over_b * dot(self.gravity, r));
                    d -= 2.0 * dh * vol_j * g * ((parts.rho[j] - rho_i) - hydro);
                }
            });
            *drho = d;
        });
    }

    /// Whether the hydrostatic series is exact (1e-13) for every pair within `radius`: the
    /// largest `|rho_0 g . r / B|` over the fluid phases is below [`SERIES_LIMIT`].
    fn series_covers_support(&self, radius: f64) -> bool {
        let g = dot(self.gravity, self.gravity).sqrt();
        (0..self.rho0.len())
            .filter(|&p| self.is_fluid[p])
            .all(|p| self.rho0[p] / self.b[p] * g * radius < SERIES_LIMIT)
    }

    /// The reference density and EOS stiffness every fluid phase shares (`None` where they
    /// differ): a pair's terms for both particles take them from either side.
    fn one_fluid(&self) -> Option<(f64, f64)> {
        let mut fluid = (0..self.rho0.len()).filter(|&p| self.is_fluid[p]);
        let first = fluid.next()?;
        let (rho0, b) = (self.rho0[first], self.b[first]);
        fluid
            .all(|p| self.rho0[p] == rho0 && self.b[p] == b)
            .then_some((rho0, b))
    }

    /// [`Self::continuity`] over each pair once (`continuity_of`): the rows of the
    /// [`CellList::forward_blocks`] take their hits after them, and a pair's terms for both
    /// particles come from one evaluation (half the radius tests and pair terms of a
    /// particle-by-particle sum). Rows of walls beside the fluid give their fluid
    /// neighbours' terms; walls get zero. The pair term runs [`LANES`] hits at a time
    /// without branches; each lane keeps its own sum, the lanes are added in one fixed
    /// order, and the blocks' colours fix the order in which each particle's terms arrive,
    /// so the result depends on neither the instruction set nor the thread count.
    fn continuity_both(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        (volume, fluid, rho0, b): (&[f64], &[bool], f64, f64),
        blocks: &[Vec<std::ops::Range<usize>>],
        drho: &mut [f64],
    ) {
        let dh2 = 2.0 * self.delta * self.h * self.c0;
        let r2max = cells.radius() * cells.radius();
        let fields = RunFields {
            x: &parts.x,
            y: &parts.y,
            z: &parts.z,
            vx: &parts.vx,
            vy: &parts.vy,
            vz: &parts.vz,
            rho: &parts.rho,
            volume,
            fluid,
        };
        let gr = self.gravity;
        drho.fill(0.0);
        let out = Scatter::new(drho);
        coloured_rows(blocks, |i| {
            let fi = fluid[i];
            if !fi && !cells.meets_other_phases(i) {
                return;
            }
            let vol_i = volume[i];
            let c = [
                parts.rho[i],
                parts.vx[i],
                parts.vy[i],
                parts.vz[i],
                rho0,
                rho0 / b,
                dh2,
                gr[0],
                gr[1],
                gr[2],
                if fi { vol_i } else { 0.0 },
                vol_i,
            ];
            // A wall's row: its fluid neighbours only.
            let keep = (!fi).then_some(fluid);
            let own = continuity_of(
                cells,
                kernel,
                &fields,
                i,
                parts.position(i),
                c,
                r2max,
                keep,
                &out,
            );
            if fi {
                // SAFETY: `i` is this row's own particle.
                unsafe { out.add(i, |d| *d += own) };
            }
        });
        drho.par_iter_mut()
            .zip(fluid.par_iter())
            .for_each(|(d, &f)| {
                if !f {
                    *d = 0.0;
                }
            });
    }

    /// Particle shifting displacement per unit of `A h |v| dt`: `-grad C` for fluid particles
    /// whose kernel sum `C = sum_j V_j W_ij` shows a full support (C >= 0.95), zero near a free
    /// surface (where shifting would pull particles out of the fluid) and for walls.
    pub fn shifting_direction(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        out: &mut Vec<[f64; 3]>,
    ) {
        out.resize(parts.len(), [0.0; 3]);
        let w0 = kernel.w(0.0);
        out.par_iter_mut().enumerate().for_each(|(i, dir)| {
            *dir = [0.0; 3];
            if !self.is_fluid(parts.phase[i]) {
                return;
            }
            let mut c = parts.volume(i) * w0;
            let mut grad = [0.0; 3];
            cells.for_each_neighbour(parts, i, |j, r, r2| {
                let dist = r2.sqrt();
                if dist == 0.0 {
                    return;
                }
                let vol = parts.volume(j);
                c += vol * kernel.w(dist);
                let g = vol * kernel.dw_dr_over_r(dist);
                for k in 0..3 {
                    grad[k] += g * r[k];
                }
            });
            if c >= 0.95 {
                *dir = [-grad[0], -grad[1], -grad[2]];
            }
        });
    }

    /// Acceleration of every fluid particle (zero for walls): pressure gradient, viscosity
    /// and body force. (Density rates come from [`Self::continuity`], at the half-step
    /// velocities.)
    pub fn rates(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        wall: &WallState,
        out: &mut FluidRates,
    ) {
        out.resize(parts.len());
        if let Some(blocks) = cells.forward_blocks() {
            self.rates_both(parts, cells, kernel, wall, blocks, &mut out.accel);
            return;
        }
        self.rates_pairs(parts, cells, kernel, wall, &mut out.accel);
    }

    /// [`Self::rates`] over each pair once, [`LANES`] hits at a time (`rates_of`; see
    /// `continuity_both`).
    fn rates_both(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        wall: &WallState,
        blocks: &[Vec<std::ops::Range<usize>>],
        accel: &mut [[f64; 3]],
    ) {
        let f = ForceFields {
            x: &parts.x,
            y: &parts.y,
            z: &parts.z,
            volume: &wall.volume,
            pressure: &wall.pressure,
            viscosity: &wall.viscosity,
            fluid: &wall.fluid,
            velocity: &wall.velocity,
            density: &wall.density,
        };
        let k = ForceConstants {
            av2: 2.0 * self.alpha * self.h * self.c0,
            eta2: self.eta2,
            r2max: cells.radius() * cells.radius(),
            laplacian: self.laplacian_scale,
        };
        accel.fill([0.0; 3]);
        let out = Scatter::new(accel);
        coloured_rows(blocks, |i| {
            let fi = wall.fluid[i];
            if !fi && !cells.meets_other_phases(i) {
                return;
            }
            // A wall's row: its state as its fluid neighbours see it (mirrored velocity,
            // extrapolated pressure, the density of that pressure).
            let (v, rho) = if fi {
                (parts.velocity(i), parts.rho[i])
            } else {
                (wall.velocity[i], wall.density[i])
            };
            let own = ForceParticle {
                p: parts.position(i),
                v,
                rho,
                neg_inv_rho: -1.0 / rho,
                visc_scale: self.laplacian_scale / rho,
                pressure: wall.pressure[i],
                mu: if fi { wall.viscosity[i] } else { 0.0 },
                volume: wall.volume[i],
                other_mu: if fi { 0.0 } else { 1.0 },
            };
            let keep = (!fi).then_some(&wall.fluid[..]);
            let a = rates_of(cells, kernel, &f, &k, i, &own, keep, &out);
            if fi {
                // SAFETY: `i` is this row's own particle.
                unsafe {
                    out.add(i, |acc| {
                        for (acc, a) in acc.iter_mut().zip(a) {
                            *acc += a;
                        }
                    })
                };
            }
        });
        let gravity = self.gravity;
        accel
            .par_iter_mut()
            .zip(wall.fluid.par_iter())
            .for_each(|(a, &f)| {
                *a = if f {
                    [a[0] + gravity[0], a[1] + gravity[1], a[2] + gravity[2]]
                } else {
                    [0.0; 3]
                };
            });
    }

    /// [`Self::rates`] pair by pair, where pairs need the minimum image one by one.
    fn rates_pairs(
        &self,
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        wall: &WallState,
        accel: &mut [[f64; 3]],
    ) {
        let av = self.alpha * self.h * self.c0;
        accel.par_iter_mut().enumerate().for_each(|(i, acc)| {
            let pi_phase = parts.phase[i] as usize;
            if !self.is_fluid[pi_phase] {
                *acc = [0.0; 3];
                return;
            }
            let rho_i = parts.rho[i];
            let inv_rho_i = 1.0 / rho_i;
            let p_i = wall.pressure[i];
            let v_i = parts.velocity(i);
            let mu_i = wall.viscosity[i];
            let mut a = [0.0; 3];
            Self::for_each_gradient(parts, cells, kernel, i, |j, r, r2, g| {
                let grad = [g * r[0], g * r[1], g * r[2]];
                let j_fluid = self.is_fluid(parts.phase[j]);
                let vol_j = wall.volume[j];
                let p_j = wall.pressure[j];
                // Symmetric pressure gradient.
                let pterm = -vol_j * (p_i + p_j) * inv_rho_i;
                // Morris viscosity; walls take the fluid's viscosity and mirrored velocity.
                let mu_j = if j_fluid { wall.viscosity[j] } else { mu_i };
                let vt = wall.velocity[j];
                let vij_visc = [v_i[0] - vt[0], v_i[1] - vt[1], v_i[2] - vt[2]];
                let inv_r2e = 1.0 / (r2 + self.eta2);
                let visc =
                    self.laplacian_scale * vol_j * (mu_i + mu_j) * g * r2 * inv_rho_i * inv_r2e;
                // Monaghan's artificial viscosity, on approaching pairs only:
                // -m_j Pi_ij grad W, Pi_ij = -alpha c0 h (v_ij . r_ij) / (rho_ij (r^2 + eta^2)).
                let vr = dot(vij_visc, r);
                let art = if av > 0.0 && vr < 0.0 {
                    let rho_j = wall.density[j];
                    let rho_mean = 0.5 * (rho_i + rho_j);
                    vol_j * rho_j * av * vr * inv_r2e / rho_mean
                } else {
                    0.0
                };
                for k in 0..3 {
                    a[k] += (pterm + art) * grad[k] + visc * vij_visc[k];
                }
            });
            for (ak, gk) in a.iter_mut().zip(self.gravity) {
                *ak += gk;
            }
            *acc = a;
        });
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::case::Case;
    use crate::kernel::with_kernel;

    #[test]
    fn the_wall_guard_stops_an_approach_past_the_walls_surface_even_between_its_particles() {
        // A 3D wall three layers deep (its top layer at z = 2.5 mm, its surface at 3 mm) under
        // a layer of fluid at rest height (z = 3.5 mm). Three fluid particles are put 0.3 dx
        // above the top layer at the centre of a lattice square, where the nearest wall
        // particle is 0.77 dx away (the gap a guard by the nearest particle leaks through):
        // one moving down and sideways loses its approach and keeps its sideways speed, one
        // moving up keeps all; one at rest height moving down keeps all (c_w = 1/4 there).
        let src = "[simulation]\ndimension = 3\ndx = 0.001\nend_time = 1.0\nfluid_dynamics = true\n\
                   sound_speed = 20.0\nnegative_pressure = false\n\
                   [domain]\nlo = [0.0, 0.0, 0.0]\nhi = [0.01, 0.01, 0.005]\n\
                   [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.13\ndyn_visc = 0.01\n\
                   [[phase]]\nname = \"steel\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
                   [[region]]\nphase = \"steel\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.01, 0.01, 0.003]\n\
                   [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.002, 0.002, 0.003]\nhi = [0.008, 0.008, 0.004]\n";
        let case = Case::from_toml(src, "case.toml", Path::new(".")).unwrap();
        let fluid = Fluid::new(&case).unwrap();
        let mut parts = crate::geometry::generate(&case).unwrap();
        let at = |parts: &Particles, x: f64, y: f64| {
            (0..parts.len())
                .find(|&i| {
                    parts.phase[i] == 0
                        && (parts.x[i] - x).abs() < 1e-9
                        && (parts.y[i] - y).abs() < 1e-9
                })
                .expect("a fluid particle there")
        };
        let (down, up, rest) = (
            at(&parts, 0.0035, 0.0035),
            at(&parts, 0.0065, 0.0065),
            at(&parts, 0.0055, 0.0035),
        );
        for (i, v) in [(down, [0.1, 0.05, -0.2]), (up, [0.1, 0.0, 0.2])] {
            (parts.x[i], parts.y[i], parts.z[i]) =
                (parts.x[i] + 0.0005, parts.y[i] + 0.0005, 0.0028);
            (parts.vx[i], parts.vy[i], parts.vz[i]) = (v[0], v[1], v[2]);
        }
        parts.vz[rest] = -0.2;
        let ids = [parts.id[down], parts.id[up], parts.id[rest]];
        let kernel = crate::kernel::make(case.simulation.kernel, case.simulation.h(), 3);
        let mut cells = CellList::new(&case.domain, 3, kernel.support());
        cells.sort(&mut parts);
        let find = |parts: &Particles, id| (0..parts.len()).find(|&i| parts.id[i] == id).unwrap();
        let [a, b, c] = ids.map(|id| find(&parts, id));
        // The nearest wall particle of the first is farther than the half spacing the old
        // guard stopped at.
        let nearest = (0..parts.len())
            .filter(|&j| parts.phase[j] == 1)
            .map(|j| {
                let d = [
                    parts.x[a] - parts.x[j],
                    parts.y[a] - parts.y[j],
                    parts.z[a] - parts.z[j],
                ];
                dot(d, d).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(nearest > 0.00075, "{nearest}");
        let mut state = WallState::default();
        let stopped =
            with_kernel!(&kernel, k => fluid.guard_walls(&mut parts, &cells, k, &mut state));
        assert_eq!(stopped, 1);
        assert!((parts.vx[a] - 0.1).abs() < 1e-12, "{}", parts.vx[a]);
        assert!((parts.vy[a] - 0.05).abs() < 1e-12, "{}", parts.vy[a]);
        assert!(parts.vz[a].abs() < 1e-12, "{}", parts.vz[a]);
        assert_eq!([parts.vx[b], parts.vy[b], parts.vz[b]], [0.1, 0.0, 0.2]);
        assert_eq!([parts.vx[c], parts.vy[c], parts.vz[c]], [0.0, 0.0, -0.2]);
    }

    /// A 3D column of water on a tank floor (spacing `dx`, the floor from `-wall` down to
    /// its face), stirred and compressed unevenly, with gravity, sorted into tracked cells.
    fn stirred_column(
        dx: f64,
        wall: f64,
    ) -> (Fluid, Particles, crate::kernel::AnyKernel, CellList) {
        let src = format!(
            "[simulation]\ndimension = 3\ndx = {dx}\nend_time = 1.0\nfluid_dynamics = true\n\
             sound_speed = 20.0\ngravity = [0.0, -3.0, -9.81]\ndensity_diffusion = 0.1\n\
             artificial_viscosity = 0.1\n\
             kernel = \"cubic_spline\"\nh_factor = 1.7320508075688772\n\
             [domain]\nlo = [-{wall}, -{wall}, -{wall}]\nhi = [0.1, 0.1, 0.1]\n\
             [[phase]]\nname = \"water\"\ntype = \"FLUID\"\nrho_0 = 1000.0\ntemp_0 = 300.0\nheat_cap = 4180.0\nheat_cond = 0.6\ndyn_visc = 0.001\n\
             [[phase]]\nname = \"tank\"\ntype = \"WALL\"\nrho_0 = 7850.0\ntemp_0 = 300.0\nheat_cap = 470.0\nheat_cond = 45.0\n\
             [[region]]\nphase = \"water\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [0.08, 0.08, 0.06]\n\
             [[region]]\nphase = \"tank\"\nshape = \"box\"\nlo = [-{wall}, -{wall}, -{wall}]\nhi = [0.1, 0.1, 0.0]\n"
        );
        let case = Case::from_toml(&src, "case.toml", Path::new(".")).unwrap();
        let fluid = Fluid::new(&case).unwrap();
        let mut parts = crate::geometry::generate(&case).unwrap();
        for i in 0..parts.len() {
            let s = (i as f64 * 0.618).fract();
            if fluid.is_fluid(parts.phase[i]) {
                parts.vx[i] = s - 0.5;
                parts.vy[i] = 0.3 * (i as f64 * 0.37).sin();
                parts.vz[i] = -0.2 * s;
                parts.rho[i] *= 1.0 + 0.01 * (i as f64 * 0.11).cos();
            }
        }
        let kernel = crate::kernel::make(case.simulation.kernel, case.simulation.h(), 3);
        let mut cells = CellList::new(&case.domain, 3, kernel.support());
        cells.track_motion(true);
        cells.sort(&mut parts);
        (fluid, parts, kernel, cells)
    }

    #[test]
    fn continuity_wall_states_and_forces_over_runs_match_the_pair_by_pair_sums() {
        // A 3D column of fluid beside a wall, stirred and compressed unevenly, with gravity:
        // the vectorised pass (each pair once) and the pair loop agree to round-off.
        let (fluid, parts, kernel, cells) = stirred_column(0.01, 0.03);
        assert!(cells.runs_exact() && fluid.series_covers_support(cells.radius()));
        // Each pair once (`continuity_both`, `rates_both`) against pair by pair.
        assert!(cells.forward_blocks().is_some() && fluid.one_fluid().is_some());
        let mut volume = Vec::new();
        let mut rates = FluidRates::default();
        let mut is_fluid = Vec::new();
        fluid.continuity(
            &parts,
            &cells,
            &kernel,
            &mut volume,
            &mut is_fluid,
            &mut rates,
        );
        let mut pairs = vec![0.0; parts.len()];
        fluid.continuity_pairs(&parts, &cells, &kernel, &volume, &mut pairs);
        let scale = pairs.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let worst = rates
            .drho
            .iter()
            .zip(&pairs)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "largest |drho| {scale:.3e}, runs against pairs {:.1e} of it",
            worst / scale
        );
        assert!(scale > 1.0 && worst <= 1e-12 * scale);

        let norm = |a: &[f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        // The wall states the same way, extrapolated from the stirred fluid.
        let mut wall = WallState::default();
        let still = WallMotion::default();
        fluid.wall_state(&parts, &cells, &kernel, &still, &mut wall);
        let mut by_pairs = WallState::default();
        fluid.wall_state_by(&parts, &cells, &kernel, &still, &mut by_pairs, false);
        let walls: Vec<usize> = (0..parts.len())
            .filter(|&i| !fluid.is_fluid(parts.phase[i]) && wall.pressure[i] > 0.0)
            .collect();
        let p_scale = walls.iter().fold(0.0f64, |m, &i| m.max(wall.pressure[i]));
        let v_scale = walls
            .iter()
            .fold(0.0f64, |m, &i| m.max(norm(&wall.velocity[i])));
        let (mut dp, mut dv) = (0.0f64, 0.0f64);
        for &i in &walls {
            dp = dp.max((wall.pressure[i] - by_pairs.pressure[i]).abs());
            let d = std::array::from_fn(|a| wall.velocity[i][a] - by_pairs.velocity[i][a]);
            dv = dv.max(norm(&d));
        }
        println!(
            "{} wet walls: largest p {p_scale:.3e} Pa, runs against pairs {:.1e} of it; \
             velocity {:.1e} of {v_scale:.3e} m/s",
            walls.len(),
            dp / p_scale,
            dv / v_scale
        );
        assert!(walls.len() > 100 && p_scale > 10.0 && v_scale > 0.1);
        assert!(dp <= 1e-12 * p_scale && dv <= 1e-12 * v_scale);

        // The force pass the same way.
        fluid.rates(&parts, &cells, &kernel, &wall, &mut rates);
        let mut pairs = vec![[0.0; 3]; parts.len()];
        fluid.rates_pairs(&parts, &cells, &kernel, &wall, &mut pairs);
        let scale = pairs.iter().map(norm).fold(0.0f64, f64::max);
        let worst = rates.accel.iter().zip(&pairs).fold(0.0f64, |m, (a, b)| {
            m.max(norm(&[a[0] - b[0], a[1] - b[1], a[2] - b[2]]))
        });
        println!(
            "largest |a| {scale:.3e}, runs against pairs {:.1e} of it",
            worst / scale
        );
        assert!(scale > 1.0 && worst <= 1e-12 * scale);
    }

    #[test]
    fn each_pair_once_gives_the_same_bits_whatever_the_thread_count() {
        // Enough particles for the blocks to run in parallel (more than a chunk), stirred, a
        // wall beside the fluid: density rates and accelerations on 1, 2 and 3 threads.
        let (fluid, parts, kernel, cells) = stirred_column(0.004, 0.015);
        assert!(parts.len() > 2 * crate::parallel::CHUNK, "{}", parts.len());
        let blocks = cells.forward_blocks().expect("no periodic axis");
        assert!(blocks.iter().filter(|c| c.len() > 1).count() > 3);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let (mut volume, mut is_fluid) = (Vec::new(), Vec::new());
                    let mut rates = FluidRates::default();
                    fluid.continuity(
                        &parts,
                        &cells,
                        &kernel,
                        &mut volume,
                        &mut is_fluid,
                        &mut rates,
                    );
                    let mut wall = WallState::default();
                    fluid.wall_state(&parts, &cells, &kernel, &WallMotion::default(), &mut wall);
                    let drho = rates.drho.clone();
                    fluid.rates(&parts, &cells, &kernel, &wall, &mut rates);
                    (drho, rates.accel)
                })
        };
        let (drho, accel) = run(1);
        assert!(drho.iter().any(|d| d.abs() > 1.0));
        for threads in [2, 3] {
            let (d, a) = run(threads);
            assert!(
                d.iter().zip(&drho).all(|(x, y)| x.to_bits() == y.to_bits()),
                "density rates on {threads} threads"
            );
            assert!(
                a.iter()
                    .zip(&accel)
                    .all(|(x, y)| (0..3).all(|k| x[k].to_bits() == y[k].to_bits())),
                "accelerations on {threads} threads"
            );
        }
    }

    #[test]
    fn without_tension_the_density_step_floors_at_rho_0_and_a_kick_moves_velocities_only() {
        let case = |tension: bool| {
            let src = format!(
                "[simulation]\ndimension = 2\ndx = 0.01\nend_time = 1.0\nfluid_dynamics = true\n\
                 sound_speed = 10.0\nnegative_pressure = {tension}\n\
                 [domain]\nlo = [0.0, 0.0]\nhi = [0.1, 0.1]\n\
                 [[phase]]\nname = \"oil\"\ntype = \"FLUID\"\nrho_0 = 850.0\ntemp_0 = 300.0\nheat_cap = 2000.0\nheat_cond = 0.13\n\
                 [[region]]\nphase = \"oil\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [0.02, 0.02]\n"
            );
            Case::from_toml(&src, "case.toml", Path::new(".")).unwrap()
        };
        for tension in [true, false] {
            let c = case(tension);
            let fluid = Fluid::new(&c).unwrap();
            let mut parts = crate::geometry::generate(&c).unwrap();
            let n = parts.len();
            let rates = FluidRates {
                accel: vec![[1.0, 0.0, 0.0]; n],
                drho: (0..n)
                    .map(|i| if i % 2 == 0 { -100.0 } else { 100.0 })
                    .collect(),
            };
            fluid.kick(&mut parts, &rates, 0.5);
            assert!(
                parts.rho.iter().all(|&r| r == 850.0),
                "a kick leaves densities"
            );
            fluid.advance_density(&mut parts, &rates, 0.5);
            for i in 0..n {
                let expect = if i % 2 == 1 {
                    900.0
                } else if tension {
                    800.0
                } else {
                    850.0
                };
                assert_eq!(parts.rho[i], expect, "tension {tension}, particle {i}");
                assert_eq!(parts.vx[i], 0.5);
            }
        }
    }

    #[test]
    fn hydrostatic_series_matches_the_power() {
        for x in [-9.9e-4, -1e-5, 0.0, 3e-7, 5e-4, 9.99e-4, 2e-3, -0.5] {
            // The power is itself off by the rounding of `1 + x` (1.1e-16), hence the floor.
            let exact = (1.0f64 + x).powf(1.0 / 7.0) - 1.0;
            let got = hydrostatic_ratio(x);
            // And both signs from one evaluation, as the pair terms take them.
            // Against expm1(ln_1p(x) / 7), accurate to the last bits of the result itself.
            let (plus, minus) = hydrostatic_series_pm(x);
            let root = |x: f64| (x.ln_1p() / 7.0).exp_m1();
            if x.abs() < SERIES_LIMIT {
                assert!((plus - root(x)).abs() <= 1e-13 * root(x).abs(), "{x}");
                assert!((minus - root(-x)).abs() <= 1e-13 * root(-x).abs(), "{x}");
            }
            assert!(
                (got - exact).abs() <= 1e-12 * exact.abs() + 1e-16,
                "{x}: {got} vs {exact}"
            );
        }
    }
}
