//! `[[temperature_region]]`: a box or cylinder where a fluid phase is held at a temperature.

use toml::Spanned;

use super::{
    builtin_shape, plain_name, shape_keys, span, touches_domain, Context, Result, ShapeKeys,
};
use crate::case::error::Reporter;
use crate::case::file::{ShapeKind, TemperatureRegionFile};
use crate::case::{Domain, Phase, Simulation, TemperatureRegion};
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
    let phase = r.fluid_phase(
        &g.phase,
        &key("phase"),
        phases,
        "a temperature region holds a FLUID (a wall's temperature is its own input)",
    )?;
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
            builtin_shape(r, kind, &shape_keys!(g), &key, &need, dim)?
        }
        _ => {
            return Err(r.at(
                span(&g.shape),
                key("shape"),
                "a temperature region is a \"box\" or a \"cylinder\"",
            ))
        }
    };
    touches_domain(
        r,
        t.span(),
        &format!("temperature_region[{i}]"),
        &shape,
        dim,
        domain,
    )?;
    Ok(TemperatureRegion {
        name,
        phase,
        shape,
        temperature,
    })
}
