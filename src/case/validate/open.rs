//! `[[inlet]]` and `[[outlet]]`: where a moving fluid enters and leaves.

use toml::Spanned;

use super::{builtin_shape, plain_name, span, touches_domain, Context, Result, ShapeKeys};
use crate::case::error::Reporter;
use crate::case::file::{InletFile, OutletFile, ShapeKind};
use crate::case::{Domain, FluidParams, Inlet, Outlet, Patch, Phase, Shape, Simulation};
use crate::kernel::Kernel;
use crate::{limits, Num};

/// Most buffer layers an inlet may ask for.
const MAX_LAYERS: i64 = 20;

/// A name that stands in FMI variable names beside the phases' and the other open
/// boundaries' and temperature regions' (`taken`).
fn boundary_name(
    r: &Reporter,
    name: &Spanned<String>,
    key: String,
    phases: &[Phase],
    taken: &[String],
    vars: &str,
) -> Result<String> {
    let n = name.get_ref().clone();
    let safe = plain_name(&n);
    let clash = if !safe {
        Some("is not such a name")
    } else if phases.iter().any(|p| p.name == n) {
        Some("is a phase's name")
    } else if taken.contains(&n) {
        Some("is already used by a temperature region, inlet or outlet")
    } else {
        None
    };
    match clash {
        None => Ok(n),
        Some(why) => Err(r.at(
            span(name),
            key,
            format!(
                "{n:?} {why}: expected a name of letters, digits, '_' and '-' that no phase, \
                 temperature region, inlet or outlet has (it names the FMI variables {vars})"
            ),
        )),
    }
}

/// `v` made a unit vector (`None` for no direction). Scaled by its largest component first,
/// so components near the ends of the range (1e308, 1e-300) keep their direction.
fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if !(m.is_normal() && m.is_finite()) {
        return None;
    }
    let w = v.map(|x| x / m);
    let l = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    Some(w.map(|x| x / l))
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// What an open boundary is checked against: the case's phases, simulation and domain.
pub(super) struct Known<'a> {
    pub phases: &'a [Phase],
    pub sim: &'a Simulation,
    pub domain: &'a Domain,
    /// `limits.max_particles`: a patch whose buffer alone holds more is refused before any
    /// slot is laid.
    pub max_particles: u64,
}

/// The moving fluid an inlet or an outlet (`what` it does, at `here`) needs.
fn moving_fluid<'a>(
    r: &Reporter,
    sim: &'a Simulation,
    at: std::ops::Range<usize>,
    here: &str,
    what: &str,
) -> Result<&'a FluidParams> {
    sim.fluid.as_ref().ok_or_else(|| {
        r.at(
            Some(at),
            here,
            format!(
                "{what} but simulation.fluid_dynamics is false: it needs a moving fluid (set \
                 fluid_dynamics = true)"
            ),
        )
    })
}

/// `taken`: the names temperature regions and earlier boundaries have.
pub(super) fn inlet(
    r: &Reporter,
    ctx: &mut Context,
    i: usize,
    t: &Spanned<InletFile>,
    known: &Known,
    taken: &[String],
) -> Result<Inlet> {
    let Known {
        phases,
        sim,
        domain,
        max_particles,
    } = *known;
    let key = |k: &str| format!("inlet[{i}].{k}");
    let here = format!("inlet[{i}]");
    ctx.locate(here.clone(), t.span());
    let g = t.get_ref();
    let dim = sim.dimension;
    let fluid = moving_fluid(r, sim, t.span(), &here, "an inlet feeds a fluid")?;
    let name = boundary_name(
        r,
        &g.name,
        key("name"),
        phases,
        taken,
        "I.mdot, I.T, I.mdot_delivered and I.H",
    )?;
    let phase = r.fluid_phase(
        &g.phase,
        &key("phase"),
        phases,
        "an inlet feeds a FLUID phase",
    )?;
    let center = r.vector(&g.center, &key("center"), dim)?;
    let normal = unit(r.vector(&g.normal, &key("normal"), dim)?).ok_or_else(|| {
        r.at(
            span(&g.normal),
            key("normal"),
            "has no direction: expected a non-zero vector, the direction the fluid enters in",
        )
    })?;
    let refuse = |v: Option<&Spanned<f64>>, k: &str, why: &str| match v {
        Some(v) => Err(r.at(span(v), key(k), why.to_string())),
        None => Ok(()),
    };
    let need = |k: &str, why: &str| r.at(Some(t.span()), key(k), format!("missing: {why}"));
    let patch = if dim == 2 {
        refuse(
            g.radius.as_ref(),
            "radius",
            "a 2D inlet is a segment: give its `width`",
        )?;
        refuse(
            g.height.as_ref(),
            "height",
            "a 2D inlet is a segment: give its `width`",
        )?;
        if let Some(a) = &g.width_axis {
            return Err(r.at(
                span(a),
                key("width_axis"),
                "a 2D inlet's segment lies across its normal: no axis to give",
            ));
        }
        let w = g
            .width
            .as_ref()
            .ok_or_else(|| need("width", "a 2D inlet is a segment `width` long"))?;
        Patch::Segment {
            width: r.positive(w, &key("width"), "m")?,
        }
    } else {
        match (&g.radius, &g.width) {
            (Some(rad), None) => {
                refuse(
                    g.height.as_ref(),
                    "height",
                    "a disk inlet takes `radius` only",
                )?;
                if let Some(a) = &g.width_axis {
                    return Err(r.at(
                        span(a),
                        key("width_axis"),
                        "a disk inlet takes `radius` only",
                    ));
                }
                Patch::Disk {
                    radius: r.positive(rad, &key("radius"), "m")?,
                }
            }
            (None, Some(w)) => {
                let width = r.positive(w, &key("width"), "m")?;
                let h = g.height.as_ref().ok_or_else(|| {
                    need(
                        "height",
                        "a rectangular inlet has `width`, `height` and `width_axis`",
                    )
                })?;
                let height = r.positive(h, &key("height"), "m")?;
                let a = g.width_axis.as_ref().ok_or_else(|| {
                    need(
                        "width_axis",
                        "a rectangular inlet has `width`, `height` and `width_axis`",
                    )
                })?;
                let axis = unit(r.vector(a, &key("width_axis"), dim)?)
                    .filter(|u| dot(*u, normal).abs() < 1e-6)
                    .ok_or_else(|| {
                        r.at(
                            span(a),
                            key("width_axis"),
                            "is not a direction across the normal: expected a non-zero vector \
                             square to `normal`",
                        )
                    })?;
                // Exactly square to the normal.
                let d = dot(axis, normal);
                let axis = unit([
                    axis[0] - d * normal[0],
                    axis[1] - d * normal[1],
                    axis[2] - d * normal[2],
                ])
                .expect("checked square to the normal");
                Patch::Rectangle {
                    width,
                    height,
                    width_axis: axis,
                }
            }
            (Some(rad), Some(_)) => {
                return Err(r.at(
                    span(rad),
                    key("radius"),
                    "an inlet is a disk (`radius`) or a rectangle (`width`, `height`, \
                     `width_axis`), not both",
                ))
            }
            (None, None) => {
                return Err(need(
                    "radius",
                    "a 3D inlet is a disk (`radius`) or a rectangle (`width`, `height`, \
                     `width_axis`)",
                ))
            }
        }
    };
    let mass_flow = r.ranged(&g.mass_flow, &key("mass_flow"), limits::MASS_FLOW)?;
    let temperature = r.ranged(&g.temperature, &key("temperature"), limits::TEMPERATURE)?;
    let dx = sim.dx;
    let support = crate::kernel::make(sim.kernel, sim.h(), dim).support();
    let least = (support / dx - 1e-9).ceil().max(1.0) as i64;
    let layers = match &g.layers {
        None => least,
        Some(l) => {
            let n = *l.get_ref();
            if !(least..=MAX_LAYERS).contains(&n) {
                return Err(r.at(
                    span(l),
                    key("layers"),
                    format!(
                        "{n} is not allowed: expected {least} to {MAX_LAYERS} (the buffer must \
                         be at least one kernel support, {} m, deep, or the fluid at the inlet \
                         plane is short of neighbours)",
                        Num(support)
                    ),
                ));
            }
            n
        }
    } as u32;
    // The patch's slots along each of its sides, counted before any is laid.
    let along: Vec<f64> = match &patch {
        Patch::Segment { width } => vec![width / dx],
        Patch::Rectangle { width, height, .. } => vec![width / dx, height / dx],
        Patch::Disk { radius } => vec![2.0 * radius / dx + 1.0; 2],
    };
    let buffer = along.iter().product::<f64>() * layers as f64;
    if along.iter().any(|&n| n > limits::MAX_SPACINGS_PER_AXIS) || buffer > max_particles as f64 {
        return Err(r.at(
            Some(t.span()),
            here,
            format!(
                "its patch is {} spacings across: its buffer of {layers} layers would hold about \
                 {} particles, past limits.max_particles = {} (or {} spacings a side): a jet or a \
                 gallery is a few millimetres across",
                along
                    .iter()
                    .map(|n| limits::count(*n))
                    .collect::<Vec<_>>()
                    .join(" x "),
                limits::count(buffer),
                limits::count(max_particles as f64),
                limits::count(limits::MAX_SPACINGS_PER_AXIS)
            ),
        ));
    }
    let inlet = Inlet {
        name,
        phase,
        center,
        normal,
        patch,
        mass_flow,
        temperature,
        layers,
    };
    let slots = inlet.slots(dx, dim);
    if slots.is_empty() {
        return Err(r.at(
            Some(t.span()),
            here,
            format!(
                "its patch holds no particle: it is narrower than the particle spacing dx = {} m",
                Num(dx)
            ),
        ));
    }
    let area = inlet.lattice_area(dx, dim);
    let speed = inlet.speed(mass_flow, phases[phase].rho_0, dx, dim);
    if speed > 0.5 * fluid.sound_speed {
        return Err(r.at(
            span(&g.mass_flow),
            key("mass_flow"),
            format!(
                "{} kg/s through {} {} enters at {} m/s, above half the speed of sound \
                 ({} m/s): a weakly-compressible fluid cannot carry it (raise sound_speed, or \
                 widen the inlet)",
                Num(mass_flow),
                Num(area),
                if dim == 2 {
                    "m (per metre of depth)"
                } else {
                    "m^2"
                },
                Num(speed),
                Num(0.5 * fluid.sound_speed)
            ),
        ));
    }
    // The buffer lies upstream of the plane and must be inside the domain.
    for s in &slots {
        let back = [0, 1, 2].map(|a| s[a] - (layers as f64 - 0.5) * dx * normal[a]);
        for x in [*s, back] {
            if let Some(a) = (0..dim).find(|&a| !(x[a] >= domain.lo[a] && x[a] <= domain.hi[a])) {
                return Err(r.at(
                    Some(t.span()),
                    here,
                    format!(
                        "its buffer ({layers} layers of dx upstream of the plane) reaches \
                         ({}) on axis {a}, outside the domain [{}, {}]: move the inlet inside",
                        x[..dim]
                            .iter()
                            .map(|v| Num(*v).to_string())
                            .collect::<Vec<_>>()
                            .join(", "),
                        Num(domain.lo[a]),
                        Num(domain.hi[a])
                    ),
                ));
            }
        }
        // What it feeds must enter the domain: a spacing downstream of the plane is inside
        // on every axis that does not wrap.
        let ahead = [0, 1, 2].map(|a| s[a] + dx * normal[a]);
        let inside = |a: usize| ahead[a] >= domain.lo[a] && ahead[a] <= domain.hi[a];
        let outside = |a: usize| !(domain.periodic[a] || inside(a));
        if let Some(a) = (0..dim).find(|&a| outside(a)) {
            return Err(r.at(
                span(&g.normal),
                key("normal"),
                format!(
                    "feeds out of the domain: a spacing downstream of the patch is outside it on \
                     axis {a} ([{}, {}]); the normal points the way the fluid enters",
                    Num(domain.lo[a]),
                    Num(domain.hi[a])
                ),
            ));
        }
    }
    Ok(inlet)
}

pub(super) fn outlet(
    r: &Reporter,
    ctx: &mut Context,
    i: usize,
    t: &Spanned<OutletFile>,
    known: &Known,
    taken: &[String],
) -> Result<Outlet> {
    let Known {
        phases,
        sim,
        domain,
        ..
    } = *known;
    let key = |k: &str| format!("outlet[{i}].{k}");
    let here = format!("outlet[{i}]");
    ctx.locate(here.clone(), t.span());
    let g = t.get_ref();
    moving_fluid(r, sim, t.span(), &here, "an outlet takes out fluid")?;
    let name = boundary_name(
        r,
        &g.name,
        key("name"),
        phases,
        taken,
        "O.mdot, O.T and O.H",
    )?;
    let keys = ShapeKeys {
        lo: Some(&g.lo),
        hi: Some(&g.hi),
        center: None,
        radius: None,
        axis: None,
        length: None,
    };
    let need = |k: &str| r.at(Some(t.span()), key(k), "missing");
    let shape = builtin_shape(r, ShapeKind::Box, &keys, &key, &need, sim.dimension)?;
    touches_domain(r, t.span(), &here, &shape, sim.dimension, domain)?;
    let Shape::Box { lo, hi } = shape else {
        unreachable!("a box from the box keys")
    };
    Ok(Outlet { name, lo, hi })
}
