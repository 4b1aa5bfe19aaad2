//! Native C API for codes that link the library directly instead of loading an FMU: load a
//! case, set wall temperatures and heat sources, advance, read the monitors, free.
//! `include/sph_thermal.h` is generated from this file by cbindgen.
//!
//! Functions that can fail return [`SphStatus`]; the message of the last failure on the
//! calling thread is available from [`sph_last_error`]. No panic crosses into C: a panic is
//! reported as `SPH_ERROR` with its message.

#![allow(clippy::missing_safety_doc)]

use std::cell::RefCell;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::ptr;

use crate::case::Case;
use crate::solver::Solver;

/// Result of a call.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SphStatus {
    SphOk = 0,
    SphError = 1,
}

/// A loaded case with its solver. Opaque to C.
pub struct SphSimulation {
    solver: Solver,
}

/// Monitors of one wall phase (see the README for definitions).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct SphWallMonitor {
    /// Heat flow from the wall into its surroundings at the current temperatures [W].
    pub heat_flow: f64,
    /// Energy that has left the wall since the start [J].
    pub energy: f64,
    /// Mass-weighted mean wall temperature [K].
    pub t_mean: f64,
    /// Interface-weighted wall temperature [K].
    pub t_surface: f64,
    /// Wetted area [m^2] (2D: per metre of depth).
    pub area: f64,
    /// Mean heat flux heat_flow / area [W/m^2].
    pub heat_flux: f64,
    /// Near-wall reference temperature of the surroundings [K].
    pub t_ref: f64,
    /// heat_flux / (t_surface - t_ref) [W/m^2/K].
    pub htc: f64,
}

/// Temperatures of one fluid phase [K].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct SphFluidMonitor {
    pub t_mean: f64,
    pub t_min: f64,
    pub t_max: f64,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_error(msg: &str) {
    let c = CString::new(msg.replace('\0', " ")).expect("NULs were replaced");
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

/// Runs `f` in the library's own thread pool (`crate::threads`), catching any panic; the error
/// is recorded on the calling thread.
fn guard(f: impl FnOnce() -> Result<(), String>) -> SphStatus {
    // SAFETY: this thread waits for `f`, which touches no thread-local state (the error is
    // recorded below, on this thread).
    let outcome = unsafe { crate::threads::run_unsend(|| catch_unwind(AssertUnwindSafe(f))) };
    match outcome {
        Ok(Ok(())) => SphStatus::SphOk,
        Ok(Err(msg)) => {
            set_error(&msg);
            SphStatus::SphError
        }
        Err(_) => {
            set_error("internal error (panic) in sph-thermal");
            SphStatus::SphError
        }
    }
}

unsafe fn text<'a>(p: *const c_char, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: the caller passes a NUL-terminated string.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
}

unsafe fn sim<'a>(s: *mut SphSimulation) -> Result<&'a mut SphSimulation, String> {
    // SAFETY: a non-null handle came from sph_load.
    unsafe { s.as_mut() }.ok_or_else(|| "simulation handle is NULL".to_string())
}

/// The message of the last failed call on this thread ("" if none). Valid until the next
/// failing call on the same thread.
#[no_mangle]
pub extern "C" fn sph_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// Loads and validates a case file and sets up its solver. Returns NULL on failure (see
/// `sph_last_error`).
#[no_mangle]
pub unsafe extern "C" fn sph_load(case_path: *const c_char) -> *mut SphSimulation {
    let mut out = ptr::null_mut();
    if let Err(e) = crate::threads::acquire() {
        set_error(&e);
        return out;
    }
    guard(|| {
        let path = unsafe { text(case_path, "case_path") }?;
        let case = Case::load(Path::new(path)).map_err(|e| e.to_string())?;
        let solver = Solver::new(case).map_err(|e| e.to_string())?;
        out = Box::into_raw(Box::new(SphSimulation { solver }));
        Ok(())
    });
    if out.is_null() {
        crate::threads::release();
    }
    out
}

/// Frees a simulation (NULL is ignored). Freeing the last one ends the library's worker threads
/// (joined), so the library may be unloaded as soon as this returns.
#[no_mangle]
pub unsafe extern "C" fn sph_free(s: *mut SphSimulation) {
    if !s.is_null() {
        // SAFETY: `s` came from sph_load and is freed once.
        let _ = guard(|| {
            drop(unsafe { Box::from_raw(s) });
            Ok(())
        });
        crate::threads::release();
    }
}

/// Sets the temperature [K] of a wall phase with evolve_temp = false.
#[no_mangle]
pub unsafe extern "C" fn sph_set_wall_temperature(
    s: *mut SphSimulation,
    phase: *const c_char,
    kelvin: f64,
) -> SphStatus {
    guard(|| {
        let s = unsafe { sim(s) }?;
        let phase = unsafe { text(phase, "phase") }?;
        s.solver
            .set_wall_temperature(phase, kelvin)
            .map_err(|e| e.to_string())
    })
}

/// Sets the heat [W] generated inside a wall phase with evolve_temp = true.
#[no_mangle]
pub unsafe extern "C" fn sph_set_heat_source(
    s: *mut SphSimulation,
    phase: *const c_char,
    watts: f64,
) -> SphStatus {
    guard(|| {
        let s = unsafe { sim(s) }?;
        let phase = unsafe { text(phase, "phase") }?;
        s.solver
            .set_heat_source(phase, watts)
            .map_err(|e| e.to_string())
    })
}

/// Advances to `time` [s] in stable substeps that land on it exactly.
#[no_mangle]
pub unsafe extern "C" fn sph_advance_to(s: *mut SphSimulation, time: f64) -> SphStatus {
    guard(|| {
        let s = unsafe { sim(s) }?;
        if !time.is_finite() {
            return Err(format!("time {time} is not finite"));
        }
        s.solver
            .advance_to(time)
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
}

/// Current simulation time [s] (NaN for a NULL handle).
#[no_mangle]
pub unsafe extern "C" fn sph_time(s: *const SphSimulation) -> f64 {
    // SAFETY: a non-null handle came from sph_load.
    unsafe { s.as_ref() }.map_or(f64::NAN, |s| s.solver.time())
}

/// Number of particles (0 for a NULL handle).
#[no_mangle]
pub unsafe extern "C" fn sph_particle_count(s: *const SphSimulation) -> usize {
    // SAFETY: a non-null handle came from sph_load.
    unsafe { s.as_ref() }.map_or(0, |s| s.solver.particles().len())
}

/// Total thermal energy sum m cp T over all particles [J] (NaN for a NULL handle).
#[no_mangle]
pub unsafe extern "C" fn sph_thermal_energy(s: *const SphSimulation) -> f64 {
    // SAFETY: a non-null handle came from sph_load.
    let Some(s) = (unsafe { s.as_ref() }) else {
        return f64::NAN;
    };
    // SAFETY: this thread waits; the sum touches no thread-local state.
    unsafe { crate::threads::run_unsend(|| s.solver.particles().thermal_energy()) }
}

/// Monitors of wall phase `phase` at the current time.
#[no_mangle]
pub unsafe extern "C" fn sph_wall_monitor(
    s: *mut SphSimulation,
    phase: *const c_char,
    out: *mut SphWallMonitor,
) -> SphStatus {
    guard(|| {
        let s = unsafe { sim(s) }?;
        let phase = unsafe { text(phase, "phase") }?;
        // SAFETY: the caller passes a writable struct.
        let out = unsafe { out.as_mut() }.ok_or("out is NULL")?;
        let m = s.solver.monitors();
        let w = m
            .wall(phase)
            .ok_or_else(|| format!("no wall phase named {phase:?}"))?;
        *out = SphWallMonitor {
            heat_flow: w.heat_flow,
            energy: w.energy,
            t_mean: w.t_mean,
            t_surface: w.t_surface,
            area: w.area,
            heat_flux: w.heat_flux,
            t_ref: w.t_ref,
            htc: w.htc,
        };
        Ok(())
    })
}

/// Temperatures of fluid phase `phase` at the current time.
#[no_mangle]
pub unsafe extern "C" fn sph_fluid_monitor(
    s: *mut SphSimulation,
    phase: *const c_char,
    out: *mut SphFluidMonitor,
) -> SphStatus {
    guard(|| {
        let s = unsafe { sim(s) }?;
        let phase = unsafe { text(phase, "phase") }?;
        // SAFETY: the caller passes a writable struct.
        let out = unsafe { out.as_mut() }.ok_or("out is NULL")?;
        let m = s.solver.monitors();
        let f = m
            .fluid(phase)
            .ok_or_else(|| format!("no fluid phase named {phase:?}"))?;
        *out = SphFluidMonitor {
            t_mean: f.t_mean,
            t_min: f.t_min,
            t_max: f.t_max,
        };
        Ok(())
    })
}
