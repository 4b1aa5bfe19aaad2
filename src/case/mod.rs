//! The case file: what a user writes (TOML), checked once when it is loaded and turned into
//! plain validated types that the rest of the crate trusts.
//!
//! `file` holds the serde types that mirror the TOML (with spans, for error locations);
//! `validate` turns them into [`Case`]. Key names follow nanoFluidX where it has one
//! (`temp_0`, `heat_cap`, `heat_cond`, `evolve_temp`, `rho_0`, `energy_transport`).

mod error;
mod expr;
mod file;
mod validate;

use std::path::{Path, PathBuf};

pub use error::{CaseError, Location};
pub use expr::Expr;

/// Phase types, spelled as in nanoFluidX.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
pub enum PhaseKind {
    #[serde(rename = "FLUID")]
    Fluid,
    #[serde(rename = "WALL")]
    Wall,
    #[serde(rename = "MOVINGWALL")]
    MovingWall,
}

impl PhaseKind {
    pub fn is_wall(self) -> bool {
        matches!(self, PhaseKind::Wall | PhaseKind::MovingWall)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            PhaseKind::Fluid => "FLUID",
            PhaseKind::Wall => "WALL",
            PhaseKind::MovingWall => "MOVINGWALL",
        }
    }
}

/// Smoothing kernels on offer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    #[default]
    WendlandC2,
    CubicSpline,
}

/// Particle fields that can be written to VTK files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    /// Temperature [K].
    Temperature,
    /// Rate of temperature change dT/dt [K/s] (the seed calls it "flux").
    TemperatureRate,
    /// Density [kg/m³].
    Density,
    /// Mass [kg].
    Mass,
    /// Thermal conductivity [W/m/K].
    HeatCond,
    /// Specific heat capacity [J/kg/K].
    HeatCap,
}

impl Field {
    pub fn name(self) -> &'static str {
        match self {
            Field::Temperature => "temperature",
            Field::TemperatureRate => "temperature_rate",
            Field::Density => "density",
            Field::Mass => "mass",
            Field::HeatCond => "heat_cond",
            Field::HeatCap => "heat_cap",
        }
    }

    /// Fields that exist only when the energy equation is solved.
    pub fn is_thermal(self) -> bool {
        matches!(self, Field::Temperature | Field::TemperatureRate)
    }
}

/// Simulation parameters, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    pub dimension: usize,
    /// Particle spacing [m].
    pub dx: f64,
    pub start_time: f64,
    pub end_time: f64,
    pub energy_transport: bool,
    pub kernel: KernelKind,
    /// Smoothing length over particle spacing, `h = h_factor * dx`.
    pub h_factor: f64,
    /// Time step as a fraction of `min(rho cp h^2 / k)`.
    pub dt_factor: f64,
    /// `eta = eta_factor * h` regularises the pair term at small separations.
    pub eta_factor: f64,
    /// Rescale the conduction operator so it is exact for quadratic fields on the initial lattice.
    pub laplacian_correction: bool,
    /// Weakly-compressible fluid dynamics; `None` keeps the fluid at rest (conduction only).
    pub fluid: Option<FluidParams>,
}

/// Parameters of the weakly-compressible fluid (physics.md §4).
#[derive(Debug, Clone, PartialEq)]
pub struct FluidParams {
    /// Body force per unit mass [m/s^2].
    pub gravity: [f64; 3],
    /// Speed of sound c0 [m/s] of the Tait equation of state.
    pub sound_speed: f64,
    /// delta of the density diffusion term (delta-SPH).
    pub density_diffusion: f64,
}

impl Simulation {
    pub fn h(&self) -> f64 {
        self.h_factor * self.dx
    }
}

/// Output parameters, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    pub directory: PathBuf,
    pub fields: Vec<Field>,
    /// Interval between VTK files [s]; `None`: only the initial and the final state.
    pub vtk_interval: Option<f64>,
    /// Interval between rows of the monitor CSV [s].
    pub monitor_interval: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Domain {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub periodic: [bool; 3],
}

impl Domain {
    pub fn length(&self, axis: usize) -> f64 {
        self.hi[axis] - self.lo[axis]
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    pub name: String,
    pub kind: PhaseKind,
    /// Reference density [kg/m³].
    pub rho_0: f64,
    /// Initial temperature [K].
    pub temp_0: f64,
    /// Specific heat capacity [J/kg/K].
    pub heat_cap: f64,
    /// Thermal conductivity [W/m/K].
    pub heat_cond: f64,
    /// Whether the temperature of this phase evolves (always true for FLUID).
    pub evolve_temp: bool,
    /// Dynamic viscosity (FLUID only; zero for walls).
    pub dyn_visc: Viscosity,
}

/// Dynamic viscosity [Pa s] as a function of temperature [K].
#[derive(Debug, Clone, PartialEq)]
pub enum Viscosity {
    Constant(f64),
    /// `mu = a0 + a1 T + a2 T^2 + ...`
    Polynomial(Vec<f64>),
    /// `mu = mu_ref (T / t_ref)^(3/2) (t_ref + s) / (T + s)`
    Sutherland {
        mu_ref: f64,
        t_ref: f64,
        s: f64,
    },
}

impl Viscosity {
    /// The viscosity at `t` [K], never negative (a polynomial fitted over a range can dip
    /// below zero outside it; the case is checked at `temp_0`).
    pub fn at(&self, t: f64) -> f64 {
        let mu = match self {
            Viscosity::Constant(mu) => *mu,
            Viscosity::Polynomial(a) => a.iter().rev().fold(0.0, |acc, c| acc * t + c),
            Viscosity::Sutherland { mu_ref, t_ref, s } => {
                mu_ref * (t / t_ref).powf(1.5) * (t_ref + s) / (t + s)
            }
        };
        mu.max(0.0)
    }

    pub fn is_zero(&self) -> bool {
        matches!(self, Viscosity::Constant(mu) if *mu == 0.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X = 0,
    Y = 1,
    Z = 2,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Box {
        lo: [f64; 3],
        hi: [f64; 3],
    },
    /// A disk in 2D; in 3D a cylinder along `axis`, `length` long, centred on `center`.
    Cylinder {
        center: [f64; 3],
        radius: f64,
        axis: Axis,
        length: f64,
    },
    /// A sphere in 3D, a disk in 2D.
    Sphere {
        center: [f64; 3],
        radius: f64,
    },
    /// Particles read from a CSV file with columns `x,y[,z],phase` (and optionally `temp`).
    Csv {
        path: PathBuf,
    },
}

impl Shape {
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Csv { .. } => "csv",
        }
    }
}

#[derive(Debug, Clone)]
pub struct Region {
    /// Index into [`Case::phases`]; for CSV regions the phase column decides.
    pub phase: Option<usize>,
    pub shape: Shape,
    /// `Some(n)`: only the outer `n` particle layers of the shape (a shell).
    pub shell: Option<u32>,
    /// Initial temperature as an expression of x, y, z; `None`: the phase's `temp_0`.
    pub temp_init: Option<Expr>,
}

/// A validated case.
#[derive(Debug, Clone)]
pub struct Case {
    pub simulation: Simulation,
    pub output: Output,
    pub domain: Domain,
    pub phases: Vec<Phase>,
    pub regions: Vec<Region>,
    /// Where relative paths in the case (CSV files, output directory) are resolved from.
    pub base_dir: PathBuf,
    /// Name used in messages (the file name, or `<string>`).
    pub origin: String,
}

impl Case {
    /// Loads and validates a case file.
    pub fn load(path: &Path) -> Result<Case, CaseError> {
        let src = std::fs::read_to_string(path).map_err(|source| CaseError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_toml(&src, &path.display().to_string(), &base)
    }

    /// Parses and validates a case from TOML text; relative paths resolve against `base_dir`.
    pub fn from_toml(src: &str, origin: &str, base_dir: &Path) -> Result<Case, CaseError> {
        let raw: file::CaseFile = toml::from_str(src).map_err(|e| CaseError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        validate::validate(raw, src, origin, base_dir)
    }

    pub fn phase_index(&self, name: &str) -> Option<usize> {
        self.phases.iter().position(|p| p.name == name)
    }

    /// Output directory resolved against the case's directory.
    pub fn output_dir(&self) -> PathBuf {
        self.base_dir.join(&self.output.directory)
    }
}
