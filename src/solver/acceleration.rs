//! Thermal acceleration (physics.md §7), kept in one place: the flow advances `h / S` of its
//! own time per physical step `h`, evolving walls carry `cp / S` (the factor the energy pass
//! takes per phase), and the fluid's bulk energy is put back on its physical path.
//!
//! The bulk correction. Over a step of the flow the walls change by their physical amount
//! (their capacity is `S` times smaller), but the fluid, which keeps its own `cp`, gains only
//! `1 / S` of what it would in physical time. The missing `(S - 1)` times its net gain (walls,
//! regions, inflow less outflow: measured as the change of `sum m cp (T - T_ref)` over the
//! phase since the last correction) goes into a debt, and the debt is paid out to the fluid,
//! spread by `m cp`. Paying all of it at once is forward Euler on the fluid's mean with its
//! capacity divided by `S`: unstable wherever the fluid relaxes toward its walls within `S`
//! energy steps (a thin film). So each energy step pays the fraction `beta` of the debt that
//! keeps the loop (pay, lose to the walls, owe `S - 1` times the loss) stable with a margin of
//! 2: with `f` the fraction of a uniform shift the fluid loses in one step (its conductance
//! to the other phases, outflow and held regions, over its capacity), the loop's determinant
//! `1 - f - beta + S f beta` stays within `(f + beta) / 2` of one for
//! `beta = min(1, f / (2 S f - 1))`. A bath (`f` tiny) is paid at once; a film, whose mean
//! follows its walls anyway, slowly. Nothing is lost: the debt is part of the stored energy,
//! so the budget closes to round-off in physical time.
//!
//! Open boundaries. In physical time `S` copies of the flow's step pass through the model,
//! but the inventory (the fluid's mass) changes once: counting inflow and outflow `S` times
//! whole would make a circuit's sump give `S` times the oil that fills the housing (and
//! its enthalpy, which the debt would then pay into the oil). So the through-flow, the growth
//! of `min(fed, drained)` over the run, counts `S` times at both ends (at the inlets'
//! temperatures and at what the outlets took lately), and the rest, what fills or empties
//! the model, once: physical mass in less out is the inventory's change at every `S`, and at
//! steady state the physical rates are the flow's. Whole particles cross, so the further
//! copies grow by rows (at S = 100 one row of a small channel is four times its inventory);
//! they are counted out at the inlets' set rate, and leave at a running mean of the last
//! [`DRAIN_MEMORY`] particles an outlet took, not at one particle's temperature. The debt's
//! gain leaves out the flow's own inflow and outflow and takes the further copies instead.

use super::{Solver, SolverError};
use crate::case::PhaseKind;

/// What an outlet takes of a fluid phase, lately (see [`Bulk::drains`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Drain {
    pub share: f64,
    pub per_kg: f64,
    pub temp: f64,
    /// Particles of the phase this outlet has taken.
    pub count: u64,
}

/// Particles over which an outlet's recent outflow is averaged (the further copies of the
/// through-flow leave at that average: a single particle's temperature would make them
/// noisy).
pub const DRAIN_MEMORY: f64 = 64.0;

/// The bulk correction of one fluid phase.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bulk {
    /// `sum m cp (T - T_ref)` of the phase right after the last correction [J].
    pub reference: f64,
    /// Energy owed to the phase and not yet paid out [J].
    pub debt: f64,
    /// Fraction of a uniform shift of the phase's temperature that it loses per second of
    /// flow time (conductance to other phases and outflow over its capacity) [1/s], and per
    /// energy step to its held regions. Estimated at the start of each call.
    pub loss_rate: f64,
    pub held_share: f64,
    /// Mass of the phase fed (crossed an inlet's plane) and drained (taken by an outlet) in
    /// the flow's time since the start [kg]. Their smaller, the through-flow, is what
    /// acceleration counts `S` times; the rest (the inventory's change) counts once, so
    /// physical mass in less out is the inventory's change (see [`Solver::count_open`]).
    pub fed: f64,
    pub drained: f64,
    /// Through-flow mass of the further `S - 1` copies not yet counted [kg]: whole particles
    /// cross, so it grows by rows; it is counted out at the inlets' set rate.
    pub pending: f64,
    /// Since the last correction: the enthalpy the flow's own inflow brought less its
    /// outflow took [J] (a change of the inventory, not a gain to multiply), and that of the
    /// further copies of the through-flow counted in physical time [J].
    pub open_flow: f64,
    pub open_virtual: f64,
    /// Per outlet, what the phase's outflow has been lately (a running mean over the last
    /// [`DRAIN_MEMORY`] particles): its share of the outflow, enthalpy `cp (T - T_ref)` per
    /// kilogram [J/kg] and temperature [K]; and the particles drained so far.
    pub drains: Vec<Drain>,
    pub drain_count: u64,
}

impl Solver {
    /// The thermal acceleration `S` (1: off).
    pub fn thermal_acceleration(&self) -> f64 {
        self.accel
    }

    /// The step the evolving walls' pairs among walls are subcycled at within an energy step
    /// [s] (infinite without thermal acceleration: they take the energy step).
    pub fn wall_step(&self) -> f64 {
        self.wall_step
    }

    /// The flow's own time since the start [s]: the physical time over `S` (the same as
    /// [`Self::elapsed`] without acceleration). Walls move and spin on this clock.
    pub fn flow_elapsed(&self) -> f64 {
        self.flow_elapsed
    }

    /// The flow's clock as an absolute time (the case's start time plus the flow's time).
    pub(super) fn flow_time(&self) -> f64 {
        self.case.simulation.start_time + self.flow_elapsed
    }

    /// The flow time a call that ends at physical `goal` (since the start) ends at.
    pub(super) fn flow_goal(&self, goal: f64) -> f64 {
        if self.accel == 1.0 {
            goal
        } else {
            self.flow_elapsed + (goal - self.elapsed) / self.accel
        }
    }

    /// Per phase, the factor the energy pass multiplies its heating rates by: `S` for evolving
    /// walls (their heat capacity over `S`), 1 for the rest.
    pub(super) fn phase_speedups(&self) -> Vec<f64> {
        self.case
            .phases
            .iter()
            .map(|p| {
                if p.kind.is_wall() && p.evolve_temp {
                    self.accel
                } else {
                    1.0
                }
            })
            .collect()
    }

    /// Energy owed to the fluid by the bulk correction and not yet paid out [J] (0 without
    /// acceleration): part of the stored energy.
    pub fn bulk_debt(&self) -> f64 {
        self.bulk.iter().map(|b| b.debt).sum()
    }

    /// `sum m cp (T - T_ref)` of each fluid phase, summed in particle order (the correction
    /// feeds back into the run, so its sums must not depend on the thread count).
    fn fluid_energies(&self) -> Vec<f64> {
        self.fluid_totals().0
    }

    /// Per phase, [`Self::fluid_energies`] and the heat capacity `sum m cp` of the particles
    /// outside inlet buffers (what the bulk correction pays out over), in one pass.
    fn fluid_totals(&self) -> (Vec<f64>, Vec<f64>) {
        let t_ref = self.case.simulation.enthalpy_reference;
        let p = &self.parts;
        let n = self.case.phases.len();
        let (mut e, mut c) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..p.len() {
            let ph = p.phase[i] as usize;
            e[ph] += p.capacity(i) * (p.temp[i] - t_ref);
            if p.buffer[i] == 0 {
                c[ph] += p.capacity(i);
            }
        }
        (e, c)
    }

    /// Starts the bulk bookkeeping from the current temperatures (set-up, parameter change).
    pub(super) fn reset_bulk(&mut self) {
        self.bulk = vec![Bulk::default(); self.case.phases.len()];
        self.rebase_bulk();
    }

    /// The bounds of an accelerated case [s]: the energy step's without the evolving walls'
    /// pairs among walls (their capacity over `S` makes them the stiff part), and those pairs'
    /// own step, each the smaller of `dt_factor rho cp h^2 / k` and the positivity bound.
    pub(super) fn accelerated_bounds(&self) -> (f64, f64) {
        let sim = &self.case.simulation;
        let h = sim.h();
        let p = &self.parts;
        let fluid = self.fluid.as_ref().expect("a moving case");
        let wet = |i: usize| fluid.is_fluid(p.phase[i]);
        let diffusion = |want_fluid: bool| {
            (0..p.len())
                .filter(|&i| p.evolve[i] && wet(i) == want_fluid)
                .map(|i| {
                    p.rho[i] * p.heat_cap(i) * h * h
                        / p.heat_cond(i)
                        / self.speedup[p.phase[i] as usize]
                })
                .fold(f64::INFINITY, f64::min)
        };
        let bound = |diffusion: f64, rate: f64| {
            let cap = if rate > 0.0 {
                1.0 / rate
            } else {
                f64::INFINITY
            };
            (sim.dt_factor * diffusion).min(cap)
        };
        // The walls' pairs with fluid are held over the energy step, and a wall particle may
        // be wetted all round later (a jet reaching it): bounded by a full lattice of fluid.
        let k_fluid = self.best_fluid_conductivity();
        let lattice = crate::kernel::with_kernel!(&self.kernel, k => crate::physics::energy::lattice_pair_sum(
            k,
            sim.dx,
            sim.dimension,
            sim.eta2(),
        ));
        let wetted = (0..p.len())
            .filter(|&i| p.evolve[i] && !wet(i))
            .map(|i| {
                let k_i = p.heat_cond(i);
                let k_ij = k_i * k_fluid / (k_i + k_fluid);
                4.0 * (p.mass[i] / p.rho[i]) * k_ij * self.scale * lattice * self.wall_gain(i)
            })
            .fold(0.0, f64::max);
        let rest = self
            .moving_conduction()
            .max_row_rate_where(|i, j| wet(i) || wet(j))
            .max(wetted);
        let walls = self.wall_pairs().max_row_rate(|i| self.wall_gain(i));
        (bound(diffusion(true), rest), bound(diffusion(false), walls))
    }

    /// The largest `heat_cond` of the fluid phases [W/m/K] (what a wetted wall meets at most).
    fn best_fluid_conductivity(&self) -> f64 {
        self.case
            .phases
            .iter()
            .filter(|ph| ph.kind == PhaseKind::Fluid)
            .map(|ph| ph.heat_cond)
            .fold(0.0, f64::max)
    }

    /// The pairs among walls around the evolving walls, at the current positions.
    fn wall_pairs(&self) -> crate::physics::energy::SolidPairs {
        let fluid = self.fluid.as_ref().expect("a moving case");
        crate::kernel::with_kernel!(&self.kernel, k => crate::physics::energy::SolidPairs::build(
            &self.parts,
            &self.cells,
            k,
            self.case.simulation.eta2(),
            self.scale,
            |ph| fluid.is_fluid(ph),
        ))
    }

    /// Heating rate per watt of particle `i` in the flow's time [K/J]: its speedup over its
    /// capacity.
    fn wall_gain(&self, i: usize) -> f64 {
        self.speedup[self.parts.phase[i] as usize] / self.parts.capacity(i)
    }

    /// The evolving walls' pairs among walls over an energy step of `dt`, in equal substeps no
    /// longer than their own bound (the pairs with fluid held over the step).
    pub(super) fn subcycle_walls(&mut self, dt: f64) {
        let n = (dt / self.wall_step).ceil().max(1.0) as usize;
        let pairs = self.wall_pairs();
        let mut cross = std::mem::take(&mut self.cross);
        let mut next = std::mem::take(&mut self.temp_next);
        pairs.subcycle(
            &self.parts.temp,
            |i| self.wall_gain(i),
            dt,
            n,
            &self.parts.temp_rate,
            &mut cross,
            &mut next,
        );
        (self.cross, self.temp_next) = (cross, next);
    }

    /// Takes the fluid's temperatures as they are now as the bulk correction's reference (after
    /// they were set from outside, which is no gain of the flow's).
    pub(super) fn rebase_bulk(&mut self) {
        let e = self.fluid_energies();
        for (b, e) in self.bulk.iter_mut().zip(e) {
            // The flow's inflow and outflow since the last correction are in `e` now.
            (b.reference, b.open_flow) = (e, 0.0);
        }
    }

    /// Counts `mass` of fluid `phase` crossing an open boundary in the flow's time (fed by an
    /// inlet, or drained by outlet `drained.0`, which took it at enthalpy `drained.1` [J/kg]
    /// and temperature `drained.2`), with the enthalpy it moved, `energy` [J], into the bulk
    /// bookkeeping. What physical time moves through the model besides the flow's own mass,
    /// `S - 1` times the growth of `min(fed, drained)`, becomes pending through-flow
    /// ([`Self::release_through_flow`] counts it); the inventory's change counts once, so
    /// the physical mass in less out is the inventory's change whatever `S`.
    pub(super) fn count_open(
        &mut self,
        phase: usize,
        mass: f64,
        energy: f64,
        drained: Option<(usize, f64, f64)>,
    ) {
        if self.accel == 1.0 {
            return;
        }
        let outlets = self.outlet_flows.len();
        let b = &mut self.bulk[phase];
        let before = b.fed.min(b.drained);
        match drained {
            Some((o, per_kg, temp)) => {
                b.drained += mass;
                b.open_flow -= energy;
                b.drains.resize(outlets, Drain::default());
                b.drain_count += 1;
                let w = 1.0 / (b.drain_count as f64).min(DRAIN_MEMORY);
                for (k, d) in b.drains.iter_mut().enumerate() {
                    let here = if k == o { 1.0 } else { 0.0 };
                    d.share += w * (here - d.share);
                }
                // Each outlet's own mean, over its own particles.
                let d = &mut b.drains[o];
                d.count += 1;
                let v = 1.0 / (d.count as f64).min(DRAIN_MEMORY);
                d.per_kg += v * (per_kg - d.per_kg);
                d.temp += v * (temp - d.temp);
            }
            None => {
                b.fed += mass;
                b.open_flow += energy;
            }
        }
        b.pending += (self.accel - 1.0) * (b.fed.min(b.drained) - before);
    }

    /// Counts the pending through-flow of every fluid phase over a flow step of `dt`: at most
    /// `S - 1` times its inlets' set mass flow over `dt` (all of it when they are shut), at
    /// both ends: into the phase's inlets by their set mass flows (equal shares when all are
    /// shut) at their temperatures, out of its outlets by their recent shares at what they
    /// recently took.
    pub(super) fn release_through_flow(&mut self, dt: f64) {
        if self.accel == 1.0 {
            return;
        }
        let t_ref = self.case.simulation.enthalpy_reference;
        for phase in 0..self.bulk.len() {
            if self.bulk[phase].pending <= 0.0 {
                continue;
            }
            let feeds: Vec<usize> = (0..self.case.inlets.len())
                .filter(|&k| self.case.inlets[k].phase == phase)
                .collect();
            let total: f64 = feeds.iter().map(|&k| self.inlet_flows[k].mass_flow).sum();
            let b = &mut self.bulk[phase];
            let through = if total > 0.0 {
                b.pending.min((self.accel - 1.0) * total * dt)
            } else {
                b.pending
            };
            b.pending -= through;
            let cp = self.case.phases[phase].heat_cap;
            let mut virtual_in = 0.0;
            for &k in &feeds {
                let f = &mut self.inlet_flows[k];
                let share = if total > 0.0 {
                    f.mass_flow / total
                } else {
                    1.0 / feeds.len() as f64
                };
                let (m, e) = (
                    through * share,
                    through * share * cp * (f.temperature - t_ref),
                );
                f.mass += m;
                f.energy += e;
                virtual_in += e;
            }
            let mut virtual_out = 0.0;
            for (f, d) in self.outlet_flows.iter_mut().zip(&b.drains) {
                let m = through * d.share;
                f.mass += m;
                f.mass_temp += m * d.temp;
                f.energy += m * d.per_kg;
                virtual_out += m * d.per_kg;
            }
            b.open_virtual += virtual_in - virtual_out;
        }
    }

    /// Per phase, the mass flow its inlets are set to [kg/s].
    fn feed_rates(&self) -> Vec<f64> {
        (0..self.case.phases.len())
            .map(|ph| {
                self.case
                    .inlets
                    .iter()
                    .zip(&self.inlet_flows)
                    .filter(|(inlet, _)| inlet.phase == ph)
                    .map(|(_, f)| f.mass_flow)
                    .sum()
            })
            .collect()
    }

    /// Estimates how fast each fluid phase loses a uniform shift of its temperature (its
    /// conductance to the other phases, the outflow's `mdot cp`, its held regions), which sets
    /// how fast the bulk correction may pay out. Called before each correction: the fluid's
    /// contact with its walls changes as it moves (a channel filling from empty wets ten
    /// times the wall it did when the call began, and a loop paid at the call's estimate
    /// goes unstable).
    pub(super) fn estimate_bulk_losses(&mut self) {
        if self.accel == 1.0 {
            return;
        }
        let n = self.case.phases.len();
        let (mut conductance, mut capacity, mut held) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let dim = self.case.simulation.dimension;
        {
            use rayon::prelude::*;
            let p = &self.parts;
            let moving = self.moving_conduction();
            let phases = &self.case.phases;
            let regions = &self.case.temperature_regions;
            // Per particle in parallel (a neighbour pass only where a fluid particle meets
            // another phase), summed in particle order: thread-independent.
            let each: Vec<(f64, bool)> = (0..p.len())
                .into_par_iter()
                .map(|i| {
                    let ph = p.phase[i] as usize;
                    if phases[ph].kind != PhaseKind::Fluid {
                        return (0.0, false);
                    }
                    let held = regions.iter().any(|r| {
                        r.phase == ph && crate::geometry::contains(&r.shape, p.position(i), dim)
                    });
                    (moving.cross_exchange(i).conductance, held)
                })
                .collect();
            for (i, (g, h)) in each.into_iter().enumerate() {
                let ph = p.phase[i] as usize;
                if phases[ph].kind != PhaseKind::Fluid {
                    continue;
                }
                capacity[ph] += p.capacity(i);
                conductance[ph] += g;
                if h {
                    held[ph] += p.capacity(i);
                }
            }
        }
        let feed = self.feed_rates();
        for ph in 0..n {
            let cp = self.case.phases[ph].heat_cap;
            let b = &mut self.bulk[ph];
            if capacity[ph] > 0.0 {
                b.loss_rate = (conductance[ph] + feed[ph] * cp) / capacity[ph];
                b.held_share = held[ph] / capacity[ph];
            } else {
                (b.loss_rate, b.held_share) = (0.0, 0.0);
            }
        }
    }

    /// The bulk correction after an energy step of flow time `dt` (on the temperatures of the
    /// step, `parts.temp`): the debt takes `S - 1` times each fluid phase's gain since the
    /// last correction, and the stable fraction of it is paid out by `m cp` over the phase's
    /// particles outside inlet buffers.
    pub(super) fn correct_bulk(&mut self, dt: f64) {
        if self.accel == 1.0 {
            return;
        }
        let s = self.accel;
        let (now, capacity) = self.fluid_totals();
        let feed = self.feed_rates();
        let p = &mut self.parts;
        let mut shift = vec![0.0; self.bulk.len()];
        let mut carried = vec![0.0; self.outlet_flows.len()];
        for (ph, b) in self.bulk.iter_mut().enumerate() {
            if self.case.phases[ph].kind != PhaseKind::Fluid {
                continue;
            }
            // The gain to multiply: the change less what the flow's own inflow and outflow
            // moved (the inventory's), plus the through-flow's further copies.
            b.debt += (s - 1.0) * (now[ph] - b.reference - b.open_flow) + b.open_virtual;
            (b.open_flow, b.open_virtual) = (0.0, 0.0);
            let cp = self.case.phases[ph].heat_cap;
            // A fluid that flows through holds its debt as the physical fluid would hold an
            // excess: the further copies of the through-flow carry it out, the fraction `x`
            // of the inventory they pass in this step (at S = 1000 the oil-jet housing's
            // oil passes half its inventory per flow step). Paid into the fluid instead, it
            // comes back S - 1 times through the walls and the outlets within a step or two:
            // a loop that rings. What stays is paid at beta, less the share that leaves.
            let mass = capacity[ph] / cp;
            let x = if b.drains.is_empty() || mass <= 0.0 {
                0.0
            } else {
                -(-(s - 1.0) * feed[ph] * dt / mass).exp_m1()
            };
            let out = x * b.debt;
            b.debt -= out;
            for (c, d) in carried.iter_mut().zip(&b.drains) {
                *c += out * d.share;
            }
            let f = (b.loss_rate * dt + b.held_share).min(1.0);
            let beta = if 2.0 * s * f > 1.0 {
                (f / (2.0 * s * f - 1.0)).min(1.0)
            } else {
                1.0
            } * (1.0 - x);
            if capacity[ph] > 0.0 {
                shift[ph] = beta * b.debt / capacity[ph];
                // What the outlets take lately moves with the fluid: the further copies of
                // the through-flow then carry a payment out at once, not a residence time
                // later (a loop with that delay and S - 1 times the flow's gain oscillates
                // and grows).
                for d in &mut b.drains {
                    d.temp += shift[ph];
                    d.per_kg += cp * shift[ph];
                }
            }
        }
        for (f, c) in self.outlet_flows.iter_mut().zip(carried) {
            f.energy += c;
        }
        for i in 0..p.len() {
            let d = shift[p.phase[i] as usize];
            if d != 0.0 && p.buffer[i] == 0 {
                p.temp[i] += d;
            }
        }
        // What the particles took is what leaves the debt (the payment as it landed, so the
        // fluid's energy plus the debt moves by exactly S times the gain).
        let after = self.fluid_energies();
        for ((b, e), e0) in self.bulk.iter_mut().zip(after).zip(now) {
            b.debt -= e - e0;
            b.reference = e;
        }
    }
}

/// How a moving case's flow time scale `τ_f` was estimated.
#[derive(Debug, Clone, PartialEq)]
pub enum FlowBasis {
    /// Fluid mass in the model over the inlets' mass flow.
    Residence { mass: f64, mass_flow: f64 },
    /// One revolution of the slowest-turning rotating wall (by name).
    Revolution { wall: String, rpm: f64 },
    /// The domain's largest extent over the reference velocity `c0 / 10` (no inlet feeds and
    /// nothing turns).
    Transit { length: f64, speed: f64 },
}

/// An evolving wall's time scale `τ_s = C / G`.
#[derive(Debug, Clone, PartialEq)]
pub struct SolidScale {
    pub name: String,
    /// Heat capacity `sum m cp` [J/K] (2D: per metre).
    pub capacity: f64,
    /// Conductance to everything else [W/K]: the larger of the pair terms to the particles of
    /// other phases at the current positions and the whole boundary wetted at the
    /// resolution's heat-transfer coefficient `k_h / dx` (`k_h` the harmonic mean of the wall's
    /// and the best-conducting fluid's conductivities: the first fluid layer at the bulk
    /// temperature), plus the Robin interface's `G_ext` as set.
    pub conductance: f64,
    /// The boundary's area [m^2; 2D: m per metre].
    pub area: f64,
    pub tau: f64,
    /// Whether the conductance was measured by a probe run ([`Solver::probe_time_scales`])
    /// rather than bounded from the case.
    pub probed: bool,
}

/// The largest S with `tau_s / S >= QUASI_STEADY_MARGIN tau_f` over the walls with a finite
/// `tau_s` (at least 1).
fn quasi_steady_limit(solids: &[SolidScale], flow: f64) -> f64 {
    let tau_min = solids
        .iter()
        .map(|s| s.tau)
        .filter(|t| t.is_finite())
        .fold(f64::INFINITY, f64::min);
    (tau_min / (QUASI_STEADY_MARGIN * flow)).max(1.0)
}

/// The time scales that bound the thermal acceleration (physics.md §7): quasi-steady flow
/// needs `τ_s / S >= 10 τ_f` for every evolving wall.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeScales {
    pub flow: f64,
    pub basis: FlowBasis,
    pub solids: Vec<SolidScale>,
    /// The largest `S` with `min τ_s / S >= 10 τ_f` (at least 1; infinite without an evolving
    /// wall that exchanges heat).
    pub max_acceleration: f64,
}

/// The factor between `τ_s / S` and `τ_f` that keeps the flow quasi-steady.
pub const QUASI_STEADY_MARGIN: f64 = 10.0;

impl TimeScales {
    /// A warning when the acceleration `s` is past [`Self::max_acceleration`], naming both
    /// times.
    pub fn warning(&self, s: f64) -> Option<String> {
        if s <= self.max_acceleration {
            return None;
        }
        let worst = self.solids.iter().min_by(|a, b| a.tau.total_cmp(&b.tau))?;
        Some(format!(
            "thermal_acceleration = {} is past the quasi-steady limit {:.3}: wall {:?} has \
             tau_s = {:.4e} s, so tau_s / S = {:.4e} s against {QUASI_STEADY_MARGIN} x tau_f = \
             {:.4e} s ({}); the flow no longer settles within the walls' change and its heat \
             flows lag (run with S <= {:.3}, or read the results as such)",
            crate::Num(s),
            self.max_acceleration,
            worst.name,
            worst.tau,
            worst.tau / s,
            QUASI_STEADY_MARGIN * self.flow,
            self.basis.describe(self.flow),
            self.max_acceleration
        ))
    }
}

impl FlowBasis {
    /// How `τ_f` = `flow` was estimated, in words.
    pub fn describe(&self, flow: f64) -> String {
        match self {
            FlowBasis::Residence { mass, mass_flow } => format!(
                "tau_f = {flow:.4e} s: residence, {mass:.4e} kg of fluid over {mass_flow:.4e} kg/s fed"
            ),
            FlowBasis::Revolution { wall, rpm } => format!(
                "tau_f = {flow:.4e} s: one revolution of {wall:?} at {} rpm",
                crate::Num(*rpm)
            ),
            FlowBasis::Transit { length, speed } => format!(
                "tau_f = {flow:.4e} s: transit of {length:.4e} m at the reference velocity \
                 {speed:.4e} m/s"
            ),
        }
    }
}

impl Solver {
    /// The flow's and the evolving walls' time scales at the current state (a moving case
    /// with the energy equation; `None` otherwise).
    pub fn time_scales(&self) -> Option<TimeScales> {
        let fluid = self.fluid.as_ref()?;
        if !self.case.simulation.energy_transport {
            return None;
        }
        let p = &self.parts;
        let fed: f64 = self.inlet_flows.iter().map(|f| f.mass_flow).sum();
        let fluid_mass: f64 = (0..p.len())
            .filter(|&i| fluid.is_fluid(p.phase[i]))
            .map(|i| p.mass[i])
            .sum();
        let slowest_turn = self
            .spins
            .iter()
            .enumerate()
            .filter_map(|(pi, s)| s.map(|s| (pi, s.target().abs())))
            .filter(|(_, w)| *w > 0.0)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let mut candidates = Vec::new();
        if fed > 0.0 {
            candidates.push((
                fluid_mass / fed,
                FlowBasis::Residence {
                    mass: fluid_mass,
                    mass_flow: fed,
                },
            ));
        }
        if let Some((pi, w)) = slowest_turn {
            candidates.push((
                std::f64::consts::TAU / w,
                FlowBasis::Revolution {
                    wall: self.case.phases[pi].name.clone(),
                    rpm: w * 60.0 / std::f64::consts::TAU,
                },
            ));
        }
        if candidates.is_empty() {
            let d = &self.case.domain;
            let length = (0..self.case.simulation.dimension)
                .map(|a| d.length(a))
                .fold(0.0, f64::max);
            let speed = 0.1 * fluid.c0;
            candidates.push((length / speed, FlowBasis::Transit { length, speed }));
        }
        let (flow, basis) = candidates
            .into_iter()
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .expect("one candidate at least");
        let moving = self.moving_conduction();
        let k_fluid = self.best_fluid_conductivity();
        let mut solids = Vec::new();
        for (pi, ph) in self.case.phases.iter().enumerate() {
            if !(ph.kind.is_wall() && ph.evolve_temp) {
                continue;
            }
            let (mut capacity, mut pairs) = (0.0, 0.0);
            for i in (0..p.len()).filter(|&i| p.phase[i] as usize == pi) {
                capacity += p.capacity(i);
                pairs += moving.cross_exchange(i).conductance;
            }
            let area = 2.0
                * crate::monitors::phase_boundary(p, &self.cells, &self.kernel, pi as u16)
                    .iter()
                    .map(|w| w.1)
                    .sum::<f64>();
            let k_h = 2.0 * ph.heat_cond * k_fluid / (ph.heat_cond + k_fluid);
            let wetted = area * k_h / self.case.simulation.dx;
            let conductance = pairs.max(wetted) + self.robin_g[pi];
            solids.push(SolidScale {
                name: ph.name.clone(),
                capacity,
                conductance,
                area,
                tau: capacity / conductance,
                probed: false,
            });
        }
        let max_acceleration = quasi_steady_limit(&solids, flow);
        Some(TimeScales {
            flow,
            basis,
            solids,
            max_acceleration,
        })
    }

    /// [`Self::time_scales`] with each evolving wall's conductance measured by a probe run
    /// instead of bounded: the case advances `flow_span` of the flow's time (as it is set: its
    /// acceleration, sources and inputs), and over the second half each evolving wall's heat
    /// to its surroundings over its mean excess above the sink (the inlets' feed temperature,
    /// weighted by their mass flows, or without feed the fluid's mean temperature) is its
    /// conductance, plus its Robin `G_ext`. A wall with no measurable excess (within 1e-6 K)
    /// keeps the bound. The solver is advanced by the probe.
    pub fn probe_time_scales(&mut self, flow_span: f64) -> Result<TimeScales, SolverError> {
        let mut ts = self.time_scales().ok_or(SolverError::BadOperatingPoint {
            what: "a probe run".into(),
            why: "the case has no moving fluid with the energy equation to probe".into(),
        })?;
        if !(flow_span.is_finite() && flow_span > 0.0) {
            return Err(SolverError::BadTime(flow_span));
        }
        let half = 0.5 * flow_span * self.accel;
        self.advance_by(half)?;
        let walls = |s: &Solver| -> Vec<(f64, f64)> {
            let m = s.monitors();
            ts.solids
                .iter()
                .map(|w| {
                    let m = m
                        .walls
                        .iter()
                        .find(|x| x.name == w.name)
                        .expect("a wall monitor");
                    (m.energy, m.t_mean)
                })
                .collect()
        };
        let sink = |s: &Solver| -> f64 {
            let fed: f64 = s.inlet_flows.iter().map(|f| f.mass_flow).sum();
            if fed > 0.0 {
                s.inlet_flows
                    .iter()
                    .map(|f| f.mass_flow * f.temperature)
                    .sum::<f64>()
                    / fed
            } else {
                let m = s.monitors();
                let (mut c, mut ct) = (0.0, 0.0);
                for f in m.fluids.iter().filter(|f| f.t_mean.is_finite()) {
                    let mass = s.phase_mass(s.case.phase_index(&f.name).expect("a fluid"));
                    c += mass;
                    ct += mass * f.t_mean;
                }
                ct / c
            }
        };
        let (before, sink0) = (walls(self), sink(self));
        self.advance_by(half)?;
        let (after, sink1) = (walls(self), sink(self));
        let t_sink = 0.5 * (sink0 + sink1);
        for (w, (b, a)) in ts.solids.iter_mut().zip(before.iter().zip(&after)) {
            let q = (a.0 - b.0) / half;
            let excess = 0.5 * (a.1 + b.1) - t_sink;
            let pi = self
                .case
                .phase_index(&w.name)
                .expect("an evolving wall's phase");
            if excess.abs() > 1e-6 && q / excess > 0.0 {
                w.conductance = q / excess + self.robin_g[pi];
                w.tau = w.capacity / w.conductance;
                w.probed = true;
            }
        }
        ts.max_acceleration = quasi_steady_limit(&ts.solids, ts.flow);
        Ok(ts)
    }

    /// The stable-step bounds now [s]: the fluid's (acoustic, viscous, body force; `None` at
    /// rest) and the energy equation's (in the flow's time: with thermal acceleration an
    /// evolving wall's bound is `S` times shorter).
    pub fn step_bounds(&self) -> (Option<crate::physics::fluid::StepBounds>, f64) {
        (
            self.fluid
                .as_ref()
                .map(|f| f.step_bounds(&self.parts, &self.fluid_rates)),
            self.dt_max,
        )
    }
}
