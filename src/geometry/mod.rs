//! Fills the case's regions with particles.
//!
//! Shapes are filled on one lattice aligned with the domain (`lo + (i + 1/2) dx`), so regions
//! that touch share a lattice and never overlap: where regions overlap, the later one wins.
//! CSV particles are taken as given.

mod csv_particles;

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
        Shape::Csv { .. } => None,
    }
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
        Shape::Csv { .. } => None,
    }
}

/// Generates every particle of the case, with its phase's material and initial temperature.
pub fn generate(case: &Case) -> Result<Particles, CaseError> {
    let sim = &case.simulation;
    let dim = sim.dimension;
    let dx = sim.dx;
    let dom = &case.domain;
    let invalid = |key: String, message: String| case.invalid(&key, message);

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
    for (ri, region) in case.regions.iter().enumerate() {
        let Some((blo, bhi)) = bounds(&region.shape, dim) else {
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
        for k in range[2].0..range[2].1 {
            for j in range[1].0..range[1].1 {
                for i in range[0].0..range[0].1 {
                    let p = lattice_point([i, j, k]);
                    let d = depth(&region.shape, p, dim, skip).expect("lattice shapes have depth");
                    // A point on the surface (within round-off) counts as inside.
                    let tol = 1e-9 * dx;
                    let inside = d > -tol;
                    let in_shell = shell.is_none_or(|s| d < s - tol);
                    if inside && in_shell {
                        let idx = (i + n[0] * (j + n[1] * k)) as u64;
                        claims.push((idx, ri as u32));
                    }
                }
            }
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
    let mut owners: Vec<(u64, u32)> = Vec::with_capacity(claims.len());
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
                if !(t.is_finite() && t > 0.0) {
                    return Err(invalid(
                        format!("region[{ri}].temp_init"),
                        format!("gives {t} K at {p:?}: expected an absolute temperature > 0 K"),
                    ));
                }
                t
            }
            None => phase.temp_0,
        };
        parts.push_of_phase(p, pi, phase, volume, temp);
    }
    drop(evaluators);

    for (ri, region) in case.regions.iter().enumerate() {
        if let Shape::Csv { path } = &region.shape {
            csv_particles::read(case, ri, path, &mut parts)?;
        }
    }

    if parts.is_empty() {
        return Err(invalid(
            "region".into(),
            "the case yields no particles".into(),
        ));
    }
    Ok(parts)
}
