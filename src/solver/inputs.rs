//! Values set from outside between steps (wall and fluid temperatures, heat sources, Robin
//! interfaces), each checked against its physical range.

use super::{check_temperature, Solver, SolverError};
use crate::case::PhaseKind;
use crate::limits;

impl Solver {
    pub(super) fn phase_named(&self, name: &str) -> Result<usize, SolverError> {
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
            .map(|i| g * self.robin_weight(p.id[i]) * (t_ext - p.temp[i]))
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
}
