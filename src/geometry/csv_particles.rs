//! Particles generated elsewhere: a CSV file with a header `x,y[,z],phase` and an optional
//! `temp` column [K].

use std::path::Path;

use crate::case::{Case, CaseError};
use crate::particles::Particles;

pub(super) fn read(
    case: &Case,
    region: usize,
    path: &Path,
    parts: &mut Particles,
) -> Result<(), CaseError> {
    let dim = case.simulation.dimension;
    let key = format!("region[{region}].file");
    let err = |message: String| case.invalid(&key, format!("{}: {message}", path.display()));
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| err(e.to_string()))?;
    let headers = reader.headers().map_err(|e| err(e.to_string()))?.clone();
    let col = |name: &str| headers.iter().position(|h| h == name);
    let axes: &[&str] = if dim == 3 {
        &["x", "y", "z"]
    } else {
        &["x", "y"]
    };
    let mut axis_cols = [0usize; 3];
    for (a, name) in axes.iter().enumerate() {
        axis_cols[a] = col(name).ok_or_else(|| {
            err(format!(
                "has no column {name:?}; expected a header with {} and phase",
                axes.join(",")
            ))
        })?;
    }
    let phase_col = col("phase").ok_or_else(|| err("has no column \"phase\"".into()))?;
    let temp_col = col("temp");
    if temp_col.is_some() && !case.simulation.energy_transport {
        return Err(err(
            "has a temp column but simulation.energy_transport = false".into(),
        ));
    }
    let volume = case.simulation.dx.powi(dim as i32);
    let dom = &case.domain;
    let before = parts.len();
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record = record.map_err(|e| err(e.to_string()))?;
        let number = |c: usize, name: &str| -> Result<f64, CaseError> {
            let s = record.get(c).unwrap_or("");
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(format!(
                        "line {line}: column {name} = {s:?} is not a finite number"
                    ))
                })
        };
        let mut p = [0.0; 3];
        for a in 0..dim {
            p[a] = number(axis_cols[a], axes[a])?;
            if p[a] < dom.lo[a] || p[a] > dom.hi[a] {
                return Err(err(format!(
                    "line {line}: {} = {} lies outside the domain [{}, {}]",
                    axes[a], p[a], dom.lo[a], dom.hi[a]
                )));
            }
        }
        let name = record.get(phase_col).unwrap_or("");
        let pi = case.phase_index(name).ok_or_else(|| {
            err(format!(
                "line {line}: phase {name:?} is not a phase of the case"
            ))
        })?;
        let phase = &case.phases[pi];
        let temp = match temp_col {
            Some(c) => {
                let t = number(c, "temp")?;
                if t <= 0.0 {
                    return Err(err(format!(
                        "line {line}: temp = {t} K: expected an absolute temperature > 0 K"
                    )));
                }
                t
            }
            None => phase.temp_0,
        };
        parts.push_of_phase(p, pi, phase, volume, temp);
    }
    if parts.len() == before {
        return Err(err("contains no particles".into()));
    }
    Ok(())
}
