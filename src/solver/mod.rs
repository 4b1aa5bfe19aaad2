//! The step loop: pair terms, explicit integration, wall heat-flow bookkeeping, and
//! substepping that lands exactly on a target time.
//!
//! Data flows one way per step: wall temperatures (held or evolving) -> pair terms (rates and
//! cross-phase flows) -> integrate -> wall energy. When the fluid moves, a step first moves it
//! (kick, density rates, drift, walls to their poses, cells refreshed, fluid forces, kick)
//! and then takes the energy step on the new configuration.

use rayon::prelude::*;

use crate::case::{Case, CaseError, RigidPose};
use crate::geometry;
use crate::kernel::{self, AnyKernel, Kernel};
use crate::limits;
use crate::monitors::WallSurface;
use crate::neighbours::CellList;
use crate::particles::Particles;
use crate::physics::energy::{laplacian_scale, Conduction, HalfSpaceColour, HeldFaces};
use crate::physics::fluid::{Fluid, FluidRates, WallMotion, WallState};
use crate::surface_map::SurfaceMap;
use crate::Num;

mod acceleration;
mod inputs;
mod monitoring;
mod moving;
mod open;
mod profile;
mod snapshot;
mod stepping;

pub use acceleration::{Bulk, FlowBasis, SolidScale, TimeScales, QUASI_STEADY_MARGIN};
pub use inputs::{start_rotation_refused, tip_reach_bound, Spin};
pub use monitoring::MapFrame;
pub use open::{feed_refused, feed_speed, InletFlow, OutletFlow};
pub use profile::{Pass, Profile};
pub use snapshot::{Kinematics, Snapshot};

/// A temperature set from outside must be an absolute temperature in the physical range.
fn check_temperature(name: &str, value: f64) -> Result<(), SolverError> {
    if limits::TEMPERATURE.contains(value) {
        Ok(())
    } else {
        Err(SolverError::BadTemperature {
            name: name.to_string(),
            value,
        })
    }
}

/// A weakly-compressible fluid compressed or expanded by more than this (relative to rho_0) is
/// broken: a run stops there. A splash sheds free-surface particles whose density drops by 20 %
/// and more, which a tighter bound would stop; DualSPHysics uses the same 30 %.
pub const DENSITY_BOUND: f64 = 0.3;

/// Errors from driving a simulation (the case itself was valid).
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    #[error("no phase named {0:?}")]
    UnknownPhase(String),
    #[error("phase {name:?} is {kind} phase: only walls with evolve_temp = false take a prescribed temperature")]
    NotAFixedWall { name: String, kind: &'static str },
    #[error(
        "temperature {} K for phase {name:?} is not allowed: expected {}", limits::TEMPERATURE.show(*.value), limits::TEMPERATURE.describe()
    )]
    BadTemperature { name: String, value: f64 },
    #[error(
        "phase {0:?} is not a wall with evolve_temp = true: only evolving walls take a heat source"
    )]
    NotAnEvolvingWall(String),
    #[error("phase {0:?} is not a FLUID phase")]
    NotAFluid(String),
    #[error("heat source {} W for phase {name:?} is not allowed: expected {}", limits::HEAT_SOURCE.show(*.value), limits::HEAT_SOURCE.describe())]
    BadHeatSource { name: String, value: f64 },
    #[error("state has {particles} particles, this case has {expected}")]
    SnapshotMismatch { particles: usize, expected: usize },
    #[error("state refused: {0}")]
    BadSnapshot(String),
    #[error("phase {0:?} has no Robin interface (set robin = true on an evolving wall)")]
    NotRobin(String),
    #[error("conductance {} W/K for phase {name:?} is not allowed: expected {}", limits::CONDUCTANCE.show(*.value), limits::CONDUCTANCE.describe())]
    BadConductance { name: String, value: f64 },
    #[error("phase {0:?} does not rotate (a MOVINGWALL with motion = {{ rotation = .. }} takes a speed)")]
    NotRotating(String),
    #[error("{what} rejected: {why}")]
    BadOperatingPoint { what: String, why: String },
    /// The simulation went unstable; it stops before writing nonsense.
    #[error("unstable at t = {} s: particle {id} (phase {phase:?}) at ({x:.6e}, {y:.6e}, {z:.6e}) has {what}; {count} particle(s) affected. Reduce dt_factor, raise sound_speed or refine dx", crate::significant(*.time))]
    Unstable {
        time: f64,
        id: u32,
        phase: String,
        x: f64,
        y: f64,
        z: f64,
        what: String,
        count: usize,
    },
    #[error("target time {} s is before the current time {} s", Num(*.target), Num(*.now))]
    TimeBackwards { target: f64, now: f64 },
    #[error("time {} s is not a finite time ahead", Num(*.0))]
    BadTime(f64),
    /// A call that would take more substeps than the case allows; refused before any step.
    #[error("advancing {} s needs {} substeps of {} s; at most {} are allowed in one call (limits.max_substeps, or the environment variable {}): take shorter steps, or raise the limit", Num(*.span), limits::count(*.needed), Num(*.dt), limits::count(*.limit as f64), limits::Limits::ENV_SUBSTEPS)]
    TooManySubsteps {
        span: f64,
        dt: f64,
        needed: f64,
        limit: u64,
    },
    /// Inflow has brought more particles than the case allows.
    #[error("at t = {} s inflow has brought the model to {count} particles, past limits.max_particles = {limit}: let fluid out through an outlet, feed less, or raise the limit", crate::significant(*.time))]
    TooManyParticles { time: f64, count: usize, limit: u64 },
    /// Inflow would take the model past its memory budget (or the machine has no more).
    #[error("at t = {} s inflow would bring the model to {count} particles and about {}, past limits.max_bytes = {} (or the environment variable {}): let fluid out through an outlet, feed less, or raise the limit", crate::significant(*.time), limits::bytes(*.bytes), limits::bytes(*.limit as f64), limits::Limits::ENV_BYTES)]
    TooManyBytes {
        time: f64,
        count: usize,
        bytes: f64,
        limit: u64,
    },
    /// The machine could not give the memory inflow needs.
    #[error("at t = {} s inflow needs room for {count} particles: the machine is out of memory", crate::significant(*.time))]
    OutOfMemory { time: f64, count: usize },
    /// The fluid's stable step collapsed during a call.
    #[error("the fluid's stable step fell to {} s at t = {} s: after {} substeps in this call (at most {}) the run stops rather than hang. Reduce dt_factor, raise sound_speed or refine dx", Num(*.dt), Num(*.time), .steps, .limit)]
    StepCollapsed {
        time: f64,
        dt: f64,
        steps: u64,
        limit: u64,
    },
}

/// Summary of the discretisation, for `check` and the benchmark.
#[derive(Debug, Clone)]
pub struct SetupInfo {
    pub particles_per_phase: Vec<(String, usize)>,
    pub pairs: usize,
    pub h: f64,
    pub dt: f64,
    /// `min(rho cp h^2 / k)` over evolving particles [s].
    pub diffusion_time: f64,
    pub laplacian_scale: f64,
    pub bytes: usize,
}

pub struct Solver {
    case: Case,
    parts: Particles,
    kernel: AnyKernel,
    cells: CellList,
    conduction: Conduction,
    surfaces: Vec<WallSurface>,
    scale: f64,
    /// Time since the case's start time [s]: kept relative to the start so that a run from a
    /// large start time steps exactly as one from 0 (absolute time loses the last digits of
    /// a small step at 1e9 s and whole steps at 1e16 s).
    elapsed: f64,
    dt_max: f64,
    diffusion_time: f64,
    steps: u64,
    /// Cumulative energy out of each wall phase (indexed like `surfaces`) [J].
    wall_energy: Vec<f64>,
    /// Step buffers, allocated once: heat from other phases per particle [W] and the
    /// temperatures after the step (swapped with the current ones).
    cross: Vec<f64>,
    temp_next: Vec<f64>,
    /// Heat generated inside each phase [W] (only evolving walls take it) and the heating
    /// rate it gives each of its particles [K/s].
    heat_source: Vec<f64>,
    source_rate: Vec<f64>,
    /// Weakly-compressible fluid dynamics, when the case switches it on.
    fluid: Option<Fluid>,
    wall_state: WallState,
    /// Fluid accelerations at the current state (first same as last in the kick-drift-kick
    /// scheme) and the last density rates.
    fluid_rates: FluidRates,
    /// Initial positions by particle id, for walls that move rigidly.
    initial_positions: Vec<[f64; 3]>,
    /// Kinematics of moving wall particles (zero elsewhere), for the wall state.
    wall_motion: WallMotion,
    /// Pose of each MOVINGWALL phase (by phase index) where [`Self::move_walls`] last put it.
    wall_poses: Vec<Option<RigidPose>>,
    /// Time and fluid steps since the energy equation last advanced (moving cases with
    /// `energy_every > 1` defer it within [`Self::advance_to`]; zero between public calls).
    energy_lag: f64,
    energy_pending: u32,
    /// With `energy_every = "auto"`: how far the fastest fluid particle has moved since the
    /// energy equation last advanced (the sum of max |v| dt over the fluid steps) [m].
    energy_travel: f64,
    /// Steps the energy equation has taken (a work counter, as [`Self::neighbour_sorts`]).
    energy_steps: u64,
    /// Particle shifting directions (scratch, reused every step).
    shift: Vec<[f64; 3]>,
    /// Robin interfaces, per phase: the outside temperature [K] and conductance [W/K] set
    /// from outside, and the energy taken in through them since the start [J].
    robin_t: Vec<f64>,
    robin_g: Vec<f64>,
    external_energy: Vec<f64>,
    /// Each particle's share of its phase's outer surface, by particle id (0 elsewhere): its
    /// missing pairs' moment over the face's (see `physics::energy::FaceParticle`), and its
    /// depth below the face [m].
    robin_weight: Vec<f64>,
    robin_depth: Vec<f64>,
    /// Area of each Robin phase's outer surface [m^2; 2D: per metre] (0 for other phases).
    outer_area: Vec<f64>,
    /// Heat into each phase from the others in the last step [W] (scratch).
    phase_cross: Vec<f64>,
    /// Heat-transfer maps on STL surfaces (`[[surface_output]]`), built on the drawn poses.
    maps: Vec<SurfaceMap>,
    /// The speed of each rotating wall (by phase; `None` for phases that do not rotate), as
    /// set from outside: the angle integrates the speed as it ramps.
    spins: Vec<Option<Spin>>,
    /// Temperature regions: the temperature each holds now (set from outside) [K] and the
    /// heat it has put into the fluid since the start [J].
    hold_temp: Vec<f64>,
    hold_energy: Vec<f64>,
    /// Open boundaries: what each inlet is set to and has delivered, what has left through
    /// each outlet.
    inlet_flows: Vec<InletFlow>,
    outlet_flows: Vec<OutletFlow>,
    /// Whether particles entered or left since the last sort (the cells must be rebuilt).
    resort: bool,
    /// Time spent per pass.
    profile: Profile,
    /// Thermal acceleration `S` (1: off), the flow's own clock since the start [s], and per
    /// phase the bulk correction of a fluid (see `acceleration.rs`).
    accel: f64,
    flow_elapsed: f64,
    bulk: Vec<Bulk>,
    /// Per phase, the factor on the energy pass's heating rates (`S` for evolving walls).
    speedup: Vec<f64>,
    /// With thermal acceleration: the step the evolving walls' own pairs are subcycled at
    /// within an energy step (infinite without acceleration).
    wall_step: f64,
    /// Why inflow stopped growing the model in the last step (past `limits.max_bytes`, or no
    /// memory left), for the step to report.
    growth_refused: Option<SolverError>,
    /// A moving case with held and evolving particles: the kernel's half-space colour (built
    /// once) and the held faces at the current positions, found when first asked for after
    /// the particles moved (see [`Self::held_faces`]).
    half_space: Option<HalfSpaceColour>,
    held_faces: std::sync::OnceLock<Option<HeldFaces>>,
}

impl SolverError {
    /// Whether the call was refused before it changed anything (the solver is as it was).
    pub fn changed_nothing(&self) -> bool {
        !matches!(
            self,
            SolverError::Unstable { .. }
                | SolverError::StepCollapsed { .. }
                | SolverError::TooManyParticles { .. }
                | SolverError::TooManyBytes { .. }
                | SolverError::OutOfMemory { .. }
        )
    }
}

impl Solver {
    /// Generates the particles of `case` and sets up the solver.
    pub fn new(case: Case) -> Result<Self, CaseError> {
        let mut parts = geometry::generate(&case)?;
        open::add_buffers(&case, &mut parts)?;
        // A phase no region fills would report NaN temperatures and zero-area walls.
        let mut filled = vec![false; case.phases.len()];
        for &p in &parts.phase {
            filled[p as usize] = true;
        }
        if let Some(pi) = filled.iter().position(|f| !f) {
            return Err(case.invalid(
                &format!("phase[{pi}]"),
                format!(
                    "phase {:?} has no particles: no region fills it (remove the phase, or \
                     give it a region)",
                    case.phases[pi].name
                ),
            ));
        }
        let s = Self::with_particles(case, parts);
        s.check_time_step()?;
        for (pi, p) in s.case.phases.iter().enumerate().filter(|(_, p)| p.robin) {
            if s.outer_area[pi] == 0.0 {
                return Err(s.case.invalid(
                    &format!("phase[{pi}]"),
                    format!(
                        "phase {:?} has robin = true but no outer surface: every face of it \
                         touches other particles (a Robin interface needs a free face, toward \
                         the outside)",
                        p.name
                    ),
                ));
            }
        }
        s.check_hydrostatic_start()?;
        Ok(s)
    }

    /// The energy equation's step must be a usable number: a step that is zero or subnormal
    /// (a huge conductivity over a tiny heat capacity) would never reach any time.
    fn check_time_step(&self) -> Result<(), CaseError> {
        if !self.case.simulation.energy_transport || self.dt_max.is_normal() {
            return Ok(());
        }
        let p = &self.parts;
        let h = self.case.simulation.h();
        let worst = (0..p.len())
            .filter(|&i| p.evolve[i])
            .min_by(|&a, &b| {
                let t = |i: usize| p.rho[i] * p.heat_cap(i) * h * h / p.heat_cond(i);
                t(a).total_cmp(&t(b))
            })
            .map(|i| self.case.phases[p.phase[i] as usize].name.clone())
            .unwrap_or_default();
        Err(self.case.invalid(
            "simulation.dx",
            format!(
                "the energy equation's stable step is {} s (dt_factor x rho cp h^2 / k, smallest \
                 in phase {worst:?}): no run can advance with it. Check heat_cond, heat_cap, \
                 rho_0 and dx",
                Num(self.dt_max)
            ),
        ))
    }

    /// A fluid whose start in hydrostatic balance is already compressed past the bound that
    /// [`Self::check_health`] stops at would fail its first step: say so at set-up, with the
    /// speed of sound it needs.
    fn check_hydrostatic_start(&self) -> Result<(), CaseError> {
        let Some(f) = &self.fluid else { return Ok(()) };
        let p = &self.parts;
        let worst = (0..p.len())
            .filter(|&i| f.is_fluid(p.phase[i]))
            .map(|i| (i, p.rho[i] / self.case.phases[p.phase[i] as usize].rho_0))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((i, ratio)) = worst else {
            return Ok(());
        };
        if ratio <= 1.0 + DENSITY_BOUND {
            return Ok(());
        }
        let phase = p.phase[i] as usize;
        let rho_0 = self.case.phases[phase].rho_0;
        let g = f.hydrostatic_gravity(self.case.domain.periodic);
        let g = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if g == 0.0 {
            // Not a hydrostatic start: the first step's check says what is wrong.
            return Ok(());
        }
        let depth = f.pressure(phase, p.rho[i]) / (rho_0 * g);
        // 1 % compression at the bottom: c0^2 = 7 g H / (1.01^7 - 1), about (10 sqrt(g H))^2.
        let needed = 10.0 * (g * depth).sqrt();
        Err(self.case.invalid(
            "simulation.sound_speed",
            format!(
                "{c0} m/s is too low for the {depth:.4} m deep column of phase {name:?}: at rest \
                 under gravity its bottom is compressed by {:+.1} %, past the {:.0} % a run stops \
                 at. Weakly-compressible SPH wants about 1 %: sound_speed >= 10 sqrt(g H) = \
                 {needed:.3} m/s (ref_velocity >= {:.3} m/s)",
                100.0 * (ratio - 1.0),
                100.0 * DENSITY_BOUND,
                0.1 * needed,
                c0 = f.c0,
                name = self.case.phases[phase].name,
            ),
        ))
    }

    /// Sets up the solver on given particles (tests and tools that place particles themselves).
    pub fn with_particles(case: Case, parts: Particles) -> Self {
        let sim = &case.simulation;
        let h = sim.h();
        let kernel = kernel::make(sim.kernel, h, sim.dimension);
        let mut cells = CellList::new(&case.domain, sim.dimension, kernel.support());
        // Moving particles stay in their sorted cells until one has moved half the skin.
        cells.track_motion(sim.fluid.is_some());
        let mut s = Solver {
            elapsed: 0.0,
            kernel,
            cells,
            parts,
            conduction: Conduction::default(),
            surfaces: Vec::new(),
            scale: 1.0,
            dt_max: 0.0,
            diffusion_time: 0.0,
            steps: 0,
            wall_energy: Vec::new(),
            cross: Vec::new(),
            temp_next: Vec::new(),
            heat_source: Vec::new(),
            source_rate: Vec::new(),
            fluid: Fluid::new(&case),
            wall_state: WallState::default(),
            fluid_rates: FluidRates::default(),
            initial_positions: Vec::new(),
            wall_motion: WallMotion::default(),
            wall_poses: Vec::new(),
            shift: Vec::new(),
            phase_cross: Vec::new(),
            maps: Vec::new(),
            spins: Vec::new(),
            hold_temp: Vec::new(),
            hold_energy: Vec::new(),
            inlet_flows: case.inlets.iter().map(InletFlow::of).collect(),
            outlet_flows: vec![OutletFlow::default(); case.outlets.len()],
            resort: false,
            profile: Profile::default(),
            growth_refused: None,
            half_space: None,
            held_faces: std::sync::OnceLock::new(),
            robin_t: Vec::new(),
            robin_g: Vec::new(),
            external_energy: Vec::new(),
            robin_weight: Vec::new(),
            robin_depth: Vec::new(),
            outer_area: Vec::new(),
            energy_lag: 0.0,
            energy_pending: 0,
            energy_travel: 0.0,
            energy_steps: 0,
            accel: case
                .simulation
                .fluid
                .as_ref()
                .map_or(1.0, |f| f.thermal_acceleration),
            flow_elapsed: 0.0,
            bulk: Vec::new(),
            speedup: Vec::new(),
            wall_step: f64::INFINITY,
            case,
        };
        s.spins = s
            .case
            .phases
            .iter()
            .map(|ph| Spin::of(ph.motion.as_ref()))
            .collect();
        s.hold_temp = s
            .case
            .temperature_regions
            .iter()
            .map(|r| r.temperature)
            .collect();
        s.hold_energy = vec![0.0; s.hold_temp.len()];
        if s.fluid.is_some() {
            // Only walls that move need their drawn positions (24 bytes a particle).
            if s.case.phases.iter().any(|ph| ph.motion.is_some()) {
                let p = &s.parts;
                let mut x0 = vec![[0.0; 3]; p.len()];
                for i in 0..p.len() {
                    x0[p.id[i] as usize] = p.position(i);
                }
                s.initial_positions = x0;
            }
            let t = s.flow_time();
            s.move_walls(t);
        }
        // After the walls are where their motion has them at the start time (which may be
        // away from their drawn geometry): the search starts from where particles are.
        s.cells.sort(&mut s.parts);
        if let Some(f) = &s.fluid {
            f.hydrostatic_init(&mut s.parts, s.case.simulation.dx, s.case.domain.periodic);
        }
        s.setup();
        let scale = s.scale;
        if let Some(f) = &mut s.fluid {
            f.laplacian_scale = scale;
        }
        open::drive_buffers(&s.case, &s.inlet_flows, &mut s.parts);
        s.fluid_forces();
        s.build_maps();
        s
    }

    /// (Re)builds everything derived from positions and materials.
    fn setup(&mut self) {
        self.speedup = self.phase_speedups();
        let sim = &self.case.simulation;
        let h = sim.h();
        let eta2 = sim.eta2();
        self.scale = if sim.laplacian_correction {
            laplacian_scale(&self.kernel, sim.dx, sim.dimension, eta2)
        } else {
            1.0
        };
        self.half_space =
            (sim.energy_transport && self.is_moving() && self.parts.holds_and_evolves())
                .then(|| HalfSpaceColour::new(&self.kernel, sim.dx, sim.dimension));
        self.held_faces = std::sync::OnceLock::new();
        // Moving particles' pairs come from the neighbour search as each sweep goes.
        self.conduction = if sim.energy_transport && !self.is_moving() {
            Conduction::build(
                &self.parts,
                &self.cells,
                &self.kernel,
                eta2,
                self.scale,
                Some((sim.dx, sim.dimension)),
            )
        } else {
            Conduction::default()
        };
        self.surfaces = self
            .case
            .phases
            .iter()
            .enumerate()
            .filter(|(_, p)| p.kind.is_wall())
            .map(|(pi, _)| {
                // A moving case's surfaces change with every step: monitors read them at the
                // current positions, and the kept ones only name the wall phases.
                if self.fluid.is_some() {
                    WallSurface {
                        phase: pi as u16,
                        ..WallSurface::default()
                    }
                } else {
                    WallSurface::build(&self.parts, &self.cells, &self.kernel, pi as u16)
                }
            })
            .collect();
        self.wall_energy.resize(self.surfaces.len(), 0.0);
        self.cross = vec![0.0; self.parts.len()];
        self.heat_source.resize(self.case.phases.len(), 0.0);
        self.source_rate = vec![0.0; self.case.phases.len()];
        let phases = &self.case.phases;
        self.robin_t = phases.iter().map(|p| p.temp_0).collect();
        self.robin_g = vec![0.0; phases.len()];
        self.external_energy = vec![0.0; phases.len()];
        let any_robin = phases.iter().any(|p| p.robin);
        let per_id = || {
            if any_robin {
                vec![0.0; self.parts.len()]
            } else {
                Vec::new()
            }
        };
        (self.robin_weight, self.robin_depth) = (per_id(), per_id());
        self.outer_area = vec![0.0; phases.len()];
        for (pi, _) in phases.iter().enumerate().filter(|(_, p)| p.robin) {
            let face = crate::physics::energy::free_face(
                &self.parts,
                &self.cells,
                &self.kernel,
                eta2,
                self.scale,
                sim.dx,
                sim.dimension,
                pi as u16,
            );
            // The face's area as its missing pairs carry it: sum M_i / k_i (a plane face's
            // area on the lattice, to round-off), so that G_ext over it is the conductance
            // per area the outside couples with.
            let area: f64 = face.iter().map(|f| f.moment / f.heat_cond).sum();
            for f in face {
                self.robin_weight[f.id as usize] = f.moment / f.heat_cond / area;
                self.robin_depth[f.id as usize] = f.depth;
            }
            self.outer_area[pi] = area;
        }
        self.temp_next = self.parts.temp.clone();
        let parts = &self.parts;
        // In the flow's time: an accelerated wall's capacity is S times smaller.
        let speedup = &self.speedup;
        self.diffusion_time = (0..parts.len())
            .into_par_iter()
            .filter(|&i| parts.evolve[i])
            .map(|i| {
                parts.rho[i] * parts.heat_cap(i) * h * h
                    / parts.heat_cond(i)
                    / speedup[parts.phase[i] as usize]
            })
            .reduce(|| f64::INFINITY, f64::min);
        let duration = sim.end_time - sim.start_time;
        // The materials' step, capped by the bound under which forward Euler keeps every new
        // temperature a convex combination of old ones (no overshoot at any contrast).
        self.dt_max = if sim.energy_transport && self.diffusion_time.is_finite() {
            let rate = if self.is_moving() {
                self.moving_conduction().max_row_rate()
            } else {
                self.conduction.max_row_rate()
            };
            let cap = if rate > 0.0 {
                1.0 / rate
            } else {
                f64::INFINITY
            };
            (sim.dt_factor * self.diffusion_time).min(cap).min(duration)
        } else {
            duration
        };
        if self.accel > 1.0 && sim.energy_transport && self.is_moving() {
            // The evolving walls' own pairs are subcycled: the energy step is bound by the
            // rest (the fluid's pairs), and the walls' pairs by their own step.
            let (energy, walls) = self.accelerated_bounds();
            self.dt_max = energy.min(duration);
            self.wall_step = walls;
        }
        self.reset_bulk();
        self.evaluate();
    }

    /// The conductance [W/K] between particle `i` (of phase `pi`, with its Robin interface's
    /// `G_ext`) and the outside, placing the face where the geometry is: the outside is seen
    /// through the pairs the particle misses beyond its face, at temperatures continued
    /// linearly from its own through the face, where `-k dT/dn = h (T_s - T_ext)`
    /// (`h = G_ext / A`). A pair reaching `s` beyond the face at depth `d` carries
    /// `a (d + s) h / (k + h d)` per kelvin of `T_ext - T_i`; summed, `G_ext u_i / (1 + h d_i
    /// / k_i)` with `u_i` the particle's share of the missing moment. Small `h`: the
    /// conductance spreads by the moment (sum `G_ext`); large: the face is held at `T_ext`
    /// where it is, not at its first particle layer. Zero off the face, and in cases
    /// without a Robin interface (which keep no weights).
    fn robin_conductance(&self, i: usize, pi: usize) -> f64 {
        let id = self.parts.id[i] as usize;
        let Some(&u) = self.robin_weight.get(id) else {
            return 0.0;
        };
        let g = self.robin_g[pi];
        if u == 0.0 || g == 0.0 {
            return 0.0;
        }
        let h = g / self.outer_area[pi];
        g * u / (1.0 + h * self.robin_depth[id] / self.parts.heat_cond(i))
    }

    /// Time spent per pass since the solver was made or [`Self::reset_profile`].
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    pub fn reset_profile(&mut self) {
        self.profile = Profile::default();
    }

    pub fn case(&self) -> &Case {
        &self.case
    }

    pub fn particles(&self) -> &Particles {
        &self.parts
    }

    /// The stored conduction pairs of a case at rest (empty when the fluid moves: see
    /// [`Self::pairs`]).
    pub fn conduction(&self) -> &Conduction {
        &self.conduction
    }

    /// The simulation time [s]: the case's start time plus the time advanced.
    pub fn time(&self) -> f64 {
        self.case.simulation.start_time + self.elapsed
    }

    /// Time advanced since the case's start time [s].
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Largest stable time step the case allows [s].
    pub fn dt_max(&self) -> f64 {
        self.dt_max
    }

    pub fn setup_info(&self) -> SetupInfo {
        let mut counts = vec![0usize; self.case.phases.len()];
        for &p in &self.parts.phase {
            counts[p as usize] += 1;
        }
        SetupInfo {
            particles_per_phase: self
                .case
                .phases
                .iter()
                .zip(counts)
                .map(|(p, c)| (p.name.clone(), c))
                .collect(),
            pairs: self.pairs(),
            h: self.case.simulation.h(),
            dt: self.dt_max,
            diffusion_time: self.diffusion_time,
            laplacian_scale: self.scale,
            bytes: self.bytes(),
        }
    }

    /// Bytes held by particles, neighbour structures and monitors.
    pub fn bytes(&self) -> usize {
        let w = &self.wall_state;
        let f64s = |v: &Vec<f64>| v.capacity() * 8;
        let vec3s = |v: &Vec<[f64; 3]>| v.capacity() * 24;
        self.parts.bytes()
            + f64s(&self.cross)
            + f64s(&self.temp_next)
            + self.cells.bytes()
            + self.conduction.bytes()
            + self.surfaces.iter().map(WallSurface::bytes).sum::<usize>()
            + f64s(&w.pressure)
            + f64s(&w.density)
            + vec3s(&w.velocity)
            + f64s(&w.volume)
            + f64s(&w.viscosity)
            + w.fluid.capacity()
            + vec3s(&self.fluid_rates.accel)
            + f64s(&self.fluid_rates.drho)
            + vec3s(&self.initial_positions)
            + vec3s(&self.wall_motion.accel)
            + vec3s(&self.wall_motion.spin)
            + vec3s(&self.shift)
            + self.parts.buffer.capacity() * 2
            + f64s(&self.robin_weight)
            + f64s(&self.robin_depth)
            + self.maps.iter().map(SurfaceMap::bytes).sum::<usize>()
            + self.meshes_bytes()
    }

    /// The case's STL meshes (each counted once, however many regions and maps share it).
    fn meshes_bytes(&self) -> usize {
        self.case.meshes().iter().map(|m| m.bytes()).sum()
    }
}
