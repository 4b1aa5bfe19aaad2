//! Open boundaries: inlets feed particles through a buffer on their patch's lattice, outlets
//! take particles out, and both count the mass and enthalpy they move, so that the energy
//! budget `d(stored)/dt = walls + inlets - outlets + sources` closes to round-off.
//!
//! An inlet's buffer is `layers` rows of particles of its fluid just upstream of its plane,
//! all moving at the inlet's speed along its normal (their velocity is imposed, their density
//! follows continuity like any fluid particle's, so the fluid beyond the plane feels a buffer
//! as more fluid). When a buffer particle crosses the plane it joins the flow, and a new one
//! takes its place `layers` spacings behind it: the rows stay on the patch's lattice, so a jet
//! keeps its spacing. New particles enter the buffer at the inlet's temperature; in the
//! buffer they conduct like any fluid particle (the buffer is the last stretch of the feed
//! pipe: heat the fluid conducts upstream into it comes back with the flow), so the inlet's
//! enthalpy flow is exactly `mdot cp (T_in - T_ref)` of the particles it creates.

use super::{Solver, SolverError};
use crate::case::{Case, CaseError, Inlet};
use crate::particles::Particles;
use crate::Num;

/// What an inlet is set to, and what it has delivered since the start.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InletFlow {
    /// Mass flow [kg/s] and temperature [K] as set (the FMI inputs `I.mdot`, `I.T`).
    pub mass_flow: f64,
    pub temperature: f64,
    /// Mass that has crossed the plane [kg], particles that have, and the enthalpy of the
    /// particles the inlet has created, `m cp (T_in - T_ref)` [J]. Mass and enthalpy are
    /// physical: with thermal acceleration `S` the through-flow (what also drains) counts `S`
    /// times, the rest (what fills the model) once; `particles` are the flow's.
    pub mass: f64,
    pub particles: u64,
    pub energy: f64,
}

/// What has left through an outlet since the start.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OutletFlow {
    /// Mass [kg], particles, sum of m T [kg K] and energy m cp (T - T_ref) [J]; physical as
    /// an inlet's are (the through-flow `S` times), `particles` the flow's.
    pub mass: f64,
    pub particles: u64,
    pub mass_temp: f64,
    pub energy: f64,
}

impl InletFlow {
    pub fn of(inlet: &Inlet) -> Self {
        InletFlow {
            mass_flow: inlet.mass_flow,
            temperature: inlet.temperature,
            mass: 0.0,
            particles: 0,
            energy: 0.0,
        }
    }

    pub fn is_valid(&self) -> bool {
        crate::limits::MASS_FLOW.contains(self.mass_flow)
            && crate::limits::TEMPERATURE.contains(self.temperature)
            && self.mass.is_finite()
            && self.mass >= 0.0
            && self.energy.is_finite()
    }
}

impl OutletFlow {
    pub fn is_valid(&self) -> bool {
        self.mass.is_finite()
            && self.mass >= 0.0
            && self.mass_temp.is_finite()
            && self.energy.is_finite()
    }
}

/// A particle's position in a message.
fn position_text(p: [f64; 3], dim: usize) -> String {
    p[..dim]
        .iter()
        .map(|v| format!("{v:.6e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Adds a particle at `x` to the buffer of inlet `k`, at temperature `temp`, with the
/// lattice volume dx^d; returns its index.
fn push_buffer(case: &Case, parts: &mut Particles, k: usize, x: [f64; 3], temp: f64) -> usize {
    let inlet = &case.inlets[k];
    let sim = &case.simulation;
    let volume = sim.dx.powi(sim.dimension as i32);
    parts.push_of_phase(x, inlet.phase, &case.phases[inlet.phase], volume, temp);
    let j = parts.len() - 1;
    parts.buffer[j] = k as u16 + 1;
    j
}

/// Adds each inlet's buffer to the generated particles. A buffer that overlaps a particle
/// already there (a wall, the fluid, another inlet's buffer: closer than dx/2) or lies in an
/// outlet is an error that names the inlet and what it meets.
pub(super) fn add_buffers(case: &Case, parts: &mut Particles) -> Result<(), CaseError> {
    let sim = &case.simulation;
    let (dx, dim) = (sim.dx, sim.dimension);
    // An outlet takes out fluid: a wall inside one is a misplaced box.
    for (k, o) in case.outlets.iter().enumerate() {
        let wall = (0..parts.len()).find(|&i| {
            case.phases[parts.phase[i] as usize].kind.is_wall()
                && o.contains(parts.position(i), dim)
        });
        if let Some(i) = wall {
            let p = parts.position(i);
            return Err(case.invalid(
                &format!("outlet[{k}]"),
                format!(
                    "its box overlaps wall {:?} (a particle at ({})): an outlet holds only \
                     where fluid leaves, clear of walls",
                    case.phases[parts.phase[i] as usize].name,
                    position_text(p, dim)
                ),
            ));
        }
    }
    let out_of_memory = |k: usize, n: usize| {
        case.invalid(
            &format!("inlet[{k}]"),
            format!("cannot allocate its buffer of {n} particles: the machine is out of memory"),
        )
    };
    // Particles already there, hashed by their lattice cell (dx wide), so that each buffer
    // particle looks at its own and the neighbouring cells only.
    let cell = |x: [f64; 3]| [0, 1, 2].map(|a| (x[a] / dx).floor() as i64);
    let mut cells: Vec<([i64; 3], u32)> = Vec::new();
    let total: usize = case
        .inlets
        .iter()
        .map(|i| i.slot_count(dx, dim) * i.layers as usize)
        .sum();
    cells
        .try_reserve(parts.len() + total)
        .map_err(|_| out_of_memory(0, total))?;
    cells.extend((0..parts.len()).map(|i| (cell(parts.position(i)), i as u32)));
    cells.sort_unstable();
    parts
        .try_reserve(total)
        .map_err(|_| out_of_memory(0, total))?;
    let limit = case.limits.max_particles;
    for (k, inlet) in case.inlets.iter().enumerate() {
        let n = inlet.slot_count(dx, dim) * inlet.layers as usize;
        let mut rows = Vec::new();
        rows.try_reserve(n).map_err(|_| out_of_memory(k, n))?;
        for s in inlet.slots(dx, dim) {
            for l in 0..inlet.layers {
                let back = (l as f64 + 0.5) * dx;
                rows.push([0, 1, 2].map(|a| s[a] - back * inlet.normal[a]));
            }
        }
        // Counted where set-up ends, before a step: the case's own limit, not inflow.
        if (parts.len() + rows.len()) as u64 > limit {
            return Err(case.invalid(
                &format!("inlet[{k}]"),
                format!(
                    "its buffer of {} particles brings the model to {} particles at set-up, \
                     past limits.max_particles = {limit}: a smaller patch, fewer layers or a \
                     coarser dx (or raise the limit)",
                    rows.len(),
                    parts.len() + rows.len()
                ),
            ));
        }
        let near = |x: [f64; 3]| -> Option<usize> {
            let c = cell(x);
            let reach = |a: usize| if a < dim { -1..=1 } else { 0..=0 };
            for di in reach(0) {
                for dj in reach(1) {
                    for dk in reach(2) {
                        let key = [c[0] + di, c[1] + dj, c[2] + dk];
                        let from = cells.partition_point(|e| e.0 < key);
                        for &(ck, i) in &cells[from..] {
                            if ck != key {
                                break;
                            }
                            let p = parts.position(i as usize);
                            let d2: f64 = (0..3).map(|a| (p[a] - x[a]).powi(2)).sum();
                            if d2 < 0.25 * dx * dx {
                                return Some(i as usize);
                            }
                        }
                    }
                }
            }
            None
        };
        if let Some(i) = rows.iter().find_map(|x| near(*x)) {
            let p = parts.position(i);
            return Err(case.invalid(
                &format!("inlet[{k}]"),
                format!(
                    "its buffer ({} layers upstream of the plane) overlaps a particle of phase \
                     {:?} at ({}): leave the nozzle open for {} layers of dx = {} m behind the \
                     inlet plane",
                    inlet.layers,
                    case.phases[parts.phase[i] as usize].name,
                    position_text(p, dim),
                    inlet.layers,
                    Num(dx)
                ),
            ));
        }
        // A buffer inside a region's material sits among its particles even where it is off
        // their lattice (half a spacing off a wall is still inside the wall).
        let inside = rows
            .iter()
            .find_map(|x| crate::geometry::region_holding(case, *x, 0.25 * dx).map(|r| (r, *x)));
        if let Some((r, x)) = inside {
            let phase = case.regions[r]
                .phase
                .map_or("(from its file)".to_string(), |p| {
                    format!("{:?}", case.phases[p].name)
                });
            return Err(case.invalid(
                &format!("inlet[{k}]"),
                format!(
                    "its buffer ({} layers upstream of the plane) lies inside region[{r}] \
                     (phase {phase}) at ({}): the buffer must lie in open space, in the nozzle \
                     or above the fluid, not inside a wall or the fluid",
                    inlet.layers,
                    position_text(x, dim)
                ),
            ));
        }
        if let Some(o) = case
            .outlets
            .iter()
            .find(|o| rows.iter().any(|x| o.contains(*x, dim)))
        {
            return Err(case.invalid(
                &format!("inlet[{k}]"),
                format!(
                    "its buffer lies in outlet {:?}, which would take it out as it is fed",
                    o.name
                ),
            ));
        }
        for x in rows {
            let j = push_buffer(case, parts, k, x, inlet.temperature);
            cells.push((cell(x), j as u32));
        }
        // The next inlet's buffer must clear this one's too.
        cells.sort_unstable();
    }
    Ok(())
}

/// Speed of inlet `k` along its normal [m/s]: its mass flow over rho_0 times its lattice area.
pub(super) fn inlet_speed(case: &Case, flows: &[InletFlow], k: usize) -> f64 {
    feed_speed(case, k, flows[k].mass_flow)
}

/// The speed [m/s] at which inlet `k` of `case` feeds `mass_flow` [kg/s].
pub fn feed_speed(case: &Case, k: usize, mass_flow: f64) -> f64 {
    let inlet = &case.inlets[k];
    let sim = &case.simulation;
    inlet.speed(
        mass_flow,
        case.phases[inlet.phase].rho_0,
        sim.dx,
        sim.dimension,
    )
}

/// Why inlet `k` of `case` cannot feed `mass_flow` [kg/s], if it cannot: faster than half the
/// speed of sound (a weakly-compressible fluid cannot carry it).
pub fn feed_refused(case: &Case, k: usize, mass_flow: f64) -> Option<String> {
    let speed = feed_speed(case, k, mass_flow);
    let c0 = case
        .simulation
        .fluid
        .as_ref()
        .map_or(0.0, |f| f.sound_speed);
    (speed > 0.5 * c0).then(|| {
        format!(
            "it enters at {} m/s, above half the speed of sound ({} m/s)",
            Num(speed),
            Num(0.5 * c0)
        )
    })
}

/// Gives every buffer particle its inlet's velocity.
pub(super) fn drive_buffers(case: &Case, flows: &[InletFlow], p: &mut Particles) {
    if case.inlets.is_empty() {
        return;
    }
    let v: Vec<[f64; 3]> = (0..case.inlets.len())
        .map(|k| {
            let s = inlet_speed(case, flows, k);
            case.inlets[k].normal.map(|n| s * n)
        })
        .collect();
    for i in 0..p.len() {
        if let Some(k) = p.buffer[i].checked_sub(1) {
            [p.vx[i], p.vy[i], p.vz[i]] = v[k as usize];
        }
    }
}

impl Solver {
    /// After the drift: buffer particles past their inlet's plane join the flow and are
    /// replaced behind the buffer; fluid particles in an outlet leave. Returns whether the
    /// particles changed (the cells must be rebuilt).
    pub(super) fn exchange_open(&mut self) -> bool {
        if self.case.inlets.is_empty() && self.case.outlets.is_empty() {
            return false;
        }
        let dim = self.case.simulation.dimension;
        let dx = self.case.simulation.dx;
        let t_ref = self.case.simulation.enthalpy_reference;
        let mut changed = false;
        // Inlets: crossings, and one new particle behind the buffer for each.
        let crossing: Vec<usize> = (0..self.parts.len())
            .filter(|&i| {
                self.parts.buffer[i].checked_sub(1).is_some_and(|k| {
                    let inlet = &self.case.inlets[k as usize];
                    let x = self.parts.position(i);
                    let s: f64 = (0..3)
                        .map(|a| (x[a] - inlet.center[a]) * inlet.normal[a])
                        .sum();
                    s >= 0.0
                })
            })
            .collect();
        if !crossing.is_empty() {
            if let Err(e) = self.make_room(crossing.len()) {
                // The step reports it; nothing joins the flow meanwhile.
                self.growth_refused = Some(e);
                return false;
            }
        }
        for i in crossing {
            let k = usize::from(self.parts.buffer[i] - 1);
            let inlet = &self.case.inlets[k];
            let x = self.parts.position(i);
            self.parts.buffer[i] = 0;
            let mass = self.parts.mass[i];
            let flow = &mut self.inlet_flows[k];
            flow.mass += mass;
            flow.particles += 1;
            let back = inlet.layers as f64 * dx;
            let at = [0, 1, 2].map(|a| x[a] - back * inlet.normal[a]);
            let t_in = flow.temperature;
            let v = self.parts.velocity(i);
            let phase = inlet.phase;
            let j = push_buffer(&self.case, &mut self.parts, k, at, t_in);
            let energy = self.parts.capacity(j) * (t_in - t_ref);
            self.inlet_flows[k].energy += energy;
            [self.parts.vx[j], self.parts.vy[j], self.parts.vz[j]] = v;
            // Physical time: the through-flow S times (see acceleration.rs).
            self.count_open(phase, mass, energy, None);
            changed = true;
        }
        // Outlets: fluid particles (not buffers) inside leave.
        if !self.case.outlets.is_empty() {
            let fluid = self
                .fluid
                .as_ref()
                .expect("open boundaries need a moving fluid");
            let is_fluid: Vec<bool> = (0..self.case.phases.len())
                .map(|ph| fluid.is_fluid(ph as u16))
                .collect();
            let mut i = 0;
            while i < self.parts.len() {
                let p = &self.parts;
                let x = p.position(i);
                let out = (p.buffer[i] == 0 && is_fluid[p.phase[i] as usize])
                    .then(|| self.case.outlets.iter().position(|o| o.contains(x, dim)))
                    .flatten();
                let Some(o) = out else {
                    i += 1;
                    continue;
                };
                let (m, t, phase) = (p.mass[i], p.temp[i], p.phase[i] as usize);
                let per_kg = p.heat_cap(i) * (t - t_ref);
                let flow = &mut self.outlet_flows[o];
                flow.mass += m;
                flow.particles += 1;
                flow.mass_temp += m * t;
                flow.energy += m * per_kg;
                self.parts.swap_remove(i);
                self.count_open(phase, m, m * per_kg, Some((o, per_kg, t)));
                changed = true;
            }
        }
        if changed {
            let n = self.parts.len();
            self.cross.resize(n, 0.0);
            self.temp_next.resize(n, 0.0);
        }
        changed
    }

    /// Room for `more` particles, within `limits.max_bytes` and fallibly: the bytes a particle
    /// costs are the solver's own (everything it holds per particle, over the particles), so
    /// the budget holds as the model grows.
    fn make_room(&mut self, more: usize) -> Result<(), SolverError> {
        let n = self.parts.len();
        let fixed = self.meshes_bytes() as f64;
        let per = (self.bytes() as f64 - fixed).max(0.0) / n.max(1) as f64;
        let bytes = (n + more) as f64 * per + fixed;
        let limit = self.case.limits.max_bytes;
        if bytes > limit as f64 {
            return Err(SolverError::TooManyBytes {
                time: self.time(),
                count: n + more,
                bytes,
                limit,
            });
        }
        let time = self.time();
        let oom = |_| SolverError::OutOfMemory {
            time,
            count: n + more,
        };
        self.parts.try_reserve(more).map_err(oom)?;
        self.cross.try_reserve(more).map_err(oom)?;
        self.temp_next.try_reserve(more).map_err(oom)
    }

    /// Sets inlet `name`'s mass flow [kg/s] (from the next step on). Refused: NaN, a
    /// negative flow, and a flow whose speed would exceed half the speed of sound.
    pub fn set_inlet_flow(&mut self, name: &str, mass_flow: f64) -> Result<(), SolverError> {
        let k = self.inlet_index(name)?;
        let bad = |why: String| SolverError::BadOperatingPoint {
            what: format!("mass flow {} kg/s of inlet {name:?}", Num(mass_flow)),
            why,
        };
        crate::limits::MASS_FLOW.check(mass_flow).map_err(bad)?;
        if let Some(why) = feed_refused(&self.case, k, mass_flow) {
            return Err(bad(why));
        }
        self.inlet_flows[k].mass_flow = mass_flow;
        Ok(())
    }

    /// Sets the temperature of what inlet `name` feeds [K].
    pub fn set_inlet_temperature(&mut self, name: &str, t: f64) -> Result<(), SolverError> {
        let k = self.inlet_index(name)?;
        super::check_temperature(name, t)?;
        self.inlet_flows[k].temperature = t;
        Ok(())
    }

    fn inlet_index(&self, name: &str) -> Result<usize, SolverError> {
        self.case
            .inlets
            .iter()
            .position(|i| i.name == name)
            .ok_or_else(|| SolverError::UnknownPhase(name.to_string()))
    }

    /// Each inlet's setting and totals since the start, in the case's order.
    pub fn inlet_flows(&self) -> &[InletFlow] {
        &self.inlet_flows
    }

    /// What has left through each outlet since the start, in the case's order.
    pub fn outlet_flows(&self) -> &[OutletFlow] {
        &self.outlet_flows
    }

    /// Mass of fluid phase `phase` in the simulation [kg] (buffers included).
    pub fn phase_mass(&self, phase: usize) -> f64 {
        let p = &self.parts;
        (0..p.len())
            .filter(|&i| p.phase[i] as usize == phase)
            .map(|i| p.mass[i])
            .sum()
    }
}
