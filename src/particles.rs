//! Struct-of-arrays particle storage: one contiguous vector per field, so the step loop streams
//! through memory and rayon splits it without locks.

/// All particles of a case. Index `i` refers to the same particle in every vector.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    pub dimension: usize,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Zero in 2D.
    pub z: Vec<f64>,
    /// Index into the case's phases.
    pub phase: Vec<u16>,
    /// Stable particle number (order of generation), kept through spatial sorting.
    pub id: Vec<u32>,
    pub mass: Vec<f64>,
    pub rho: Vec<f64>,
    /// Per phase (by phase index), specific heat [J/kg/K] and conductivity [W/m/K]: a phase
    /// is one material, so every particle reads its phase's (16 bytes a particle less than
    /// a copy for each).
    pub phase_heat_cap: Vec<f64>,
    pub phase_heat_cond: Vec<f64>,
    pub temp: Vec<f64>,
    /// dT/dt from the last evaluation of the energy equation [K/s].
    pub temp_rate: Vec<f64>,
    /// Whether the particle integrates its temperature (FLUID, or a wall with evolve_temp).
    pub evolve: Vec<bool>,
    /// Velocity [m/s] (zero while the fluid is at rest).
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vz: Vec<f64>,
    /// Pressure [Pa] (fluid dynamics only).
    pub pressure: Vec<f64>,
    /// `k + 1` for a particle in the buffer of inlet `k` (it moves as the inlet drives it and
    /// joins the flow when it crosses the inlet plane), 0 for every other.
    pub buffer: Vec<u16>,
    /// The id the next particle added gets: ids stay unique for a particle's life, however
    /// many enter and leave.
    pub next_id: u32,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Reserves room for `n` more particles in every field, failing instead of aborting.
    pub fn try_reserve(&mut self, n: usize) -> Result<(), std::collections::TryReserveError> {
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.z,
            &mut self.mass,
            &mut self.rho,
            &mut self.temp,
            &mut self.temp_rate,
            &mut self.vx,
            &mut self.vy,
            &mut self.vz,
            &mut self.pressure,
        ] {
            v.try_reserve(n)?;
        }
        self.phase.try_reserve(n)?;
        self.buffer.try_reserve(n)?;
        self.id.try_reserve(n)?;
        self.evolve.try_reserve(n)
    }

    pub fn position(&self, i: usize) -> [f64; 3] {
        [self.x[i], self.y[i], self.z[i]]
    }

    /// Volume m / rho [m^3] (area in 2D).
    pub fn volume(&self, i: usize) -> f64 {
        self.mass[i] / self.rho[i]
    }

    /// Specific heat of particle `i`'s phase [J/kg/K].
    #[inline]
    pub fn heat_cap(&self, i: usize) -> f64 {
        self.phase_heat_cap[self.phase[i] as usize]
    }

    /// Conductivity of particle `i`'s phase [W/m/K].
    #[inline]
    pub fn heat_cond(&self, i: usize) -> f64 {
        self.phase_heat_cond[self.phase[i] as usize]
    }

    /// Whether some particles are held and some evolve (where held faces can exist).
    pub fn holds_and_evolves(&self) -> bool {
        self.evolve.iter().any(|&e| e) && self.evolve.iter().any(|&e| !e)
    }

    /// Heat capacity m cp [J/K].
    pub fn capacity(&self, i: usize) -> f64 {
        self.mass[i] * self.heat_cap(i)
    }

    /// Total thermal energy sum m cp T [J].
    pub fn thermal_energy(&self) -> f64 {
        crate::parallel::map_reduce(
            self.len(),
            0.0,
            |i| self.capacity(i) * self.temp[i],
            |a, b| a + b,
        )
    }

    /// Thermal energy of the particles whose temperature evolves, counted from `reference`
    /// [J].
    pub fn stored_energy(&self, reference: f64) -> f64 {
        crate::parallel::map_reduce(
            self.len(),
            0.0,
            |i| {
                if self.evolve[i] {
                    self.capacity(i) * (self.temp[i] - reference)
                } else {
                    0.0
                }
            },
            |a, b| a + b,
        )
    }

    /// Adds a particle of volume `volume` made of `phase` (index `index`) at temperature `temp`.
    pub fn push_of_phase(
        &mut self,
        pos: [f64; 3],
        index: usize,
        phase: &crate::case::Phase,
        volume: f64,
        temp: f64,
    ) {
        self.push(
            pos,
            index as u16,
            phase.rho_0 * volume,
            phase.rho_0,
            phase.heat_cap,
            phase.heat_cond,
            temp,
            phase.evolve_temp,
        );
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        pos: [f64; 3],
        phase: u16,
        mass: f64,
        rho: f64,
        heat_cap: f64,
        heat_cond: f64,
        temp: f64,
        evolve: bool,
    ) {
        self.id.push(self.next_id);
        self.next_id += 1;
        self.buffer.push(0);
        self.x.push(pos[0]);
        self.y.push(pos[1]);
        self.z.push(pos[2]);
        self.phase.push(phase);
        self.mass.push(mass);
        self.rho.push(rho);
        self.set_material(phase, heat_cap, heat_cond);
        self.temp.push(temp);
        self.temp_rate.push(0.0);
        self.evolve.push(evolve);
        self.vx.push(0.0);
        self.vy.push(0.0);
        self.vz.push(0.0);
        self.pressure.push(0.0);
    }

    /// Records `phase`'s material. A phase is one material: a particle of it with another
    /// is a caller's error (cases generate every particle from its phase).
    fn set_material(&mut self, phase: u16, heat_cap: f64, heat_cond: f64) {
        let ph = phase as usize;
        if self.phase_heat_cap.len() <= ph {
            self.phase_heat_cap.resize(ph + 1, f64::NAN);
            self.phase_heat_cond.resize(ph + 1, f64::NAN);
        }
        let (cap, cond) = (&mut self.phase_heat_cap[ph], &mut self.phase_heat_cond[ph]);
        if cap.is_nan() && cond.is_nan() {
            (*cap, *cond) = (heat_cap, heat_cond);
        }
        assert!(
            cap.to_bits() == heat_cap.to_bits() && cond.to_bits() == heat_cond.to_bits(),
            "phase {phase} holds heat_cap {cap}, heat_cond {cond}: a particle of it cannot \
             have {heat_cap}, {heat_cond}"
        );
    }

    pub fn velocity(&self, i: usize) -> [f64; 3] {
        [self.vx[i], self.vy[i], self.vz[i]]
    }

    /// Reorders every field so that new index `n` holds old particle `order[n]`.
    pub fn permute(&mut self, order: &[usize]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            *v = order.iter().map(|&i| v[i]).collect();
        }
        apply(&mut self.x, order);
        apply(&mut self.y, order);
        apply(&mut self.z, order);
        apply(&mut self.phase, order);
        apply(&mut self.id, order);
        apply(&mut self.mass, order);
        apply(&mut self.rho, order);
        apply(&mut self.temp, order);
        apply(&mut self.temp_rate, order);
        apply(&mut self.evolve, order);
        apply(&mut self.vx, order);
        apply(&mut self.vy, order);
        apply(&mut self.vz, order);
        apply(&mut self.pressure, order);
        apply(&mut self.buffer, order);
    }

    /// Takes particle `i` out, moving the last particle into its place (the order is the
    /// caller's to restore: a re-sort follows).
    pub fn swap_remove(&mut self, i: usize) {
        self.x.swap_remove(i);
        self.y.swap_remove(i);
        self.z.swap_remove(i);
        self.phase.swap_remove(i);
        self.id.swap_remove(i);
        self.mass.swap_remove(i);
        self.rho.swap_remove(i);
        self.temp.swap_remove(i);
        self.temp_rate.swap_remove(i);
        self.evolve.swap_remove(i);
        self.vx.swap_remove(i);
        self.vy.swap_remove(i);
        self.vz.swap_remove(i);
        self.pressure.swap_remove(i);
        self.buffer.swap_remove(i);
    }

    /// Bytes held by the particle arrays.
    pub fn bytes(&self) -> usize {
        let n = self.x.capacity();
        n * (14 * std::mem::size_of::<f64>() + 2 + 2 + 4 + 1)
    }
}
