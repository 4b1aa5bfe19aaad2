//! The moving fluid's step: kick, drift, walls to their poses, neighbours refreshed, forces,
//! kick; and the stable step it takes.

use std::time::Instant;

use super::{Pass, Solver};
use crate::kernel::with_kernel;
use crate::monitors::WallSurface;
use crate::physics::fluid::WallMotion;

impl Solver {
    /// Places MOVINGWALL particles where their motion has them at time `t`, with their
    /// velocities. Their accelerations follow in [`Self::fluid_forces`], after the sort.
    pub(super) fn move_walls(&mut self, t: f64) {
        self.wall_poses.clear();
        // A rotation's speed may have been set from outside: its spin has the angle.
        self.wall_poses
            .extend(self.case.phases.iter().zip(&self.spins).map(|(ph, spin)| {
                match (ph.motion.as_ref(), spin) {
                    (Some(m), Some(s)) => Some(s.pose(m, t)),
                    (m, _) => m.map(|m| m.pose(t)),
                }
            }));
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
    pub(super) fn update_wall_motion(&mut self) {
        let n = self.parts.len();
        let m = &mut self.wall_motion;
        if self.wall_poses.iter().all(Option::is_none) {
            // No wall moves: all zero, which an empty motion reads as (48 bytes a particle).
            *m = WallMotion::default();
            return;
        }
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
    pub(super) fn fluid_forces(&mut self) {
        if self.fluid.is_some() {
            self.update_wall_motion();
        }
        if let Some(fluid) = &self.fluid {
            let t = Instant::now();
            // The pressures are computed into the particles' own field (no second copy).
            self.wall_state.pressure = std::mem::take(&mut self.parts.pressure);
            with_kernel!(&self.kernel, k => fluid.wall_state(
                &self.parts,
                &self.cells,
                k,
                &self.wall_motion,
                &mut self.wall_state,
            ));
            self.profile.add(Pass::WallState, t);
            let t = Instant::now();
            with_kernel!(&self.kernel, k => fluid.rates(
                &self.parts,
                &self.cells,
                k,
                &self.wall_state,
                &mut self.fluid_rates,
            ));
            self.parts.pressure = std::mem::take(&mut self.wall_state.pressure);
            self.profile.add(Pass::FluidRates, t);
        }
    }

    /// After particles moved: re-sort by cell once one has moved half the skin, and rebuild
    /// what depends on positions.
    pub(super) fn rebuild_neighbours(&mut self) {
        let t = Instant::now();
        // What was found at the old positions (and indices) no longer holds.
        self.held_faces = std::sync::OnceLock::new();
        if std::mem::take(&mut self.resort) {
            self.cells.sort(&mut self.parts);
        } else {
            self.cells.refresh(&mut self.parts);
        }
        self.profile.add(Pass::Sort, t);
        // Moving particles' conduction pairs come from the neighbour search as the sweep goes
        // (`MovingConduction`): nothing to build here. A moving case's wetted surfaces change
        // every step; monitors read them at the current positions (`WallSurface::read`), which
        // saves a neighbour pass per wall phase and step.
        if !self.is_moving() {
            for s in &mut self.surfaces {
                *s = WallSurface::build(&self.parts, &self.cells, &self.kernel, s.phase);
            }
        }
    }

    /// Kick-drift-kick (velocity Verlet, second order) for the fluid particles, with the
    /// density advanced beside the positions from the half-step velocities: the pressure
    /// that gives the second kick is that of the new positions and densities. (Half-kicking
    /// the density with the velocity instead advances the acoustic pair (density, velocity)
    /// by forward Euler, which only viscosity keeps stable and only at small steps.)
    pub(super) fn move_fluid(&mut self, dt: f64) {
        let Some(fluid) = &self.fluid else { return };
        let t = Instant::now();
        let half = 0.5 * dt;
        fluid.kick(&mut self.parts, &self.fluid_rates, half);
        super::open::drive_buffers(&self.case, &self.inlet_flows, &mut self.parts);
        self.profile.add(Pass::Integrate, t);
        let t = Instant::now();
        with_kernel!(&self.kernel, k => fluid.continuity(
            &self.parts,
            &self.cells,
            k,
            &mut self.wall_state.volume,
            &mut self.wall_state.fluid,
            &mut self.fluid_rates,
        ));
        self.profile.add(Pass::Continuity, t);
        let t = Instant::now();
        fluid.advance_density(&mut self.parts, &self.fluid_rates, dt);
        with_kernel!(&self.kernel, k => fluid.guard_walls(
            &mut self.parts,
            &self.cells,
            k,
            &mut self.wall_state,
        ));
        self.profile.add(Pass::Integrate, t);
        // Shifting from the positions at the start of the step (so a restored state, whose
        // neighbours are rebuilt from its positions, continues bit for bit).
        let shift_scale = fluid.shifting * self.case.simulation.h() * dt;
        if shift_scale > 0.0 {
            let t = Instant::now();
            with_kernel!(&self.kernel, k => fluid.shifting_direction(
                &self.parts,
                &self.cells,
                k,
                &mut self.shift,
            ));
            self.profile.add(Pass::Shifting, t);
        }
        let t = Instant::now();
        let dom = &self.case.domain;
        let p = &mut self.parts;
        for i in 0..p.len() {
            if !fluid.is_fluid(p.phase[i]) {
                continue;
            }
            p.x[i] += dt * p.vx[i];
            p.y[i] += dt * p.vy[i];
            p.z[i] += dt * p.vz[i];
            if shift_scale > 0.0 && p.buffer[i] == 0 {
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
        if self.exchange_open() {
            self.resort = true;
        }
        self.release_through_flow(dt);
        self.move_walls(self.case.simulation.start_time + (self.flow_elapsed + dt));
        self.profile.add(Pass::Integrate, t);
        self.rebuild_neighbours();
        self.fluid_forces();
        let Some(fluid) = &self.fluid else { return };
        let t = Instant::now();
        fluid.kick(&mut self.parts, &self.fluid_rates, 0.5 * dt);
        super::open::drive_buffers(&self.case, &self.inlet_flows, &mut self.parts);
        self.profile.add(Pass::Integrate, t);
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
    /// body-force bounds at the current velocities and accelerations. (The step loops call it
    /// through `next_step`, which times it.)
    pub fn stable_step(&self) -> f64 {
        match &self.fluid {
            Some(f) => self.dt_max.min(f.time_step(&self.parts, &self.fluid_rates)),
            None => self.dt_max,
        }
    }
}
