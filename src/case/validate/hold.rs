//! `[[temperature_region]]`: a box or cylinder where a fluid phase is held at a temperature.

use toml::Spanned;

use super::{builtin_shape, plain_name, span, Context, Result, ShapeKeys};
use crate::case::error::Reporter;
use crate::case::file::{ShapeKind, TemperatureRegionFile};
use crate::case::{Domain, Phase, PhaseKind, Simulation, TemperatureRegion};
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
    let safe = plain_name(&name);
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
        kind @ (ShapeKind::Box | ShapeKind::Cylinder) => {
            let keys = ShapeKeys {
                lo: g.lo.as_ref(),
                hi: g.hi.as_ref(),
                center: g.center.as_ref(),
                radius: g.radius.as_ref(),
                axis: g.axis.as_ref(),
                length: g.length.as_ref(),
            };
            builtin_shape(r, kind, &keys, &key, &need, dim)?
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
