//! Serde mirror of the TOML case file. Unknown keys are rejected by serde (with line and
//! column); values that need checking keep their span for located errors.

use serde::Deserialize;
use toml::Spanned;

use super::{Field, KernelKind, PhaseKind};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    pub simulation: SimulationFile,
    #[serde(default)]
    pub output: Option<OutputFile>,
    pub domain: DomainFile,
    #[serde(default, rename = "phase")]
    pub phases: Vec<Spanned<PhaseFile>>,
    #[serde(default, rename = "region")]
    pub regions: Vec<Spanned<RegionFile>>,
    #[serde(default)]
    pub limits: Option<LimitsFile>,
    #[serde(default, rename = "surface_output")]
    pub surface_outputs: Vec<Spanned<SurfaceOutputFile>>,
    #[serde(default, rename = "temperature_region")]
    pub temperature_regions: Vec<Spanned<TemperatureRegionFile>>,
    #[serde(default, rename = "inlet")]
    pub inlets: Vec<Spanned<InletFile>>,
    #[serde(default, rename = "outlet")]
    pub outlets: Vec<Spanned<OutletFile>>,
}

/// `[[inlet]]`: a planar patch through which a fluid enters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InletFile {
    pub name: Spanned<String>,
    pub phase: Spanned<String>,
    pub center: Spanned<Vec<f64>>,
    pub normal: Spanned<Vec<f64>>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    #[serde(default)]
    pub width: Option<Spanned<f64>>,
    #[serde(default)]
    pub height: Option<Spanned<f64>>,
    #[serde(default)]
    pub width_axis: Option<Spanned<Vec<f64>>>,
    pub mass_flow: Spanned<f64>,
    pub temperature: Spanned<f64>,
    #[serde(default)]
    pub layers: Option<Spanned<i64>>,
}

/// `[[outlet]]`: a box where fluid leaves the simulation.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutletFile {
    pub name: Spanned<String>,
    pub lo: Spanned<Vec<f64>>,
    pub hi: Spanned<Vec<f64>>,
}

/// `[[temperature_region]]`: a box or cylinder where a fluid is held at a temperature.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureRegionFile {
    pub name: Spanned<String>,
    pub phase: Spanned<String>,
    pub shape: Spanned<ShapeKind>,
    #[serde(default)]
    pub lo: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub hi: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub center: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    #[serde(default)]
    pub axis: Option<Spanned<AxisName>>,
    #[serde(default)]
    pub length: Option<Spanned<f64>>,
    pub temperature: Spanned<f64>,
}

/// `[[surface_output]]`: a heat-transfer map of a wall on an STL surface.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceOutputFile {
    pub phase: Spanned<String>,
    #[serde(default)]
    pub file: Option<Spanned<String>>,
    #[serde(default)]
    pub units: Option<Spanned<UnitsFile>>,
    #[serde(default)]
    pub translate: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub rotate: Option<Spanned<RotateFile>>,
    #[serde(default)]
    pub name: Option<Spanned<String>>,
    pub interval: Spanned<f64>,
    #[serde(default)]
    pub average: Option<Spanned<Vec<f64>>>,
}

/// `[limits]`: resource budgets (crate::limits), each optional.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsFile {
    #[serde(default)]
    pub max_particles: Option<Spanned<i64>>,
    #[serde(default)]
    pub max_bytes: Option<Spanned<i64>>,
    #[serde(default)]
    pub max_substeps: Option<Spanned<i64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationFile {
    pub dimension: Spanned<i64>,
    pub dx: Spanned<f64>,
    pub end_time: Spanned<f64>,
    #[serde(default)]
    pub start_time: Option<Spanned<f64>>,
    #[serde(default)]
    pub energy_transport: bool,
    #[serde(default)]
    pub kernel: KernelKind,
    #[serde(default)]
    pub h_factor: Option<Spanned<f64>>,
    #[serde(default)]
    pub dt_factor: Option<Spanned<f64>>,
    #[serde(default)]
    pub eta_factor: Option<Spanned<f64>>,
    #[serde(default)]
    pub laplacian_correction: Option<bool>,
    #[serde(default)]
    pub fluid_dynamics: Option<bool>,
    #[serde(default)]
    pub gravity: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub sound_speed: Option<Spanned<f64>>,
    #[serde(default)]
    pub ref_velocity: Option<Spanned<f64>>,
    #[serde(default)]
    pub density_diffusion: Option<Spanned<f64>>,
    #[serde(default)]
    pub artificial_viscosity: Option<Spanned<f64>>,
    #[serde(default)]
    pub particle_shifting: Option<Spanned<f64>>,
    #[serde(default)]
    pub negative_pressure: Option<Spanned<bool>>,
    #[serde(default)]
    pub energy_every: Option<Spanned<EnergyEveryFile>>,
    #[serde(default)]
    pub thermal_acceleration: Option<Spanned<f64>>,
    #[serde(default)]
    pub enthalpy_reference: Option<Spanned<f64>>,
}

/// `energy_every = 10` or `energy_every = "auto"`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum EnergyEveryFile {
    Steps(i64),
    Word(String),
    /// Any other number, refused with a message that says so.
    Other(f64),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputFile {
    #[serde(default)]
    pub directory: Option<String>,
    #[serde(default)]
    pub fields: Option<Spanned<Vec<Field>>>,
    #[serde(default)]
    pub vtk_interval: Option<Spanned<f64>>,
    #[serde(default)]
    pub monitor_interval: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainFile {
    pub lo: Spanned<Vec<f64>>,
    pub hi: Spanned<Vec<f64>>,
    #[serde(default)]
    pub periodic: Option<Spanned<Vec<bool>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseFile {
    pub name: Spanned<String>,
    #[serde(rename = "type")]
    pub kind: PhaseKind,
    pub rho_0: Spanned<f64>,
    pub temp_0: Spanned<f64>,
    pub heat_cap: Spanned<f64>,
    pub heat_cond: Spanned<f64>,
    #[serde(default)]
    pub evolve_temp: Option<Spanned<bool>>,
    #[serde(default)]
    pub dyn_visc: Option<Spanned<ViscosityFile>>,
    #[serde(default)]
    pub motion: Option<Spanned<MotionFile>>,
    #[serde(default)]
    pub robin: Option<Spanned<bool>>,
}

/// `motion = { translation = { velocity = [..] } }`,
/// `motion = { rotation = { center = [..], rpm = .., axis = "z" } }` or
/// `motion = { table = { center = [..], axis = "z", rows = [[t, dx, dy, angle], ..] } }`
/// (or `file = "poses.csv"` instead of `rows`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum MotionFile {
    Translation {
        velocity: Vec<f64>,
    },
    Rotation {
        center: Vec<f64>,
        rpm: f64,
        #[serde(default)]
        axis: Option<AxisName>,
        /// Largest change of the FMI input `P.rpm` from one communication step to the next.
        #[serde(default)]
        max_rpm_step: Option<f64>,
    },
    Table {
        #[serde(default)]
        center: Option<Vec<f64>>,
        #[serde(default)]
        axis: Option<AxisName>,
        #[serde(default)]
        rows: Option<Vec<Vec<f64>>>,
        #[serde(default)]
        file: Option<Spanned<String>>,
    },
}

/// `dyn_visc = 0.05`, `dyn_visc = { polynomial = [a0, a1, a2] }` or
/// `dyn_visc = { sutherland = { mu_ref = .., t_ref = .., s = .. } }`.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum ViscosityFile {
    Constant(f64),
    Law(ViscosityLawFile),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscosityLawFile {
    #[serde(default)]
    pub polynomial: Option<Vec<f64>>,
    #[serde(default)]
    pub sutherland: Option<SutherlandFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SutherlandFile {
    pub mu_ref: f64,
    pub t_ref: f64,
    pub s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    Box,
    Cylinder,
    Sphere,
    Csv,
    Stl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisName {
    X,
    Y,
    Z,
}

/// One table for every shape; which keys a shape takes is checked in `validate`, so that a
/// key that belongs to another shape gets an error that says so.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionFile {
    #[serde(default)]
    pub phase: Option<Spanned<String>>,
    pub shape: ShapeKind,
    #[serde(default)]
    pub lo: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub hi: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub center: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    #[serde(default)]
    pub axis: Option<Spanned<AxisName>>,
    #[serde(default)]
    pub length: Option<Spanned<f64>>,
    #[serde(default)]
    pub file: Option<Spanned<String>>,
    #[serde(default)]
    pub shell: Option<Spanned<i64>>,
    #[serde(default)]
    pub temp_init: Option<Spanned<String>>,
    /// STL regions: units and placement (`translate`, then `rotate`), and how the surface is
    /// filled.
    #[serde(default)]
    pub units: Option<Spanned<UnitsFile>>,
    #[serde(default)]
    pub translate: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    pub rotate: Option<Spanned<RotateFile>>,
    #[serde(default)]
    pub fill: Option<Spanned<FillKind>>,
    #[serde(default)]
    pub layers: Option<Spanned<i64>>,
    #[serde(default)]
    pub side: Option<Spanned<SideKind>>,
}

/// `"m"`, `"mm"`, or metres per file unit.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum UnitsFile {
    Name(String),
    Factor(f64),
}

/// `{ axis = [x, y, z], degrees = a }` or `{ matrix = [[..], [..], [..]] }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotateFile {
    #[serde(default)]
    pub axis: Option<Vec<f64>>,
    #[serde(default)]
    pub degrees: Option<f64>,
    #[serde(default)]
    pub matrix: Option<Vec<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FillKind {
    Solid,
    Shell,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SideKind {
    Inside,
    Outside,
}
