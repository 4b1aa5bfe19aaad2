//! What a solver reports: wall heat flows, monitors, energies, work counters and stability
//! bounds.

use super::Solver;
use crate::case::PhaseKind;
use crate::kernel::Kernel;
use crate::monitors::{
    phase_temperatures, FluidMonitor, Monitors, SurfaceReading, WallMonitor, WallSurface,
};
use crate::physics::energy::Conduction;
use crate::surface_map::{Exchange, MapValues, SurfaceMap};

/// A surface map at one time, posed where its wall is.
pub struct MapFrame<'a> {
    pub map: &'a SurfaceMap,
    /// The mesh's vertices in the wall's current pose.
    pub vertices: Vec<[f64; 3]>,
    /// Instantaneous values (from the current temperatures).
    pub now: MapValues,
    /// Averaged over the window so far (`None` before it opens).
    pub averaged: Option<MapValues>,
}

impl Solver {
    /// Steps the energy equation has taken in this solver (equal to the fluid steps unless
    /// `energy_every > 1` spaces them out; restoring a snapshot does not rewind it).
    pub fn energy_steps(&self) -> u64 {
        self.energy_steps
    }

    /// Neighbour re-sorts so far (a moving case re-sorts once a particle has moved half the
    /// cells' skin).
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

    /// Each wall phase's surface as monitors read it, in the order of `surfaces`, its `heat`
    /// the heat flow out of the wall at the current temperatures [W]:
    /// `Q_w = sum_{j in w} sum_{i not in w} a_ij (T_j - T_i) = -sum_{j in w} cross_j`. A moving
    /// case's surfaces are read at the current positions, without lists.
    pub(super) fn surface_readings(&self) -> Vec<(u16, SurfaceReading)> {
        let energy = self.case.simulation.energy_transport;
        if self.is_moving() {
            let c = self.moving_conduction();
            let heat = |j: usize| if energy { -c.cross_flow(j) } else { 0.0 };
            return self
                .surfaces
                .iter()
                .map(|s| {
                    let r =
                        WallSurface::read(&self.parts, &self.cells, &self.kernel, s.phase, heat);
                    (s.phase, r)
                })
                .collect();
        }
        let temp = &self.parts.temp;
        let heat = |j: usize| {
            if energy {
                -self.conduction.cross_flow(temp, j)
            } else {
                0.0
            }
        };
        self.surfaces
            .iter()
            .map(|s| (s.phase, s.reading(temp, heat)))
            .collect()
    }

    /// Cumulative energy out of each wall phase [J], in the order of [`Monitors::walls`].
    pub fn wall_energies(&self) -> &[f64] {
        &self.wall_energy
    }

    /// Every monitor at the current time.
    pub fn monitors(&self) -> Monitors {
        let walls = self
            .surface_readings()
            .into_iter()
            .enumerate()
            .map(|(k, (phase, s))| {
                let (t_mean, _, _) = phase_temperatures(&self.parts, phase);
                // A dry wall (nothing within a kernel support) has no area, no surface and no
                // surroundings: its flux is 0, its surface its mean temperature and its
                // reference its surface, never NaN.
                let q = if s.area > 0.0 { s.heat / s.area } else { 0.0 };
                let t_surface = Some(s.t_surface)
                    .filter(|t| t.is_finite())
                    .unwrap_or(t_mean);
                let t_ref = Some(s.t_ref).filter(|t| t.is_finite()).unwrap_or(t_surface);
                WallMonitor {
                    name: self.case.phases[phase as usize].name.clone(),
                    heat_flow: s.heat,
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
                    external_energy: self.case.phases[phase as usize]
                        .robin
                        .then(|| self.external_energy[phase as usize]),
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
                    particles: self
                        .parts
                        .phase
                        .iter()
                        .filter(|&&q| q as usize == pi)
                        .count(),
                }
            })
            .collect();
        Monitors {
            time: self.time(),
            thermal_energy: self.parts.thermal_energy(),
            // With thermal acceleration, the bulk correction's debt is the fluid's too.
            stored_energy: self
                .parts
                .stored_energy(self.case.simulation.enthalpy_reference)
                + self.bulk_debt(),
            walls,
            fluids,
            holds: self
                .case
                .temperature_regions
                .iter()
                .zip(&self.hold_energy)
                .map(|(r, e)| (r.name.clone(), *e))
                .collect(),
            open: self.open_monitors(),
        }
    }

    /// The open boundaries' monitors (none for a closed case).
    fn open_monitors(&self) -> Vec<(String, f64)> {
        let case = &self.case;
        if case.inlets.is_empty() && case.outlets.is_empty() {
            return Vec::new();
        }
        let mut v: Vec<(String, f64)> = case
            .phases
            .iter()
            .enumerate()
            .filter(|(_, p)| p.kind == PhaseKind::Fluid)
            .map(|(pi, p)| (format!("{}.mass", p.name), self.phase_mass(pi)))
            .collect();
        for (i, f) in case.inlets.iter().zip(&self.inlet_flows) {
            v.push((format!("{}.M", i.name), f.mass));
            v.push((format!("{}.H_total", i.name), f.energy));
        }
        for (o, f) in case.outlets.iter().zip(&self.outlet_flows) {
            v.push((format!("{}.M", o.name), f.mass));
            v.push((format!("{}.H_total", o.name), f.energy));
        }
        v
    }

    /// Builds the surface maps of the case on the walls' drawn poses (the poses their meshes
    /// were placed in).
    pub(super) fn build_maps(&mut self) {
        let outputs = self.case.surface_outputs.clone();
        let radius = self.kernel.support();
        let dx = self.case.simulation.dx;
        self.maps = outputs
            .into_iter()
            .map(|o| {
                let p = &self.parts;
                let moving = self.case.phases[o.phase].motion.is_some()
                    && !self.initial_positions.is_empty();
                let members: Vec<(u32, [f64; 3])> = (0..p.len())
                    .filter(|&i| p.phase[i] as usize == o.phase)
                    .map(|i| {
                        let id = p.id[i];
                        let x = if moving {
                            self.initial_positions[id as usize]
                        } else {
                            p.position(i)
                        };
                        (id, x)
                    })
                    .collect();
                SurfaceMap::build(o, &members, radius, 0.5 * dx)
            })
            .collect();
    }

    /// Heat out of particle `i` into other phases, its conductance to them and its
    /// temperature, at the current temperatures; `cross` from a sweep already made, if given.
    /// The direction its partners lie in is turned back to the wall's reference pose, where
    /// its map was built.
    fn exchange(&self, i: usize, cross: Option<f64>) -> Exchange {
        let p = &self.parts;
        let e = if self.is_moving() {
            self.moving_conduction().cross_exchange(i)
        } else {
            let xi = p.position(i);
            self.conduction
                .cross_exchange(&p.temp, i, |j| self.cells.displacement(p.position(j), xi))
        };
        let pose = self.wall_poses.get(p.phase[i] as usize).copied().flatten();
        Exchange {
            heat_out: -cross.unwrap_or(e.heat_in),
            conductance: e.conductance,
            temp: p.temp[i],
            toward: pose.map_or(e.toward, |pose| pose.unturn(e.toward)),
        }
    }

    /// Adds the energy step just swept (over `[t - dt, t]`, from the temperatures before it
    /// and its `cross` flows: the same terms the wall energies take) to each map's averages.
    pub(super) fn accumulate_maps(&mut self, dt: f64) {
        if self.maps.is_empty() {
            return;
        }
        let t = self.time();
        let mut maps = std::mem::take(&mut self.maps);
        for m in &mut maps {
            let (w0, w1) = m.output.average;
            if t <= w0 || t - dt >= w1 {
                continue;
            }
            let phase = m.output.phase as u16;
            m.accumulate_step(
                &self.parts.id,
                |i| (self.parts.phase[i] == phase).then(|| self.exchange(i, Some(self.cross[i]))),
                t - dt,
                t,
            );
        }
        self.maps = maps;
    }

    /// Every surface map now: posed meshes, instantaneous and averaged values.
    pub fn surface_maps(&self) -> Vec<MapFrame<'_>> {
        self.maps
            .iter()
            .map(|m| {
                let phase = m.output.phase as u16;
                let sums = m.gather(&self.parts.id, |i| {
                    (self.parts.phase[i] == phase).then(|| self.exchange(i, None))
                });
                let pose = self.wall_poses.get(m.output.phase).copied().flatten();
                let vertices = m
                    .output
                    .mesh
                    .vertices
                    .iter()
                    .map(|&v| pose.map_or(v, |p| p.place(v)))
                    .collect();
                MapFrame {
                    map: m,
                    vertices,
                    now: m.values(&sums),
                    averaged: m.averaged(),
                }
            })
            .collect()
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
        // A moving case keeps no pair list: its rows summed from the neighbour search (a list
        // built for this would hold 12 bytes a pair, several times the case's own memory).
        let r = if self.is_moving() && self.case.simulation.energy_transport {
            self.moving_conduction().max_row_rate()
        } else {
            self.conduction.max_row_rate()
        };
        if r > 0.0 {
            1.0 / r
        } else {
            f64::INFINITY
        }
    }

    /// The conduction pair list at the current positions: the stored one of a case at rest,
    /// built anew for a moving case (which keeps none).
    pub(super) fn pair_list(&self) -> std::borrow::Cow<'_, Conduction> {
        if self.is_moving() && self.case.simulation.energy_transport {
            let sim = &self.case.simulation;
            std::borrow::Cow::Owned(Conduction::build(
                &self.parts,
                &self.cells,
                &self.kernel,
                sim.eta2(),
                self.scale,
                None,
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
