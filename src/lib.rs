//! sph-thermal: an SPH heat-transfer solver (Cleary–Monaghan energy equation with the harmonic
//! mean of conductivities), built to be stepped by system simulators as an FMI 2.0 FMU.
//!
//! Layers, from what a user writes to what they read back:
//! [`case`] (TOML, validated) -> [`geometry`] (particles) -> [`solver`] (the step loop over
//! [`physics`] terms, with [`neighbours`] and [`kernel`]) -> [`monitors`] and [`output`].

pub mod analytic;
pub mod capi;
pub mod case;
pub mod fmi2;
pub mod geometry;
pub mod kernel;
pub mod limits;
pub mod monitors;
pub mod neighbours;
pub mod output;
pub mod parallel;
pub mod particles;
pub mod physics;
pub mod run;
pub mod solver;
pub mod surface_map;
pub mod threads;

pub use case::{Case, CaseError};

/// `x` rounded to 12 significant digits, for messages: a time summed from steps
/// (0.2672000000000001) or a product like 1.5 * 0.003 prints as 0.2672 or 0.0045.
pub fn significant(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// A number for messages: plain where that is short (`0.0045`, `350`), in exponent form where
/// plain would run to dozens of digits (`1e308`, not 309 of them; `5e-324`), to 12
/// significant digits either way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if !x.is_finite() || x == 0.0 {
            return write!(f, "{x}");
        }
        let s = significant(x);
        if (1e-4..1e15).contains(&s.abs()) {
            write!(f, "{s}")
        } else {
            write!(f, "{s:e}")
        }
    }
}

pub use monitors::Monitors;
pub use solver::{Solver, SolverError};
