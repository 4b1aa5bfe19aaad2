//! What a user watches: per wall its heat flow, energy, temperatures, wetted area, heat flux
//! and heat transfer coefficient; per fluid its temperature range; the total thermal energy.
//!
//! **Wetted area.** With the wall's colour `chi_w(x) = sum_{j in w} V_j W(x - x_j)` (about 1 in
//! the wall, 0 outside), `|grad chi_w|` integrates to the contact area over a band of one kernel
//! support on either side of the interface. Half of it lies on each side, so
//!
//! ```text
//! A_w = sum_{i not in w} V_i g_i + sum_{j in w} V_j g_j,
//! g_i = | sum_{j in w}     V_j grad W_ij |   (i outside the wall),
//! g_j = | sum_{i not in w} V_i grad W_ji |   (j in the wall),
//! ```
//!
//! counts both halves with the particles that are there. It is the area in contact with every
//! other phase (fluid or another wall), the same set that `Q` flows into.
//!
//! **Reference temperatures.** The weights `V g` are concentrated within one support of the
//! interface. `T_ref` is the `V g`-weighted mean temperature of the particles outside the wall,
//! `T_surface` that of the wall's own particles, and `htc = q / (T_surface - T_ref)`.

use rayon::prelude::*;

use crate::kernel::Kernel;
use crate::neighbours::CellList;
use crate::particles::Particles;

/// Interface weights of one wall phase, built once while particles do not move.
#[derive(Debug, Clone, Default)]
pub struct WallSurface {
    pub phase: u16,
    /// Wall particles with neighbours in other phases (where its heat flow passes).
    pub interface: Vec<u32>,
    /// (particle, V g) for the wall's own particles near the interface.
    pub inside: Vec<(u32, f64)>,
    /// (particle, V g) for other particles near the wall.
    pub outside: Vec<(u32, f64)>,
    pub area: f64,
}

/// A wall surface as monitors read it (see [`WallSurface::read`]): its area [m^2; 2D: per
/// metre], the weighted temperatures of its own particles and of those outside it [K] (NaN
/// where no particle weighs), and the summed heat of its interface particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceReading {
    pub area: f64,
    pub t_surface: f64,
    pub t_ref: f64,
    pub heat: f64,
}

/// Particle `i`'s interface weight `V_i g_i` for `phase`'s surface (see the module's notes)
/// and whether it is the wall's own; `None` where no particle across the interface is within
/// reach.
fn interface_weight(
    parts: &Particles,
    cells: &CellList,
    kernel: &(impl Kernel + ?Sized),
    phase: u16,
    i: usize,
) -> Option<(f64, bool)> {
    if !cells.meets_other_phases(i) {
        // No other phase within the radius plus the skin at the last sort, so none within
        // the radius now (the search covers half a skin of motion): the full search of
        // every particle away from the interface was most of a moving case's reading.
        return None;
    }
    let mine = parts.phase[i] == phase;
    let mut g = [0.0; 3];
    let mut touches = false;
    cells.for_each_neighbour(parts, i, |j, d, r2| {
        if (parts.phase[j] == phase) == mine {
            return;
        }
        touches = true;
        let s = parts.volume(j) * kernel.dw_dr_over_r(r2.sqrt());
        for a in 0..3 {
            g[a] += s * d[a];
        }
    });
    touches.then(|| {
        let g = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        (parts.volume(i) * g, mine)
    })
}

impl WallSurface {
    pub fn build(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        phase: u16,
    ) -> Self {
        let weights: Vec<(u32, f64, bool)> = (0..parts.len())
            .into_par_iter()
            .filter_map(|i| {
                let (w, mine) = interface_weight(parts, cells, kernel, phase, i)?;
                Some((i as u32, w, mine))
            })
            .collect();
        let inside: Vec<(u32, f64)> = weights.iter().filter(|w| w.2).map(|w| (w.0, w.1)).collect();
        let outside: Vec<(u32, f64)> = weights
            .iter()
            .filter(|w| !w.2)
            .map(|w| (w.0, w.1))
            .collect();
        let area = inside.iter().chain(&outside).map(|w| w.1).sum();
        WallSurface {
            phase,
            interface: inside.iter().map(|w| w.0).collect(),
            inside,
            outside,
            area,
        }
    }

    /// What a monitor reads of `phase`'s surface at the current positions, as [`Self::build`]
    /// and its readers give it, in one pass that keeps no lists: the area, the `V g`-weighted
    /// temperatures on either side, and `heat(j)` summed over the wall's interface particles.
    /// A moving wall's surface changes with every step, and the lists built for one reading
    /// were the largest block allocated beside the running solver (16 to 24 bytes for each
    /// particle within a support of the interface). Summed by
    /// [`map_reduce`](crate::parallel::map_reduce): the same bits whatever the thread count.
    pub fn read(
        parts: &Particles,
        cells: &CellList,
        kernel: &(impl Kernel + ?Sized),
        phase: u16,
        heat: impl Fn(usize) -> f64 + Sync,
    ) -> SurfaceReading {
        let n = parts.len();
        // [area, sum g T inside, sum g inside, sum g T outside, sum g outside, heat]
        let of = |i: usize| -> [f64; 6] {
            let Some((w, mine)) = interface_weight(parts, cells, kernel, phase, i) else {
                return [0.0; 6];
            };
            let t = parts.temp[i];
            if mine {
                [w, w * t, w, 0.0, 0.0, heat(i)]
            } else {
                [w, 0.0, 0.0, w * t, w, 0.0]
            }
        };
        let add = |a: [f64; 6], b: [f64; 6]| std::array::from_fn(|k| a[k] + b[k]);
        let s = crate::parallel::map_reduce(n, [0.0; 6], of, add);
        let mean = |sum: f64, weight: f64| if weight > 0.0 { sum / weight } else { f64::NAN };
        SurfaceReading {
            area: s[0],
            t_surface: mean(s[1], s[2]),
            t_ref: mean(s[3], s[4]),
            heat: s[5],
        }
    }

    /// [`Self::read`] from the kept lists.
    pub fn reading(&self, temp: &[f64], heat: impl Fn(usize) -> f64) -> SurfaceReading {
        SurfaceReading {
            area: self.area,
            t_surface: self.t_surface(temp),
            t_ref: self.t_ref(temp),
            heat: self.interface.iter().map(|&j| heat(j as usize)).sum(),
        }
    }

    fn weighted_temp(list: &[(u32, f64)], temp: &[f64]) -> f64 {
        let (s, w) = list.iter().fold((0.0, 0.0), |(s, w), &(i, g)| {
            (s + g * temp[i as usize], w + g)
        });
        if w > 0.0 {
            s / w
        } else {
            f64::NAN
        }
    }

    pub fn t_surface(&self, temp: &[f64]) -> f64 {
        Self::weighted_temp(&self.inside, temp)
    }

    pub fn t_ref(&self, temp: &[f64]) -> f64 {
        Self::weighted_temp(&self.outside, temp)
    }

    pub fn bytes(&self) -> usize {
        self.interface.capacity() * 4 + (self.inside.capacity() + self.outside.capacity()) * 16
    }
}

/// The whole boundary of a phase, free and wetted faces alike. With the colour of the
/// phase's own particles `chi = sum_j V_j W(x - x_j)`, `|grad chi|` integrates across a face to
/// 1 over a band of one support on either side; the body holds the inner half, so
/// `sum V_i |grad chi|_i` over its particles is half the boundary's area, and the terms vanish
/// inside the body. Returns (particle id, `V_i |grad chi|_i`) for the particles of `phase` on
/// it.
pub fn phase_boundary(
    parts: &Particles,
    cells: &CellList,
    kernel: &(impl Kernel + ?Sized),
    phase: u16,
) -> Vec<(u32, f64)> {
    let raw: Vec<(u32, f64, f64)> = (0..parts.len())
        .into_par_iter()
        .filter(|&i| parts.phase[i] == phase)
        .map(|i| {
            let mut g = [0.0; 3];
            cells.for_each_neighbour(parts, i, |j, d, r2| {
                if parts.phase[j] != phase {
                    return;
                }
                let s = parts.volume(j) * kernel.dw_dr_over_r(r2.sqrt());
                for a in 0..3 {
                    g[a] += s * d[a];
                }
            });
            let g = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            (parts.id[i], parts.volume(i) * g, g)
        })
        .collect();
    // Inside the body the gradient cancels to round-off; at a face it is of order 1 / support.
    let floor = 1e-6 / kernel.support();
    raw.into_iter()
        .filter(|w| w.2 > floor)
        .map(|w| (w.0, w.1))
        .collect()
}

#[derive(Debug, Clone, PartialEq)]
pub struct WallMonitor {
    pub name: String,
    /// Heat flow from the wall into everything else [W] (positive: the wall heats).
    pub heat_flow: f64,
    /// Cumulative energy that left the wall since the start [J].
    pub energy: f64,
    /// Mass-weighted mean temperature [K].
    pub t_mean: f64,
    /// Interface-weighted wall temperature [K].
    pub t_surface: f64,
    /// Wetted area [m^2] (2D: per metre of depth).
    pub area: f64,
    /// Mean heat flux Q / A [W/m^2].
    pub heat_flux: f64,
    /// Near-wall reference temperature of the surroundings [K].
    pub t_ref: f64,
    /// q / (T_surface - T_ref) [W/m^2/K].
    pub htc: f64,
    /// Energy taken in from outside through a Robin interface since the start [J] (`None`:
    /// the wall has none).
    pub external_energy: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FluidMonitor {
    pub name: String,
    /// Mass-weighted mean, lowest and highest temperature [K]; NaN while an outlet has
    /// drained the phase (written as empty cells).
    pub t_mean: f64,
    pub t_min: f64,
    pub t_max: f64,
    /// Particles of the phase in the model now.
    pub particles: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Monitors {
    pub time: f64,
    /// sum m cp T over every particle [J].
    pub thermal_energy: f64,
    /// sum m cp T over the particles whose temperature evolves (fluids, evolving walls) [J]:
    /// the heat stored in the model, which fixed walls exchange with the outside.
    pub stored_energy: f64,
    pub walls: Vec<WallMonitor>,
    pub fluids: Vec<FluidMonitor>,
    /// Per temperature region: its name and the heat it has put into the fluid [J].
    pub holds: Vec<(String, f64)>,
    /// With inlets or outlets: each fluid's mass `F.mass` [kg], and the mass and enthalpy
    /// each inlet has fed (`I.M`, `I.H_total`) and each outlet let out (`O.M`, `O.H_total`)
    /// since the start [kg, J].
    pub open: Vec<(String, f64)>,
}

impl Monitors {
    /// Column names of [`Monitors::values`], in order.
    pub fn columns(&self) -> Vec<String> {
        let mut c = vec![
            "time".to_string(),
            "thermal_energy".to_string(),
            "stored_energy".to_string(),
        ];
        for w in &self.walls {
            for f in ["Q", "E", "T_mean", "T_surface", "A", "q", "T_ref", "htc"] {
                c.push(format!("{}.{f}", w.name));
            }
            if w.external_energy.is_some() {
                c.push(format!("{}.E_ext", w.name));
            }
        }
        for f in &self.fluids {
            for k in ["T_mean", "T_min", "T_max"] {
                c.push(format!("{}.{k}", f.name));
            }
        }
        for (name, _) in &self.holds {
            c.push(format!("{name}.E"));
        }
        c.extend(self.open.iter().map(|o| o.0.clone()));
        c
    }

    /// The values as CSV cells: a missing one (see [`Monitors::first_non_finite`]) empty.
    pub fn cells(&self) -> Vec<String> {
        self.values()
            .iter()
            .map(|v| {
                if v.is_finite() {
                    format!("{v:.12e}")
                } else {
                    String::new()
                }
            })
            .collect()
    }

    pub fn values(&self) -> Vec<f64> {
        self.entries().into_iter().map(|e| e.0).collect()
    }

    /// Each value of [`Monitors::values`] with whether it may be missing (the temperatures
    /// of a fluid phase an outlet has drained).
    fn entries(&self) -> Vec<(f64, bool)> {
        let present = |x: f64| (x, false);
        let mut v: Vec<(f64, bool)> = [self.time, self.thermal_energy, self.stored_energy]
            .map(present)
            .to_vec();
        for w in &self.walls {
            v.extend(
                [
                    w.heat_flow,
                    w.energy,
                    w.t_mean,
                    w.t_surface,
                    w.area,
                    w.heat_flux,
                    w.t_ref,
                    w.htc,
                ]
                .map(present),
            );
            v.extend(w.external_energy.map(present));
        }
        for f in &self.fluids {
            v.extend([f.t_mean, f.t_min, f.t_max].map(|t| (t, f.particles == 0)));
        }
        v.extend(self.holds.iter().map(|h| present(h.1)));
        v.extend(self.open.iter().map(|o| present(o.1)));
        v
    }

    /// The first monitor that is not a finite number, by column name, if any.
    pub fn first_non_finite(&self) -> Option<(String, f64)> {
        self.entries()
            .into_iter()
            .zip(self.columns())
            .find(|((v, missing), _)| !v.is_finite() && !missing)
            .map(|((v, _), c)| (c, v))
    }

    pub fn wall(&self, name: &str) -> Option<&WallMonitor> {
        self.walls.iter().find(|w| w.name == name)
    }

    pub fn fluid(&self, name: &str) -> Option<&FluidMonitor> {
        self.fluids.iter().find(|f| f.name == name)
    }
}

/// Mass-weighted mean, minimum and maximum temperature of the particles of `phase`.
pub fn phase_temperatures(parts: &Particles, phase: u16) -> (f64, f64, f64) {
    let none = (0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
    let (mt, m, lo, hi) = crate::parallel::map_reduce(
        parts.len(),
        none,
        |i| {
            if parts.phase[i] == phase {
                let t = parts.temp[i];
                (parts.mass[i] * t, parts.mass[i], t, t)
            } else {
                none
            }
        },
        |a, b| (a.0 + b.0, a.1 + b.1, a.2.min(b.2), a.3.max(b.3)),
    );
    (mt / m, lo, hi)
}
