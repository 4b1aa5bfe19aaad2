//! The FMU's surface maps: the string parameter `surface_output_dir` (present when the case
//! has `[[surface_output]]` tables) names a folder, and the FMU writes each map there every
//! `interval` of simulated time, as `sph-thermal run` does, so a co-simulation leaves its HTC
//! maps behind. Empty (the default): nothing is written.
//!
//! The maps a co-simulation leaves are those of its accepted steps: each map's next due time
//! and how many it has written are part of the FMU state, and restoring a state takes back
//! (removes) the maps written after it, so a retried step writes its own. A folder is held by
//! one instance at a time (a claim file in it), so two instances never overwrite each other's
//! maps; and an output writes at most [`MAX_MAPS`] maps, with a warning when it stops.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::case::Case;
use crate::output::surface::SurfaceWriter;
use crate::solver::Solver;
use crate::Num;

/// Name of the string parameter.
pub const PARAMETER: &str = "surface_output_dir";

/// Maps one surface output may write (as a run's VTK files): a longer co-simulation stops
/// writing that output with a warning.
pub const MAX_MAPS: usize = crate::limits::MAX_VTK_FILES as usize;

/// Name of the claim file an instance holds in its folder while it writes there.
pub const CLAIM: &str = ".sph-thermal-surface-maps.lock";

/// What an FMU state keeps of the maps: each output's next due time and its count of maps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapsState {
    pub next: Vec<f64>,
    pub counts: Vec<usize>,
}

/// The folder an instance writes to, claimed for as long as it does.
struct Claim {
    dir: PathBuf,
}

impl Claim {
    /// Claims `dir` for this instance (`who`), or says which instance holds it. A claim left
    /// by a process that has ended (where that can be told: Linux's /proc) is taken over.
    fn take(dir: &Path, who: &str) -> Result<Claim, String> {
        use std::io::Write;
        let path = dir.join(CLAIM);
        let me = format!("{}\n{who}\n", std::process::id());
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    f.write_all(me.as_bytes()).map_err(|e| {
                        format!("{PARAMETER} = {}: cannot claim it: {e}", dir.display())
                    })?;
                    return Ok(Claim {
                        dir: dir.to_path_buf(),
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let held = std::fs::read_to_string(&path).unwrap_or_default();
                    let mut lines = held.lines();
                    let pid = lines.next().and_then(|p| p.trim().parse::<u32>().ok());
                    let holder = lines.next().unwrap_or("?").to_string();
                    let ended = pid.is_some_and(|p| {
                        p != std::process::id()
                            && Path::new("/proc/self").exists()
                            && !Path::new(&format!("/proc/{p}")).exists()
                    });
                    if ended {
                        let _ = std::fs::remove_file(&path);
                        continue;
                    }
                    return Err(format!(
                        "{PARAMETER} = {}: instance {holder:?} (process {}) writes its surface \
                         maps there already; two instances would overwrite each other's maps: \
                         give each its own folder (or delete {} if no simulation uses it)",
                        dir.display(),
                        pid.map_or("?".to_string(), |p| p.to_string()),
                        path.display()
                    ));
                }
                Err(e) => {
                    return Err(format!(
                        "{PARAMETER} = {}: cannot claim it: {e}",
                        dir.display()
                    ))
                }
            }
        }
        Err(format!("{PARAMETER} = {}: cannot claim it", dir.display()))
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(self.dir.join(CLAIM));
    }
}

/// A started writer: its folder (claimed), the writer, the time maps started at, each map's
/// next due time, and which outputs have stopped at [`MAX_MAPS`].
struct Writing {
    claim: Claim,
    writer: SurfaceWriter,
    t0: f64,
    next: Vec<f64>,
    stopped: Vec<bool>,
}

/// The parameter's value, its C copy (what fmi2GetString hands out) and the writer.
pub struct SurfaceMaps {
    /// Value reference of the parameter (after every Real variable).
    pub vr: u32,
    dir: CString,
    writing: Option<Writing>,
}

impl SurfaceMaps {
    /// `None` for a case without surface outputs (no parameter).
    pub fn of_case(case: &Case, vr: u32) -> Option<Self> {
        (!case.surface_outputs.is_empty()).then(|| SurfaceMaps {
            vr,
            dir: CString::default(),
            writing: None,
        })
    }

    pub fn get(&self) -> *const std::ffi::c_char {
        self.dir.as_ptr()
    }

    /// Checks a folder name (UTF-8, at most 4096 bytes) and returns what [`Self::set`] keeps.
    pub fn check(&self, value: &std::ffi::CStr) -> Result<CString, String> {
        let s = value
            .to_str()
            .map_err(|_| format!("{PARAMETER} is not UTF-8"))?;
        if s.len() > 4096 {
            return Err(format!(
                "{PARAMETER} is {} bytes long: at most 4096",
                s.len()
            ));
        }
        Ok(value.to_owned())
    }

    /// Sets the folder, checked by [`Self::check`] (before initialisation ends; the caller
    /// checks the state).
    pub fn set(&mut self, value: CString) {
        self.dir = value;
    }

    /// Stops writing and gives the folder back (fmi2Reset, fmi2FreeInstance).
    pub fn stop(&mut self) {
        self.writing = None;
    }

    /// Starts writing (at the end of initialisation): makes and claims the folder and writes
    /// the maps of the start time. `Err`: the folder cannot be used (the call is refused);
    /// `Ok` holds the warnings (a map that could not be written, a bound that will be met
    /// before `stop`).
    pub fn start(
        &mut self,
        case: &Case,
        solver: &Solver,
        instance: &str,
        stop: Option<f64>,
    ) -> Result<Vec<String>, String> {
        self.writing = None;
        let dir = self.dir.to_string_lossy().into_owned();
        if dir.is_empty() {
            return Ok(Vec::new());
        }
        let dir = PathBuf::from(dir);
        std::fs::create_dir_all(&dir).map_err(|e| {
            format!(
                "{PARAMETER} = {}: cannot make the folder: {e}",
                dir.display()
            )
        })?;
        let claim = Claim::take(&dir, instance)?;
        let writer = SurfaceWriter::new(&dir, case.surface_outputs.iter().map(|o| o.name.clone()));
        let t = solver.time();
        let n = case.surface_outputs.len();
        self.writing = Some(Writing {
            claim,
            writer,
            t0: t,
            next: vec![t; n],
            stopped: vec![false; n],
        });
        let mut warnings = Vec::new();
        // The bound against what this FMU will run: the experiment's stop time (without
        // one, the co-simulation may run for ever: the bound is met when it is).
        if let Some(stop) = stop {
            for o in &case.surface_outputs {
                let maps = ((stop - t) / o.interval).floor() + 1.0;
                if maps > MAX_MAPS as f64 {
                    warnings.push(format!(
                        "surface map {:?}: every {} s up to stopTime = {} s would be {} maps; \
                         it stops after {MAX_MAPS} (at about t = {} s): choose a longer \
                         interval for the whole run",
                        o.name,
                        Num(o.interval),
                        Num(stop),
                        crate::limits::count(maps),
                        Num(t + (MAX_MAPS as f64 - 1.0) * o.interval)
                    ));
                }
            }
        }
        warnings.extend(self.write_due(case, solver));
        Ok(warnings)
    }

    /// Writes every map whose time has come (once, however many intervals a step spanned).
    /// Returns the warnings: maps that could not be written, outputs that reached
    /// [`MAX_MAPS`] and stop.
    pub fn write_due(&mut self, case: &Case, solver: &Solver) -> Vec<String> {
        let Some(w) = &mut self.writing else {
            return Vec::new();
        };
        let t = solver.time();
        let tol = 1e-9 * t.abs().max(1.0);
        let due: Vec<usize> = (0..w.next.len())
            .filter(|&k| !w.stopped[k] && w.next[k] <= t + tol)
            .collect();
        if due.is_empty() {
            return Vec::new();
        }
        let mut warnings = Vec::new();
        let frames = solver.surface_maps();
        let dir = w.claim.dir.clone();
        for k in due {
            let name = &case.surface_outputs[k].name;
            if w.writer.count(k) >= MAX_MAPS {
                w.stopped[k] = true;
                warnings.push(format!(
                    "surface map {name:?} has written {MAX_MAPS} maps, the most one output \
                     writes: no more are written from t = {} s on (choose a longer interval)",
                    Num(t)
                ));
                continue;
            }
            if let Err(e) = w.writer.write(&dir, &frames, k, t) {
                warnings.push(format!(
                    "cannot write surface map {name:?} at t = {} s in {}: {e}",
                    Num(t),
                    dir.display()
                ));
            }
            // The first multiple of the interval after now (a step may span many intervals:
            // counted, not walked). A map that failed is not retried: the next is due.
            let dt = case.surface_outputs[k].interval;
            w.next[k] = w.t0 + (((t + tol - w.t0) / dt).floor() + 1.0) * dt;
        }
        warnings
    }

    /// What an FMU state keeps of the maps (`None` while none are written).
    pub fn state(&self) -> Option<MapsState> {
        self.writing.as_ref().map(|w| MapsState {
            next: w.next.clone(),
            counts: (0..w.next.len()).map(|k| w.writer.count(k)).collect(),
        })
    }

    /// Whether `s` fits this case's maps (a state read back from bytes may have been edited).
    pub fn check_state(case: &Case, s: &MapsState) -> Result<(), String> {
        let n = case.surface_outputs.len();
        if s.next.len() != n || s.counts.len() != n {
            return Err(format!(
                "the FMU state has {} surface maps, this model {n}",
                s.next.len()
            ));
        }
        if let Some(t) = s.next.iter().find(|t| !t.is_finite()) {
            return Err(format!("the FMU state's next surface map is due at {t} s"));
        }
        if let Some(c) = s.counts.iter().find(|&&c| c > MAX_MAPS) {
            return Err(format!(
                "the FMU state counts {c} surface maps of one output: at most {MAX_MAPS}"
            ));
        }
        Ok(())
    }

    /// Back to the maps of a state (checked by [`Self::check_state`]): the maps written after
    /// it are taken back (their files removed), and each map is next due when it was then.
    pub fn restore(&mut self, s: Option<&MapsState>) {
        let Some(w) = &mut self.writing else {
            return;
        };
        let Some(s) = s else {
            return;
        };
        let dir = w.claim.dir.clone();
        for k in 0..w.next.len() {
            if s.counts[k] < w.writer.count(k) {
                w.writer.truncate(&dir, k, s.counts[k]);
            }
            w.next[k] = s.next[k];
            w.stopped[k] = false;
        }
    }
}
