//! The step loop: pair terms, explicit integration, wall heat-flow bookkeeping, and
//! substepping that lands exactly on a target time.
//!
//! Data flows one way per step: wall temperatures (held or evolving) -> pair terms (rates and
//! cross-phase flows) -> integrate -> wall energy. When the fluid moves, a step first moves it
//! (kick, drift, walls to their poses, neighbour list refreshed, fluid forces, kick) and then
//! takes the energy step on the new configuration.

use rayon::prelude::*;

use crate::case::{Case, CaseError, PhaseKind, RigidPose};
use crate::geometry;
use crate::kernel::{self, AnyKernel, Kernel};
use crate::limits;
use crate::monitors::{phase_temperatures, FluidMonitor, Monitors, WallMonitor, WallSurface};
use crate::neighbours::CellList;
use crate::particles::Particles;
use crate::physics::energy::{laplacian_scale, Conduction, MovingConduction};
use crate::physics::fluid::{Fluid, FluidRates, WallMotion, WallState};
use crate::Num;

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
        "temperature {} K for phase {name:?} is not allowed: expected {}", Num(*.value), limits::TEMPERATURE.describe()
    )]
    BadTemperature { name: String, value: f64 },
    #[error(
        "phase {0:?} is not a wall with evolve_temp = true: only evolving walls take a heat source"
    )]
    NotAnEvolvingWall(String),
    #[error("phase {0:?} is not a FLUID phase")]
    NotAFluid(String),
    #[error("heat source {} W for phase {name:?} is not allowed: expected {}", Num(*.value), limits::HEAT_SOURCE.describe())]
    BadHeatSource { name: String, value: f64 },
    #[error("state has {particles} particles, this case has {expected}")]
    SnapshotMismatch { particles: usize, expected: usize },
    #[error("state refused: {0}")]
    BadSnapshot(String),
    #[error("phase {0:?} has no Robin interface (set robin = true on an evolving wall)")]
    NotRobin(String),
    #[error("conductance {} W/K for phase {name:?} is not allowed: expected {}", Num(*.value), limits::CONDUCTANCE.describe())]
    BadConductance { name: String, value: f64 },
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
    /// Fluid rates at the current state (first same as last in the kick-drift-kick scheme).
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
    /// Each particle's share of its phase's outer surface, by particle id (0 elsewhere).
    robin_weight: Vec<f64>,
    /// Area of each Robin phase's outer surface [m^2; 2D: per metre] (0 for other phases).
    outer_area: Vec<f64>,
    /// Heat into each phase from the others in the last step [W] (scratch).
    phase_cross: Vec<f64>,
}

/// Positions, velocities and densities of moving particles, in the solver's particle order
/// (identified by particle id).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Kinematics {
    pub id: Vec<u32>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vz: Vec<f64>,
    pub rho: Vec<f64>,
    pub pressure: Vec<f64>,
    /// The fluid rates of the last force evaluation, which the next step starts from (they
    /// were computed with half-step velocities, so they cannot be recomputed from the rest).
    pub accel: Vec<[f64; 3]>,
    pub drho: Vec<f64>,
    /// Positions at which the neighbour list in use was built (empty without a kept list):
    /// a restored state rebuilds the same list, so it continues bit for bit.
    pub neighbour_reference: Vec<[f64; 3]>,
}

/// The evolving state of a solver: enough to continue bit for bit from where it was taken.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    /// Time advanced since the case's start time [s].
    pub elapsed: f64,
    pub steps: u64,
    pub temp: Vec<f64>,
    pub wall_energy: Vec<f64>,
    pub heat_source: Vec<f64>,
    /// Per phase: Robin outside temperature [K], conductance [W/K] and energy taken in [J].
    pub external: Vec<[f64; 3]>,
    /// Present when the fluid moves.
    pub kinematics: Option<Kinematics>,
}

impl SolverError {
    /// Whether the call was refused before it changed anything (the solver is as it was).
    pub fn changed_nothing(&self) -> bool {
        !matches!(
            self,
            SolverError::Unstable { .. } | SolverError::StepCollapsed { .. }
        )
    }
}

impl Solver {
    /// Generates the particles of `case` and sets up the solver.
    pub fn new(case: Case) -> Result<Self, CaseError> {
        let parts = geometry::generate(&case)?;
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
                let t = |i: usize| p.rho[i] * p.heat_cap[i] * h * h / p.heat_cond[i];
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
        // Moving cases search neighbours in several passes a step: keep a list per sort.
        cells.keep_list(sim.fluid.is_some());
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
            robin_t: Vec::new(),
            robin_g: Vec::new(),
            external_energy: Vec::new(),
            robin_weight: Vec::new(),
            outer_area: Vec::new(),
            energy_lag: 0.0,
            energy_pending: 0,
            energy_travel: 0.0,
            energy_steps: 0,
            case,
        };
        if s.fluid.is_some() {
            let p = &s.parts;
            let mut x0 = vec![[0.0; 3]; p.len()];
            for i in 0..p.len() {
                x0[p.id[i] as usize] = p.position(i);
            }
            s.initial_positions = x0;
            let t = s.time();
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
        s.fluid_forces();
        s
    }

    /// Places MOVINGWALL particles where their motion has them at time `t`, with their
    /// velocities. Their accelerations follow in [`Self::fluid_forces`], after the sort.
    fn move_walls(&mut self, t: f64) {
        self.wall_poses.clear();
        self.wall_poses.extend(
            self.case
                .phases
                .iter()
                .map(|ph| ph.motion.as_ref().map(|m| m.pose(t))),
        );
        let dom = &self.case.domain;
        for i in 0..self.parts.len() {
            let Some(pose) = &self.wall_poses[self.parts.phase[i] as usize] else {
                continue;
            };
            let x = pose.place(self.initial_positions[self.parts.id[i] as usize]);
            let (v, _) = pose.velocity_acceleration(x);
            let p = &mut self.parts;
            (p.x[i], p.y[i], p.z[i]) = (dom.wrap(0, x[0]), dom.wrap(1, x[1]), dom.wrap(2, x[2]));
            (p.vx[i], p.vy[i], p.vz[i]) = (v[0], v[1], v[2]);
        }
    }

    /// Accelerations of MOVINGWALL particles at their current positions (particle order
    /// changes with every sort, so this runs after it).
    fn update_wall_motion(&mut self) {
        let n = self.parts.len();
        let m = &mut self.wall_motion;
        m.accel.clear();
        m.accel.resize(n, [0.0; 3]);
        m.spin.clear();
        m.spin.resize(n, [0.0; 3]);
        for i in 0..n {
            if let Some(pose) = &self.wall_poses[self.parts.phase[i] as usize] {
                m.accel[i] = pose.velocity_acceleration(self.parts.position(i)).1;
                m.spin[i] = pose.spin();
            }
        }
    }

    /// Wall states and fluid rates at the current positions (no-op at rest).
    fn fluid_forces(&mut self) {
        if self.fluid.is_some() {
            self.update_wall_motion();
        }
        if let Some(fluid) = &self.fluid {
            fluid.wall_state(
                &self.parts,
                &self.cells,
                &self.kernel,
                &self.wall_motion,
                &mut self.wall_state,
            );
            fluid.rates(
                &self.parts,
                &self.cells,
                &self.kernel,
                &self.wall_state,
                &mut self.fluid_rates,
            );
            self.parts
                .pressure
                .copy_from_slice(&self.wall_state.pressure);
        }
    }

    /// After particles moved: re-sort by cell when the neighbour list needs it, and rebuild
    /// what depends on positions.
    fn rebuild_neighbours(&mut self) {
        self.cells.refresh(&mut self.parts);
        // Moving particles' conduction pairs come from the neighbour list as the sweep goes
        // (`MovingConduction`): nothing to build here. A moving case's wetted surfaces change
        // every step; they are built when monitors are read (`current_surfaces`), which saves
        // a neighbour pass per wall phase and step.
        if !self.is_moving() {
            for s in &mut self.surfaces {
                *s = WallSurface::build(&self.parts, &self.cells, &self.kernel, s.phase);
            }
        }
    }

    /// The wall surfaces at the current positions: kept ones at rest, built afresh for a
    /// moving case (whose kept `surfaces` only name the wall phases).
    fn current_surfaces(&self) -> std::borrow::Cow<'_, [WallSurface]> {
        if !self.is_moving() {
            return std::borrow::Cow::Borrowed(&self.surfaces);
        }
        std::borrow::Cow::Owned(
            self.surfaces
                .iter()
                .map(|s| WallSurface::build(&self.parts, &self.cells, &self.kernel, s.phase))
                .collect(),
        )
    }

    /// Kick-drift-kick (velocity Verlet, second order) for the fluid particles; walls stay.
    fn move_fluid(&mut self, dt: f64) {
        let Some(fluid) = &self.fluid else { return };
        let half = 0.5 * dt;
        fluid.kick(&mut self.parts, &self.fluid_rates, half);
        // Shifting from the positions at the start of the step (so a restored state, whose
        // neighbours are rebuilt from its positions, continues bit for bit).
        let shift_scale = fluid.shifting * self.case.simulation.h() * dt;
        if shift_scale > 0.0 {
            fluid.shifting_direction(&self.parts, &self.cells, &self.kernel, &mut self.shift);
        }
        let dom = &self.case.domain;
        let p = &mut self.parts;
        for i in 0..p.len() {
            if !fluid.is_fluid(p.phase[i]) {
                continue;
            }
            p.x[i] += dt * p.vx[i];
            p.y[i] += dt * p.vy[i];
            p.z[i] += dt * p.vz[i];
            if shift_scale > 0.0 {
                let v = p.velocity(i);
                let s = shift_scale * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let d = self.shift[i];
                p.x[i] += s * d[0];
                p.y[i] += s * d[1];
                p.z[i] += s * d[2];
            }
            p.x[i] = dom.wrap(0, p.x[i]);
            p.y[i] = dom.wrap(1, p.y[i]);
            p.z[i] = dom.wrap(2, p.z[i]);
        }
        let t = self.case.simulation.start_time + (self.elapsed + dt);
        self.move_walls(t);
        self.rebuild_neighbours();
        self.fluid_forces();
        let Some(fluid) = &self.fluid else { return };
        fluid.kick(&mut self.parts, &self.fluid_rates, 0.5 * dt);
    }

    /// Speed of sound of the moving fluid [m/s] (0 when the fluid is at rest).
    pub fn sound_speed(&self) -> f64 {
        self.fluid.as_ref().map_or(0.0, |f| f.c0)
    }

    /// Whether the fluid moves (fluid dynamics on).
    pub fn is_moving(&self) -> bool {
        self.fluid.is_some()
    }

    /// Stable step now: the thermal bound, and with moving fluid the acoustic, viscous and
    /// body-force bounds at the current velocities and accelerations.
    pub fn stable_step(&self) -> f64 {
        match &self.fluid {
            Some(f) => self.dt_max.min(f.time_step(&self.parts, &self.fluid_rates)),
            None => self.dt_max,
        }
    }

    /// (Re)builds everything derived from positions and materials.
    fn setup(&mut self) {
        let sim = &self.case.simulation;
        let h = sim.h();
        let eta2 = sim.eta2();
        self.scale = if sim.laplacian_correction {
            laplacian_scale(&self.kernel, sim.dx, sim.dimension, eta2)
        } else {
            1.0
        };
        self.conduction = if sim.energy_transport {
            Conduction::build(&self.parts, &self.cells, &self.kernel, eta2, self.scale)
        } else {
            Conduction::default()
        };
        self.surfaces = self
            .case
            .phases
            .iter()
            .enumerate()
            .filter(|(_, p)| p.kind.is_wall())
            .map(|(pi, _)| WallSurface::build(&self.parts, &self.cells, &self.kernel, pi as u16))
            .collect();
        self.wall_energy.resize(self.surfaces.len(), 0.0);
        self.cross = vec![0.0; self.parts.len()];
        self.heat_source.resize(self.case.phases.len(), 0.0);
        self.source_rate = vec![0.0; self.case.phases.len()];
        let phases = &self.case.phases;
        self.robin_t = phases.iter().map(|p| p.temp_0).collect();
        self.robin_g = vec![0.0; phases.len()];
        self.external_energy = vec![0.0; phases.len()];
        self.robin_weight = vec![0.0; self.parts.len()];
        self.outer_area = vec![0.0; phases.len()];
        for (pi, _) in phases.iter().enumerate().filter(|(_, p)| p.robin) {
            let surface =
                crate::monitors::outer_surface(&self.parts, &self.cells, &self.kernel, pi as u16);
            let sum: f64 = surface.iter().map(|w| w.1).sum();
            for (id, w) in surface {
                self.robin_weight[id as usize] = w / sum;
            }
            // The body holds the inner half of the colour gradient's band.
            self.outer_area[pi] = 2.0 * sum;
        }
        self.temp_next = self.parts.temp.clone();
        let parts = &self.parts;
        self.diffusion_time = (0..parts.len())
            .into_par_iter()
            .filter(|&i| parts.evolve[i])
            .map(|i| parts.rho[i] * parts.heat_cap[i] * h * h / parts.heat_cond[i])
            .reduce(|| f64::INFINITY, f64::min);
        let duration = sim.end_time - sim.start_time;
        // The materials' step, capped by the bound under which forward Euler keeps every new
        // temperature a convex combination of old ones (no overshoot at any contrast).
        self.dt_max = if sim.energy_transport && self.diffusion_time.is_finite() {
            let rate = self.conduction.max_row_rate();
            let cap = if rate > 0.0 {
                1.0 / rate
            } else {
                f64::INFINITY
            };
            (sim.dt_factor * self.diffusion_time).min(cap).min(duration)
        } else {
            duration
        };
        if self.is_moving() {
            // The stored list served the step bound at the initial positions; moving
            // particles' pairs come from the neighbour search.
            self.conduction = Conduction::default();
        }
        self.evaluate();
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
        self.parts.bytes()
            + (self.cross.capacity() + self.temp_next.capacity()) * 8
            + self.cells.bytes()
            + self.conduction.bytes()
            + self.surfaces.iter().map(WallSurface::bytes).sum::<usize>()
    }

    /// Recomputes dT/dt from the current temperatures (without advancing).
    pub fn evaluate(&mut self) {
        if self.case.simulation.energy_transport {
            self.conduction_sweep(0.0);
        }
    }

    /// One sweep of the energy equation from the current temperatures: `temp_rate`, `cross`
    /// and the forward-Euler temperatures after `dt` in `temp_next`. A case at rest uses its
    /// stored pair list, a moving case the neighbour list.
    fn conduction_sweep(&mut self, dt: f64) {
        if self.is_moving() {
            // The sweep reads the solver and writes these three: take them out meanwhile.
            let mut rate = std::mem::take(&mut self.parts.temp_rate);
            let mut cross = std::mem::take(&mut self.cross);
            let mut next = std::mem::take(&mut self.temp_next);
            self.moving_conduction()
                .sweep(&self.source_rate, dt, &mut rate, &mut cross, &mut next);
            (self.parts.temp_rate, self.cross, self.temp_next) = (rate, cross, next);
        } else {
            self.conduction.sweep(
                &self.parts.temp,
                &self.parts.phase,
                &self.source_rate,
                dt,
                &mut self.parts.temp_rate,
                &mut self.cross,
                &mut self.temp_next,
            );
        }
    }

    /// The energy equation of the moving particles at their current positions.
    fn moving_conduction(&self) -> MovingConduction<'_, AnyKernel> {
        MovingConduction {
            parts: &self.parts,
            cells: &self.cells,
            kernel: &self.kernel,
            eta2: self.case.simulation.eta2(),
            scale: self.scale,
        }
    }

    /// Steps the energy equation has taken in this solver (equal to the fluid steps unless
    /// `energy_every > 1` spaces them out; restoring a snapshot does not rewind it).
    pub fn energy_steps(&self) -> u64 {
        self.energy_steps
    }

    /// Neighbour re-sorts so far (a moving case re-sorts when its kept list runs out).
    pub fn neighbour_sorts(&self) -> u64 {
        self.cells.sorts()
    }

    /// Interacting pairs (each counted from both sides) at the current positions.
    pub fn pairs(&self) -> usize {
        if self.is_moving() {
            self.cells.pair_count(&self.parts)
        } else {
            self.conduction.pairs()
        }
    }

    /// Heat flow out of each wall phase at the current temperatures [W], like `surfaces`.
    fn wall_heat_flows(&self, surfaces: &[WallSurface]) -> Vec<f64> {
        surfaces.iter().map(|s| self.heat_flow_of(s)).collect()
    }

    fn heat_flow_of(&self, s: &WallSurface) -> f64 {
        if !self.case.simulation.energy_transport {
            return 0.0;
        }
        // Q_w = sum_{j in w} sum_{i not in w} a_ij (T_j - T_i) = -sum_{j in w} cross_j.
        if self.is_moving() {
            let c = self.moving_conduction();
            return -s
                .interface
                .iter()
                .map(|&j| c.cross_flow(j as usize))
                .sum::<f64>();
        }
        -s.interface
            .iter()
            .map(|&j| self.conduction.cross_flow(&self.parts.temp, j as usize))
            .sum::<f64>()
    }

    /// One step of length `dt`: the fluid moves (when it does), then the energy equation
    /// takes an explicit (forward Euler) step on the new configuration.
    pub fn step(&mut self, dt: f64) {
        self.step_deferring(dt, false);
    }

    /// A step in which a moving case may defer the energy equation: with `defer`, it advances
    /// only every `energy_every` fluid steps, over their summed time (the particles carry their
    /// temperatures meanwhile, so convection is not deferred, only the exchange).
    fn step_deferring(&mut self, dt: f64, defer: bool) {
        self.move_fluid(dt);
        self.elapsed += dt;
        self.steps += 1;
        if self.case.simulation.energy_transport {
            self.energy_lag += dt;
            self.energy_pending += 1;
            let mut travelled = false;
            if let (true, Some(f)) = (defer && self.energy_auto(), &self.fluid) {
                self.energy_travel += f.max_speed(&self.parts) * dt;
                travelled =
                    self.energy_travel >= crate::case::AUTO_ENERGY_TRAVEL * self.case.simulation.dx;
            }
            if !defer || travelled || self.energy_pending >= self.energy_every() {
                self.advance_energy();
            }
        }
    }

    /// Whether the energy equation is spaced by the particles' travel (`energy_every =
    /// "auto"`).
    fn energy_auto(&self) -> bool {
        self.case
            .simulation
            .fluid
            .as_ref()
            .is_some_and(|f| f.energy_auto)
    }

    /// Fluid steps per energy step (1 for cases at rest; the cap with `"auto"`).
    fn energy_every(&self) -> u32 {
        self.case
            .simulation
            .fluid
            .as_ref()
            .map_or(1, |f| f.energy_every)
    }

    /// The energy equation over the time since it last advanced, on the current positions:
    /// one explicit (forward Euler) step, and the walls' energy from the same pair terms.
    fn advance_energy(&mut self) {
        let dt = self.energy_lag;
        (self.energy_lag, self.energy_pending, self.energy_travel) = (0.0, 0, 0.0);
        self.energy_steps += 1;
        self.conduction_sweep(dt);
        self.robin_exchange(dt);
        // Wall energy from the same pair terms and temperatures as the update, so the
        // budget closes to round-off: Q_w = -sum_{j in w} cross_j.
        if self.is_moving() {
            // Particles away from other phases have cross = 0: summing the whole phase
            // is the interface sum, without the interface list of a moving wall.
            self.phase_cross.clear();
            self.phase_cross.resize(self.case.phases.len(), 0.0);
            for (c, &ph) in self.cross.iter().zip(&self.parts.phase) {
                self.phase_cross[ph as usize] += c;
            }
            for (k, s) in self.surfaces.iter().enumerate() {
                self.wall_energy[k] -= self.phase_cross[s.phase as usize] * dt;
            }
        } else {
            for (k, s) in self.surfaces.iter().enumerate() {
                let q: f64 = s.interface.iter().map(|&j| self.cross[j as usize]).sum();
                self.wall_energy[k] -= q * dt;
            }
        }
        std::mem::swap(&mut self.parts.temp, &mut self.temp_next);
    }

    /// The Robin interfaces over a step of `dt`, on the temperatures the conduction step
    /// produced: each outer-surface particle exchanges `G w_i (T_ext - T_i)` with the
    /// outside, point-implicitly (`T_i = (T_i* + dt a T_ext) / (1 + dt a)`, `a = G w_i / m_i
    /// cp_i`), so any conductance is stable and a large one holds the surface at `T_ext`. The
    /// energy taken in is what the temperatures gained, so the budget closes to round-off.
    fn robin_exchange(&mut self, dt: f64) {
        if self.robin_g.iter().all(|&g| g == 0.0) {
            return;
        }
        let p = &self.parts;
        for i in 0..p.len() {
            let w = self.robin_weight[p.id[i] as usize];
            let ph = p.phase[i] as usize;
            let g = self.robin_g[ph];
            if w == 0.0 || g == 0.0 {
                continue;
            }
            let c = p.capacity(i);
            let a = g * w / c;
            let t_star = self.temp_next[i];
            let t = (t_star + dt * a * self.robin_t[ph]) / (1.0 + dt * a);
            self.temp_next[i] = t;
            self.external_energy[ph] += c * (t - t_star);
        }
    }

    /// Sets the outside temperature [K] and conductance [W/K] of a wall's Robin interface
    /// (held until changed; a conductance of 0 makes the outer surface adiabatic).
    pub fn set_external(&mut self, name: &str, t_ext: f64, g_ext: f64) -> Result<(), SolverError> {
        let pi = self.phase_named(name)?;
        if !self.case.phases[pi].robin {
            return Err(SolverError::NotRobin(name.to_string()));
        }
        check_temperature(name, t_ext)?;
        if !limits::CONDUCTANCE.contains(g_ext) {
            return Err(SolverError::BadConductance {
                name: name.to_string(),
                value: g_ext,
            });
        }
        self.robin_t[pi] = t_ext;
        self.robin_g[pi] = g_ext;
        Ok(())
    }

    /// Heat into phase `pi` through its Robin interface at the current temperatures [W]:
    /// `G_ext (T_ext - T_surface)`, with the outer surface's weighted temperature.
    pub fn external_heat_flow(&self, pi: usize) -> f64 {
        let p = &self.parts;
        let (t_ext, g) = (self.robin_t[pi], self.robin_g[pi]);
        (0..p.len())
            .filter(|&i| p.phase[i] as usize == pi)
            .map(|i| g * self.robin_weight[p.id[i] as usize] * (t_ext - p.temp[i]))
            .sum()
    }

    /// Energy each phase has taken in through its Robin interface since the start [J].
    pub fn external_energies(&self) -> &[f64] {
        &self.external_energy
    }

    /// Area of a Robin phase's outer surface (its interface to the outside) [m^2; 2D: per
    /// metre], as found at set-up; 0 for a phase without `robin`.
    pub fn outer_area(&self, name: &str) -> Option<f64> {
        Some(self.outer_area[self.case.phase_index(name)?])
    }

    /// Checks every particle for non-finite values and runaway temperature or density.
    pub fn check_health(&self) -> Result<(), SolverError> {
        let p = &self.parts;
        let moving = self.fluid.as_ref();
        let problem = |i: usize| -> Option<String> {
            let t = p.temp[i];
            if !limits::TEMPERATURE.contains(t) {
                return Some(format!(
                    "temperature {} K, outside the physical range (0, {}] K",
                    Num(t),
                    Num(limits::TEMPERATURE.hi)
                ));
            }
            let pos = p.position(i);
            if pos.iter().any(|x| !x.is_finite()) {
                return Some("a non-finite position".into());
            }
            if let Some(f) = moving {
                if f.is_fluid(p.phase[i]) {
                    let v = p.velocity(i);
                    if v.iter().any(|x| !x.is_finite()) {
                        return Some("a non-finite velocity".into());
                    }
                    let ratio = p.rho[i] / self.case.phases[p.phase[i] as usize].rho_0;
                    if !ratio.is_finite() || (ratio - 1.0).abs() > DENSITY_BOUND {
                        return Some(format!(
                            "density {:.6e} kg/m^3 ({:+.1} % from rho_0)",
                            p.rho[i],
                            100.0 * (ratio - 1.0)
                        ));
                    }
                    let d = &self.case.domain;
                    if (0..p.dimension).any(|a| pos[a] < d.lo[a] || pos[a] > d.hi[a]) {
                        return Some("left the domain".into());
                    }
                }
            }
            None
        };
        let bad: Vec<(usize, String)> = (0..p.len())
            .filter_map(|i| problem(i).map(|w| (i, w)))
            .take(1000)
            .collect();
        match bad.first() {
            None => Ok(()),
            Some((i, what)) => Err(SolverError::Unstable {
                time: self.time(),
                id: p.id[*i],
                phase: self.case.phases[p.phase[*i] as usize].name.clone(),
                x: p.x[*i],
                y: p.y[*i],
                z: p.z[*i],
                what: what.clone(),
                count: bad.len(),
            }),
        }
    }

    /// Advances to `target` in equal substeps no longer than the stable step, landing on it
    /// exactly. Returns the number of substeps taken.
    pub fn advance_to(&mut self, target: f64) -> Result<u64, SolverError> {
        if !target.is_finite() {
            return Err(SolverError::BadTime(target));
        }
        let now = self.time();
        let span = target - now;
        if span < 0.0 {
            // Round-off in a caller's time bookkeeping is not an error.
            if span > -1e-12 * target.abs().max(1.0) {
                return Ok(0);
            }
            return Err(SolverError::TimeBackwards { target, now });
        }
        self.advance_elapsed(target - self.case.simulation.start_time)
    }

    /// Advances by `span` [s] from the current time (an FMI communication step): the same
    /// substeps, to the bit, whatever the absolute time.
    pub fn advance_by(&mut self, span: f64) -> Result<u64, SolverError> {
        if !(span.is_finite() && span >= 0.0) {
            return Err(SolverError::BadTime(span));
        }
        self.advance_elapsed(self.elapsed + span)
    }

    /// Advances the time since the start to `goal`, within the case's substep budget.
    fn advance_elapsed(&mut self, goal: f64) -> Result<u64, SolverError> {
        let span = goal - self.elapsed;
        if span <= 0.0 {
            return Ok(0);
        }
        let limit = self.case.limits.max_substeps;
        let too_many = |dt: f64, needed: f64| SolverError::TooManySubsteps {
            span,
            dt,
            needed,
            limit,
        };
        if self.fluid.is_some() {
            // The fluid's bounds change with the flow: choose each step anew, in equal parts
            // of what is left so the last one lands on the target.
            let first = self.stable_step();
            let needed = (span / first).ceil();
            if needed.is_nan() || needed > limit as f64 {
                return Err(too_many(first, needed));
            }
            let mut steps = 0;
            while goal - self.elapsed > 0.0 {
                let left = goal - self.elapsed;
                let n = (left / self.stable_step()).ceil().max(1.0);
                let dt = if n <= 1.0 { left } else { left / n };
                if steps >= limit || self.elapsed + dt == self.elapsed {
                    return Err(SolverError::StepCollapsed {
                        time: self.time(),
                        dt,
                        steps,
                        limit,
                    });
                }
                self.moving_step(dt)?;
                steps += 1;
            }
            self.catch_up_energy();
            self.elapsed = goal;
            return Ok(steps);
        }
        let needed = (span / self.dt_max).ceil().max(1.0);
        if needed.is_nan() || needed > limit as f64 {
            return Err(too_many(self.dt_max, needed));
        }
        let n = needed as u64;
        let dt = span / n as f64;
        for _ in 0..n {
            self.step(dt);
        }
        self.elapsed = goal;
        // Conduction keeps a maximum principle; this catches what reaches it from outside.
        self.check_health()?;
        Ok(n)
    }

    /// One step of a moving case inside a run: the energy equation spaced out by
    /// `energy_every` (within its stable step), and the particles checked, so that an error
    /// says where it began.
    fn moving_step(&mut self, dt: f64) -> Result<(), SolverError> {
        if self.energy_lag + dt > self.dt_max {
            self.catch_up_energy();
        }
        self.step_deferring(dt, true);
        self.check_health()
    }

    /// Takes `n` steps of the stable length as a run takes them (a moving case chooses each
    /// anew and spaces out its energy equation), ending with everything up to date: for
    /// benchmarks, which time a number of steps rather than a span.
    pub fn advance_steps(&mut self, n: u64) -> Result<(), SolverError> {
        if !self.is_moving() {
            for _ in 0..n {
                self.step(self.dt_max);
            }
            return self.check_health();
        }
        for _ in 0..n {
            let dt = self.stable_step();
            self.moving_step(dt)?;
        }
        self.catch_up_energy();
        Ok(())
    }

    /// Advances the energy equation over any time still pending, so that a run ends with it
    /// up to date.
    fn catch_up_energy(&mut self) {
        if self.energy_pending > 0 {
            self.advance_energy();
        }
    }

    fn phase_named(&self, name: &str) -> Result<usize, SolverError> {
        self.case
            .phase_index(name)
            .ok_or_else(|| SolverError::UnknownPhase(name.to_string()))
    }

    /// Sets the temperature of every particle of a fixed wall phase (a Dirichlet boundary
    /// changed from outside, e.g. an FMI input).
    pub fn set_wall_temperature(&mut self, name: &str, value: f64) -> Result<(), SolverError> {
        let pi = self.phase_named(name)?;
        let phase = &self.case.phases[pi];
        if !phase.kind.is_wall() || phase.evolve_temp {
            return Err(SolverError::NotAFixedWall {
                name: name.to_string(),
                kind: if phase.kind == PhaseKind::Fluid {
                    "a FLUID"
                } else {
                    "an evolving wall"
                },
            });
        }
        check_temperature(name, value)?;
        // A plain loop: cheap next to a step even for 10^6 particles, and it spares small
        // cases the thread wake-ups.
        let pi = pi as u16;
        for (t, &p) in self.parts.temp.iter_mut().zip(&self.parts.phase) {
            if p == pi {
                *t = value;
            }
        }
        Ok(())
    }

    /// Sets the temperature of the particles of FLUID phase `name` that `inside` selects by
    /// position, and returns how many it set: an inflow condition for a periodic channel
    /// (fluid re-entering through a zone held at the inlet temperature), or a scripted state.
    pub fn set_fluid_temperature_where(
        &mut self,
        name: &str,
        value: f64,
        mut inside: impl FnMut([f64; 3]) -> bool,
    ) -> Result<usize, SolverError> {
        let pi = self.phase_named(name)?;
        if self.case.phases[pi].kind != PhaseKind::Fluid {
            return Err(SolverError::NotAFluid(name.to_string()));
        }
        check_temperature(name, value)?;
        let mut count = 0;
        for i in 0..self.parts.len() {
            if self.parts.phase[i] as usize == pi && inside(self.parts.position(i)) {
                self.parts.temp[i] = value;
                count += 1;
            }
        }
        Ok(count)
    }

    /// Sets the heat generated inside an evolving wall phase [W] (copper losses, say), spread
    /// over its particles by mass. Held until changed.
    pub fn set_heat_source(&mut self, name: &str, watts: f64) -> Result<(), SolverError> {
        let pi = self.phase_named(name)?;
        let phase = &self.case.phases[pi];
        if !phase.kind.is_wall() || !phase.evolve_temp {
            return Err(SolverError::NotAnEvolvingWall(name.to_string()));
        }
        if !limits::HEAT_SOURCE.contains(watts) {
            return Err(SolverError::BadHeatSource {
                name: name.to_string(),
                value: watts,
            });
        }
        let p = &self.parts;
        let mass: f64 = (0..p.len())
            .filter(|&i| p.phase[i] as usize == pi)
            .map(|i| p.mass[i])
            .sum();
        self.heat_source[pi] = watts;
        self.source_rate[pi] = if mass > 0.0 {
            watts / (mass * phase.heat_cap)
        } else {
            0.0
        };
        Ok(())
    }

    /// The evolving state, for rolling back (FMI get/set state).
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            elapsed: self.elapsed,
            steps: self.steps,
            temp: self.parts.temp.clone(),
            wall_energy: self.wall_energy.clone(),
            heat_source: self.heat_source.clone(),
            external: (0..self.case.phases.len())
                .map(|p| [self.robin_t[p], self.robin_g[p], self.external_energy[p]])
                .collect(),
            kinematics: self.fluid.as_ref().map(|_| {
                let p = &self.parts;
                Kinematics {
                    id: p.id.clone(),
                    x: p.x.clone(),
                    y: p.y.clone(),
                    z: p.z.clone(),
                    vx: p.vx.clone(),
                    vy: p.vy.clone(),
                    vz: p.vz.clone(),
                    rho: p.rho.clone(),
                    pressure: p.pressure.clone(),
                    accel: self.fluid_rates.accel.clone(),
                    drho: self.fluid_rates.drho.clone(),
                    neighbour_reference: self.cells.reference().to_vec(),
                }
            }),
        }
    }

    /// Checks every value of a snapshot with the rules its setters and the case file apply
    /// (a state read back from bytes may have been edited): lengths, temperatures and heat
    /// sources in range, finite energies and times, and for a moving case a permutation of
    /// the particle ids, positions inside the domain and finite kinematics.
    pub fn check_snapshot(&self, s: &Snapshot) -> Result<(), SolverError> {
        let n = self.parts.len();
        if s.temp.len() != n
            || s.wall_energy.len() != self.wall_energy.len()
            || s.heat_source.len() != self.heat_source.len()
        {
            return Err(SolverError::SnapshotMismatch {
                particles: s.temp.len(),
                expected: n,
            });
        }
        let bad = |what: String| Err(SolverError::BadSnapshot(what));
        if !(s.elapsed.is_finite() && s.elapsed >= 0.0) {
            return bad(format!("time since the start {} s", Num(s.elapsed)));
        }
        if let Some((i, t)) = s
            .temp
            .iter()
            .enumerate()
            .find(|(_, t)| !limits::TEMPERATURE.contains(**t))
        {
            return bad(format!(
                "particle {i} at {} K, outside {}",
                Num(*t),
                limits::TEMPERATURE.describe()
            ));
        }
        if let Some(e) = s.wall_energy.iter().find(|e| !e.is_finite()) {
            return bad(format!("a wall energy of {e} J"));
        }
        if let Some(w) = s
            .heat_source
            .iter()
            .find(|w| !limits::HEAT_SOURCE.contains(**w))
        {
            return bad(format!("a heat source of {} W", Num(*w)));
        }
        if s.external.len() != self.case.phases.len() {
            return bad("Robin interfaces of another case".into());
        }
        if let Some([t, g, e]) = s.external.iter().find(|[t, g, e]| {
            !(limits::TEMPERATURE.contains(*t) && limits::CONDUCTANCE.contains(*g) && e.is_finite())
        }) {
            return bad(format!(
                "a Robin interface at {} K, {} W/K, {} J",
                Num(*t),
                Num(*g),
                Num(*e)
            ));
        }
        match (&s.kinematics, &self.fluid) {
            (None, None) => Ok(()),
            (Some(_), None) | (None, Some(_)) => bad(
                "it was taken from a case whose fluid moves differently (kinematics present or missing)"
                    .into(),
            ),
            (Some(k), Some(_)) => {
                let lengths = [
                    k.x.len(),
                    k.y.len(),
                    k.z.len(),
                    k.vx.len(),
                    k.vy.len(),
                    k.vz.len(),
                    k.rho.len(),
                    k.pressure.len(),
                    k.accel.len(),
                    k.drho.len(),
                ];
                if k.id.len() != n || lengths.iter().any(|&l| l != n) {
                    return Err(SolverError::SnapshotMismatch {
                        particles: k.id.len(),
                        expected: n,
                    });
                }
                if !(k.neighbour_reference.is_empty() || k.neighbour_reference.len() == n) {
                    return bad("a neighbour reference of the wrong length".into());
                }
                let mut seen = vec![false; n];
                for &id in &k.id {
                    match seen.get_mut(id as usize) {
                        Some(s) if !*s => *s = true,
                        _ => return bad(format!("particle id {id} out of range or repeated")),
                    }
                }
                let d = &self.case.domain;
                let dim = self.case.simulation.dimension;
                let fluid = self.fluid.as_ref().expect("matched above");
                let mut phase_of = vec![0u16; n];
                for (&id, &ph) in self.parts.id.iter().zip(&self.parts.phase) {
                    phase_of[id as usize] = ph;
                }
                for i in 0..n {
                    let x = [k.x[i], k.y[i], k.z[i]];
                    // Fluid stays in the domain (a run stops when it leaves); a moving wall
                    // may pass its edge but not infinity.
                    let outside = if fluid.is_fluid(phase_of[k.id[i] as usize]) {
                        (0..dim).any(|a| !(x[a] >= d.lo[a] && x[a] <= d.hi[a]))
                    } else {
                        x.iter().any(|c| !c.is_finite())
                    };
                    if outside || (dim == 2 && x[2] != 0.0) {
                        return bad(format!("particle {} at {x:?}, outside the domain", k.id[i]));
                    }
                    let finite = [k.vx[i], k.vy[i], k.vz[i], k.rho[i], k.pressure[i], k.drho[i]]
                        .into_iter()
                        .chain(k.accel[i])
                        .chain(k.neighbour_reference.get(i).copied().unwrap_or_default())
                        .all(f64::is_finite);
                    if !finite || k.rho[i] <= 0.0 {
                        return bad(format!(
                            "particle {} has a non-finite velocity, density, pressure or rate",
                            k.id[i]
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    /// Restores a snapshot taken from a solver of the same case. The snapshot is checked
    /// first ([`Self::check_snapshot`]): a refused one leaves the solver as it was.
    pub fn restore(&mut self, s: &Snapshot) -> Result<(), SolverError> {
        self.check_snapshot(s)?;
        for (pi, &w) in s.heat_source.iter().enumerate() {
            if w != 0.0 || self.heat_source[pi] != 0.0 {
                let name = self.case.phases[pi].name.clone();
                self.set_heat_source(&name, w)?;
            }
        }
        if let Some(k) = &s.kinematics {
            // Put the particles in the saved order, then take the saved state.
            let mut at = vec![usize::MAX; self.parts.len()];
            for (i, &id) in self.parts.id.iter().enumerate() {
                at[id as usize] = i;
            }
            let order: Vec<usize> = k.id.iter().map(|&id| at[id as usize]).collect();
            self.parts.permute(&order);
            let p = &mut self.parts;
            p.x.copy_from_slice(&k.x);
            p.y.copy_from_slice(&k.y);
            p.z.copy_from_slice(&k.z);
            p.vx.copy_from_slice(&k.vx);
            p.vy.copy_from_slice(&k.vy);
            p.vz.copy_from_slice(&k.vz);
            p.rho.copy_from_slice(&k.rho);
            p.pressure.copy_from_slice(&k.pressure);
        }
        self.elapsed = s.elapsed;
        self.steps = s.steps;
        // Snapshots are taken with the energy equation up to date; a run that failed half
        // way may have left some of its time pending.
        (self.energy_lag, self.energy_pending, self.energy_travel) = (0.0, 0, 0.0);
        self.parts.temp.copy_from_slice(&s.temp);
        self.wall_energy.copy_from_slice(&s.wall_energy);
        for (p, [t, g, e]) in s.external.iter().enumerate() {
            (self.robin_t[p], self.robin_g[p], self.external_energy[p]) = (*t, *g, *e);
        }
        if let Some(k) = &s.kinematics {
            self.cells
                .restore_reference(&mut self.parts, &k.neighbour_reference);
            self.fluid_rates.accel.clone_from(&k.accel);
            self.fluid_rates.drho.clone_from(&k.drho);
        }
        self.evaluate();
        Ok(())
    }

    /// Cumulative energy out of each wall phase [J], in the order of [`Monitors::walls`].
    pub fn wall_energies(&self) -> &[f64] {
        &self.wall_energy
    }

    /// Every monitor at the current time.
    pub fn monitors(&self) -> Monitors {
        let surfaces = self.current_surfaces();
        let flows = self.wall_heat_flows(&surfaces);
        let temp = &self.parts.temp;
        let walls = surfaces
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let (t_mean, _, _) = phase_temperatures(&self.parts, s.phase);
                // A dry wall (nothing within a kernel support) has no area, no surface and no
                // surroundings: its flux is 0, its surface its mean temperature and its
                // reference its surface, never NaN.
                let q = if s.area > 0.0 { flows[k] / s.area } else { 0.0 };
                let t_surface = Some(s.t_surface(temp))
                    .filter(|t| t.is_finite())
                    .unwrap_or(t_mean);
                let t_ref = Some(s.t_ref(temp))
                    .filter(|t| t.is_finite())
                    .unwrap_or(t_surface);
                WallMonitor {
                    name: self.case.phases[s.phase as usize].name.clone(),
                    heat_flow: flows[k],
                    energy: self.wall_energy[k],
                    t_mean,
                    t_surface,
                    area: s.area,
                    heat_flux: q,
                    t_ref,
                    // Undefined without a temperature difference: reported as 0 rather than
                    // a NaN that an FMI importer would choke on.
                    htc: if (t_surface - t_ref).abs() > 1e-9 {
                        q / (t_surface - t_ref)
                    } else {
                        0.0
                    },
                    external_energy: self.case.phases[s.phase as usize]
                        .robin
                        .then(|| self.external_energy[s.phase as usize]),
                }
            })
            .collect();
        let fluids = self
            .case
            .phases
            .iter()
            .enumerate()
            .filter(|(_, p)| p.kind == PhaseKind::Fluid)
            .map(|(pi, p)| {
                let (t_mean, t_min, t_max) = phase_temperatures(&self.parts, pi as u16);
                FluidMonitor {
                    name: p.name.clone(),
                    t_mean,
                    t_min,
                    t_max,
                }
            })
            .collect();
        Monitors {
            time: self.time(),
            thermal_energy: self.parts.thermal_energy(),
            stored_energy: self.parts.stored_energy(),
            walls,
            fluids,
        }
    }

    /// Measured explicit stability limit: `2 / lambda_max` of the conduction operator [s].
    pub fn stability_limit(&self, iterations: usize) -> f64 {
        let l = self.pair_list().max_eigenvalue(iterations);
        if l > 0.0 {
            2.0 / l
        } else {
            f64::INFINITY
        }
    }

    /// Largest step that keeps forward Euler a convex combination (maximum principle) [s].
    pub fn positivity_limit(&self) -> f64 {
        let r = self.pair_list().max_row_rate();
        if r > 0.0 {
            1.0 / r
        } else {
            f64::INFINITY
        }
    }

    /// The conduction pair list at the current positions: the stored one of a case at rest,
    /// built anew for a moving case (which keeps none).
    fn pair_list(&self) -> std::borrow::Cow<'_, Conduction> {
        if self.is_moving() && self.case.simulation.energy_transport {
            let sim = &self.case.simulation;
            std::borrow::Cow::Owned(Conduction::build(
                &self.parts,
                &self.cells,
                &self.kernel,
                sim.eta2(),
                self.scale,
            ))
        } else {
            std::borrow::Cow::Borrowed(&self.conduction)
        }
    }

    /// `min(rho cp h^2 / k)` over evolving particles [s].
    pub fn diffusion_time(&self) -> f64 {
        self.diffusion_time
    }
}
