//! Steps and substeps: the energy equation (spaced out for a moving case), the Robin
//! exchange, health checks, and advancing to a target time within the substep budget.

use std::time::Instant;

use super::{Pass, Solver, SolverError, DENSITY_BOUND};
use crate::kernel::{with_kernel, AnyKernel};
use crate::limits;
use crate::physics::energy::{HeldFaces, MovingConduction};
use crate::Num;

impl Solver {
    /// One step of length `dt`: the fluid moves (when it does), then the energy equation
    /// takes an explicit (forward Euler) step on the new configuration.
    pub fn step(&mut self, dt: f64) {
        self.step_deferring(dt, false);
    }

    /// A step in which a moving case may defer the energy equation: with `defer`, it advances
    /// only every `energy_every` fluid steps, over their summed time (the particles carry their
    /// temperatures meanwhile, so convection is not deferred, only the exchange).
    pub(super) fn step_deferring(&mut self, dt: f64, defer: bool) {
        self.move_fluid(dt);
        // `dt` is the flow's time; the physical time advances S times as far.
        self.elapsed += dt * self.accel;
        self.flow_elapsed += dt;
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
    pub(super) fn energy_auto(&self) -> bool {
        self.case
            .simulation
            .fluid
            .as_ref()
            .is_some_and(|f| f.energy_auto)
    }

    /// Fluid steps per energy step (1 for cases at rest; the cap with `"auto"`).
    pub(super) fn energy_every(&self) -> u32 {
        self.case
            .simulation
            .fluid
            .as_ref()
            .map_or(1, |f| f.energy_every)
    }

    /// The energy equation over the time since it last advanced, on the current positions:
    /// one explicit (forward Euler) step, and the walls' energy from the same pair terms.
    pub(super) fn advance_energy(&mut self) {
        let t = Instant::now();
        let dt = self.energy_lag;
        (self.energy_lag, self.energy_pending, self.energy_travel) = (0.0, 0, 0.0);
        self.energy_steps += 1;
        self.conduction_sweep(dt);
        if dt > self.wall_step {
            self.subcycle_walls(dt);
        }
        // Energies count physical time: S times the flow's `dt` (1 without acceleration).
        let s = self.accel;
        self.accumulate_maps(dt * s);
        self.robin_exchange(dt);
        self.hold_temperatures();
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
            for (k, w) in self.surfaces.iter().enumerate() {
                self.wall_energy[k] -= self.phase_cross[w.phase as usize] * (dt * s);
            }
        } else {
            for (k, w) in self.surfaces.iter().enumerate() {
                let q: f64 = w.interface.iter().map(|&j| self.cross[j as usize]).sum();
                self.wall_energy[k] -= q * dt;
            }
        }
        std::mem::swap(&mut self.parts.temp, &mut self.temp_next);
        self.estimate_bulk_losses();
        self.correct_bulk(dt);
        self.profile.add(Pass::Energy, t);
    }

    /// The Robin interfaces over a step of `dt`, on the temperatures the conduction step
    /// produced: each outer-surface particle exchanges `G_i (T_ext - T_i)` with the outside
    /// (`G_i`: [`Self::robin_conductance`]), point-implicitly (`T_i = (T_i* + dt a T_ext) /
    /// (1 + dt a)`, `a = G_i / m_i cp_i`), so any conductance is stable and a large one holds the surface at `T_ext`. The
    /// energy taken in is what the temperatures gained, so the budget closes to round-off.
    pub(super) fn robin_exchange(&mut self, dt: f64) {
        if self.robin_g.iter().all(|&g| g == 0.0) {
            return;
        }
        let p = &self.parts;
        for i in 0..p.len() {
            let ph = p.phase[i] as usize;
            let g = self.robin_conductance(i, ph);
            if g == 0.0 {
                continue;
            }
            let c = p.capacity(i);
            // The rate on the accelerated capacity c / S; the energy on the physical one.
            let a = g / c * self.speedup[ph];
            let t_star = self.temp_next[i];
            let t = (t_star + dt * a * self.robin_t[ph]) / (1.0 + dt * a);
            self.temp_next[i] = t;
            self.external_energy[ph] += c * (t - t_star);
        }
    }

    /// The temperature regions, on the temperatures the step produced: each particle of the
    /// region's fluid inside it is set to the region's temperature, and the heat that takes
    /// (`m cp (T_hold - T)`) is the region's, so the budget closes to round-off.
    pub(super) fn hold_temperatures(&mut self) {
        let dim = self.case.simulation.dimension;
        for (k, r) in self.case.temperature_regions.iter().enumerate() {
            let p = &self.parts;
            let mut heat = 0.0;
            for i in 0..p.len() {
                if p.phase[i] as usize != r.phase
                    || !crate::geometry::contains(&r.shape, p.position(i), dim)
                {
                    continue;
                }
                heat += p.capacity(i) * (self.hold_temp[k] - self.temp_next[i]);
                self.temp_next[i] = self.hold_temp[k];
            }
            self.hold_energy[k] += heat * self.accel;
        }
    }

    /// Recomputes dT/dt from the current temperatures (without advancing).
    pub fn evaluate(&mut self) {
        if self.case.simulation.energy_transport {
            self.conduction_sweep(0.0);
        }
    }

    /// One sweep of the energy equation from the current temperatures: `temp_rate`, `cross`
    /// and the forward-Euler temperatures after `dt` in `temp_next`. A case at rest uses its
    /// stored pair list, a moving case the neighbour search.
    pub(super) fn conduction_sweep(&mut self, dt: f64) {
        if self.is_moving() {
            // The sweep reads the solver and writes these three: take them out meanwhile.
            let mut rate = std::mem::take(&mut self.parts.temp_rate);
            let mut cross = std::mem::take(&mut self.cross);
            let mut next = std::mem::take(&mut self.temp_next);
            let (eta2, scale) = (self.case.simulation.eta2(), self.scale);
            let faces = self.held_faces();
            with_kernel!(&self.kernel, k => MovingConduction {
                parts: &self.parts,
                cells: &self.cells,
                kernel: k,
                eta2,
                scale,
                speedup: &self.speedup,
                faces,
            }
            .sweep(&self.source_rate, dt, &mut rate, &mut cross, &mut next));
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
    pub(super) fn moving_conduction(&self) -> MovingConduction<'_, AnyKernel> {
        MovingConduction {
            parts: &self.parts,
            cells: &self.cells,
            kernel: &self.kernel,
            eta2: self.case.simulation.eta2(),
            scale: self.scale,
            speedup: &self.speedup,
            faces: self.held_faces(),
        }
    }

    /// A moving case's held faces at the current positions (`None` where no particle is held
    /// beside evolving ones), found among the evolving particles beside other phases when
    /// first asked for after the particles moved.
    pub(super) fn held_faces(&self) -> Option<&HeldFaces> {
        let profile = self.half_space.as_ref()?;
        self.held_faces
            .get_or_init(|| {
                let sim = &self.case.simulation;
                let cells = &self.cells;
                HeldFaces::build(
                    &self.parts,
                    cells,
                    &self.kernel,
                    sim.eta2(),
                    self.scale,
                    profile,
                    sim.dimension,
                    |i| cells.meets_other_phases(i),
                )
            })
            .as_ref()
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
    pub(super) fn advance_elapsed(&mut self, goal: f64) -> Result<u64, SolverError> {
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
            // of what is left so the last one lands on the target. Steps are the flow's: with
            // thermal acceleration the flow covers span / S.
            let flow_goal = self.flow_goal(goal);
            let flow_span = flow_goal - self.flow_elapsed;
            let first = self.next_step();
            let needed = (flow_span / first).ceil();
            if needed.is_nan() || needed > limit as f64 {
                return Err(too_many(first, needed));
            }
            let mut steps = 0;
            while flow_goal - self.flow_elapsed > 0.0 {
                let left = flow_goal - self.flow_elapsed;
                let n = (left / self.next_step()).ceil().max(1.0);
                let dt = if n <= 1.0 { left } else { left / n };
                if steps >= limit || self.flow_elapsed + dt == self.flow_elapsed {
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
            self.flow_elapsed = flow_goal;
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
        self.flow_elapsed = goal;
        // Conduction keeps a maximum principle; this catches what reaches it from outside.
        self.check_health()?;
        Ok(n)
    }

    /// One step of a moving case inside a run: the energy equation spaced out by
    /// `energy_every` (within its stable step), and the particles checked, so that an error
    /// says where it began.
    /// [`Self::stable_step`], timed.
    fn next_step(&mut self) -> f64 {
        let t = Instant::now();
        let dt = self.stable_step();
        self.profile.add(Pass::StepBound, t);
        dt
    }

    pub(super) fn moving_step(&mut self, dt: f64) -> Result<(), SolverError> {
        if self.energy_lag + dt > self.dt_max {
            self.catch_up_energy();
        }
        self.step_deferring(dt, true);
        if let Some(e) = self.growth_refused.take() {
            return Err(e);
        }
        let limit = self.case.limits.max_particles;
        if self.parts.len() as u64 > limit {
            return Err(SolverError::TooManyParticles {
                time: self.time(),
                count: self.parts.len(),
                limit,
            });
        }
        let t = Instant::now();
        let health = self.check_health();
        self.profile.add(Pass::Checks, t);
        health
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
            let dt = self.next_step();
            self.moving_step(dt)?;
        }
        self.catch_up_energy();
        Ok(())
    }

    /// Advances the energy equation over any time still pending, so that a run ends with it
    /// up to date.
    pub(super) fn catch_up_energy(&mut self) {
        if self.energy_pending > 0 {
            self.advance_energy();
        }
    }
}
