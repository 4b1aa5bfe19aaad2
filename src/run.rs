//! Runs a case to its end time, writing the monitor history and VTK files on the way.

use std::path::{Path, PathBuf};

use crate::monitors::Monitors;
use crate::output::monitor_csv::MonitorCsv;
use crate::output::surface::SurfaceWriter;
use crate::output::vtk::{write_vtu, Series};
use crate::solver::{Solver, SolverError};

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot write output in {dir}: {source}")]
    Io {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Solver(#[from] SolverError),
    #[error("monitor {column} is {value} at t = {} s: the run stops here (the output written so far is intact)", crate::Num(*.time))]
    NonFinite {
        column: String,
        value: f64,
        time: f64,
    },
}

/// When a run writes output: every monitor and VTK time, in order, from the case.
#[derive(Debug, Clone)]
pub struct Plan {
    pub monitor_times: Vec<f64>,
    pub vtk_times: Vec<f64>,
    /// Per surface map (`[[surface_output]]`), its output times.
    pub surface_times: Vec<Vec<f64>>,
    /// Every output time after the start, in order (each an `advance_to` target).
    pub events: Vec<f64>,
}

/// The output schedule of `solver`'s case, checked before anything is written: no interval
/// between two output times may need more substeps than the case allows in one call.
pub fn plan(solver: &Solver) -> Result<Plan, RunError> {
    let case = solver.case();
    let (start, end) = (case.simulation.start_time, case.simulation.end_time);
    let monitor_times = schedule(start, end, Some(case.output.monitor_interval));
    let vtk_times = schedule(start, end, case.output.vtk_interval);
    let surface_times: Vec<Vec<f64>> = case
        .surface_outputs
        .iter()
        .map(|o| schedule(start, end, Some(o.interval)))
        .collect();
    let mut events: Vec<f64> = monitor_times
        .iter()
        .chain(&vtk_times)
        .chain(surface_times.iter().flatten())
        .copied()
        .collect();
    events.sort_by(f64::total_cmp);
    events.dedup();
    let longest = events.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let dt = solver.stable_step();
    let needed = (longest / dt).ceil();
    let limit = case.limits.max_substeps;
    if needed.is_nan() || needed > limit as f64 {
        return Err(SolverError::TooManySubsteps {
            span: longest,
            dt,
            needed,
            limit,
        }
        .into());
    }
    events.retain(|&t| t > start);
    Ok(Plan {
        monitor_times,
        vtk_times,
        surface_times,
        events,
    })
}

#[derive(Debug, Clone)]
pub struct RunSummary {
    pub steps: u64,
    pub vtk_files: usize,
    /// Surface map files written (`.vtp` and `.csv`).
    pub surface_files: usize,
    pub final_monitors: Monitors,
    pub output_dir: PathBuf,
}

/// Times `start + k * interval` up to `end`, computed without accumulating round-off.
fn schedule(start: f64, end: f64, interval: Option<f64>) -> Vec<f64> {
    let mut t = vec![start];
    if let Some(dt) = interval {
        let n = ((end - start) / dt + 1e-9).floor() as u64;
        t.extend((1..=n).map(|k| start + k as f64 * dt).filter(|&x| x < end));
    }
    t.push(end);
    t
}

/// Runs `solver` to the case's end time; `progress(time)` is called after each output event.
pub fn run(
    solver: &mut Solver,
    out_dir: &Path,
    mut progress: impl FnMut(f64),
) -> Result<RunSummary, RunError> {
    let io = |source| RunError::Io {
        dir: out_dir.to_path_buf(),
        source,
    };
    let case = solver.case().clone();
    let Plan {
        monitor_times,
        vtk_times,
        surface_times,
        events,
    } = plan(solver)?;
    // Monitors are checked before they are written: the CSV never holds inf or NaN.
    let checked = |solver: &Solver| -> Result<Monitors, RunError> {
        let m = solver.monitors();
        match m.first_non_finite() {
            None => Ok(m),
            Some((column, value)) => Err(RunError::NonFinite {
                column,
                value,
                time: m.time,
            }),
        }
    };
    let first = checked(solver)?;
    std::fs::create_dir_all(out_dir).map_err(io)?;

    let mut csv = MonitorCsv::create(&out_dir.join("monitors.csv"), &first).map_err(io)?;
    let mut series = Series::new(out_dir.join("particles.pvd"));
    let mut vtk_files = 0;
    let mut write_vtk = |solver: &mut Solver, series: &mut Series| -> Result<(), RunError> {
        solver.evaluate();
        let name = format!("particles_{vtk_files:05}.vtu");
        write_vtu(
            &out_dir.join(&name),
            solver.particles(),
            &case.output.fields,
        )
        .map_err(io)?;
        series.push(solver.time(), name).map_err(io)?;
        vtk_files += 1;
        Ok(())
    };
    write_vtk(solver, &mut series)?;
    let mut surfaces =
        SurfaceWriter::new(out_dir, case.surface_outputs.iter().map(|o| o.name.clone()));
    let mut write_maps = |solver: &Solver, t: f64| -> Result<(), RunError> {
        let due: Vec<usize> = (0..surface_times.len())
            .filter(|&k| surface_times[k].contains(&t))
            .collect();
        if due.is_empty() {
            return Ok(());
        }
        let frames = solver.surface_maps();
        for k in due {
            surfaces
                .write(out_dir, &frames, k, solver.time())
                .map_err(io)?;
        }
        Ok(())
    };
    write_maps(solver, case.simulation.start_time)?;

    let mut steps = 0;
    for &t in &events {
        steps += solver.advance_to(t)?;
        if monitor_times.contains(&t) {
            csv.push(&checked(solver)?).map_err(io)?;
        }
        if vtk_times.contains(&t) {
            write_vtk(solver, &mut series)?;
        }
        write_maps(solver, t)?;
        progress(t);
    }
    let surface_files = surfaces.written();
    Ok(RunSummary {
        steps,
        vtk_files,
        surface_files,
        final_monitors: checked(solver)?,
        output_dir: out_dir.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::schedule;

    #[test]
    fn schedule_lands_on_end() {
        assert_eq!(
            schedule(0.0, 1.0, Some(0.25)),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        assert_eq!(
            schedule(0.0, 1.0, Some(0.3)),
            vec![0.0, 0.3, 0.6, 0.8999999999999999, 1.0]
        );
        assert_eq!(schedule(2.0, 3.0, None), vec![2.0, 3.0]);
    }
}
