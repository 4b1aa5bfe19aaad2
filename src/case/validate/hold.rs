//! `[[temperature_region]]`: a box or cylinder where a fluid phase is held at a temperature.

use toml::Spanned;

use super::{span, Context, Result};
use crate::case::error::Reporter;
use crate::case::file::{AxisName, ShapeKind, TemperatureRegionFile};
use crate::case::{Axis, Domain, Phase, PhaseKind, Shape, Simulation, TemperatureRegion};
use crate::limits;

pub(super) fn temperature_region(
    r: &Reporter,
    ctx: &mut Context,
    i: usize,
    t: &Spanned<TemperatureRegionFile>,
    phases: &[Phase],
    sim: &Simulation,
    domain: &Domain,
) -> Result<TemperatureRegion> {
    let key = |k: &str| format!("temperature_region[{i}].{k}");
    ctx.locate(format!("temperature_region[{i}]"), t.span());
    let g = t.get_ref();
    let dim = sim.dimension;
    if !sim.energy_transport {
        return Err(r.at(
            Some(t.span()),
            format!("temperature_region[{i}]"),
            "holds a temperature but simulation.energy_transport = false",
        ));
    }
    let name = g.name.get_ref().clone();
    let safe = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !safe || phases.iter().any(|p| p.name == name) {
        return Err(r.at(
            span(&g.name),
            key("name"),
            format!(
                "{name:?} {}: expected a name of letters, digits, '_' and '-' that no phase has (it \
                 names the FMI variables {name}.T and {name}.Q)",
                if safe { "is a phase's name" } else { "is not such a name" }
            ),
        ));
    }
    let phase = phases
        .iter()
        .position(|p| p.name == *g.phase.get_ref())
        .ok_or_else(|| {
            r.at(
                span(&g.phase),
                key("phase"),
                format!("names unknown phase {:?}", g.phase.get_ref()),
            )
        })?;
    if phases[phase].kind != PhaseKind::Fluid {
        return Err(r.at(
            span(&g.phase),
            key("phase"),
            format!(
                "{:?} is a wall: a temperature region holds a FLUID (a wall's temperature is \
                 its own input)",
                g.phase.get_ref()
            ),
        ));
    }
    let temperature = r.ranged(&g.temperature, &key("temperature"), limits::TEMPERATURE)?;
    let need = |k: &str| {
        r.at(
            Some(t.span()),
            key(k),
            format!("missing: the shape needs `{k}`"),
        )
    };
    let shape = match *g.shape.get_ref() {
        ShapeKind::Box => {
            let lo = r.vector(g.lo.as_ref().ok_or_else(|| need("lo"))?, &key("lo"), dim)?;
            let hi_s = g.hi.as_ref().ok_or_else(|| need("hi"))?;
            let hi = r.vector(hi_s, &key("hi"), dim)?;
            if (0..dim).any(|a| hi[a] <= lo[a]) {
                return Err(r.at(span(hi_s), key("hi"), "is not above lo on every axis"));
            }
            Shape::Box { lo, hi }
        }
        ShapeKind::Cylinder => {
            let center = r.vector(
                g.center.as_ref().ok_or_else(|| need("center"))?,
                &key("center"),
                dim,
            )?;
            let radius = r.positive(
                g.radius.as_ref().ok_or_else(|| need("radius"))?,
                &key("radius"),
                "m",
            )?;
            let (axis, length) = if dim == 3 {
                let axis = match g.axis.as_ref().map(|a| *a.get_ref()) {
                    Some(AxisName::X) => Axis::X,
                    Some(AxisName::Y) => Axis::Y,
                    Some(AxisName::Z) | None => Axis::Z,
                };
                let len = g.length.as_ref().ok_or_else(|| need("length"))?;
                (axis, r.positive(len, &key("length"), "m")?)
            } else {
                (Axis::Z, f64::INFINITY)
            };
            Shape::Cylinder {
                center,
                radius,
                axis,
                length,
            }
        }
        _ => {
            return Err(r.at(
                span(&g.shape),
                key("shape"),
                "a temperature region is a \"box\" or a \"cylinder\"",
            ))
        }
    };
    let (lo, hi) = crate::geometry::shape_bounds(&shape, dim);
    if (0..dim).any(|a| hi[a] <= domain.lo[a] || lo[a] >= domain.hi[a]) {
        return Err(r.at(
            Some(t.span()),
            format!("temperature_region[{i}]"),
            "lies entirely outside the domain",
        ));
    }
    Ok(TemperatureRegion {
        name,
        phase,
        shape,
        temperature,
    })
}
