//! Values set from outside between steps (wall and fluid temperatures, heat sources, Robin
//! interfaces), each checked against its physical range.

use super::{check_temperature, Solver, SolverError};
use crate::case::{Motion, PhaseKind, RigidPose};
use crate::limits;

/// The speed of a rotating wall over time, as set from outside: from `t0` (angle `angle0`,
/// speed `omega0`) it ramps at `alpha` until `t1` and holds after. The case's rotation is the
/// spin that never ramps (angle 0 at its start time).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spin {
    pub t0: f64,
    pub angle0: f64,
    pub omega0: f64,
    pub alpha: f64,
    pub t1: f64,
}

impl Spin {
    /// The spin of a case's rotation (`None` for other motions).
    pub fn of(m: Option<&Motion>) -> Option<Spin> {
        match m? {
            Motion::Rotation { omega, start, .. } => Some(Spin {
                t0: *start,
                angle0: 0.0,
                omega0: *omega,
                alpha: 0.0,
                t1: *start,
            }),
            _ => None,
        }
    }

    /// Angle [rad], speed [rad/s] and angular acceleration [rad/s^2] at time `t`.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let ramp = (t.min(self.t1) - self.t0).max(0.0);
        let angle = self.angle0 + self.omega0 * ramp + 0.5 * self.alpha * ramp * ramp;
        let omega = self.omega0 + self.alpha * ramp;
        if t <= self.t0 {
            // Before the first ramp (a case's rotation before its start): the speed it had.
            (self.angle0 + self.omega0 * (t - self.t0), self.omega0, 0.0)
        } else if t < self.t1 {
            (angle, omega, self.alpha)
        } else {
            (angle + omega * (t - self.t1), omega, 0.0)
        }
    }

    /// The pose of rotation `m` at `t` with this spin.
    pub fn pose(&self, m: &Motion, t: f64) -> RigidPose {
        let mut p = m.pose(t);
        (p.angle, p.omega, p.alpha) = self.at(t);
        p
    }

    /// The speed the spin holds once its ramp is over [rad/s].
    pub fn target(&self) -> f64 {
        self.omega0 + self.alpha * (self.t1 - self.t0)
    }

    /// Finite, with its ramp forward in time (what a restored state must hold).
    pub fn is_valid(&self) -> bool {
        [self.t0, self.angle0, self.omega0, self.alpha, self.t1]
            .iter()
            .all(|x| x.is_finite())
            && self.t1 >= self.t0
    }
}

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
        self.rebase_bulk();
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
            watts / (mass * phase.heat_cap) * self.speedup[pi]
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
    /// the sum of `G_i (T_ext - T_i)` over its face (`G_i`: `Solver::robin_conductance`).
    pub fn external_heat_flow(&self, pi: usize) -> f64 {
        let p = &self.parts;
        let t_ext = self.robin_t[pi];
        (0..p.len())
            .filter(|&i| p.phase[i] as usize == pi)
            .map(|i| self.robin_conductance(i, pi) * (t_ext - p.temp[i]))
            .sum()
    }

    /// Energy each phase has taken in through its Robin interface since the start [J].
    pub fn external_energies(&self) -> &[f64] {
        &self.external_energy
    }

    /// The speed a rotating wall holds (or ramps to) [rpm].
    pub fn rotation_speed(&self, name: &str) -> Result<f64, SolverError> {
        let pi = self.phase_named(name)?;
        let spin = self.spins[pi].ok_or_else(|| SolverError::NotRotating(name.to_string()))?;
        Ok(spin.target() * 60.0 / std::f64::consts::TAU)
    }

    /// Sets the speed of a rotating wall to `rpm`, reached by a constant angular acceleration
    /// over the next `ramp` seconds (at once for 0) from the speed it has now (a system model's speed, held
    /// over a communication step, becomes a continuous speed with a finite acceleration, which
    /// the wall's boundary condition takes in). Refused: a speed outside the case file's range,
    /// a change larger than the rotation's `max_rpm_step`, and a wall tip faster than half the
    /// speed of sound (the weakly compressible fluid is no longer nearly incompressible there).
    pub fn set_rotation_speed(
        &mut self,
        name: &str,
        rpm: f64,
        ramp: f64,
    ) -> Result<(), SolverError> {
        self.check_rotation_speed(name, rpm, ramp > 0.0)?;
        let what = format!("{name}.rpm = {}", crate::Num(rpm));
        if !(ramp.is_finite() && ramp >= 0.0) {
            return Err(SolverError::BadOperatingPoint {
                what,
                why: format!("a ramp of {} s", crate::Num(ramp)),
            });
        }
        let pi = self.phase_named(name)?;
        let spin = self.spins[pi].ok_or_else(|| SolverError::NotRotating(name.to_string()))?;
        let omega = rpm * std::f64::consts::TAU / 60.0;
        // The wall turns on the flow's clock, which covers a physical ramp in ramp / S.
        let t = self.flow_time();
        let ramp = ramp / self.accel;
        let (angle, omega_now, _) = spin.at(t);
        self.spins[pi] = Some(if ramp > 0.0 {
            Spin {
                t0: t,
                angle0: angle,
                omega0: omega_now,
                alpha: (omega - omega_now) / ramp,
                t1: t + ramp,
            }
        } else {
            Spin {
                t0: t,
                angle0: angle,
                omega0: omega,
                alpha: 0.0,
                t1: t,
            }
        });
        Ok(())
    }

    /// Whether [`Self::set_rotation_speed`] would take `rpm` now (the same checks, nothing
    /// changed). `stepped`: a change over a step, bounded by `max_rpm_step`; a speed taken at
    /// once (a start value, ramp 0) is not.
    pub fn check_rotation_speed(
        &self,
        name: &str,
        rpm: f64,
        stepped: bool,
    ) -> Result<(), SolverError> {
        let pi = self.phase_named(name)?;
        let spin = self.spins[pi].ok_or_else(|| SolverError::NotRotating(name.to_string()))?;
        let what = format!("{name}.rpm = {}", crate::Num(rpm));
        let bad = |why: String| SolverError::BadOperatingPoint {
            what: what.clone(),
            why,
        };
        limits::RPM.check(rpm).map_err(bad)?;
        let Some(Motion::Rotation {
            max_rpm_step,
            center,
            axis,
            ..
        }) = &self.case.phases[pi].motion
        else {
            return Err(SolverError::NotRotating(name.to_string()));
        };
        let now_rpm = spin.target() * 60.0 / std::f64::consts::TAU;
        if stepped && (rpm - now_rpm).abs() > *max_rpm_step * (1.0 + 1e-12) {
            return Err(bad(format!(
                "a change of {} rpm from {} rpm in one step, past the rotation's max_rpm_step \
                 of {} rpm",
                crate::Num(rpm - now_rpm),
                crate::Num(now_rpm),
                crate::Num(*max_rpm_step)
            )));
        }
        let omega = rpm * std::f64::consts::TAU / 60.0;
        if let Some(f) = &self.fluid {
            // The wall's farthest particle from the axis sets its tip speed.
            let (a, b) = axis.plane();
            let p = &self.parts;
            let reach = (0..p.len())
                .filter(|&i| p.phase[i] as usize == pi)
                .map(|i| {
                    let x = self.initial_positions[p.id[i] as usize];
                    (x[a] - center[a]).hypot(x[b] - center[b])
                })
                .fold(0.0f64, f64::max);
            let tip = omega.abs() * reach;
            if tip > 0.5 * f.c0 {
                return Err(bad(format!(
                    "the wall's tip would run at {} m/s, past half the case's speed of sound ({} \
                     m/s): raise simulation.sound_speed (or ref_velocity) for such speeds",
                    crate::Num(tip),
                    crate::Num(f.c0)
                )));
            }
        }
        Ok(())
    }

    /// Sets the temperature a temperature region holds [K].
    pub fn set_hold_temperature(&mut self, name: &str, t: f64) -> Result<(), SolverError> {
        let k = self
            .case
            .temperature_regions
            .iter()
            .position(|r| r.name == name)
            .ok_or_else(|| SolverError::UnknownPhase(name.to_string()))?;
        check_temperature(name, t)?;
        self.hold_temp[k] = t;
        Ok(())
    }

    /// Heat each temperature region has put into its fluid since the start [J] (negative for
    /// a cooler), in the case's order.
    pub fn hold_energies(&self) -> &[f64] {
        &self.hold_energy
    }

    /// The body force on the fluid [m/s^2] (`None` for a fluid at rest).
    pub fn gravity(&self) -> Option<[f64; 3]> {
        self.fluid.as_ref().map(|f| f.gravity)
    }

    /// Sets the body force on the fluid (gravity plus the vehicle's acceleration, from a
    /// system model) [m/s^2], each component in the case file's range.
    pub fn set_gravity(&mut self, g: [f64; 3]) -> Result<(), SolverError> {
        let Some(f) = &mut self.fluid else {
            return Err(SolverError::BadOperatingPoint {
                what: "gravity".into(),
                why: "the case's fluid is at rest (fluid_dynamics = false)".into(),
            });
        };
        if let Some(x) = g.iter().find(|x| !limits::GRAVITY.contains(**x)) {
            return Err(SolverError::BadOperatingPoint {
                what: format!("gravity component {}", crate::Num(*x)),
                why: format!("expected {}", limits::GRAVITY.describe()),
            });
        }
        f.gravity = g;
        Ok(())
    }

    /// Area of a Robin phase's outer surface (its interface to the outside) [m^2; 2D: per
    /// metre], as found at set-up; 0 for a phase without `robin`.
    pub fn outer_area(&self, name: &str) -> Option<f64> {
        Some(self.outer_area[self.case.phase_index(name)?])
    }
}

/// How far from its rotation axis the particles of wall phase `pi` can reach, from the case
/// alone (its regions' shapes, before any particle is laid): the farthest point of each
/// region of the phase, which is at most a spacing beyond its farthest particle. `None` for
/// a phase that does not rotate, or one with particles from a CSV file (known only once
/// they are read).
pub fn tip_reach_bound(case: &crate::case::Case, pi: usize) -> Option<f64> {
    use crate::case::Shape;
    let Some(Motion::Rotation { center, axis, .. }) = &case.phases.get(pi)?.motion else {
        return None;
    };
    let (a, b) = axis.plane();
    let dim = case.simulation.dimension;
    let off = |x: [f64; 3]| (x[a] - center[a]).hypot(x[b] - center[b]);
    let mut reach = 0.0f64;
    for r in case.regions.iter().filter(|r| r.phase == Some(pi)) {
        let d = match &r.shape {
            Shape::Csv { .. } => return None,
            Shape::Sphere { center: c, radius } => off(*c) + radius,
            Shape::Cylinder {
                center: c,
                radius,
                axis: ca,
                ..
            } if dim == 2 || ca == axis => off(*c) + radius,
            Shape::Stl { mesh, outside } => {
                let skin = if *outside {
                    r.shell.unwrap_or(0) as f64 * case.simulation.dx
                } else {
                    0.0
                };
                mesh.vertices.iter().map(|&v| off(v)).fold(0.0, f64::max) + skin
            }
            shape => {
                let (lo, hi) = crate::geometry::shape_bounds(shape, dim);
                let far = |k: usize| (lo[k] - center[k]).abs().max((hi[k] - center[k]).abs());
                far(a).hypot(far(b))
            }
        };
        reach = reach.max(d);
    }
    Some(reach)
}

/// Why wall phase `pi` of `case` cannot start at `rpm`, if it cannot, known from the case
/// alone ([`tip_reach_bound`]): its tip would pass half the speed of sound. The solver's own
/// check ([`Solver::check_rotation_speed`]) measures the particles, which reach no farther.
pub fn start_rotation_refused(case: &crate::case::Case, pi: usize, rpm: f64) -> Option<String> {
    let c0 = case.simulation.fluid.as_ref()?.sound_speed;
    let reach = tip_reach_bound(case, pi)?;
    let tip = (rpm * std::f64::consts::TAU / 60.0).abs() * reach;
    (tip > 0.5 * c0).then(|| {
        format!(
            "the wall's tip ({} m from the axis, its regions' farthest point) would run at {} \
             m/s, past half the case's speed of sound ({} m/s): raise simulation.sound_speed \
             (or ref_velocity) for such speeds",
            crate::Num(reach),
            crate::Num(tip),
            crate::Num(c0)
        )
    })
}
