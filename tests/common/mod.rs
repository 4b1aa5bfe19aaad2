//! Case builders and closed-form solutions shared by the validation tests.
#![allow(dead_code)]

use std::path::Path;

pub mod fmi;
pub mod meshes;
pub mod walls;

use sph_thermal::{Case, Solver};

pub fn case(toml: &str) -> Case {
    Case::from_toml(toml, "<test>", Path::new(".")).unwrap_or_else(|e| panic!("{e}\n{toml}"))
}

pub fn solver(toml: &str) -> Solver {
    Solver::new(case(toml)).unwrap_or_else(|e| panic!("{e}"))
}

/// A material block for a `[[phase]]` table.
pub fn phase(name: &str, kind: &str, rho: f64, cp: f64, k: f64, t0: f64, extra: &str) -> String {
    format!(
        "[[phase]]\nname = \"{name}\"\ntype = \"{kind}\"\nrho_0 = {rho:?}\nheat_cap = {cp:?}\nheat_cond = {k:?}\ntemp_0 = {t0:?}\n{extra}\n"
    )
}

pub fn region_box(phase: &str, lo: &[f64], hi: &[f64]) -> String {
    format!("[[region]]\nphase = \"{phase}\"\nshape = \"box\"\nlo = {lo:?}\nhi = {hi:?}\n")
}

#[allow(unused_imports)]
pub use sph_thermal::analytic::{slab as slab_exact, square_theta};

/// Slab case: fluid on 0..L along x, fixed walls of `layers` particles at T1 (left) and
/// T2 (right), transverse axes periodic and `width_cells` particles wide.
pub struct Slab {
    pub dim: usize,
    pub nx: usize,
    pub l: f64,
    pub t0: f64,
    pub t1: f64,
    pub t2: f64,
    pub rho: f64,
    pub cp: f64,
    pub k: f64,
    pub end_time: f64,
    pub extra_sim: String,
}

impl Default for Slab {
    fn default() -> Self {
        Slab {
            dim: 2,
            nx: 50,
            l: 1.0,
            t0: 300.0,
            t1: 400.0,
            t2: 300.0,
            rho: 1000.0,
            cp: 1000.0,
            k: 1000.0, // alpha = 1e-3 m^2/s
            end_time: 100.0,
            extra_sim: String::new(),
        }
    }
}

impl Slab {
    pub fn alpha(&self) -> f64 {
        self.k / (self.rho * self.cp)
    }

    pub fn dx(&self) -> f64 {
        self.l / self.nx as f64
    }

    pub fn toml(&self) -> String {
        let dx = self.dx();
        let layers = 4.0; // > support 2h = 3 dx at the default h = 1.5 dx
        let w = 8.0 * dx;
        let wall = layers * dx;
        let (lo, hi, periodic, box_lo, box_hi): (Vec<f64>, Vec<f64>, &str, Vec<f64>, Vec<f64>) =
            if self.dim == 2 {
                (
                    vec![-wall, 0.0],
                    vec![self.l + wall, w],
                    "[false, true]",
                    vec![0.0, 0.0],
                    vec![self.l, w],
                )
            } else {
                (
                    vec![-wall, 0.0, 0.0],
                    vec![self.l + wall, w, w],
                    "[false, true, true]",
                    vec![0.0, 0.0, 0.0],
                    vec![self.l, w, w],
                )
            };
        let mut left_hi = hi.clone();
        left_hi[0] = 0.0;
        let mut right_lo = lo.clone();
        right_lo[0] = self.l;
        format!(
            "[simulation]\ndimension = {}\ndx = {dx:?}\nend_time = {:?}\nenergy_transport = true\n{}\n\
             [domain]\nlo = {lo:?}\nhi = {hi:?}\nperiodic = {periodic}\n\n{}{}{}{}{}{}",
            self.dim,
            self.end_time,
            self.extra_sim,
            phase("fluid", "FLUID", self.rho, self.cp, self.k, self.t0, ""),
            // An ideal isothermal wall: the harmonic mean puts half a spacing of wall material
            // in series with the fluid, negligible when the wall conducts 1000x better.
            phase("hot", "WALL", 8000.0, 500.0, 1000.0 * self.k, self.t1, ""),
            phase("cold", "WALL", 8000.0, 500.0, 1000.0 * self.k, self.t2, ""),
            region_box("fluid", &box_lo, &box_hi),
            region_box("hot", &lo, &left_hi),
            region_box("cold", &right_lo, &hi),
        )
    }

    /// Largest |T_sph - T_exact| over fluid particles at the solver's current time.
    pub fn max_error(&self, s: &Solver) -> f64 {
        let p = s.particles();
        let fluid = s.case().phase_index("fluid").unwrap() as u16;
        (0..p.len())
            .filter(|&i| p.phase[i] == fluid)
            .map(|i| {
                let e = slab_exact(
                    p.x[i],
                    s.time(),
                    self.l,
                    self.alpha(),
                    self.t0,
                    self.t1,
                    self.t2,
                );
                (p.temp[i] - e).abs()
            })
            .fold(0.0, f64::max)
    }
}

/// Observed order of convergence from errors at spacings in ratio `ratio`.
pub fn order(e_coarse: f64, e_fine: f64, ratio: f64) -> f64 {
    (e_coarse / e_fine).ln() / ratio.ln()
}
