//! The FMU's surface maps: the string parameter `surface_output_dir` (present when the case
//! has `[[surface_output]]` tables) names a folder, and the FMU writes each map there every
//! `interval` of simulated time, as `sph-thermal run` does, so a co-simulation leaves its HTC
//! maps behind. Empty (the default): nothing is written. Files written before a rollback stay.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use crate::case::Case;
use crate::output::surface::SurfaceWriter;
use crate::solver::Solver;

/// Name of the string parameter.
pub const PARAMETER: &str = "surface_output_dir";

/// The parameter's value, its C copy (what fmi2GetString hands out) and the writer.
pub struct SurfaceMaps {
    /// Value reference of the parameter (after every Real variable).
    pub vr: u32,
    dir: CString,
    /// The folder, the writer, the time maps started at and each map's next due time.
    writer: Option<(PathBuf, SurfaceWriter, f64, Vec<f64>)>,
}

impl SurfaceMaps {
    /// `None` for a case without surface outputs (no parameter).
    pub fn of_case(case: &Case, vr: u32) -> Option<Self> {
        (!case.surface_outputs.is_empty()).then(|| SurfaceMaps {
            vr,
            dir: CString::default(),
            writer: None,
        })
    }

    pub fn get(&self) -> *const std::ffi::c_char {
        self.dir.as_ptr()
    }

    /// Sets the folder (before initialisation ends; the caller checks the state).
    pub fn set(&mut self, value: &std::ffi::CStr) -> Result<(), String> {
        let s = value
            .to_str()
            .map_err(|_| format!("{PARAMETER} is not UTF-8"))?;
        if s.len() > 4096 {
            return Err(format!(
                "{PARAMETER} is {} bytes long: at most 4096",
                s.len()
            ));
        }
        self.dir = value.to_owned();
        Ok(())
    }

    /// Starts writing (at the end of initialisation): makes the folder and writes the maps
    /// of the start time.
    pub fn start(&mut self, case: &Case, solver: &Solver) -> Result<(), String> {
        let dir = self.dir.to_string_lossy().into_owned();
        if dir.is_empty() {
            self.writer = None;
            return Ok(());
        }
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).map_err(|e| {
            format!(
                "{PARAMETER} = {}: cannot make the folder: {e}",
                dir.display()
            )
        })?;
        let writer = SurfaceWriter::new(&dir, case.surface_outputs.iter().map(|o| o.name.clone()));
        let t = solver.time();
        let next = case.surface_outputs.iter().map(|_| t).collect();
        self.writer = Some((dir, writer, t, next));
        self.write_due(case, solver)
    }

    /// Writes every map whose time has come (once, however many intervals a step spanned).
    pub fn write_due(&mut self, case: &Case, solver: &Solver) -> Result<(), String> {
        let Some((dir, writer, t0, next)) = &mut self.writer else {
            return Ok(());
        };
        let t = solver.time();
        let tol = 1e-9 * t.abs().max(1.0);
        let due: Vec<usize> = (0..next.len()).filter(|&k| next[k] <= t + tol).collect();
        if due.is_empty() {
            return Ok(());
        }
        let frames = solver.surface_maps();
        for k in due {
            writer.write(dir, &frames, k, t).map_err(|e| {
                format!(
                    "cannot write surface map {:?} in {}: {e}",
                    case.surface_outputs[k].name,
                    Path::new(dir).display()
                )
            })?;
            // The first multiple of the interval after now (a step may span many intervals:
            // counted, not walked).
            let dt = case.surface_outputs[k].interval;
            next[k] = *t0 + (((t + tol - *t0) / dt).floor() + 1.0) * dt;
        }
        Ok(())
    }
}
