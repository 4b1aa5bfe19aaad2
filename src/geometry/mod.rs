//! Fills the case's regions with particles.
//!
//! Shapes are filled on one lattice aligned with the domain (`lo + (i + 1/2) dx`), so regions
//! that touch share a lattice and never overlap: where regions overlap, the later one wins.
//! CSV particles are taken as given.

mod csv_particles;
mod fill;
pub mod stl;

use std::collections::HashMap;

use crate::case::{Case, CaseError, Shape};
use crate::particles::Particles;

type Evaluator<'a> = Box<dyn FnMut([f64; 3]) -> Result<f64, String> + 'a>;

/// Signed depth of point `p` inside `shape` (positive inside, distance to the nearest surface);
/// `None` for shapes without a closed form (CSV). Axes in `skip` have no faces: a box that
/// spans a periodic axis has no faces on it, a 3D cylinder that spans its periodic axis no ends.
fn depth(shape: &Shape, p: [f64; 3], dim: usize, skip: [bool; 3]) -> Option<f64> {
    match shape {
        Shape::Box { lo, hi } => {
            let mut d = f64::INFINITY;
            for a in (0..dim).filter(|&a| !skip[a]) {
                d = d.min(p[a] - lo[a]).min(hi[a] - p[a]);
            }
            if (0..dim).any(|a| p[a] < lo[a] || p[a] > hi[a]) {
                d = d.min(-1.0);
            }
            Some(d)
        }
        Shape::Cylinder {
            center,
            radius,
            axis,
            length,
        } => {
            let ax = *axis as usize;
            let mut r2 = 0.0;
            for a in (0..dim).filter(|&a| dim == 2 || a != ax) {
                r2 += (p[a] - center[a]).powi(2);
            }
            let radial = radius - r2.sqrt();
            if dim == 3 && !skip[ax] {
                Some(radial.min(0.5 * length - (p[ax] - center[ax]).abs()))
            } else {
                Some(radial)
            }
        }
        Shape::Sphere { center, radius } => {
            let r2: f64 = (0..dim).map(|a| (p[a] - center[a]).powi(2)).sum();
            Some(radius - r2.sqrt())
        }
        Shape::Stl { mesh, outside } => {
            let d = mesh.signed_distance(p);
            Some(if *outside { -d } else { d })
        }
        Shape::Csv { .. } => None,
    }
}

/// Axis-aligned bounding box of a region: its shape's, and for layers outside an STL surface
/// that box grown by their thickness.
fn region_bounds(
    region: &crate::case::Region,
    dim: usize,
    dx: f64,
) -> Option<([f64; 3], [f64; 3])> {
    let (mut lo, mut hi) = bounds(&region.shape, dim)?;
    if let Shape::Stl { outside: true, .. } = region.shape {
        let t = region.shell.unwrap_or(0) as f64 * dx;
        for a in 0..dim {
            lo[a] -= t;
            hi[a] += t;
        }
    }
    Some((lo, hi))
}

/// Axis-aligned bounding box of a box, cylinder or sphere.
pub fn shape_bounds(shape: &Shape, dim: usize) -> ([f64; 3], [f64; 3]) {
    bounds(shape, dim).unwrap_or(([f64::NEG_INFINITY; 3], [f64::INFINITY; 3]))
}

/// Whether `p` lies in `shape` (on its surface counts; CSV shapes hold nothing).
pub fn contains(shape: &Shape, p: [f64; 3], dim: usize) -> bool {
    depth(shape, p, dim, [false; 3]).is_some_and(|d| d >= 0.0)
}

/// Axis-aligned bounding box of a shape.
fn bounds(shape: &Shape, dim: usize) -> Option<([f64; 3], [f64; 3])> {
    match shape {
        Shape::Box { lo, hi } => Some((*lo, *hi)),
        Shape::Cylinder {
            center,
            radius,
            axis,
            length,
        } => {
            let mut lo = *center;
            let mut hi = *center;
            for a in 0..dim {
                let ext = if dim == 3 && a == *axis as usize {
                    0.5 * length
                } else {
                    *radius
                };
                lo[a] -= ext;
                hi[a] += ext;
            }
            Some((lo, hi))
        }
        Shape::Sphere { center, radius } => {
            let mut lo = *center;
            let mut hi = *center;
            for a in 0..dim {
                lo[a] -= radius;
                hi[a] += radius;
            }
            Some((lo, hi))
        }
        Shape::Stl { mesh, .. } => Some((mesh.lo, mesh.hi)),
        Shape::Csv { .. } => None,
    }
}

/// What a case will cost, estimated from its regions before anything is allocated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Particles (an upper estimate where regions overlap), the inlets' buffers included.
    pub particles: f64,
    /// Of those, the particles of the inlets' buffers (each inlet's slots times its layers).
    pub buffers: f64,
    /// Lattice points the fill visits (the regions' bounding boxes within the domain).
    pub visits: f64,
    /// Neighbours per particle within the kernel support.
    pub neighbours: f64,
    /// Bytes per particle the solver holds at its peak (set-up included), from a model
    /// calibrated on the benchmark cases (README, Performance).
    pub bytes_per_particle: f64,
    /// Bytes that do not scale with the particles: the STL meshes and their search trees.
    pub mesh_bytes: f64,
}

impl Estimate {
    pub fn bytes(&self) -> f64 {
        self.particles * self.bytes_per_particle + self.mesh_bytes
    }
}

/// Lattice points within `[lo, hi]` (clipped to the domain), about: exact for a box on the
/// lattice, within a layer otherwise.
fn lattice_points(lo: [f64; 3], hi: [f64; 3], case: &Case) -> f64 {
    let (dom, dx) = (&case.domain, case.simulation.dx);
    (0..case.simulation.dimension)
        .map(|a| {
            let len = hi[a].min(dom.hi[a]) - lo[a].max(dom.lo[a]);
            // Points at lo + (i + 1/2) dx: exactly len / dx for a box on the lattice.
            (len / dx - 1e-9).ceil().max(0.0)
        })
        .product()
}

/// Lattice points inside a region's shape (its volume over dx^d), a shell's layers only.
fn shape_points(shape: &Shape, shell: Option<u32>, case: &Case) -> f64 {
    let dim = case.simulation.dimension as i32;
    let dx = case.simulation.dx;
    let t = shell.map_or(f64::INFINITY, |l| l as f64 * dx);
    let pi = std::f64::consts::PI;
    let volume = match *shape {
        Shape::Box { lo, hi } => {
            let len: Vec<f64> = (0..dim as usize).map(|a| hi[a] - lo[a]).collect();
            let outer: f64 = len.iter().product();
            let inner: f64 = len.iter().map(|l| (l - 2.0 * t).max(0.0)).product();
            outer - inner
        }
        Shape::Cylinder { radius, length, .. } => {
            let disk = |r: f64| pi * r * r;
            let ring = disk(radius) - disk((radius - t).max(0.0));
            if dim == 2 {
                ring
            } else {
                ring * length + 2.0 * disk(radius) * t.min(0.5 * length)
            }
        }
        Shape::Sphere { radius, .. } => {
            let ball = |r: f64| {
                if dim == 2 {
                    pi * r * r
                } else {
                    4.0 / 3.0 * pi * r * r * r
                }
            };
            ball(radius) - ball((radius - t).max(0.0))
        }
        // A surface's layers: about its area times their thickness (the volume between the
        // surface and its offset, exact for a flat face; corners add the ball term outside).
        Shape::Stl { ref mesh, outside } => match (outside, shell) {
            (false, None) => mesh.volume,
            (false, Some(_)) => mesh.volume.min(mesh.area * t),
            (true, _) => mesh.area * t + 4.0 / 3.0 * pi * t.powi(3),
        },
        Shape::Csv { .. } => 0.0,
    };
    volume / dx.powi(dim)
}

/// Lines of a file, read in blocks (a CSV of particles may be large; it is read again in
/// full only if the estimate lets the case through).
fn line_count(path: &std::path::Path) -> std::io::Result<usize> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let mut block = vec![0u8; 1 << 16];
    let mut lines = 0;
    loop {
        match file.read(&mut block)? {
            0 => return Ok(lines),
            n => lines += block[..n].iter().filter(|&&b| b == b'\n').count(),
        }
    }
}

/// Particles in the buffer of `inlet`, about (from above: a disk counts its square), without
/// laying a slot.
pub fn inlet_buffer_points(inlet: &crate::case::Inlet, dx: f64) -> f64 {
    use crate::case::Patch;
    let slots = match inlet.patch {
        Patch::Segment { width } => (width / dx).round().max(0.0),
        Patch::Rectangle { width, height, .. } => {
            (width / dx).round().max(0.0) * (height / dx).round().max(0.0)
        }
        Patch::Disk { radius } => ((2.0 * radius / dx).ceil() + 1.0).powi(2),
    };
    slots * inlet.layers as f64
}

/// Estimates particles, fill work and memory of `case` without building anything (CSV
/// files are counted by their lines, inlet buffers by their slots and layers).
pub fn estimate(case: &Case) -> Result<Estimate, CaseError> {
    let sim = &case.simulation;
    let dim = sim.dimension;
    let (mut particles, mut visits, mut rows) = (0.0, 0.0, 0.0);
    // Regions overlap (a fluid box inside its wall's shell): the lattice points of all of
    // them together are at most those of the box around them all.
    let (mut all_lo, mut all_hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (ri, region) in case.regions.iter().enumerate() {
        match &region.shape {
            Shape::Csv { path } => {
                let n = line_count(path).map_err(|e| {
                    case.invalid(
                        &format!("region[{ri}].file"),
                        format!("{}: {e}", path.display()),
                    )
                })? as f64;
                rows += n;
                visits += n;
            }
            shape => {
                let (lo, hi) =
                    region_bounds(region, dim, sim.dx).expect("lattice shapes have bounds");
                let boxed = lattice_points(lo, hi, case);
                particles += shape_points(shape, region.shell, case).min(boxed);
                visits += boxed;
                for a in 0..3 {
                    all_lo[a] = all_lo[a].min(lo[a]);
                    all_hi[a] = all_hi[a].max(hi[a]);
                }
            }
        }
    }
    if all_lo[0].is_finite() {
        particles = particles.min(lattice_points(all_lo, all_hi, case));
    }
    particles += rows;
    // Inlet buffers are particles like any other: each one's slots times its layers.
    let buffers: f64 = case
        .inlets
        .iter()
        .map(|i| inlet_buffer_points(i, sim.dx))
        .sum();
    particles += buffers;
    // Lattice neighbours within the support 2h (the continuum count; a lattice has a few
    // fewer: 98 against 113 in 3D at h = 1.5 dx).
    let reach = 2.0 * sim.h_factor;
    let neighbours = if dim == 2 {
        std::f64::consts::PI * reach * reach
    } else {
        4.0 / 3.0 * std::f64::consts::PI * reach.powi(3)
    };
    // A case at rest: particle fields, step buffers and cells (about 200 bytes), and 12
    // bytes a neighbour for its stored conduction pairs. A moving case stores no pairs
    // (`neighbours` searches the cells each pass): particle fields (111 bytes), energy
    // buffers (16), wall states with their fluid flags (57), fluid rates (32), sort positions
    // and phase flags (25), the cells, and the kinematics of moving walls (72) where there are
    // any.
    let bytes_per_particle = if sim.fluid.is_some() {
        let radius = 2.0 * sim.h();
        let cells = crate::neighbours::CellList::estimated_bytes(
            &case.domain,
            dim,
            radius,
            particles.max(1.0),
        );
        let moving_walls = if case.phases.iter().any(|p| p.motion.is_some()) {
            72.0
        } else {
            0.0
        };
        241.0 + moving_walls + cells / particles.max(1.0)
    } else if sim.energy_transport {
        200.0 + 12.0 * neighbours
    } else {
        200.0
    };
    let mesh_bytes = case
        .meshes()
        .iter()
        .map(|m| m.triangles.len() as f64 * stl::BYTES_PER_TRIANGLE)
        .sum();
    Ok(Estimate {
        particles,
        buffers,
        visits,
        neighbours,
        bytes_per_particle,
        mesh_bytes,
    })
}

/// Refuses a case whose estimate passes its limits, with the estimate and the limit.
pub fn check_budget(case: &Case) -> Result<Estimate, CaseError> {
    use crate::limits::{self, Limits};
    let e = estimate(case)?;
    let l = &case.limits;
    let dx = crate::Num(case.simulation.dx);
    // The key to blame: the largest inlet where the buffers alone pass the limit.
    let blame = |limit: f64, per: f64| -> String {
        if (e.particles - e.buffers) * per <= limit {
            let (k, _) = case
                .inlets
                .iter()
                .enumerate()
                .map(|(k, i)| (k, inlet_buffer_points(i, case.simulation.dx)))
                .fold((0, -1.0), |m, x| if x.1 > m.1 { x } else { m });
            format!("inlet[{k}]")
        } else {
            "simulation.dx".into()
        }
    };
    let of_what = if e.buffers > 0.0 {
        format!(
            "estimated from its regions and its inlets' buffers, {} of them in the buffers",
            limits::count(e.buffers)
        )
    } else {
        "estimated from its regions".into()
    };
    if e.particles > l.max_particles as f64 {
        return Err(case.invalid(
            &blame(l.max_particles as f64, 1.0),
            format!(
                "the case would have about {} particles at dx = {dx} m ({of_what}), past the \
                 limit of {} (raise limits.max_particles, or set {}, if the machine can take \
                 it)",
                limits::count(e.particles),
                limits::count(l.max_particles as f64),
                Limits::ENV_PARTICLES
            ),
        ));
    }
    // Regions whose bounding boxes hold far more lattice points than their shapes (thin
    // shells of large bodies) are visited point by point: bound that work too.
    let max_visits = 20.0 * l.max_particles as f64;
    if e.visits > max_visits {
        return Err(case.invalid(
            "simulation.dx",
            format!(
                "filling the regions at dx = {dx} m would test about {} lattice points (their \
                 bounding boxes), past {} (20 times limits.max_particles)",
                limits::count(e.visits),
                limits::count(max_visits)
            ),
        ));
    }
    if e.bytes() > l.max_bytes as f64 {
        return Err(case.invalid(
            &blame(l.max_bytes as f64 - e.mesh_bytes, e.bytes_per_particle),
            format!(
                "the case would need about {} ({} particles at about {:.0} bytes each, {of_what}), \
                 past the limit of {} (raise limits.max_bytes, or set {}, if the machine has \
                 the memory)",
                limits::bytes(e.bytes()),
                limits::count(e.particles),
                e.bytes_per_particle,
                limits::bytes(l.max_bytes as f64),
                Limits::ENV_BYTES
            ),
        ));
    }
    Ok(e)
}

/// Generates every particle of the case, with its phase's material and initial temperature.
/// The case's budget is checked first ([`check_budget`]), and the large allocations are
/// fallible: a case too big for the machine is an error, never an abort.
pub fn generate(case: &Case) -> Result<Particles, CaseError> {
    let estimate = check_budget(case)?;
    let sim = &case.simulation;
    let dim = sim.dimension;
    let dx = sim.dx;
    let dom = &case.domain;
    let invalid = |key: String, message: String| case.invalid(&key, message);
    let out_of_memory = |what: &str, n: f64| {
        case.invalid(
            "simulation.dx",
            format!(
                "cannot allocate {what} for {} particles: the machine is out of memory",
                crate::limits::count(n)
            ),
        )
    };

    // Lattice size per axis.
    let n: [usize; 3] = std::array::from_fn(|a| {
        if a < dim {
            ((dom.length(a) / dx) + 1e-9).floor().max(1.0) as usize
        } else {
            1
        }
    });
    let lattice_point = |ix: [usize; 3]| -> [f64; 3] {
        let mut p = [0.0; 3];
        for a in 0..dim {
            p[a] = dom.lo[a] + (ix[a] as f64 + 0.5) * dx;
        }
        p
    };

    // (lattice index, region) claims; the last region to claim a point owns it.
    let mut claims: Vec<(u64, u32)> = Vec::new();
    claims
        .try_reserve(estimate.particles as usize)
        .map_err(|_| out_of_memory("the lattice", estimate.particles))?;
    let max_particles = case.limits.max_particles as usize;
    for (ri, region) in case.regions.iter().enumerate() {
        let Some((blo, bhi)) = region_bounds(region, dim, dx) else {
            continue;
        };
        // Axes the shape spans periodically: no faces there (see `depth`).
        let spans =
            |a: usize, lo: f64, hi: f64| dom.periodic[a] && lo <= dom.lo[a] && hi >= dom.hi[a];
        let mut skip = [false; 3];
        match &region.shape {
            Shape::Box { lo, hi } => {
                for a in 0..dim {
                    skip[a] = spans(a, lo[a], hi[a]);
                }
            }
            Shape::Cylinder {
                center,
                axis,
                length,
                ..
            } if dim == 3 => {
                let ax = *axis as usize;
                skip[ax] = spans(ax, center[ax] - 0.5 * length, center[ax] + 0.5 * length);
            }
            _ => {}
        }
        let mut range = [(0usize, 1usize); 3];
        for a in 0..dim {
            let i0 = ((blo[a] - dom.lo[a]) / dx - 0.5).floor().max(0.0) as usize;
            let i1 = (((bhi[a] - dom.lo[a]) / dx + 0.5).ceil().max(0.0) as usize).min(n[a]);
            range[a] = (i0.min(n[a]), i1);
        }
        let shell = region.shell.map(|l| l as f64 * dx);
        let before = claims.len();
        // A point on the surface (within round-off) counts as inside.
        let tol = 1e-9 * dx;
        if let Shape::Stl { .. } = region.shape {
            // A distance to a mesh costs a tree search: whole blocks of the lattice are
            // decided from their centre's distance (see `fill`).
            let lattice = fill::Lattice {
                n,
                range,
                dx,
                lo: dom.lo,
            };
            let depth = |p| depth(&region.shape, p, dim, skip).expect("lattice shapes have depth");
            let found = lattice.fill(&depth, -tol, shell.map_or(f64::INFINITY, |s| s - tol));
            check_stl_fill(case, ri, found.len())?;
            claims
                .try_reserve(found.len())
                .map_err(|_| out_of_memory("the lattice", found.len() as f64))?;
            claims.extend(found.into_iter().map(|idx| (idx, ri as u32)));
        } else {
            for k in range[2].0..range[2].1 {
                for j in range[1].0..range[1].1 {
                    for i in range[0].0..range[0].1 {
                        let p = lattice_point([i, j, k]);
                        let d =
                            depth(&region.shape, p, dim, skip).expect("lattice shapes have depth");
                        let inside = d > -tol;
                        let in_shell = shell.is_none_or(|s| d < s - tol);
                        if inside && in_shell {
                            let idx = i as u64 + n[0] as u64 * (j as u64 + n[1] as u64 * k as u64);
                            claims.push((idx, ri as u32));
                        }
                    }
                }
            }
        }
        if claims.len() > max_particles {
            // The estimate is an upper bound for every shape; this guards the rule itself.
            return Err(invalid(
                format!("region[{ri}]"),
                format!(
                    "the regions up to this one already hold {} particles, past the limit of {}",
                    claims.len(),
                    max_particles
                ),
            ));
        }
        if claims.len() == before {
            return Err(invalid(
                format!("region[{ri}]"),
                format!(
                    "the {} yields no particles at dx = {} inside the domain",
                    region.shape.name(),
                    crate::Num(dx)
                ),
            ));
        }
    }
    claims.sort_by_key(|c| c.0); // stable: equal points keep region order
    let mut owners: Vec<(u64, u32)> = Vec::new();
    owners
        .try_reserve(claims.len())
        .map_err(|_| out_of_memory("the lattice", claims.len() as f64))?;
    for c in claims {
        match owners.last_mut() {
            Some(last) if last.0 == c.0 => *last = c,
            _ => owners.push(c),
        }
    }

    let volume = dx.powi(dim as i32);
    let mut parts = Particles {
        dimension: dim,
        ..Default::default()
    };
    parts
        .try_reserve(owners.len())
        .map_err(|_| out_of_memory("the particles", owners.len() as f64))?;
    let mut evaluators: HashMap<u32, Evaluator<'_>> = HashMap::new();
    for (ri, region) in case.regions.iter().enumerate() {
        if let Some(e) = &region.temp_init {
            evaluators.insert(ri as u32, Box::new(e.evaluator()));
        }
    }
    for (idx, ri) in owners {
        let idx = idx as usize;
        let ix = [idx % n[0], (idx / n[0]) % n[1], idx / (n[0] * n[1])];
        let p = lattice_point(ix);
        let region = &case.regions[ri as usize];
        let pi = region.phase.expect("lattice regions have a phase");
        let phase = &case.phases[pi];
        let temp = match evaluators.get_mut(&ri) {
            Some(eval) => {
                let t = eval(p).map_err(|m| {
                    invalid(format!("region[{ri}].temp_init"), format!("at {p:?}: {m}"))
                })?;
                if !crate::limits::TEMPERATURE.contains(t) {
                    return Err(invalid(
                        format!("region[{ri}].temp_init"),
                        format!(
                            "gives {} K at {p:?}: expected an absolute temperature, {}",
                            crate::Num(t),
                            crate::limits::TEMPERATURE.describe()
                        ),
                    ));
                }
                t
            }
            None => phase.temp_0,
        };
        parts.push_of_phase(p, pi, phase, volume, temp);
    }
    drop(evaluators);

    // CSV particles, with the region and file line of each, for the spacing check.
    let lattice = parts.len();
    let mut origins: Vec<(usize, usize)> = Vec::new();
    for (ri, region) in case.regions.iter().enumerate() {
        if let Shape::Csv { path } = &region.shape {
            let before = parts.len();
            csv_particles::read(case, ri, path, &mut parts)?;
            // Rows are read in order, the header on line 1.
            origins.extend((0..parts.len() - before).map(|k| (ri, k + 2)));
        }
    }
    check_spacing(case, &parts, lattice, &origins)?;

    if parts.is_empty() {
        return Err(invalid(
            "region".into(),
            "the case yields no particles".into(),
        ));
    }
    Ok(parts)
}

/// Particles closer than this fraction of dx overlap: their pair terms (`|r|^2 + eta^2` with
/// eta = 0.1 h) would couple them far more strongly than any lattice neighbours.
pub const MIN_GAP: f64 = 0.5;

/// Refuses CSV particles (from index `first` on, with their region and file line in
/// `origins`) that lie closer than [`MIN_GAP`] dx to any other particle: a duplicated row, or
/// a point on top of a lattice region.
fn check_spacing(
    case: &Case,
    parts: &Particles,
    first: usize,
    origins: &[(usize, usize)],
) -> Result<(), CaseError> {
    if first == parts.len() {
        return Ok(());
    }
    let dx = case.simulation.dx;
    let gap = MIN_GAP * dx;
    let lo = case.domain.lo;
    let cell = |p: [f64; 3]| -> [i64; 3] {
        std::array::from_fn(|a| ((p[a] - lo[a]) / gap).floor() as i64)
    };
    let mut grid: rustc_hash::FxHashMap<[i64; 3], Vec<u32>> = Default::default();
    for i in 0..parts.len() {
        grid.entry(cell(parts.position(i)))
            .or_default()
            .push(i as u32);
    }
    let dim = case.simulation.dimension;
    let reach: [i64; 3] = std::array::from_fn(|a| i64::from(a < dim));
    for i in first..parts.len() {
        let p = parts.position(i);
        let c = cell(p);
        for dz in -reach[2]..=reach[2] {
            for dy in -reach[1]..=reach[1] {
                for dxc in -reach[0]..=reach[0] {
                    let Some(others) = grid.get(&[c[0] + dxc, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &j in others {
                        let j = j as usize;
                        if j == i || (j > i && j >= first) {
                            continue; // each CSV pair once, from its later particle
                        }
                        let q = parts.position(j);
                        let r = (0..3).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>().sqrt();
                        if r < gap {
                            let (ri, line) = origins[i - first];
                            let other = if j >= first {
                                let (rj, lj) = origins[j - first];
                                if rj == ri {
                                    format!("line {lj}")
                                } else {
                                    format!("line {lj} of region[{rj}]'s file")
                                }
                            } else {
                                format!("a particle of region[{}]", owner_region(case, q))
                            };
                            return Err(case.invalid(
                                &format!("region[{ri}].file"),
                                format!(
                                    "{}: line {line}: the particle at {p:?} is {} m from {other}: \
                                     particles closer than {MIN_GAP} dx ({} m) overlap (a \
                                     duplicated row, or a point on top of another region)",
                                    match &case.regions[ri].shape {
                                        Shape::Csv { path } => path.display().to_string(),
                                        _ => String::new(),
                                    },
                                    crate::Num(r),
                                    crate::Num(gap)
                                ),
                            ));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

/// Refuses an STL region filled solid whose particles' volume is far from the volume its
/// surface encloses (a lattice fill is within about half a spacing of the surface: the
/// difference is at most its area times dx/2): a mesh the inside test cannot read as one
/// solid (a shell crossing itself), or a part too small for the spacing.
fn check_stl_fill(case: &Case, ri: usize, found: usize) -> Result<(), CaseError> {
    let region = &case.regions[ri];
    let Shape::Stl {
        mesh,
        outside: false,
    } = &region.shape
    else {
        return Ok(());
    };
    if region.shell.is_some() {
        return Ok(());
    }
    let sim = &case.simulation;
    let dom = &case.domain;
    // Only where the whole mesh is inside the domain (the fill is clipped to it otherwise).
    if (0..3).any(|a| mesh.lo[a] < dom.lo[a] || mesh.hi[a] > dom.hi[a]) {
        return Ok(());
    }
    let dx = sim.dx;
    let filled = found as f64 * dx.powi(3);
    let slack = 0.5 * mesh.area * dx + 1e-3 * mesh.volume;
    if (filled - mesh.volume).abs() > slack {
        return Err(case.invalid(
            &format!("region[{ri}].file"),
            format!(
                "{}: its {found} particles fill {} m^3 at dx = {} m, but the surface encloses \
                 {} m^3 (area {} m^2: a fill is within {} m^3 of it): the mesh is not one solid \
                 the spacing can resolve (a surface crossing itself, or a part smaller than \
                 the spacing)",
                mesh.file.display(),
                crate::Num(filled),
                crate::Num(dx),
                crate::Num(mesh.volume),
                crate::Num(mesh.area),
                crate::Num(slack)
            ),
        ));
    }
    Ok(())
}

/// The last region whose material holds `p` by more than `margin` (inside its shape, and
/// within its layers for a shell), if any: where a particle placed at `p` would sit inside
/// the particles that region generates.
pub fn region_holding(case: &Case, p: [f64; 3], margin: f64) -> Option<usize> {
    let dim = case.simulation.dimension;
    let dx = case.simulation.dx;
    case.regions.iter().rposition(|r| {
        depth(&r.shape, p, dim, [false; 3])
            .is_some_and(|d| d > margin && r.shell.is_none_or(|l| d < l as f64 * dx - margin))
    })
}

/// The last lattice region whose shape holds `p` (the one that owns it), for messages.
fn owner_region(case: &Case, p: [f64; 3]) -> usize {
    let dim = case.simulation.dimension;
    case.regions
        .iter()
        .enumerate()
        .rev()
        .find(|(_, r)| {
            depth(&r.shape, p, dim, [false; 3]).is_some_and(|d| d > -1e-9 * case.simulation.dx)
        })
        .map_or(0, |(k, _)| k)
}
