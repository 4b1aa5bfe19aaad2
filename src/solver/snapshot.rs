//! The evolving state of a solver, taken and restored bit for bit (FMU states, rollback),
//! and checked value by value before it is restored.

use super::{Solver, SolverError};
use crate::limits;
use crate::Num;

/// Positions, velocities and densities of moving particles, in the solver's particle order
/// (identified by particle id).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Kinematics {
    pub id: Vec<u32>,
    /// Each particle's phase and mass [kg], and the inlet whose buffer it is in (`k + 1`; 0:
    /// none): with inlets and outlets the particles are not those the case generates.
    pub phase: Vec<u16>,
    pub mass: Vec<f64>,
    pub buffer: Vec<u16>,
    /// The id the next particle that enters gets.
    pub next_id: u32,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vz: Vec<f64>,
    pub rho: Vec<f64>,
    pub pressure: Vec<f64>,
    /// The accelerations of the last force evaluation, which the next step starts from (they
    /// were computed with half-step velocities, so they cannot be recomputed from the rest).
    pub accel: Vec<[f64; 3]>,
    /// The last density rates. A step computes its own before it uses them, so these only
    /// keep the state format (version 3) as it was.
    pub drho: Vec<f64>,
    /// Positions at which the particles were last sorted into cells: a restored state sorts
    /// them into the same cells, so the search finds the same neighbours in the same order
    /// and the run continues bit for bit.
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
    /// The surface maps' time integrals so far (their averages), in the case's order.
    pub surface_integrals: Vec<crate::surface_map::Integrals>,
    /// Per phase, the speed of a rotating wall as set from outside.
    pub spins: Vec<Option<super::Spin>>,
    /// The body force on a moving fluid [m/s^2], as set from outside.
    pub gravity: Option<[f64; 3]>,
    /// Per temperature region: the temperature it holds [K] and the heat it has given [J].
    pub holds: Vec<[f64; 2]>,
    /// Per inlet: its setting and what it has delivered; per outlet: what has left.
    pub inlets: Vec<super::InletFlow>,
    pub outlets: Vec<super::OutletFlow>,
    /// The flow's own time since the start [s] (the physical time over the thermal
    /// acceleration) and, per phase, the bulk correction of a fluid.
    pub flow_elapsed: f64,
    pub bulk: Vec<super::Bulk>,
}

impl Solver {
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
                    phase: p.phase.clone(),
                    mass: p.mass.clone(),
                    buffer: p.buffer.clone(),
                    next_id: p.next_id,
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
            surface_integrals: self.maps.iter().map(|m| m.integrals.clone()).collect(),
            spins: self.spins.clone(),
            gravity: self.gravity(),
            holds: self
                .hold_temp
                .iter()
                .zip(&self.hold_energy)
                .map(|(t, e)| [*t, *e])
                .collect(),
            inlets: self.inlet_flows.clone(),
            outlets: self.outlet_flows.clone(),
            flow_elapsed: self.flow_elapsed,
            bulk: self.bulk.clone(),
        }
    }

    /// Checks every value of a snapshot with the rules its setters and the case file apply
    /// (a state read back from bytes may have been edited): lengths, temperatures and heat
    /// sources in range, finite energies and times, and for a moving case a permutation of
    /// the particle ids, positions inside the domain and finite kinematics.
    pub fn check_snapshot(&self, s: &Snapshot) -> Result<(), SolverError> {
        // With inlets and outlets a moving case's particle count changes: its kinematics
        // say how many it had.
        let n = s
            .kinematics
            .as_ref()
            .map_or(self.parts.len(), |k| k.id.len());
        if s.temp.len() != n
            || s.wall_energy.len() != self.wall_energy.len()
            || s.heat_source.len() != self.heat_source.len()
        {
            return Err(SolverError::SnapshotMismatch {
                particles: s.temp.len(),
                expected: self.parts.len(),
            });
        }
        let bad = |what: String| Err(SolverError::BadSnapshot(what));
        if s.inlets.len() != self.inlet_flows.len() || s.outlets.len() != self.outlet_flows.len() {
            return bad("inlets or outlets of another case".into());
        }
        if let Some(f) = s.inlets.iter().find(|f| !f.is_valid()) {
            return bad(format!("an inlet at {f:?}"));
        }
        for (k, f) in s.inlets.iter().enumerate() {
            if let Some(why) = super::open::feed_refused(&self.case, k, f.mass_flow) {
                return bad(format!(
                    "inlet {:?} feeding {} kg/s: {why}",
                    self.case.inlets[k].name,
                    Num(f.mass_flow)
                ));
            }
        }
        if let Some(f) = s.outlets.iter().find(|f| !f.is_valid()) {
            return bad(format!("an outlet at {f:?}"));
        }
        if !(s.elapsed.is_finite() && s.elapsed >= 0.0) {
            return bad(format!("time since the start {} s", Num(s.elapsed)));
        }
        if !(s.flow_elapsed.is_finite()
            && s.flow_elapsed >= 0.0
            && s.flow_elapsed <= s.elapsed * (1.0 + 1e-12))
            || (self.accel == 1.0 && s.flow_elapsed != s.elapsed)
        {
            return bad(format!(
                "flow time {} s for {} s of physical time at a thermal acceleration of {}",
                Num(s.flow_elapsed),
                Num(s.elapsed),
                Num(self.accel)
            ));
        }
        if s.bulk.len() != self.bulk.len()
            || s.bulk.iter().any(|b| {
                let drains = b.drains.iter().flat_map(|d| [d.share, d.per_kg, d.temp]);
                ![b.reference, b.debt, b.loss_rate, b.held_share]
                    .into_iter()
                    .chain([b.fed, b.drained, b.pending, b.open_flow, b.open_virtual])
                    .chain(drains)
                    .all(f64::is_finite)
                    || b.fed < 0.0
                    || b.drained < 0.0
                    || b.pending < 0.0
                    || b.drains.len() > self.outlet_flows.len()
            })
            || (self.accel == 1.0 && s.bulk.iter().any(|b| b.debt != 0.0))
        {
            return bad("a bulk correction of another case, or not finite".into());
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
        let same_kind = s.spins.len() == self.spins.len()
            && s.spins
                .iter()
                .zip(&self.spins)
                .all(|(a, b)| a.is_some() == b.is_some());
        if !same_kind || s.gravity.is_some() != self.fluid.is_some() {
            return bad("rotating walls or a fluid of another case".into());
        }
        if let Some(spin) = s.spins.iter().flatten().find(|sp| !sp.is_valid()) {
            return bad(format!("a wall spin {spin:?}"));
        }
        if let Some(g) = s
            .gravity
            .filter(|g| g.iter().any(|x| !limits::GRAVITY.contains(*x)))
        {
            return bad(format!(
                "gravity {g:?} m/s^2, outside {}",
                limits::GRAVITY.describe()
            ));
        }
        if s.holds.len() != self.hold_temp.len() {
            return bad("temperature regions of another case".into());
        }
        if let Some([t, e]) = s
            .holds
            .iter()
            .find(|[t, e]| !(limits::TEMPERATURE.contains(*t) && e.is_finite()))
        {
            return bad(format!(
                "a temperature region at {} K, {} J",
                Num(*t),
                Num(*e)
            ));
        }
        if s.surface_integrals.len() != self.maps.len() {
            return bad("surface maps of another case".into());
        }
        for (m, i) in self.maps.iter().zip(&s.surface_integrals) {
            let n = m.area.len();
            let sized = i.heat.is_empty() || i.heat.len() == n;
            if !(sized && i.excess.len() == i.heat.len() && i.surface.len() == i.heat.len()) {
                return bad(format!("a surface map of {} triangles", i.heat.len()));
            }
            let all = i.heat.iter().chain(&i.excess).chain(&i.surface);
            if !(i.time.is_finite() && i.time >= 0.0) || all.clone().any(|x| !x.is_finite()) {
                return bad(format!(
                    "surface map {:?} with non-finite integrals",
                    m.output.name
                ));
            }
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
            (Some(k), Some(fluid)) => {
                let lengths = [
                    k.phase.len(),
                    k.mass.len(),
                    k.buffer.len(),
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
                let open = !(self.case.inlets.is_empty() && self.case.outlets.is_empty());
                if lengths.iter().any(|&l| l != n) {
                    return bad(format!(
                        "its per-particle arrays have {lengths:?} entries for {n} particle ids"
                    ));
                }
                if !open && n != self.parts.len() {
                    return Err(SolverError::SnapshotMismatch {
                        particles: n,
                        expected: self.parts.len(),
                    });
                }
                if !(k.neighbour_reference.is_empty() || k.neighbour_reference.len() == n) {
                    return bad("a neighbour reference of the wrong length".into());
                }
                let mut ids = k.id.clone();
                ids.sort_unstable();
                if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
                    return bad(format!("particle id {} repeated", w[0]));
                }
                if let Some(&last) = ids.last().filter(|&&l| l >= k.next_id) {
                    return bad(format!(
                        "particle id {last} at or past the next id {}",
                        k.next_id
                    ));
                }
                let phases = self.case.phases.len();
                if let Some(i) = (0..n).find(|&i| k.phase[i] as usize >= phases) {
                    return bad(format!("particle {} of phase {}", k.id[i], k.phase[i]));
                }
                // Walls neither enter nor leave: the state's are this solver's.
                let walls = |ids: &[u32], ph: &[u16]| {
                    let mut w: Vec<(u32, u16)> = ids
                        .iter()
                        .zip(ph)
                        .filter(|(_, &p)| !fluid.is_fluid(p))
                        .map(|(&i, &p)| (i, p))
                        .collect();
                    w.sort_unstable();
                    w
                };
                if walls(&k.id, &k.phase) != walls(&self.parts.id, &self.parts.phase) {
                    return bad("wall particles of another case".into());
                }
                for i in (0..n).filter(|&i| fluid.is_fluid(k.phase[i])) {
                    let tag = k.buffer[i] as usize;
                    let tag_ok = tag == 0
                        || self
                            .case
                            .inlets
                            .get(tag - 1)
                            .is_some_and(|inlet| inlet.phase == k.phase[i] as usize);
                    if !(k.mass[i].is_finite() && k.mass[i] > 0.0 && tag_ok) {
                        return bad(format!(
                            "fluid particle {} of mass {} kg in buffer {tag}",
                            k.id[i],
                            Num(k.mass[i])
                        ));
                    }
                }
                if let Some(i) = (0..n).find(|&i| !fluid.is_fluid(k.phase[i]) && k.buffer[i] != 0) {
                    return bad(format!("wall particle {} in an inlet's buffer", k.id[i]));
                }
                let d = &self.case.domain;
                let dim = self.case.simulation.dimension;
                for i in 0..n {
                    let x = [k.x[i], k.y[i], k.z[i]];
                    // Fluid stays in the domain (a run stops when it leaves); a moving wall
                    // may pass its edge but not infinity.
                    let outside = if fluid.is_fluid(k.phase[i]) {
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
            // The saved particles, in the saved order: materials from their phases (as the
            // case generates them), the rest from the state.
            let phases = &self.case.phases;
            self.parts = crate::particles::Particles {
                dimension: self.parts.dimension,
                x: k.x.clone(),
                y: k.y.clone(),
                z: k.z.clone(),
                phase: k.phase.clone(),
                id: k.id.clone(),
                mass: k.mass.clone(),
                rho: k.rho.clone(),
                phase_heat_cap: phases.iter().map(|p| p.heat_cap).collect(),
                phase_heat_cond: phases.iter().map(|p| p.heat_cond).collect(),
                temp: s.temp.clone(),
                temp_rate: vec![0.0; k.id.len()],
                evolve: k
                    .phase
                    .iter()
                    .map(|&p| phases[p as usize].evolve_temp)
                    .collect(),
                vx: k.vx.clone(),
                vy: k.vy.clone(),
                vz: k.vz.clone(),
                pressure: k.pressure.clone(),
                buffer: k.buffer.clone(),
                next_id: k.next_id,
            };
            let n = k.id.len();
            self.cross.resize(n, 0.0);
            self.temp_next.resize(n, 0.0);
            self.resort = false;
        }
        self.elapsed = s.elapsed;
        self.flow_elapsed = s.flow_elapsed;
        self.bulk.clone_from(&s.bulk);
        self.steps = s.steps;
        // Snapshots are taken with the energy equation up to date; a run that failed half
        // way may have left some of its time pending.
        (self.energy_lag, self.energy_pending, self.energy_travel) = (0.0, 0, 0.0);
        self.parts.temp.copy_from_slice(&s.temp);
        self.inlet_flows.clone_from(&s.inlets);
        self.outlet_flows.clone_from(&s.outlets);
        self.wall_energy.copy_from_slice(&s.wall_energy);
        for (m, i) in self.maps.iter_mut().zip(&s.surface_integrals) {
            m.integrals.clone_from(i);
        }
        self.spins.clone_from(&s.spins);
        for (k, [t, e]) in s.holds.iter().enumerate() {
            (self.hold_temp[k], self.hold_energy[k]) = (*t, *e);
        }
        if let (Some(f), Some(g)) = (&mut self.fluid, s.gravity) {
            f.gravity = g;
        }
        for (p, [t, g, e]) in s.external.iter().enumerate() {
            (self.robin_t[p], self.robin_g[p], self.external_energy[p]) = (*t, *g, *e);
        }
        if let Some(k) = &s.kinematics {
            self.cells
                .restore_reference(&mut self.parts, &k.neighbour_reference);
            self.fluid_rates.accel.clone_from(&k.accel);
            self.fluid_rates.drho.clone_from(&k.drho);
            self.held_faces = std::sync::OnceLock::new();
        }
        self.evaluate();
        Ok(())
    }
}
