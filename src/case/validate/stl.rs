//! The keys of STL regions and surface outputs: the file, its units and placement, and how a
//! region fills the surface. The mesh is read and checked here, so `check` reports a bad
//! mesh before anything is built.

use std::sync::Arc;

use toml::Spanned;

use super::{referenced_file, span, Context, Result};
use crate::case::error::Reporter;
use crate::case::file::{FillKind, RegionFile, RotateFile, SideKind, SurfaceOutputFile, UnitsFile};
use crate::case::{Phase, Region, Shape, Simulation};
use crate::geometry::stl::{Mesh, Placement, SharedMesh};
use crate::surface_map::SurfaceOutput;

/// Longest surface-output name: its files' names must stay within 255 bytes.
pub const MAX_MAP_NAME: usize = 200;

/// Largest `translate` component of an STL placement [m].
pub const MAX_TRANSLATE: f64 = 1e9;

/// `units`, `translate`, `rotate` of the table at `key` (`region[2]`, `surface_output[0]`).
pub(super) fn placement(
    r: &Reporter,
    key: &str,
    units: Option<&Spanned<UnitsFile>>,
    translate: Option<&Spanned<Vec<f64>>>,
    rotate: Option<&Spanned<RotateFile>>,
) -> Result<Placement> {
    let mut p = Placement::default();
    if let Some(u) = units {
        p.scale = match u.get_ref() {
            UnitsFile::Name(n) if n == "m" => 1.0,
            UnitsFile::Name(n) if n == "mm" => 1e-3,
            UnitsFile::Factor(f) if f.is_finite() && *f > 0.0 => *f,
            other => {
                return Err(r.at(
                    span(u),
                    format!("{key}.units"),
                    format!(
                        "{} is not a unit: expected \"m\", \"mm\" or a positive number of \
                         metres per file unit",
                        match other {
                            UnitsFile::Name(n) => format!("{n:?}"),
                            UnitsFile::Factor(f) => crate::Num(*f).to_string(),
                        }
                    ),
                ))
            }
        };
    }
    if let Some(t) = translate {
        p.translate = r.vector(t, &format!("{key}.translate"), 3)?;
        // A part is placed in its domain: a shift past 1e9 m (the Moon's orbit is 4e8 m) is
        // a unit or sign mistake, and would round the part's own coordinates away.
        if let Some(c) = p.translate.iter().find(|c| c.abs() > MAX_TRANSLATE) {
            return Err(r.at(
                span(t),
                format!("{key}.translate"),
                format!(
                    "{} m is not allowed: expected each component within ±{} m (metres, \
                     after `units`)",
                    crate::Num(*c),
                    crate::Num(MAX_TRANSLATE)
                ),
            ));
        }
    }
    if let Some(rot) = rotate {
        let k = format!("{key}.rotate");
        let g = rot.get_ref();
        p.rotation =
            match (&g.axis, g.degrees, &g.matrix) {
                (Some(axis), Some(deg), None) => {
                    let a: Option<[f64; 3]> = axis.as_slice().try_into().ok();
                    a.and_then(|a| Placement::axis_angle(a, deg))
                        .ok_or_else(|| {
                            r.at(
                                span(rot),
                                &k,
                                format!(
                                    "axis {axis:?} by {} degrees is not a rotation: expected a \
                             non-zero axis of 3 finite numbers and a finite angle",
                                    crate::Num(deg)
                                ),
                            )
                        })?
                }
                (None, None, Some(m)) => {
                    let rows: Option<[[f64; 3]; 3]> = (m.len() == 3)
                        .then(|| {
                            let row =
                                |i: usize| -> Option<[f64; 3]> { m[i].as_slice().try_into().ok() };
                            Some([row(0)?, row(1)?, row(2)?])
                        })
                        .flatten();
                    let rows = rows
                        .ok_or_else(|| r.at(span(rot), &k, "matrix must be 3 rows of 3 numbers"))?;
                    Placement::matrix(rows).map_err(|m| r.at(span(rot), &k, m))?
                }
                _ => return Err(r.at(
                    span(rot),
                    &k,
                    "expected { axis = [x, y, z], degrees = angle } or { matrix = [[..], [..], \
                     [..]] } (rows of a rotation matrix)",
                )),
            };
    }
    Ok(p)
}

/// Reads, places and checks the mesh of `file` (key `key.file`).
pub(super) fn mesh(
    r: &Reporter,
    ctx: &mut Context,
    file: &Spanned<String>,
    key: &str,
    placement: &Placement,
) -> Result<SharedMesh> {
    let file_key = format!("{key}.file");
    let path = referenced_file(r, ctx, file, file_key.clone())?;
    let mesh = Mesh::load(&path, placement, ctx.limits.max_bytes as f64)
        .map_err(|m| r.at(span(file), &file_key, format!("{}: {m}", path.display())))?;
    Ok(SharedMesh(Arc::new(mesh)))
}

/// An STL region's shape and its layers (`None`: solid).
pub(super) fn stl_region(
    r: &Reporter,
    ctx: &mut Context,
    g: &RegionFile,
    i: usize,
) -> Result<(Shape, Option<u32>)> {
    let key = format!("region[{i}]");
    let file = g.file.as_ref().ok_or_else(|| {
        r.at(
            None,
            format!("{key}.file"),
            "missing: shape \"stl\" needs `file` (an STL file, binary or ASCII, relative to the case)",
        )
    })?;
    let placement = placement(
        r,
        &key,
        g.units.as_ref(),
        g.translate.as_ref(),
        g.rotate.as_ref(),
    )?;
    let fill = g.fill.as_ref().map_or(FillKind::Solid, |f| *f.get_ref());
    let outside = g
        .side
        .as_ref()
        .is_some_and(|s| *s.get_ref() == SideKind::Outside);
    let layers = match (&g.layers, fill, outside) {
        (Some(n), _, _) if fill == FillKind::Solid && !outside => {
            return Err(r.at(
                span(n),
                format!("{key}.layers"),
                "is only used with fill = \"shell\" or side = \"outside\" (a solid fill takes \
                 every lattice point inside)",
            ))
        }
        (Some(n), _, _) => {
            let l = *n.get_ref();
            if !(1..=64).contains(&l) {
                return Err(r.at(
                    span(n),
                    format!("{key}.layers"),
                    format!(
                        "{l} is not allowed: expected a number of particle layers from 1 to 64"
                    ),
                ));
            }
            Some(l as u32)
        }
        (None, FillKind::Shell, _) | (None, _, true) => {
            let at = g.fill.as_ref().map(|f| f.span());
            return Err(r.at(
                at.or(g.side.as_ref().map(|s| s.span())),
                format!("{key}.layers"),
                "missing: a shell (fill = \"shell\", or side = \"outside\") needs `layers`, its \
                 thickness in particle spacings",
            ));
        }
        (None, FillKind::Solid, false) => None,
    };
    let mesh = mesh(r, ctx, file, &key, &placement)?;
    Ok((Shape::Stl { mesh, outside }, layers))
}

/// A `[[surface_output]]` table: the wall, its surface (the phase's own STL region's by
/// default), the interval and the averaging window.
#[allow(clippy::too_many_arguments)]
pub(super) fn surface_output(
    r: &Reporter,
    ctx: &mut Context,
    i: usize,
    o: &Spanned<SurfaceOutputFile>,
    phases: &[Phase],
    regions: &[Region],
    sim: &Simulation,
    earlier: &[SurfaceOutput],
) -> Result<SurfaceOutput> {
    let key = format!("surface_output[{i}]");
    ctx.locate(key.clone(), o.span());
    let g = o.get_ref();
    let name_of = |p: &Spanned<String>| p.get_ref().clone();
    let phase = r.phase(&g.phase, &format!("{key}.phase"), phases)?;
    if !phases[phase].kind.is_wall() {
        return Err(r.at(
            span(&g.phase),
            format!("{key}.phase"),
            format!(
                "{:?} is a FLUID: a surface map is of a WALL or MOVINGWALL phase (the heat it \
                 exchanges with the fluid)",
                name_of(&g.phase)
            ),
        ));
    }
    if !sim.energy_transport {
        return Err(r.at(
            Some(o.span()),
            &key,
            "maps heat flow but simulation.energy_transport = false",
        ));
    }
    let mesh = match &g.file {
        Some(file) => {
            let placement = placement(
                r,
                &key,
                g.units.as_ref(),
                g.translate.as_ref(),
                g.rotate.as_ref(),
            )?;
            mesh(r, ctx, file, &key, &placement)?
        }
        None => {
            let placed = [
                ("units", g.units.as_ref().map(|v| v.span())),
                ("translate", g.translate.as_ref().map(|v| v.span())),
                ("rotate", g.rotate.as_ref().map(|v| v.span())),
            ];
            if let Some((k, at)) = placed.iter().find(|(_, at)| at.is_some()) {
                return Err(r.at(
                    at.clone(),
                    format!("{key}.{k}"),
                    "places a `file`, but none is given (the phase's own STL region is mapped \
                     as it was placed)",
                ));
            }
            let own: Vec<_> = regions
                .iter()
                .filter(|reg| reg.phase == Some(phase))
                .filter_map(|reg| match &reg.shape {
                    Shape::Stl { mesh, .. } => Some(mesh.clone()),
                    _ => None,
                })
                .collect();
            match own.as_slice() {
                [one] => one.clone(),
                _ => {
                    return Err(r.at(
                        Some(o.span()),
                        format!("{key}.file"),
                        format!(
                            "missing: phase {:?} has {} STL regions, so name the surface to map \
                             with `file`",
                            name_of(&g.phase),
                            own.len()
                        ),
                    ))
                }
            }
        }
    };
    let interval = r.positive(&g.interval, &format!("{key}.interval"), "s")?;
    let duration = sim.end_time - sim.start_time;
    if duration / interval > crate::limits::MAX_VTK_FILES {
        return Err(r.at(
            span(&g.interval),
            format!("{key}.interval"),
            format!(
                "{} s over the {} s run gives {} maps: at most {} are allowed (choose a longer \
                 interval)",
                crate::Num(interval),
                crate::Num(duration),
                crate::limits::count((duration / interval).ceil()),
                crate::limits::count(crate::limits::MAX_VTK_FILES)
            ),
        ));
    }
    let average = match &g.average {
        None => (sim.start_time, sim.end_time),
        Some(w) => match w.get_ref().as_slice() {
            [t0, t1] if t0.is_finite() && t1.is_finite() && t0 < t1 => (*t0, *t1),
            other => {
                return Err(r.at(
                    span(w),
                    format!("{key}.average"),
                    format!("{other:?} is not a window: expected [t0, t1] with t0 < t1 [s]"),
                ))
            }
        },
    };
    let name = match &g.name {
        Some(n) => n.get_ref().clone(),
        None => phases[phase].name.clone(),
    };
    let safe = super::plain_name(&name);
    // Its files are `surface_<name>_<nnnnn>.vtp` (and `.tmp` while written): a file name
    // has at most 255 bytes on the common file systems.
    if name.len() > MAX_MAP_NAME {
        return Err(r.at(
            g.name.as_ref().map_or(Some(o.span()), span),
            format!("{key}.name"),
            format!(
                "is {} characters long: at most {MAX_MAP_NAME} (it names the map's files, \
                 surface_<name>_00000.vtp)",
                name.len()
            ),
        ));
    }
    if !safe || earlier.iter().any(|e| e.name == name) {
        return Err(r.at(
            g.name.as_ref().map_or(Some(o.span()), span),
            format!("{key}.name"),
            format!(
                "{name:?} {}: expected a unique file stem of letters, digits, '_' and '-' \
                 (set `name`)",
                if safe {
                    "is already used"
                } else {
                    "is not a file stem"
                }
            ),
        ));
    }
    Ok(SurfaceOutput {
        name,
        phase,
        mesh,
        interval,
        average,
    })
}
