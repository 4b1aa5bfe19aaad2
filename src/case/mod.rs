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
    /// Velocity [m/s] (a vector; fluid dynamics only).
    Velocity,
    /// Pressure [Pa] (fluid dynamics only; extrapolated at walls).
    Pressure,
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
            Field::Velocity => "velocity",
            Field::Pressure => "pressure",
        }
    }

    /// Fields that exist only when the energy equation is solved.
    pub fn is_thermal(self) -> bool {
        matches!(self, Field::Temperature | Field::TemperatureRate)
    }

    /// Fields that exist only when the fluid moves.
    pub fn is_dynamic(self) -> bool {
        matches!(self, Field::Velocity | Field::Pressure)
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
    /// Temperature at which enthalpy flows through inlets and outlets and the stored energy
    /// count zero [K] (default 0 K: stored energy is sum m cp T).
    pub enthalpy_reference: f64,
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
    /// alpha of Monaghan's artificial viscosity (0: off).
    pub artificial_viscosity: f64,
    /// A of the particle shifting `dr = -A h |v| dt grad C` (0: off).
    pub particle_shifting: f64,
    /// Whether the fluid may go into tension (false: free-surface flows, density floored at
    /// rho_0 so pressure stays >= 0).
    pub negative_pressure: bool,
    /// Fluid steps per step of the energy equation (1: every step). The energy equation's own
    /// bound is far longer than the acoustic step; a run lands every communication or output
    /// time with both up to date.
    pub energy_every: u32,
    /// `energy_every = "auto"`: the energy equation advances once the fastest fluid particle
    /// has moved [`AUTO_ENERGY_TRAVEL`] spacings since its last step (at most every
    /// `energy_every` = 1000 fluid steps, and within the energy equation's own bound).
    pub energy_auto: bool,
    /// Thermal acceleration `S` (physics.md §7; 1: off): per physical step `h` the flow
    /// advances `h / S` of its own time, evolving walls carry `cp / S`, and the fluid's bulk
    /// energy is put back on its physical path. Time, rates and energies stay physical.
    pub thermal_acceleration: f64,
}

/// How far (in spacings) the fastest fluid particle may move between two steps of the energy
/// equation with `energy_every = "auto"`: the pair terms of the exchange are evaluated on
/// positions that lag by at most this much.
pub const AUTO_ENERGY_TRAVEL: f64 = 0.1;

impl Simulation {
    pub fn h(&self) -> f64 {
        self.h_factor * self.dx
    }

    /// `eta^2` of the pair terms' `|r|^2 + eta^2`, with `eta = eta_factor h`.
    pub fn eta2(&self) -> f64 {
        (self.eta_factor * self.h()).powi(2)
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

    /// `x` on `axis` brought back into the domain when the axis is periodic.
    pub fn wrap(&self, axis: usize, x: f64) -> f64 {
        if self.periodic[axis] {
            self.lo[axis] + (x - self.lo[axis]).rem_euclid(self.length(axis))
        } else {
            x
        }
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
    /// Rigid motion of a MOVINGWALL phase (`None`: at rest).
    pub motion: Option<Motion>,
    /// An evolving wall that exchanges `G_ext (T_ext - T_surface)` with the outside through
    /// its outer surface (a Robin interface, set from outside: FMI inputs `P.T_ext`, `P.G_ext`).
    pub robin: bool,
}

/// Default bound on the change of a rotation's speed input in one communication step [rpm].
pub const DEFAULT_MAX_RPM_STEP: f64 = 1e4;

/// Rigid motion of a MOVINGWALL phase. The region geometry is the body's reference pose;
/// every motion is a function of the simulation time.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Constant velocity [m/s], in the reference pose at `start` [s].
    Translation { velocity: [f64; 3], start: f64 },
    /// Rotation about `axis` through `center` at `omega` [rad/s] (counter-clockwise seen from
    /// the axis' positive end; in 2D about z), in the reference pose at `start` [s].
    Rotation {
        center: [f64; 3],
        omega: f64,
        axis: Axis,
        start: f64,
        /// Largest change of its speed input (`P.rpm`) in one communication step [rpm].
        max_rpm_step: f64,
    },
    /// A table of poses, interpolated linearly: at `time[k]` the pivot `center` has moved by
    /// `offset[k]` [m] and the body has turned by `angle[k]` [rad] about `axis` through the
    /// moved pivot. Before the first row and after the last the body holds that row's pose.
    Table {
        center: [f64; 3],
        axis: Axis,
        time: Vec<f64>,
        offset: Vec<[f64; 3]>,
        angle: Vec<f64>,
    },
}

/// The pose and rates of a rigid motion at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidPose {
    /// Pivot in the reference pose.
    pub pivot: [f64; 3],
    /// Where the pivot is now.
    pub moved_pivot: [f64; 3],
    /// Angle turned about `axis` [rad].
    pub angle: f64,
    /// Velocity of the pivot [m/s].
    pub velocity: [f64; 3],
    /// Angular speed about `axis` [rad/s].
    pub omega: f64,
    /// Angular acceleration about `axis` [rad/s^2] (while a speed input ramps).
    pub alpha: f64,
    pub axis: Axis,
}

impl RigidPose {
    /// Where the point that was at `x0` in the reference pose is now.
    pub fn place(&self, x0: [f64; 3]) -> [f64; 3] {
        let (a, b) = self.axis.plane();
        let (s, c) = self.angle.sin_cos();
        let mut x = [0.0; 3];
        for k in 0..3 {
            x[k] = self.moved_pivot[k] + x0[k] - self.pivot[k];
        }
        let (u, v) = (x0[a] - self.pivot[a], x0[b] - self.pivot[b]);
        x[a] = self.moved_pivot[a] + c * u - s * v;
        x[b] = self.moved_pivot[b] + s * u + c * v;
        x
    }

    /// A direction now, in the reference pose (turned back by the angle).
    pub fn unturn(&self, d: [f64; 3]) -> [f64; 3] {
        let (a, b) = self.axis.plane();
        let (s, c) = self.angle.sin_cos();
        let mut r = d;
        r[a] = c * d[a] + s * d[b];
        r[b] = -s * d[a] + c * d[b];
        r
    }

    /// Velocity and acceleration of the body's point now at `x` (centripetal, and tangential
    /// while the speed ramps).
    pub fn velocity_acceleration(&self, x: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (a, b) = self.axis.plane();
        let (u, v) = (x[a] - self.moved_pivot[a], x[b] - self.moved_pivot[b]);
        let (mut vel, mut acc) = (self.velocity, [0.0; 3]);
        let w = self.omega;
        vel[a] -= w * v;
        vel[b] += w * u;
        acc[a] = -w * w * u - self.alpha * v;
        acc[b] = -w * w * v + self.alpha * u;
        (vel, acc)
    }

    /// Angular velocity vector [rad/s].
    pub fn spin(&self) -> [f64; 3] {
        let mut s = [0.0; 3];
        s[self.axis as usize] = self.omega;
        s
    }
}

impl Motion {
    /// Pose and rates at simulation time `t`.
    pub fn pose(&self, t: f64) -> RigidPose {
        match self {
            Motion::Translation { velocity, start } => {
                let dt = t - start;
                RigidPose {
                    pivot: [0.0; 3],
                    moved_pivot: [velocity[0] * dt, velocity[1] * dt, velocity[2] * dt],
                    angle: 0.0,
                    velocity: *velocity,
                    omega: 0.0,
                    alpha: 0.0,
                    axis: Axis::Z,
                }
            }
            Motion::Rotation {
                center,
                omega,
                axis,
                start,
                ..
            } => RigidPose {
                pivot: *center,
                moved_pivot: *center,
                angle: omega * (t - start),
                velocity: [0.0; 3],
                omega: *omega,
                alpha: 0.0,
                axis: *axis,
            },
            Motion::Table {
                center,
                axis,
                time,
                offset,
                angle,
            } => {
                let at = |k: usize, vel: [f64; 3], omega: f64| RigidPose {
                    pivot: *center,
                    moved_pivot: std::array::from_fn(|a| center[a] + offset[k][a]),
                    angle: angle[k],
                    velocity: vel,
                    omega,
                    alpha: 0.0,
                    axis: *axis,
                };
                let last = time.len() - 1;
                if t < time[0] {
                    return at(0, [0.0; 3], 0.0);
                }
                if t >= time[last] {
                    return at(last, [0.0; 3], 0.0);
                }
                // Segment k holds time[k] <= t < time[k + 1]; times increase strictly.
                let k = time.partition_point(|&tk| tk <= t) - 1;
                let span = time[k + 1] - time[k];
                let s = (t - time[k]) / span;
                let vel = std::array::from_fn(|a| (offset[k + 1][a] - offset[k][a]) / span);
                let omega = (angle[k + 1] - angle[k]) / span;
                RigidPose {
                    moved_pivot: std::array::from_fn(|a| {
                        center[a] + offset[k][a] + s * (offset[k + 1][a] - offset[k][a])
                    }),
                    angle: angle[k] + s * (angle[k + 1] - angle[k]),
                    ..at(k, vel, omega)
                }
            }
        }
    }
}

impl Axis {
    /// The two axes of the plane perpendicular to this one, in right-handed order.
    pub fn plane(self) -> (usize, usize) {
        match self {
            Axis::X => (1, 2),
            Axis::Y => (2, 0),
            Axis::Z => (0, 1),
        }
    }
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
    /// The inside of a closed STL surface (3D), placed; with `outside` the region lies outside
    /// it instead (its `shell` layers around the surface).
    Stl {
        mesh: crate::geometry::stl::SharedMesh,
        outside: bool,
    },
}

impl Shape {
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Csv { .. } => "csv",
            Shape::Stl { .. } => "stl",
        }
    }
}

/// A heater or cooler in a fluid's path (nanoFluidX's temperature region): every particle of
/// `phase` inside `shape` is set to `temperature` at each energy step, and the heat that takes
/// is counted as the region's own (FMI output `R.Q`).
#[derive(Debug, Clone, PartialEq)]
pub struct TemperatureRegion {
    pub name: String,
    pub phase: usize,
    /// A box or a cylinder.
    pub shape: Shape,
    /// [K] (the FMI input `R.T` as a model runs).
    pub temperature: f64,
}

/// The patch of an inlet on its plane.
#[derive(Debug, Clone, PartialEq)]
pub enum Patch {
    /// 2D: a segment `width` long across the normal.
    Segment { width: f64 },
    /// 3D: a disk.
    Disk { radius: f64 },
    /// 3D: a rectangle, `width` along `width_axis` (a unit vector across the normal) and
    /// `height` along `normal x width_axis`.
    Rectangle {
        width: f64,
        height: f64,
        width_axis: [f64; 3],
    },
}

/// Where a fluid enters (`[[inlet]]`): particles of `phase` at `mass_flow` and `temperature`
/// (the FMI inputs `I.mdot` and `I.T` as a model runs) through a planar patch, from a buffer of
/// `layers` particle layers on the patch's lattice just upstream of its plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Inlet {
    pub name: String,
    pub phase: usize,
    /// Centre of the patch on the inlet plane [m].
    pub center: [f64; 3],
    /// Unit normal, the direction the fluid enters in.
    pub normal: [f64; 3],
    pub patch: Patch,
    /// [kg/s]
    pub mass_flow: f64,
    /// [K]
    pub temperature: f64,
    pub layers: u32,
}

impl Inlet {
    /// Two unit vectors across the normal (the second zero in 2D).
    pub fn tangents(&self, dim: usize) -> ([f64; 3], [f64; 3]) {
        let n = self.normal;
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        if dim == 2 {
            return ([-n[1], n[0], 0.0], [0.0; 3]);
        }
        let u = match &self.patch {
            Patch::Rectangle { width_axis, .. } => *width_axis,
            _ => {
                // The axis least along the normal, made square to it.
                let a = (0..3)
                    .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
                    .unwrap_or(0);
                let mut e = [0.0; 3];
                e[a] = 1.0;
                let c = cross(n, e);
                let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                [c[0] / l, c[1] / l, c[2] / l]
            }
        };
        (u, cross(n, u))
    }

    /// The lattice area of the patch [m^2; 2D: m per metre]: its slots times dx^(d-1).
    pub fn lattice_area(&self, dx: f64, dim: usize) -> f64 {
        let mut slots = 0usize;
        self.for_each_slot(dx, dim, |_| slots += 1);
        slots as f64 * dx.powi(dim as i32 - 1)
    }

    /// The speed [m/s] at which the inlet feeds `mass_flow` [kg/s] of a fluid of reference
    /// density `rho_0`: through its lattice area, along its normal.
    pub fn speed(&self, mass_flow: f64, rho_0: f64, dx: f64, dim: usize) -> f64 {
        mass_flow / (rho_0 * self.lattice_area(dx, dim))
    }

    /// The patch's lattice points on the inlet plane, `dx` apart, centred on `center`.
    pub fn slots(&self, dx: f64, dim: usize) -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        self.for_each_slot(dx, dim, |x| out.push(x));
        out
    }

    /// How many [`Self::slots`] the patch has, without collecting them.
    pub fn slot_count(&self, dx: f64, dim: usize) -> usize {
        let mut n = 0;
        self.for_each_slot(dx, dim, |_| n += 1);
        n
    }

    /// Calls `f` with each of [`Self::slots`], without collecting them (the speed is asked
    /// for every fluid step).
    fn for_each_slot(&self, dx: f64, dim: usize, mut f: impl FnMut([f64; 3])) {
        let (u, w) = self.tangents(dim);
        // `n` points `dx` apart, centred on 0.
        let at = |k: usize, n: usize| (k as f64 - 0.5 * (n as f64 - 1.0)) * dx;
        let count = |l: f64| (l / dx).round().max(0.0) as usize;
        let (na, nb, disk) = match &self.patch {
            Patch::Segment { width } => (count(*width), 1, None),
            Patch::Rectangle { width, height, .. } => (count(*width), count(*height), None),
            Patch::Disk { radius } => {
                let n = (2.0 * radius / dx).ceil() as usize + 1;
                (n, n, Some(*radius))
            }
        };
        for ka in 0..na {
            let s = at(ka, na);
            for kb in 0..nb {
                let t = at(kb, nb);
                if disk.is_some_and(|r| s * s + t * t > r * r) {
                    continue;
                }
                f([
                    self.center[0] + s * u[0] + t * w[0],
                    self.center[1] + s * u[1] + t * w[1],
                    self.center[2] + s * u[2] + t * w[2],
                ]);
            }
        }
    }
}

/// Where fluid leaves (`[[outlet]]`): fluid particles inside the box are taken out of the
/// simulation, and their mass and enthalpy counted as the outlet's.
#[derive(Debug, Clone, PartialEq)]
pub struct Outlet {
    pub name: String,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl Outlet {
    pub fn contains(&self, x: [f64; 3], dim: usize) -> bool {
        (0..dim).all(|a| x[a] >= self.lo[a] && x[a] <= self.hi[a])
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

/// A file a case refers to: the key that names it, where its string sits in the case text
/// (so a packed copy of the case can be rewritten to point elsewhere) and the resolved path.
#[derive(Debug, Clone, PartialEq)]
pub struct FileRef {
    pub key: String,
    pub span: std::ops::Range<usize>,
    pub path: PathBuf,
}

/// A validated case.
#[derive(Debug, Clone)]
pub struct Case {
    pub simulation: Simulation,
    pub output: Output,
    pub domain: Domain,
    pub phases: Vec<Phase>,
    pub regions: Vec<Region>,
    /// Resource budgets (`[limits]`, environment overrides applied).
    pub limits: crate::limits::Limits,
    /// Heat-transfer maps on STL surfaces (`[[surface_output]]`).
    pub surface_outputs: Vec<crate::surface_map::SurfaceOutput>,
    /// Where a fluid is held at a temperature (`[[temperature_region]]`).
    pub temperature_regions: Vec<TemperatureRegion>,
    /// Open boundaries (`[[inlet]]`, `[[outlet]]`).
    pub inlets: Vec<Inlet>,
    pub outlets: Vec<Outlet>,
    /// Every file the case refers to, in the order met (packaging copies them).
    pub files: Vec<FileRef>,
    /// Where keys that later stages report on sit in the case file (`region[2]`,
    /// `region[2].temp_init`, `simulation.sound_speed`, ...), for [`Case::invalid`].
    pub locations: Vec<(String, Location)>,
    /// Where relative paths in the case (CSV files, output directory) are resolved from.
    pub base_dir: PathBuf,
    /// Name used in messages (the file name, or `<string>`).
    pub origin: String,
}

impl Case {
    /// Loads and validates a case file.
    pub fn load(path: &Path) -> Result<Case, CaseError> {
        // A FIFO or a device would block the read (or never end): only plain files are cases.
        let plain = std::fs::metadata(path).and_then(|m| {
            if m.is_file() {
                Ok(())
            } else {
                Err(std::io::Error::other(
                    "is not a regular file (a folder, FIFO or device): expected a case file",
                ))
            }
        });
        let src = plain
            .and_then(|()| std::fs::read_to_string(path))
            .map_err(|source| CaseError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_toml(&src, &path.display().to_string(), &base)
    }

    /// Parses and validates a case from TOML text; relative paths resolve against `base_dir`.
    pub fn from_toml(src: &str, origin: &str, base_dir: &Path) -> Result<Case, CaseError> {
        Self::parse(src, origin, base_dir, false)
    }

    /// As [`Self::from_toml`], for a case that must not reach outside `base_dir` (an FMU's
    /// resources): files it names must lie below that folder.
    pub fn from_toml_confined(src: &str, origin: &str, base_dir: &Path) -> Result<Case, CaseError> {
        Self::parse(src, origin, base_dir, true)
    }

    fn parse(src: &str, origin: &str, base_dir: &Path, confined: bool) -> Result<Case, CaseError> {
        let raw: file::CaseFile = toml::from_str(src).map_err(|e| CaseError::Parse {
            origin: origin.to_string(),
            message: shorten_numbers(&e.to_string()),
        })?;
        validate::validate(raw, src, origin, base_dir, confined)
    }

    /// An error about `key` of this case, located where validation saw the key.
    pub fn invalid(&self, key: &str, message: impl Into<String>) -> CaseError {
        CaseError::Invalid {
            origin: self.origin.clone(),
            location: self
                .locations
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, l)| l.clone()),
            key: key.to_string(),
            message: message.into(),
        }
    }

    pub fn phase_index(&self, name: &str) -> Option<usize> {
        self.phases.iter().position(|p| p.name == name)
    }

    /// The STL meshes of the case's regions and surface maps, each once (they may share one).
    pub fn meshes(&self) -> Vec<&crate::geometry::stl::SharedMesh> {
        let mut meshes: Vec<&crate::geometry::stl::SharedMesh> = Vec::new();
        let shapes = self.regions.iter().filter_map(|r| match &r.shape {
            Shape::Stl { mesh, .. } => Some(mesh),
            _ => None,
        });
        for m in shapes.chain(self.surface_outputs.iter().map(|o| &o.mesh)) {
            if !meshes.iter().any(|k| std::sync::Arc::ptr_eq(&k.0, &m.0)) {
                meshes.push(m);
            }
        }
        meshes
    }

    /// Output directory resolved against the case's directory.
    pub fn output_dir(&self) -> PathBuf {
        self.base_dir.join(&self.output.directory)
    }
}

/// The parser prints a float it did not expect in full (`1e308` as 309 digits): every run of
/// more than 20 digits (with its decimal point) is written as a short number instead.
fn shorten_numbers(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut run = String::new();
    let flush = |run: &mut String, out: &mut String| {
        let digits = run.chars().filter(char::is_ascii_digit).count();
        match run.parse::<f64>() {
            Ok(x) if digits > 20 => out.push_str(&crate::Num(x).to_string()),
            _ => out.push_str(run),
        }
        run.clear();
    };
    for c in message.chars() {
        if c.is_ascii_digit() || (c == '.' && !run.is_empty()) {
            run.push(c);
        } else {
            flush(&mut run, &mut out);
            out.push(c);
        }
    }
    flush(&mut run, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_errors_print_short_numbers() {
        let err = Case::from_toml("[simulation]\ndimension = 1e308\n", "<t>", Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(err.contains("floating point `1e308`"), "{err}");
        assert!(err.len() < 300, "{err}");
        assert_eq!(
            shorten_numbers("at line 7, column 13"),
            "at line 7, column 13"
        );
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)
    }

    #[test]
    fn rotation_turns_points_counter_clockwise_about_the_axis() {
        let m = Motion::Rotation {
            center: [1.0, 0.0, 0.0],
            omega: std::f64::consts::FRAC_PI_2,
            axis: Axis::Z,
            start: 1.0,
            max_rpm_step: DEFAULT_MAX_RPM_STEP,
        };
        let pose = m.pose(2.0);
        let x = pose.place([2.0, 0.0, 0.5]);
        assert!(close(x, [1.0, 1.0, 0.5]), "{x:?}");
        let (v, a) = pose.velocity_acceleration(x);
        let w = std::f64::consts::FRAC_PI_2;
        assert!(close(v, [-w, 0.0, 0.0]), "{v:?}");
        assert!(close(a, [0.0, -w * w, 0.0]), "{a:?}");
        // About x in 3D: y goes to z.
        let m = Motion::Rotation {
            center: [0.0; 3],
            omega: std::f64::consts::FRAC_PI_2,
            axis: Axis::X,
            start: 0.0,
            max_rpm_step: DEFAULT_MAX_RPM_STEP,
        };
        assert!(close(m.pose(1.0).place([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
    }

    #[test]
    fn a_pose_table_interpolates_linearly_and_holds_its_ends() {
        let m = Motion::Table {
            center: [1.0, 1.0, 0.0],
            axis: Axis::Z,
            time: vec![1.0, 2.0, 4.0],
            offset: vec![[0.0; 3], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]],
            angle: vec![0.0, 0.0, std::f64::consts::PI],
        };
        let x0 = [2.0, 1.0, 0.0];
        // Before the first row and after the last: held, at rest.
        let before = m.pose(0.0);
        assert!(close(before.place(x0), x0));
        assert_eq!(before.velocity_acceleration(x0).0, [0.0; 3]);
        let after = m.pose(5.0);
        assert!(
            close(after.place(x0), [1.0, 3.0, 0.0]),
            "{:?}",
            after.place(x0)
        );
        assert_eq!(after.omega, 0.0);
        // Half way through the first segment: translating at 1 m/s.
        let p = m.pose(1.5);
        assert!(close(p.place(x0), [2.5, 1.0, 0.0]));
        assert!(close(p.velocity_acceleration(x0).0, [1.0, 0.0, 0.0]));
        // Half way through the second: moved up by 1, turned by pi/2, at pi/2 rad/s and 1 m/s up.
        let p = m.pose(3.0);
        let x = p.place(x0);
        assert!(close(x, [2.0, 3.0, 0.0]), "{x:?}");
        let (v, _) = p.velocity_acceleration(x);
        let w = std::f64::consts::FRAC_PI_2;
        assert!(close(v, [-w, 1.0, 0.0]), "{v:?}");
        assert!(close(p.spin(), [0.0, 0.0, w]));
    }
}
