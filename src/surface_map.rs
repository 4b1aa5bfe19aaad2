//! Heat-transfer maps on a wall's STL surface, per triangle, for a thermal finite-element model.
//!
//! **Where a particle's heat goes.** Every particle of the wall is projected onto the mesh (in
//! the wall's reference pose, where the mesh was placed) and its heat flow is spread over the
//! surface around its projection `c` with the weight `K(d) = (1 - (d/R)^2)^2`, `R` the kernel
//! support, integrated over each triangle (sampled at about one point per `dx^2`). The weights
//! of one particle sum to one, so the map's total `sum_t q_t A_t` is the wall's heat flow to
//! round-off, for any mesh; a flat face of large triangles still gets a smooth, uniform flux
//! (no lattice aliasing), and triangles smaller than `dx` each get their share. A particle
//! whose surroundings have no sample (a mesh far from the wall) gives all to its closest
//! triangle.
//!
//! **What each triangle gets.** With each wall particle's heat flow out of the wall
//! `Q_p = -sum_j a_pj (T_j - T_p)` and conductance `G_p = sum_j a_pj` over its pairs with
//! other phases (the energy equation's own pair terms), and weights `w_pt`:
//!
//! ```text
//! Q_t = sum_p w_pt Q_p,   G_t = sum_p w_pt G_p,
//! q = Q_t / A_t,   T_surface = sum_p w_pt G_p T_p / G_t,   T_ref = T_surface - Q_t / G_t,
//! htc = q / (T_surface - T_ref) = G_t / A_t.
//! ```
//!
//! `T_ref` is the near-wall fluid temperature the wall exchanges with (its partners'
//! temperatures weighted by their pair conductances), so `htc` is relative to the fluid within
//! one kernel support of the wall.
//!
//! **Averages** follow the practice for HTC maps handed to a thermal FE model: the heat flux
//! and the temperature difference are averaged separately over the window and then divided,
//! `htc_avg = <q> / <T_surface - T_ref>`, so the averaged map carries the averaged heat (a
//! mean of ratios would not).

use rayon::prelude::*;

use crate::geometry::stl::SharedMesh;

/// What a case asks to be mapped (validated).
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceOutput {
    /// File stem of the outputs.
    pub name: String,
    /// The wall phase.
    pub phase: usize,
    pub mesh: SharedMesh,
    /// Between two written maps [s].
    pub interval: f64,
    /// Averaging window `[t0, t1]` [s] (absolute times; the whole run by default).
    pub average: (f64, f64),
}

/// Per triangle: the values a map file holds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapValues {
    /// Heat flux out of the wall [W/m^2].
    pub q: Vec<f64>,
    pub t_surface: Vec<f64>,
    pub t_ref: Vec<f64>,
    /// [W/m^2/K]; 0 where undefined (no fluid near, or no temperature difference).
    pub htc: Vec<f64>,
}

impl MapValues {
    fn zeros(n: usize) -> Self {
        MapValues {
            q: vec![0.0; n],
            t_surface: vec![0.0; n],
            t_ref: vec![0.0; n],
            htc: vec![0.0; n],
        }
    }
}

/// The time integrals of a map over its window so far.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Integrals {
    /// `int Q_t dt` [J].
    pub heat: Vec<f64>,
    /// `int (T_surface - T_ref) dt` [K s].
    pub excess: Vec<f64>,
    /// `int T_surface dt` [K s].
    pub surface: Vec<f64>,
    /// Time covered [s].
    pub time: f64,
}

/// Sums of one instant, per triangle.
#[derive(Debug, Clone, Default)]
pub struct Sums {
    pub heat: Vec<f64>,
    conductance: Vec<f64>,
    conductance_temp: Vec<f64>,
    weight: Vec<f64>,
    weight_temp: Vec<f64>,
}

/// One particle's exchange with other phases: heat out of the wall `Q_p` [W], conductance
/// `G_p` [W/K] and temperature.
#[derive(Debug, Clone, Copy)]
pub struct Exchange {
    pub heat_out: f64,
    pub conductance: f64,
    pub temp: f64,
}

pub struct SurfaceMap {
    pub output: SurfaceOutput,
    /// Entries of particle id `k`: `first[k]..first[k + 1]`.
    first: Vec<u32>,
    triangle: Vec<u32>,
    weight: Vec<f64>,
    /// Areas of the triangles [m^2].
    pub area: Vec<f64>,
    pub integrals: Integrals,
    /// The sums of the last energy step (buffers reused step to step).
    scratch: Sums,
}

/// Points on triangle `(a, b, c)` about `s` apart, each with its share of the area (the
/// shares sum to the area exactly): rows parallel to the longest edge, each row's points
/// evenly spread over its width.
fn sample_triangle(corners: [[f64; 3]; 3], s: f64, out: &mut Vec<([f64; 3], f64)>) {
    let edge = |i: usize| {
        let (p, q) = (corners[i], corners[(i + 1) % 3]);
        ((0..3).map(|k| (q[k] - p[k]).powi(2)).sum::<f64>()).sqrt()
    };
    let i = (0..3)
        .max_by(|&x, &y| edge(x).total_cmp(&edge(y)))
        .expect("three edges");
    let (a, b, c) = (corners[i], corners[(i + 1) % 3], corners[(i + 2) % 3]);
    let len = edge(i);
    let e1: [f64; 3] = std::array::from_fn(|k| (b[k] - a[k]) / len);
    let ac: [f64; 3] = std::array::from_fn(|k| c[k] - a[k]);
    let cu = (0..3).map(|k| ac[k] * e1[k]).sum::<f64>();
    let perp: [f64; 3] = std::array::from_fn(|k| ac[k] - cu * e1[k]);
    let height = perp.iter().map(|x| x * x).sum::<f64>().sqrt();
    let e2 = perp.map(|x| x / height);
    let rows = ((height / s).ceil() as usize).max(1);
    let dv = height / rows as f64;
    for j in 0..rows {
        let v = (j as f64 + 0.5) * dv;
        let f = v / height;
        // The row runs from a + f (c - a) to b + f (c - b), in the edge's direction.
        let (ul, ur) = (cu * f, len + (cu - len) * f);
        let width = ur - ul;
        let cols = ((width / s).ceil() as usize).max(1);
        let du = width / cols as f64;
        for k in 0..cols {
            let u = ul + (k as f64 + 0.5) * du;
            out.push((
                std::array::from_fn(|m| a[m] + u * e1[m] + v * e2[m]),
                dv * du,
            ));
        }
    }
}

impl SurfaceMap {
    /// Maps the particles of `output.phase`, given as (id, position in the reference pose),
    /// onto the mesh, spreading over a radius `radius` with samples about `spacing` apart.
    pub fn build(
        output: SurfaceOutput,
        members: &[(u32, [f64; 3])],
        radius: f64,
        spacing: f64,
    ) -> Self {
        let mesh = &output.mesh;
        let nt = mesh.triangles.len();
        let area: Vec<f64> = (0..nt).map(|t| mesh.triangle(t).0).collect();
        // Samples of the surface, hashed in cells of the spreading radius.
        let mut samples: Vec<([f64; 3], f64, u32)> = Vec::new();
        let mut buf = Vec::new();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            buf.clear();
            sample_triangle(tri.map(|v| mesh.vertices[v as usize]), spacing, &mut buf);
            samples.extend(buf.iter().map(|&(p, a)| (p, a, t as u32)));
        }
        let cell = |p: [f64; 3]| p.map(|x| (x / radius).floor() as i64);
        let mut grid: rustc_hash::FxHashMap<[i64; 3], Vec<u32>> = Default::default();
        for (k, s) in samples.iter().enumerate() {
            grid.entry(cell(s.0)).or_default().push(k as u32);
        }
        let r2 = radius * radius;
        let entries: Vec<(u32, Vec<(u32, f64)>)> = members
            .par_iter()
            .map(|&(id, x)| {
                let (near, c) = mesh.closest(x);
                let home = cell(c);
                let mut w: Vec<(u32, f64)> = Vec::new();
                for dz in -1..=1 {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            let Some(list) = grid.get(&[home[0] + dx, home[1] + dy, home[2] + dz])
                            else {
                                continue;
                            };
                            for &k in list {
                                let (p, a, t) = samples[k as usize];
                                let d2: f64 = (0..3).map(|m| (p[m] - c[m]).powi(2)).sum();
                                if d2 >= r2 {
                                    continue;
                                }
                                let x = 1.0 - d2 / r2;
                                let add = a * x * x * x;
                                match w.iter_mut().find(|e| e.0 == t) {
                                    Some(e) => e.1 += add,
                                    None => w.push((t, add)),
                                }
                            }
                        }
                    }
                }
                let total: f64 = w.iter().map(|e| e.1).sum();
                // Shares below 1e-6 are dropped; the rest renormalised to sum to one.
                w.retain(|e| e.1 > 1e-6 * total);
                let total: f64 = w.iter().map(|e| e.1).sum();
                if w.is_empty() || total <= 0.0 {
                    w = vec![(near as u32, 1.0)];
                } else {
                    for e in &mut w {
                        e.1 /= total;
                    }
                }
                w.sort_by_key(|e| e.0);
                (id, w)
            })
            .collect();
        let ids = members.iter().map(|m| m.0 as usize + 1).max().unwrap_or(0);
        let mut count = vec![0u32; ids + 1];
        for (id, w) in &entries {
            count[*id as usize + 1] = w.len() as u32;
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let first = count;
        let total = *first.last().unwrap_or(&0) as usize;
        let (mut triangle, mut weight) = (vec![0u32; total], vec![0.0; total]);
        for (id, w) in entries {
            let start = first[id as usize] as usize;
            for (k, (t, x)) in w.into_iter().enumerate() {
                triangle[start + k] = t;
                weight[start + k] = x;
            }
        }
        SurfaceMap {
            output,
            first,
            triangle,
            weight,
            area,
            integrals: Integrals::default(),
            scratch: Sums::default(),
        }
    }

    fn triangles(&self) -> usize {
        self.area.len()
    }

    /// Per-triangle sums over the wall's particles: `exchange(i)` for particle index `i` of
    /// id `ids[i]` (`None` for particles of other phases).
    pub fn gather(&self, ids: &[u32], exchange: impl Fn(usize) -> Option<Exchange>) -> Sums {
        let mut s = Sums::default();
        self.gather_into(&mut s, ids, exchange);
        s
    }

    /// [`Self::gather`] into `s`, reusing its buffers.
    fn gather_into(&self, s: &mut Sums, ids: &[u32], exchange: impl Fn(usize) -> Option<Exchange>) {
        let nt = self.triangles();
        for v in [
            &mut s.heat,
            &mut s.conductance,
            &mut s.conductance_temp,
            &mut s.weight,
            &mut s.weight_temp,
        ] {
            v.clear();
            v.resize(nt, 0.0);
        }
        for (i, &id) in ids.iter().enumerate() {
            let id = id as usize;
            if id + 1 >= self.first.len() || self.first[id] == self.first[id + 1] {
                continue;
            }
            let Some(e) = exchange(i) else { continue };
            for k in self.first[id] as usize..self.first[id + 1] as usize {
                let (t, w) = (self.triangle[k] as usize, self.weight[k]);
                s.heat[t] += w * e.heat_out;
                s.conductance[t] += w * e.conductance;
                s.conductance_temp[t] += w * e.conductance * e.temp;
                s.weight[t] += w;
                s.weight_temp[t] += w * e.temp;
            }
        }
    }

    /// Gathers the sums of an energy step over `[t0, t1]` (as [`Self::gather`]) and adds them
    /// to the averages, in buffers kept between steps.
    pub fn accumulate_step(
        &mut self,
        ids: &[u32],
        exchange: impl Fn(usize) -> Option<Exchange>,
        t0: f64,
        t1: f64,
    ) {
        let mut s = std::mem::take(&mut self.scratch);
        self.gather_into(&mut s, ids, exchange);
        self.accumulate(&s, t0, t1);
        self.scratch = s;
    }

    /// Surface temperature and temperature difference of triangle `t` from `s`.
    fn temperatures(s: &Sums, t: usize) -> (f64, f64) {
        if s.conductance[t] > 0.0 {
            let ts = s.conductance_temp[t] / s.conductance[t];
            (ts, s.heat[t] / s.conductance[t])
        } else if s.weight[t] > 0.0 {
            (s.weight_temp[t] / s.weight[t], 0.0)
        } else {
            (f64::NAN, 0.0)
        }
    }

    /// The map of one instant.
    pub fn values(&self, s: &Sums) -> MapValues {
        let nt = self.triangles();
        let mut v = MapValues::zeros(nt);
        for t in 0..nt {
            let (ts, excess) = Self::temperatures(s, t);
            v.q[t] = s.heat[t] / self.area[t];
            v.t_surface[t] = ts;
            v.t_ref[t] = ts - excess;
            v.htc[t] = s.conductance[t] / self.area[t];
        }
        v
    }

    /// Adds the part of the interval `[t0, t1]` (over which the sums `s` held) that lies in
    /// the averaging window.
    fn accumulate(&mut self, s: &Sums, t0: f64, t1: f64) {
        let (w0, w1) = self.output.average;
        let dt = t1.min(w1) - t0.max(w0);
        if dt <= 0.0 {
            return;
        }
        let nt = self.triangles();
        let i = &mut self.integrals;
        if i.heat.len() != nt {
            *i = Integrals {
                heat: vec![0.0; nt],
                excess: vec![0.0; nt],
                surface: vec![0.0; nt],
                time: 0.0,
            };
        }
        for t in 0..nt {
            let (ts, excess) = Self::temperatures(s, t);
            i.heat[t] += s.heat[t] * dt;
            i.excess[t] += excess * dt;
            i.surface[t] += if ts.is_finite() { ts * dt } else { 0.0 };
        }
        i.time += dt;
    }

    /// The map averaged over the window so far (`None` before any time of it has passed).
    pub fn averaged(&self) -> Option<MapValues> {
        let i = &self.integrals;
        if i.time <= 0.0 {
            return None;
        }
        let nt = self.triangles();
        let mut v = MapValues::zeros(nt);
        for t in 0..nt {
            let q = i.heat[t] / (i.time * self.area[t]);
            let excess = i.excess[t] / i.time;
            v.q[t] = q;
            v.t_surface[t] = i.surface[t] / i.time;
            v.t_ref[t] = v.t_surface[t] - excess;
            v.htc[t] = if excess.abs() > 1e-9 { q / excess } else { 0.0 };
        }
        Some(v)
    }

    pub fn bytes(&self) -> usize {
        self.first.capacity() * 4
            + self.triangle.capacity() * 4
            + self.weight.capacity() * 8
            + self.area.capacity() * 8
            + 3 * 8 * self.area.len()
    }
}
