//! Heat-transfer maps on a wall's STL surface, per triangle, for a thermal finite-element model.
//!
//! **Where a particle's heat goes.** Every particle of the wall (in the wall's reference pose,
//! where the mesh was placed) gets, for each face of the mesh within the kernel support `R` of
//! it (its near triangles grouped by normal, within about 25 degrees), a spread over that face
//! around its closest point `c` on it with the weight `K(d) = (1 - (d/R)^2)^3`, integrated over
//! each triangle (sampled at about one point per `dx^2`) and folded back at the face's edges
//! and corners by mirror images of `c` (across the nearest edge where the face meets another
//! or ends, across the nearest one not parallel to it, and across both), so a uniform flux maps
//! uniformly up to the edges. Each spread sums to one. At each energy step the particle's heat
//! is split between its faces by how squarely each faces its partners, `max(0, n . u)` with
//! `u = sum_j a_pj (x_j - x_p)` over its pairs with other phases: the heat goes to the face it
//! crosses, not to a dry face nearby (edges, thin walls wetted on one side). The map's total
//! `sum_t q_t A_t` is the wall's heat flow to round-off, for any mesh; triangles smaller than
//! `dx` each get their share. A particle deeper than `R` gives all to its closest triangle.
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
/// `G_p` [W/K], temperature, and the direction its partners lie in (in the mesh's reference
/// pose; any length).
#[derive(Debug, Clone, Copy)]
pub struct Exchange {
    pub heat_out: f64,
    pub conductance: f64,
    pub temp: f64,
    pub toward: [f64; 3],
}

pub struct SurfaceMap {
    pub output: SurfaceOutput,
    /// Entries of particle id `k`: `first[k]..first[k + 1]`, each a triangle, its share of
    /// its side's spread and which of the particle's sides it belongs to.
    first: Vec<u32>,
    triangle: Vec<u32>,
    weight: Vec<f64>,
    side: Vec<u8>,
    /// Sides of particle id `k`: `side_first[k]..side_first[k + 1]`, each the outward normal
    /// of a face within the spreading radius (reference pose).
    side_first: Vec<u32>,
    side_normal: Vec<[f64; 3]>,
    /// Areas of the triangles [m^2].
    pub area: Vec<f64>,
    pub integrals: Integrals,
    /// The sums of the last energy step (buffers reused step to step).
    scratch: Sums,
}

/// Triangles whose normals agree to within about 25 degrees belong to one face of a particle.
const SAME_FACE: f64 = 0.9;
/// The most faces a particle's heat is split between (a corner has three).
const MAX_SIDES: usize = 4;

/// A face near a particle: its outward normal, and the particle's spread over its triangles
/// (shares summing to one).
struct Side {
    normal: [f64; 3],
    shares: Vec<(u32, f64)>,
}

impl Side {
    fn whole(t: u32, normal: [f64; 3]) -> Self {
        Side {
            normal,
            shares: vec![(t, 1.0)],
        }
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

/// The point of the line through `a` and `b` closest to `p` (`u` along it from `a`, in units
/// of `b - a`).
fn line_parameter(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab: [f64; 3] = std::array::from_fn(|k| b[k] - a[k]);
    let ap: [f64; 3] = std::array::from_fn(|k| p[k] - a[k]);
    dot(ap, ab) / dot(ab, ab).max(f64::MIN_POSITIVE)
}

fn closest_on_line(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let u = line_parameter(p, a, b);
    std::array::from_fn(|k| a[k] + u * (b[k] - a[k]))
}

/// The mirror image of `p` across the line through `a` and `b`.
fn reflect(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let f = closest_on_line(p, a, b);
    std::array::from_fn(|k| 2.0 * f[k] - p[k])
}

fn closest_on_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let u = line_parameter(p, a, b).clamp(0.0, 1.0);
    std::array::from_fn(|k| a[k] + u * (b[k] - a[k]))
}

/// A mesh sampled for spreading: points about `spacing` apart with their areas and triangles,
/// hashed in cells of the spreading radius, the triangles' normals, and each edge's two
/// triangles.
struct Sampled<'a> {
    mesh: &'a crate::geometry::stl::Mesh,
    normal: Vec<[f64; 3]>,
    samples: Vec<([f64; 3], f64, u32)>,
    grid: rustc_hash::FxHashMap<[i64; 3], Vec<u32>>,
    edges: rustc_hash::FxHashMap<(u32, u32), [u32; 2]>,
    radius: f64,
}

impl<'a> Sampled<'a> {
    fn new(mesh: &'a crate::geometry::stl::Mesh, radius: f64, spacing: f64) -> Self {
        let normal = (0..mesh.triangles.len())
            .map(|t| mesh.triangle(t).2)
            .collect();
        let mut samples = Vec::new();
        let mut buf = Vec::new();
        for (t, tri) in mesh.triangles.iter().enumerate() {
            buf.clear();
            sample_triangle(tri.map(|v| mesh.vertices[v as usize]), spacing, &mut buf);
            samples.extend(buf.iter().map(|&(p, a)| (p, a, t as u32)));
        }
        let mut s = Sampled {
            mesh,
            normal,
            samples,
            grid: Default::default(),
            edges: Default::default(),
            radius,
        };
        for (k, p) in s.samples.iter().enumerate() {
            s.grid.entry(s.cell(p.0)).or_default().push(k as u32);
        }
        // A closed mesh: two triangles an edge.
        for (t, tri) in mesh.triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                s.edges
                    .entry((a.min(b), a.max(b)))
                    .and_modify(|p| p[1] = t as u32)
                    .or_insert([t as u32, u32::MAX]);
            }
        }
        s
    }

    fn cell(&self, p: [f64; 3]) -> [i64; 3] {
        p.map(|x| (x / self.radius).floor() as i64)
    }

    /// Calls `f` with the samples within `reach` cells of `p`'s.
    fn around(&self, p: [f64; 3], reach: i64, mut f: impl FnMut(&([f64; 3], f64, u32))) {
        let home = self.cell(p);
        for dz in -reach..=reach {
            for dy in -reach..=reach {
                for dx in -reach..=reach {
                    if let Some(list) = self.grid.get(&[home[0] + dx, home[1] + dy, home[2] + dz]) {
                        list.iter().for_each(|&k| f(&self.samples[k as usize]));
                    }
                }
            }
        }
    }

    /// The spreading weight at squared distance `d2`: `(1 - d2 / R^2)^3` within the radius.
    fn kernel(&self, d2: f64) -> f64 {
        let x = 1.0 - d2 / (self.radius * self.radius);
        if x > 0.0 {
            x * x * x
        } else {
            0.0
        }
    }

    /// The faces within the radius of `x`: its near triangles, nearest first, grouped by
    /// normal, each face seeded (and its normal set) by its nearest; at most [`MAX_SIDES`],
    /// the rest joining the face whose normal they are closest to.
    fn faces_near(&self, x: [f64; 3]) -> Vec<([f64; 3], Vec<u32>)> {
        let r2 = self.radius * self.radius;
        let mut near: Vec<(u32, f64)> = Vec::new();
        self.around(x, 1, |&(p, _, t)| {
            let d2 = dist2(p, x);
            if d2 < r2 {
                match near.iter_mut().find(|e| e.0 == t) {
                    Some(e) => e.1 = e.1.min(d2),
                    None => near.push((t, d2)),
                }
            }
        });
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        let mut faces: Vec<([f64; 3], Vec<u32>)> = Vec::new();
        for &(t, _) in &near {
            let n = self.normal[t as usize];
            let full = faces.len() >= MAX_SIDES;
            match faces.iter_mut().find(|f| dot(f.0, n) > SAME_FACE) {
                Some(f) => f.1.push(t),
                None if !full => faces.push((n, vec![t])),
                None => {
                    let best = (0..faces.len())
                        .max_by(|&a, &b| dot(faces[a].0, n).total_cmp(&dot(faces[b].0, n)))
                        .expect("a face");
                    faces[best].1.push(t);
                }
            }
        }
        faces
    }

    /// `c` and its mirror images across the face's nearest edges within the radius (where
    /// the face of normal `n` and triangles `tris` meets another at an angle, or ends): the
    /// nearest, and the nearest not parallel to it (a corner: then also the image across
    /// both). The part of a spread beyond an edge folds back onto the face, so a uniform flux
    /// stays uniform up to its edges and corners.
    fn images(&self, c: [f64; 3], n: [f64; 3], tris: &[u32]) -> Vec<[f64; 3]> {
        let mesh = self.mesh;
        let mut lines: Vec<(f64, [f64; 3], [f64; 3])> = Vec::new();
        for &t in tris {
            let tri = mesh.triangles[t as usize];
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                let pair = self.edges[&(a.min(b), a.max(b))];
                let other = if pair[0] == t { pair[1] } else { pair[0] };
                if other != u32::MAX && dot(self.normal[other as usize], n) > SAME_FACE {
                    continue;
                }
                let (pa, pb) = (mesh.vertices[a as usize], mesh.vertices[b as usize]);
                let d2 = dist2(c, closest_on_segment(c, pa, pb));
                if d2 < self.radius * self.radius {
                    lines.push((d2, pa, pb));
                }
            }
        }
        lines.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut images = vec![c];
        if let Some(&(_, a1, b1)) = lines.first() {
            images.push(reflect(c, a1, b1));
            let along = |a: [f64; 3], b: [f64; 3]| {
                let d: [f64; 3] = std::array::from_fn(|k| b[k] - a[k]);
                let l = dot(d, d).sqrt();
                d.map(|x| x / l)
            };
            let u1 = along(a1, b1);
            if let Some(&(_, a2, b2)) = lines
                .iter()
                .find(|l| dot(along(l.1, l.2), u1).abs() < SAME_FACE)
            {
                images.push(reflect(c, a2, b2));
                images.push(reflect(images[1], a2, b2));
            }
        }
        images
    }

    /// The spread of a particle at `x` over the face of normal `n` and triangles `tris`:
    /// around its closest point on the face and that point's [`Self::images`], over the
    /// face's samples, shares summing to one.
    fn spread(&self, x: [f64; 3], n: [f64; 3], tris: &[u32]) -> Side {
        let c = tris
            .iter()
            .map(|&t| self.mesh.closest_on(t as usize, x))
            .min_by(|a, b| dist2(*a, x).total_cmp(&dist2(*b, x)))
            .expect("a triangle");
        let images = self.images(c, n, tris);
        let mut w: Vec<(u32, f64)> = Vec::new();
        self.around(c, 2, |&(p, a, t)| {
            if dot(self.normal[t as usize], n) <= SAME_FACE {
                return;
            }
            let add: f64 = images.iter().map(|&m| self.kernel(dist2(p, m))).sum();
            if add <= 0.0 {
                return;
            }
            match w.iter_mut().find(|e| e.0 == t) {
                Some(e) => e.1 += a * add,
                None => w.push((t, a * add)),
            }
        });
        let total: f64 = w.iter().map(|e| e.1).sum();
        // Shares below 1e-6 are dropped; the rest renormalised to sum to one.
        w.retain(|e| e.1 > 1e-6 * total);
        let total: f64 = w.iter().map(|e| e.1).sum();
        if w.is_empty() || total <= 0.0 {
            return Side::whole(tris[0], n);
        }
        for e in &mut w {
            e.1 /= total;
        }
        w.sort_by_key(|e| e.0);
        Side {
            normal: n,
            shares: w,
        }
    }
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
        let surface = Sampled::new(mesh, radius, spacing);
        let entries: Vec<(u32, Vec<Side>)> = members
            .par_iter()
            .map(|&(id, x)| {
                let faces = surface.faces_near(x);
                if faces.is_empty() {
                    // Deeper than the radius (it exchanges with no other phase): all to the
                    // closest triangle.
                    let (t, _) = mesh.closest(x);
                    return (id, vec![Side::whole(t as u32, surface.normal[t])]);
                }
                let sides = faces
                    .into_iter()
                    .map(|(n, tris)| surface.spread(x, n, &tris))
                    .collect();
                (id, sides)
            })
            .collect();
        let ids = members.iter().map(|m| m.0 as usize + 1).max().unwrap_or(0);
        // Per id: its sides and their shares, in two CSR layouts.
        let (mut first, mut side_first) = (vec![0u32; ids + 1], vec![0u32; ids + 1]);
        for (id, sides) in &entries {
            side_first[*id as usize + 1] = sides.len() as u32;
            first[*id as usize + 1] = sides.iter().map(|s| s.shares.len() as u32).sum();
        }
        for k in 1..=ids {
            first[k] += first[k - 1];
            side_first[k] += side_first[k - 1];
        }
        let total = first[ids] as usize;
        let (mut triangle, mut weight, mut side) =
            (vec![0u32; total], vec![0.0; total], vec![0u8; total]);
        let mut side_normal = vec![[0.0; 3]; side_first[ids] as usize];
        for (id, sides) in entries {
            let mut k = first[id as usize] as usize;
            for (m, s) in sides.into_iter().enumerate() {
                side_normal[side_first[id as usize] as usize + m] = s.normal;
                for (t, x) in s.shares {
                    triangle[k] = t;
                    weight[k] = x;
                    side[k] = m as u8;
                    k += 1;
                }
            }
        }
        SurfaceMap {
            output,
            first,
            triangle,
            weight,
            side,
            side_first,
            side_normal,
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
            // The particle's heat goes to the sides its partners lie beyond: each side by how
            // squarely it faces them, `max(0, n . u)`, over the sum (each side's shares sum
            // to one, so the particle's still do); a particle no side of which faces them
            // gives all to its nearest side.
            let sides = self.side_first[id] as usize..self.side_first[id + 1] as usize;
            let mut facing = [0.0; MAX_SIDES];
            for (f, n) in facing.iter_mut().zip(&self.side_normal[sides]) {
                *f = dot(*n, e.toward).max(0.0);
            }
            let facing_total: f64 = facing.iter().sum();
            if facing_total > 0.0 {
                facing.iter_mut().for_each(|f| *f /= facing_total);
            } else {
                facing = [0.0; MAX_SIDES];
                facing[0] = 1.0;
            }
            for k in self.first[id] as usize..self.first[id + 1] as usize {
                let t = self.triangle[k] as usize;
                let w = self.weight[k] * facing[self.side[k] as usize];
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
            + self.side.capacity()
            + self.side_first.capacity() * 4
            + self.side_normal.capacity() * 24
            + self.area.capacity() * 8
            + 3 * 8 * self.area.len()
    }
}
